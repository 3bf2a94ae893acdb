//! Packing speed: `cargo bench -p dem-geometry --bench packing`.
//!
//! Targets (issue 2, this 2-core machine): 20 000 elements in a sphere in < 10 s,
//! 100 000 in < 60 s. The 1 000 000-element figure comes from
//! `bench/packing_scaling.sh` (one process per size, for its peak memory).

use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use dem_geometry::checks::targets_of;
use dem_geometry::{BondParams, Domain, PackingParams, create_bonds, inspect, pack};

fn sphere(n: usize) -> PackingParams {
    PackingParams::new(Domain::Sphere { diameter: 0.1 }, n)
}

fn bench_pack(c: &mut Criterion) {
    let mut g = c.benchmark_group("pack_sphere");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    for n in [20_000usize, 100_000] {
        let params = sphere(n);
        g.bench_function(format!("{n}"), |b| b.iter(|| pack(&params).unwrap()));
    }
    g.finish();
}

fn bench_bonds_and_checks(c: &mut Criterion) {
    let params = sphere(20_000);
    let p = pack(&params).unwrap();
    let bp = BondParams::default();
    let bonds = create_bonds(&p.positions, &p.radii, &p.boundary, &bp).unwrap();
    let mut g = c.benchmark_group("domain_20000");
    g.sample_size(20);
    g.bench_function("create_bonds", |b| {
        b.iter(|| create_bonds(&p.positions, &p.radii, &p.boundary, &bp).unwrap())
    });
    g.bench_function("inspect", |b| {
        b.iter(|| {
            inspect(
                &params.domain,
                &p.positions,
                &p.radii,
                &p.boundary,
                &bonds,
                &targets_of(&p, &dem_geometry::BondParams::default()),
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench_pack, bench_bonds_and_checks);
criterion_main!(benches);
