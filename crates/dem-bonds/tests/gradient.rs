//! The loads are the exact gradient of the beam's energy at large rotations
//! (model.md section 2): a central finite difference of `BeamStiffness::energy`,
//! with positions moved along the axes and rotations perturbed as `exp(h e_k) q`,
//! gives minus the kernel's forces and torques; and a closed path of deformation
//! does no net work.

use dem_bonds::{
    BeamBonds, BeamLoads, BeamSection, BeamStiffness, EndFrames, RotationMeasure, beam_loads_with,
    strain_with,
};
use nalgebra::{UnitQuaternion, Vector3};

/// A bond between elements at `p1`, `p2` created unrotated, with `r_tilde` 0.6.
fn bond(p1: Vector3<f64>, p2: Vector3<f64>) -> (BeamSection, EndFrames) {
    let l = (p2 - p1).norm();
    let q = UnitQuaternion::identity();
    (
        BeamSection::new(l, 0.5 * l, 0.5 * l, 0.6, 1e11, 0.25),
        EndFrames::at_creation(&p1, &q, &p2, &q).unwrap(),
    )
}

struct State {
    p: [Vector3<f64>; 2],
    q: [UnitQuaternion<f64>; 2],
}

fn energy(m: RotationMeasure, s: &BeamSection, f: &EndFrames, st: &State) -> f64 {
    let strain = strain_with(m, s, f, &st.p[0], &st.q[0], &st.p[1], &st.q[1]).unwrap();
    BeamStiffness::of(s).energy(&strain)
}

fn loads(m: RotationMeasure, s: &BeamSection, f: &EndFrames, st: &State) -> BeamLoads {
    beam_loads_with(m, s, f, &st.p[0], &st.q[0], &st.p[1], &st.q[1]).unwrap()
}

/// Minus the central-difference gradient of the energy, as `[F1, T1, F2, T2]`:
/// Richardson's extrapolation of steps `h` and `h/2` (error `O(h^4)`).
fn fd_loads(m: RotationMeasure, s: &BeamSection, f: &EndFrames, st: &State) -> [Vector3<f64>; 4] {
    let l = s.rest_length;
    let mut out = [Vector3::zeros(); 4];
    for (slot, value) in out.iter_mut().enumerate() {
        let (end, rotation) = (slot / 2, slot % 2 == 1);
        for k in 0..3 {
            let d = |h: f64| {
                let at = |sign: f64| {
                    let mut moved = State { p: st.p, q: st.q };
                    if rotation {
                        let mut axis = Vector3::zeros();
                        axis[k] = sign * h;
                        moved.q[end] = UnitQuaternion::from_scaled_axis(axis) * st.q[end];
                    } else {
                        moved.p[end][k] += sign * h * l;
                    }
                    energy(m, s, f, &moved)
                };
                let scale = if rotation { 1.0 } else { l };
                (at(1.0) - at(-1.0)) / (2.0 * h * scale)
            };
            let h = 1e-4;
            value[k] = -(4.0 * d(h / 2.0) - d(h)) / 3.0;
        }
    }
    out
}

/// A deformed state: end rotations of `bend` rad about skew axes across the bond,
/// `twist` rad of relative twist, a stretch of 2 % and a sideways offset.
fn deformed(bend: f64, twist: f64, seed: u64) -> (BeamSection, EndFrames, State) {
    let (p1, p2) = (Vector3::new(0.1, -0.2, 0.3), Vector3::new(1.1, 0.4, -0.2));
    let (section, frames) = bond(p1, p2);
    let x = (p2 - p1).normalize();
    let t = seed as f64;
    let across = |a: f64| {
        let y = x.cross(&Vector3::new(0.3, 1.0, 0.2)).normalize();
        let z = x.cross(&y);
        y * a.cos() + z * a.sin()
    };
    let r1 = UnitQuaternion::from_scaled_axis(across(0.7 + t) * bend + x * (-0.5 * twist));
    let r2 = UnitQuaternion::from_scaled_axis(across(2.9 - 1.3 * t) * bend + x * (0.5 * twist));
    let l = (p2 - p1).norm();
    let p2 = p1 + (p2 - p1) * 1.02 + across(1.7 * t) * (0.05 * l);
    (
        section,
        frames,
        State {
            p: [p1, p2],
            q: [r1, r2],
        },
    )
}

#[test]
fn loads_are_minus_the_energys_gradient_up_to_one_radian() {
    let mut worst: f64 = 0.0;
    for m in [RotationMeasure::HalfAngleSine, RotationMeasure::Exact] {
        for (bend, twist) in [
            (1e-3, 1e-3),
            (0.1, 0.2),
            (0.5, 0.5),
            (1.0, 1.0),
            (1.0, 0.3),
            (0.3, 1.0),
        ] {
            for seed in 0..4 {
                let (s, f, st) = deformed(bend, twist, seed);
                let l = loads(m, &s, &f, &st);
                let fd = fd_loads(m, &s, &f, &st);
                let kernel = [l.f1, l.t1, l.f2(), l.t2];
                // Scale: the largest load, force times length for the torques.
                let len = s.rest_length;
                let scale = kernel
                    .iter()
                    .enumerate()
                    .map(|(i, v)| v.norm() * if i % 2 == 0 { len } else { 1.0 })
                    .fold(0.0, f64::max);
                for (i, (a, b)) in kernel.iter().zip(&fd).enumerate() {
                    let arm = if i % 2 == 0 { len } else { 1.0 };
                    let err = (a - b).norm() * arm / scale;
                    worst = worst.max(err);
                    assert!(
                        err < 1e-7,
                        "{m:?}, bend {bend}, twist {twist}, seed {seed}: load {i} {a:?} against -dU {b:?} ({err:e} of the largest)"
                    );
                }
            }
        }
    }
    eprintln!("worst difference from the energy's gradient: {worst:e} of the largest load");
}

/// The block kernel's loads are the gradient of its own energy too (a set of one
/// bond, whose energy is `BeamBonds::elastic_energy`).
#[test]
fn the_block_kernels_loads_are_its_energys_gradient() {
    let (s, _, st) = deformed(0.8, 0.9, 1);
    let q0 = [UnitQuaternion::identity(); 2];
    let p0 = [Vector3::new(0.1, -0.2, 0.3), Vector3::new(1.1, 0.4, -0.2)];
    let bonds = BeamBonds::create(&[[0, 1]], vec![s], &p0, &q0).unwrap();
    let mut out = Vec::new();
    bonds.compute(&st.p, &st.q, &mut out).unwrap();
    let l = out[0];
    let f = bonds.frames[0];
    let fd = fd_loads(RotationMeasure::HalfAngleSine, &s, &f, &st);
    let scale = l.f1.norm() * s.rest_length + l.t1.norm() + l.t2.norm();
    for (i, (a, b)) in [l.f1, l.t1, l.f2(), l.t2].iter().zip(&fd).enumerate() {
        let arm = if i % 2 == 0 { s.rest_length } else { 1.0 };
        assert!(
            (a - b).norm() * arm < 1e-7 * scale,
            "load {i}: {a:?} against {b:?}"
        );
    }
    let u = bonds.elastic_energy(&st.p, &st.q).unwrap();
    let scalar = energy(RotationMeasure::HalfAngleSine, &s, &f, &st);
    assert!((u - scalar).abs() < 1e-13 * scalar, "{u} against {scalar}");
}

/// Work done on the beam over a closed path of its two ends (both rotating about
/// skew axes and stretching, bending and twisting it by up to `a` rad), by the
/// trapezoid rule on `n` points, which for a smooth periodic integrand converges
/// faster than any power of `1/n`; and the largest energy along the path.
fn loop_work(m: RotationMeasure, a: f64, n: usize) -> (f64, f64) {
    let (p1, p2) = (Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0));
    let (s, f) = bond(p1, p2);
    let (n1, n2) = (
        Vector3::new(0.2, 1.0, 0.4).normalize(),
        Vector3::new(0.6, -0.3, 1.0).normalize(),
    );
    let tau = std::f64::consts::TAU;
    let mut work = 0.0;
    let mut top: f64 = 0.0;
    for k in 0..n {
        let t = k as f64 / n as f64;
        let (g1, dg1) = (a * (tau * t).sin(), a * tau * (tau * t).cos());
        let (g2, dg2) = (
            a * (2.0 * tau * t + 0.5).sin(),
            a * 2.0 * tau * (2.0 * tau * t + 0.5).cos(),
        );
        let st = State {
            p: [
                p1,
                p2 + Vector3::new(0.05 * (tau * t).cos() - 0.05, 0.1 * (tau * t).sin(), 0.0),
            ],
            q: [
                UnitQuaternion::from_scaled_axis(n1 * g1),
                UnitQuaternion::from_scaled_axis(n2 * g2),
            ],
        };
        let v2 = Vector3::new(
            -0.05 * tau * (tau * t).sin(),
            0.1 * tau * (tau * t).cos(),
            0.0,
        );
        let l = loads(m, &s, &f, &st);
        work += (l.f2().dot(&v2) + l.t1.dot(&(n1 * dg1)) + l.t2.dot(&(n2 * dg2))) / n as f64;
        top = top.max(energy(m, &s, &f, &st));
    }
    (work, top)
}

#[test]
fn a_closed_path_does_no_work() {
    for m in [RotationMeasure::HalfAngleSine, RotationMeasure::Exact] {
        for a in [0.05, 0.2, 0.6] {
            let (w, top) = loop_work(m, a, 4000);
            let (w2, _) = loop_work(m, a, 8000);
            eprintln!(
                "{m:?} a = {a}: net work {:e} of the largest energy",
                w / top
            );
            // Converged (the quadrature is not what is measured), and at rounding.
            assert!(
                (w - w2).abs() < 1e-12 * top && w.abs() < 1e-12 * top,
                "{m:?} a = {a}: {w:e} J of {top:e} J"
            );
        }
    }
}
