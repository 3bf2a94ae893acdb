//! Beam kernel speed per instruction set and rotation measure, robust to a noisy
//! machine: the variants are timed in turn, round after round, and each reports its
//! best and median round.
//!
//! `cargo run --release -p dem-bonds --example kernel_speed -- [ELEMENTS] [ROUNDS]`
//! (defaults 20000 and 40). One thread.

use std::time::Instant;

use dem_bonds::{BeamLoads, Isa, RotationMeasure};
use dem_sim::Material;
use nalgebra::{UnitQuaternion, Vector3};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(20_000, |a| a.parse().expect("ELEMENTS"));
    let rounds: usize = args.next().map_or(40, |a| a.parse().expect("ROUNDS"));
    let s = dem_fixtures::sphere(n, 0.1, 1);
    let mut bonds = s.beams(&Material::TABLE_I).expect("beams");
    let (mut x, mut q) = (s.positions().to_vec(), vec![UnitQuaternion::identity(); n]);
    dem_fixtures::deform(&mut x, &mut q, 2e-7, 2e-3);
    // (name, measure, isa, summed on the elements: None = loads only, Some(fused)).
    let mut variants: Vec<(String, RotationMeasure, Isa, Option<bool>)> =
        [Isa::Portable, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|isa| isa.available())
            .map(|isa| {
                (
                    format!("HalfAngleSine {isa:?}"),
                    RotationMeasure::HalfAngleSine,
                    isa,
                    None,
                )
            })
            .collect();
    let best = Isa::best();
    variants.extend([
        (
            "Exact (scalar)".to_string(),
            RotationMeasure::Exact,
            Isa::Portable,
            None,
        ),
        (
            "loads, accumulate".to_string(),
            RotationMeasure::HalfAngleSine,
            best,
            Some(false),
        ),
        (
            "element_loads (fused)".to_string(),
            RotationMeasure::HalfAngleSine,
            best,
            Some(true),
        ),
    ]);
    // KERNEL_SPEED_ONLY=text keeps the variants whose name contains it (profiling).
    if let Ok(only) = std::env::var("KERNEL_SPEED_ONLY") {
        variants.retain(|v| v.0.contains(&only));
    }
    let incidence = bonds.incidence(n);
    let (mut f, mut t) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
    let mut far = dem_bonds::LoadBuffers::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let mut times = vec![Vec::new(); variants.len()];
    let mut loads: Vec<BeamLoads> = Vec::new();
    for _ in 0..rounds {
        for (v, (_, measure, isa, sum)) in variants.iter().enumerate() {
            bonds.measure = *measure;
            let start = Instant::now();
            pool.install(|| match sum {
                None => bonds.compute_on(*isa, &x, &q, &mut loads),
                Some(false) => bonds.compute_on(*isa, &x, &q, &mut loads).map(|()| {
                    bonds.accumulate(&incidence, &loads, &mut f, &mut t);
                }),
                Some(true) => {
                    bonds.element_loads_on(*isa, &incidence, &x, &q, &mut far, &mut f, &mut t)
                }
            })
            .expect("loads");
            times[v].push(start.elapsed().as_secs_f64());
        }
    }
    println!(
        "{} elements, {} bonds, {rounds} rounds, 1 thread; best isa: {:?}",
        n,
        bonds.len(),
        Isa::best()
    );
    println!("{:<24} {:>12} {:>12}", "kernel", "best M/s", "median M/s");
    for ((name, ..), t) in variants.iter().zip(&mut times) {
        t.sort_by(f64::total_cmp);
        let rate = |s: f64| bonds.len() as f64 / s / 1e6;
        println!(
            "{name:<24} {:>12.1} {:>12.1}",
            rate(t[0]),
            rate(t[t.len() / 2])
        );
    }
}
