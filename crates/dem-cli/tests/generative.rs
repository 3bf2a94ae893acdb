//! Random and mutated inputs thrown at the commands: scenes and domain files at
//! `dem check`, `dem run` and `dem inspect`; calibration files and pressure-ratio
//! files through the scenes that read them (and `dem plot` of a calibration);
//! study files at `dem study`; scenes, peaks and job counts at `dem campaign`;
//! arguments at `dem calibrate`. Whatever they are given, the commands end (no
//! hang: each has a limit of 60 s), do not panic, exit only with a documented code
//! (0, 1, 2, 3, 130), write no non-finite number into any file, table or JSON
//! report, and leave no output behind a refusal (exit 2) where that is promised.
//!
//! The mutations are those of a hostile or careless user: a number replaced by an
//! extreme (0, -1, 1e-300, 1e300, 1e400, nan, inf, a huge integer, 1.5), one more
//! number in an array, a line deleted, duplicated or swapped, the text cut short
//! or a stray character inserted; in a domain file, one stored value replaced by
//! such an extreme. `DEM_GENERATIVE_CASES` sets the number of cases of the scene
//! and domain properties (default 96, about 10 s; the others run a quarter as
//! many, each case being a few runs), `DEM_GENERATIVE_SEED` the generator's seed
//! (fixed by default, so that a failure in CI reproduces).

use std::path::Path;
use std::process::Output;
use std::time::Duration;

use proptest::prelude::*;

mod common;
use common::{assert_finite, domain, finish, mutate, spawn, stderr, stdout};

/// The workspace's file `rel`, as text.
fn workspace_text(rel: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Valid scenes the mutations start from: a domain file under pressure, sets
/// with conditions and initial motion, listed elements, a packing, the virial.
const SEEDS: [&str; 5] = [
    r#"[domain]
file = "domain.h5"
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.0
[loading]
pressure = [[0.0, 0.0], [1.0e-5, 1.0e8]]
[solver]
duration = 1.0e-5
safety = 0.5
damping = "local_non_viscous"
damping_coefficient = 0.7
[output]
file = "run.h5"
series_every = 5
frames = 3
fields = ["position", "velocity", "force"]
"#,
    r#"[domain]
file = "domain.h5"
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.0
[[loading.conditions]]
elements = { half_space = { point = [0.0, 0.0, -0.03], normal = [0.0, 0.0, -1.0] } }
fixed = true
[[loading.conditions]]
elements = { box = { min = [-1.0, -1.0, 0.03], max = [1.0, 1.0, 1.0] } }
force = [0.0, 0.0, 10.0]
[[loading.initial]]
elements = { shell = { center = [0.0, 0.0, 0.0], inner = 0.0, outer = 0.02 } }
velocity = [0.0, 1e-3, 0.0]
angular_velocity = [0.0, 0.0, 1.0]
[solver]
steps = 40
rotation = "quaternion_verlet"
[output]
file = "run.h5"
series_every = 4
frame_every = 20
"#,
    r#"[domain]
elements = [ { position = [0.0, 0.0, 0.0], radius = 0.001 }, { position = [0.002, 0.0, 0.0], radius = 0.001 }, { position = [0.001, 0.0017, 0.0], radius = 0.001 }, { position = [0.001, 0.0006, 0.0016], radius = 0.001 } ]
bonds = [[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]]
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.0
[[loading.conditions]]
elements = { ids = [0] }
fixed = true
[[loading.conditions]]
elements = { ids = [3] }
torque = [0.0, 0.0, 1e-6]
[solver]
steps = 40
dt = 1e-8
damping = "viscous"
damping_rate = 1000.0
[output]
file = "run.h5"
series_every = 2
"#,
    r#"[domain.packing]
shape = "box"
lengths = [0.01, 0.01, 0.02]
n = 300
chi = 0.25
volume_fraction = 0.68
coordination = 13.2
seed = 3
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.0
[solver]
steps = 30
[output]
file = "run.h5"
series_every = 3
checkpoint_every = 10
"#,
    r#"[domain]
file = "domain.h5"
[material]
young = 129e9
r_tilde = 0.6
poisson = 0.3
density = 3235.0
[loading]
pressure = [[0.0, 0.0], [5.0e-6, 1.0e8]]
[solver]
steps = 30
[virial]
volume = "shape_corrected"
shape_correction = 0.9
[output]
file = "run.h5"
series_every = 3
fields = ["position", "stress", "pressure"]
"#,
];

const EXTREMES: [&str; 14] = [
    "0",
    "-1",
    "1e-300",
    "1e300",
    "1e400",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "1.5",
    "-0.0",
    "2",
    "1e9",
    "\"x\"",
];

/// One edit of a scene text.
#[derive(Debug, Clone)]
enum Edit {
    /// The k-th number (mod their count) becomes an extreme.
    Number(usize, usize),
    /// One more value after the k-th number.
    Extend(usize),
    /// Line k (mod the line count) is deleted.
    Delete(usize),
    /// Line k is written twice.
    Duplicate(usize),
    /// Lines k and k + 1 are swapped.
    Swap(usize),
    /// The text is cut at this fraction of its length.
    Cut(f64),
    /// A character is inserted at this fraction of the length.
    Insert(f64, char),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (any::<usize>(), 0..EXTREMES.len()).prop_map(|(k, e)| Edit::Number(k, e)),
        1 => any::<usize>().prop_map(Edit::Extend),
        1 => any::<usize>().prop_map(Edit::Delete),
        1 => any::<usize>().prop_map(Edit::Duplicate),
        1 => any::<usize>().prop_map(Edit::Swap),
        1 => (0.0..1.0f64).prop_map(Edit::Cut),
        1 => (0.0..1.0f64, prop::sample::select(vec!['[', ']', '"', '=', '\n', '#', ',', '}', '\u{e9}']))
            .prop_map(|(f, c)| Edit::Insert(f, c)),
    ]
}

/// Byte ranges of the numbers of a TOML text (outside comments and strings).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut in_string = false;
    while i < b.len() {
        let c = b[i];
        if c == b'"' {
            in_string = !in_string;
        }
        let starts = !in_string
            && (c.is_ascii_digit() || (c == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)))
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'));
        if starts {
            let j = (i + 1..b.len())
                .find(|&j| !(b[j].is_ascii_alphanumeric() || b"+-.".contains(&b[j])))
                .unwrap_or(b.len());
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

fn apply(text: &str, e: &Edit) -> String {
    let lines: Vec<&str> = text.lines().collect();
    if lines.len() < 2 && matches!(e, Edit::Delete(_) | Edit::Duplicate(_) | Edit::Swap(_)) {
        return text.to_string();
    }
    let at = |f: f64| {
        let mut k = (f * text.len() as f64) as usize;
        while !text.is_char_boundary(k) {
            k -= 1;
        }
        k
    };
    match *e {
        Edit::Number(k, x) if !numbers(text).is_empty() => {
            let nums = numbers(text);
            let (s, t) = nums[k % nums.len()];
            format!("{}{}{}", &text[..s], EXTREMES[x], &text[t..])
        }
        Edit::Extend(k) if !numbers(text).is_empty() => {
            let nums = numbers(text);
            let (_, t) = nums[k % nums.len()];
            format!("{}, 1.0{}", &text[..t], &text[t..])
        }
        Edit::Delete(k) => {
            let k = k % lines.len();
            lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, l)| format!("{l}\n"))
                .collect()
        }
        Edit::Duplicate(k) => {
            let k = k % lines.len();
            let mut v = lines.clone();
            v.insert(k, lines[k]);
            v.join("\n") + "\n"
        }
        Edit::Swap(k) => {
            let mut v = lines.clone();
            let k = k % (v.len() - 1);
            v.swap(k, k + 1);
            v.join("\n") + "\n"
        }
        Edit::Cut(f) => text[..at(f)].to_string(),
        Edit::Insert(f, c) => {
            let k = at(f);
            format!("{}{c}{}", &text[..k], &text[k..])
        }
        _ => text.to_string(),
    }
}

const LIMIT: Duration = Duration::from_secs(60);

/// The promises every command keeps, whatever its input.
fn assert_kept(o: &Output, what: &str) {
    let err = stderr(o);
    assert!(!err.contains("panicked"), "{what}: a panic: {err}");
    let code = o.status.code();
    assert!(
        matches!(code, Some(0 | 1 | 2 | 3 | 130)),
        "{what}: exit {code:?} is not a documented code: {err}"
    );
}

fn dem_in(dir: &Path, args: &[&str], what: &str) -> Output {
    let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    let o = finish(spawn(dir, &args), LIMIT, what);
    assert_kept(&o, what);
    o
}

/// `dem check`, then a short `dem run`, on a scene; a run file left behind holds
/// finite numbers only.
fn throw_scene(text: &str) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(domain(), d.join("domain.h5")).unwrap();
    std::fs::write(d.join("case.toml"), text).unwrap();
    let what = format!("scene:\n{text}\n");
    dem_in(d, &["check", "case.toml"], &what);
    let o = dem_in(d, &["run", "-q", "case.toml", "--stop-after", "40"], &what);
    let out = d.join("run.h5");
    if out.exists() {
        assert_finite(&out, &format!("{what}(exit {:?})", o.status.code()));
    }
    if o.status.code() == Some(2) {
        assert!(!out.exists(), "{what}: refused input, yet a run file");
    }
}

/// `dem inspect --json` and a short run on a domain file with one value changed.
fn throw_domain(dataset: &str, index: usize, value: &str) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let file = d.join("domain.h5");
    std::fs::copy(domain(), &file).unwrap();
    mutate(&file, &format!("{dataset} {index} {value}"));
    let what = format!("domain: {dataset}[{index}] = {value}");
    let o = dem_in(d, &["inspect", "--json", "domain.h5"], &what);
    if matches!(o.status.code(), Some(0 | 1)) {
        let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        fn no_null(v: &serde_json::Value, at: &str, what: &str) {
            match v {
                serde_json::Value::Null => {
                    panic!("{what}: a non-finite number in the report, at {at}")
                }
                serde_json::Value::Array(a) => a
                    .iter()
                    .enumerate()
                    .for_each(|(i, x)| no_null(x, &format!("{at}[{i}]"), what)),
                serde_json::Value::Object(m) => m
                    .iter()
                    .for_each(|(k, x)| no_null(x, &format!("{at}.{k}"), what)),
                _ => {}
            }
        }
        no_null(&j, "", &what);
    }
    std::fs::write(d.join("case.toml"), SEEDS[0]).unwrap();
    dem_in(d, &["run", "-q", "case.toml", "--stop-after", "20"], &what);
    let out = d.join("run.h5");
    if out.exists() {
        assert_finite(&out, &what);
    }
}

/// Every number in a text output (a CSV table, a calibration file) is finite.
fn assert_finite_text(file: &Path, what: &str) {
    let text = std::fs::read_to_string(file).unwrap_or_default();
    let bad = text
        .split(|c: char| c == ',' || c == '[' || c == ']' || c == '=' || c.is_whitespace())
        .find(|w| w.parse::<f64>().is_ok_and(|x| !x.is_finite()));
    assert!(
        bad.is_none(),
        "{what}: {} holds {:?}",
        file.display(),
        bad.unwrap_or("")
    );
}

/// Every HDF5 and CSV file in `dir` holds finite numbers only.
fn assert_dir_finite(dir: &Path, what: &str) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        match p.extension().and_then(|e| e.to_str()) {
            Some("h5") => assert_finite(&p, what),
            Some("csv") => assert_finite_text(&p, what),
            _ => {}
        }
    }
}

/// A scene that reads the calibration file `cal.toml` (a packing like the
/// calibration's, so that the file is used, not refused for its packing).
const CALIBRATED: &str = r#"[domain.packing]
shape = "box"
lengths = [0.01, 0.01, 0.02]
n = 400
chi = 0.25
volume_fraction = 0.68
coordination = 13.2
coordination_scope = "interior"
seed = 3
[material]
young_macro = 72.0e9
poisson_macro = 0.17
density = 3235.294
calibration = "cal.toml"
[loading]
pressure = [[0.0, 0.0], [1.0e-5, 1.0e8]]
[solver]
steps = 30
[output]
file = "run.h5"
series_every = 3
"#;

/// A densifying scene on the domain file: the one the pressure-ratio files are
/// read through, and the campaigns' base.
const DENSIFYING: &str = r#"[domain]
file = "domain.h5"
[material]
young_macro = 72.0e9
poisson_macro = 0.17
density = 3235.294
[loading]
pressure = [[0.0, 0.0], [2.0e-5, 1.0e10], [4.0e-5, 0.0]]
[solver]
duration = 4.0e-5
damping = "local_non_viscous"
[virial]
volume = "shape_corrected"
shape_correction = 1.393
[densification]
law = "silica.toml"
pressure_ratio = "ratio.data"
[output]
file = "run.h5"
series_every = 20
frames = 2
"#;

const RATIO: &str =
    "[pressure_ratio]\nelements = 300\npoints = [[0.0, 1.10], [10.0e9, 1.08], [30.0e9, 1.05]]\n";

/// The base scene of the mutated studies, and the study.
const STUDY_BASE: &str = r#"[domain]
file = "domain.h5"
[material]
young_macro = 72.0e9
poisson_macro = 0.17
density = 3235.294
[loading]
pressure = [[0.0, 0.0], [1.0e-5, 1.0e8], [2.0e-5, 1.0e8]]
[solver]
duration = 2.0e-5
damping = "local_non_viscous"
[virial]
volume = "shape_corrected"
shape_correction = 1.393
[output]
file = "base.h5"
series_every = 5
frames = 2
"#;

const STUDY: &str = r#"scene = "base.toml"
measure = "elastic"
[[axis]]
name = "safety"
set = { "solver.safety" = [0.5, 0.9] }
[[axis]]
name = "damping"
labels = ["weak", "strong"]
set = { "solver.damping_coefficient" = [0.3, 0.7] }
"#;

/// A directory holding the domain file, the silica law and `files` (name, text).
fn case_dir(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(domain(), d.join("domain.h5")).unwrap();
    std::fs::write(
        d.join("silica.toml"),
        workspace_text("data/materials/silica.toml"),
    )
    .unwrap();
    for (name, text) in files {
        std::fs::write(d.join(name), text).unwrap();
    }
    dir
}

/// `dem check`, a short `dem run` and `dem plot` through a scene reading the
/// calibration file `cal`.
fn throw_calibration(cal: &str) {
    let dir = case_dir(&[("cal.toml", cal), ("case.toml", CALIBRATED)]);
    let d = dir.path();
    let what = format!("calibration file:\n{cal}\n");
    dem_in(d, &["check", "case.toml"], &what);
    let o = dem_in(d, &["run", "-q", "case.toml"], &what);
    if d.join("run.h5").exists() {
        assert_finite(&d.join("run.h5"), &what);
    }
    if o.status.code() == Some(2) {
        assert!(
            !d.join("run.h5").exists(),
            "{what}: refused input, yet a run file"
        );
    }
    std::fs::create_dir(d.join("figures")).unwrap();
    let o = dem_in(
        d,
        &["plot", "cal.toml", "-o", "figures", "--format", "svg"],
        &what,
    );
    if o.status.code() == Some(2) {
        let left = std::fs::read_dir(d.join("figures")).unwrap().count();
        assert_eq!(left, 0, "{what}: refused input, yet figures");
    }
}

/// `dem check` and `dem run` of the densifying scene reading the pressure-ratio
/// file `ratio`.
fn throw_ratio(ratio: &str) {
    let dir = case_dir(&[("ratio.data", ratio), ("case.toml", DENSIFYING)]);
    let d = dir.path();
    let what = format!("pressure-ratio file:\n{ratio}\n");
    dem_in(d, &["check", "case.toml"], &what);
    let o = dem_in(d, &["run", "-q", "case.toml"], &what);
    if d.join("run.h5").exists() {
        assert_finite(&d.join("run.h5"), &what);
    }
    if o.status.code() == Some(2) {
        assert!(
            !d.join("run.h5").exists(),
            "{what}: refused input, yet a run file"
        );
    }
}

/// `dem study` of the study file `study` over the small elastic base scene.
fn throw_study(study: &str) {
    let dir = case_dir(&[("base.toml", STUDY_BASE), ("case.toml", study)]);
    let d = dir.path();
    let what = format!("study file:\n{study}\n");
    let o = dem_in(d, &["study", "-q", "case.toml"], &what);
    assert_dir_finite(d, &what);
    if o.status.code() == Some(2) {
        assert!(
            !d.join("case_study.csv").exists(),
            "{what}: refused input, yet a table"
        );
    }
}

/// `dem campaign` of the scene `scene` with the peaks and job count given.
fn throw_campaign(scene: &str, peaks: &str, jobs: Option<&str>) {
    let dir = case_dir(&[("ratio.data", RATIO), ("case.toml", scene)]);
    let d = dir.path();
    let what = format!("campaign --max-pressure {peaks} --jobs {jobs:?} of:\n{scene}\n");
    let mut args = vec!["campaign", "-q", "case.toml", "--max-pressure", peaks];
    if let Some(j) = jobs {
        args.extend(["--jobs", j]);
    }
    let o = dem_in(d, &args, &what);
    assert_dir_finite(d, &what);
    if o.status.code() == Some(2) {
        assert!(
            !d.join("run_campaign.h5").exists(),
            "{what}: refused input, yet a table"
        );
    }
}

/// `dem calibrate` with the arguments given, then `dem plot` of its file.
fn throw_calibrate(n: &str, seeds: &str, r_tilde: Option<&str>) {
    let dir = case_dir(&[]);
    let d = dir.path();
    let what = format!("calibrate --n {n} --seeds {seeds} --r-tilde {r_tilde:?}");
    let mut args = vec![
        "calibrate",
        "-q",
        "--n",
        n,
        "--seeds",
        seeds,
        "-o",
        "cal.toml",
    ];
    if let Some(r) = r_tilde {
        args.extend(["--r-tilde", r]);
    }
    let o = dem_in(d, &args, &what);
    let cal = d.join("cal.toml");
    if o.status.code() == Some(2) {
        assert!(
            !cal.exists(),
            "{what}: refused input, yet a calibration file"
        );
    }
    if cal.exists() {
        assert_finite_text(&cal, &what);
        dem_in(d, &["plot", "cal.toml", "--format", "svg"], &what);
    }
}

fn few_cases() -> u32 {
    (cases() / 4).max(1)
}

/// The generator's seed: fixed (so that CI runs the same cases every time and a
/// failure reproduces), `DEM_GENERATIVE_SEED` to explore others.
fn seed() -> proptest::test_runner::RngSeed {
    let s = std::env::var("DEM_GENERATIVE_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20261217);
    proptest::test_runner::RngSeed::Fixed(s)
}

fn cases() -> u32 {
    std::env::var("DEM_GENERATIVE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(96)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        max_shrink_iters: 64,
        failure_persistence: None,
        rng_seed: seed(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_scenes_keep_the_promises(
        seed in 0..SEEDS.len(),
        edits in prop::collection::vec(edit(), 1..4),
    ) {
        let text = edits.iter().fold(SEEDS[seed].to_string(), |t, e| apply(&t, e));
        throw_scene(&text);
    }

    #[test]
    fn mutated_domain_files_keep_the_promises(
        dataset in prop::sample::select(vec![
            "elements/position", "elements/radius", "elements/boundary",
            "bonds/pairs", "bonds/rest_length",
        ]),
        index in 0usize..300,
        value in prop::sample::select(vec![
            "0", "-1", "1e-300", "1e300", "nan", "inf", "-inf", "1.5", "299", "300", "4294967295",
        ]),
    ) {
        throw_domain(dataset, index, value);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: few_cases(),
        max_shrink_iters: 32,
        failure_persistence: None,
        rng_seed: seed(),
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_calibration_files_keep_the_promises(edits in prop::collection::vec(edit(), 1..3)) {
        let base = workspace_text("data/calibration/default.toml");
        throw_calibration(&edits.iter().fold(base, |t, e| apply(&t, e)));
    }

    #[test]
    fn mutated_pressure_ratio_files_keep_the_promises(edits in prop::collection::vec(edit(), 1..3)) {
        throw_ratio(&edits.iter().fold(RATIO.to_string(), |t, e| apply(&t, e)));
    }

    #[test]
    fn mutated_study_files_keep_the_promises(edits in prop::collection::vec(edit(), 1..3)) {
        throw_study(&edits.iter().fold(STUDY.to_string(), |t, e| apply(&t, e)));
    }

    #[test]
    fn mutated_campaigns_keep_the_promises(
        edits in prop::collection::vec(edit(), 0..3),
        peaks in prop::sample::select(vec![
            "10e9,20e9", "10e9", "10e9,10e9", "0", "-5e9", "1e15", "nan", "inf",
            "1e-300", "10e9,", "x", "10.01e9,10.02e9", "5e9,30e9,12e9",
        ]),
        jobs in prop::sample::select(vec![None, Some("0"), Some("1"), Some("2"), Some("1000"), Some("-1")]),
    ) {
        let scene = edits.iter().fold(DENSIFYING.to_string(), |t, e| apply(&t, e));
        throw_campaign(&scene, peaks, jobs);
    }

    #[test]
    fn mutated_calibrate_arguments_keep_the_promises(
        n in prop::sample::select(vec!["0", "1", "-1", "150", "320", "1e9", "x", "18446744073709551616"]),
        seeds in prop::sample::select(vec!["1", "1,2", "1,1", "0", "-1", "1.5", "", "18446744073709551615"]),
        r_tilde in prop::sample::select(vec![
            None, Some("0.3,0.6,0.9"), Some("0.5,0.5,0.9"), Some("0,0.5,1"), Some("nan,0.5,0.9"),
            Some("1e-300,0.5,1"), Some("0.4,0.6"), Some("0.3,0.6,0.9,inf"),
        ]),
    ) {
        throw_calibrate(n, seeds, r_tilde);
    }
}

/// The inputs the mutations start from run to the end: a mutation's refusal is the
/// mutation's, not the base's.
#[test]
fn the_unmutated_inputs_run() {
    let ok = |d: &Path, args: &[&str], what: &str| {
        let o = dem_in(d, args, what);
        assert_eq!(o.status.code(), Some(0), "{what}: {}", stderr(&o));
    };
    let cal = workspace_text("data/calibration/default.toml");
    let dir = case_dir(&[("cal.toml", &cal), ("case.toml", CALIBRATED)]);
    ok(dir.path(), &["run", "-q", "case.toml"], "calibrated scene");
    let dir = case_dir(&[("ratio.data", RATIO), ("case.toml", DENSIFYING)]);
    ok(
        dir.path(),
        &["run", "-q", "case.toml"],
        "scene with a pressure ratio",
    );
    ok(
        dir.path(),
        &["campaign", "-q", "case.toml", "--max-pressure", "10e9,20e9"],
        "campaign",
    );
    let dir = case_dir(&[("base.toml", STUDY_BASE), ("case.toml", STUDY)]);
    ok(dir.path(), &["study", "-q", "case.toml"], "study");
    assert_dir_finite(dir.path(), "study");
    let dir = case_dir(&[]);
    let args = [
        "calibrate",
        "-q",
        "--n",
        "320",
        "--seeds",
        "1,2",
        "-o",
        "cal.toml",
    ];
    ok(dir.path(), &args, "calibrate");
    assert_finite_text(&dir.path().join("cal.toml"), "calibrate");
}

#[test]
fn the_edits_do_what_they_say() {
    let t = "a = [1.5, -2]\nb = \"x1\"\n";
    assert_eq!(numbers(t), vec![(5, 8), (10, 12)]);
    assert_eq!(
        apply(t, &Edit::Number(1, 2)),
        "a = [1.5, 1e-300]\nb = \"x1\"\n"
    );
    assert_eq!(
        apply(t, &Edit::Extend(0)),
        "a = [1.5, 1.0, -2]\nb = \"x1\"\n"
    );
    assert_eq!(apply(t, &Edit::Delete(0)), "b = \"x1\"\n");
    assert_eq!(apply(t, &Edit::Swap(0)), "b = \"x1\"\na = [1.5, -2]\n");
}
