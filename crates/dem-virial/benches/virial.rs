//! Cost of the virial stage: `cargo bench -p dem-virial --bench virial`.
//!
//! The 20 000-element silica sphere (132 000 bonds), slightly deformed: one
//! evaluation of Eq. 12 with each effective volume, on 1 and 2 threads, beside one
//! evaluation of the beam loads it reads.

use criterion::{Criterion, criterion_group, criterion_main};
use dem_bonds::{BeamBonds, BeamLoads};
use dem_geometry::{BondParams, Domain, PackingParams, create_bonds, pack};
use dem_virial::{EffectiveVolume, Virial, VirialParams, compute, n_mean};
use nalgebra::{UnitQuaternion, Vector3};

fn bench(c: &mut Criterion) {
    let n = 20_000;
    let mut params = PackingParams::new(Domain::Sphere { diameter: 0.1 }, n);
    params.force_tolerance = 1e-3;
    let p = pack(&params).unwrap();
    let b = create_bonds(&p.positions, &p.radii, &BondParams::default()).unwrap();
    let q = vec![UnitQuaternion::identity(); n];
    let bonds = BeamBonds::with_material(
        &b.pairs,
        &b.rest_length,
        &p.radii,
        0.6,
        129e9,
        0.3,
        &p.positions,
        &q,
    )
    .unwrap();
    let x: Vec<Vector3<f64>> = p
        .positions
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let s = (k as f64 * 0.618_033_988_75).fract() - 0.5;
            v * (1.0 - 1e-4) + Vector3::new(s, -s, 0.5 * s) * 1e-8
        })
        .collect();
    let mut loads: Vec<BeamLoads> = Vec::new();
    bonds.compute(&x, &q, &mut loads).unwrap();
    let inc = bonds.incidence(n);
    let nm = n_mean(&inc, &p.boundary).unwrap();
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
                            &p.radii,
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
