//! The two rotation schemes compared on an undamped vibrating bonded silica sample:
//! energy drift over many steps, convergence order in dt, cost per step.
//!
//! `cargo run --release -p dem-integrate --example integrator_study -- [N] [STEPS]`
//! (defaults: 500 elements, 100 000 steps at half the stable bound).

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{shake, silica_sample};
use dem_integrate::{Elements, Integrator, RotationScheme, stable_time_step};

fn energy(el: &Elements, field: &common::BeamField) -> f64 {
    let (a, b) = el.kinetic_energy();
    a + b + field.elastic_energy(el).unwrap()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(500, |s| s.parse().expect("N"));
    let steps: usize = args.next().map_or(100_000, |s| s.parse().expect("STEPS"));
    let (el0, field0) = silica_sample(n, 0.01);
    let stable = stable_time_step(&el0.mass, &el0.inertia, &field0.stiffnesses()).unwrap();
    println!(
        "{n} elements, {} bonds; stable bound {:.3e} s; runs at 0.5 of it; {steps} steps\n",
        field0.bonds().len(),
        stable.critical
    );
    println!(
        "| scheme | energy excursion, first 10 % of steps | last 10 % | energy change at the end | order (positions) | order (orientations) | ms per step, 20 000 elements |"
    );
    println!("|---|---|---|---|---|---|---|");
    let (big0, big_field0) = silica_sample(20_000, 0.1);
    for scheme in [
        RotationScheme::QuaternionVerlet,
        RotationScheme::ExponentialMap,
    ] {
        // Drift and cost.
        let (mut el, mut field) = silica_sample(n, 0.01);
        shake(&mut el, 1e-3, 1.0);
        let mut it = Integrator::new(0.5 * stable.critical, scheme);
        it.initialize(&mut el, &mut field).unwrap();
        let e0 = energy(&el, &field);
        let (mut early, mut late) = (0.0f64, 0.0f64);
        for s in 0..steps {
            it.step(&mut el, &mut field).unwrap();
            if s % 100 == 0 {
                let dev = (energy(&el, &field) - e0).abs() / e0;
                if s < steps / 10 {
                    early = early.max(dev);
                } else if s >= steps - steps / 10 {
                    late = late.max(dev);
                }
            }
        }
        let drift = (energy(&el, &field) - e0) / e0;
        // Cost per step on the 20 000-element sphere.
        let (mut big, mut big_field) = (
            big0.clone(),
            common::BeamField::new(big_field0.bonds().clone(), big0.len(), false),
        );
        shake(&mut big, 1e-3, 1.0);
        let big_stable =
            stable_time_step(&big.mass, &big.inertia, &big_field.stiffnesses()).unwrap();
        let mut bit = Integrator::new(0.5 * big_stable.critical, scheme);
        bit.initialize(&mut big, &mut big_field).unwrap();
        let t = Instant::now();
        for _ in 0..200 {
            bit.step(&mut big, &mut big_field).unwrap();
        }
        let ms_per_step = t.elapsed().as_secs_f64() / 200.0 * 1e3;
        // Convergence: a fixed time span at dt, dt/2 against a dt/16 reference.
        // Short enough that the fastest modes stay in the asymptotic regime (their
        // phase error, w T (w dt)^2 / 24, small): 100 steps at the study dt.
        let span = 100.0 * 0.5 * stable.critical;
        let run = |div: usize| {
            let (mut el, mut field) = silica_sample(n, 0.01);
            shake(&mut el, 1e-3, 1.0);
            let steps = 100 * div;
            let mut it = Integrator::new(span / steps as f64, scheme);
            it.initialize(&mut el, &mut field).unwrap();
            for _ in 0..steps {
                it.step(&mut el, &mut field).unwrap();
            }
            el
        };
        let reference = run(16);
        let err = |e: &Elements| {
            let dx: f64 = e
                .position
                .iter()
                .zip(&reference.position)
                .map(|(a, b)| (a - b).norm_squared())
                .sum();
            let dq: f64 = e
                .orientation
                .iter()
                .zip(&reference.orientation)
                .map(|(a, b)| a.angle_to(b).powi(2))
                .sum();
            (dx.sqrt(), dq.sqrt())
        };
        let (a, b) = (err(&run(1)), err(&run(2)));
        println!(
            "| {scheme:?} | {early:.2e} | {late:.2e} | {drift:+.2e} | {:.2} | {:.2} | {ms_per_step:.2} |",
            (a.0 / b.0).log2(),
            (a.1 / b.1).log2(),
        );
    }
}
