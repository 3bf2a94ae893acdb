//! What the end-to-end tests share: running the binary, and the harness of the
//! bad-input directories (each file starts with `# error: <text>`).

#![allow(dead_code)] // each test file uses its part

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use dem_io::h5::{Data, H5Editor, H5Reader};

pub fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

pub fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("dem runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Every `.toml` file of `dir` (under the crate) with the error text its first line
/// documents.
pub fn documented_errors(dir: &str) -> Vec<(PathBuf, String)> {
    let inputs = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut files: Vec<(PathBuf, String)> = std::fs::read_dir(&inputs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|path| {
            let text = std::fs::read_to_string(&path).unwrap();
            let expected = text
                .lines()
                .next()
                .and_then(|l| l.strip_prefix("# error: "))
                .unwrap_or_else(|| panic!("{} lacks its `# error:` line", path.display()))
                .to_string();
            (path, expected)
        })
        .collect();
    files.sort();
    files
}

/// `o` is a refusal of bad input (exit 2, no panic) that says `expected`.
pub fn assert_refused(o: &Output, expected: &str, what: &str) {
    assert_eq!(o.status.code(), Some(2), "{what}: {}", stderr(o));
    assert!(
        stderr(o).contains(expected),
        "{what}:\n expected: {expected}\n got:      {}",
        stderr(o)
    );
    assert!(!stderr(o).contains("panicked"), "{what}");
}

/// A valid domain file every case starts from, packed once.
pub fn domain() -> &'static Path {
    static DOMAIN: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, p) = DOMAIN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("domain.h5");
        let o = dem()
            .args(["pack", "-q", "-n", "300", "--seed", "4", "-o"])
            .arg(&p)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        (dir, p)
    });
    p
}

/// `DATASET INDEX VALUE [as f64|u32]`: one value (or all) of a dataset rewritten,
/// stored as f64 or u32 when asked.
pub fn mutate(file: &Path, spec: &str) {
    let w: Vec<&str> = spec.split_whitespace().collect();
    let (name, index, value) = (w[0], w[1], w[2].parse::<f64>().unwrap());
    let as_f64 = w.get(3..) == Some(&["as", "f64"][..]);
    let as_u32 = w.get(3..) == Some(&["as", "u32"][..]);
    let r = H5Reader::open(file).unwrap();
    let shape = r.shape(name).unwrap();
    let mut v = r.f64s(name).unwrap();
    drop(r);
    match index {
        "all" => v.iter_mut().for_each(|x| *x = value),
        k => v[k.parse::<usize>().unwrap()] = value,
    }
    let data = match name {
        _ if as_f64 => Data::F64(v),
        _ if as_u32 => Data::U32(v.iter().map(|&x| x as u32).collect()),
        "bonds/pairs" => Data::U32(v.iter().map(|&x| x as u32).collect()),
        "elements/boundary" => Data::U8(v.iter().map(|&x| x as u8).collect()),
        _ => Data::F64(v),
    };
    let e = H5Editor::open(file).unwrap();
    e.delete(name).unwrap();
    e.dataset(name, data, &shape, vec![]).unwrap();
    e.close().unwrap();
}

pub fn spawn(dir: &Path, args: &[String]) -> Child {
    dem()
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for `child` at most `limit`: a command that does not end is a hang.
pub fn finish(mut child: Child, limit: Duration, what: &str) -> Output {
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("{what}: still running after {limit:?} (a hang)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Every float dataset of an HDF5 file, recursively.
pub fn assert_finite(file: &Path, what: &str) {
    let r = H5Reader::open(file).unwrap();
    fn walk(r: &H5Reader, group: &str, what: &str) {
        for d in r.datasets(group).unwrap_or_default() {
            let path = if group.is_empty() {
                d
            } else {
                format!("{group}/{d}")
            };
            if let Ok(v) = r.f64s(&path) {
                assert!(
                    v.iter().all(|x| x.is_finite()),
                    "{what}: /{path} holds a non-finite value"
                );
            }
        }
        for g in r.groups(group).unwrap_or_default() {
            let path = if group.is_empty() {
                g
            } else {
                format!("{group}/{g}")
            };
            walk(r, &path, what);
        }
    }
    walk(&r, "", what);
}

/// The scene tables the end-to-end tests share; each test adds the tables its
/// case is about (loading, solver, stages, output) as TOML, as a user writes them.
pub mod scene {
    use std::path::{Path, PathBuf};

    /// `[domain.packing]`: a sphere of `n` elements, `diameter` m, packed from `seed`.
    pub fn packed_sphere(diameter: f64, n: usize, seed: u64) -> String {
        format!("[domain.packing]\ndiameter = {diameter:?}\nn = {n}\nseed = {seed}\n")
    }

    /// `[domain]` read from `domain.h5` beside the scene (the test copies it in).
    pub const DOMAIN_FILE: &str = "[domain]\nfile = \"domain.h5\"\n";

    /// `[material]` given as the beams' own parameters (E_mu, r~, nu_mu).
    pub const BEAMS: &str =
        "[material]\nyoung = 129e9\nr_tilde = 0.6\npoisson = 0.3\ndensity = 3235.294\n";

    /// `[material]` as silica's macroscopic targets, through the shipped calibration.
    pub const SILICA: &str =
        "[material]\nyoung_macro = 72.0e9\npoisson_macro = 0.17\ndensity = 3235.294\n";

    /// Writes `text` as `dir/name`; the path.
    pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}
