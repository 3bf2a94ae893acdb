//! What the library refuses where data enters it, before anything runs: each case
//! is an input that used to run silently wrong, hang or write non-finite numbers.

use dem_sim::geometry::{BondParams, GeometryError};
use dem_sim::{
    Cadences, Condition, ConditionKind, InitialMotion, Material, Observation, Observer,
    PressureSchedule, Sample, Selector, Setup, SimError, Simulation, run, steps_for,
};
use nalgebra::Vector3;

fn sample() -> Sample {
    dem_fixtures::sphere(300, 0.01, 1)
}

fn condition(elements: Selector, kind: ConditionKind) -> Condition {
    Condition::new(elements, kind)
}

#[test]
fn two_conditions_may_not_impose_the_same_motion() {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.conditions = vec![
        condition(Selector::Ids(vec![3]), ConditionKind::Fixed),
        condition(
            Selector::All,
            ConditionKind::Velocity(Vector3::new(0.0, 0.0, 1e-3)),
        ),
    ];
    match Simulation::new(sample(), setup.clone()) {
        Err(SimError::Selection { index, message, .. }) => {
            assert_eq!(index, 1);
            assert!(message.contains("element 3"), "{message}");
            assert!(message.contains("translation"), "{message}");
        }
        other => panic!("{:?}", other.err()),
    }
    // Translation imposed on one set and rotation on the other is allowed, and so
    // are forces that add up on free elements.
    setup.loading.conditions = vec![
        condition(
            Selector::Ids(vec![3]),
            ConditionKind::Velocity(Vector3::x()),
        ),
        condition(Selector::All, ConditionKind::AngularVelocity(Vector3::z())),
        condition(Selector::Ids(vec![4]), ConditionKind::Force(Vector3::x())),
        condition(Selector::Ids(vec![4]), ConditionKind::Force(Vector3::y())),
    ];
    Simulation::new(sample(), setup.clone()).unwrap();
    // A torque on an element whose rotation is imposed would do nothing.
    setup.loading.conditions.push(condition(
        Selector::Ids(vec![9]),
        ConditionKind::Torque(Vector3::z()),
    ));
    let e = Simulation::new(sample(), setup).err().unwrap().to_string();
    assert!(
        e.contains("rotation is already imposed by condition 1"),
        "{e}"
    );
}

#[test]
fn an_initial_state_of_infinite_energy_is_refused() {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.initial = vec![InitialMotion {
        elements: Selector::All,
        velocity: Some(Vector3::new(1e300, 0.0, 0.0)),
        angular_velocity: None,
        orientation: None,
    }];
    let e = Simulation::new(sample(), setup).err().unwrap().to_string();
    assert!(e.contains("kinetic energy"), "{e}");
    // A pressure whose loads overflow, likewise.
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.pressure = Some(PressureSchedule::new(vec![[0.0, 1e300]]).unwrap());
    let e = Simulation::new(sample(), setup).err().unwrap().to_string();
    assert!(e.contains("an initial state of finite energy"), "{e}");
}

#[test]
fn a_material_out_of_the_sample_scale_is_refused_by_name() {
    for (m, name) in [
        (
            Material {
                density: 1e-300,
                ..Material::TABLE_I
            },
            "density",
        ),
        (
            Material {
                young: 1e-320,
                ..Material::TABLE_I
            },
            "young",
        ),
        (
            Material {
                skin: f64::NAN,
                ..Material::TABLE_I
            },
            "skin",
        ),
        (
            Material {
                skin: 0.0,
                ..Material::TABLE_I
            },
            "skin",
        ),
    ] {
        match Simulation::new(sample(), Setup::new(m)) {
            Err(SimError::Parameter(p)) => assert_eq!(p.name, name, "{p}"),
            other => panic!("{name}: {:?}", other.err()),
        }
    }
}

#[test]
fn step_counts_are_bounded() {
    assert_eq!(steps_for(1e-5, 1e-7).unwrap(), 100);
    assert_eq!(steps_for(1e-9, 1e-7).unwrap(), 1, "at least one step");
    let e = steps_for(1e-5, 1e-300).unwrap_err();
    assert!(e.allowed.contains("at most 1e12 steps"), "{e}");
    assert!(steps_for(1e300, 1e-300).is_err(), "an infinite count too");
    // The run loop itself refuses an end beyond the bound.
    struct Nothing;
    impl Observer for Nothing {
        type Error = String;
        fn series(&mut self, _: &mut Simulation, _: &Observation) -> Result<(), String> {
            Ok(())
        }
        fn frame(&mut self, _: &mut Simulation) -> Result<(), String> {
            Ok(())
        }
        fn checkpoint(&mut self, _: &mut Simulation) -> Result<(), String> {
            Ok(())
        }
    }
    let mut sim = Simulation::new(sample(), Setup::new(Material::TABLE_I)).unwrap();
    let every = Cadences {
        frame: 10,
        series: 10,
        checkpoint: 10,
    };
    assert!(run(&mut sim, u64::MAX, every, &mut Nothing, |_| true).is_err());
    assert_eq!(sim.step(), 0, "nothing ran");
}

#[test]
fn a_packing_stops_when_asked_and_every_listed_bond_has_a_length() {
    let stop = || false;
    match Sample::pack_until(
        &dem_fixtures::packing(300, 0.01),
        &BondParams::default(),
        stop,
    ) {
        Err(dem_sim::SampleError::Packing(GeometryError::Interrupted)) => {}
        other => panic!("{:?}", other.err()),
    }
    let at = |x: f64| Vector3::new(x, 0.0, 0.0);
    let e = Sample::listed(
        vec![at(0.0), at(0.0), at(0.002)],
        vec![1e-3; 3],
        vec![[0, 1], [1, 2]],
    )
    .unwrap_err();
    assert_eq!(
        e,
        dem_sim::SampleError::Coincident {
            bond: 0,
            i: 0,
            j: 1
        }
    );
}
