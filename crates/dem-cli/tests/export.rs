//! What a run file says about itself (the material used, the code that wrote it,
//! choices by their scene names, units that parse), and `dem export` of a run:
//! its H5MD trajectory bit for bit its frames, its XDMF sidecar the one the run
//! wrote.

use std::path::{Path, PathBuf};

use dem_io::h5::H5Reader;

mod common;
use common::scene::{SILICA, packed_sphere};
use common::{assert_refused, dem, run, stderr, stdout};

/// A 300-element sphere under pressure, its material read from the shipped
/// calibration at the given targets; 4 frames of position, velocity and stress.
fn scene(dir: &Path) -> PathBuf {
    let rest = r#"
[loading]
pressure = [[0.0, 0.0], [2.0e-6, 5.0e8]]

[solver]
duration = 2.0e-6
damping = "local_non_viscous"
damping_coefficient = 0.5

[virial]
volume = "shape_corrected"
shape_correction = 0.8

[output]
frames = 4
series_every = 5
fields = ["position", "velocity", "stress", "pressure"]
"#;
    let text = format!("{}{}{rest}", packed_sphere(0.01, 300, 5), SILICA);
    common::scene::write(dir, "sphere.toml", &text)
}

fn run_scene(dir: &Path, extra: &[&str]) -> PathBuf {
    let out = dir.join("run.h5");
    let o = run(dem()
        .arg("run")
        .arg(scene(dir))
        .arg("-o")
        .arg(&out)
        .arg("-q")
        .args(extra));
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

fn text(a: &std::collections::HashMap<String, hdf5_pure::AttrValue>, k: &str) -> String {
    a.get(k)
        .and_then(|v| v.as_str())
        .unwrap_or_else(|| panic!("no string attribute {k}"))
        .to_string()
}

#[test]
fn a_run_file_names_its_material_its_code_and_its_choices() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_scene(dir.path(), &[]);
    let h = H5Reader::open(&out).unwrap();
    let root = h.attrs("").unwrap();
    // Choices by the names a scene gives them, the damping's parameter a number.
    assert_eq!(text(&root, "rotation"), "exponential_map");
    assert_eq!(text(&root, "measure"), "half_angle_sine");
    assert_eq!(text(&root, "damping"), "local_non_viscous");
    assert_eq!(root["damping_coefficient"].as_f64(), Some(0.5));
    assert!(!root.contains_key("damping_rate"));
    assert_eq!(text(&root, "unit_system"), "SI");
    // The commit: 40 hexadecimal digits, maybe marked modified, in a build from a
    // git checkout; `unknown` only outside one (a source tarball).
    let commit = text(&root, "code_commit");
    let hash = commit.strip_suffix("-modified").unwrap_or(&commit);
    let in_checkout = std::process::Command::new("git")
        .args(["rev-parse", "--verify", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .is_ok_and(|o| o.status.success());
    if in_checkout {
        assert!(
            hash.len() == 40 && hash.chars().all(|c| c.is_ascii_hexdigit()),
            "{commit}"
        );
    } else {
        assert_eq!(commit, "unknown");
    }
    // The bond parameters the run used are those `dem check` resolves from the
    // calibration, bit for bit, with the targets they were read at.
    let o = run(dem().arg("check").arg(scene(dir.path())).arg("--json"));
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let m = h.attrs("material").unwrap();
    for k in ["young", "r_tilde", "poisson", "density"] {
        assert_eq!(
            m[k].as_f64().map(f64::to_bits),
            j["material"][k].as_f64().map(f64::to_bits),
            "material {k}"
        );
    }
    assert_eq!(m["young_macro"].as_f64(), Some(72.0e9));
    assert_eq!(m["poisson_macro"].as_f64(), Some(0.17));
    assert!(
        text(&m, "source").contains("young_macro"),
        "{}",
        text(&m, "source")
    );
    assert_eq!(j["integrator"]["damping"], "local_non_viscous");
    assert_eq!(j["integrator"]["damping_coefficient"], 0.5);
    assert_eq!(j["integrator"]["rotation"], "exponential_map");
    // Every units attribute is a unit (the documented ones), never words: the
    // words are in the description.
    let allowed = [
        "m", "m/s", "rad/s", "N", "N m", "Pa", "m^3", "kg", "kg/m^3", "J", "s", "1",
    ];
    let mut checked = 0;
    let mut paths: Vec<String> = ["elements", "bonds", "series", "surface"]
        .iter()
        .flat_map(|g| {
            h.datasets(g)
                .unwrap()
                .into_iter()
                .map(move |d| format!("{g}/{d}"))
        })
        .collect();
    for f in h.groups("frames").unwrap() {
        for d in h.datasets(&format!("frames/{f}")).unwrap() {
            paths.push(format!("frames/{f}/{d}"));
        }
    }
    for p in &paths {
        let a = h.dataset_attrs(p).unwrap();
        if let Some(u) = a.get("units").and_then(|v| v.as_str()) {
            assert!(allowed.contains(&u), "/{p}: units {u:?}");
            checked += 1;
        }
    }
    assert!(checked > 20, "{checked} units attributes");
}

#[test]
fn the_h5md_trajectory_is_the_run_files_frames_time_major() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_scene(dir.path(), &[]);
    let o = run(dem().args(["export", "--format", "h5md"]).arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let traj = dir.path().join("run.h5md");
    let nm = dir.path().join("nm.h5md");
    let o = run(dem()
        .args(["export", "--format", "h5md", "--position-unit", "nm"])
        .arg(&out)
        .arg("-o")
        .arg(&nm));
    assert!(o.status.success(), "{}", stderr(&o));
    let (r, t, tn) = (
        H5Reader::open(&out).unwrap(),
        H5Reader::open(&traj).unwrap(),
        H5Reader::open(&nm).unwrap(),
    );
    let frames = r.groups("frames").unwrap();
    assert_eq!(frames.len(), 5, "{frames:?}"); // steps 0 and 4 frames
    let n = 300;
    assert_eq!(
        t.attrs("h5md").unwrap()["version"].to_i64s(),
        Some(vec![1, 1])
    );
    for (field, width) in [
        ("position", 3),
        ("velocity", 3),
        ("stress", 9),
        ("pressure", 1),
    ] {
        let g = format!("particles/elements/{field}");
        let value = t.f64s(&format!("{g}/value")).unwrap();
        let mut shape = vec![frames.len(), n];
        match width {
            1 => {}
            9 => shape.extend([3, 3]),
            w => shape.push(w),
        }
        assert_eq!(t.shape(&format!("{g}/value")).unwrap(), shape, "{field}");
        let steps = t.u64s(&format!("{g}/step")).unwrap();
        let times = t.f64s(&format!("{g}/time")).unwrap();
        let per = n * width;
        for (k, f) in frames.iter().enumerate() {
            let a = r.attrs(&format!("frames/{f}")).unwrap();
            assert_eq!(Some(steps[k]), a["step"].as_u64());
            assert_eq!(times[k].to_bits(), a["time"].as_f64().unwrap().to_bits());
            let frame = r.f64s(&format!("frames/{f}/{field}")).unwrap();
            let slab = &value[k * per..(k + 1) * per];
            assert!(
                frame
                    .iter()
                    .zip(slab)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{field} at frame {f}"
            );
            if field == "position" {
                // The nm file: each value times 1e9, rounded once.
                let nm = tn.f64s(&format!("{g}/value")).unwrap();
                let slab = &nm[k * per..(k + 1) * per];
                assert!(
                    frame
                        .iter()
                        .zip(slab)
                        .all(|(a, b)| (a * 1e9).to_bits() == b.to_bits())
                );
            }
        }
    }
    let unit = |f: &H5Reader, p: &str| text(&f.dataset_attrs(p).unwrap(), "unit");
    assert_eq!(unit(&t, "particles/elements/position/value"), "m");
    assert_eq!(unit(&tn, "particles/elements/position/value"), "nm");
    assert_eq!(unit(&t, "particles/elements/velocity/value"), "m s-1");
    assert_eq!(unit(&t, "particles/elements/stress/value"), "Pa");
    // Every series column is an observable, bit for bit.
    let steps = r.u64s("series/step").unwrap();
    for c in r.datasets("series").unwrap() {
        if c == "step" || c == "time" {
            continue;
        }
        let a = r.f64s(&format!("series/{c}")).unwrap();
        let b = t.f64s(&format!("observables/{c}/value")).unwrap();
        assert!(
            a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()) && a.len() == b.len(),
            "{c}"
        );
        assert_eq!(
            t.u64s(&format!("observables/{c}/step")).unwrap(),
            steps,
            "{c}"
        );
    }
    // The material and the beams ride along.
    assert_eq!(
        t.attrs("parameters/material").unwrap()["young"].as_f64(),
        r.attrs("material").unwrap()["young"].as_f64()
    );
    assert_eq!(
        t.u32s("parameters/bonds/pairs").unwrap(),
        r.u32s("bonds/pairs").unwrap()
    );
}

#[test]
fn the_xdmf_of_a_finished_run_is_the_one_its_run_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_scene(dir.path(), &["--xdmf"]);
    let sidecar = dir.path().join("run.xdmf");
    let written = std::fs::read(&sidecar).unwrap();
    std::fs::remove_file(&sidecar).unwrap();
    let o = run(dem().args(["export", "--format", "xdmf"]).arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(&sidecar).unwrap(), written);
}

#[test]
fn export_refuses_what_it_cannot_write() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_scene(dir.path(), &[]);
    // A domain file is no run file; a run file is no domain file.
    let domain = common::domain();
    let o = run(dem()
        .args(["export", "--format", "h5md"])
        .arg(domain)
        .arg("-o")
        .arg(dir.path().join("d.h5md")));
    assert_refused(&o, "is not a run file", "h5md of a domain file");
    let o = run(dem().args(["export", "--format", "xdmf"]).arg(domain));
    assert_refused(&o, "not a run file", "xdmf of a domain file");
    let o = run(dem()
        .args(["export"])
        .arg(&out)
        .arg("-o")
        .arg(dir.path().join("x.data")));
    assert!(!o.status.success(), "lammps of a run file");
    // The sidecar's place is beside the run; LAMMPS needs a file name.
    let o = run(dem()
        .args(["export", "--format", "xdmf"])
        .arg(&out)
        .arg("-o")
        .arg(dir.path().join("y.xdmf")));
    assert_refused(&o, "is written beside the run file", "xdmf -o");
    let o = run(dem().arg("export").arg(domain));
    assert_refused(&o, "-o FILE", "lammps without -o");
    // A run without positions has no trajectory to place.
    let s = std::fs::read_to_string(scene(dir.path())).unwrap().replace(
        r#"fields = ["position", "velocity", "stress", "pressure"]"#,
        r#"fields = ["velocity"]"#,
    );
    let p = dir.path().join("nopos.toml");
    std::fs::write(&p, s).unwrap();
    let o = run(dem()
        .arg("run")
        .arg(&p)
        .arg("-o")
        .arg(dir.path().join("nopos.h5"))
        .arg("-q"));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dem()
        .args(["export", "--format", "h5md"])
        .arg(dir.path().join("nopos.h5")));
    assert_refused(&o, "have no `position`", "h5md without positions");
    let o = run(dem()
        .args(["export", "--format", "xdmf"])
        .arg(dir.path().join("nopos.h5")));
    assert_refused(&o, "have no `position`", "xdmf without positions");
    for f in ["nopos.h5md", "nopos.xdmf", "d.h5md", "y.xdmf"] {
        assert!(!dir.path().join(f).exists(), "{f} written behind a refusal");
    }
}

/// The bar of `data/scenes/tension_bar.toml` (4 beams in series, 1 N on the free
/// end) with every bond field: at rest, each beam carries the end force, stretched
/// by `F / (E A)`, in the frames, the XDMF's beam grid and the H5MD observables.
#[test]
fn bond_fields_carry_the_bars_end_force() {
    let dir = tempfile::tempdir().unwrap();
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes");
    let text = std::fs::read_to_string(scenes.join("tension_bar.toml"))
        .unwrap()
        .replace(
            "frames = 10",
            r#"frames = 10
fields = ["position", "bond_force", "bond_axial_force", "bond_stretch", "bond_rest_length", "bond_radius", "bond_young", "bond_poisson"]"#,
        );
    let scene = dir.path().join("bar.toml");
    std::fs::write(&scene, text).unwrap();
    let out = dir.path().join("bar.h5");
    let o = run(dem()
        .arg("run")
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .args(["-q", "--xdmf"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let h = H5Reader::open(&out).unwrap();
    let last = h.groups("frames").unwrap().pop().unwrap();
    let g = |f: &str| h.f64s(&format!("frames/{last}/{f}")).unwrap();
    let (e, r) = (70e9, 0.6 * 0.5e-3);
    let area = std::f64::consts::PI * r * r;
    // Linear theory to 1e-6 relative, as the element positions (run.rs).
    for (b, a) in g("bond_axial_force").iter().enumerate() {
        assert!((a - 1.0).abs() < 1e-6, "bond {b}: axial force {a} N");
    }
    let force = g("bond_force");
    for b in 0..4 {
        assert!(
            (force[3 * b] - 1.0).abs() < 1e-6 && force[3 * b + 1].abs() < 1e-9,
            "{force:?}"
        );
    }
    for (b, s) in g("bond_stretch").iter().enumerate() {
        let expected = 1.0 / (e * area);
        assert!(
            (s - expected).abs() < 1e-6 * expected,
            "bond {b}: stretch {s} vs {expected}"
        );
    }
    // The sections as built: the rest lengths the file's /bonds has, bit for bit.
    assert_eq!(g("bond_rest_length"), h.f64s("bonds/rest_length").unwrap());
    assert!(g("bond_radius").iter().all(|x| *x == r));
    assert!(g("bond_young").iter().all(|x| *x == e));
    assert!(g("bond_poisson").iter().all(|x| *x == 0.3));
    assert_eq!(
        h.shape(&format!("frames/{last}/bond_force")).unwrap(),
        vec![4, 3]
    );
    let units = h
        .dataset_attrs(&format!("frames/{last}/bond_axial_force"))
        .unwrap();
    assert_eq!(units["units"].as_str(), Some("N"));
    // ParaView's beam grid: one line cell per bond, the bond fields on the cells.
    let x = std::fs::read_to_string(dir.path().join("bar.xdmf")).unwrap();
    assert!(x.contains(r#"<Grid Name="bonds" GridType="Collection" CollectionType="Temporal">"#));
    assert!(x.contains(r#"TopologyType="Polyline" NumberOfElements="4" NodesPerElement="2""#));
    assert!(x.contains(r#"<Attribute Name="bond_force" AttributeType="Vector" Center="Cell">"#));
    // H5MD: the beams' observables, time-major.
    let o = run(dem().args(["export", "--format", "h5md", "-q"]).arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let t = H5Reader::open(&dir.path().join("bar.h5md")).unwrap();
    let frames = h.groups("frames").unwrap().len();
    assert_eq!(
        t.shape("observables/bonds/bond_force/value").unwrap(),
        vec![frames, 4, 3]
    );
    let v = t.f64s("observables/bonds/bond_axial_force/value").unwrap();
    assert_eq!(v[(frames - 1) * 4..], g("bond_axial_force")[..]);
}
