//! The shipped calibration (data/calibration/default.toml, made on 10 000-element
//! boxes, seeds 1-3) on samples it never saw: other shapes, sizes and seeds. At the
//! parameters it resolves for Table I's silica (E_M 72 GPa, nu_M 0.17), the bulk
//! reading of a uniaxial test must give those moduli back within 2 % and 0.01
//! (the goal; the seed-to-seed spread at 10 000 elements is about 1 %). Measured
//! 2026-12-17: the x-stretched 4 000-element box 73.12 GPa and 0.168, the 6 000
//! cylinder 72.71 GPa and 0.170, the 6 000 sphere K 38.00 GPa against 36.36
//! (docs/calibration.md).

use dem_cli::calibration::default_moduli_calibration;
use dem_sim::geometry::{BondParams, Domain, PackingParams};
use dem_sim::uniaxial::{Uniaxial, UniaxialTest};
use dem_sim::{Material, Sample};

const TARGET: (f64, f64) = (72e9, 0.17);

/// Table I's silica through the shipped calibration.
fn calibrated() -> Material {
    let cal = default_moduli_calibration();
    let (r_tilde, young) = cal.calibration.resolve(TARGET.0, TARGET.1).unwrap();
    Material {
        young,
        r_tilde,
        ..Material::TABLE_I
    }
}

fn check(domain: Domain, n: usize, seed: u64, axis: usize) {
    let material = calibrated();
    let mut p = PackingParams::new(domain, n);
    p.seed = seed;
    let sample = Sample::pack(&p, &BondParams::default()).unwrap();
    let test = UniaxialTest::of_domain(&domain, axis).unwrap();
    let r = Uniaxial::new(&sample, &test)
        .unwrap()
        .run(&sample, &material)
        .unwrap()
        .bulk;
    let what = format!("{domain:?}, {n} elements, seed {seed}, axis {axis}");
    assert!(
        (r.young / TARGET.0 - 1.0).abs() < 0.02,
        "{what}: E_M {:.4e} against {:.4e}",
        r.young,
        TARGET.0
    );
    assert!(
        (r.poisson - TARGET.1).abs() < 0.01,
        "{what}: nu_M {:.4} against {}",
        r.poisson,
        TARGET.1
    );
}

#[test]
fn a_cylinder_of_another_size_and_seed_has_the_calibrated_moduli() {
    let cylinder = Domain::Cylinder {
        diameter: 0.012,
        height: 0.024,
    };
    check(cylinder, 6000, 7, 2);
}

#[test]
fn a_smaller_box_stretched_across_has_the_calibrated_moduli() {
    // A cube, stretched along x: neither the calibration's prism nor its axis.
    let cube = Domain::Box {
        lengths: [0.015, 0.012, 0.012],
    };
    check(cube, 4000, 8, 0);
}

#[test]
fn a_sphere_under_pressure_has_the_calibrated_bulk_modulus() {
    // A sphere has no prism to stretch: under a uniform pressure on its surface it
    // compresses by K = E_M / (3 (1 - 2 nu_M)). Read as the calibration reads its
    // bulk moduli, on the interior elements (deeper than one mean diameter), the
    // affine strain fit gives K = -p / tr(epsilon). Within the goal's 2 % in E_M
    // and 0.01 in nu_M, K must lie in [0.98 E / (3 (1 - 2 (nu - 0.01))), 1.02 E /
    // (3 (1 - 2 (nu + 0.01)))], and the strain must be isotropic.
    use dem_sim::statics::{DOFS, Statics, determinate_supports};
    use nalgebra::Vector3;
    let material = calibrated();
    let mut p = PackingParams::new(Domain::Sphere { diameter: 0.02 }, 6000);
    p.seed = 12;
    let sample = Sample::pack(&p, &BondParams::default()).unwrap();
    let x = sample.positions();
    let beams = sample.beams(&material).unwrap();
    let supports = determinate_supports(x);
    let statics = Statics::new(x, sample.pairs(), &supports).unwrap();
    let pressure = 1e6;
    let surface = dem_sim::geometry::Surface::of_specimen(x, sample.radii()).unwrap();
    let mut f = vec![Vector3::zeros(); x.len()];
    surface.add_pressure_forces(x, pressure, &mut Default::default(), &mut f);
    let mut forces = vec![0.0; DOFS * x.len()];
    for (i, f) in f.iter().enumerate() {
        forces[DOFS * i..DOFS * i + 3].copy_from_slice(f.as_slice());
    }
    let s = statics
        .solve(beams.stiffness(), &vec![0.0; supports.len()], &forces)
        .unwrap();
    let interior: Vec<u32> = (0..x.len() as u32)
        .filter(|&i| !sample.boundary()[i as usize])
        .collect();
    let (strain, misfit) = dem_sim::fit_strain(x, |i| s.displacement[i], &interior).unwrap();
    let bulk = -pressure / strain.trace();
    let (e, nu) = TARGET;
    let band = [
        0.98 * e / (3.0 * (1.0 - 2.0 * (nu - 0.01))),
        1.02 * e / (3.0 * (1.0 - 2.0 * (nu + 0.01))),
    ];
    eprintln!(
        "sphere: interior K {bulk:.4e} ({:+.2} % of 36.36 GPa)",
        (bulk / 36.364e9 - 1.0) * 100.0
    );
    assert!(
        bulk > band[0] && bulk < band[1],
        "K {bulk:.4e} outside [{:.4e}, {:.4e}] (misfit {misfit:.2e})",
        band[0],
        band[1]
    );
    let mean = strain.trace() / 3.0;
    let deviator = (strain - nalgebra::Matrix3::identity() * mean).norm();
    assert!(
        deviator < 0.02 * mean.abs(),
        "isotropic: deviator {deviator:e} of {mean:e}"
    );
}
