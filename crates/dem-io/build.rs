//! The commit this crate was built from, for the files' `code_commit` attribute
//! ([`CODE_COMMIT`](../src/lib.rs)): `git rev-parse HEAD` of the checkout the crate
//! sits in, with `-modified` when tracked files differ from that commit, or
//! `unknown` outside a checkout (a build from crates.io, no git). Cargo runs this
//! again when HEAD, its branch, the index or a source file of the workspace
//! changes, so the value is never a stale commit's.

use std::path::Path;
use std::process::Command;

fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(dir)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let dir = Path::new(&dir);
    let commit = git(dir, &["rev-parse", "--verify", "HEAD"]);
    if commit.is_some() {
        let mut watched = vec![
            "HEAD".to_string(),
            "index".to_string(),
            "packed-refs".to_string(),
        ];
        if let Some(branch) = git(dir, &["symbolic-ref", "-q", "HEAD"]) {
            watched.push(branch);
        }
        for w in watched {
            if let Some(p) = git(
                dir,
                &["rev-parse", "--path-format=absolute", "--git-path", &w],
            ) {
                println!("cargo:rerun-if-changed={p}");
            }
        }
        if let Some(top) = git(dir, &["rev-parse", "--show-toplevel"]) {
            for p in ["crates", "Cargo.toml", "Cargo.lock"] {
                println!("cargo:rerun-if-changed={top}/{p}");
            }
        }
    } else {
        println!("cargo:rerun-if-changed=build.rs");
    }
    let modified =
        git(dir, &["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    let value = match commit {
        Some(c) if modified => format!("{c}-modified"),
        Some(c) => c,
        None => "unknown".to_string(),
    };
    println!("cargo:rustc-env=DEM_CODE_COMMIT={value}");
}
