//! What the end-to-end tests share: running the binary, and the harness of the
//! bad-input directories (each file starts with `# error: <text>`).

#![allow(dead_code)] // each test file uses its part

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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
