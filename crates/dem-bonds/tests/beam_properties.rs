//! Invariants every correct beam implementation satisfies (model.md section 2), over
//! random geometries, radii, orientations and rotations.

use dem_bonds::{
    BeamLoads, BeamSection, BondError, EndFrames, RotationMeasure, beam_loads_with, strain,
    strain_with,
};
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

fn measure() -> impl Strategy<Value = RotationMeasure> {
    prop_oneof![
        Just(RotationMeasure::Exact),
        Just(RotationMeasure::HalfAngleSine)
    ]
}

fn vec3(range: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

fn rotation() -> impl Strategy<Value = UnitQuaternion<f64>> {
    (vec3(1.0), 0.0..std::f64::consts::PI).prop_map(|(axis, angle)| {
        let axis = if axis.norm() < 1e-3 {
            Vector3::z()
        } else {
            axis
        };
        UnitQuaternion::from_scaled_axis(axis.normalize() * angle)
    })
}

/// Two elements at creation, a beam section, and their frames.
#[derive(Debug, Clone)]
struct Pair {
    p1: Vector3<f64>,
    q1: UnitQuaternion<f64>,
    p2: Vector3<f64>,
    q2: UnitQuaternion<f64>,
    section: BeamSection,
}

fn pair() -> impl Strategy<Value = Pair> {
    (
        vec3(1.0),
        rotation(),
        vec3(1.0),
        rotation(),
        1e-4f64..1e-2,
        0.5f64..1.5,
        0.2f64..1.0,
        1e9f64..1e12,
        0.0f64..0.49,
    )
        .prop_filter("distinct", |t| (t.2 - t.0).norm() > 1e-3)
        .prop_map(|(p1, q1, dir, q2, r, ratio, rt, e, nu)| {
            // Second element at a distance comparable to the radii.
            let r2 = r * ratio;
            let p2 = p1 + dir.normalize() * (r + r2);
            Pair {
                p1,
                q1,
                p2,
                q2,
                section: BeamSection::new(r + r2, r, r2, rt, e, nu),
            }
        })
}

impl Pair {
    fn frames(&self) -> EndFrames {
        EndFrames::at_creation(&self.p1, &self.q1, &self.p2, &self.q2).unwrap()
    }
}

/// The natural force and torque scales of a beam under a strain of order 1.
fn scales(s: &BeamSection) -> (f64, f64) {
    let f = s.young * s.area();
    (f, f * s.rest_length)
}

fn assert_zero(l: &BeamLoads, s: &BeamSection, tol: f64) -> Result<(), TestCaseError> {
    let (fs, ts) = scales(s);
    prop_assert!(
        l.f1.norm() <= tol * fs,
        "force {} vs scale {fs}",
        l.f1.norm()
    );
    prop_assert!(
        l.t1.norm() <= tol * ts && l.t2.norm() <= tol * ts,
        "torques {} {} vs {ts}",
        l.t1.norm(),
        l.t2.norm()
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, failure_persistence: None, ..ProptestConfig::default() })]

    /// Any deformation: F1 + F2 = 0 by construction, and the torques balance about
    /// any point, T1 + T2 + (p1 - o) x F1 + (p2 - o) x F2 = 0.
    #[test]
    fn loads_are_balanced(m in measure(), pair in pair(), u in vec3(1e-3), w1 in vec3(1.0), w2 in vec3(1.0), o in vec3(10.0)) {
        let frames = pair.frames();
        let l0 = pair.section.rest_length;
        let p2 = pair.p2 + u * l0 * 100.0;
        let q1 = UnitQuaternion::from_scaled_axis(w1) * pair.q1;
        let q2 = UnitQuaternion::from_scaled_axis(w2) * pair.q2;
        let l = beam_loads_with(m, &pair.section, &frames, &pair.p1, &q1, &p2, &q2).unwrap();
        let (fs, ts) = scales(&pair.section);
        let f2 = l.f2();
        let moment = l.t1 + l.t2 + (pair.p1 - o).cross(&l.f1) + (p2 - o).cross(&f2);
        // Round-off relative to the lever arm |o| + l times the force.
        let arm = o.norm() + pair.p1.norm() + p2.norm() + l0;
        prop_assert!(moment.norm() <= 1e-12 * (ts + arm * (l.f1.norm() + fs * 1e-6)), "moment residual {}", moment.norm());
        prop_assert!(l.f1.iter().chain(l.t1.iter()).chain(l.t2.iter()).all(|v| v.is_finite()));
    }

    /// A rigid motion of the pair from its creation state, any translation and any
    /// rotation up to 180 degrees, compositions included: zero force and torque.
    #[test]
    fn rigid_motions_load_nothing(m in measure(), pair in pair(), t in vec3(5.0), r1 in rotation(), r2 in rotation()) {
        let frames = pair.frames();
        for r in [r1, r2, r1 * r2, r2 * r1 * r2] {
            let c = (pair.p1 + pair.p2) / 2.0;
            let move_point = |p: &Vector3<f64>| r * (p - c) + c + t;
            let l = beam_loads_with(m, &pair.section, &frames, &move_point(&pair.p1), &(r * pair.q1), &move_point(&pair.p2), &(r * pair.q2)).unwrap();
            assert_zero(&l, &pair.section, 1e-9)?;
        }
    }

    /// Swapping elements 1 and 2 (and so the bond's direction) changes no physics:
    /// each element receives the same force and torque.
    #[test]
    fn swapping_the_ends_changes_nothing(m in measure(), pair in pair(), u in vec3(1e-3), w1 in vec3(1.5), w2 in vec3(1.5)) {
        let frames = pair.frames();
        let swapped = EndFrames::at_creation(&pair.p2, &pair.q2, &pair.p1, &pair.q1).unwrap();
        let p2 = pair.p2 + u * pair.section.rest_length * 100.0;
        let q1 = UnitQuaternion::from_scaled_axis(w1) * pair.q1;
        let q2 = UnitQuaternion::from_scaled_axis(w2) * pair.q2;
        let a = beam_loads_with(m, &pair.section, &frames, &pair.p1, &q1, &p2, &q2).unwrap();
        let b = beam_loads_with(m, &pair.section, &swapped, &p2, &q2, &pair.p1, &q1).unwrap();
        let (fs, ts) = scales(&pair.section);
        prop_assert!((a.f1 - b.f2()).norm() <= 1e-9 * fs, "force on element 1 differs: {} vs {}", a.f1, b.f2());
        prop_assert!((a.t1 - b.t2).norm() <= 1e-9 * ts);
        prop_assert!((a.t2 - b.t1).norm() <= 1e-9 * ts);
    }

    /// Small rotations of an end give end rotations equal to the applied rotation
    /// vector in the local frame, to second order.
    #[test]
    fn small_rotations_match_the_linear_formulas(m in measure(), pair in pair(), w in vec3(1.0)) {
        let frames = pair.frames();
        let eps = 1e-6;
        let dw = w * eps;
        let q2 = UnitQuaternion::from_scaled_axis(dw) * pair.q2;
        let s = strain_with(m, &pair.section, &frames, &pair.p1, &pair.q1, &pair.p2, &q2).unwrap();
        let local = Vector3::new(dw.dot(&s.x), dw.dot(&s.y), dw.dot(&s.z));
        // End 2 sees the bending part; the twist splits half to each end. The error
        // is second order: |dw|^2 against |dw|, so 1e-5 relative at |dw| ~ 1e-6.
        let tol = 1e-5 * dw.norm() + 1e-18;
        prop_assert!((s.theta2.y - local.y).abs() <= tol, "theta_2y {} vs {}", s.theta2.y, local.y);
        prop_assert!((s.theta2.z - local.z).abs() <= tol, "theta_2z {} vs {}", s.theta2.z, local.z);
        prop_assert!((s.twist() - local.x).abs() <= tol, "twist {} vs {}", s.twist(), local.x);
        prop_assert!(s.theta1.y.abs() + s.theta1.z.abs() <= 1e-12);
    }

    /// No NaN for any finite input, however extreme: stiff (1 TPa), thick beams
    /// (r_tilde 1), bonds compressed by 20 %, end rotations beyond 90 degrees.
    #[test]
    fn extreme_inputs_stay_finite(m in measure(), pair in pair(), w1 in vec3(3.1), w2 in vec3(3.1), squeeze in 0.8f64..1.0) {
        let mut section = pair.section;
        section.young = 1e12;
        section.radius = (pair.p2 - pair.p1).norm() / 2.0; // r_tilde = 1 for equal radii
        let frames = pair.frames();
        let p2 = pair.p1 + (pair.p2 - pair.p1) * squeeze;
        let q1 = UnitQuaternion::from_scaled_axis(w1) * pair.q1;
        let q2 = UnitQuaternion::from_scaled_axis(w2) * pair.q2;
        let l = beam_loads_with(m, &section, &frames, &pair.p1, &q1, &p2, &q2).unwrap();
        prop_assert!(l.f1.iter().chain(l.t1.iter()).chain(l.t2.iter()).all(|v| v.is_finite()));
        if squeeze < 0.999 {
            // Compressed: the axial force pushes element 1 away from element 2.
            let s = strain_with(m, &section, &frames, &pair.p1, &q1, &p2, &q2).unwrap();
            prop_assert!(s.dl < 0.0);
        }
    }
}

#[test]
fn coincident_elements_are_a_clear_error() {
    let p = Vector3::new(1.0, 2.0, 3.0);
    let q = UnitQuaternion::identity();
    assert!(matches!(
        EndFrames::at_creation(&p, &q, &p, &q),
        Err(BondError::Coincident { .. })
    ));
    let frames = EndFrames::at_creation(&p, &q, &(p + Vector3::x()), &q).unwrap();
    let section = BeamSection::new(1.0, 0.5, 0.5, 0.6, 1e11, 0.3);
    assert!(matches!(
        strain(&section, &frames, &p, &q, &p, &q),
        Err(BondError::Coincident { .. })
    ));
    let nan = Vector3::new(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        strain(&section, &frames, &p, &q, &nan, &q),
        Err(BondError::Coincident { .. })
    ));
}

/// Large rotations: a pure bend of end 2 by an angle beta about z reads exactly
/// beta with the exact measure and exactly 2 sin(beta/2) with the half-angle one, up
/// to 180 degrees; a pure twist likewise, in (-180, 180).
#[test]
fn large_rotations_are_extracted_as_documented() {
    let p1 = Vector3::zeros();
    let p2 = Vector3::x();
    let q = UnitQuaternion::identity();
    let section = BeamSection::new(1.0, 0.5, 0.5, 0.6, 1e11, 0.3);
    let frames = EndFrames::at_creation(&p1, &q, &p2, &q).unwrap();
    for m in [RotationMeasure::Exact, RotationMeasure::HalfAngleSine] {
        let read = |a: f64| match m {
            RotationMeasure::Exact => a,
            RotationMeasure::HalfAngleSine => 2.0 * (a / 2.0).sin(),
        };
        for k in 1..36 {
            let beta = k as f64 * std::f64::consts::PI / 36.0;
            let bend = UnitQuaternion::from_scaled_axis(Vector3::z() * beta);
            let s = strain_with(m, &section, &frames, &p1, &q, &p2, &bend).unwrap();
            assert!(
                (s.theta2.z - read(beta)).abs() < 1e-12,
                "{m:?} bend {beta}: read {}",
                s.theta2.z
            );
            assert!(s.twist().abs() < 1e-12);
            let twist = UnitQuaternion::from_scaled_axis(Vector3::x() * (beta - 1e-9));
            let s = strain_with(m, &section, &frames, &p1, &q, &p2, &twist).unwrap();
            assert!(
                (s.twist() - read(beta - 1e-9)).abs() < 1e-12,
                "{m:?} twist {beta}: read {}",
                s.twist()
            );
            assert!(s.theta2.y.abs() + s.theta2.z.abs() < 1e-12);
        }
    }
    // The exact measure through `strain` is the default.
    let bend = UnitQuaternion::from_scaled_axis(Vector3::z() * 2.0);
    assert!(
        (strain(&section, &frames, &p1, &q, &p2, &bend)
            .unwrap()
            .theta2
            .z
            - 2.0)
            .abs()
            < 1e-12
    );
}
