//! Cost of one full step (beam loads, accumulation, Verlet, rotation update) on the
//! 20 000-element silica sphere, and of the integration alone (the same step with
//! no force field): `cargo bench -p dem-integrate --bench step`.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dem_integrate::{Elements, ForceField, Integrator, RotationScheme, stable_time_step};
use nalgebra::Vector3;

/// Loads that cost nothing: what is left of a step is the integrator's own work.
struct Held;
impl ForceField for Held {
    fn loads(
        &mut self,
        _step: u64,
        _time: f64,
        _: &Elements,
        _: &mut [Vector3<f64>],
        _: &mut [Vector3<f64>],
    ) -> Result<(), dem_integrate::LoadError> {
        Ok(())
    }
}

fn bench(c: &mut Criterion) {
    let (el0, field0) = common::silica_sample(20_000, 0.1);
    let mut g = c.benchmark_group("step_20000_elements");
    g.throughput(Throughput::Elements(field0.bonds().len() as u64));
    g.sample_size(30);
    for scheme in [
        RotationScheme::QuaternionVerlet,
        RotationScheme::ExponentialMap,
    ] {
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut el = el0.clone();
            let mut field = common::BeamField::new(field0.bonds().clone(), el.len(), false);
            common::shake(&mut el, 1e-3, 1.0);
            let stable = stable_time_step(&el.mass, &el.inertia, &field.stiffnesses()).unwrap();
            let mut it = Integrator::new(0.5 * stable.critical, scheme);
            it.initialize(&mut el, &mut field).unwrap();
            g.bench_function(format!("{scheme:?}_{threads}_threads"), |b| {
                b.iter(|| pool.install(|| it.step(&mut el, &mut field).unwrap()))
            });
            // The forces of the last step stay as they are (`Held`), so the state
            // keeps moving as in a run.
            g.bench_function(
                format!("{scheme:?}_integration_only_{threads}_threads"),
                |b| b.iter(|| pool.install(|| it.step(&mut el, &mut Held).unwrap())),
            );
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
