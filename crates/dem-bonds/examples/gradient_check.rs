//! How far the beam's loads are from the gradient of its own energy, and the net
//! work of a closed path of deformation, against the end rotation (docs/bonds.md).
//!
//! `cargo run --release -p dem-bonds --example gradient_check`
//!
//! For each rotation measure and end rotation `a` (bending about skew axes and a
//! twist of the same size, a 2 % stretch): the largest difference between the
//! kernel's forces and torques and minus a central finite difference of
//! `BeamStiffness::energy` (positions moved along the axes, rotations as `exp(h
//! e_k) q`), over the largest load; and the work done over a closed loop of the two
//! ends (trapezoid rule on 4 000 points, exact for this smooth periodic path to
//! rounding), over the largest energy on the loop.

use dem_bonds::{
    BeamSection, BeamStiffness, EndFrames, RotationMeasure, beam_loads_with, strain_with,
};
use nalgebra::{UnitQuaternion, Vector3};

type V = Vector3<f64>;

fn energy(
    m: RotationMeasure,
    s: &BeamSection,
    f: &EndFrames,
    p: &[V; 2],
    q: &[UnitQuaternion<f64>; 2],
) -> f64 {
    BeamStiffness::of(s).energy(&strain_with(m, s, f, &p[0], &q[0], &p[1], &q[1]).unwrap())
}

fn main() {
    let (p1, p2) = (V::new(0.0, 0.0, 0.0), V::new(1.0, 0.0, 0.0));
    let q0 = UnitQuaternion::identity();
    let s = BeamSection::new(1.0, 0.5, 0.5, 0.6, 1e11, 0.25);
    let f = EndFrames::at_creation(&p1, &q0, &p2, &q0).unwrap();
    let (n1, n2) = (
        V::new(0.2, 1.0, 0.4).normalize(),
        V::new(0.6, -0.3, 1.0).normalize(),
    );
    println!("measure        a (rad)  gradient error  loop work / energy");
    for m in [RotationMeasure::HalfAngleSine, RotationMeasure::Exact] {
        for a in [0.01, 0.1, 0.3, 0.6, 1.0] {
            // The gradient at one deformed state.
            let q = [
                UnitQuaternion::from_scaled_axis(n1 * a + V::x() * (-0.5 * a)),
                UnitQuaternion::from_scaled_axis(n2 * a + V::x() * (0.5 * a)),
            ];
            let p = [p1, p2 * 1.02 + V::new(0.0, 0.03, -0.02)];
            let l = beam_loads_with(m, &s, &f, &p[0], &q[0], &p[1], &q[1]).unwrap();
            let kernel = [l.f1, l.t1, l.f2(), l.t2];
            let largest = kernel.iter().map(|v| v.norm()).fold(0.0, f64::max);
            let mut worst: f64 = 0.0;
            for (slot, load) in kernel.iter().enumerate() {
                let (end, rotation) = (slot / 2, slot % 2 == 1);
                for k in 0..3 {
                    let d = |h: f64| {
                        let at = |sign: f64| {
                            let (mut pp, mut qq) = (p, q);
                            if rotation {
                                let mut axis = V::zeros();
                                axis[k] = sign * h;
                                qq[end] = UnitQuaternion::from_scaled_axis(axis) * q[end];
                            } else {
                                pp[end][k] += sign * h;
                            }
                            energy(m, &s, &f, &pp, &qq)
                        };
                        (at(1.0) - at(-1.0)) / (2.0 * h)
                    };
                    let fd = -(4.0 * d(5e-5) - d(1e-4)) / 3.0;
                    worst = worst.max((load[k] - fd).abs() / largest);
                }
            }
            // The closed loop.
            let tau = std::f64::consts::TAU;
            let count = 4000;
            let (mut work, mut top) = (0.0, 0.0f64);
            for i in 0..count {
                let t = i as f64 / count as f64;
                let (g1, dg1) = (a * (tau * t).sin(), a * tau * (tau * t).cos());
                let (g2, dg2) = (
                    a * (2.0 * tau * t + 0.5).sin(),
                    2.0 * a * tau * (2.0 * tau * t + 0.5).cos(),
                );
                let pp = [
                    p1,
                    p2 + V::new(0.05 * (tau * t).cos() - 0.05, 0.1 * (tau * t).sin(), 0.0),
                ];
                let qq = [
                    UnitQuaternion::from_scaled_axis(n1 * g1),
                    UnitQuaternion::from_scaled_axis(n2 * g2),
                ];
                let v2 = V::new(
                    -0.05 * tau * (tau * t).sin(),
                    0.1 * tau * (tau * t).cos(),
                    0.0,
                );
                let l = beam_loads_with(m, &s, &f, &pp[0], &qq[0], &pp[1], &qq[1]).unwrap();
                work += (l.f2().dot(&v2) + l.t1.dot(&(n1 * dg1)) + l.t2.dot(&(n2 * dg2)))
                    / count as f64;
                top = top.max(energy(m, &s, &f, &pp, &qq));
            }
            println!(
                "{:<14} {a:>7}  {worst:>14.2e}  {:>18.2e}",
                format!("{m:?}"),
                work / top
            );
        }
    }
}
