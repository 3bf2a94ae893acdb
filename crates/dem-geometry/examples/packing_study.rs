//! What each step of volume fraction costs in overlap: packs a sphere at a series of
//! volume fractions and seeds and prints one markdown row per fraction.
//!
//! ```text
//! cargo run --release -p dem-geometry --example packing_study -- [N] [SEEDS] [FRACTIONS] [TOLERANCE]
//! cargo run --release -p dem-geometry --example packing_study -- 20000 3 0.60,0.64,0.68
//! ```
//!
//! Overlaps are in mean radii. "contacts" is the number of overlapping pairs per
//! element (twice the pairs over N), the mechanical coordination of the packing.

use std::time::Instant;

use dem_geometry::checks::targets_of;
use dem_geometry::{BondParams, Domain, PackingParams, create_bonds, inspect, pack};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args
        .next()
        .map_or(20_000, |s| s.parse().expect("N: an element count"));
    let seeds: u64 = args
        .next()
        .map_or(3, |s| s.parse().expect("SEEDS: a count"));
    let fractions: Vec<f64> = args.next().map_or_else(
        || {
            vec![
                0.60, 0.62, 0.63, 0.64, 0.645, 0.65, 0.66, 0.67, 0.68, 0.69, 0.70, 0.72,
            ]
        },
        |s| {
            s.split(',')
                .map(|v| v.parse().expect("FRACTIONS: comma-separated numbers"))
                .collect()
        },
    );
    let tolerance: f64 = args.next().map_or(2e-4, |s| {
        s.parse().expect("TOLERANCE: the RMS force tolerance")
    });
    println!(
        "sphere, {n} elements, force tolerance {tolerance:.1e}, chi 0.25, coordination 13.2, {seeds} seeds (mean over seeds; max = largest over seeds)\n"
    );
    println!(
        "| volume fraction | bulk fraction | contacts per element | mean overlap | p99 overlap | max overlap | bond cut-off gap | iterations | seconds |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for &vf in &fractions {
        let mut rows = Vec::new();
        for seed in 1..=seeds {
            let mut params = PackingParams::new(Domain::Sphere { diameter: 0.1 }, n);
            params.volume_fraction = vf;
            params.seed = seed;
            params.force_tolerance = tolerance;
            let t = Instant::now();
            let p = pack(&params).expect("valid parameters");
            let secs = t.elapsed().as_secs_f64();
            let bonds = create_bonds(&p.positions, &p.radii, &p.boundary, &BondParams::default())
                .expect("bonds");
            let r = inspect(
                &params.domain,
                &p.positions,
                &p.radii,
                &p.boundary,
                &bonds,
                &targets_of(&p, &dem_geometry::BondParams::default()),
            )
            .expect("report");
            let mut per: Vec<f64> = r.overlaps.per_element.clone();
            per.sort_by(f64::total_cmp);
            let p99 = per[(0.99 * (per.len() - 1) as f64) as usize];
            rows.push([
                r.bulk_volume_fraction.unwrap_or(f64::NAN),
                2.0 * r.overlaps.pairs as f64 / n as f64,
                r.overlaps.mean,
                p99,
                r.overlaps.max,
                bonds.cutoff_gap / p.r_mean,
                p.stats.iterations as f64,
                secs,
            ]);
        }
        let mean = |k: usize| rows.iter().map(|r| r[k]).sum::<f64>() / rows.len() as f64;
        let max = |k: usize| rows.iter().map(|r| r[k]).fold(f64::NEG_INFINITY, f64::max);
        println!(
            "| {vf:.3} | {:.4} | {:.2} | {:.4} | {:.4} | {:.4} | {:.3} | {:.0} | {:.2} |",
            mean(0),
            mean(1),
            mean(2),
            mean(3),
            max(4),
            mean(5),
            mean(6),
            mean(7)
        );
    }
}
