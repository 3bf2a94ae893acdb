//! `dem campaign`: a densifying scene's load-unload cycle scaled to a list of
//! maximum pressures, one run each (several at once where the cores allow, each on
//! its own thread pool, so that every run is the bits it would be alone), and the
//! permanent volume change of each beside the law's prediction: a table (CSV and
//! HDF5) and a figure (docs/densification.md).

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use dem_io::h5::{Data, H5Writer};

use crate::error::CliError;
use crate::run::{RunArgs, run_plan};
use crate::scene::{self, Scene};

/// One run of a campaign.
#[derive(Debug, Clone)]
pub struct CampaignRow {
    /// The cycle's largest pressure (Pa).
    pub max_pressure: f64,
    /// The run file.
    pub file: PathBuf,
    /// The specimen's permanent volume change, `-(V - V0)/V0` at the end.
    pub permanent: f64,
    /// The law's permanent volumetric strain after the cycle.
    pub law: f64,
    /// The elements' mean permanent strain at the end.
    pub mean_permanent_strain: f64,
    /// The fraction of elements at saturation.
    pub saturated: f64,
    /// The loading curve's departure from the law's: the root mean square, over
    /// the series rows of the first loading from the onset to the peak, of the
    /// specimen's volume change less the law's strain at the imposed pressure.
    pub curve_error: f64,
    /// Steps run.
    pub steps: u64,
    /// Wall time of the run (s).
    pub seconds: f64,
    /// Why the run stopped early (an instability, with its diagnostic), if it did.
    pub failure: Option<String>,
}

/// The scene's plan with its pressure schedule scaled to peak at `max_pressure`
/// and its run file in `dir`.
fn scaled(plan: &Scene, max_pressure: f64, dir: &Path) -> Result<Scene, CliError> {
    let mut p = plan.clone();
    let s = p
        .pressure
        .as_mut()
        .expect("checked: the scene has a pressure");
    let peak = s.schedule.points().iter().map(|q| q[1]).fold(0.0, f64::max);
    let points = s
        .schedule
        .points()
        .iter()
        .map(|&[t, v]| [t, v * max_pressure / peak])
        .collect();
    s.schedule = dem_sim::PressureSchedule::new(points)
        .map_err(|e| CliError::Input(format!("the scaled schedule: {e}")))?;
    p.output.file = dir.join(format!("{}_{:.1}gpa.h5", stem(plan), max_pressure / 1e9));
    Ok(p)
}

/// Runs the campaign; writes `STEM_campaign.csv` and `.h5` into `dir`; returns
/// the rows in the order of `max_pressures` and the `.h5` (what its figure,
/// `plot::plot_campaign`, is drawn from).
///
/// The table is rewritten (whole, atomically) as each run ends, so a campaign
/// stopped in any way leaves the table of the runs that ended. With `resume`, a
/// run whose file exists resumes from its last checkpoint (one that ended is read
/// back as it is); the others run.
// Long: the campaign in order: the scenes, one packing, the runs in parallel, the rows.
pub fn campaign(
    scene_path: &Path,
    max_pressures: &[f64],
    jobs: Option<usize>,
    dir: &Path,
    resume: bool,
    stop: &AtomicBool,
) -> Result<(Vec<CampaignRow>, PathBuf), CliError> {
    if jobs == Some(0) {
        return Err(CliError::Input(
            "flag --jobs: 0 is not allowed: expected the number of runs at once, at least 1".into(),
        ));
    }
    if let Some(bad) = max_pressures.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
        return Err(CliError::Input(format!(
            "flag --max-pressure: {bad} is not allowed: expected pressures > 0 (Pa)"
        )));
    }
    crate::commands::check_output_dir(dir, "dem campaign", "the runs, the table, the figure")?;
    let plan = scene::load(scene_path, None)?;
    let Some(d) = &plan.densification else {
        return Err(CliError::Input(format!(
            "{}: a campaign compares the permanent volume change with the densification law: the scene needs a [densification] table",
            plan.path.display()
        )));
    };
    let peak = plan.pressure.as_ref().map_or(0.0, |p| {
        p.schedule.points().iter().map(|q| q[1]).fold(0.0, f64::max)
    });
    if peak <= 0.0 {
        return Err(CliError::Input(format!(
            "{}: a campaign scales the scene's `loading.pressure` cycle: the scene needs a schedule that reaches a positive pressure",
            plan.path.display()
        )));
    }
    let end = plan
        .pressure
        .as_ref()
        .and_then(|p| p.schedule.points().last().map(|q| q[1]))
        .unwrap_or(0.0);
    if end != 0.0 {
        return Err(CliError::Input(format!(
            "{}: `loading.pressure` ends at {end:e} Pa: a campaign reads the permanent volume change after the cycle, so the schedule must end unloaded (its last pressure 0)",
            plan.path.display()
        )));
    }
    crate::commands::make_output_dir(dir)?;
    // Held to the end: a second campaign of this scene into `dir` is refused
    // instead of replacing this one's runs and table.
    let _table = crate::commands::claim_output(&table_file(&plan, dir), &plan.inputs())?;
    let plans = max_pressures
        .iter()
        .map(|&p| scaled(&plan, p, dir))
        .collect::<Result<Vec<_>, _>>()?;
    // Each run has its own file: two peaks with one label would share it.
    for (k, p) in plans.iter().enumerate() {
        if let Some(j) = plans[..k]
            .iter()
            .position(|q| q.output.file == p.output.file)
        {
            return Err(CliError::Input(format!(
                "flag --max-pressure: {:e} and {:e} Pa would both write {}: give peaks at least 0.1 GPa apart",
                max_pressures[j],
                max_pressures[k],
                p.output.file.display()
            )));
        }
    }
    // One packing for every run: they differ only in the load.
    let sample = crate::run::build_sample(&plan)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = jobs.unwrap_or(cores).clamp(1, plans.len().max(1));
    let threads = (cores / jobs).max(1);
    let law = d.law.clone();
    let args = RunArgs::quiet(plan.path.clone());
    let next = Mutex::new(0usize);
    let rows: Mutex<Vec<Option<CampaignRow>>> = Mutex::new(vec![None; plans.len()]);
    let errors: Mutex<Vec<CliError>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
                    Ok(p) => p,
                    Err(e) => {
                        errors
                            .lock()
                            .unwrap()
                            .push(CliError::Failure(format!("a thread pool: {e}")));
                        return;
                    }
                };
                loop {
                    let k = {
                        let mut n = next.lock().unwrap();
                        let k = *n;
                        *n += 1;
                        k
                    };
                    let Some(p) = plans.get(k) else { break };
                    let max_pressure = max_pressures[k];
                    let t0 = Instant::now();
                    let args = RunArgs {
                        resume: resume && crate::run::resumable(&p.output.file),
                        ..args.clone()
                    };
                    let outcome =
                        pool.install(|| run_plan(&args, p.clone(), Some(sample.clone()), stop));
                    let row = match outcome {
                        Ok(o) => {
                            let dens = o.densification.clone();
                            let curve = curve_error(&o.file, &law);
                            let failure = match (&curve, o.interrupted) {
                                (_, true) => Some("interrupted".to_string()),
                                (Err(e), false) => Some(format!("its loading curve: {e}")),
                                (Ok(_), false) => None,
                            };
                            CampaignRow {
                                max_pressure,
                                file: o.file.clone(),
                                permanent: o.last.pressure.map_or(f64::NAN, |s| -s.volume_change),
                                law: law.permanent_strain_after_cycle(max_pressure),
                                mean_permanent_strain: dens
                                    .as_ref()
                                    .map_or(f64::NAN, |d| d.mean_permanent_strain),
                                saturated: dens.as_ref().map_or(f64::NAN, |d| d.saturated),
                                curve_error: curve.unwrap_or(f64::NAN),
                                steps: o.last_step,
                                seconds: o.seconds,
                                failure,
                            }
                        }
                        Err(CliError::Failure(m)) => CampaignRow {
                            max_pressure,
                            file: p.output.file.clone(),
                            permanent: f64::NAN,
                            law: law.permanent_strain_after_cycle(max_pressure),
                            mean_permanent_strain: f64::NAN,
                            saturated: f64::NAN,
                            curve_error: f64::NAN,
                            steps: 0,
                            seconds: t0.elapsed().as_secs_f64(),
                            failure: Some(m),
                        },
                        Err(e) => {
                            errors.lock().unwrap().push(e);
                            break;
                        }
                    };
                    let mut table = rows.lock().unwrap();
                    if crate::error::PROGRESS.load(std::sync::atomic::Ordering::Relaxed) {
                        eprintln!(
                            "campaign: {} of {} runs ended; {:.1} GPa {} in {:.1} s",
                            table.iter().flatten().count() + 1,
                            plans.len(),
                            max_pressure / 1e9,
                            row.failure
                                .as_deref()
                                .map_or("ran".to_string(), |f| format!("stopped ({f})")),
                            row.seconds
                        );
                    }
                    table[k] = Some(row);
                    let ended: Vec<CampaignRow> = table.iter().flatten().cloned().collect();
                    if let Err(e) = write(&plan, dir, &ended) {
                        errors.lock().unwrap().push(e);
                        break;
                    }
                }
            });
        }
    });
    if let Some(e) = errors.into_inner().unwrap().into_iter().next() {
        return Err(e);
    }
    let rows: Vec<CampaignRow> = rows.into_inner().unwrap().into_iter().flatten().collect();
    let file = write(&plan, dir, &rows)?;
    Ok((rows, file))
}

/// [`CampaignRow::curve_error`] of the run file `file`.
pub fn curve_error(file: &Path, law: &dem_densify::ReferenceLaw) -> Result<f64, CliError> {
    let r = dem_io::h5::H5Reader::open(file)
        .map_err(|e| CliError::Failure(format!("{}: {e}", file.display())))?;
    let read = |name: &str| {
        r.f64s(&format!("series/{name}"))
            .map_err(|e| CliError::Failure(format!("{}: {e}", file.display())))
    };
    Ok(curve_error_of(
        &read("pressure")?,
        &read("volume_change")?,
        law,
    ))
}

/// [`CampaignRow::curve_error`] of the series rows' imposed pressure `p` (Pa) and
/// volume change `dv`.
pub fn curve_error_of(p: &[f64], dv: &[f64], law: &dem_densify::ReferenceLaw) -> f64 {
    let peak = p.iter().copied().fold(0.0, f64::max);
    let end = p.iter().position(|&x| x >= peak).unwrap_or(p.len());
    let onset = law.spec().onset_pressure;
    let (mut sum, mut n) = (0.0, 0usize);
    for k in 0..end {
        if p[k] >= onset {
            let d = -dv[k] - law.loading_strain(p[k]);
            sum += d * d;
            n += 1;
        }
    }
    if n > 0 { (sum / n as f64).sqrt() } else { 0.0 }
}

fn stem(plan: &Scene) -> String {
    plan.output
        .file
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().to_string())
}

/// The campaign's HDF5 table in `dir` (the CSV beside it).
fn table_file(plan: &Scene, dir: &Path) -> PathBuf {
    dir.join(format!("{}_campaign.h5", stem(plan)))
}

/// A CSV cell of `x` in `format`; empty when `x` is not a number (a run that
/// stopped has no permanent change). The study's table uses it too.
pub(crate) fn cell(x: f64, format: impl Fn(f64) -> String) -> String {
    if x.is_finite() {
        format(x)
    } else {
        String::new()
    }
}

/// The table of a campaign: CSV (a row per peak, the cells of a run that stopped
/// empty) and HDF5 (`campaign/` the runs that ran to the end, every value
/// measured; `campaign/stopped/` the others and why). No non-finite number is
/// written.
fn write(plan: &Scene, dir: &Path, rows: &[CampaignRow]) -> Result<PathBuf, CliError> {
    // A run that ended with a measurement that is not a number (none is known to)
    // is reported as stopped, with why, rather than as a 0 in the table.
    let rows: Vec<CampaignRow> = rows
        .iter()
        .map(|r| {
            let measured = [
                r.permanent,
                r.curve_error,
                r.mean_permanent_strain,
                r.saturated,
            ]
            .iter()
            .all(|x| x.is_finite());
            let mut r = r.clone();
            if r.failure.is_none() && !measured {
                r.failure = Some("a measured value is not a number".into());
            }
            r
        })
        .collect();
    let rows = &rows[..];
    let stem = stem(plan);
    let mut csv = String::from(
        "max_pressure_pa,permanent_volume_change,law_permanent_strain,curve_error,mean_permanent_strain,saturated_fraction,steps,seconds,failure\n",
    );
    let f6 = |x: f64| format!("{x:.6}");
    for r in rows {
        // A run that stopped (unstable, interrupted) measured nothing permanent:
        // its measured cells are empty (the law and the wall time still apply).
        let cell = |x: f64, f: fn(f64) -> String| {
            if r.failure.is_none() {
                cell(x, f)
            } else {
                String::new()
            }
        };
        csv.push_str(&format!(
            "{:e},{},{},{},{},{},{},{},{}\n",
            r.max_pressure,
            cell(r.permanent, f6),
            self::cell(r.law, f6),
            cell(r.curve_error, f6),
            cell(r.mean_permanent_strain, f6),
            cell(r.saturated, |x| format!("{x:.4}")),
            r.steps,
            self::cell(r.seconds, |x| format!("{x:.2}")),
            r.failure.as_deref().unwrap_or("").replace([',', '\n'], ";")
        ));
    }
    let io = |e: std::io::Error, p: &Path| CliError::Failure(format!("{}: {e}", p.display()));
    let csv_path = dir.join(format!("{stem}_campaign.csv"));
    dem_io::files::write_atomically(&csv_path, |tmp| std::fs::write(tmp, &csv))
        .map_err(|e| io(e, &csv_path))?;
    let (done, stopped): (Vec<&CampaignRow>, Vec<&CampaignRow>) =
        rows.iter().partition(|r| r.failure.is_none());
    let col = |f: &dyn Fn(&CampaignRow) -> f64| Data::F64(done.iter().map(|r| f(r)).collect());
    let mut w = H5Writer::new();
    dem_io::write_provenance(&mut w, CAMPAIGN_FORMAT, CAMPAIGN_FORMAT_VERSION);
    w.attr("", "scene", plan.text.as_str()).attr(
        "",
        "scene_file",
        plan.path.display().to_string().as_str(),
    );
    // The law, as a run file keeps it: `dem plot` draws it as the law.
    if let Some(d) = &plan.densification {
        w.attr("", "densification_law", d.law_text.as_str()).attr(
            "",
            "densification_law_file",
            d.law_path.display().to_string().as_str(),
        );
    }
    let n = done.len();
    for (name, data, units, description) in [
        (
            "max_pressure",
            col(&|r| r.max_pressure),
            "Pa",
            "the cycle's largest pressure",
        ),
        (
            "permanent_volume_change",
            col(&|r| r.permanent),
            "1",
            "-(V - V0)/V0 after unloading",
        ),
        (
            "law_permanent_strain",
            col(&|r| r.law),
            "1",
            "the law's permanent strain after the same cycle",
        ),
        (
            "curve_error",
            col(&|r| r.curve_error),
            "1",
            "rms of the loading curve's volume change less the law's, onset to peak",
        ),
        (
            "mean_permanent_strain",
            col(&|r| r.mean_permanent_strain),
            "1",
            "the elements' mean permanent volumetric strain",
        ),
        (
            "saturated_fraction",
            col(&|r| r.saturated),
            "1",
            "fraction of elements at the law's saturation",
        ),
        ("seconds", col(&|r| r.seconds), "s", "wall time of the run"),
    ] {
        w.dataset(
            "campaign",
            name,
            data,
            &[n],
            vec![("units", units.into()), ("description", description.into())],
        );
    }
    let m = stopped.len();
    w.dataset(
        "campaign/stopped",
        "max_pressure",
        Data::F64(stopped.iter().map(|r| r.max_pressure).collect()),
        &[m],
        vec![("units", "Pa".into())],
    );
    w.dataset(
        "campaign/stopped",
        "failure",
        Data::Strings(
            stopped
                .iter()
                .map(|r| r.failure.clone().unwrap_or_default())
                .collect(),
        ),
        &[m],
        vec![],
    );
    let h5_path = table_file(plan, dir);
    w.write(&h5_path).map_err(|e| io(e, &h5_path))?;
    Ok(h5_path)
}

/// Whether `file` is a campaign's CSV table (by its header).
pub fn is_campaign_csv(file: &Path) -> bool {
    std::fs::read_to_string(file)
        .is_ok_and(|t| t.starts_with("max_pressure_pa,permanent_volume_change,"))
}

/// The layout version of a campaign's HDF5 table (`format` = "dem-campaign").
pub const CAMPAIGN_FORMAT_VERSION: u64 = 1;
/// The `format` attribute of a campaign's HDF5 table.
pub const CAMPAIGN_FORMAT: &str = "dem-campaign";

/// The table `dem campaign` prints.
pub fn table(rows: &[CampaignRow]) -> String {
    let mut s = String::from(
        "max pressure   permanent   law      difference     curve rms   elements' mean   saturated   wall time\n",
    );
    for r in rows {
        match &r.failure {
            None => s.push_str(&format!(
                "{:>8.1} GPa   {:>7.2} %   {:>5.2} %   {:>+6.2} points   {:>5.2} points   {:>10.4}   {:>8.1} %   {:>7.1} s\n",
                r.max_pressure / 1e9,
                100.0 * r.permanent,
                100.0 * r.law,
                100.0 * (r.permanent - r.law),
                100.0 * r.curve_error,
                r.mean_permanent_strain,
                100.0 * r.saturated,
                r.seconds
            )),
            Some(m) => s.push_str(&format!(
                "{:>8.1} GPa   stopped: {m}\n",
                r.max_pressure / 1e9
            )),
        }
    }
    s
}
