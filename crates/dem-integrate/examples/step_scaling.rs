//! Time per full step and memory at a given element count (silica sphere, default
//! beam and rotation settings): `cargo run --release -p dem-integrate --example
//! step_scaling -- N [STEPS]`. Prints one markdown row; peak memory comes from
//! /proc/self/status (Linux).

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use dem_integrate::{Integrator, RotationScheme, stable_time_step};

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(20_000, |s| s.parse().expect("N"));
    let steps: usize = args.next().map_or(50, |s| s.parse().expect("STEPS"));
    let t = Instant::now();
    let (mut el, mut field) = common::silica_sample(n, 0.1);
    let setup = t.elapsed().as_secs_f64();
    let after_setup = peak_rss_mib();
    common::shake(&mut el, 1e-3, 1.0);
    let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
    let mut it = Integrator::new(0.5 * stable.critical, RotationScheme::default());
    it.initialize(&mut el, &mut field).unwrap();
    let t = Instant::now();
    for _ in 0..steps {
        it.step(&mut el, &mut field).unwrap();
    }
    let per_step = t.elapsed().as_secs_f64() / steps as f64;
    let nb = field.bonds().len();
    println!(
        "| elements | bonds | setup (pack + bonds) s | ms per step | steps per s | bond updates per s | peak memory MiB |"
    );
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| {n} | {nb} | {setup:.1} | {:.2} | {:.1} | {:.2e} | {:.0} (after setup {after_setup:.0}) |",
        per_step * 1e3,
        1.0 / per_step,
        nb as f64 / per_step,
        peak_rss_mib()
    );
}
