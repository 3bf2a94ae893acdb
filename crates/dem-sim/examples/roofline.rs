//! The step against the machine's memory roof, in one run: the STREAM triad's
//! bandwidth, then the whole step and the fused load pass alone on the same sample,
//! each on 1 and 2 threads, with the bytes a step must move (its compulsory
//! traffic, from the data layout) over the time it takes.
//!
//! `cargo run --release -p dem-sim --example roofline -- [ELEMENTS] [ROUNDS]`
//! (defaults 20000 and 15).
//!
//! Compulsory traffic: every array the pass reads and writes, once per step, as if
//! nothing stayed in cache between steps (bond records: pairs, stiffnesses and end
//! frames; the deferred far ends written and read back; the elements' state read
//! and written by the integration, and gathered and summed by the load pass once
//! per element). When the working set exceeds the last-level cache that is what a
//! step moves at least; the ratio to the triad's bandwidth is the fraction of the
//! roof the step reaches. Timings are the best round of `ROUNDS`, the variants
//! taken in turn round after round, so a noisy neighbour slows them alike.

use std::mem::size_of;
use std::time::Instant;

use dem_bonds::{BeamStiffness, EndFrames, EndLoads, LoadBuffers};
use dem_sim::{Material, Setup, Simulation};
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Best seconds of `rounds` calls of `f` (after one warm-up call).
fn best(rounds: usize, mut f: impl FnMut()) -> f64 {
    f();
    (0..rounds)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// STREAM triad `a = b + s c` over arrays of `len` f64 (24 bytes per index, the
/// STREAM convention: write-allocate not counted), on the current pool.
fn triad(a: &mut [f64], b: &[f64], c: &[f64]) {
    a.par_chunks_mut(1 << 16)
        .zip(b.par_chunks(1 << 16))
        .zip(c.par_chunks(1 << 16))
        .for_each(|((a, b), c)| {
            for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                *a = b + 3.0 * c;
            }
        });
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(20_000, |a| a.parse().expect("ELEMENTS"));
    let rounds: usize = args.next().map_or(15, |a| a.parse().expect("ROUNDS"));
    let pools: Vec<(usize, rayon::ThreadPool)> = [1, 2]
        .into_iter()
        .map(|t| {
            (
                t,
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .unwrap(),
            )
        })
        .collect();

    // The roof: 3 arrays of 256 MiB, far beyond any last-level cache.
    let len = 32 << 20;
    let (mut a, b, c) = (vec![0.0; len], vec![1.0; len], vec![2.0; len]);
    let mut bandwidth = Vec::new();
    for (t, pool) in &pools {
        let s = pool.install(|| best(rounds.min(10), || triad(&mut a, &b, &c)));
        let gbs = 24.0 * len as f64 / s / 1e9;
        println!("triad, {t} thread(s): {gbs:.2} GB/s");
        bandwidth.push(gbs);
    }
    drop((a, b, c));

    let sample = dem_fixtures::sphere(n, 0.1, 1);
    // At rest: a step costs the same whatever the state (no branch on it).
    let mut sim = Simulation::new(sample.clone(), Setup::new(Material::TABLE_I))?;
    let bonds = sim.bonds().clone();
    let nb = bonds.len();
    let inc = bonds.incidence(n);
    let deferred = inc.deferred().len();
    // Bytes per bond and per element, per step.
    let bond_record = size_of::<[u32; 2]>() + size_of::<BeamStiffness>() + size_of::<EndFrames>();
    let far = 2.0 * size_of::<EndLoads>() as f64 * deferred as f64 / nb as f64;
    let v3 = size_of::<Vector3<f64>>();
    let quat = size_of::<UnitQuaternion<f64>>();
    // Load pass: positions and orientations gathered, forces and torques written.
    let load_state = 2 * v3 + quat + v3;
    // Integration: position, velocity, orientation, angular velocity, mass,
    // inertia, force and torque read; the first four written.
    let integrate = (v3 + v3 + quat + v3 + 16 + 2 * v3) + (v3 + v3 + quat + v3);
    let load_bytes = nb as f64 * (bond_record as f64 + far) + (n * load_state) as f64;
    let step_bytes = load_bytes + (n * integrate) as f64;
    println!(
        "{n} elements, {nb} bonds ({:.2} per element), {:.1} % of far ends deferred",
        nb as f64 / n as f64,
        100.0 * deferred as f64 / nb as f64
    );
    println!(
        "compulsory bytes: load pass {:.0} per bond ({bond_record} bond record, {far:.1} deferred far ends, {:.1} element state), whole step {:.0} per bond; working set {:.1} MB",
        load_bytes / nb as f64,
        (n * load_state) as f64 / nb as f64,
        step_bytes / nb as f64,
        step_bytes / 1e6
    );

    let (mut x, mut q) = (
        sample.positions().to_vec(),
        vec![UnitQuaternion::identity(); n],
    );
    dem_fixtures::deform(&mut x, &mut q, 2e-7, 2e-3);
    let (mut f, mut t) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
    let mut buffers = LoadBuffers::default();
    let mut times = vec![[f64::INFINITY; 2]; pools.len()];
    for _ in 0..rounds {
        for (k, (_, pool)) in pools.iter().enumerate() {
            let steps = 20;
            let s = pool.install(|| {
                let t0 = Instant::now();
                let target = sim.step() + steps;
                sim.advance(target, |_| true).expect("a stable step");
                t0.elapsed().as_secs_f64() / steps as f64
            });
            times[k][0] = times[k][0].min(s);
            let s = pool.install(|| {
                best(1, || {
                    bonds
                        .element_loads(&inc, &x, &q, &mut buffers, &mut f, &mut t)
                        .expect("finite loads")
                })
            });
            times[k][1] = times[k][1].min(s);
        }
    }
    for ((th, _), (tm, roof)) in pools.iter().zip(times.iter().zip(&bandwidth)) {
        for (what, s, bytes) in [
            ("whole step", tm[0], step_bytes),
            ("load pass", tm[1], load_bytes),
        ] {
            let gbs = bytes / s / 1e9;
            println!(
                "{what}, {th} thread(s): {:.3} ms, {:.1} ns per bond, {gbs:.2} GB/s compulsory = {:.0} % of the triad",
                s * 1e3,
                s * 1e9 / nb as f64,
                100.0 * gbs / roof
            );
        }
    }
    println!(
        "2 threads over 1: whole step {:.2}x, load pass {:.2}x, triad {:.2}x",
        times[0][0] / times[1][0],
        times[0][1] / times[1][1],
        bandwidth[1] / bandwidth[0]
    );
    Ok(())
}
