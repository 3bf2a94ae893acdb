//! Beam kernel speed per instruction set and rotation measure, robust to a noisy
//! machine: the variants are timed in turn, round after round, and each reports its
//! best and median round.
//!
//! `cargo run --release -p dem-bonds --example kernel_speed -- [ELEMENTS] [ROUNDS]`
//! (defaults 20000 and 40). One thread.

use std::time::Instant;

use dem_bonds::{BeamBonds, BeamLoads, Isa, RotationMeasure};
use dem_geometry::{BondParams, Domain, PackingParams, create_bonds, pack};
use nalgebra::{UnitQuaternion, Vector3};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(20_000, |a| a.parse().expect("ELEMENTS"));
    let rounds: usize = args.next().map_or(40, |a| a.parse().expect("ROUNDS"));
    let mut params = PackingParams::new(Domain::Sphere { diameter: 0.1 }, n);
    params.force_tolerance = 1e-3;
    let p = pack(&params).expect("packing");
    let b = create_bonds(&p.positions, &p.radii, &BondParams::default()).expect("bonds");
    let mut q = vec![UnitQuaternion::identity(); n];
    let mut bonds = BeamBonds::with_material(
        &b.pairs,
        &b.rest_length,
        &p.radii,
        0.6,
        129e9,
        0.3,
        &p.positions,
        &q,
    )
    .expect("beams");
    let mut x = p.positions;
    for (k, (p, o)) in x.iter_mut().zip(q.iter_mut()).enumerate() {
        let s = (k as f64 * 0.618_033_988_75).fract() - 0.5;
        *p += Vector3::new(s, -s, 0.5 * s) * 1e-7;
        *o = UnitQuaternion::from_scaled_axis(Vector3::new(s, 0.2, -s) * 1e-3);
    }
    let variants: Vec<(String, RotationMeasure, Isa)> = [Isa::Portable, Isa::Avx2, Isa::Avx512]
        .into_iter()
        .filter(|isa| isa.available())
        .map(|isa| {
            (
                format!("HalfAngleSine {isa:?}"),
                RotationMeasure::HalfAngleSine,
                isa,
            )
        })
        .chain([(
            "Exact (scalar)".to_string(),
            RotationMeasure::Exact,
            Isa::Portable,
        )])
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let mut times = vec![Vec::new(); variants.len()];
    let mut loads: Vec<BeamLoads> = Vec::new();
    for _ in 0..rounds {
        for (v, (_, measure, isa)) in variants.iter().enumerate() {
            bonds.measure = *measure;
            let t = Instant::now();
            pool.install(|| bonds.compute_on(*isa, &x, &q, &mut loads))
                .expect("loads");
            times[v].push(t.elapsed().as_secs_f64());
        }
    }
    println!(
        "{} elements, {} bonds, {rounds} rounds, 1 thread; best isa: {:?}",
        n,
        bonds.len(),
        Isa::best()
    );
    println!("{:<24} {:>12} {:>12}", "kernel", "best M/s", "median M/s");
    for ((name, _, _), t) in variants.iter().zip(&mut times) {
        t.sort_by(f64::total_cmp);
        let rate = |s: f64| bonds.len() as f64 / s / 1e6;
        println!(
            "{name:<24} {:>12.1} {:>12.1}",
            rate(t[0]),
            rate(t[t.len() / 2])
        );
    }
}
