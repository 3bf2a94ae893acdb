//! Cost of the virial stage: `cargo bench -p dem-virial --bench virial`.
//!
//! The 20 000-element silica sphere (132 000 bonds), slightly deformed: one
//! evaluation of Eq. 12 with each effective volume, on 1 and 2 threads, beside one
//! evaluation of the beam loads it reads.

use criterion::{Criterion, criterion_group, criterion_main};
use dem_bonds::BeamLoads;
use dem_sim::Material;
use dem_virial::{EffectiveVolume, Virial, VirialParams, compute, n_mean};
use nalgebra::{UnitQuaternion, Vector3};

fn bench(c: &mut Criterion) {
    let n = 20_000;
    let sample = dem_fixtures::sphere(n, 0.1, 1);
    let bonds = sample.beams(&Material::TABLE_I).unwrap();
    let q = vec![UnitQuaternion::identity(); n];
    // Compressed by 1e-4 and shaken by 1e-8 m.
    let x: Vec<Vector3<f64>> = sample
        .positions()
        .iter()
        .enumerate()
        .map(|(k, v)| v * (1.0 - 1e-4) + dem_fixtures::wobble(k) * 1e-8)
        .collect();
    let mut loads: Vec<BeamLoads> = Vec::new();
    bonds.compute(&x, &q, &mut loads).unwrap();
    let inc = bonds.incidence(n);
    let nm = n_mean(&inc, sample.boundary()).unwrap();
    let mut g = c.benchmark_group("virial_20000_elements");
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        for volume in [EffectiveVolume::Constant, EffectiveVolume::ShapeCorrected] {
            let vp = VirialParams {
                volume,
                n_mean: nm,
                shape_correction: 1.0,
            };
            let mut out = Virial::default();
            g.bench_function(format!("{}_{threads}_threads", volume.name()), |bch| {
                bch.iter(|| {
                    pool.install(|| {
                        compute(
                            &vp,
                            &inc,
                            &bonds.pairs,
                            &x,
                            sample.radii(),
                            &|k| loads[k].f1,
                            &mut out,
                        )
                    })
                })
            });
        }
        let mut l2 = Vec::new();
        g.bench_function(format!("beam_loads_{threads}_threads"), |bch| {
            bch.iter(|| pool.install(|| bonds.compute(&x, &q, &mut l2).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
