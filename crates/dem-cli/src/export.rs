//! `dem export`: a domain file as a LAMMPS data file, so that the same bonded
//! sample runs in LAMMPS's BPM package (atom style `bpm/sphere`, one atom type, one
//! bond type; bond_style bpm/rotational reads its reference state from these
//! positions at the first run, as our beams do from the domain file).

use std::fmt::Write as _;
use std::path::Path;

use crate::error::CliError;
use dem_io::domain_file::read_domain;

/// Writes the LAMMPS data file of the domain file `domain` to `out`, elements of
/// density `density` (kg/m^3, SI units).
pub fn export_lammps(domain: &Path, out: &Path, density: f64) -> Result<(usize, usize), CliError> {
    if !(density.is_finite() && density > 0.0) {
        return Err(CliError::Input(format!(
            "`--density` = {density} is not allowed: expected a density > 0 (kg/m^3)"
        )));
    }
    let _lock = crate::commands::claim_output(out, &[("domain file", domain)])?;
    dem_io::files::regular_input(domain)?;
    let d = read_domain(domain)?;
    let n = d.positions.len();
    let nb = d.bonds.len();
    // The box: the bounding box of the spheres with one mean diameter of margin.
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for (p, r) in d.positions.iter().zip(&d.radii) {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    }
    let margin = 2.0 * d.radii.iter().sum::<f64>() / n as f64;
    let mut s = String::with_capacity(100 * (n + nb));
    let _ = writeln!(
        s,
        "LAMMPS data file written by dem {} from {} ({n} elements, {nb} bonds; SI units; atom_style bpm/sphere)\n",
        env!("CARGO_PKG_VERSION"),
        domain.display()
    );
    let _ = writeln!(s, "{n} atoms\n{nb} bonds\n1 atom types\n1 bond types\n");
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(
            s,
            "{:.17e} {:.17e} {axis}lo {axis}hi",
            lo[k] - margin,
            hi[k] + margin
        );
    }
    let _ = writeln!(s, "\nAtoms # bpm/sphere\n");
    // atom-ID molecule-ID atom-type diameter density x y z
    for (i, (p, r)) in d.positions.iter().zip(&d.radii).enumerate() {
        let _ = writeln!(
            s,
            "{} 1 1 {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
            i + 1,
            2.0 * r,
            density,
            p.x,
            p.y,
            p.z
        );
    }
    let _ = writeln!(s, "\nBonds\n");
    for (b, [i, j]) in d.bonds.pairs.iter().enumerate() {
        let _ = writeln!(s, "{} 1 {} {}", b + 1, i + 1, j + 1);
    }
    dem_io::files::write_atomically(out, |tmp| std::fs::write(tmp, s))
        .map_err(|e| CliError::Failure(format!("cannot write {}: {e}", out.display())))?;
    Ok((n, nb))
}
