//! A uniaxial test of a packed box, solved statically: the macroscopic moduli its
//! beams give, with the cost of each part.
//!
//! `cargo run --release -p dem-sim --example uniaxial -- N [SEED] [SCOPE] [E_MU] [R_TILDE]`
//! packs a 10 x 10 x 20 mm box of N elements (default settings: volume fraction
//! 0.68, chi 0.25, coordination 13.2 over SCOPE, `sample` or `interior`) and
//! stretches it along z; prints the bulk and nominal readings.

use std::time::Instant;

use dem_sim::geometry::{BondParams, CoordinationScope, Domain, PackingParams};
use dem_sim::uniaxial::{Uniaxial, UniaxialTest};
use dem_sim::{Material, Sample};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, default: &str| args.get(k).cloned().unwrap_or(default.to_string());
    let n: usize = arg(0, "4000").parse()?;
    let seed: u64 = arg(1, "1").parse()?;
    let scope =
        CoordinationScope::from_name(&arg(2, "sample")).ok_or("SCOPE: sample or interior")?;
    let material = Material {
        young: arg(3, "129e9").parse()?,
        r_tilde: arg(4, "0.6").parse()?,
        ..Material::SILICA
    };
    let domain = Domain::Box {
        lengths: [0.01, 0.01, 0.02],
    };
    let mut packing = PackingParams::new(domain, n);
    packing.seed = seed;
    let t0 = Instant::now();
    let bonds = BondParams {
        scope,
        ..BondParams::default()
    };
    let sample = Sample::pack(&packing, &bonds)?;
    let t_pack = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let test = Uniaxial::new(&sample, &UniaxialTest::of_domain(&domain, 2)?)?;
    let t_setup = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let r = test.run(&sample, &material)?;
    let t_solve = t2.elapsed().as_secs_f64();
    println!(
        "n {n} seed {seed} scope {} bonds {} bulk E_M {:.4e} nu_M {:.4} ({} el) nominal E_M {:.4e} nu_M {:.4} ({} el) balance {:.1e} dofs {} factor {} pack {t_pack:.2} s setup {t_setup:.2} s solve {t_solve:.2} s",
        scope.name(),
        sample.bonds(),
        r.bulk.young,
        r.bulk.poisson,
        r.bulk.elements,
        r.nominal.young,
        r.nominal.poisson,
        r.nominal.elements,
        r.section_balance,
        test.statics().free_dofs(),
        test.statics().factor_entries(),
    );
    Ok(())
}
