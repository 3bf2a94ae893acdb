//! `dem study` on a small elastic sphere: every variant one run, its errors against
//! the imposed pressure and the material, the Pareto front, and the figures redrawn
//! from the table.

mod common;
use common::{dem, run, scene, stderr, stdout};

/// The base scene: a 2 000-element, 100 mm silica sphere loaded to 1 GPa and held.
fn base_scene() -> String {
    let rest = r#"
[loading]
pressure = [[0.0, 0.0], [1.0e-4, 1.0e9], [1.5e-4, 1.0e9]]

[solver]
duration = 1.5e-4
damping = "local_non_viscous"

[virial]
volume = "shape_corrected"

[output]
file = "s.h5"
frames = 1
series_every = 10
fields = ["position"]
"#;
    format!(
        "{}{}{rest}",
        scene::packed_sphere(0.1, 2000, 3),
        scene::SILICA
    )
}

const SPEC: &str = r#"
scene = "sphere.toml"
measure = "elastic"

[[axis]]
name = "safety"
set = { "solver.safety" = [0.25, 1.0] }

[[axis]]
name = "viscous"
set = { "solver.damping" = ["viscous"], "solver.damping_rate" = [1e5] }
"#;

/// Columns of the study's CSV table by name.
fn column(csv: &str, name: &str) -> Vec<String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.splitn(header.len(), ',').nth(k).unwrap().to_string())
        .collect()
}

#[test]
fn a_study_runs_every_variant_and_marks_the_front() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("sphere.toml"), base_scene()).unwrap();
    std::fs::write(d.join("spec.toml"), SPEC).unwrap();
    let o = run(dem().current_dir(d).args(["study", "spec.toml"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("4 runs in"), "{}", stdout(&o));
    let csv = std::fs::read_to_string(d.join("spec_study.csv")).unwrap();
    assert_eq!(
        column(&csv, "axis"),
        ["base", "safety", "safety", "viscous"]
    );
    assert!(
        column(&csv, "failure").iter().all(String::is_empty),
        "{csv}"
    );
    let num = |name: &str| -> Vec<f64> {
        column(&csv, name)
            .iter()
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let (pressure, bulk) = (num("pressure_error"), num("bulk_modulus_error"));
    let (steps, dt) = (num("steps"), num("dt_s"));
    // The specimen pressure is the imposed one to the shape correction's seed
    // scatter (0.01-0.7 % in docs/accuracy.md; 2 % covers an unseen seed).
    assert!(pressure.iter().all(|e| *e < 0.02), "{pressure:?}");
    // The time step does not set a quasi-static answer: safety 0.25 and 1.0 give
    // the base's bulk modulus to 0.5 point (0.07 measured on 10 000 elements).
    for e in &bulk[1..3] {
        assert!((e - bulk[0]).abs() < 5e-3, "{bulk:?}");
    }
    // Steps scale as 1 / safety (each a ceiling of the duration over dt).
    assert!(
        (steps[1] / steps[2] - 4.0).abs() < 4.0 / steps[2],
        "{steps:?}"
    );
    // Viscous damping can only lower the limit.
    assert!(dt[3] <= dt[0], "{dt:?}");
    // No row on a front is beaten by a faster, more accurate one.
    let seconds = num("seconds");
    for (k, err) in [(0, &pressure), (1, &bulk)] {
        let front = num(&format!(
            "front_{}",
            ["pressure_error", "bulk_modulus_error"][k]
        ));
        assert!(front.contains(&1.0));
        for r in (0..4).filter(|&r| front[r] == 1.0) {
            assert!(
                !(0..4).any(|o| seconds[o] <= seconds[r]
                    && err[o] <= err[r]
                    && (seconds[o] < seconds[r] || err[o] < err[r])),
                "row {r} on the front of error {k} is dominated"
            );
        }
    }
    // `--resume` reads the ended runs back from their checkpoints: the same
    // errors, bit for bit.
    let o = run(dem()
        .current_dir(d)
        .args(["study", "spec.toml", "--resume", "-q"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let again = std::fs::read_to_string(d.join("spec_study.csv")).unwrap();
    for name in ["pressure_error", "bulk_modulus_error", "dt_s", "steps"] {
        assert_eq!(column(&again, name), column(&csv, name), "{name}");
    }
    // The figures are redrawn from the table alone.
    let o = run(dem()
        .current_dir(d)
        .args(["plot", "spec_study.csv", "-o", "."]));
    assert!(o.status.success(), "{}", stderr(&o));
    for name in ["pressure_error", "bulk_modulus_error"] {
        for ext in ["png", "svg"] {
            assert!(d.join(format!("spec_study_{name}.{ext}")).exists());
        }
    }
}
