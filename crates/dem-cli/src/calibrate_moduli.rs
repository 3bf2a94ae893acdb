//! `dem calibrate`: the micro-macro relations of Eq. 7 from a sweep of uniaxial
//! tests (docs/calibration.md), written as a calibration file.
//!
//! For each packing seed, a prism is packed and bonded, and its uniaxial test
//! (`dem_sim::uniaxial`, static solver) is run at every `r_tilde` of the sweep, the
//! points in parallel; the bulk reading gives `E_M / E_mu` and `nu_M`. One more test
//! at twice `E_mu` checks that `E_M` is proportional to `E_mu`. Then `f` and `g` are
//! fitted (`dem_sim::calibration`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use dem_geometry::Domain;
use dem_sim::calibration::{Calibration, CalibrationPoint, Fit};

use crate::calibration::{CalibratedPacking, ModuliFile, ModuliRecord, packing};
use dem_sim::uniaxial::{Uniaxial, UniaxialTest};
use dem_sim::{Material, Sample};

use crate::error::CliError;

/// What `dem calibrate` is asked.
#[derive(Clone, Debug)]
pub struct CalibrateArgs {
    /// The calibration file to write.
    pub output: PathBuf,
    /// Elements per sample.
    pub n: usize,
    /// Packing seeds: one sample each.
    pub seeds: Vec<u64>,
    /// The sweep.
    pub r_tilde: Vec<f64>,
    /// The command line, recorded in the file.
    pub command: String,
}

/// The default sweep: `r_tilde` 0.2 to 1.0 by 0.1.
pub fn default_r_tilde() -> Vec<f64> {
    (2..=10).map(|k| k as f64 / 10.0).collect()
}

/// What a calibration made: the fit and the text of its file.
pub struct CalibrateOutcome {
    /// The fitted relations.
    pub calibration: Calibration,
    /// Wall time (s).
    pub seconds: f64,
    /// Largest relative departure from `E_M` proportional to `E_mu`.
    pub proportionality_error: f64,
}

/// The first value of `v` that appears earlier in it.
fn repeated<T: PartialEq + Copy>(v: &[T]) -> Option<T> {
    v.iter()
        .enumerate()
        .find(|(k, x)| v[..*k].contains(x))
        .map(|(_, &x)| x)
}

/// Runs the calibration and writes its file.
/// `stop` (Ctrl-C) is polled by the packing and between the uniaxial sweeps: the
/// command then stops with nothing written.
// Long: the calibration in order: memory check, the sweep, the fit, the file, each failure located.
pub fn calibrate(
    args: &CalibrateArgs,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<CalibrateOutcome, CliError> {
    if args.seeds.is_empty() {
        return Err(CliError::Input("`--seeds`: at least one seed".into()));
    }
    if let Some(r) = args.r_tilde.iter().find(|r| !(**r > 0.0 && **r <= 1.0)) {
        return Err(CliError::Input(format!(
            "`--r-tilde` = {r} is not allowed: expected values in (0, 1]"
        )));
    }
    if let Some(s) = repeated(&args.seeds) {
        return Err(CliError::Input(format!(
            "`--seeds`: {s} is given twice: expected distinct seeds (each is one sample; a repeat weighs it twice in the fits)"
        )));
    }
    if let Some(r) = repeated(&args.r_tilde) {
        return Err(CliError::Input(format!(
            "`--r-tilde`: {r} is given twice: expected distinct values (a repeat weighs that point twice in the fits)"
        )));
    }
    if args.r_tilde.len() < 3 {
        return Err(CliError::Input(
            "`--r-tilde`: at least three values, to fit and to judge a fit".into(),
        ));
    }
    let _lock = crate::commands::claim_output(&args.output, &[])?;
    let t0 = Instant::now();
    let base = Material::TABLE_I;
    let mut points = Vec::new();
    let mut proportionality = 0.0f64;
    for &seed in &args.seeds {
        let (p, b) = packing(args.n, seed);
        crate::commands::check_memory(
            p.memory_estimate(),
            "packing the calibration sample",
            "use fewer elements (--n)",
        )?;
        let stopped = || {
            CliError::Interrupted(format!(
                "stopped by Ctrl-C (seed {seed}): nothing written, {} unchanged",
                args.output.display()
            ))
        };
        let go_on = || !stop.load(std::sync::atomic::Ordering::Relaxed);
        let sample = Sample::pack_until(&p, &b, go_on).map_err(|e| match e {
            dem_sim::SampleError::Packing(dem_sim::geometry::GeometryError::Interrupted) => {
                stopped()
            }
            e => CliError::Input(format!("packing seed {seed}: {e}")),
        })?;
        let test =
            UniaxialTest::of_domain(&p.domain, 2).map_err(|e| CliError::Input(e.to_string()))?;
        let u = Uniaxial::new(&sample, &test).map_err(|e| CliError::Input(e.to_string()))?;
        // Each solve in flight holds its factor (8 bytes an entry) and the matrix.
        let in_flight = rayon::current_num_threads().min(args.r_tilde.len() + 1);
        crate::commands::check_memory(
            in_flight
                * 8
                * u.statics()
                    .map_or(0, |s| s.factor_entries() + 200 * s.free_dofs()),
            "the factorisations of the uniaxial tests",
            "use fewer elements (--n) or fewer threads (--threads)",
        )?;
        let materials: Vec<Material> = args
            .r_tilde
            .iter()
            .map(|&r_tilde| Material { r_tilde, ..base })
            .chain(std::iter::once(Material {
                young: 2.0 * base.young,
                r_tilde: args.r_tilde[args.r_tilde.len() / 2],
                ..base
            }))
            .collect();
        let results = u
            .sweep(&sample, &materials)
            .map_err(|e| CliError::Failure(format!("uniaxial test, seed {seed}: {e}")))?;
        if !go_on() {
            return Err(stopped());
        }
        let k = args.r_tilde.len() / 2;
        let twice = results[args.r_tilde.len()].bulk.young;
        proportionality = proportionality.max((twice / (2.0 * results[k].bulk.young) - 1.0).abs());
        for (m, r) in materials.iter().zip(&results).take(args.r_tilde.len()) {
            points.push(CalibrationPoint {
                r_tilde: m.r_tilde,
                seed,
                young_ratio: r.bulk.young / m.young,
                poisson: r.bulk.poisson,
            });
        }
    }
    let calibration = Calibration::fit(points).map_err(|e| CliError::Failure(e.0))?;
    let seconds = t0.elapsed().as_secs_f64();
    let (p, b) = packing(args.n, args.seeds[0]);
    let Domain::Box { lengths } = p.domain else {
        unreachable!("the calibration packs a box")
    };
    let record = ModuliFile {
        calibration: ModuliRecord {
            code_version: env!("CARGO_PKG_VERSION").to_string(),
            command: args.command.clone(),
            test: "uniaxial along z, static solve (dem_sim::uniaxial)".to_string(),
            reading: "bulk".to_string(),
            young_micro: base.young,
            poisson_micro: base.poisson,
            packing: CalibratedPacking {
                shape: "box".to_string(),
                lengths,
                n: args.n,
                chi: p.chi,
                volume_fraction: p.volume_fraction,
                coordination: b.coordination,
                coordination_scope: b.scope.name().to_string(),
                force_tolerance: p.force_tolerance,
                seeds: args.seeds.clone(),
            },
            young_ratio: (&calibration.young).into(),
            poisson: (&calibration.poisson).into(),
            poisson_range: {
                let (a, b) = calibration.poisson_range();
                [a, b]
            },
            proportionality_error: proportionality,
            points: calibration
                .points
                .iter()
                .map(|q| [q.r_tilde, q.seed as f64, q.young_ratio, q.poisson])
                .collect(),
            seconds,
        },
    };
    let body = toml::to_string(&record)
        .map_err(|e| CliError::Failure(format!("cannot write the calibration: {e}")))?;
    let text = format!(
        "# Micro-macro relations of Eq. 7 (docs/calibration.md): r_tilde = f(nu_M),\n\
         # E_mu = g(r_tilde) E_M, from polynomials in r_tilde (coefficients c_0, c_1, ...)\n\
         # fitted to the points (bulk reading of uniaxial tests): young_ratio = E_M / E_mu\n\
         # (g = 1 / young_ratio) and poisson = nu_M (f is its inverse).\n\
         # Made by: {}\n\n{body}",
        args.command
    );
    write_text(&args.output, &text)?;
    Ok(CalibrateOutcome {
        calibration,
        seconds,
        proportionality_error: proportionality,
    })
}

fn write_text(path: &Path, text: &str) -> Result<(), CliError> {
    dem_io::files::write_atomically(path, |tmp| std::fs::write(tmp, text))
        .map_err(|e| CliError::Failure(format!("cannot write {}: {e}", path.display())))
}

/// The summary `dem calibrate` prints.
pub fn summary(o: &CalibrateOutcome, output: &Path) -> String {
    let c = &o.calibration;
    let mut s = String::new();
    let _ = writeln!(s, "r_tilde  seed  E_M/E_mu   nu_M");
    for p in &c.points {
        let _ = writeln!(
            s,
            "{:7.3}  {:4}  {:9.5}  {:6.4}",
            p.r_tilde, p.seed, p.young_ratio, p.poisson
        );
    }
    let fit = |name: &str, f: &Fit| {
        format!(
            "{name}: degree {}, RMS residual {:.2e}, max {:.2e}, over {:.4}..{:.4}",
            f.polynomial.coefficients.len() - 1,
            f.rms_residual,
            f.max_residual,
            f.range.0,
            f.range.1
        )
    };
    let _ = writeln!(
        s,
        "{}",
        fit("E_M / E_mu against r_tilde (relative)", &c.young)
    );
    let _ = writeln!(s, "{}", fit("nu_M against r_tilde", &c.poisson));
    let (lo, hi) = c.poisson_range();
    let _ = writeln!(s, "resolves nu_M targets {lo:.4}..{hi:.4}");
    let _ = writeln!(
        s,
        "E_M proportional to E_mu within {:.1e}; {:.1} s -> {}",
        o.proportionality_error,
        o.seconds,
        output.display()
    );
    s
}
