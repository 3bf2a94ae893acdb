//! Time steps of the beams over MPI ranks against the serial run: every rank packs
//! the same sample and sets it vibrating; rank 0 runs it serially first (on the
//! threads `RAYON_NUM_THREADS` gives), then every rank integrates its own elements,
//! its loads from its bonds after the halo; rank 0 gathers the final state,
//! compares it with the serial one bit for bit (exit 1 if any bit differs) and
//! prints the time per step of both and the halo's share.
//!
//!     cargo build --release -p dem-decomp --features mpi --example mpi_steps
//!     RAYON_NUM_THREADS=1 mpirun -np 2 target/release/examples/mpi_steps [ELEMENTS] [STEPS]
//!
//! Defaults: 20000 elements, 300 steps.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use dem_bonds::LoadBuffers;
use dem_decomp::{Mpi, Subdomain, Transport};

fn main() {
    let mut mpi = Mpi::init().expect("MPI initialises once");
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(20_000, |a| a.parse().expect("ELEMENTS"));
    let steps: u64 = args.next().map_or(300, |a| a.parse().expect("STEPS"));
    let sample = dem_fixtures::sphere(n, 0.01, 5);
    let bonds = sample.beams(&dem_sim::Material::TABLE_I).unwrap();
    let (x, r) = (sample.positions(), sample.radii());
    let dt = common::safe_dt(r, &bonds);
    let (rank, ranks) = (mpi.rank(), mpi.size());

    let serial = (rank == 0).then(|| {
        let mut el = common::elements(x, r, 0..n);
        let mut field = common::Serial {
            bonds: &bonds,
            inc: bonds.incidence(n),
            buffers: LoadBuffers::default(),
        };
        let mut it = common::integrator(dt);
        it.initialize(&mut el, &mut field).unwrap();
        let t0 = Instant::now();
        it.advance(&mut el, &mut field, steps, |_| true).unwrap();
        (el, t0.elapsed().as_secs_f64() / steps as f64)
    });

    let part = common::partition(&bonds, n, ranks);
    let sub = Subdomain::build(&part, &bonds.pairs, rank).unwrap();
    let plan = bonds.segment_bounds(n);
    // Each rank builds its field, then all start together.
    let mut field = common::Rank::new(&sub, &bonds, &plan, &mut mpi);
    let own = sub.owned();
    let mut el = common::elements(x, r, own.start as usize..own.end as usize);
    let mut it = common::integrator(dt);
    it.initialize(&mut el, &mut field).unwrap();
    field.halo_seconds = 0.0;
    field.transport.all_gather(&[]).unwrap();
    let t0 = Instant::now();
    it.advance(&mut el, &mut field, steps, |_| true).unwrap();
    let per_step = t0.elapsed().as_secs_f64() / steps as f64;
    let halo = field.halo_seconds / steps as f64;
    let state = common::state(&el);
    let gathered = mpi.all_gather(&state).unwrap();
    let times = mpi.all_gather(&[per_step, halo]).unwrap();
    if let Some((s, serial_step)) = serial {
        let want: Vec<u64> = common::state(&s).iter().map(|c| c.to_bits()).collect();
        let got: Vec<u64> = gathered.concat().iter().map(|c| c.to_bits()).collect();
        let differ =
            got.len().abs_diff(want.len()) + got.iter().zip(&want).filter(|(a, b)| a != b).count();
        let slowest = times.iter().map(|t| t[0]).fold(0.0, f64::max);
        let halo = times.iter().map(|t| t[1]).fold(0.0, f64::max);
        let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all".into());
        println!(
            "{n} elements, {steps} steps, {ranks} MPI ranks of {threads} thread(s): {differ} of {} state components differ from the serial run",
            want.len()
        );
        println!(
            "serial {:.3} ms per step; distributed {:.3} ms per step (slowest rank), {:.2}x; halo {:.1} us per step ({:.1} % of the step)",
            serial_step * 1e3,
            slowest * 1e3,
            serial_step / slowest,
            halo * 1e6,
            100.0 * halo / slowest
        );
        if differ > 0 {
            std::process::exit(1);
        }
    }
}
