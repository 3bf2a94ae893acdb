//! Initial motion: a sample set moving rigidly stays unstrained (to the second
//! order of the rotation per step), keeps its momentum, angular momentum and
//! energy; an initial orientation creates the bonds in it, so it stresses nothing.

use dem_sim::geometry::{BondParams, Domain, PackingParams};
use dem_sim::{InitialMotion, Material, Sample, Selector, Setup, Simulation};
use nalgebra::{UnitQuaternion, Vector3};

fn sphere() -> Sample {
    let mut p = PackingParams::new(Domain::Sphere { diameter: 0.01 }, 400);
    p.force_tolerance = 1e-3;
    Sample::pack(&p, &BondParams::default()).unwrap()
}

#[test]
fn a_rigidly_moving_sample_stays_unstrained_and_conserves_momenta() {
    let sample = sphere();
    let (v, w) = (Vector3::new(3.0, -1.0, 0.5), Vector3::new(0.0, 0.0, 200.0));
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.initial =
        InitialMotion::rigid(&sample, &Selector::All, v, w, Vector3::zeros()).unwrap();
    let mut sim = Simulation::new(sample, setup).unwrap();
    let momenta = |sim: &Simulation| {
        let el = sim.elements();
        let (mut p, mut l) = (Vector3::zeros(), Vector3::zeros());
        for i in 0..el.len() {
            p += el.velocity[i] * el.mass[i];
            l += el.position[i].cross(&(el.velocity[i] * el.mass[i]))
                + el.angular_velocity[i] * el.inertia[i];
        }
        (p, l)
    };
    let (p0, l0) = momenta(&sim);
    let e0 = sim.energies().unwrap();
    assert!(e0.elastic < e0.floor && e0.kinetic > 0.0, "{e0:?}");
    sim.advance(500, |_| true).unwrap();
    let e = sim.energies().unwrap();
    let (p, l) = momenta(&sim);
    // 500 steps turn the sample by w t; straight drifts stretch it to second order.
    assert!(e.elastic < 1e-3 * e.kinetic, "{e:?}");
    assert!((p - p0).norm() < 1e-12 * p0.norm(), "{p} vs {p0}");
    assert!((l - l0).norm() < 1e-9 * l0.norm(), "{l} vs {l0}");
    assert!(e.relative_imbalance().abs() < 1e-6, "{e:?}");
    // The centre of mass moved by p0 / m t (v + w x its initial place).
    let el = sim.elements();
    let m: f64 = el.mass.iter().sum();
    let com = (0..el.len())
        .map(|i| el.position[i] * el.mass[i])
        .sum::<Vector3<f64>>()
        / m;
    let com0 = (0..el.len())
        .map(|i| sim.sample().positions()[i] * el.mass[i])
        .sum::<Vector3<f64>>()
        / m;
    let expected = p0 / m * sim.time();
    assert!(
        (com - com0 - expected).norm() < 1e-9 * expected.norm(),
        "{com} {com0}"
    );
}

#[test]
fn an_initial_orientation_stresses_nothing() {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.initial = vec![InitialMotion {
        elements: Selector::Ids((0..200).collect()),
        velocity: None,
        angular_velocity: None,
        orientation: Some(UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0)),
    }];
    let mut sim = Simulation::new(sphere(), setup).unwrap();
    sim.advance(100, |_| true).unwrap();
    let e = sim.energies().unwrap();
    assert!(e.elastic < e.floor && e.kinetic < e.floor, "{e:?}");
    let q = UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0);
    assert!(sim.elements().orientation[5].angle_to(&q) < 1e-12);
}
