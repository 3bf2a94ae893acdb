//! `dem run` and `dem check` end to end: beam solutions reached, balance of the
//! loads, a killed run's file, resumed runs bitwise equal to uninterrupted ones,
//! forced and unstable time steps, the XDMF sidecar, and bad scenes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use dem_io::h5::H5Reader;

mod common;
use common::{assert_refused, dem, documented_errors, run, stderr, stdout};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes")
}

use common::scene::write as scene;

/// A small packed silica sphere under a pressure ramp: the pipeline at full.
fn sphere_scene(n: usize, steps: u64, extra_output: &str) -> String {
    format!(
        r#"{}{}
[loading]
pressure = [[0.0, 0.0], [4.0e-6, 5.0e8]]

[solver]
steps = {steps}
damping = "local_non_viscous"

[output]
{extra_output}
"#,
        common::scene::packed_sphere(0.01, n, 4),
        common::scene::BEAMS
    )
}

fn frames(r: &H5Reader) -> Vec<String> {
    r.groups("frames").unwrap()
}

fn vec3s(r: &H5Reader, path: &str) -> Vec<[f64; 3]> {
    r.f64s(path)
        .unwrap()
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect()
}

#[test]
fn the_cantilever_and_the_tension_bar_come_to_rest_at_the_beam_solutions() {
    let dir = tempfile::tempdir().unwrap();
    let (e, r, l): (f64, f64, f64) = (70e9, 0.6 * 0.5e-3, 1e-3);
    let area = std::f64::consts::PI * r * r;
    let inertia = std::f64::consts::PI * r.powi(4) / 4.0;

    let out = dir.path().join("cantilever.h5");
    let o = run(dem()
        .arg("run")
        .arg(scenes().join("cantilever.toml"))
        .arg("-o")
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let h = H5Reader::open(&out).unwrap();
    let last = frames(&h).pop().unwrap();
    assert_eq!(last, "0000020000");
    let p = vec3s(&h, &format!("frames/{last}/position"));
    let q = h.f64s(&format!("frames/{last}/orientation")).unwrap();
    let f = 1e-3;
    // Small deflection (7e-10 m on 1 mm): linear theory to 1e-6 relative. The
    // rotation about z is 2 q_z for a small angle (second order: 1e-12).
    let deflection = f * l.powi(3) / (3.0 * e * inertia);
    let rotation = f * l * l / (2.0 * e * inertia);
    assert!(
        (p[1][1] - deflection).abs() < 1e-6 * deflection,
        "{} vs {deflection}",
        p[1][1]
    );
    assert!((2.0 * q[4 + 3] - rotation).abs() < 1e-6 * rotation);
    // The clamped element has not moved.
    assert_eq!(p[0], [0.0, 0.0, 0.0]);

    let out = dir.path().join("bar.h5");
    let o = run(dem()
        .arg("run")
        .arg(scenes().join("tension_bar.toml"))
        .arg("-o")
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let h = H5Reader::open(&out).unwrap();
    let last = frames(&h).pop().unwrap();
    let p = vec3s(&h, &format!("frames/{last}/position"));
    let elongation = 4.0 * 1.0 * l / (e * area);
    let got = p[4][0] - 4.0 * l;
    assert!(
        (got - elongation).abs() < 1e-6 * elongation,
        "{got} vs {elongation}"
    );
}

#[test]
fn a_pressurised_sphere_balances_its_loads_and_compresses_linearly() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        "sphere.toml",
        &sphere_scene(
            1,
            1,
            "frames = 4\nfields = [\"position\", \"force\"]\nseries_every = 5",
        )
        .replace("n = 1\n", "n = 1500\n")
        // A ramp over 40 us, 16 transit times of a wave across the 10 mm sphere.
        .replace("[4.0e-6, 5.0e8]", "[4.0e-5, 5.0e8]")
        .replace("steps = 1\n", "duration = 4.0e-5\n"),
    );
    let out = dir.path().join("sphere.h5");
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let h = H5Reader::open(&out).unwrap();
    // Net force of beams plus pressure in every frame: zero to round-off against the
    // pressure force on the surface, p times the area (pi d^2 at most).
    for g in frames(&h) {
        let f = vec3s(&h, &format!("frames/{g}/force"));
        let total: [f64; 3] = f
            .iter()
            .fold([0.0; 3], |a, v| [a[0] + v[0], a[1] + v[1], a[2] + v[2]]);
        let scale = 5e8 * std::f64::consts::PI * 0.01 * 0.01;
        let norm = (total[0].powi(2) + total[1].powi(2) + total[2].powi(2)).sqrt();
        assert!(norm < 1e-12 * scale, "frame {g}: net force {norm} N");
    }
    // Quasi-static ramp: the volume change is linear in the pressure. Secant bulk
    // moduli -p / (dV/V0) along the ramp's second half agree within 4 % (the
    // residual ringing of the ramp's start, measured 2 %), and lie within 15 % of
    // the continuum's K = E/(3(1 - 2 nu)) = 36.4 GPa for silica (Table I's
    // calibration is for 10 000 elements, where the run gives 35.7 GPa; 1 500
    // elements carry more surface and give 40 GPa).
    let p = h.f64s("series/pressure").unwrap();
    let dv = h.f64s("series/volume_change").unwrap();
    let t = h.f64s("series/time").unwrap();
    let k: Vec<f64> = (0..p.len())
        .filter(|&i| t[i] > 2e-5)
        .map(|i| -p[i] / dv[i])
        .collect();
    assert!(k.len() > 10);
    let (lo, hi) = k
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(hi / lo < 1.04, "secant bulk moduli {lo:e} .. {hi:e}");
    let k_continuum = 72e9 / (3.0 * (1.0 - 2.0 * 0.17));
    assert!(
        (lo / k_continuum - 1.0).abs() < 0.15,
        "K {lo:e} vs {k_continuum:e}"
    );
}

/// Every frame and series row of two run files, bitwise equal.
fn assert_same_run(a: &Path, b: &Path) {
    let (ha, hb) = (H5Reader::open(a).unwrap(), H5Reader::open(b).unwrap());
    let (fa, fb) = (frames(&ha), frames(&hb));
    assert_eq!(fa, fb);
    for g in &fa {
        for field in ["position", "velocity", "orientation", "angular_velocity"] {
            let path = format!("frames/{g}/{field}");
            let (x, y) = (ha.f64s(&path).unwrap(), hb.f64s(&path).unwrap());
            assert!(
                x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits()) && x.len() == y.len(),
                "{path} differs"
            );
        }
    }
    assert_eq!(
        ha.u64s("series/step").unwrap(),
        hb.u64s("series/step").unwrap()
    );
    for col in [
        "time",
        "kinetic_energy",
        "pressure",
        "volume",
        "volume_change",
    ] {
        let path = format!("series/{col}");
        let (x, y) = (ha.f64s(&path).unwrap(), hb.f64s(&path).unwrap());
        assert!(
            x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits()) && x.len() == y.len(),
            "{path}"
        );
    }
}

#[test]
fn a_run_stopped_and_resumed_gives_the_bits_of_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let fields = "frame_every = 20\nseries_every = 7\ncheckpoint_every = 30\nfields = [\"position\", \"velocity\", \"orientation\", \"angular_velocity\"]";
    let s = scene(dir.path(), "s.toml", &sphere_scene(400, 200, fields));
    let whole = dir.path().join("whole.h5");
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&whole));
    assert!(o.status.success(), "{}", stderr(&o));

    // Stopped at step 75: the checkpoint is there; frames and rows past the last
    // periodic checkpoint (60) are dropped on resume and written again.
    let parts = dir.path().join("parts.h5");
    let o = run(dem()
        .arg("run")
        .arg(&s)
        .arg("-o")
        .arg(&parts)
        .args(["--stop-after", "75"]));
    assert!(o.status.success(), "{}", stderr(&o));
    // The hint is the command to type, output file included.
    assert!(
        stdout(&o).contains(&format!(
            "at step 75: continue with `dem run {} -o {} --resume`",
            s.display(),
            parts.display()
        )),
        "{}",
        stdout(&o)
    );
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&parts).args([
        "--resume",
        "--stop-after",
        "50",
        "--json",
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    // The summary for scripts: where it stopped, as numbers.
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (&j["first_step"], &j["last_step"], &j["total_steps"]),
        (&75.into(), &125.into(), &200.into())
    );
    assert_eq!(j["interrupted"], true);
    assert_eq!(j["file"], parts.display().to_string());
    assert_eq!(j["elements"], 400);
    assert!(j["pressure"].as_f64().unwrap() > 0.0 && j["volume_change"].as_f64().unwrap() < 0.0);
    assert!(j["densification"].is_null());
    let o = run(dem()
        .arg("run")
        .arg(&s)
        .arg("-o")
        .arg(&parts)
        .arg("--resume"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_run(&whole, &parts);

    // Stopped before its first step, then resumed: the initial outputs are not
    // written twice.
    let zero = dir.path().join("zero.h5");
    let o = run(dem()
        .arg("run")
        .arg(&s)
        .arg("-o")
        .arg(&zero)
        .args(["--stop-after", "0"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dem()
        .arg("run")
        .arg(&s)
        .arg("-o")
        .arg(&zero)
        .arg("--resume"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_run(&whole, &zero);

    // A run on 1 thread gives the same bits too.
    let one = dir.path().join("one.h5");
    let o = run(dem()
        .args(["--threads", "1", "run"])
        .arg(&s)
        .arg("-o")
        .arg(&one));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_run(&whole, &one);

    // Resuming needs the same scene.
    let other = scene(dir.path(), "other.toml", &sphere_scene(400, 201, fields));
    let o = run(dem()
        .arg("run")
        .arg(&other)
        .arg("-o")
        .arg(&parts)
        .arg("--resume"));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("not the one this file was run with"),
        "{}",
        stderr(&o)
    );
}

/// Starts `dem run` in the background.
fn spawn_run(scene: &Path, out: &Path) -> std::process::Child {
    dem()
        .arg("run")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

/// Waits until the run file has grown past `bytes` (frames are being written).
fn wait_for_growth(out: &Path, bytes: u64) {
    let t0 = Instant::now();
    while std::fs::metadata(out).map_or(0, |m| m.len()) < bytes {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run wrote nothing"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_run_killed_at_any_moment_leaves_a_readable_file_that_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let fields = "frame_every = 10\nseries_every = 3\nfields = [\"position\", \"velocity\", \"orientation\", \"angular_velocity\"]";
    let s = scene(dir.path(), "s.toml", &sphere_scene(1500, 3000, fields));
    let out = dir.path().join("killed.h5");
    for (attempt, delay_ms) in [0u64, 37, 113].into_iter().enumerate() {
        if attempt > 0 {
            std::fs::remove_file(&out).unwrap();
        }
        let mut child = spawn_run(&s, &out);
        wait_for_growth(&out, 2_000_000);
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        // Opens, every frame complete, series columns of one length.
        let h = H5Reader::open(&out).unwrap();
        let fr = frames(&h);
        assert!(!fr.is_empty());
        for g in &fr {
            assert_eq!(
                h.shape(&format!("frames/{g}/position")).unwrap(),
                vec![1500, 3]
            );
            assert!(
                h.f64s(&format!("frames/{g}/velocity"))
                    .unwrap()
                    .iter()
                    .all(|v| v.is_finite())
            );
        }
        let steps = h.u64s("series/step").unwrap();
        assert!(steps.windows(2).all(|w| w[0] < w[1]));
        for col in [
            "time",
            "kinetic_energy",
            "pressure",
            "volume",
            "volume_change",
        ] {
            assert_eq!(
                h.f64s(&format!("series/{col}")).unwrap().len(),
                steps.len(),
                "{col}"
            );
        }
    }
    // The last killed run resumes to the end, and equals an uninterrupted one.
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&out).arg("--resume"));
    assert!(o.status.success(), "{}", stderr(&o));
    let whole = dir.path().join("whole.h5");
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&whole));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_run(&whole, &out);
}

#[test]
fn ctrl_c_stops_cleanly_with_a_resumable_file() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        "s.toml",
        &sphere_scene(1500, 3000, "frame_every = 10"),
    );
    let out = dir.path().join("int.h5");
    let mut child = spawn_run(&s, &out);
    wait_for_growth(&out, 1_000_000);
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&out).arg("--resume"));
    assert!(o.status.success(), "{}", stderr(&o));
    let h = H5Reader::open(&out).unwrap();
    assert_eq!(frames(&h).pop().unwrap(), "0000003000");
}

#[test]
fn a_time_step_above_the_estimate_is_refused_unless_forced_and_then_said() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenes().join("cantilever.toml")).unwrap();
    // The cantilever's stable estimate is 3.3e-7 s.
    let refused = scene(
        dir.path(),
        "refused.toml",
        &base
            .replace("safety = 0.5", "dt = 4e-7")
            .replace("steps = 20000", "steps = 200"),
    );
    let out = dir.path().join("x.h5");
    let o = run(dem().arg("run").arg(&refused).arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("refused.toml:"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("exceeds the stable limit"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());

    let forced = scene(
        dir.path(),
        "forced.toml",
        &base
            .replace("safety = 0.5", "dt = 4e-7\nforce_dt = true")
            .replace("steps = 20000", "steps = 200"),
    );
    let o = run(dem().arg("run").arg(&forced).arg("-o").arg(&out));
    assert!(
        stderr(&o).contains("warning: dt 4.0000e-7 s is above the stable estimate"),
        "{}",
        stderr(&o)
    );
    let h = H5Reader::open(&out).unwrap();
    assert_eq!(h.attrs("").unwrap()["forced_time_step"].as_u64(), Some(1));

    // Far above it: the run blows up and stops with where and what, exit 3, and
    // its file holds only finite frames.
    let unstable = scene(
        dir.path(),
        "unstable.toml",
        &base
            .replace("safety = 0.5", "dt = 3e-6\nforce_dt = true")
            .replace("damping = \"viscous\"\ndamping_rate = 3e6\n", "")
            .replace("steps = 20000", "steps = 5000")
            .replace("frames = 10", "frame_every = 1"),
    );
    let o = run(dem().arg("run").arg(&unstable).arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let msg = stderr(&o);
    assert!(msg.contains("the run went unstable: step "), "{msg}");
    assert!(
        msg.contains("element ") && msg.contains("in one step, more than its radius"),
        "{msg}"
    );
    let h = H5Reader::open(&out).unwrap();
    for g in frames(&h) {
        assert!(
            h.f64s(&format!("frames/{g}/position"))
                .unwrap()
                .iter()
                .all(|v| v.is_finite())
        );
    }
}

#[test]
fn check_reports_the_pipeline_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        "s.toml",
        &sphere_scene(500, 100, "file = \"never.h5\""),
    );
    let o = run(dem().current_dir(dir.path()).arg("check").arg(&s));
    assert!(o.status.success(), "{}", stderr(&o));
    let t = stdout(&o);
    for expected in [
        "valid",
        "500 elements, ",
        "pressure     (0e0 s, 0e0 Pa) (4e-6 s, 5e8 Pa) on a surface of",
        "of the stable estimate",
        "100 steps",
        "run time",
    ] {
        assert!(t.contains(expected), "missing {expected:?} in\n{t}");
    }
    assert!(!dir.path().join("never.h5").exists());
}

#[test]
fn check_says_how_the_sample_would_be_cut_over_ranks() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        "s.toml",
        &sphere_scene(3000, 10, "file = \"never.h5\""),
    );
    let check = |extra: &[&str]| {
        run(dem()
            .current_dir(dir.path())
            .arg("check")
            .arg(&s)
            .args(extra))
    };
    let o = check(&["--ranks", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t = stdout(&o);
    assert!(t.contains("decomposition over 2 ranks"), "{t}");
    assert!(
        t.contains("bonds cut") && t.contains("halo per step"),
        "{t}"
    );
    let o = check(&["--ranks", "2", "--json"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let d = &j["decomposition"];
    let owned: Vec<u64> = d["owned"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(owned.iter().sum::<u64>(), 3000);
    assert_eq!(d["starts"][0], 0);
    // Two ranks see the same cut bonds; each holds the other's ends as ghosts.
    assert_eq!(d["cut_bonds"][0], d["cut_bonds"][1]);
    assert!(d["ghosts"][0].as_u64().unwrap() > 0);
    assert_eq!(d["neighbours"], serde_json::json!([1, 1]));
    // This scene runs over ranks, and so does one densifying by the force
    // correction.
    assert_eq!(d["runs_over_ranks"], true);
    assert!(t.contains("runs over ranks: mpirun -np 2 dem run"), "{t}");
    let v = scene(
        dir.path(),
        "v.toml",
        &format!(
            "{}\n[virial]\nvolume = \"shape_corrected\"\n[densification]\nlaw = \"{}\"\nreading = \"force_correction\"\nproperties = \"constant\"\n",
            sphere_scene(3000, 10, "file = \"never.h5\""),
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../data/materials/silica.toml")
                .display()
        ),
    );
    let o = run(dem()
        .current_dir(dir.path())
        .args(["check", "--ranks", "2"])
        .arg(&v));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("runs over ranks: mpirun -np 2 dem run"),
        "{}",
        stdout(&o)
    );
    // Without --ranks, nothing is cut.
    let o = check(&["--json"]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(j["decomposition"].is_null());
    // More ranks than the load pass has segments, or none: refused, saying why.
    let o = check(&["--ranks", "64"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--ranks 64: 64 ranks asked for") && stderr(&o).contains("at most"),
        "{}",
        stderr(&o)
    );
    let o = check(&["--ranks", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--ranks"), "{}", stderr(&o));
}

/// A `dem` built without MPI, started by a launcher as one of several ranks,
/// refuses to run (each copy would run the whole scene into the same file) and
/// says how to build the one that runs over ranks; as one rank, it runs.
#[cfg(not(feature = "mpi"))]
#[test]
fn a_dem_without_mpi_under_a_launcher_of_several_ranks_refuses_to_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), "s.toml", &sphere_scene(300, 4, ""));
    for var in ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"] {
        let out = dir.path().join(format!("{var}.h5"));
        let o = run(dem().env(var, "3").arg("run").arg(&s).arg("-o").arg(&out));
        assert_eq!(o.status.code(), Some(2), "{var}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("started as one of 3 MPI ranks")
                && stderr(&o).contains("--features mpi"),
            "{}",
            stderr(&o)
        );
        assert!(!out.exists(), "{var}: a file was written");
    }
    let out = dir.path().join("one.h5");
    let o = run(dem()
        .env("OMPI_COMM_WORLD_SIZE", "1")
        .arg("run")
        .arg(&s)
        .arg("-o")
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn the_xdmf_sidecar_points_at_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        "s.toml",
        &sphere_scene(
            300,
            60,
            "frame_every = 20\nfields = [\"position\", \"velocity\", \"orientation\"]",
        ),
    );
    let out = dir.path().join("x.h5");
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&out).arg("--xdmf"));
    assert!(o.status.success(), "{}", stderr(&o));
    let x = std::fs::read_to_string(dir.path().join("x.xdmf")).unwrap();
    assert_eq!(x.matches("<Grid Name=\"step ").count(), 4);
    assert!(x.contains("x.h5:/frames/0000000060/position"));
    assert!(x.contains("x.h5:/frames/0000000060/orientation"));
    assert!(x.contains("Dimensions=\"300 4\""));
    assert!(x.contains("x.h5:/elements/radius"));
    // Every path it names exists in the file.
    let h = H5Reader::open(&out).unwrap();
    for piece in x.split("x.h5:").skip(1) {
        let path = &piece[..piece.find('<').unwrap()];
        assert!(h.exists(path.trim_start_matches('/')), "{path}");
    }
}

/// Every file in tests/bad_scenes starts with `# error: <text>`; `dem check` and
/// `dem run` on it exit 2 with that text and write nothing.
#[test]
fn bad_scenes_give_their_documented_errors() {
    let out_dir = tempfile::tempdir().unwrap();
    let out = out_dir.path().join("never.h5");
    let mut count = 0;
    for (path, expected) in documented_errors("tests/bad_scenes") {
        for cmd in ["check", "run"] {
            let o = run(dem()
                .current_dir(path.parent().unwrap())
                .arg(cmd)
                .arg(path.file_name().unwrap())
                .arg("-o")
                .arg(&out));
            assert_refused(&o, &expected, &format!("{cmd} {}", path.display()));
        }
        assert!(!out.exists(), "{} left an output", path.display());
        count += 1;
    }
    assert!(count >= 15, "only {count} bad scenes");
}

#[test]
fn plot_draws_png_and_svg_of_every_series() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(dir.path(), "s.toml", &sphere_scene(300, 40, "frames = 2"));
    let out = dir.path().join("p.h5");
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dem().arg("plot").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    for fig in [
        "pressure_volume",
        "kinetic_energy",
        "pressure",
        "volume",
        "volume_change",
    ] {
        let png = std::fs::read(dir.path().join(format!("p_{fig}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{fig}");
        let svg = std::fs::read_to_string(dir.path().join(format!("p_{fig}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("<polyline"), "{fig}");
    }
    // A domain file is not a run: a clear refusal.
    let domain = dir.path().join("d.h5");
    let o = run(dem().args(["pack", "-n", "300", "-o"]).arg(&domain));
    assert!(o.status.success());
    let o = run(dem().arg("plot").arg(&domain));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("is not a dem run file"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn plot_draws_the_shipped_calibration_data() {
    // docs/calibration.md's figures come from the shipped files by `dem plot`.
    let dir = tempfile::tempdir().unwrap();
    let data = scenes().parent().unwrap().join("calibration");
    for (file, figures) in [
        (
            "default.toml",
            &["default_young_ratio", "default_poisson"][..],
        ),
        ("size_study.toml", &["size_study_young"][..]),
    ] {
        let o = run(dem()
            .arg("plot")
            .arg(data.join(file))
            .arg("-o")
            .arg(dir.path()));
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        for fig in figures {
            let png = std::fs::read(dir.path().join(format!("{fig}.png"))).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{fig}");
            let svg = std::fs::read_to_string(dir.path().join(format!("{fig}.svg"))).unwrap();
            // The points are drawn as circles, the fits as lines.
            assert!(svg.contains("<circle"), "{fig}");
        }
    }
    // A TOML of neither kind: a clear refusal.
    let other = scene(dir.path(), "other.toml", "[packing]\nn = 300\n");
    let o = run(dem().arg("plot").arg(&other).arg("-o").arg(dir.path()));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("this TOML has neither table"),
        "{}",
        stderr(&o)
    );
}

/// The 100 mm silica sphere of the virial scenes at `n` elements and `seed`.
fn virial_scene(n: usize, seed: u64, volume: &str) -> String {
    std::fs::read_to_string(scenes().join("virial_boundary_corrected.toml"))
        .unwrap()
        .replace("n = 10000", &format!("n = {n}"))
        .replace("seed = 1", &format!("seed = {seed}"))
        .replace(
            "volume = \"boundary_corrected\"",
            &format!("volume = \"{volume}\""),
        )
        .replace(
            "fields = [\"position\", \"pressure\"]",
            "fields = [\"position\", \"stress\", \"pressure\"]",
        )
}

#[test]
fn with_the_shipped_shape_correction_the_specimen_pressure_is_the_imposed_one() {
    let dir = tempfile::tempdir().unwrap();
    // Seed 4 is not among the study's seeds (1-3): a sample the calibration never saw.
    let s = scene(
        dir.path(),
        "v.toml",
        &virial_scene(2000, 4, "shape_corrected"),
    );
    let out = dir.path().join("v.h5");
    let o = run(dem().arg("check").arg(&s).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("volume shape_corrected (Eq. 17)"),
        "{}",
        stdout(&o)
    );
    assert!(
        stdout(&o).contains(
            "data/calibration/shape_correction.toml (interior scope) at boundary fraction"
        ),
        "{}",
        stdout(&o)
    );
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let h = H5Reader::open(&out).unwrap();
    let p = h.f64s("series/pressure").unwrap();
    let spec = h.f64s("series/specimen_pressure").unwrap();
    // Over the hold (the last third of the run): within 3 % of the imposed pressure.
    // The calibration's seed-to-seed spread at 2 000 elements is 0.5 %, the ringing of
    // the ramp about 2 % (docs/virial.md).
    let t = h.f64s("series/time").unwrap();
    let hold: Vec<usize> = (0..p.len()).filter(|&i| t[i] > 2.2e-4).collect();
    assert!(hold.len() > 5);
    for &i in &hold {
        assert!(
            (spec[i] / p[i] - 1.0).abs() < 0.03,
            "row {i}: {} vs {}",
            spec[i],
            p[i]
        );
    }
    // Frames: the pressure field is -tr(stress)/3 element by element, and its mean is
    // the series' specimen pressure at that step.
    let steps = h.u64s("series/step").unwrap();
    for g in frames(&h) {
        let st = h.f64s(&format!("frames/{g}/stress")).unwrap();
        let pr = h.f64s(&format!("frames/{g}/pressure")).unwrap();
        assert_eq!(
            h.shape(&format!("frames/{g}/stress")).unwrap(),
            [pr.len(), 3, 3]
        );
        for (k, m) in st.chunks_exact(9).enumerate() {
            // Row-major and symmetric: the diagonal is 0, 4, 8.
            assert!(
                m[1] == m[3] && m[2] == m[6] && m[5] == m[7],
                "element {k}: {m:?}"
            );
            let expected = -(m[0] + m[4] + m[8]) / 3.0;
            assert!((pr[k] - expected).abs() <= 1e-12 * expected.abs().max(1.0));
        }
        let step: u64 = g.parse().unwrap();
        if let Some(row) = steps.iter().position(|&s| s == step) {
            let mean = pr.iter().sum::<f64>() / pr.len() as f64;
            assert!((mean - spec[row]).abs() <= 1e-9 * spec[row].abs().max(1.0));
        }
    }
}

/// The `c` that `dem calibrate-shape` printed.
fn printed_c(o: &Output) -> f64 {
    let text = stdout(o);
    text.strip_prefix("c = ")
        .and_then(|t| t.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no c in {text:?}"))
}

#[test]
fn calibrate_shape_gives_the_ratio_of_specimen_to_imposed_pressure() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        "v.toml",
        &virial_scene(1500, 2, "boundary_corrected"),
    );
    let out = dir.path().join("v.h5");
    let o = run(dem().arg("run").arg(&s).arg("-o").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dem().arg("calibrate-shape").arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let c = printed_c(&o);
    // The same ratio from the series directly (least squares over p >= p_max / 2).
    let h = H5Reader::open(&out).unwrap();
    let p = h.f64s("series/pressure").unwrap();
    let spec = h.f64s("series/specimen_pressure").unwrap();
    let pm = p.iter().copied().fold(0.0, f64::max);
    let (num, den) = p
        .iter()
        .zip(&spec)
        .filter(|(p, _)| **p >= 0.5 * pm)
        .fold((0.0, 0.0), |(a, b), (p, s)| (a + p * s, b + p * p));
    assert!((c - num / den).abs() < 1e-5, "{c} vs {}", num / den);
    // Rerun with that c under Eq. 17: the specimen pressure now fits the imposed one.
    let s2 = scene(
        dir.path(),
        "v2.toml",
        &virial_scene(1500, 2, "shape_corrected").replace(
            "volume = \"shape_corrected\"",
            &format!("volume = \"shape_corrected\"\nshape_correction = {c}"),
        ),
    );
    let out2 = dir.path().join("v2.h5");
    let o = run(dem().arg("run").arg(&s2).arg("-o").arg(&out2));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(dem().arg("calibrate-shape").arg(&out2));
    let c2 = printed_c(&o);
    // Same dynamics, volumes scaled by c: the fitted c is the one given, to print
    // precision (5 decimals).
    assert!((c2 - c).abs() < 2e-5, "{c2} vs {c}");
    // A run without the virial stage cannot be calibrated.
    let plain = dir.path().join("plain.h5");
    let s3 = scene(dir.path(), "p.toml", &sphere_scene(300, 20, ""));
    let o = run(dem().arg("run").arg(&s3).arg("-o").arg(&plain));
    assert!(o.status.success());
    let o = run(dem().arg("calibrate-shape").arg(&plain));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no virial stage"), "{}", stderr(&o));
}

#[test]
fn a_scene_with_macroscopic_targets_runs_on_the_calibrated_parameters() {
    // young_macro and poisson_macro through the shipped calibration: `dem check`
    // shows the resolved E_mu and r_tilde and where they came from, and the run
    // uses them (its stored scene is the text; its beams, the resolved values).
    let dir = tempfile::tempdir().unwrap();
    let s = scene(
        dir.path(),
        "m.toml",
        r#"
[domain.packing]
diameter = 0.01
n = 800
seed = 2
force_tolerance = 1e-3
coordination_scope = "interior"
[material]
young_macro = 72e9
poisson_macro = 0.17
density = 3235.294
[loading]
pressure = [[0.0, 0.0], [1.0e-6, 1.0e8]]
[solver]
steps = 30
"#,
    );
    let o = run(dem()
        .arg("check")
        .arg(&s)
        .arg("-o")
        .arg(dir.path().join("m.h5")));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let line = text.lines().find(|l| l.contains("beams")).unwrap();
    assert!(
        line.contains("through data/calibration/default.toml (Eq. 7)"),
        "{line}"
    );
    // The shipped relations resolve the targets (r_tilde 0.639, E_mu 107.6 GPa in
    // docs/calibration.md); the run's beams are those.
    let (r_tilde, young) = dem_cli::calibration::default_moduli_calibration()
        .calibration
        .resolve(72e9, 0.17)
        .unwrap();
    let want = format!("E_mu {young:.4e} Pa, r_tilde {r_tilde:.4}");
    assert!(line.contains(&want), "{line} lacks {want}");
    // The same plan as JSON, for scripts: the resolved values to the bit.
    let o = run(dem()
        .arg("check")
        .arg("--json")
        .arg(&s)
        .arg("-o")
        .arg(dir.path().join("m.h5")));
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["material"]["young"].as_f64(), Some(young));
    assert_eq!(j["material"]["r_tilde"].as_f64(), Some(r_tilde));
    assert!(
        j["material"]["source"]
            .as_str()
            .unwrap()
            .contains("data/calibration/default.toml"),
        "{j}"
    );
    assert_eq!(j["sample"]["elements"], 800);
    assert!(j["steps"].as_u64() == Some(30) && j["dt"].as_f64().unwrap() > 0.0);
    let o = run(dem()
        .arg("run")
        .arg(&s)
        .arg("-o")
        .arg(dir.path().join("m.h5")));
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn the_tension_scene_stops_at_equilibrium_with_the_static_moduli() {
    // data/scenes/uniaxial_tension.toml: ramped end displacements on z only, two
    // reaction probes and a strain probe, a stop at static equilibrium.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.h5");
    let o = run(dem()
        .arg("run")
        .arg(scenes().join("uniaxial_tension.toml"))
        .arg("-o")
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("stopped at static equilibrium"),
        "{}",
        stdout(&o)
    );
    let h = H5Reader::open(&out).unwrap();
    let last = |name: &str| *h.f64s(&format!("series/{name}")).unwrap().last().unwrap();
    assert!(last("unbalanced_force") <= 1e-6);
    let (top, bottom) = (last("top_z"), last("bottom_z"));
    // The prism is in equilibrium: the two end reactions balance, and the ends,
    // free across, carry no lateral reaction.
    assert!(
        top > 0.0 && (top + bottom).abs() < 1e-4 * top,
        "{top} {bottom}"
    );
    for lateral in ["top_x", "top_y", "bottom_x", "bottom_y"] {
        assert!(
            last(lateral).abs() < 1e-4 * top,
            "{lateral} {}",
            last(lateral)
        );
    }
    let (ezz, exx, eyy) = (last("gauge_zz"), last("gauge_xx"), last("gauge_yy"));
    let young = top / (0.01 * 0.01) / ezz;
    let poisson = -0.5 * (exx + eyy) / ezz;
    // The static solve of the same sample's uniaxial test (end layers one mean
    // diameter thick, like the scene's): its nominal reading. The scene's layers
    // are cut at a fixed height, so they differ by a few elements: 1 %.
    let domain = dem_sim::geometry::Domain::Box {
        lengths: [0.01, 0.01, 0.02],
    };
    let mut p = dem_sim::geometry::PackingParams::new(domain, 2000);
    p.seed = 1;
    let sample = dem_sim::Sample::pack(&p, &dem_sim::geometry::BondParams::default()).unwrap();
    let test = dem_sim::uniaxial::UniaxialTest::of_domain(&domain, 2).unwrap();
    let m = dem_sim::Material {
        young: 129e9,
        r_tilde: 0.6,
        poisson: 0.3,
        density: 3235.294,
        skin: dem_sim::SKIN,
    };
    let statics = dem_sim::uniaxial::Uniaxial::new(&sample, &test)
        .unwrap()
        .run(&sample, &m)
        .unwrap()
        .nominal;
    assert!(
        (young / statics.young - 1.0).abs() < 0.01,
        "E_M {young:e} against the static {:e}",
        statics.young
    );
    assert!(
        (poisson - statics.poisson).abs() < 0.005,
        "nu_M {poisson} against the static {}",
        statics.poisson
    );
}
