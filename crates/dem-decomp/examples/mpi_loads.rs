//! The decomposed load pass under MPI, checked against the serial pass bit for bit:
//! every rank packs the same sample, evaluates its bonds from its owned elements
//! and the halo, and rank 0 compares the gathered loads with its own serial pass.
//!
//!     cargo build --release -p dem-decomp --features mpi --example mpi_loads
//!     mpirun -np 4 target/release/examples/mpi_loads [ELEMENTS]
//!
//! Prints on rank 0 the comparison (and exits 1 when any load differs), then the
//! time of one forward halo (positions and orientations), the fastest and the
//! median of 500 on the slowest rank.

#[path = "../tests/common/mod.rs"]
mod common;

use dem_decomp::{Mpi, Subdomain, Transport};

fn main() {
    let mut mpi = Mpi::init().expect("MPI initialises once");
    let n: usize = std::env::args()
        .nth(1)
        .map_or(12_000, |a| a.parse().expect("ELEMENTS is a count"));
    let (x, q, bonds) = common::sample(n);
    let ranks = mpi.size();
    let part = common::partition(&bonds, n, ranks);
    let sub = Subdomain::build(&part, &bonds.pairs, mpi.rank()).unwrap();
    let plan = bonds.segment_bounds(n);
    let mine = common::rank_loads(&sub, &bonds, &plan, &x, &q, &mut mpi);
    let gathered = mpi.all_gather(&mine).unwrap();
    let ghosts = mpi.all_gather(&[sub.ghosts() as f64]).unwrap();
    if mpi.rank() == 0 {
        let serial = common::serial_loads(&x, &q, &bonds);
        let got: Vec<u64> = gathered.concat().iter().map(|v| v.to_bits()).collect();
        let differ = got.len().abs_diff(serial.len())
            + got.iter().zip(&serial).filter(|(a, b)| a != b).count();
        let ghosts: Vec<usize> = ghosts.iter().map(|g| g[0] as usize).collect();
        println!(
            "{ranks} MPI ranks, {n} elements: {differ} of {} load components differ from the serial pass; ghosts per rank {ghosts:?}",
            serial.len()
        );
        if differ > 0 {
            std::process::exit(1);
        }
    }
    let (fastest, median) = common::halo_seconds(&sub, &x, &q, &mut mpi, 500);
    let sent = (sub.halo().sent() * 7 * 8) as f64;
    let all = mpi.all_gather(&[fastest, median, sent]).unwrap();
    if mpi.rank() == 0 {
        let worst = |k: usize| all.iter().map(|v| v[k]).fold(0.0, f64::max);
        println!(
            "halo: {:.1} kB sent by the busiest rank; one exchange {:.1} us fastest, {:.1} us median (slowest rank)",
            worst(2) / 1e3,
            worst(0) * 1e6,
            worst(1) * 1e6
        );
    }
}
