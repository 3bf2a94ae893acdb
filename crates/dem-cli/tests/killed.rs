//! A campaign and a study killed (`kill -9`) in the middle of a run, then
//! resumed, end with the files of one that ran through: every series value and
//! the end state of every run bit for bit, so the same table. The campaign is
//! also run through with another `--jobs` (so other threads per run): the same.

use std::path::Path;
use std::time::{Duration, Instant};

use dem_io::h5::H5Reader;

mod common;
use common::{domain, finish, scene, spawn, stderr};

const LIMIT: Duration = Duration::from_secs(300);

/// A 300-element densifying cycle of about 7 000 steps, checkpointed every 500.
fn cycle() -> String {
    let rest = r#"[loading]
pressure = [[0.0, 0.0], [2.5e-3, 1.0e10], [5.0e-3, 0.0]]
[solver]
duration = 5.0e-3
damping = "local_non_viscous"
[virial]
volume = "shape_corrected"
shape_correction = 1.393
[densification]
law = "silica.toml"
[output]
file = "run.h5"
series_every = 100
frames = 2
checkpoint_every = 500
"#;
    format!("{}{}{rest}", scene::DOMAIN_FILE, scene::SILICA)
}

/// A directory for one command: the domain file, the law, the scene.
fn setup(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(domain(), dir.path().join("domain.h5")).unwrap();
    let law = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/materials/silica.toml");
    std::fs::copy(law, dir.path().join("silica.toml")).unwrap();
    for (name, text) in files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    dir
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// Runs `a` in `dir` to its end; exit 0.
fn through(dir: &Path, a: &[&str]) -> Duration {
    let t0 = Instant::now();
    let o = finish(spawn(dir, &args(a)), LIMIT, &a.join(" "));
    assert_eq!(o.status.code(), Some(0), "{}: {}", a.join(" "), stderr(&o));
    t0.elapsed()
}

/// Starts `a` in `dir`, kills it (SIGKILL) after `after`, then runs it again
/// with `--resume` to its end.
fn killed_then_resumed(dir: &Path, a: &[&str], after: Duration) {
    let mut child = spawn(dir, &args(a));
    std::thread::sleep(after);
    let killed = child.try_wait().unwrap().is_none();
    assert!(
        killed,
        "{}: ended before the kill at {after:?}",
        a.join(" ")
    );
    child.kill().unwrap();
    child.wait().unwrap();
    // Something to resume: a run had begun its file.
    let begun = run_files(dir);
    assert!(
        !begun.is_empty(),
        "{}: no run file at {after:?}",
        a.join(" ")
    );
    let mut again = a.to_vec();
    again.push("--resume");
    through(dir, &again);
}

/// The `.h5` files of `dir`, sorted.
fn run_files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".h5") && n != "domain.h5")
        .collect();
    v.sort();
    v
}

/// Every float dataset of the groups `groups` of two files, as bits.
fn assert_same_bits(a: &Path, b: &Path, groups: &[&str], skip: &[&str]) {
    let (ra, rb) = (H5Reader::open(a).unwrap(), H5Reader::open(b).unwrap());
    for g in groups {
        if !ra.exists(g) {
            continue;
        }
        let names = ra.datasets(g).unwrap();
        assert_eq!(names, rb.datasets(g).unwrap(), "{}: /{g}", b.display());
        for n in names.iter().filter(|n| !skip.contains(&n.as_str())) {
            let p = format!("{g}/{n}");
            let bits = |r: &H5Reader| -> Vec<u64> {
                match r.f64s(&p) {
                    Ok(v) => v.iter().map(|x| x.to_bits()).collect(),
                    Err(_) => r.u64s(&p).unwrap(),
                }
            };
            assert_eq!(bits(&ra), bits(&rb), "{}: /{p}", b.display());
        }
    }
}

#[test]
fn a_campaign_killed_and_resumed_or_run_with_other_jobs_gives_the_same_runs() {
    let peaks = ["--max-pressure", "10e9,20e9"];
    let cycle = cycle();
    let whole = setup(&[("cycle.toml", cycle.as_str())]);
    let cmd = |jobs: &'static str| {
        let mut a = vec!["campaign", "-q", "cycle.toml", "--jobs", jobs];
        a.extend(peaks);
        a
    };
    let took = through(whole.path(), &cmd("2"));
    let cut = setup(&[("cycle.toml", cycle.as_str())]);
    // One run at a time, each with both threads: the kill lands in the first.
    killed_then_resumed(cut.path(), &cmd("1"), took / 2);
    let files = run_files(whole.path());
    assert_eq!(files, run_files(cut.path()));
    assert_eq!(files.len(), 3, "two runs and the table: {files:?}");
    for f in &files {
        let (a, b) = (whole.path().join(f), cut.path().join(f));
        assert_same_bits(&a, &b, &["series", "checkpoint"], &[]);
        assert_same_bits(&a, &b, &["campaign"], &["seconds"]);
    }
}

#[test]
fn a_study_killed_and_resumed_gives_the_same_runs() {
    let study = r#"scene = "cycle.toml"
measure = "densification"
[[axis]]
name = "damping"
set = { "solver.damping_coefficient" = [0.5, 0.9] }
"#;
    let cycle = cycle();
    let files = [("cycle.toml", cycle.as_str()), ("s.toml", study)];
    let whole = setup(&files);
    let cmd = ["study", "-q", "s.toml"];
    let took = through(whole.path(), &cmd);
    let cut = setup(&files);
    killed_then_resumed(cut.path(), &cmd, took / 2);
    let names = run_files(whole.path());
    assert_eq!(names, run_files(cut.path()));
    assert_eq!(names.len(), 3, "the base and two variants: {names:?}");
    for f in &names {
        let (a, b) = (whole.path().join(f), cut.path().join(f));
        assert_same_bits(&a, &b, &["series", "checkpoint"], &[]);
    }
    // The table: the same rows but for the wall time and the Pareto fronts
    // (error against wall time).
    let table = |d: &Path| -> Vec<String> {
        let text = std::fs::read_to_string(d.join("s_study.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let timed = |k: usize| header[k] == "seconds" || header[k].starts_with("front_");
        lines
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(k, _)| !timed(*k))
                    .map(|(_, c)| c)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    assert_eq!(table(whole.path()), table(cut.path()));
}
