//! The energy balance (docs/model.md, "Energies"): velocity Verlet with the work
//! summed by the trapezoid rule balances exactly for linear loads once the last
//! half kick is taken out, so an elastic run stays balanced to the nonlinearity
//! of the beams (far below 1 %); damping is accounted kick by kick; an unstable
//! run breaks the balance and stops on it.

use dem_sim::geometry::{BondParams, Domain, PackingParams};
use dem_sim::{
    Cadences, Damping, Material, Observation, Observer, PressureSchedule, Sample, Setup, SimError,
    Simulation, TimeStep, run,
};

fn sphere(n: usize) -> Sample {
    let mut p = PackingParams::new(Domain::Sphere { diameter: 0.01 }, n);
    p.force_tolerance = 1e-3;
    p.seed = 4;
    Sample::pack(&p, &BondParams::default()).unwrap()
}

fn pressure_ramp(damping: Damping) -> Setup {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.pressure = Some(PressureSchedule::new(vec![[0.0, 0.0], [4e-6, 5e8]]).unwrap());
    setup.solver.damping = damping;
    setup
}

/// The largest relative imbalance over the steps to `steps`, every `every`.
fn worst(sim: &mut Simulation, steps: u64, every: u64) -> f64 {
    let mut worst: f64 = 0.0;
    while sim.step() < steps {
        sim.advance(sim.step() + every, |_| true).unwrap();
        worst = worst.max(sim.energies().unwrap().relative_imbalance().abs());
    }
    worst
}

#[test]
fn an_undamped_elastic_run_balances_to_far_below_one_percent() {
    // Safety 0.5 (the default); 2000 steps of the ramp reach ~0.25 GPa.
    let mut sim = Simulation::new(sphere(500), pressure_ramp(Damping::None)).unwrap();
    let w = worst(&mut sim, 2000, 10);
    let e = sim.energies().unwrap();
    assert!(
        e.pressure_work > 0.0 && e.elastic > 0.5 * e.pressure_work,
        "{e:?}"
    );
    // Measured 1.8e-6: the beams' nonlinearity (rotation measure, shear lever).
    assert!(w < 1e-4, "worst relative imbalance {w:e}");
}

#[test]
fn damping_is_accounted_kick_by_kick() {
    for damping in [
        Damping::LocalNonViscous { coefficient: 0.7 },
        Damping::Viscous { rate: 2e5 },
    ] {
        let mut sim = Simulation::new(sphere(500), pressure_ramp(damping)).unwrap();
        let w = worst(&mut sim, 1000, 1);
        let e = sim.energies().unwrap();
        assert!(e.dissipated > 0.01 * e.work(), "{damping:?}: {e:?}");
        assert!(w < 1e-4, "{damping:?}: worst relative imbalance {w:e}");
    }
}

#[test]
fn imposed_motions_and_applied_loads_do_the_work() {
    use dem_sim::{Condition, ConditionKind, Selector};
    use nalgebra::Vector3;
    let mut setup = Setup::new(Material::TABLE_I);
    let half = |sign: f64| Selector::HalfSpace {
        point: Vector3::new(0.0, 0.0, sign * 3e-3),
        normal: Vector3::new(0.0, 0.0, sign),
    };
    setup.loading.conditions = vec![
        Condition::new(half(-1.0), ConditionKind::Fixed),
        Condition::new(
            half(1.0),
            ConditionKind::Velocity(Vector3::new(0.0, 0.0, 0.05)),
        ),
        Condition::new(
            Selector::Ids(vec![0, 1, 2]),
            ConditionKind::Force(Vector3::new(1e2, 0.0, 0.0)),
        ),
    ];
    let mut sim = Simulation::new(sphere(500), setup).unwrap();
    let w = worst(&mut sim, 1000, 10);
    let e = sim.energies().unwrap();
    assert!(e.load_work > 0.0 && e.elastic > 0.0, "{e:?}");
    assert!(w < 1e-3, "worst relative imbalance {w:e}");
}

#[test]
fn ramped_motions_on_some_axes_and_ramped_totals_do_the_work() {
    use dem_sim::{Condition, ConditionKind, Ramp, Selector, Share};
    use nalgebra::Vector3;
    let half = |sign: f64| Selector::HalfSpace {
        point: Vector3::new(0.0, 0.0, sign * 3e-3),
        normal: Vector3::new(0.0, 0.0, sign),
    };
    let ramp = Ramp::new(vec![[0.0, 0.0], [2e-6, 1.0]]).unwrap();
    for damping in [Damping::None, Damping::LocalNonViscous { coefficient: 0.7 }] {
        let mut setup = Setup::new(Material::TABLE_I);
        setup.solver.damping = damping;
        let mut pull = Condition::new(
            half(1.0),
            ConditionKind::Displacement(Vector3::new(0.0, 0.0, 1e-7)),
        );
        pull.axes = [false, false, true];
        pull.ramp = Some(ramp.clone());
        let mut hold = Condition::new(half(-1.0), ConditionKind::Velocity(Vector3::zeros()));
        hold.axes = [false, false, true];
        // A slab through the middle: the line through the centre of mass crosses it.
        let slab = Selector::Box {
            min: Vector3::new(-1.0, -1.0, -1e-3),
            max: Vector3::new(1.0, 1.0, 1e-3),
        };
        let mut side = Condition::new(slab, ConditionKind::Force(Vector3::new(50.0, 0.0, 0.0)));
        side.share = Share::Total { about: None };
        side.ramp = Some(ramp.clone());
        // The ramped spin of one element: its imposed kinetic energy changes.
        let mut spin = Condition::new(
            Selector::Ids(vec![250]),
            ConditionKind::AngularVelocity(Vector3::new(0.0, 0.0, 30.0)),
        );
        spin.ramp = Some(ramp.clone());
        setup.loading.conditions = vec![hold, pull, side, spin];
        let mut sim = Simulation::new(sphere(500), setup).unwrap();
        let w = worst(&mut sim, 1000, 10);
        let e = sim.energies().unwrap();
        assert!(e.load_work > 0.0 && e.elastic > 0.0, "{damping:?}: {e:?}");
        assert!(w < 1e-3, "{damping:?}: worst relative imbalance {w:e}");
    }
}

/// Counts outputs; fails nothing.
struct Count(usize);
impl Observer for Count {
    type Error = std::convert::Infallible;
    fn series(&mut self, _: &mut Simulation, _: &Observation) -> Result<(), Self::Error> {
        self.0 += 1;
        Ok(())
    }
    fn frame(&mut self, _: &mut Simulation) -> Result<(), Self::Error> {
        Ok(())
    }
    fn checkpoint(&mut self, _: &mut Simulation) -> Result<(), Self::Error> {
        Ok(())
    }
}

#[test]
fn an_unstable_forced_run_stops_on_the_balance_before_an_output() {
    let probe = Simulation::new(sphere(500), pressure_ramp(Damping::None)).unwrap();
    let critical = probe.stable_time_step().unwrap().critical;
    let mut setup = pressure_ramp(Damping::None);
    // Velocity Verlet is unstable above the limit of the stiffest mode; the
    // estimate is that limit to 0.5 %, so 10 % above it grows slowly enough for
    // the balance to see it before a state overflows.
    setup.solver.time_step = TimeStep::Forced(1.1 * critical);
    let mut sim = Simulation::new(sphere(500), setup).unwrap();
    assert!(sim.forced());
    let every = Cadences {
        frame: 10,
        series: 10,
        checkpoint: 10,
    };
    let mut outputs = Count(0);
    let err = run(&mut sim, 100_000, every, &mut outputs, |_| true).unwrap_err();
    match err {
        dem_sim::RunError::Simulation(SimError::EnergyBalance { relative, step, .. }) => {
            assert!(relative.abs() > 0.05, "{relative}");
            // Every output written before was balanced within the tolerance.
            assert_eq!(outputs.0 as u64, step / 10, "outputs up to step {step}");
        }
        other => panic!("expected an energy imbalance, got {other}"),
    }
}
