//! The cost of the pressure membrane per step (`Surface::add_pressure_forces`:
//! the membrane's shape, its volume and the exact gradient), on a packed sphere,
//! against the thread count of the pool it runs in; and the membrane's one-off
//! construction (`Surface::of_specimen`) on the default pool.
//!
//!     cargo run --release -p dem-geometry --example membrane_cost -- 10000 2000
use std::time::Instant;

use dem_geometry::surface::{Membrane, Surface};
use dem_geometry::{Domain, PackingParams, pack};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(Ok(10_000), |s| s.parse())?;
    let calls: usize = args.get(1).map_or(Ok(2000), |s| s.parse())?;
    let p = pack(&PackingParams::new(Domain::Sphere { diameter: 0.1 }, n))?;
    let t0 = Instant::now();
    let surface = Surface::of_specimen(&p.positions, &p.radii)?;
    println!(
        "{n} elements, {} on the membrane, {} triangles, built in {:.1} ms",
        surface.vertices.len(),
        surface.triangles.len(),
        1e3 * t0.elapsed().as_secs_f64()
    );
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let mut forces = vec![nalgebra::Vector3::zeros(); n];
        let mut m = Membrane::default();
        let seconds = pool.install(|| {
            let t0 = Instant::now();
            for k in 0..calls {
                let pressure = 1e9 * (1.0 + k as f64 * 1e-6);
                std::hint::black_box(surface.add_pressure_forces(
                    &p.positions,
                    pressure,
                    &mut m,
                    &mut forces,
                ));
            }
            t0.elapsed().as_secs_f64()
        });
        println!(
            "{threads} thread(s): {:.1} us per call",
            1e6 * seconds / calls as f64
        );
    }
    Ok(())
}
