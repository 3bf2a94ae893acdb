//! The Rust driver of `crates/dem-scene/examples/densify.rs` writes what `dem run`
//! writes: every dataset of the two run files, bit for bit, on the main job at
//! 2 000 elements.

mod common;

#[path = "../../dem-scene/examples/densify.rs"]
mod densify;

use std::path::Path;

use common::{dem, run, stderr};
use dem_io::h5::H5Reader;

/// Every dataset of `a` is in `b` with the same bits, and `b` has no other.
fn assert_same_datasets(a: &Path, b: &Path) -> usize {
    let (ra, rb) = (H5Reader::open(a).unwrap(), H5Reader::open(b).unwrap());
    fn walk(ra: &H5Reader, rb: &H5Reader, group: &str, count: &mut usize) {
        let join = |name: &str| {
            if group.is_empty() {
                name.to_string()
            } else {
                format!("{group}/{name}")
            }
        };
        let (da, db) = (
            ra.datasets(group).unwrap_or_default(),
            rb.datasets(group).unwrap_or_default(),
        );
        assert_eq!(da, db, "datasets of /{group}");
        for d in &da {
            let path = join(d);
            let same = match (ra.f64s(&path), rb.f64s(&path)) {
                (Ok(x), Ok(y)) => {
                    x.len() == y.len() && x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits())
                }
                _ => match (ra.u64s(&path), rb.u64s(&path)) {
                    (Ok(x), Ok(y)) => x == y,
                    _ => ra.u8s(&path).unwrap() == rb.u8s(&path).unwrap(),
                },
            };
            assert!(same, "/{path} differs");
            *count += 1;
        }
        let (ga, gb) = (
            ra.groups(group).unwrap_or_default(),
            rb.groups(group).unwrap_or_default(),
        );
        assert_eq!(ga, gb, "groups of /{group}");
        for g in &ga {
            walk(ra, rb, &join(g), count);
        }
    }
    let mut count = 0;
    walk(&ra, &rb, "", &mut count);
    count
}

#[test]
fn the_rust_driver_writes_the_datasets_dem_run_writes() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let main_job = std::fs::read_to_string(root.join("data/scenes/silica_sphere.toml")).unwrap();
    let law = root.join("data/materials/silica.toml");
    let text = main_job.replace("n = 20000", "n = 2000").replace(
        "\"../materials/silica.toml\"",
        &format!("{:?}", law.display().to_string()),
    );
    assert_ne!(text, main_job);
    let scene = dir.path().join("sphere.toml");
    std::fs::write(&scene, &text).unwrap();
    let (by_cli, by_driver) = (dir.path().join("cli.h5"), dir.path().join("driver.h5"));
    let o = run(dem().arg("run").arg(&scene).arg("-o").arg(&by_cli));
    assert!(o.status.success(), "{}", stderr(&o));
    let (end, densified) = densify::drive(&scene, &by_driver).unwrap();
    let d = densified.expect("the main job densifies");
    assert!(!end.interrupted && end.last.is_some_and(|r| r.step == end.step));
    // The cycle goes beyond the end of densification: the law's saturated change.
    assert!(d.law_permanent_strain > 0.17 && d.saturated > 0.5, "{d:?}");
    let datasets = assert_same_datasets(&by_cli, &by_driver);
    assert!(datasets > 40, "{datasets} datasets");
}
