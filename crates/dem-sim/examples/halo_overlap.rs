//! What overlapping the halo with the interior bonds could hide, from the cut
//! alone: for each rank, the segments of its load pass that no bond with a ghost
//! end falls in (they could run while the ghosts' positions travel) and the
//! bonds in them. The fused pass sums each element's bonds in bond order within
//! its segment, so the segment is the finest unit that runs early without
//! changing the serial bits.
//!
//! `cargo run --release -p dem-sim --example halo_overlap -- [ELEMENTS] [RANKS]`
//! (defaults 20000 and 2; the test fixture's sphere).

use dem_decomp::{Partition, Subdomain};
use dem_sim::{Material, Setup, Simulation};

fn main() {
    let mut args = std::env::args().skip(1).map(|a| a.parse::<usize>());
    let n = args.next().map_or(Ok(20_000), |a| a).expect("ELEMENTS");
    let ranks = args.next().map_or(Ok(2), |a| a).expect("RANKS");
    let sample = dem_fixtures::sphere(n, 0.01, 5);
    let sim = Simulation::new(sample, Setup::new(Material::TABLE_I)).expect("the run");
    let bonds = sim.bonds();
    let serial = bonds.segment_bounds(n);
    let cuts: Vec<u32> = serial.iter().map(|s| s.1).collect();
    let part = Partition::for_bonds(n, &bonds.pairs, &cuts, ranks).expect("the cut");
    println!("{n} elements over {ranks} ranks:");
    for r in 0..ranks {
        let sub = Subdomain::build(&part, &bonds.pairs, r).expect("the subdomain");
        let plan = sub.segment_plan(&serial).expect("the plan");
        let (own, pairs) = (sub.owned_local(), sub.pairs());
        let mut early = (0, 0);
        let segments: Vec<_> = plan.windows(2).filter(|w| w[1].0 > w[0].0).collect();
        for w in &segments {
            let bonds = &pairs[w[0].0 as usize..w[1].0 as usize];
            if bonds.iter().flatten().all(|&e| own.contains(&(e as usize))) {
                early = (early.0 + 1, early.1 + bonds.len());
            }
        }
        println!(
            "  rank {r}: {} of {} segments ({} of {} bonds, {:.1} %) touch no ghost",
            early.0,
            segments.len(),
            early.1,
            pairs.len(),
            100.0 * early.1 as f64 / pairs.len() as f64
        );
    }
}
