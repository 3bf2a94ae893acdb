//! The state as flat arrays in place: the same memory for the simulation's life,
//! in the documented order, and set between runs with everything that depends on
//! it brought up to the new state.

use dem_sim::{Damping, Material, PressureSchedule, Setup, Simulation, StatePart};

fn sim(pressure: bool) -> Simulation {
    let mut setup = Setup::new(Material::TABLE_I);
    if pressure {
        setup.loading.pressure =
            Some(PressureSchedule::new(vec![[0.0, 0.0], [2e-6, 5e8]]).unwrap());
        setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    }
    Simulation::new(dem_fixtures::sphere(300, 0.01, 3), setup).unwrap()
}

fn go(sim: &mut Simulation, steps: u64) {
    assert!(sim.advance(sim.step() + steps, |_| true).unwrap());
}

#[test]
fn the_arrays_stay_in_place_through_steps_restores_and_sets() {
    let mut s = sim(true);
    let addresses = |s: &Simulation| StatePart::ALL.map(|p| s.state(p).as_ptr());
    let at_start = addresses(&s);
    let ck = s.checkpoint();
    go(&mut s, 20);
    assert_eq!(addresses(&s), at_start, "after steps");
    s.restore(ck).unwrap();
    assert_eq!(addresses(&s), at_start, "after a restore");
    let v = s.state(StatePart::Velocity).to_vec();
    s.set_state(StatePart::Velocity, &v).unwrap();
    assert_eq!(addresses(&s), at_start, "after a set");
}

#[test]
fn the_arrays_are_the_elements_rows_orientations_scalar_last() {
    let mut s = sim(false);
    go(&mut s, 5);
    let n = s.elements().len();
    for part in StatePart::ALL {
        assert_eq!(s.state(part).len(), n * part.width(), "{part:?}");
    }
    let el = s.elements();
    let x = s.state(StatePart::Position);
    let q = s.state(StatePart::Orientation);
    for i in [0, n / 2, n - 1] {
        assert_eq!(&x[3 * i..3 * i + 3], el.position[i].as_slice());
        let o = el.orientation[i];
        assert_eq!(&q[4 * i..4 * i + 4], &[o.i, o.j, o.k, o.w]);
    }
}

/// Setting the state to what it is changes nothing of the run: the loads are
/// evaluated again exactly as the step had them, and no cache of the old state
/// (bond forces, elastic energy, the pressure's last volume) is used.
#[test]
fn setting_the_state_to_itself_leaves_the_run_bitwise_as_it_was() {
    let (mut a, mut b) = (sim(true), sim(true));
    go(&mut a, 40);
    go(&mut b, 40);
    for part in [
        StatePart::Position,
        StatePart::Orientation,
        StatePart::Velocity,
        StatePart::AngularVelocity,
    ] {
        let v = b.state(part).to_vec();
        b.set_state(part, &v).unwrap();
    }
    go(&mut a, 60);
    go(&mut b, 60);
    for part in StatePart::ALL {
        assert!(a.state(part) == b.state(part), "{part:?} differs");
    }
    let (ea, eb) = (a.energies().unwrap(), b.energies().unwrap());
    assert_eq!(ea.work(), eb.work());
    assert!(eb.relative_imbalance().abs() < 1e-3, "{eb:?}");
}

/// A uniform velocity given to a sample at rest moves it as a rigid body: no bond
/// is stretched (the loads stay zero to round-off), every element moves by
/// `v t`, and the energy balance, taken afresh at the new kinetic energy, holds.
#[test]
fn a_uniform_velocity_set_between_runs_translates_the_sample_rigidly() {
    let mut s = sim(false);
    let n = s.elements().len();
    let v = [0.3, -0.2, 0.1];
    let x0 = s.state(StatePart::Position).to_vec();
    s.set_state(StatePart::Velocity, &v.repeat(n)).unwrap();
    let mass: f64 = s.elements().mass.iter().sum();
    let e = s.energies().unwrap();
    let kinetic = 0.5 * mass * v.iter().map(|c| c * c).sum::<f64>();
    assert!((e.kinetic - kinetic).abs() < 1e-12 * kinetic, "{e:?}");
    assert!(e.relative_imbalance().abs() < 1e-12, "{e:?}");
    go(&mut s, 200);
    let t = s.time();
    let x = s.state(StatePart::Position);
    let scale = 0.01;
    for (k, (a, b)) in x.iter().zip(&x0).enumerate() {
        assert!(
            (a - b - v[k % 3] * t).abs() < 1e-12 * scale,
            "coordinate {k}: moved {} for {}",
            a - b,
            v[k % 3] * t
        );
    }
    let e = s.energies().unwrap();
    assert!(e.relative_imbalance().abs() < 1e-9, "{e:?}");
    s.check_balance(&e).unwrap();
}

/// A rigid translation of the positions leaves every load as it was (the beams
/// and the pressure see only relative positions), and is a change of state, not
/// of energy.
#[test]
fn translated_positions_give_the_same_loads() {
    let mut s = sim(true);
    go(&mut s, 50);
    let f0 = s.state(StatePart::Force).to_vec();
    let held0 = s.energies().unwrap().elastic;
    let x: Vec<f64> = s
        .state(StatePart::Position)
        .iter()
        .map(|x| x + 0.02)
        .collect();
    s.set_state(StatePart::Position, &x).unwrap();
    // Round-off of positions 2.5 times larger than the sample, on strains of 1e-4.
    let scale = f0.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    assert!(scale > 0.0);
    for (a, b) in s.state(StatePart::Force).iter().zip(&f0) {
        assert!((a - b).abs() <= 1e-6 * scale, "{a} {b}");
    }
    let e = s.energies().unwrap();
    assert!(
        (e.elastic - held0).abs() <= 1e-6 * held0,
        "{} {held0}",
        e.elastic
    );
    s.check_balance(&e).unwrap();
    go(&mut s, 50);
    s.check_balance(&s.energies().unwrap()).unwrap();
}

#[test]
fn a_bad_state_is_refused_and_nothing_changes() {
    let mut s = sim(false);
    let n = s.elements().len();
    let before: Vec<Vec<f64>> = StatePart::ALL.map(|p| s.state(p).to_vec()).into();
    let cases: Vec<(StatePart, Vec<f64>, &str)> = vec![
        (
            StatePart::Position,
            vec![0.0; 3 * n - 1],
            "values, one row per element",
        ),
        (
            StatePart::Velocity,
            {
                let mut v = vec![0.0; 3 * n];
                v[7] = f64::NAN;
                v
            },
            "element 2",
        ),
        (
            StatePart::Orientation,
            [0.0, 0.0, 0.0, 2.0].repeat(n),
            "unit quaternions x, y, z, w",
        ),
        (
            StatePart::Force,
            vec![0.0; 3 * n],
            "the loads follow from them",
        ),
    ];
    for (part, values, says) in cases {
        let e = s.set_state(part, &values).unwrap_err().to_string();
        assert!(e.contains(part.name()) && e.contains(says), "{part:?}: {e}");
    }
    let after: Vec<Vec<f64>> = StatePart::ALL.map(|p| s.state(p).to_vec()).into();
    assert_eq!(before, after);
}
