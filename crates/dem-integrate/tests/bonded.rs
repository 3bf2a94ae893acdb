//! A bonded silica sample under the integrator: time-step bound against the exact
//! limit, stability inside it, detection outside it, extreme cases, thread counts.

mod common;

use common::{shake, silica_sample};
use dem_bonds::{BeamBonds, BeamSection};
use dem_integrate::{
    Condition, ConditionKind, Damping, Elements, ForceField, Instability, Integrator,
    RotationScheme, stable_time_step,
};
use nalgebra::{DMatrix, SymmetricEigen, UnitQuaternion, Vector3};

/// The exact Verlet limit 2 / w_max of two bonded elements, from the eigenvalues of
/// the mass-normalised stiffness (finite differences of the beam loads).
fn exact_critical_two_elements() -> (f64, f64) {
    let x = [Vector3::zeros(), Vector3::new(2.0e-3, 0.3e-3, -0.2e-3)];
    let radii = [1.0e-3, 1.2e-3];
    let mut el = Elements::spheres(&x, &radii, 2200.0 / 0.68);
    let l = (x[1] - x[0]).norm();
    let sections = vec![BeamSection::new(l, radii[0], radii[1], 0.6, 129e9, 0.3)];
    let bonds = BeamBonds::create(&[[0, 1]], sections, &el.position, &el.orientation).unwrap();
    let mut field = common::BeamField::new(bonds, 2, false);
    let mut k = DMatrix::<f64>::zeros(12, 12);
    let inertia = |d: usize| {
        if d % 6 < 3 {
            el.mass[d / 6]
        } else {
            el.inertia[d / 6]
        }
    };
    let loads = |el: &Elements, field: &mut common::BeamField| {
        let (mut f, mut t) = (vec![Vector3::zeros(); 2], vec![Vector3::zeros(); 2]);
        field.loads(0, 0.0, el, &mut f, &mut t).unwrap();
        let mut g = [0.0; 12];
        for e in 0..2 {
            for a in 0..3 {
                g[6 * e + a] = f[e][a];
                g[6 * e + 3 + a] = t[e][a];
            }
        }
        g
    };
    for d in 0..12 {
        let h = if d % 6 < 3 { 1e-10 } else { 1e-7 };
        let mut col = [[0.0; 12]; 2];
        for (s, sign) in [1.0, -1.0].iter().enumerate() {
            let mut e2 = el.clone();
            let (node, a) = (d / 6, d % 6);
            if a < 3 {
                e2.position[node][a] += sign * h;
            } else {
                let mut w = Vector3::zeros();
                w[a - 3] = sign * h;
                e2.orientation[node] = UnitQuaternion::from_scaled_axis(w) * e2.orientation[node];
            }
            col[s] = loads(&e2, &mut field);
        }
        for r in 0..12 {
            k[(r, d)] = -(col[0][r] - col[1][r]) / (2.0 * h) / (inertia(r) * inertia(d)).sqrt();
        }
    }
    let k = (&k + k.transpose()) * 0.5;
    let lambda = SymmetricEigen::new(k).eigenvalues.max();
    let stiff = field.stiffnesses();
    el.force.clear();
    let bound = stable_time_step(&el.mass, &el.inertia, &stiff).unwrap();
    (2.0 / lambda.sqrt(), bound.critical)
}

#[test]
fn time_step_bound_is_below_the_exact_limit_and_close_to_it() {
    let (exact, bound) = exact_critical_two_elements();
    assert!(
        bound <= exact,
        "bound {bound:e} must not exceed the exact limit {exact:e}"
    );
    assert!(
        bound >= 0.3 * exact,
        "bound {bound:e} too pessimistic against {exact:e}"
    );
}

/// Runs `steps` steps from a shaken sample; returns the largest relative deviation
/// of the total energy from its initial value in the first and in the second half.
/// One thread: the sample is tiny, and thread hand-offs would cost more than it.
fn energy_excursion(
    dt_fraction: f64,
    steps: usize,
    scheme: RotationScheme,
) -> Result<(f64, f64), Instability> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| {
        let (mut el, mut field) = silica_sample(90, 0.004);
        shake(&mut el, 1e-3, 1.0);
        let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
        let mut it = Integrator::new(dt_fraction * stable.critical, scheme);
        let (et, er) = el.kinetic_energy();
        let e0 = et + er + field.elastic_energy(&el).unwrap();
        it.energy_ceiling = Some(1e3 * e0);
        it.initialize(&mut el, &mut field)?;
        let mut worst = (0.0f64, 0.0f64);
        for s in 0..steps {
            it.step(&mut el, &mut field)?;
            if s % 100 == 0 {
                let (et, er) = el.kinetic_energy();
                let dev = ((et + er + field.elastic_energy(&el).unwrap()) - e0).abs() / e0;
                if s < steps / 2 {
                    worst.0 = worst.0.max(dev);
                } else {
                    worst.1 = worst.1.max(dev);
                }
            }
        }
        Ok(worst)
    })
}

#[test]
fn runs_at_half_and_nine_tenths_of_the_bound_stay_bounded_for_1e5_steps() {
    for scheme in [
        RotationScheme::ExponentialMap,
        RotationScheme::QuaternionVerlet,
    ] {
        for fraction in [0.5, 0.9] {
            let (early, late) = energy_excursion(fraction, 100_000, scheme).unwrap();
            // Verlet conserves a shadow energy: the excursion is bounded, of order
            // (w dt)^2, and does not grow from the first half to the second.
            assert!(
                early < 0.2 && late < 0.2,
                "{scheme:?} at {fraction}: excursions {early}, {late}"
            );
            assert!(
                late < 1.5 * early + 1e-3,
                "{scheme:?} at {fraction}: energy drifts ({early} then {late})"
            );
        }
    }
}

#[test]
fn above_the_bound_is_refused_and_far_above_is_stopped() {
    let (mut el, mut field) = silica_sample(90, 0.004);
    let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
    let refused = Integrator::checked(
        1.01 * 0.9 * stable.critical,
        RotationScheme::default(),
        &stable,
        0.9,
        false,
    )
    .unwrap_err();
    assert!(
        refused.to_string().contains("exceeds the stable limit"),
        "{refused}"
    );
    // Forced at 4 times the bound the run blows up and is stopped with a diagnostic.
    let mut it = Integrator::checked(
        4.0 * stable.critical,
        RotationScheme::default(),
        &stable,
        0.9,
        true,
    )
    .unwrap();
    shake(&mut el, 1e-3, 1.0);
    let (et, er) = el.kinetic_energy();
    it.energy_ceiling = Some(1e3 * (et + er));
    it.initialize(&mut el, &mut field).unwrap();
    let err = (0..100_000)
        .find_map(|_| it.step(&mut el, &mut field).err())
        .expect("must go unstable");
    match err {
        Instability::Runaway { step, .. }
        | Instability::NotFinite { step, .. }
        | Instability::TooFast { step, .. }
        | Instability::Spinning { step, .. } => {
            assert!(step > 0)
        }
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn local_damping_brings_a_vibrating_sample_to_rest() {
    let (mut el, mut field) = silica_sample(200, 0.006);
    shake(&mut el, 1e-2, 10.0);
    let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
    let mut it = Integrator::new(0.5 * stable.critical, RotationScheme::default());
    it.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    it.initialize(&mut el, &mut field).unwrap();
    let (a, b) = el.kinetic_energy();
    for _ in 0..5000 {
        it.step(&mut el, &mut field).unwrap();
    }
    let (c, d) = el.kinetic_energy();
    assert!(
        c + d < 1e-6 * (a + b),
        "kinetic energy {} of {}",
        c + d,
        a + b
    );
}

#[test]
fn extreme_cases_keep_invariants() {
    // chi 0.5, r_tilde 1.0, E 1 TPa, bonds compressed by 20 %, spins beyond 90 degrees.
    let (mut el, field) = common::silica_sample_chi(400, 0.006, 0.5);
    let sections: Vec<BeamSection> = field
        .bonds()
        .sections()
        .iter()
        .map(|s| BeamSection {
            young: 1e12,
            radius: s.radius / 0.6,
            ..*s
        })
        .collect();
    let bonds = BeamBonds::create(
        &field.bonds().pairs,
        sections,
        &el.position,
        &el.orientation,
    )
    .unwrap();
    let mut field = common::BeamField::new(bonds, el.len(), false);
    for (k, (p, q)) in el
        .position
        .iter_mut()
        .zip(el.orientation.iter_mut())
        .enumerate()
    {
        *p *= 0.8;
        *q = UnitQuaternion::from_scaled_axis(
            Vector3::new(1.0, (k % 7) as f64, 0.5).normalize() * 2.0,
        );
    }
    let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
    // Releasing end rotations of about 2 rad spins an element at about 2 rad times
    // the critical step's fraction, per step: 0.1 keeps it below MAX_TURN (at 0.5
    // the run stops, rightly, as unresolved: the rotation guard's case).
    let mut it = Integrator::new(0.1 * stable.critical, RotationScheme::default());
    it.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    it.initialize(&mut el, &mut field).unwrap();
    for _ in 0..500 {
        it.step(&mut el, &mut field).unwrap();
        let total: Vector3<f64> = el.force.iter().sum();
        let scale: f64 = el.force.iter().map(|f| f.norm()).sum();
        assert!(
            total.norm() <= 1e-10 * scale.max(f64::MIN_POSITIVE),
            "net force {total}"
        );
    }
}

fn same_bits(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(u, v)| {
            u.iter()
                .zip(v.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        })
}

fn same_quaternions(a: &[UnitQuaternion<f64>], b: &[UnitQuaternion<f64>]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(u, v)| {
            u.coords
                .iter()
                .zip(v.coords.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        })
}

/// Both rotation schemes: (scheme, elements, spin in rad/s, steps). The exponential
/// map's spin is large enough for its series to matter in every digit.
#[test]
fn steps_are_bitwise_identical_on_one_and_two_threads() {
    for (scheme, n, spin, steps) in [
        (RotationScheme::QuaternionVerlet, 6000, 1.0, 50),
        (RotationScheme::ExponentialMap, 9000, 1e3, 30),
    ] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let (mut el, mut field) = silica_sample(n, 0.02);
                shake(&mut el, 1e-3, spin);
                let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
                let mut it = Integrator::new(0.5 * stable.critical, scheme);
                it.initialize(&mut el, &mut field).unwrap();
                for _ in 0..steps {
                    it.step(&mut el, &mut field).unwrap();
                }
                el
            })
        };
        let (a, b) = (run(1), run(2));
        assert_same_state(&a, &b, scheme);
    }
}

/// Positions, velocities, angular velocities and orientations, bit for bit.
fn assert_same_state(a: &Elements, b: &Elements, scheme: RotationScheme) {
    assert!(same_bits(&a.position, &b.position), "{scheme:?}");
    assert!(same_bits(&a.velocity, &b.velocity), "{scheme:?}");
    assert!(
        same_bits(&a.angular_velocity, &b.angular_velocity),
        "{scheme:?}"
    );
    assert!(
        same_quaternions(&a.orientation, &b.orientation),
        "{scheme:?}"
    );
}

/// `advance` over many steps gives `step` after `step`, bit for bit: a sample of
/// three parallel parts, kinematic conditions that overlap (a later one wins on
/// what it imposes), a force condition, local damping, the energy check, both
/// rotation schemes. Stopped by `go_on`, it ends on a whole step and resumes.
#[test]
fn advance_is_step_after_step_bit_for_bit() {
    for scheme in [
        RotationScheme::QuaternionVerlet,
        RotationScheme::ExponentialMap,
    ] {
        let setup = || {
            let (mut el, mut field) = silica_sample(9000, 0.02);
            shake(&mut el, 1e-3, 10.0);
            let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
            let mut it = Integrator::new(0.5 * stable.critical, scheme);
            it.damping = Damping::LocalNonViscous { coefficient: 0.3 };
            it.conditions = vec![
                Condition::new((0..300).collect(), ConditionKind::Fixed),
                Condition::new(
                    (200..500).collect(),
                    ConditionKind::Velocity(Vector3::new(1e-3, 0.0, 0.0)),
                ),
                Condition::new(
                    (4000..4600).step_by(3).collect(),
                    ConditionKind::AngularVelocity(Vector3::new(0.0, 0.0, 5.0)),
                ),
                Condition::new(
                    (8900..9000).collect(),
                    ConditionKind::Force(Vector3::new(0.0, 0.0, 1e-3)),
                ),
            ];
            let (et, er) = el.kinetic_energy();
            it.energy_ceiling = Some(1e6 * (et + er));
            it.initialize(&mut el, &mut field).unwrap();
            (el, field, it)
        };
        let (mut a, mut fa, mut ia) = setup();
        let x0 = a.position.clone();
        for _ in 0..40 {
            ia.step(&mut a, &mut fa).unwrap();
        }
        let (mut b, mut fb, mut ib) = setup();
        assert!(!ib.advance(&mut b, &mut fb, 40, |s| s < 17).unwrap());
        assert_eq!(ib.step, 17);
        assert!(ib.advance(&mut b, &mut fb, 40, |_| true).unwrap());
        assert_eq!(ib.step, 40);
        assert_same_state(&a, &b, scheme);
        // The conditions held: fixed, then the later velocity on 200..300 (still
        // without rotation), the spin, and everything else moved.
        assert_eq!(&b.position[..200], &x0[..200]);
        assert!(
            b.velocity[200..500]
                .iter()
                .all(|v| *v == Vector3::new(1e-3, 0.0, 0.0))
        );
        assert!(
            b.angular_velocity[..300]
                .iter()
                .all(|w| *w == Vector3::zeros())
        );
        assert!(
            b.angular_velocity[4000..4600]
                .iter()
                .step_by(3)
                .all(|w| w.z == 5.0)
        );
        assert!((500..9000).all(|i| b.position[i] != x0[i]));
    }
}

/// A run driven unstable (four times the stable step) stops at the same step, on
/// the same element, with the same figures, stepped one step at a time or
/// advanced in one call: by the energy ceiling, and without it by the check of
/// each element.
#[test]
fn advance_stops_an_unstable_run_as_step_does() {
    for ceiling in [true, false] {
        let setup = || {
            let (mut el, mut field) = silica_sample(5000, 0.02);
            shake(&mut el, 1e-3, 1.0);
            let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
            let mut it = Integrator::new(4.0 * stable.critical, RotationScheme::default());
            let (et, er) = el.kinetic_energy();
            it.energy_ceiling = ceiling.then_some(1e3 * (et + er));
            it.initialize(&mut el, &mut field).unwrap();
            (el, field, it)
        };
        let (mut a, mut fa, mut ia) = setup();
        let stepped = (0..100_000)
            .find_map(|_| ia.step(&mut a, &mut fa).err())
            .expect("must go unstable");
        let (mut b, mut fb, mut ib) = setup();
        let advanced = ib.advance(&mut b, &mut fb, 100_000, |_| true).unwrap_err();
        assert_eq!(stepped, advanced);
        match stepped {
            Instability::Runaway { step, .. } => assert!(ceiling && step > 1),
            Instability::TooFast { step, .. }
            | Instability::Spinning { step, .. }
            | Instability::NotFinite { step, .. } => {
                assert!(!ceiling && step > 1)
            }
            other => panic!("unexpected {other}"),
        }
    }
}

/// The sweeps' sums handed out tile by tile and folded with `fold_tiles` are the
/// integrator's own totals to the bit, and so is the state: a sample of three
/// parallel parts, damped, with a fixed set and an imposed spin (left out of the
/// sums). The tiles are the sweep's: one partial per `TILE` elements.
#[test]
fn sums_folded_from_the_tiles_are_the_integrators_own() {
    struct Folded {
        calls: usize,
        tiles: usize,
    }
    impl dem_integrate::TileFold for Folded {
        fn fold(&mut self, tiles: &[[f64; 4]]) -> Result<[f64; 4], dem_integrate::LoadError> {
            self.calls += 1;
            self.tiles = tiles.len();
            Ok(dem_integrate::fold_tiles(tiles))
        }
    }
    let n = 9000;
    let setup = || {
        let (mut el, mut field) = silica_sample(n, 0.02);
        shake(&mut el, 1e-3, 10.0);
        let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
        let mut it = Integrator::new(0.5 * stable.critical, RotationScheme::ExponentialMap);
        it.damping = Damping::LocalNonViscous { coefficient: 0.5 };
        it.conditions = vec![
            Condition::new((0..300).collect(), ConditionKind::Fixed),
            Condition::new(
                (4000..4600).step_by(3).collect(),
                ConditionKind::AngularVelocity(Vector3::new(0.0, 0.0, 5.0)),
            ),
        ];
        it.initialize(&mut el, &mut field).unwrap();
        (el, field, it)
    };
    let (mut a, mut fa, mut ia) = setup();
    assert!(ia.advance(&mut a, &mut fa, 60, |_| true).unwrap());
    let (mut b, mut fb, mut ib) = setup();
    let mut fold = Folded { calls: 0, tiles: 0 };
    assert!(
        ib.advance_folded(&mut b, &mut fb, 60, |_| true, &mut fold)
            .unwrap()
    );
    assert_same_state(&a, &b, RotationScheme::ExponentialMap);
    assert!(ia.dissipated > 0.0, "the damping took energy out");
    assert_eq!(ia.dissipated.to_bits(), ib.dissipated.to_bits());
    assert_eq!(ia.kick_gap.to_bits(), ib.kick_gap.to_bits());
    // One fold per sweep: the opening one, 59 closing-and-opening ones, the last
    // closing one; each with every tile.
    assert_eq!(fold.calls, 61);
    assert_eq!(fold.tiles, n.div_ceil(dem_integrate::TILE));
}
