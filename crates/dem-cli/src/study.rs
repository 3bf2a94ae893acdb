//! `dem study SPEC.toml`: error against run time. A study file names a base scene,
//! a measure and axes; each axis changes one or more keys of the scene together,
//! one value at a time about the base, so every point is one run. Each run's error
//! (against the imposed pressure and the material, or the densification law) and
//! wall time go to a CSV table and to one figure per error: error against wall time
//! on log axes, every axis its own markers, the Pareto front (the points no faster
//! point beats) drawn as a line (docs/accuracy.md).
//!
//! ```toml
//! scene = "../scenes/study_elastic_sphere.toml"   # relative to this file
//! measure = "elastic"                             # or "densification"
//!
//! [[axis]]
//! name = "elements"
//! set = { "domain.packing.n" = [2000, 5000, 10000] }
//!
//! [[axis]]
//! name = "viscous damping"
//! unset = ["solver.damping_coefficient"]          # keys of the base removed
//! set = { "solver.damping" = ["viscous"], "solver.damping_rate" = [1e5] }
//!
//! [[axis]]
//! name = "loading time"
//! labels = ["50 us", "100 us"]                    # optional, one per value
//! set = { "loading.pressure" = [[[0, 0], [5e-5, 1e9], [1e-4, 1e9]],
//!                               [[0, 0], [1e-4, 1e9], [1.5e-4, 1e9]]],
//!         "solver.duration" = [1e-4, 1.5e-4] }
//! ```
//!
//! Runs go one after another on all the threads, so that wall times compare;
//! variants with the same `[domain]` share one packing (its time is not counted).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use serde::Deserialize;
use toml::Spanned;

use crate::error::CliError;
use crate::packing_config::{parse_toml, read_text};
use crate::run::{RunArgs, run_plan};
use crate::scene;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    scene: Spanned<String>,
    measure: Spanned<String>,
    #[serde(default)]
    axis: Vec<AxisTable>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisTable {
    name: Spanned<String>,
    set: Spanned<toml::Table>,
    labels: Option<Spanned<Vec<String>>>,
    #[serde(default)]
    unset: Vec<String>,
}

/// What a study measures, and so its two errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// An elastic specimen under a held pressure: the virial (specimen) pressure
    /// against the imposed one, and the bulk modulus `P / (-dV/V)` against the
    /// material's `E_M / (3 (1 - 2 nu_M))`, both as the mean over the last tenth of
    /// the series rows (the scene holds the pressure there).
    Elastic,
    /// A densifying cycle: the loading curve's rms departure from the law's
    /// ([`crate::campaign::curve_error`]) and the permanent volume change's from
    /// the law's.
    Densification,
}

impl Measure {
    /// The names of its two errors (column names and figure names).
    pub fn errors(self) -> [&'static str; 2] {
        match self {
            Measure::Elastic => ["pressure_error", "bulk_modulus_error"],
            Measure::Densification => ["curve_error", "permanent_error"],
        }
    }

    fn describe(self, k: usize) -> &'static str {
        match (self, k) {
            (Measure::Elastic, 0) => "|specimen / imposed pressure - 1|",
            (Measure::Elastic, _) => "|bulk modulus / material's - 1|",
            (Measure::Densification, 0) => "loading curve's rms departure from the law",
            (Measure::Densification, _) => "|permanent volume change - law's|",
        }
    }
}

/// One point of a study: one run.
#[derive(Debug, Clone)]
pub struct StudyRow {
    /// The axis ("base" for the base scene).
    pub axis: String,
    /// The value's label.
    pub label: String,
    /// Elements.
    pub elements: usize,
    /// Time step (s).
    pub dt: f64,
    /// Steps run.
    pub steps: u64,
    /// Wall time of the run (s), packing excluded.
    pub seconds: f64,
    /// The measure's two errors (fractions, not per cent).
    pub errors: [f64; 2],
    /// Why the run stopped early, if it did.
    pub failure: Option<String>,
}

/// A study: its rows, and which of them are on each error's Pareto front.
#[derive(Debug, Clone)]
pub struct Study {
    /// What is measured.
    pub measure: Measure,
    /// Base first, then the axes in order.
    pub rows: Vec<StudyRow>,
    /// Per error: whether each row is on the front.
    pub front: [Vec<bool>; 2],
}

/// `key` (dotted) of `table` set to `value`, creating tables on the way.
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts
        .pop()
        .filter(|s| !s.is_empty())
        .ok_or("an empty key")?;
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{p}` of `{key}` is not a table in the scene"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// `key` (dotted) of `table` removed; `false` when it was not there.
fn unset_key(table: &mut toml::Table, key: &str) -> bool {
    match key.split_once('.') {
        None => table.remove(key).is_some(),
        Some((head, rest)) => table
            .get_mut(head)
            .and_then(|v| v.as_table_mut())
            .is_some_and(|t| unset_key(t, rest)),
    }
}

/// One variant of the base scene: the axis, the label, its keys' values and the
/// keys it removes.
struct Variant {
    axis: String,
    label: String,
    changes: Vec<(String, toml::Value)>,
    unset: Vec<String>,
}

fn variants(path: &Path, text: &str, spec: &SpecFile) -> Result<Vec<Variant>, CliError> {
    let at = |span: std::ops::Range<usize>| crate::origin::Origin::in_file(path, text, span);
    let mut out = vec![Variant {
        axis: "base".into(),
        label: "base".into(),
        changes: Vec::new(),
        unset: Vec::new(),
    }];
    for (a, axis) in spec.axis.iter().enumerate() {
        let name = axis.name.get_ref().trim();
        if name.is_empty() || name == "base" {
            return Err(CliError::Input(format!(
                "{}: `axis[{a}].name` = \"{name}\" is not allowed: expected a name other than \"\" and \"base\"",
                at(axis.name.span())
            )));
        }
        if let Some(b) = spec.axis[..a]
            .iter()
            .position(|b| b.name.get_ref().trim() == name)
        {
            return Err(CliError::Input(format!(
                "{}: `axis[{a}].name` = \"{name}\" is the name of `axis[{b}]` too: expected distinct names (the table's rows are named by axis and label)",
                at(axis.name.span())
            )));
        }
        let output_key = axis
            .set
            .get_ref()
            .keys()
            .chain(&axis.unset)
            .find(|k| *k == "output" || k.starts_with("output.file"));
        if let Some(key) = output_key {
            return Err(CliError::Input(format!(
                "{}: `axis[{a}]` changes `{key}`, which is not allowed: the study names each run's file itself (STEM_NN_AXIS.h5 in the output directory)",
                at(axis.set.span())
            )));
        }
        let mut len = None;
        let mut keys = Vec::new();
        for (key, values) in axis.set.get_ref() {
            let values = values.as_array().ok_or_else(|| {
                CliError::Input(format!(
                    "{}: `axis[{a}].set.\"{key}\"` is not allowed: expected an array of the key's values, one per point",
                    at(axis.set.span())
                ))
            })?;
            if values.is_empty() || len.is_some_and(|n| n != values.len()) {
                return Err(CliError::Input(format!(
                    "{}: `axis[{a}].set.\"{key}\"` has {} values: expected every key of the axis to have the same number, at least one",
                    at(axis.set.span()),
                    values.len()
                )));
            }
            len = Some(values.len());
            keys.push((key.clone(), values.clone()));
        }
        let Some(len) = len else {
            return Err(CliError::Input(format!(
                "{}: `axis[{a}].set` is empty: expected the scene keys the axis changes",
                at(axis.set.span())
            )));
        };
        let labels = match &axis.labels {
            Some(l) if l.get_ref().len() != len => {
                return Err(CliError::Input(format!(
                    "{}: `axis[{a}].labels` has {} labels: expected one per value ({len})",
                    at(l.span()),
                    l.get_ref().len()
                )));
            }
            Some(l) => l.get_ref().clone(),
            None => (0..len)
                .map(|k| dem_sim::short_number(keys[0].1[k].to_string()))
                .collect(),
        };
        if let Some(k) = (1..labels.len()).find(|&k| labels[..k].contains(&labels[k])) {
            return Err(CliError::Input(format!(
                "{}: `axis[{a}]`: the label \"{}\" of value {k} is that of an earlier value: expected distinct labels (or distinct values, which label themselves)",
                at(axis.labels.as_ref().map_or(axis.set.span(), |l| l.span())),
                labels[k]
            )));
        }
        for (k, label) in labels.into_iter().enumerate() {
            out.push(Variant {
                axis: name.to_string(),
                label,
                changes: keys
                    .iter()
                    .map(|(key, v)| (key.clone(), v[k].clone()))
                    .collect(),
                unset: axis.unset.clone(),
            });
        }
    }
    Ok(out)
}

fn sanitized(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Runs the study of the file `spec_path`, writing the runs, `STEM_study.csv` and
/// the figures into `dir`.
///
/// The table is rewritten (whole, atomically) as each run ends, so a study stopped
/// in any way leaves the table of the runs that ended. With `resume`, a run whose
/// file exists resumes from its last checkpoint (an ended one is read back); the
/// others run.
// Long: the study in order: the axes, the samples packed once, the runs, the fronts.
pub fn study(
    spec_path: &Path,
    dir: &Path,
    resume: bool,
    stop: &AtomicBool,
) -> Result<(Study, PathBuf), CliError> {
    crate::commands::check_output_dir(dir, "dem study", "the runs, the table, the figures")?;
    let text = read_text(spec_path)?;
    let spec: SpecFile = parse_toml(spec_path, &text)?;
    let at = |span: std::ops::Range<usize>| crate::origin::Origin::in_file(spec_path, &text, span);
    let measure = match spec.measure.get_ref().as_str() {
        "elastic" => Measure::Elastic,
        "densification" => Measure::Densification,
        other => {
            return Err(CliError::Input(format!(
                "{}: `measure` = \"{other}\" is not allowed: expected one of \"elastic\", \"densification\"",
                at(spec.measure.span())
            )));
        }
    };
    let scene_path = match spec_path.parent() {
        Some(d) => d.join(spec.scene.get_ref()),
        None => PathBuf::from(spec.scene.get_ref()),
    };
    let base_text = read_text(&scene_path)?;
    let base: toml::Table = parse_toml(&scene_path, &base_text)?;
    let stem = spec_path
        .file_stem()
        .map_or("study".into(), |s| s.to_string_lossy().into_owned());
    // Every variant resolves before anything runs: a bad value stops the study
    // at once, naming the axis and the value.
    let mut plans = Vec::new();
    for (k, v) in variants(spec_path, &text, &spec)?.into_iter().enumerate() {
        let mut t = base.clone();
        for key in &v.unset {
            if !unset_key(&mut t, key) {
                return Err(CliError::Input(format!(
                    "{}: axis \"{}\": `unset` names `{key}`, which the scene does not give",
                    spec_path.display(),
                    v.axis
                )));
            }
        }
        for (key, value) in &v.changes {
            set_key(&mut t, key, value.clone()).map_err(|e| {
                CliError::Input(format!("{}: axis \"{}\": {e}", spec_path.display(), v.axis))
            })?;
        }
        let variant_text = toml::to_string(&t)
            .map_err(|e| CliError::Failure(format!("the variant's scene: {e}")))?;
        let name = format!(
            "{}[{} = {}].toml",
            scene_path.with_extension("").display(),
            v.axis.replace(['/', '\\'], "_"),
            v.label.replace(['/', '\\'], "_")
        );
        let file = dir.join(format!("{stem}_{k:02}_{}.h5", sanitized(&v.axis)));
        let plan = scene::load_text(Path::new(&name), &variant_text, Some(&file))?;
        reference(measure, &t, &plan)
            .map_err(|e| CliError::Input(format!("{}: {e}", scene_path.display())))?;
        let domain = t.get("domain").map(|d| d.to_string()).unwrap_or_default();
        plans.push((v, plan, t, domain));
    }
    crate::commands::make_output_dir(dir)?;
    // Held to the end: a second study of this file into `dir` is refused instead
    // of replacing this one's runs and table.
    let _table = crate::commands::claim_output(
        &dir.join(format!("{stem}_study.csv")),
        &[
            ("study file", spec_path),
            ("scene file", scene_path.as_path()),
        ],
    )?;
    let args = RunArgs::quiet(scene_path.clone());
    let csv = dir.join(format!("{stem}_study.csv"));
    // Each variant is built on its sample before anything runs, so that what
    // depends on the sample (the time step and the step count, the shape
    // correction's range) stops the study at once too, not after the runs before it.
    let mut samples: HashMap<String, dem_sim::Sample> = HashMap::new();
    for (_, plan, _, domain) in &plans {
        if !samples.contains_key(domain) {
            samples.insert(domain.clone(), crate::run::build_sample(plan)?);
        }
        plan.build_on(samples[domain].clone())?;
    }
    let mut rows = Vec::new();
    let count = plans.len();
    for (v, plan, table, domain) in plans {
        let sample = samples[&domain].clone();
        let elements = sample.len();
        let args = RunArgs {
            resume: resume && crate::run::resumable(&plan.output.file),
            ..args.clone()
        };
        let row = match run_plan(&args, plan.clone(), Some(sample), stop) {
            Ok(o) if o.interrupted => {
                return Err(CliError::Interrupted(format!(
                    "stopped by Ctrl-C in the run of axis \"{}\" = {}: the table holds the runs before it, {} keeps this one (`dem study --resume` goes on)",
                    v.axis,
                    v.label,
                    o.file.display()
                )));
            }
            Ok(o) => StudyRow {
                axis: v.axis,
                label: v.label,
                elements,
                dt: o.dt,
                steps: o.last_step,
                seconds: o.seconds,
                errors: errors(measure, &table, &plan, &o.file)?,
                failure: None,
            },
            Err(CliError::Failure(m)) => StudyRow {
                axis: v.axis,
                label: v.label,
                elements,
                dt: f64::NAN,
                steps: 0,
                seconds: f64::NAN,
                errors: [f64::NAN; 2],
                failure: Some(m),
            },
            Err(e) => return Err(e),
        };
        if crate::error::PROGRESS.load(std::sync::atomic::Ordering::Relaxed) {
            eprintln!(
                "study: {} of {count} runs ended; {} = {} {} in {:.1} s",
                rows.len() + 1,
                row.axis,
                row.label,
                row.failure
                    .as_deref()
                    .map_or("ran".to_string(), |f| format!("stopped ({f})")),
                row.seconds
            );
        }
        rows.push(row);
        let study = Study::of(measure, rows);
        write(&study, &csv)?;
        rows = study.rows;
    }
    Ok((Study::of(measure, rows), csv))
}

/// The elastic measure's bulk modulus of the material, `E_M / (3 (1 - 2 nu_M))`
/// (Pa), from the scene's macroscopic targets; for densification, that the scene
/// has a law and a pressure.
fn reference(measure: Measure, t: &toml::Table, plan: &scene::Scene) -> Result<f64, String> {
    match measure {
        Measure::Elastic => {
            let get = |k: &str| {
                t.get("material")
                    .and_then(|m| m.get(k))
                    .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
            };
            let (Some(e), Some(nu)) = (get("young_macro"), get("poisson_macro")) else {
                return Err("the elastic measure compares the bulk modulus with the material's: give [material] as `young_macro` and `poisson_macro`".into());
            };
            if plan.virial.is_none() || plan.pressure.is_none() {
                return Err("the elastic measure compares the specimen (virial) pressure with the imposed one: the scene needs `loading.pressure` and a [virial] table".into());
            }
            let end = plan
                .pressure
                .as_ref()
                .and_then(|p| p.schedule.points().last().map(|q| q[1]))
                .unwrap_or(0.0);
            if end <= 0.0 {
                return Err(format!(
                    "the elastic measure reads the secant bulk modulus over the run's last tenth, under load: the scene's `loading.pressure` ends at {end:e} Pa; end it loaded (held at its pressure)"
                ));
            }
            Ok(e / (3.0 * (1.0 - 2.0 * nu)))
        }
        Measure::Densification => {
            if plan.densification.is_none() {
                return Err("the densification measure compares with the law: the scene needs a [densification] table".into());
            }
            Ok(0.0)
        }
    }
}

fn errors(
    measure: Measure,
    t: &toml::Table,
    plan: &scene::Scene,
    file: &Path,
) -> Result<[f64; 2], CliError> {
    let r = dem_io::h5::H5Reader::open(file)
        .map_err(|e| CliError::Failure(format!("{}: {e}", file.display())))?;
    let read = |name: &str| {
        r.f64s(&format!("series/{name}"))
            .map_err(|e| CliError::Failure(format!("{}: {e}", file.display())))
    };
    let dv = read("volume_change")?;
    match measure {
        Measure::Elastic => {
            let k_ref = reference(measure, t, plan).map_err(CliError::Input)?;
            let (p, s) = (read("pressure")?, read("specimen_pressure")?);
            let n = dv.len();
            let tail = (n / 10).max(1);
            let mean = |v: &[f64]| v[n - tail..].iter().sum::<f64>() / tail as f64;
            let (p, s, dv) = (mean(&p), mean(&s), mean(&dv));
            Ok([(s / p - 1.0).abs(), (p / -dv / k_ref - 1.0).abs()])
        }
        Measure::Densification => {
            let law = &plan.densification.as_ref().expect("checked").law;
            let p = read("pressure")?;
            let peak = p.iter().copied().fold(0.0, f64::max);
            let permanent = -dv.last().copied().unwrap_or(f64::NAN);
            Ok([
                crate::campaign::curve_error_of(&p, &dv, law),
                (permanent - law.permanent_strain_after_cycle(peak)).abs(),
            ])
        }
    }
}

impl Study {
    /// The study of `rows`, with the Pareto fronts they give.
    fn of(measure: Measure, rows: Vec<StudyRow>) -> Study {
        let front = [0, 1].map(|k| pareto(&rows, k));
        Study {
            measure,
            rows,
            front,
        }
    }
}

/// Whether each row is on the Pareto front of error `k` against wall time: no
/// other completed row is at least as fast and strictly more accurate, or faster
/// and as accurate.
fn pareto(rows: &[StudyRow], k: usize) -> Vec<bool> {
    let ok = |r: &StudyRow| r.failure.is_none() && r.errors[k].is_finite();
    rows.iter()
        .map(|r| {
            ok(r)
                && !rows.iter().any(|o| {
                    ok(o)
                        && o.seconds <= r.seconds
                        && o.errors[k] <= r.errors[k]
                        && (o.seconds < r.seconds || o.errors[k] < r.errors[k])
                })
        })
        .collect()
}

/// The table, its numbers written to round-trip (shortest exact form), so that
/// the front columns are those its own numbers give.
fn write(s: &Study, csv_path: &Path) -> Result<(), CliError> {
    let [e0, e1] = s.measure.errors();
    let mut csv =
        format!("axis,value,elements,dt_s,steps,seconds,{e0},{e1},front_{e0},front_{e1},failure\n");
    // A run that stopped has no time step, wall time or errors: empty cells.
    use crate::campaign::cell;
    let exact = |x: f64| x.to_string();
    for (k, r) in s.rows.iter().enumerate() {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            r.axis.replace(',', ";"),
            r.label.replace(',', ";"),
            r.elements,
            cell(r.dt, |x| format!("{x:e}")),
            r.steps,
            cell(r.seconds, exact),
            cell(r.errors[0], exact),
            cell(r.errors[1], exact),
            s.front[0][k] as u8,
            s.front[1][k] as u8,
            r.failure.as_deref().unwrap_or("").replace([',', '\n'], ";")
        ));
    }
    crate::commands::check_output_path(csv_path)?;
    dem_io::files::write_atomically(csv_path, |tmp| std::fs::write(tmp, &csv))
        .map_err(|e| CliError::Failure(format!("{}: {e}", csv_path.display())))?;
    Ok(())
}

/// A study's CSV table read back (`dem plot STEM_study.csv` redraws its figures).
pub fn read_csv(path: &Path) -> Result<Study, CliError> {
    let text = read_text(path)?;
    let bad = |line: usize, m: &str| CliError::Input(format!("{}:{line}: {m}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    let measure = [Measure::Elastic, Measure::Densification]
        .into_iter()
        .find(|m| {
            let [e0, e1] = m.errors();
            header
                == format!(
                    "axis,value,elements,dt_s,steps,seconds,{e0},{e1},front_{e0},front_{e1},failure"
                )
        })
        .ok_or_else(|| bad(1, "not the CSV table of a `dem study`"))?;
    let mut rows = Vec::new();
    let mut front = [Vec::new(), Vec::new()];
    for (k, line) in lines.enumerate() {
        let f: Vec<&str> = line.splitn(11, ',').collect();
        if f.len() != 11 {
            return Err(bad(k + 2, "expected 11 columns"));
        }
        let num = |i: usize| {
            if f[i].is_empty() && !f[10].is_empty() {
                // A run that stopped: its cell was left empty.
                return Ok(f64::NAN);
            }
            f[i].parse::<f64>().map_err(|_| {
                bad(
                    k + 2,
                    &format!("column {} is not a number: {}", i + 1, f[i]),
                )
            })
        };
        rows.push(StudyRow {
            axis: f[0].to_string(),
            label: f[1].to_string(),
            elements: num(2)? as usize,
            dt: num(3)?,
            steps: num(4)? as u64,
            seconds: num(5)?,
            errors: [num(6)?, num(7)?],
            failure: (!f[10].is_empty()).then(|| f[10].to_string()),
        });
        front[0].push(f[8] == "1");
        front[1].push(f[9] == "1");
    }
    Ok(Study {
        measure,
        rows,
        front,
    })
}

/// The table `dem study` prints: every run, `*` on a front.
pub fn table(s: &Study) -> String {
    let [e0, e1] = s.measure.errors();
    let mut out = format!(
        "{:<16} {:<28} {:>8} {:>11} {:>7} {:>9} {:>16} {:>20}\n",
        "axis", "value", "elements", "dt (s)", "steps", "wall (s)", e0, e1
    );
    for (k, r) in s.rows.iter().enumerate() {
        let mut label = r.label.clone();
        if label.chars().count() > 28 {
            label = label.chars().take(25).collect::<String>() + "...";
        }
        match &r.failure {
            None => out.push_str(&format!(
                "{:<16} {:<28} {:>8} {:>11.4e} {:>7} {:>9.2} {:>14.3} %{} {:>18.3} %{}\n",
                r.axis,
                label,
                r.elements,
                r.dt,
                r.steps,
                r.seconds,
                100.0 * r.errors[0],
                if s.front[0][k] { "*" } else { " " },
                100.0 * r.errors[1],
                if s.front[1][k] { "*" } else { " " },
            )),
            Some(m) => out.push_str(&format!(
                "{:<16} {:<28} {:>8} stopped: {m}\n",
                r.axis, label, r.elements
            )),
        }
    }
    out.push_str(&format!(
        "{e0}: {}; {e1}: {}; * on the Pareto front of that error against wall time\n",
        s.measure.describe(0),
        s.measure.describe(1)
    ));
    out
}
