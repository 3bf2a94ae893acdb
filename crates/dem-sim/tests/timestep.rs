//! The stable time step (docs/integration.md, "The time step"): the Lanczos estimate
//! against the dense spectrum of a small sample, and the run at the limit: stable
//! just below it, unstable just above, undamped and with viscous damping.

use dem_sim::bonds::linear_stiffness;
use dem_sim::integrate::{Elements, damped_critical};
use dem_sim::{
    Damping, InitialMotion, Material, Sample, Selector, Setup, SimError, Simulation, StepEstimate,
    TimeStep, spectral_estimate,
};
use nalgebra::{DMatrix, Vector3};

/// The largest eigenvalue of `M^-1/2 K M^-1/2`, assembled densely from every
/// beam's 12 x 12 stiffness.
fn dense_largest(sample: &Sample, el: &Elements) -> f64 {
    let bonds = sample.beams(&Material::TABLE_I).unwrap();
    let n = 6 * sample.len();
    let mut k = DMatrix::<f64>::zeros(n, n);
    for (&[i, j], s) in bonds.pairs.iter().zip(bonds.stiffness()) {
        let (i, j) = (i as usize, j as usize);
        let x = (el.position[j] - el.position[i]).normalize();
        let m = linear_stiffness(s, &x);
        let at = |b: usize| {
            if b < 2 {
                6 * i + 3 * b
            } else {
                6 * j + 3 * (b - 2)
            }
        };
        for r in 0..12 {
            for c in 0..12 {
                k[(at(r / 3) + r % 3, at(c / 3) + c % 3)] += m[(r, c)];
            }
        }
    }
    let scale: Vec<f64> = (0..n)
        .map(|d| {
            let e = d / 6;
            if d % 6 < 3 { el.mass[e] } else { el.inertia[e] }
                .sqrt()
                .recip()
        })
        .collect();
    let a = DMatrix::from_fn(n, n, |r, c| k[(r, c)] * scale[r] * scale[c]);
    a.symmetric_eigen().eigenvalues.max()
}

#[test]
fn lanczos_bounds_the_largest_eigenvalue_from_above_within_its_tolerance() {
    for seed in [1, 2, 3] {
        let sample = dem_fixtures::sphere(150, 0.01, seed);
        let el = Elements::spheres(
            sample.positions(),
            sample.radii(),
            Material::TABLE_I.density,
        );
        let bonds = sample.beams(&Material::TABLE_I).unwrap();
        let e = spectral_estimate(&bonds, &el).unwrap();
        let exact = dense_largest(&sample, &el);
        // The Ritz value is a Rayleigh quotient (never above), and the residual
        // bound holds once it has found the top of the spectrum; the tolerance
        // (1 %) caps the overestimate. Round-off in both: 1e-9.
        assert!(
            e.ritz <= exact * (1.0 + 1e-9),
            "seed {seed}: {e:?} {exact:e}"
        );
        assert!(
            e.upper() >= exact * (1.0 - 1e-9),
            "seed {seed}: {e:?} {exact:e}"
        );
        assert!(
            e.upper() <= exact * (1.0 + dem_sim::SPECTRAL_TOLERANCE + 1e-9),
            "seed {seed}: {e:?} {exact:e}"
        );
        assert!(e.steps < 60, "seed {seed}: {} products", e.steps);
    }
}

/// A 300-element sphere, one element kicked (every mode is excited), run `steps`
/// at `dt` forced, its energy balance checked every 100 steps as the runner does at
/// series rows; `Err` when it went unstable. (A rotational blow-up saturates, the
/// end rotations being read through a bounded measure, and is caught by the
/// balance, not by the kinematic checks.)
fn kicked_run(damping: Damping, dt: f64, steps: u64) -> Result<(), SimError> {
    let sample = dem_fixtures::sphere(300, 0.01, 7);
    let mut setup = Setup::new(Material::TABLE_I);
    setup.solver.damping = damping;
    setup.solver.time_step = TimeStep::Forced(dt);
    setup.loading.initial.push(InitialMotion {
        elements: Selector::Ids(vec![5]),
        velocity: Some(Vector3::new(1.0, 0.0, 0.0)),
        angular_velocity: Some(Vector3::new(0.0, 0.0, 100.0)),
        orientation: None,
    });
    let mut sim = Simulation::new(sample, setup)?;
    while sim.step() < steps {
        sim.advance(sim.step() + 100, |_| true)?;
        sim.check_balance(&sim.energies()?)?;
    }
    Ok(())
}

/// The undamped limit the default estimate gives for the kicked sample.
fn limit(damping: Damping) -> f64 {
    let sample = dem_fixtures::sphere(300, 0.01, 7);
    let mut setup = Setup::new(Material::TABLE_I);
    setup.solver.damping = damping;
    assert_eq!(setup.solver.estimate, StepEstimate::Lanczos);
    let sim = Simulation::new(sample, setup).unwrap();
    sim.stable_time_step().unwrap().critical
}

#[test]
fn the_estimated_limit_is_the_real_one_undamped() {
    let l = limit(Damping::None);
    // Below by the estimate's 0.5 % margin and a little more: stable for 4 000
    // steps. Above by 3 %: the top mode grows by 1.6 a step, and the run stops.
    kicked_run(Damping::None, 0.98 * l, 4000).expect("stable at 0.98 of the limit");
    kicked_run(Damping::None, 1.03 * l, 4000).expect_err("unstable at 1.03");
}

#[test]
fn viscous_damping_lowers_the_limit_as_the_two_by_two_analysis_says() {
    let undamped = limit(Damping::None);
    // The rate that puts c dt / 2 at 0.59 at the undamped limit, near the dip of the
    // bound (the damped limit is 0.91 of the undamped there).
    let rate = 2.0 * 0.59 / undamped;
    let damping = Damping::Viscous { rate };
    let l = limit(damping);
    assert_eq!(l, damped_critical(2.0 / undamped, damping));
    assert!(
        l < 0.93 * undamped && l > 0.9 * undamped,
        "{l:e} {undamped:e}"
    );
    kicked_run(damping, 0.98 * l, 4000).expect("stable at 0.98 of the damped limit");
    // Still below the undamped limit, so only the damping's bound stops it.
    kicked_run(damping, 1.04 * l, 4000).expect_err("unstable at 1.04");
}

#[test]
fn a_large_viscous_rate_sets_the_limit_alone() {
    // A rate of 1e8 /s used to pass at safety 0.5 of the undamped step and blow up
    // at step 3: c dt must stay below 4.
    let damping = Damping::Viscous { rate: 1e8 };
    let l = limit(damping);
    assert!(l < 4e-8 && l > 0.99 * 4e-8, "{l:e}");
    let sample = dem_fixtures::sphere(300, 0.01, 7);
    let mut setup = Setup::new(Material::TABLE_I);
    setup.solver.damping = damping;
    setup.loading.initial.push(InitialMotion {
        elements: Selector::Ids(vec![5]),
        velocity: Some(Vector3::new(1.0, 0.0, 0.0)),
        angular_velocity: None,
        orientation: None,
    });
    let mut sim = Simulation::new(sample, setup).unwrap();
    sim.advance(2000, |_| true)
        .expect("safety 0.5 of the damped limit");
    sim.check_balance(&sim.energies().unwrap()).unwrap();
    kicked_run(damping, 1.01 * l, 200).expect_err("c dt above 4");
}
