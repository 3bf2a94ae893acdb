//! Packs a sphere, bonds it, and prints the quality checks: the crate used alone.
//!
//! `cargo run --release -p dem-geometry --example pack_sphere -- 20000 0.68 1`

use dem_geometry::checks::targets_of;
use dem_geometry::{BondParams, Domain, PackingParams, create_bonds, inspect, pack};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(20_000, |s| s.parse().expect("element count"));
    let vf: f64 = args
        .next()
        .map_or(0.68, |s| s.parse().expect("volume fraction"));
    let seed: u64 = args.next().map_or(1, |s| s.parse().expect("seed"));
    let mut params = PackingParams::new(Domain::Sphere { diameter: 0.1 }, n);
    if let Ok(t) = std::env::var("TOL") {
        params.force_tolerance = t.parse().unwrap();
    }
    params.volume_fraction = vf;
    params.seed = seed;
    let t = std::time::Instant::now();
    let packing = pack(&params).expect("valid parameters");
    let t_pack = t.elapsed().as_secs_f64();
    let bond_params = BondParams::default();
    let bonds = create_bonds(&packing.positions, &packing.radii, &bond_params).expect("bonds");
    let t_bonds = t.elapsed().as_secs_f64() - t_pack;
    let report = inspect(
        &params.domain,
        &packing.positions,
        &packing.radii,
        &packing.boundary,
        &bonds,
        &targets_of(&packing, bond_params.coordination),
    )
    .expect("consistent");
    let t_all = t.elapsed().as_secs_f64();
    println!(
        "n {n} vf {vf} iterations {} residual {:.2e} converged {} rebuilds {} | pack {t_pack:.2}s bonds {t_bonds:.2}s checks {:.2}s",
        packing.stats.iterations,
        packing.stats.residual_force,
        packing.stats.converged,
        packing.stats.neighbor_rebuilds,
        t_all - t_pack - t_bonds
    );
    println!(
        "overlap pairs {} mean {:.4} max {:.4} (mean radii); cutoff gap {:.4} r",
        report.overlaps.pairs,
        report.overlaps.mean,
        report.overlaps.max,
        bonds.cutoff_gap / packing.r_mean
    );
    for s in &report.radial_profile {
        print!("{:.3} ", s.volume_fraction);
    }
    println!();
    println!("subvolumes {:?}", report.subvolumes);
    println!("coordination hist {:?}", report.coordination_histogram);
    println!(
        "fabric eig {:?} aniso {:.4} interior {:.4} ({} bonds)",
        report.fabric_eigenvalues,
        report.anisotropy,
        report.interior_anisotropy,
        report.interior_bonds
    );
    println!(
        "directions chi2 {:.1} dof {} p {:.3}",
        report.directions.chi_square, report.directions.dof, report.directions.p_value
    );
    for c in &report.checks {
        println!(
            "{:<24} {:>12.5} {:<22} {}",
            c.name,
            c.value,
            c.limit.to_string(),
            if c.passed { "pass" } else { "FAIL" }
        );
    }
}
