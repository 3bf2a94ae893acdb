//! The linear stiffness of one beam (for the static solver) against the beam's own
//! nonlinear loads, its energy, its rigid modes, and the textbook bar and cantilever.

use dem_bonds::{
    BeamSection, BeamStiffness, EndFrames, RotationMeasure, beam_loads_with, linear_stiffness,
    strain_with,
};
use nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3, Vector6};
use proptest::prelude::*;

fn vec3(range: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// A bond of random direction, radii, moduli and end orientations at creation.
fn bond() -> impl Strategy<
    Value = (
        Vector3<f64>,
        Vector3<f64>,
        UnitQuaternion<f64>,
        UnitQuaternion<f64>,
        BeamSection,
    ),
> {
    (
        // Within 5 cm of the origin: at 1e-7 l, displacements of a 1e-4 m bond stay
        // 1e4 times above the round-off of the coordinates.
        vec3(0.05),
        vec3(1.0).prop_filter("a direction", |d| d.norm() > 0.1),
        vec3(3.0),
        vec3(3.0),
        1e-4f64..1e-2,
        0.2f64..1.0,
        1e9f64..1e12,
        0.0f64..0.49,
    )
        .prop_map(|(p1, dir, a1, a2, r, rt, e, nu)| {
            let p2 = p1 + dir.normalize() * 2.0 * r;
            let s = BeamSection::new(2.0 * r, r, r, rt, e, nu);
            (
                p1,
                p2,
                UnitQuaternion::from_scaled_axis(a1),
                UnitQuaternion::from_scaled_axis(a2),
                s,
            )
        })
}

fn dofs(d: &SVector<f64, 12>) -> [Vector3<f64>; 4] {
    [0, 3, 6, 9].map(|k| Vector3::new(d[k], d[k + 1], d[k + 2]))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    /// `K d` is the load that holds the ends at a small displacement `d` in the
    /// nonlinear kernel (the exact rotation measure), to the second-order term
    /// `|d| / l = 1e-7`; the energy `d K d / 2` is the kernel's beam energy.
    #[test]
    fn matches_the_nonlinear_beam((p1, p2, q1, q2, s) in bond(), raw in prop::array::uniform12(-1.0f64..1.0)) {
        let l = s.rest_length;
        let k = BeamStiffness::of(&s);
        let x = (p2 - p1).normalize();
        let m = linear_stiffness(&k, &x);
        let mut d = SVector::<f64, 12>::from_column_slice(&raw);
        for i in 0..12 {
            // Translations of 1e-7 l, rotations of 1e-7 rad.
            d[i] *= if (i / 3) % 2 == 0 { 1e-7 * l } else { 1e-7 };
        }
        let [u1, w1, u2, w2] = dofs(&d);
        let frames = EndFrames::at_creation(&p1, &q1, &p2, &q2).unwrap();
        let (q1d, q2d) = (UnitQuaternion::from_scaled_axis(w1) * q1, UnitQuaternion::from_scaled_axis(w2) * q2);
        let (p1d, p2d) = (p1 + u1, p2 + u2);
        let loads = beam_loads_with(RotationMeasure::Exact, &s, &frames, &p1d, &q1d, &p2d, &q2d).unwrap();
        let held = m * d;
        let [f1, t1, f2, t2] = dofs(&held);
        let scale = held.norm();
        let err = (f1 + loads.f1).norm() + (t1 + loads.t1).norm() + (f2 + loads.f2()).norm() + (t2 + loads.t2).norm();
        prop_assert!(err < 1e-5 * scale, "K d against the kernel: {err:e} of {scale:e}");
        let e = k.energy(&strain_with(RotationMeasure::Exact, &s, &frames, &p1d, &q1d, &p2d, &q2d).unwrap());
        let quadratic = 0.5 * d.dot(&held);
        prop_assert!((e - quadratic).abs() < 1e-5 * quadratic, "energy {e:e} against d K d / 2 = {quadratic:e}");
    }

    /// Symmetric, and the six rigid motions of the pair (`u_i = v + omega x p_i`,
    /// `w_i = omega`) cost nothing.
    #[test]
    fn symmetric_with_rigid_modes_free((p1, p2, _q1, _q2, s) in bond(), v in vec3(1.0), omega in vec3(1.0)) {
        let k = BeamStiffness::of(&s);
        let m = linear_stiffness(&k, &(p2 - p1).normalize());
        let size = m.norm();
        prop_assert!((m - m.transpose()).norm() < 1e-14 * size);
        let mut rigid = SVector::<f64, 12>::zeros();
        for (b, value) in [v + omega.cross(&p1), omega, v + omega.cross(&p2), omega].iter().enumerate() {
            rigid.fixed_rows_mut::<3>(3 * b).copy_from(value);
        }
        let held = m * rigid;
        prop_assert!(held.norm() < 1e-12 * size * rigid.norm(), "rigid motion loaded: {:e}", held.norm());
    }
}

/// End 1 clamped, a load on end 2: the 6 x 6 system of the free end.
fn cantilever(s: &BeamSection, load: Vector6<f64>) -> Vector6<f64> {
    let m = linear_stiffness(&BeamStiffness::of(s), &Vector3::x());
    let free: SMatrix<f64, 6, 6> = m.fixed_view::<6, 6>(6, 6).into_owned();
    free.cholesky()
        .expect("the clamped beam is positive definite")
        .solve(&load)
}

#[test]
fn textbook_bar_torsion_bar_and_cantilever() {
    let l = 1e-3;
    let s = BeamSection::new(l, 0.5e-3, 0.5e-3, 0.6, 129e9, 0.3);
    let (e, a, i, io, g) = (
        s.young,
        s.area(),
        s.inertia(),
        s.polar_inertia(),
        s.shear_modulus(),
    );
    let close = |got: f64, want: f64| (got - want).abs() < 1e-12 * want.abs();
    let f = 1.0;
    // Tension: F l / (E S).
    let u = cantilever(&s, Vector6::new(f, 0.0, 0.0, 0.0, 0.0, 0.0));
    assert!(close(u[0], f * l / (e * a)), "{}", u[0]);
    // Tip shear: deflection F l^3 / (3 E I), tip rotation F l^2 / (2 E I).
    let u = cantilever(&s, Vector6::new(0.0, f, 0.0, 0.0, 0.0, 0.0));
    assert!(close(u[1], f * l.powi(3) / (3.0 * e * i)), "{}", u[1]);
    assert!(close(u[5], f * l * l / (2.0 * e * i)), "{}", u[5]);
    // Tip moment: rotation M l / (E I), deflection M l^2 / (2 E I) (about z: +y).
    let u = cantilever(&s, Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, f));
    assert!(close(u[5], f * l / (e * i)), "{}", u[5]);
    assert!(close(u[1], f * l * l / (2.0 * e * i)), "{}", u[1]);
    // Torsion: T l / (G I_o).
    let u = cantilever(&s, Vector6::new(0.0, 0.0, 0.0, f, 0.0, 0.0));
    assert!(close(u[3], f * l / (g * io)), "{}", u[3]);
}
