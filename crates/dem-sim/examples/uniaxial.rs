//! A uniaxial test of a packed box, solved statically: the macroscopic moduli its
//! beams give, with the cost of each part.
//!
//! `cargo run --release -p dem-sim --features statics --example uniaxial -- N [SEED] [SCOPE] [E_MU] [R_TILDE] [explicit [STOP]]`
//! packs a 10 x 10 x 20 mm box of N elements (default settings: volume fraction
//! 0.68, chi 0.25, coordination 13.2 over SCOPE, `interior` or `sample`) and
//! stretches it along z; prints the bulk and nominal readings. With `explicit`,
//! it also runs the same test in time (strain 1e-7, local damping 0.7, to an
//! unbalanced force of 1e-7, or the seventh argument) and prints its readings,
//! their departure from the static ones, and both costs. The rounding of the
//! positions sets a floor on the unbalanced force that grows as the elements
//! shrink: about 3e-8 at 2 000 elements, so at 10 000 give 3e-7.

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
        CoordinationScope::from_name(&arg(2, "interior")).ok_or("SCOPE: sample or interior")?;
    let material = Material {
        young: arg(3, "129e9").parse()?,
        r_tilde: arg(4, "0.6").parse()?,
        ..Material::TABLE_I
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
    let explicit = arg(5, "") == "explicit";
    let mut spec = UniaxialTest::of_domain(&domain, 2)?;
    if explicit {
        spec.strain = 1e-7;
    }
    let t1 = Instant::now();
    let test = Uniaxial::new(&sample, &spec)?;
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
        test.statics().map_or(0, |s| s.free_dofs()),
        test.statics().map_or(0, |s| s.factor_entries()),
    );
    if explicit {
        let stop: f64 = arg(6, "1e-7").parse()?;
        run_explicit(&sample, &test, &material, &r, t_setup + t_solve, stop)?;
    }
    Ok(())
}

/// The explicit damped run of the same test, against the static answer.
fn run_explicit(
    sample: &Sample,
    test: &Uniaxial,
    material: &Material,
    statics: &dem_sim::uniaxial::UniaxialResult,
    static_seconds: f64,
    stop: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let t0 = Instant::now();
    let ([young, poisson, core], end) = test.run_explicit(sample, *material, stop, 200_000)?;
    let seconds = t0.elapsed().as_secs_f64();
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    println!(
        "explicit: {} {} steps ({:.2e} s simulated) E_M {young:.6e} ({:.1e} from static) nu_M {poisson:.6} ({:.1e}) core nu_M {core:.6} ({:.1e}) explicit {seconds:.2} s static {static_seconds:.2} s",
        if end.equilibrium {
            "equilibrium at"
        } else {
            "no equilibrium in"
        },
        end.step,
        end.last.as_ref().map_or(0.0, |r| r.time),
        rel(young, statics.nominal.young),
        rel(poisson, statics.nominal.poisson),
        rel(core, statics.bulk.poisson),
    );
    Ok(())
}
