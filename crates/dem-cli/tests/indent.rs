//! `dem indent` end to end: a sphere pressed into a held block and withdrawn,
//! the curve's depth measured from the first contact that `dem check` reports,
//! Oliver and Pharr's numbers, the figures, and the refusals.

use std::path::Path;

use dem_io::h5::H5Reader;

mod common;
use common::{dem, run, stderr, stdout};

const SCENE: &str = r#"
[domain.packing]
shape = "box"
lengths = [0.02, 0.02, 0.01]
n = 1500
seed = 3

[material]
young_macro = 72e9
poisson_macro = 0.17
density = 3235.294

[[loading.conditions]]
elements = { half_space = { point = [0.0, 0.0, -0.0042], normal = [0.0, 0.0, -1.0] } }
fixed = true

[[loading.indenter]]
shape = "sphere"
radius = 5e-3
tip = [0.0, 0.0, 0.0052]
depth = [[0.0, 0.0], [1.5e-4, 5e-4], [1.8e-4, 5e-4], [3.3e-4, 2.5e-4]]

[solver]
duration = 3.3e-4
damping = "local_non_viscous"
damping_coefficient = 0.7

[virial]
volume = "constant"

[output]
file = "block.h5"
frames = 11
series_every = 10
fields = ["position", "pressure"]
"#;

fn json(o: &std::process::Output) -> serde_json::Value {
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("{e}: {}", stdout(o)))
}

#[test]
fn indent_measures_depth_from_first_contact_and_draws_the_curve_and_the_section() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("block.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let o = run(dem().arg("check").arg("--json").arg(&scene));
    assert!(o.status.success(), "{}", stderr(&o));
    let first = json(&o)["indenter"]["first_contact_depth"]
        .as_f64()
        .unwrap();
    let out = dir.path().join("block.h5");
    let o = run(dem().arg("run").arg(&scene).arg("-o").arg(&out).arg("-q"));
    assert!(o.status.success(), "{}", stderr(&o));

    let o = run(dem()
        .arg("indent")
        .arg(&out)
        .arg("--json")
        .args(["--field", "pressure"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json(&o);
    // The run file records the first contact `dem check` found on the same sample.
    assert_eq!(j["first_contact_depth"].as_f64(), Some(first));
    // The force rises from zero where the depth from first contact does: at the
    // first row with a force, the depth is within one row's move of the tip.
    let r = H5Reader::open(&out).unwrap();
    let depth = r.f64s("series/indenter_depth").unwrap();
    let force = r.f64s("series/indenter_force").unwrap();
    let k = force.iter().position(|&f| f > 0.0).unwrap();
    let row_move = depth[k] - depth[k - 1];
    let h = depth[k] - first;
    assert!(
        h > 0.0 && h <= row_move * (1.0 + 1e-9),
        "h {h}, one row {row_move}"
    );
    // Oliver and Pharr's numbers are the quantities they are made of.
    let op = &j["oliver_pharr"];
    let n = |k: &str| op[k].as_f64().unwrap();
    assert!((n("hardness") - n("max_load") / n("contact_area")).abs() <= 1e-12 * n("hardness"));
    let p_max = force.iter().copied().fold(0.0, f64::max);
    assert_eq!(n("max_load"), p_max);
    let er = n("reduced_modulus");
    let e_star =
        j["contact_modulus"].as_f64().unwrap() / j["contact_stiffness_factor"].as_f64().unwrap();
    // A coarse block (a few contacts) held 10 mm under the tip: the modulus read
    // off its unloading is the specimen's within a factor the discreteness and the
    // base allow, not a different material's.
    assert!(
        er > 0.5 * e_star && er < 2.0 * e_star,
        "E_r {er}, E* {e_star}"
    );
    assert_eq!(j["map"]["field"], "pressure");
    assert!(j["map"]["elements"].as_u64().unwrap() > 50);
    for f in ["block_load_depth", "block_section"] {
        let png = std::fs::read(dir.path().join(format!("{f}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{f}");
        let svg = std::fs::read_to_string(dir.path().join(format!("{f}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{f}");
    }
    // The section's discs are coloured: the map is not a blank frame.
    let svg = std::fs::read_to_string(dir.path().join("block_section.svg")).unwrap();
    assert!(svg.matches("<circle").count() > 50);

    // The text names the numbers.
    let o = run(dem()
        .arg("indent")
        .arg(&out)
        .arg("-o")
        .arg(dir.path().join("figs")));
    assert!(o.status.success(), "{}", stderr(&o));
    for w in ["hardness", "reduced modulus", "first contact at depth"] {
        assert!(stdout(&o).contains(w), "{w}: {}", stdout(&o));
    }

    // Beside Hertz on the layer the held base makes: the layer's force is the
    // library's solution for the file's sphere, modulus and Poisson's ratio at
    // the row's depth, and the layer stiffens the contact more as the contact
    // widens beside its thickness (a physical fact of the solution, 1 < D and
    // D rising with a/t).
    let o = run(dem()
        .arg("indent")
        .arg(&out)
        .args(["--json", "--layer-base", "-0.0042", "-o"])
        .arg(dir.path().join("figs")));
    assert!(o.status.success(), "{}", stderr(&o));
    let layer = &json(&o)["layer"];
    let t = layer["thickness"].as_f64().unwrap();
    let surface = 0.0052 - first;
    assert!((t - (surface + 0.0042)).abs() < 1e-15, "thickness {t}");
    let solved = dem_sim::indentation::layer::BondedLayer::new(t, 0.17, e_star).unwrap();
    let sphere = dem_sim::indentation::layer::Punch::Sphere { radius: 5e-3 };
    let mut last = 1.0;
    for row in layer["rows"].as_array().unwrap() {
        let n = |k: &str| row[k].as_f64().unwrap();
        let expected = solved.at_depth(sphere, n("depth")).unwrap();
        // (JSON's decimal round trip moves the last bit.)
        assert!(
            (n("layer_force") / expected.force - 1.0).abs() < 1e-12,
            "{} against {}",
            n("layer_force"),
            expected.force
        );
        let factor = n("layer_force") / n("half_space_force");
        assert!(factor > last, "{factor} after {last}");
        last = factor;
    }
    let o = run(dem().arg("indent").arg(&out).args(["--layer-base", "0.01"]));
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--layer-base") && stderr(&o).contains("below the surface"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn indent_refuses_runs_without_an_indenter_and_bad_fractions() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(dem().arg("indent").arg(dir.path().join("none.h5")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let domain = dir.path().join("d.h5");
    let o = run(dem().args(["pack", "-n", "300", "-o"]).arg(&domain));
    assert!(o.status.success());
    let o = run(dem().arg("indent").arg(&domain));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("is not a dem run file"),
        "{}",
        stderr(&o)
    );
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes");
    let bar = dir.path().join("bar.h5");
    let o = run(dem()
        .arg("run")
        .arg(scenes.join("tension_bar.toml"))
        .arg("-o")
        .arg(&bar)
        .arg("-q"));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dem().arg("indent").arg(&bar));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("the run has no indenter"),
        "{}",
        stderr(&o)
    );
    let o = run(dem().arg("indent").arg(&bar).args(["--fraction", "1.5"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--fraction 1.5"), "{}", stderr(&o));
}

/// The block under a force drive: 50 kN in 120 us, held, and down to 20 kN,
/// with Coulomb's friction 0.2 at the contacts.
fn force_scene() -> String {
    SCENE
        .replace(
            "depth = [[0.0, 0.0], [1.5e-4, 5e-4], [1.8e-4, 5e-4], [3.3e-4, 2.5e-4]]",
            "force = [[0.0, 0.0], [1.2e-4, 5e4], [1.4e-4, 5e4], [2e-4, 2e4]]\nfriction = 0.2",
        )
        .replace("duration = 3.3e-4", "duration = 2e-4")
        .replace("frames = 11", "frames = 5")
}

#[test]
fn a_force_driven_rough_indentation_follows_its_schedule_and_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("force.toml");
    std::fs::write(&scene, force_scene()).unwrap();
    let o = run(dem().arg("check").arg("--json").arg(&scene));
    assert!(o.status.success(), "{}", stderr(&o));
    let c = json(&o);
    assert_eq!(c["indenter"]["drive"], "force");
    assert_eq!(c["indenter"]["peak"].as_f64(), Some(5e4));
    assert_eq!(c["indenter"]["friction"].as_f64(), Some(0.2));
    let whole = dir.path().join("whole.h5");
    let o = run(dem().arg("run").arg(&scene).arg("-o").arg(&whole).arg("-q"));
    assert!(o.status.success(), "{}", stderr(&o));
    let parts = dir.path().join("parts.h5");
    let o = run(dem().arg("run").arg(&scene).arg("-o").arg(&parts).args([
        "-q",
        "--stop-after",
        "1234",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dem()
        .arg("run")
        .arg(&scene)
        .arg("-o")
        .arg(&parts)
        .args(["-q", "--resume"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (
        H5Reader::open(&whole).unwrap(),
        H5Reader::open(&parts).unwrap(),
    );
    for col in [
        "time",
        "indenter_depth",
        "indenter_force",
        "load_work",
        "friction_dissipated",
        "energy_balance",
    ] {
        let (x, y) = (
            a.f64s(&format!("series/{col}")).unwrap(),
            b.f64s(&format!("series/{col}")).unwrap(),
        );
        assert!(
            x.len() == y.len() && x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits()),
            "{col} differs after the resume"
        );
    }
    // The force is the schedule's at every row: the indenter stands where the
    // contacts push back with it (solved to 1e-14 of the depth).
    let (t, f) = (
        a.f64s("series/time").unwrap(),
        a.f64s("series/indenter_force").unwrap(),
    );
    let schedule = [[0.0, 0.0], [1.2e-4, 5e4], [1.4e-4, 5e4], [2e-4, 2e4]];
    for (t, f) in t.iter().zip(&f) {
        let target = dem_integrate::piecewise_linear(&schedule, *t);
        assert!(
            (f - target).abs() <= 1e-9 * 5e4,
            "t {t:e}: {f} N for {target} N"
        );
    }
    // Its run file names the drive and `dem indent` reads it as any other.
    let attrs = a.attrs("indenter").unwrap();
    assert_eq!(attrs.get("drive").and_then(|v| v.as_str()), Some("force"));
    assert_eq!(attrs.get("friction").and_then(|v| v.as_f64()), Some(0.2));
    // The slip dissipated energy, and the balance closed with it (the
    // frictionless run of this scene closes to 5.1e-3 of the energy put in).
    let (slip, balance) = (
        a.f64s("series/friction_dissipated").unwrap(),
        a.f64s("series/energy_balance").unwrap(),
    );
    assert!(slip.last().unwrap() > &0.0 && slip.windows(2).all(|w| w[1] >= w[0]));
    assert!(balance.iter().all(|b| b.abs() < 1e-2), "{balance:?}");
    let o = run(dem().arg("indent").arg(&whole).arg("--json"));
    assert!(o.status.success(), "{}", stderr(&o));
    let j = json(&o);
    assert_eq!(j["friction"].as_f64(), Some(0.2));
    let p_max = j["oliver_pharr"]["max_load"].as_f64().unwrap();
    assert!((p_max - 5e4).abs() <= 1e-9 * 5e4, "{p_max}");
}
