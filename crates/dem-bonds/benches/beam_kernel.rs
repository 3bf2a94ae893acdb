//! Beam kernel and force loop speed: `cargo bench -p dem-bonds --bench beam_kernel`.
//!
//! A 20 000-element bonded sphere (132 000 bonds, Z-ordered as `dem pack` makes it),
//! slightly deformed; one and two threads. Throughput is in bond updates per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dem_bonds::{BeamBonds, BeamLoads, Isa, RotationMeasure};
use dem_sim::Material;
use nalgebra::{UnitQuaternion, Vector3};

/// The 100 mm silica sphere of `n` elements, slightly deformed, with its beams.
fn sample(n: usize) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>, BeamBonds) {
    let s = dem_fixtures::sphere(n, 0.1, 1);
    let bonds = s.beams(&Material::TABLE_I).unwrap();
    let (mut x, mut q) = (s.positions().to_vec(), vec![UnitQuaternion::identity(); n]);
    dem_fixtures::deform(&mut x, &mut q, 2e-7, 2e-3);
    (x, q, bonds)
}

fn bench(c: &mut Criterion) {
    let (x, q, mut bonds) = sample(20_000);
    let inc = bonds.incidence(x.len());
    let mut g = c.benchmark_group("beam_20000_elements");
    g.throughput(Throughput::Elements(bonds.len() as u64));
    for measure in [RotationMeasure::Exact, RotationMeasure::HalfAngleSine] {
        bonds.measure = measure;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let mut loads: Vec<BeamLoads> = Vec::new();
        g.bench_function(format!("bond_loads_{measure:?}_1_thread"), |b| {
            b.iter(|| pool.install(|| bonds.compute(&x, &q, &mut loads).unwrap()))
        });
    }
    bonds.measure = RotationMeasure::default();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512] {
        if !isa.available() {
            continue;
        }
        let mut loads: Vec<BeamLoads> = Vec::new();
        g.bench_function(format!("bond_loads_{isa:?}_1_thread"), |b| {
            b.iter(|| one.install(|| bonds.compute_on(isa, &x, &q, &mut loads).unwrap()))
        });
    }
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut loads: Vec<BeamLoads> = Vec::new();
        g.bench_function(format!("bond_loads_{threads}_threads"), |b| {
            b.iter(|| pool.install(|| bonds.compute(&x, &q, &mut loads).unwrap()))
        });
        let (mut f, mut t) = (
            vec![Vector3::zeros(); x.len()],
            vec![Vector3::zeros(); x.len()],
        );
        g.bench_function(format!("loads_and_accumulate_{threads}_threads"), |b| {
            b.iter(|| {
                pool.install(|| {
                    bonds.compute(&x, &q, &mut loads).unwrap();
                    bonds.accumulate(&inc, &loads, &mut f, &mut t);
                })
            })
        });
        let mut far = dem_bonds::LoadBuffers::default();
        g.bench_function(format!("element_loads_fused_{threads}_threads"), |b| {
            b.iter(|| {
                pool.install(|| {
                    bonds
                        .element_loads(&inc, &x, &q, &mut far, &mut f, &mut t)
                        .unwrap()
                })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
