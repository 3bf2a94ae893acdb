//! Hydrostatic pressure on specimens of every shape the packer makes: the membrane
//! loads every surface element in proportion to its share, so a cube and a
//! cylinder take 10 GPa (with a convex hull of centres, an 80 mm cube of 20 000
//! elements went unstable at 0.7 GPa, a cylinder at 3.9 GPa: a few elements
//! carried the whole face), keep their energy balance, and compress by the
//! material's bulk modulus.

use dem_sim::geometry::{BondParams, Domain, PackingParams};
use dem_sim::{Damping, Material, PressureSchedule, Sample, Setup, Simulation};

fn specimen(domain: Domain, n: usize) -> Sample {
    let mut p = PackingParams::new(domain, n);
    p.force_tolerance = 1e-3;
    p.seed = 3;
    Sample::pack(&p, &BondParams::default()).unwrap()
}

/// Ramps the pressure to `peak` over 40 wave transits and holds it, damped; returns
/// the secant bulk modulus `P / (-dV/V)` at the end and the largest imbalance.
fn load(sample: Sample, peak: f64) -> (f64, f64) {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    // About 5 us per wave transit of these 10 mm specimens.
    setup.loading.pressure =
        Some(PressureSchedule::new(vec![[0.0, 0.0], [2e-4, peak], [2.5e-4, peak]]).unwrap());
    let mut sim = Simulation::new(sample, setup).unwrap();
    let steps = (2.5e-4 / sim.dt()).ceil() as u64;
    let mut worst: f64 = 0.0;
    while sim.step() < steps {
        sim.advance((sim.step() + 200).min(steps), |_| true)
            .unwrap();
        worst = worst.max(sim.energies().unwrap().relative_imbalance().abs());
    }
    let p = sim.observe().unwrap().pressure.unwrap();
    (p.pressure / -p.volume_change, worst)
}

#[test]
fn a_cube_and_a_cylinder_take_ten_gigapascals() {
    // Table I's beams on these packings: E_M 73.9 GPa and nu_M 0.179 (the shipped
    // calibration's fits at r_tilde 0.6, docs/calibration.md), K = 38.9 GPa.
    let k = 73.9e9 / (3.0 * (1.0 - 2.0 * 0.179));
    let secants = [
        Domain::Box {
            lengths: [0.01, 0.01, 0.01],
        },
        Domain::Cylinder {
            diameter: 0.01,
            height: 0.0125,
        },
    ]
    .map(|domain| {
        let (secant, worst) = load(specimen(domain, 3000), 1e10);
        eprintln!(
            "{domain:?}: secant K {secant:.4e} ({:+.1} %), worst imbalance {worst:.1e}",
            (secant / k - 1.0) * 100.0
        );
        assert!(worst < 0.01, "{domain:?}: imbalance {worst:e}");
        secant
    });
    // The secant at 10 GPa (a 22 % volume change) is above the linear K: the
    // beams stiffen in compression (+2.6 % at 1 GPa on the accuracy study's
    // sphere, docs/accuracy.md, so about +25 % here), by the same for any shape:
    // the bulk modulus is the material's, the shape enters through nothing else.
    for (secant, shape) in secants.iter().zip(["cube", "cylinder"]) {
        assert!(
            (1.0..1.4).contains(&(secant / k)),
            "{shape}: secant K {secant:e} against the linear {k:e}"
        );
    }
    let spread = secants[0] / secants[1] - 1.0;
    assert!(spread.abs() < 0.03, "cube against cylinder: {spread:+e}");
}
