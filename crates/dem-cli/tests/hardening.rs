//! The hardening regression directories: `tests/hardening/<class>/*.toml`, one per
//! bad input (or hostile sequence of commands) found, each with the outcome it must
//! have written in its header. A case runs in a fresh directory holding a valid
//! 300-element `domain.h5` and the case file itself as `case.toml`.
//!
//! Header lines (comments before the first TOML line), in any order:
//!
//! | line | meaning |
//! |---|---|
//! | `# command: ARGS` | the `dem` command checked (`{case}` is `case.toml`) |
//! | `# exit: N` | its exit code (default 2) |
//! | `# error: TEXT` | text its standard error must contain |
//! | `# before: N ARGS` | a command run first, which must exit with N |
//! | `# remove: FILE` | FILE is deleted after the `before` commands |
//! | `# domain: DATASET INDEX VALUE [as f64|u32]` | rewrites one value (`all`: every value) of `domain.h5` first |
//! | `# fifo: NAME`, `# dir: NAME` | creates a FIFO or a directory first |
//! | `# background: ARGS` | a `dem` command started first and kept running (until its output's lock exists) |
//! | `# locks: FILE` | the output whose lock the background command takes (default: its `-o FILE`) |
//! | `# interrupt: SECONDS` | sends Ctrl-C (SIGINT) to the command after that long |
//! | `# unchanged: FILE` | FILE has the same bytes after the commands as before |
//! | `# absent: FILE` | FILE does not exist afterwards |
//! | `# finite: FILE` | every number in the HDF5 file FILE is finite |
//! | `# stdout: TEXT` | text its standard output must contain |
//! | `# copy: PATH` | copies the workspace's file PATH (a law, say) into the directory first |

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

mod common;
use common::{assert_finite, domain, finish, mutate, spawn, stderr};

#[derive(Default, Debug)]
struct Case {
    command: Vec<String>,
    exit: i32,
    error: Option<String>,
    before: Vec<(i32, Vec<String>)>,
    domain: Vec<String>,
    fifo: Vec<String>,
    dirs: Vec<String>,
    background: Option<Vec<String>>,
    locks: Option<String>,
    interrupt: Option<f64>,
    unchanged: Vec<String>,
    absent: Vec<String>,
    finite: Vec<String>,
    stdout: Vec<String>,
    copy: Vec<String>,
    remove: Vec<String>,
}

fn words(s: &str) -> Vec<String> {
    s.split_whitespace()
        .map(|w| w.replace("{case}", "case.toml"))
        .collect()
}

fn parse(path: &Path) -> Case {
    let text = std::fs::read_to_string(path).unwrap();
    let mut c = Case {
        exit: 2,
        ..Case::default()
    };
    for line in text.lines().take_while(|l| l.starts_with('#')) {
        let Some((key, value)) = line[1..].trim().split_once(':') else {
            continue;
        };
        let value = value.trim();
        match key {
            "command" => c.command = words(value),
            "exit" => c.exit = value.parse().unwrap(),
            "error" => c.error = Some(value.to_string()),
            "before" => {
                let (code, rest) = value.split_once(' ').unwrap();
                c.before.push((code.parse().unwrap(), words(rest)));
            }
            "domain" => c.domain.push(value.to_string()),
            "fifo" => c.fifo.push(value.to_string()),
            "dir" => c.dirs.push(value.to_string()),
            "background" => c.background = Some(words(value)),
            "locks" => c.locks = Some(value.to_string()),
            "interrupt" => c.interrupt = Some(value.parse().unwrap()),
            "unchanged" => c.unchanged.push(value.to_string()),
            "absent" => c.absent.push(value.to_string()),
            "finite" => c.finite.push(value.to_string()),
            "stdout" => c.stdout.push(value.to_string()),
            "copy" => c.copy.push(value.to_string()),
            "remove" => c.remove.push(value.to_string()),
            _ => {}
        }
    }
    assert!(
        !c.command.is_empty(),
        "{} lacks its `# command:` line",
        path.display()
    );
    c
}

fn sigint(child: &Child) {
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -INT");
}

/// The output's lock file of a `dem` argument list (`-o FILE`).
fn lock_of(dir: &Path, args: &[String]) -> PathBuf {
    let i = args.iter().position(|a| a == "-o").expect("-o FILE");
    let out = dir.join(&args[i + 1]);
    let name = out.file_name().unwrap().to_string_lossy().into_owned();
    out.with_file_name(format!(".{name}.lock"))
}

fn run_case(path: &Path) {
    let what = path.display().to_string();
    let c = parse(path);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::copy(domain(), d.join("domain.h5")).unwrap();
    std::fs::copy(path, d.join("case.toml")).unwrap();
    for m in &c.domain {
        mutate(&d.join("domain.h5"), m);
    }
    for f in &c.copy {
        let from = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(f);
        let name = Path::new(f).file_name().unwrap();
        std::fs::copy(&from, d.join(name)).unwrap_or_else(|e| panic!("{what}: copy {f}: {e}"));
    }
    for f in &c.fifo {
        let ok = Command::new("mkfifo")
            .arg(d.join(f))
            .status()
            .unwrap()
            .success();
        assert!(ok, "mkfifo");
    }
    for f in &c.dirs {
        std::fs::create_dir(d.join(f)).unwrap();
    }
    // A hang, not a slow case: the 100 000-element case takes 73 s alone on this
    // machine in a slow phase, more beside the other test binaries.
    let limit = Duration::from_secs(300);
    for (code, args) in &c.before {
        let o = finish(spawn(d, args), limit, &what);
        assert_eq!(
            o.status.code(),
            Some(*code),
            "{what}: before `{}`: {}",
            args.join(" "),
            stderr(&o)
        );
    }
    for f in &c.remove {
        std::fs::remove_file(d.join(f)).unwrap_or_else(|e| panic!("{what}: remove {f}: {e}"));
    }
    let before: Vec<Vec<u8>> = c
        .unchanged
        .iter()
        .map(|f| std::fs::read(d.join(f)).unwrap_or_else(|_| panic!("{what}: {f} missing")))
        .collect();
    let background = c.background.as_ref().map(|args| {
        let child = spawn(d, args);
        let lock = match &c.locks {
            Some(f) => lock_of(d, &["-o".to_string(), f.clone()]),
            None => lock_of(d, args),
        };
        let t0 = Instant::now();
        while !lock.exists() {
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "{what}: the background command never locked its output"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        child
    });
    let child = spawn(d, &c.command);
    if let Some(s) = c.interrupt {
        std::thread::sleep(Duration::from_secs_f64(s));
        sigint(&child);
    }
    let o = finish(child, limit, &what);
    if let Some(b) = background {
        sigint(&b);
        finish(b, limit, &what);
    }
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{what}: {err}");
    assert_eq!(o.status.code(), Some(c.exit), "{what}: {err}");
    if let Some(e) = &c.error {
        assert!(
            err.contains(e.as_str()),
            "{what}:\n expected: {e}\n got:      {err}"
        );
    }
    let out = String::from_utf8_lossy(&o.stdout);
    for t in &c.stdout {
        assert!(
            out.contains(t.as_str()),
            "{what}:\n expected on stdout: {t}\n got: {out}"
        );
    }
    for (f, bytes) in c.unchanged.iter().zip(&before) {
        assert!(
            std::fs::read(d.join(f)).ok().as_ref() == Some(bytes),
            "{what}: {f} was changed"
        );
    }
    for f in &c.absent {
        assert!(!d.join(f).exists(), "{what}: {f} exists");
    }
    for f in &c.finite {
        assert_finite(&d.join(f), &what);
    }
    // No temporary file or lock is left behind.
    for e in std::fs::read_dir(d).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            !name.starts_with(".tmp-") && !name.ends_with(".lock"),
            "{what}: {name} left behind"
        );
    }
}

fn run_class(class: &str) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/hardening")
        .join(class);
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    cases.sort();
    assert!(!cases.is_empty(), "{} is empty", dir.display());
    for case in cases {
        run_case(&case);
    }
}

#[test]
fn crashes_and_hangs() {
    run_class("crashes_and_hangs");
}

#[test]
fn non_finite_values() {
    run_class("non_finite_values");
}

#[test]
fn resume() {
    run_class("resume");
}

#[test]
fn lost_data() {
    run_class("lost_data");
}

#[test]
fn silently_accepted_nonsense() {
    run_class("silently_accepted_nonsense");
}

#[test]
fn misleading_messages() {
    run_class("misleading_messages");
}

/// The stability matrix (docs/accuracy.md): extreme and stiff cases, each stable
/// or stopped with its diagnostic (step, element, quantity), never a panic or a
/// non-finite output.
#[test]
fn stability() {
    run_class("stability");
}

/// Bad study files (`dem study`): each refused before any run, with the place.
#[test]
fn bad_studies() {
    run_class("bad_studies");
}

#[test]
fn interrupts() {
    run_class("interrupts");
}
