//! The `dem` binary end to end: pack, inspect, read the file back; bad input.

use std::path::{Path, PathBuf};

mod common;
use common::{assert_refused, dem, documented_errors, run, stderr, stdout};

/// Files in `dir`, for checking that nothing was left behind.
fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

/// Elements not flagged boundary.
fn interior(d: &dem_io::domain_file::DomainData) -> usize {
    d.boundary.iter().filter(|&&b| !b).count()
}

/// The mean bond count of the interior elements.
fn interior_coordination(d: &dem_io::domain_file::DomainData) -> f64 {
    let ends: usize = d
        .bonds
        .pairs
        .iter()
        .flatten()
        .filter(|&&i| !d.boundary[i as usize])
        .count();
    ends as f64 / interior(d) as f64
}

#[test]
fn pack_then_inspect_a_small_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sphere.h5");
    let o = run(dem()
        .args(["pack", "-n", "1500", "--seed", "3", "-o"])
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("packed 1500 elements, "),
        "{}",
        stdout(&o)
    );
    let d = dem_io::domain_file::read_domain(&out).unwrap();
    assert!(
        (interior_coordination(&d) - 13.2).abs() <= 2.0 / interior(&d) as f64,
        "the default target is met over the interior: {}",
        interior_coordination(&d)
    );
    // Only the output is left: no temporary file.
    assert_eq!(listing(dir.path()), vec![out.clone()]);

    let o = run(dem().arg("inspect").arg(&out));
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("1500 elements"));
    assert!(text.contains("passed, 0 failed"), "{text}");

    let o = run(dem().arg("inspect").arg("--json").arg(&out));
    assert_eq!(o.status.code(), Some(0));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["elements"], 1500);
    assert_eq!(j["bonds"], d.bonds.len());
    assert_eq!(j["passed"], true);
    // Each check's limit is numbers its value is compared with, as `passed` says.
    for c in j["checks"].as_array().unwrap() {
        let v = c["value"].as_f64().unwrap();
        let (lo, hi) = (c["limit"]["min"].as_f64(), c["limit"]["max"].as_f64());
        assert!(lo.is_some() || hi.is_some(), "{c}");
        let holds = lo.is_none_or(|a| v >= a) && hi.is_none_or(|b| v <= b);
        assert_eq!(c["passed"].as_bool(), Some(holds), "{c}");
    }
    // `-q` prints nothing and keeps the exit code; `-q --json` prints the JSON.
    let o = run(dem().args(["inspect", "-q"]).arg(&out));
    assert_eq!(
        (o.status.code(), o.stdout.len()),
        (Some(0), 0),
        "{}",
        stdout(&o)
    );
    let o = run(dem().args(["inspect", "-q", "--json"]).arg(&out));
    assert_eq!(
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()["elements"],
        1500
    );
    // Over the whole sample, below the interior's 13.2: surface elements have fewer.
    let sample_mean = 2.0 * d.bonds.len() as f64 / 1500.0;
    assert!((j["coordination_mean"].as_f64().unwrap() - sample_mean).abs() < 1e-12);
    assert!(sample_mean < 13.2 - 1.0, "{sample_mean}");
    assert!((j["volume_fraction"].as_f64().unwrap() - 0.68).abs() < 1e-12);
    let eig = j["fabric_eigenvalues"].as_array().unwrap();
    let trace: f64 = eig.iter().map(|e| e.as_f64().unwrap()).sum();
    assert!(
        (trace - 1.0).abs() < 1e-12,
        "the fabric of unit vectors has trace 1"
    );

    // The file reads back into exactly what a second run with the same seed makes.
    let data = dem_io::domain_file::read_domain(&out).unwrap();
    assert_eq!(data.positions.len(), 1500);
    assert_eq!(data.seed, Some(3));
    let again = dir.path().join("again.h5");
    let o = run(dem()
        .args([
            "pack",
            "-q",
            "-n",
            "1500",
            "--seed",
            "3",
            "--threads",
            "1",
            "-o",
        ])
        .arg(&again));
    assert!(o.status.success());
    assert!(stdout(&o).is_empty(), "--quiet prints nothing");
    let data2 = dem_io::domain_file::read_domain(&again).unwrap();
    assert_eq!(data.positions, data2.positions);
    assert_eq!(data.bonds, data2.bonds);
}

#[test]
fn pack_from_a_config_file_and_flags_override_it() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("box.toml");
    std::fs::write(
        &cfg,
        "[packing]\nshape = \"box\"\nlengths = [0.02, 0.02, 0.04]\nn = 800\nseed = 5\ncoordination = 10.0\n",
    )
    .unwrap();
    let out = dir.path().join("box.h5");
    let o = run(dem()
        .arg("pack")
        .arg("-c")
        .arg(&cfg)
        .args(["-n", "900", "-o"])
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let d = dem_io::domain_file::read_domain(&out).unwrap();
    assert_eq!(d.positions.len(), 900, "the flag wins over the file");
    assert!(
        (interior_coordination(&d) - 10.0).abs() <= 2.0 / interior(&d) as f64,
        "coordination 10 from the file: {}",
        interior_coordination(&d)
    );
    assert_eq!(
        d.domain,
        dem_geometry::Domain::Box {
            lengths: [0.02, 0.02, 0.04]
        }
    );
    // The configuration is stored in the file.
    let f = dem_io::h5::H5Reader::open(&out).unwrap();
    let attrs = f.attrs("").unwrap();
    assert!(
        attrs["config"]
            .as_str()
            .unwrap()
            .contains("lengths = [0.02, 0.02, 0.04]")
    );
}

#[test]
fn inspect_exits_one_when_a_check_fails() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("loose.h5");
    // 0.55 is below the 0.63 floor of a continuum: packable, but not a continuum.
    let o = run(dem()
        .args(["pack", "-n", "600", "--volume-fraction", "0.55", "-o"])
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("volume_fraction_floor"),
        "pack warns: {}",
        stderr(&o)
    );
    let o = run(dem().arg("inspect").arg(&out));
    assert_eq!(o.status.code(), Some(1));
    assert!(stdout(&o).contains("FAIL"));
    // Quiet: the exit code alone.
    let o = run(dem().args(["inspect", "-q"]).arg(&out));
    assert_eq!(
        (o.status.code(), o.stdout.len()),
        (Some(1), 0),
        "{}",
        stdout(&o)
    );
}

/// Every file in tests/bad_input starts with `# error: <text>`; `dem pack -c` on it
/// must exit 2 with that text and write nothing.
#[test]
fn bad_configuration_files_give_their_documented_errors() {
    let out_dir = tempfile::tempdir().unwrap();
    let out = out_dir.path().join("never.h5");
    let mut count = 0;
    for (path, expected) in documented_errors("tests/bad_input") {
        let o = run(dem()
            .current_dir(path.parent().unwrap())
            .arg("pack")
            .arg("-c")
            .arg(path.file_name().unwrap())
            .arg("-o")
            .arg(&out));
        assert_refused(&o, &expected, &path.display().to_string());
        count += 1;
    }
    assert!(count >= 15);
    assert!(
        listing(out_dir.path()).is_empty(),
        "a refused input leaves no file"
    );
}

#[test]
fn bad_flags_and_files_are_refused_with_exit_code_two() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.h5");
    let cases: &[(&[&str], &str)] = &[
        (
            &["pack", "--chi", "1.0"],
            "flag --chi: `packing.chi` = 1 is not allowed: expected 0 <= chi < 1",
        ),
        (
            &["pack", "--diameter", "-2"],
            "flag --diameter: `packing.diameter` = -2 is not allowed",
        ),
        (
            &["pack", "--shape", "box", "--lengths", "1,0,1"],
            "`packing.lengths[1]` = 0 is not allowed",
        ),
        (
            &["pack", "--volume-fraction", "0.62", "--coordination", "31"],
            "`packing.coordination` = 31",
        ),
        (
            &["pack", "--threads", "0"],
            "`--threads` = 0 is not allowed",
        ),
        (
            &["pack", "-c", "/nonexistent/scene.toml"],
            "/nonexistent/scene.toml: no such file",
        ),
        (
            &["inspect", "/nonexistent/domain.h5"],
            "/nonexistent/domain.h5: no such file",
        ),
    ];
    for (args, expected) in cases {
        let o = run(dem()
            .args(*args)
            .arg("-o")
            .arg(&out)
            .current_dir(dir.path()));
        // `inspect` has no -o: clap refuses it; retry without for that case.
        let o = if args[0] == "inspect" {
            run(dem().args(*args))
        } else {
            o
        };
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(expected),
            "{args:?}: expected {expected}, got {}",
            stderr(&o)
        );
    }
    assert!(listing(dir.path()).is_empty());

    // A file that is not HDF5, and an HDF5 file that is not a domain.
    let txt = dir.path().join("notes.txt");
    std::fs::write(&txt, "not hdf5").unwrap();
    let o = run(dem().arg("inspect").arg(&txt));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is not an HDF5 file"));
    let foreign = dir.path().join("foreign.h5");
    let mut w = dem_io::h5::H5Writer::new();
    w.attr("", "format", "something-else");
    w.write(&foreign).unwrap();
    let o = run(dem().arg("inspect").arg(&foreign));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("not a dem domain file"),
        "{}",
        stderr(&o)
    );

    // Output into a directory that does not exist: refused before any work.
    let o = run(dem().args(["pack", "-n", "500", "-o", "/nonexistent/dir/out.h5"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("output directory /nonexistent/dir does not exist"));
}

#[test]
fn export_writes_the_sample_as_a_lammps_data_file_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let domain = dir.path().join("d.h5");
    let o = run(dem()
        .args(["pack", "-n", "400", "--seed", "5", "-o"])
        .arg(&domain));
    assert!(o.status.success(), "{}", stderr(&o));
    let data = dir.path().join("d.data");
    let o = run(dem().arg("export").arg(&domain).arg("-o").arg(&data));
    assert!(o.status.success(), "{}", stderr(&o));
    let bonds = dem_io::domain_file::read_domain(&domain)
        .unwrap()
        .bonds
        .len();
    assert!(
        stdout(&o).contains(&format!("400 atoms, {bonds} bonds")),
        "{}",
        stdout(&o)
    );
    let text = std::fs::read_to_string(&data).unwrap();
    assert!(text.contains(&format!(
        "\n400 atoms\n{bonds} bonds\n1 atom types\n1 bond types\n"
    )));
    let d = dem_io::domain_file::read_domain(&domain).unwrap();
    let atoms: Vec<Vec<f64>> = text
        .split("Atoms # bpm/sphere\n\n")
        .nth(1)
        .unwrap()
        .lines()
        .take_while(|l| !l.is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(atoms.len(), 400);
    for (k, a) in atoms.iter().enumerate() {
        // id molecule type diameter density x y z; 17 significant digits round-trip.
        assert_eq!(a[0] as usize, k + 1);
        assert_eq!(a[3], 2.0 * d.radii[k]);
        assert_eq!(
            [a[5], a[6], a[7]],
            [d.positions[k].x, d.positions[k].y, d.positions[k].z]
        );
    }
    let bonds: Vec<[u32; 2]> = text
        .split("Bonds\n\n")
        .nth(1)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<u32> = l.split_whitespace().map(|v| v.parse().unwrap()).collect();
            [v[2] - 1, v[3] - 1]
        })
        .collect();
    assert_eq!(bonds, d.bonds.pairs);
    // Bad input: a density that is not one, a file that is not a domain.
    let o = run(dem()
        .arg("export")
        .arg(&domain)
        .arg("-o")
        .arg(&data)
        .args(["--density", "-1"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("`--density` = -1 is not allowed"),
        "{}",
        stderr(&o)
    );
    let o = run(dem()
        .arg("export")
        .arg(&data)
        .arg("-o")
        .arg(dir.path().join("x.data")));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not an HDF5 file"), "{}", stderr(&o));
}

#[test]
fn calibrate_writes_the_relations_and_refuses_a_sweep_it_cannot_fit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cal.toml");
    let o = run(dem()
        .args([
            "calibrate",
            "--n",
            "1500",
            "--seeds",
            "4",
            "--r-tilde",
            "0.3,0.5,0.7,0.9",
            "-o",
        ])
        .arg(&out));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    let c = &v["calibration"];
    assert_eq!(c["points"].as_array().unwrap().len(), 4);
    assert_eq!(
        c["packing"]["coordination_scope"].as_str(),
        Some("interior")
    );
    // The test is linear: E_M doubles with E_mu to round-off.
    assert!(c["proportionality_error"].as_float().unwrap() < 1e-12);
    // Thicker beams, stiffer network, smaller nu_M: the fits follow the points.
    let pts: Vec<Vec<f64>> = c["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            p.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_float().unwrap())
                .collect()
        })
        .collect();
    assert!(
        pts.windows(2)
            .all(|w| w[1][2] > w[0][2] && w[1][3] < w[0][3]),
        "{pts:?}"
    );
    assert!(text.contains("# Made by: "), "{text}");
    // Read back: the relations refit from the points are the file's.
    let m = dem_cli::calibration::read_moduli_calibration(&text, "cal.toml").unwrap();
    assert_eq!(m.calibration.points.len(), 4);
    let (lo, hi) = m.calibration.poisson_range();
    let (r_tilde, young) = m.calibration.resolve(72e9, 0.5 * (lo + hi)).unwrap();
    assert!(
        r_tilde > 0.3 && r_tilde < 0.9 && young > 72e9,
        "{r_tilde} {young:e}"
    );
    // An edited point no longer gives the stored fit: refused as corrupt.
    let edited = text.replacen("[[0.3, 4.0, ", "[[0.3, 4.0, 1", 1);
    assert_ne!(edited, text);
    let e = dem_cli::calibration::read_moduli_calibration(&edited, "cal.toml").unwrap_err();
    assert!(e.contains("corrupt calibration"), "{e}");
    let e = dem_cli::calibration::read_moduli_calibration("[calibration]\nn = 1\n", "cal.toml")
        .unwrap_err();
    assert!(e.contains("not a calibration file"), "{e}");
    assert_eq!(
        listing(dir.path()),
        vec![out.clone()],
        "no lock or temporary left"
    );
    for (args, message) in [
        (
            vec!["--r-tilde", "0.5,1.5,0.7"],
            "expected values in (0, 1]",
        ),
        (vec!["--r-tilde", "0.5,0.7"], "at least three values"),
    ] {
        let o = run(dem()
            .arg("calibrate")
            .args(&args)
            .arg("-o")
            .arg(dir.path().join("x.toml")));
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains(message), "{}", stderr(&o));
    }
}

#[test]
fn verbose_logs_into_a_pipe_carry_no_colour_codes() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        format!(
            "{}{}[solver]\nsteps = 10\n",
            common::scene::packed_sphere(0.01, 300, 1),
            common::scene::BEAMS
        ),
    )
    .unwrap();
    let o = run(dem()
        .args(["-v", "run"])
        .arg(&scene)
        .arg("-o")
        .arg(dir.path().join("r.h5")));
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("INFO"), "{err}");
    assert!(!err.contains('\u{1b}'), "{err:?}");
}

/// `-o` of a command that writes one file takes a file or a directory (the default
/// name inside it); of one that writes several, a directory, made if absent.
#[test]
fn o_names_a_file_or_a_directory_by_what_the_command_writes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // One file: into an existing directory, and into a path ending in `/`.
    std::fs::create_dir(d.join("packs")).unwrap();
    let o = run(dem()
        .args(["pack", "-q", "-n", "300", "-o"])
        .arg(d.join("packs")));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("packs/domain.h5").is_file());
    let scene = common::scene::write(
        d,
        "small.toml",
        &format!(
            "{}{}[solver]\nsteps = 10\n",
            common::scene::packed_sphere(0.01, 300, 1),
            common::scene::BEAMS
        ),
    );
    std::fs::create_dir(d.join("runs")).unwrap();
    let runs = format!("{}/", d.join("runs").display());
    let o = run(dem().args(["run", "-q"]).arg(&scene).args(["-o", &runs]));
    assert!(o.status.success(), "{}", stderr(&o));
    let written = d.join("runs/small.h5");
    assert!(written.is_file(), "{:?}", listing(&d.join("runs")));

    // Several files: a new directory is made once the input is read...
    let figures = d.join("figures");
    let o = run(dem().arg("plot").arg(&written).arg("-o").arg(&figures));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(figures.join("small_kinetic_energy.png").is_file());
    // ...and not when the input is refused.
    let o = run(dem()
        .arg("plot")
        .arg(&scene)
        .arg("-o")
        .arg(d.join("not_made")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!d.join("not_made").exists());
    // A file, or a name that reads as one of the files, is refused up front.
    assert_refused(
        &run(dem()
            .args(["campaign"])
            .arg(&scene)
            .arg("-o")
            .arg(d.join("table.csv"))),
        "reads as a file name (.csv): `dem campaign` writes several files (the runs, the table, the figure) and `-o` names the directory they go in",
        "campaign -o table.csv",
    );
    assert_refused(
        &run(dem().args(["study"]).arg(&scene).arg("-o").arg(&written)),
        "is a file: `dem study` writes several files",
        "study -o FILE",
    );
    assert_refused(
        &run(dem()
            .arg("plot")
            .arg(&written)
            .arg("-o")
            .arg(d.join("no/such/dir"))),
        "does not exist, nor does",
        "plot -o in a missing directory",
    );
}
