//! `dem export`: a run file's trajectory as H5MD or its XDMF sidecar, and a
//! domain file as a LAMMPS data file, so that the same bonded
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

/// Writes the trajectory and series of the run file `run` as the H5MD file `out`
/// (`dem_io::h5md`), after checking that its frames fit in the memory there is.
pub fn export_h5md(
    run: &Path,
    out: &Path,
    author: &str,
    position_unit: dem_io::h5md::PositionUnit,
) -> Result<dem_io::h5md::H5mdSummary, CliError> {
    let _lock = crate::commands::claim_output(out, &[("run file", run)])?;
    dem_io::files::regular_input(run)?;
    let bytes = dem_io::h5md::h5md_bytes(run)?;
    crate::scene::check_memory(
        bytes,
        &format!("the H5MD trajectory of {}", run.display()),
        "fewer frames or fields in the run (`output.frames`, `output.fields`)",
    )?;
    Ok(dem_io::h5md::write_h5md(run, out, author, position_unit)?)
}

/// Writes the XDMF sidecar of the run file `run` (`RUN.xdmf`, beside it) for its
/// frames: what `dem run --xdmf` writes as it goes, for a run made without it.
/// Returns the frame count and the sidecar's path.
pub fn export_xdmf(run: &Path) -> Result<(usize, std::path::PathBuf), CliError> {
    use crate::scene::Field;
    let sidecar = crate::xdmf::sidecar(run);
    let _lock = crate::commands::claim_output(&sidecar, &[("run file", run)])?;
    dem_io::files::regular_input(run)?;
    let r = dem_io::h5::H5Reader::open(run).map_err(|e| CliError::Input(e.0))?;
    let root = r.attrs("").map_err(|e| CliError::Input(e.0))?;
    if root.get("format").and_then(|v| v.as_str()) != Some("dem-run") {
        return Err(CliError::Input(format!(
            "{}: not a run file (its `format` is not \"dem-run\"): `--format xdmf` writes the sidecar of what `dem run` wrote",
            run.display()
        )));
    }
    let fields: Vec<Field> = dem_io::h5::listed_names(&root, "fields")
        .iter()
        .filter_map(|n| Field::named(n))
        .collect();
    if !fields.contains(&Field::Position) {
        return Err(CliError::Input(format!(
            "{}: the frames have no `position`: ParaView places the elements by it (add \"position\" to `output.fields`)",
            run.display()
        )));
    }
    let rows = |path: &str| -> Result<usize, CliError> {
        Ok(r.shape(path)
            .map_err(|e| CliError::Input(e.0))?
            .first()
            .copied()
            .unwrap_or(0))
    };
    let (n, nb) = (rows("elements/radius")?, rows("bonds/rest_length")?);
    drop(r);
    let frames = crate::xdmf::frames_in(run, u64::MAX)?;
    crate::xdmf::write(run, &fields, n, nb, &frames)?;
    Ok((frames.len(), sidecar))
}
