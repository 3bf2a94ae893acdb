//! Two-element beams solved to static equilibrium against Euler-Bernoulli theory:
//! tension bar `F l / (E S)`, cantilever `F l^3 / (3 E I)` and `F l^2 / (2 E I)`,
//! torsion `T l / (G I_o)`; each to 1e-6 relative in the small-deflection limit.
//!
//! Element 1 is clamped (position and orientation fixed). Element 2 carries the
//! external load; its 6 degrees of freedom are found by Newton iteration on the net
//! force and torque, with a finite-difference Jacobian.

use dem_bonds::{BeamSection, EndFrames, beam_loads};
use nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3};

struct Problem {
    section: BeamSection,
    frames: EndFrames,
    p1: Vector3<f64>,
    p2: Vector3<f64>,
    q: UnitQuaternion<f64>,
}

/// Element 2 displaced by `u[0..3]` and rotated by the rotation vector `u[3..6]`.
fn residual(
    pb: &Problem,
    u: &SVector<f64, 6>,
    force: &Vector3<f64>,
    torque: &Vector3<f64>,
) -> SVector<f64, 6> {
    let p2 = pb.p2 + u.fixed_rows::<3>(0);
    let q2 = UnitQuaternion::from_scaled_axis(u.fixed_rows::<3>(3).into_owned()) * pb.q;
    let l = beam_loads(&pb.section, &pb.frames, &pb.p1, &pb.q, &p2, &q2).unwrap();
    let f = l.f2() + force;
    let t = l.t2 + torque;
    // Scale the torque rows by 1/l so that both halves have force units.
    let l0 = pb.section.rest_length;
    SVector::<f64, 6>::from_iterator(f.iter().cloned().chain(t.iter().map(|v| v / l0)))
}

fn solve(pb: &Problem, force: Vector3<f64>, torque: Vector3<f64>) -> SVector<f64, 6> {
    let mut u = SVector::<f64, 6>::zeros();
    let l0 = pb.section.rest_length;
    for _ in 0..20 {
        let r = residual(pb, &u, &force, &torque);
        let scale = force.norm() + torque.norm() / l0;
        if r.norm() < 1e-13 * scale {
            break;
        }
        let mut jac = SMatrix::<f64, 6, 6>::zeros();
        for k in 0..6 {
            // Steps of 1e-9 of the length (displacements) or radian (rotations).
            let h = if k < 3 { 1e-9 * l0 } else { 1e-9 };
            let mut up = u;
            let mut um = u;
            up[k] += h;
            um[k] -= h;
            let col = (residual(pb, &up, &force, &torque) - residual(pb, &um, &force, &torque))
                / (2.0 * h);
            jac.set_column(k, &col);
        }
        u -= jac.lu().solve(&r).expect("a clamped beam is not singular");
    }
    u
}

/// A silica-like beam along an arbitrary direction, so that no axis is special.
fn problem() -> Problem {
    let (r1, r2) = (1.0e-3, 1.3e-3);
    let l0 = 2.2e-3;
    let dir = Vector3::new(0.3, -0.5, 0.8).normalize();
    let p1 = Vector3::new(0.01, 0.02, -0.03);
    let p2 = p1 + dir * l0;
    let q = UnitQuaternion::from_scaled_axis(Vector3::new(0.4, 0.1, -0.7));
    let section = BeamSection::new(l0, r1, r2, 0.6, 129e9, 0.3);
    let frames = EndFrames::at_creation(&p1, &q, &p2, &q).unwrap();
    Problem {
        section,
        frames,
        p1,
        p2,
        q,
    }
}

/// Two unit vectors across the beam axis.
fn across(x: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let y = x.cross(&Vector3::new(1.0, 0.0, 0.0)).normalize();
    (y, x.cross(&y))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn tension_bar_stretches_by_f_l_over_e_s() {
    let pb = problem();
    let s = &pb.section;
    let x = (pb.p2 - pb.p1).normalize();
    let f = 1e-7 * s.young * s.area(); // strain 1e-7
    let u = solve(&pb, x * f, Vector3::zeros());
    let stretch = u.fixed_rows::<3>(0).dot(&x);
    let exact = f * s.rest_length / (s.young * s.area());
    assert!(rel(stretch, exact) < 1e-6, "stretch {stretch} vs {exact}");
    // No rotation and no transverse motion.
    assert!(u.fixed_rows::<3>(3).norm() < 1e-6 * exact / s.rest_length);
}

#[test]
fn cantilever_deflects_by_f_l3_over_3_e_i() {
    let pb = problem();
    let s = &pb.section;
    let x = (pb.p2 - pb.p1).normalize();
    let (y, _) = across(&x);
    let l = s.rest_length;
    let f = 1e-7 * 3.0 * s.young * s.inertia() / (l * l); // tip slope about 1.5e-7
    let u = solve(&pb, y * f, Vector3::zeros());
    let deflection = u.fixed_rows::<3>(0).dot(&y);
    let exact = f * l.powi(3) / (3.0 * s.young * s.inertia());
    assert!(
        rel(deflection, exact) < 1e-6,
        "deflection {deflection} vs {exact}"
    );
    let rotation = u.fixed_rows::<3>(3).into_owned();
    let exact_rot = f * l * l / (2.0 * s.young * s.inertia());
    // The tip turns about x cross y, towards the load.
    assert!(
        rel(rotation.dot(&x.cross(&y)), exact_rot) < 1e-6,
        "end rotation {rotation} vs {exact_rot}"
    );
}

#[test]
fn torsion_bar_twists_by_t_l_over_g_io() {
    let pb = problem();
    let s = &pb.section;
    let x = (pb.p2 - pb.p1).normalize();
    let t = 1e-7 * s.shear_modulus() * s.polar_inertia() / s.rest_length;
    let u = solve(&pb, Vector3::zeros(), x * t);
    let twist = u.fixed_rows::<3>(3).dot(&x);
    let exact = t * s.rest_length / (s.shear_modulus() * s.polar_inertia());
    assert!(rel(twist, exact) < 1e-6, "twist {twist} vs {exact}");
}
