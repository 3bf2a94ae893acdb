//! The skin in tension (docs/calibration.md): a prism stretched statically with the
//! shipped calibration's bond parameters for Table I silica (72 GPa, 0.17), read
//! both ways (nominal: the whole section; bulk: inside a one-diameter skin), for
//! each skin factor given. The factor scales the Young's modulus of the bonds
//! between two surface elements (`Material::skin`, the shipped rule) or, with
//! `--rule either`, of every bond with one surface element.
//!
//!     cargo run --release -p dem-sim --features statics --example skin_study -- box 5000 1 1.0,1.5,2.0
//!     cargo run --release -p dem-sim --features statics --example skin_study -- cylinder 10000 2 1.5 --rule either
//!     cargo run --release -p dem-sim --features statics --example skin_study -- cube 5000 1 1.0 --carved
//!
//! Shapes: `box` (10 x 10 x 20 mm along z), `cube` (15 x 12 x 12 mm along x),
//! `cylinder` (12 x 24 mm along z). `--carved` packs a domain 1.5 times larger and
//! keeps the elements inside the prism (no wall to pack against); `--r-tilde R`
//! tries another radius ratio (the moduli then depart from 72 GPa, the ratio
//! nominal / bulk is what to read). `--explicit STOP` runs the same test in time
//! instead of solving it (strain 1e-7, local damping 0.7, to an unbalanced force
//! of STOP; no factorisation, so it reaches sizes the static solve's memory does
//! not: the 100 000-element cylinder) and reads the nominal E_M and nu_M.
//!
//!     cargo run --release -p dem-sim --features statics --example skin_study -- cylinder 100000 5 1.5 --explicit 1e-6

use dem_sim::geometry::{BondParams, Domain, PackingParams, pack};
use dem_sim::uniaxial::{Uniaxial, UniaxialTest};
use dem_sim::{Material, Sample};

/// The shipped calibration's parameters for 72 GPa, 0.17 (`dem check` prints them).
const YOUNG_MICRO: f64 = 1.0758e11;
const R_TILDE: f64 = 0.6389;

// Long: a study script top to bottom: arguments, the specimen, each factor's test, the table.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "skin_study SHAPE N SEED FACTORS [--rule both|either] [--carved] [--r-tilde R] [--explicit STOP]";
    let [shape, n, seed, factors] = [0, 1, 2, 3].map(|k| args.get(k).cloned());
    let (Some(shape), Some(n), Some(seed), Some(factors)) = (shape, n, seed, factors) else {
        return Err(usage.into());
    };
    let n: usize = n.parse()?;
    let seed: u64 = seed.parse()?;
    let factors: Vec<f64> = factors
        .split(',')
        .map(str::parse)
        .collect::<Result<_, _>>()?;
    let flag = |name: &str| args.iter().position(|a| a == name).map(|k| args.get(k + 1));
    let either = match flag("--rule") {
        None => false,
        Some(Some(r)) if r == "both" => false,
        Some(Some(r)) if r == "either" => true,
        _ => return Err(format!("--rule is `both` or `either`; {usage}").into()),
    };
    let r_tilde = match flag("--r-tilde") {
        None => R_TILDE,
        Some(Some(r)) => r.parse()?,
        Some(None) => return Err(usage.into()),
    };
    let explicit: Option<f64> = match flag("--explicit") {
        None => None,
        Some(Some(s)) => Some(s.parse()?),
        Some(None) => return Err(usage.into()),
    };
    let carved = args.iter().any(|a| a == "--carved");
    let (domain, axis) = match shape.as_str() {
        "box" => (
            Domain::Box {
                lengths: [0.01, 0.01, 0.02],
            },
            2,
        ),
        "cube" => (
            Domain::Box {
                lengths: [0.015, 0.012, 0.012],
            },
            0,
        ),
        "cylinder" => (
            Domain::Cylinder {
                diameter: 0.012,
                height: 0.024,
            },
            2,
        ),
        _ => return Err(format!("unknown shape `{shape}`; {usage}").into()),
    };
    let sample = if carved {
        let mut p = PackingParams::new(domain.scaled(1.5), (n as f64 * 3.375) as usize);
        p.seed = seed;
        let pk = dem_sim::geometry::pack(&p)?;
        let keep: Vec<usize> = (0..pk.positions.len())
            .filter(|&i| domain.depth(&pk.positions[i]) >= pk.radii[i])
            .collect();
        let x: Vec<_> = keep.iter().map(|&i| pk.positions[i]).collect();
        let r: Vec<f64> = keep.iter().map(|&i| pk.radii[i]).collect();
        let b = pack::boundary_flags(&domain, &x, pk.r_mean);
        let bonds = dem_sim::geometry::create_bonds(&x, &r, &b, &BondParams::default())?;
        Sample::new(x, r, b, bonds.pairs, bonds.rest_length)?
    } else {
        let mut p = PackingParams::new(domain, n);
        p.seed = seed;
        Sample::pack(&p, &BondParams::default())?
    };
    let on_surface = sample.surface_elements();
    let mut spec = UniaxialTest::of_domain(&domain, axis)?;
    if explicit.is_some() {
        spec.strain = 1e-7;
    }
    let test = match explicit {
        Some(_) => Uniaxial::explicit(&sample, &spec)?,
        None => Uniaxial::new(&sample, &spec)?,
    };
    let rule = if either { "either" } else { "both" };
    println!(
        "{shape} {} elements seed {seed}{}, r_tilde {r_tilde}, rule {rule}",
        sample.len(),
        if carved { " (carved)" } else { "" }
    );
    for skin in factors {
        if let Some(stop) = explicit {
            if either {
                return Err("--explicit runs the shipped rule only (no --rule either)".into());
            }
            explicit_run(&sample, &test, skin, r_tilde, stop)?;
            continue;
        }
        let beams = if either {
            let mut beams = sample.beams(&Material {
                young: YOUNG_MICRO,
                r_tilde,
                skin: 1.0,
                ..Material::TABLE_I
            })?;
            for k in 0..beams.len() {
                let [i, j] = beams.pairs[k].map(|e| e as usize);
                if on_surface[i] || on_surface[j] {
                    let mut s = beams.sections()[k];
                    s.young *= skin;
                    beams.set_section(k, s);
                }
            }
            beams
        } else {
            sample.beams(&Material {
                young: YOUNG_MICRO,
                r_tilde,
                skin,
                ..Material::TABLE_I
            })?
        };
        let r = test.run_with(beams.stiffness())?;
        println!(
            "skin {skin}: nominal E_M {:+.2} % nu_M {:.4}; bulk E_M {:+.2} % nu_M {:.4}; nominal / bulk {:+.2} %",
            (r.nominal.young / 72e9 - 1.0) * 100.0,
            r.nominal.poisson,
            (r.bulk.young / 72e9 - 1.0) * 100.0,
            r.bulk.poisson,
            (r.nominal.young / r.bulk.young - 1.0) * 100.0
        );
    }
    Ok(())
}

/// The test in time: a damped explicit run to equilibrium, read as a test machine
/// reads it (`Uniaxial::explicit_reading`).
fn explicit_run(
    sample: &Sample,
    test: &Uniaxial,
    skin: f64,
    r_tilde: f64,
    stop: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let t0 = std::time::Instant::now();
    let material = Material {
        young: YOUNG_MICRO,
        r_tilde,
        skin,
        ..Material::TABLE_I
    };
    let ([young, poisson, core], end) = test.run_explicit(sample, material, stop, 2_000_000)?;
    println!(
        "skin {skin} (explicit, {} {} steps, {:.0} s): nominal E_M {:+.2} % nu_M {poisson:.4}; core nu_M {core:.4}",
        if end.equilibrium {
            "equilibrium at"
        } else {
            "no equilibrium in"
        },
        end.step,
        t0.elapsed().as_secs_f64(),
        (young / 72e9 - 1.0) * 100.0,
    );
    Ok(())
}
