//! Densification through the command line: a small sphere through load, unload and
//! reload against the law (`dem campaign`), and the densified glass's moduli
//! through the calibration (Eq. 7, 24) measured with the calibration's own test.

use std::path::Path;
use std::process::Command;

use dem_cli::calibration::default_moduli_calibration;
use dem_io::h5::H5Reader;
use dem_sim::geometry::{BondParams, Domain, PackingParams};
use dem_sim::uniaxial::{Uniaxial, UniaxialTest};
use dem_sim::{Material, Sample};

mod common;

fn law() -> dem_densify::ReferenceLaw {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/materials/silica.toml");
    dem_cli::law::read_law(&path).unwrap()
}

/// The bond parameters the stage gives a glass of permanent strain `eps_p` (all
/// elements alike, so every bond's Eq. 24 mean is the table's value), measured
/// with the calibration's uniaxial test (bulk reading) on a 4 000-element box it
/// never saw: E_M must grow as the law's E(eps_p) / E_0 = 1 + 0.46 s within 1 %
/// (the box's own offset, +1.6 % on the pristine glass, cancels in the ratio), and
/// nu_M be the law's nu(eps_p), as far as the calibration reaches (0.2455), within
/// its 0.01.
#[test]
fn the_densified_glass_has_the_laws_moduli_through_the_calibration() {
    let law = law();
    let cal = default_moduli_calibration();
    let (table, clamp) = dem_sim::property_table(
        &law,
        &cal.calibration,
        dem_sim::PropertyMapping::CalibratedRange,
    )
    .unwrap();
    let clamp = clamp.expect("silica's saturated nu 0.265 is beyond the calibration");
    assert!((clamp.used - cal.calibration.poisson_range().1).abs() < 1e-12);
    let domain = Domain::Box {
        lengths: [0.015, 0.012, 0.012],
    };
    let mut p = PackingParams::new(domain, 4000);
    p.seed = 8;
    let sample = Sample::pack(&p, &BondParams::default()).unwrap();
    let test = UniaxialTest::of_domain(&domain, 0).unwrap();
    let uniaxial = Uniaxial::new(&sample, &test).unwrap();
    let measure = |eps_p: f64| {
        let (r_tilde, young) = table.at(eps_p);
        let material = Material {
            young,
            r_tilde,
            ..Material::TABLE_I
        };
        uniaxial.run(&sample, &material).unwrap().bulk
    };
    let pristine = measure(0.0);
    for s in [0.5, 1.0] {
        let eps_p = s * law.max_permanent_strain();
        let r = measure(eps_p);
        let (e, nu) = law.moduli(eps_p);
        let nu = nu.min(clamp.used);
        let gain = r.young / pristine.young;
        let expected = e / law.spec().young;
        assert!(
            (gain / expected - 1.0).abs() < 0.01,
            "s {s}: E_M grew by {gain:.4}, the law's {expected:.4}"
        );
        assert!(
            (r.poisson - nu).abs() < 0.01,
            "s {s}: nu_M {:.4} against {nu:.4}",
            r.poisson
        );
    }
}

/// A 2 000-element, 20 mm silica sphere densifying under two load-unload cycles to
/// 1 GPa, with the law of the file `law`.
fn cycle_scene(law: &Path) -> String {
    let rest = r#"
[loading]
# Loaded, unloaded, held; loaded again to the same pressure, unloaded, held.
pressure = [[0.0, 0.0], [1.0e-4, 1.0e9], [2.0e-4, 0.0], [2.5e-4, 0.0],
            [3.5e-4, 1.0e9], [4.5e-4, 0.0], [5.0e-4, 0.0]]

[solver]
duration = 5.0e-4
damping = "local_non_viscous"
damping_coefficient = 0.7
energy_tolerance = 0.1

[virial]

[densification]
law = "LAW"

[output]
file = "cycle.h5"
frames = 2
series_every = 10
fields = ["position", "volume", "density", "permanent_strain", "bond_rest_length", "bond_young"]
"#;
    format!(
        "{}{}{}",
        common::scene::packed_sphere(0.02, 2000, 1),
        common::scene::SILICA,
        rest.replace("LAW", &law.display().to_string())
    )
}

/// The series `name` of a run file at time `t` (the row nearest it).
fn at(file: &Path, name: &str, t: f64) -> f64 {
    let r = H5Reader::open(file).unwrap();
    let time = r.f64s("series/time").unwrap();
    let v = r.f64s(&format!("series/{name}")).unwrap();
    let k = time
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - t).abs().total_cmp(&(b.1 - t).abs()))
        .unwrap()
        .0;
    v[k]
}

/// `dem campaign` of two load-unload-reload cycles, to 5 GPa (below the onset)
/// and 14 GPa (mid-densification), on a 2 000-element sphere.
#[test]
fn a_small_sphere_follows_the_law_through_load_unload_and_reload() {
    let dir = tempfile::tempdir().unwrap();
    let law_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/materials/silica.toml");
    let scene = dir.path().join("cycle.toml");
    std::fs::write(&scene, cycle_scene(&law_path)).unwrap();
    let campaign = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_dem"))
            .current_dir(dir.path())
            .args([
                "campaign",
                "cycle.toml",
                "--max-pressure",
                "5e9,14e9",
                "-o",
                ".",
            ])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = campaign(&[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in [
        "cycle_campaign.csv",
        "cycle_campaign.h5",
        "cycle_campaign_permanent.png",
        "cycle_campaign_permanent.svg",
    ] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let law = law();
    let r = H5Reader::open(&dir.path().join("cycle_campaign.h5")).unwrap();
    // The table keeps the law it was compared with (what `dem plot` draws as the
    // law) and says what wrote it.
    let root = r.attrs("").unwrap();
    assert_eq!(
        root["densification_law"].as_str(),
        Some(std::fs::read_to_string(&law_path).unwrap().as_str())
    );
    assert_eq!(root["format_version"].as_u64(), Some(1));
    // `dem plot` redraws the figure from the HDF5 table, or from the CSV through
    // the table beside it.
    for table in ["cycle_campaign.h5", "cycle_campaign.csv"] {
        let figures = dir
            .path()
            .join(format!("again_{}", table.replace('.', "_")));
        std::fs::create_dir(&figures).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_dem"))
            .current_dir(dir.path())
            .args(["plot", table, "--format", "png", "-o"])
            .arg(&figures)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            figures.join("cycle_campaign_permanent.png").is_file(),
            "{table}"
        );
    }
    let permanent = r.f64s("campaign/permanent_volume_change").unwrap();
    let mean = r.f64s("campaign/mean_permanent_strain").unwrap();
    // Below the onset: no element densified, the sphere came back.
    assert_eq!(mean[0], 0.0);
    assert!(permanent[0].abs() < 1e-3, "{}", permanent[0]);
    // At 14 GPa: the law's 8.7 %.
    let expected = law.permanent_strain_after_cycle(14e9);
    let run = dir.path().join("cycle_14.0gpa.h5");
    let first = -at(&run, "volume_change", 2.5e-4);
    let second = -at(&run, "volume_change", 5.0e-4);
    let loading = -at(&run, "volume_change", 0.857e-4);
    let mut s = dem_densify::LawState::default();
    let mut eps = 0.0;
    while law.respond(eps, &mut s) < 12e9 {
        eps += 1e-5;
    }
    // Measured: 8.51 % after the first cycle, 8.51 % after the second (the law's
    // 8.70 %); at 12 GPa on loading 24.9 % against the law's 31.7 %.
    // - The permanent change is the law's within 0.5 point (the boundary layer
    //   densifies as the interior since the skin carries its share).
    assert!(
        (first - expected).abs() < 0.005,
        "{first} against {expected}"
    );
    // - The reload is elastic but for the elements the first cycle stiffened,
    //   which draw more of the load: within 0.2 point.
    assert!((second - first).abs() < 2e-3, "{first} then {second}");
    // - On loading the specimen is stiffer than the law: the beams' forces are
    //   linear in their stretch, so the network's bulk modulus grows with
    //   compression (at the onset, 8 GPa, the 20 000-element main job reads 18.3 %
    //   where the law's constant K gives 22 %), the law's does not. Stiffer, by less
    //   than 8 points at 12 GPa.
    assert!(
        loading < eps && loading > eps - 0.08,
        "{loading} against {eps}"
    );
    // The frames' fields: the permanent strain is the stage's (0 at the start, the
    // checkpoint's at the end, bit for bit; its mean the table's), the density the
    // mass over the effective volume, and the effective volumes together shrink as
    // the specimen does (they follow the elements; measured on a 300-element cycle
    // to 25 GPa: 4e-6 apart).
    let h = H5Reader::open(&run).unwrap();
    let frames = h.groups("frames").unwrap();
    let (first_frame, last) = (&frames[0], frames.last().unwrap());
    let field = |g: &str, name: &str| h.f64s(&format!("frames/{g}/{name}")).unwrap();
    assert!(
        field(first_frame, "permanent_strain")
            .iter()
            .all(|&e| e == 0.0)
    );
    let eps_p = field(last, "permanent_strain");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let kept = h
        .f64s("checkpoint/stages/densification/permanent_strain")
        .unwrap();
    assert_eq!(bits(&eps_p), bits(&kept));
    // The beams' sections in the frames are the stage's: the packed ones at the
    // start, the checkpoint's at the end (shortened and stiffened where densified).
    assert_eq!(
        bits(&field(first_frame, "bond_rest_length")),
        bits(&h.f64s("bonds/rest_length").unwrap())
    );
    for name in ["rest_length", "young"] {
        assert_eq!(
            bits(&field(last, &format!("bond_{name}"))),
            bits(&h.f64s(&format!("checkpoint/bonds/{name}")).unwrap()),
            "bond_{name}"
        );
    }
    let (l0, l1) = (
        field(first_frame, "bond_rest_length"),
        field(last, "bond_rest_length"),
    );
    assert!(l0.iter().zip(&l1).filter(|(a, b)| b < a).count() > l0.len() / 2);
    let mean_eps = eps_p.iter().sum::<f64>() / eps_p.len() as f64;
    assert!(
        (mean_eps - mean[1]).abs() <= 1e-12,
        "{mean_eps} against {}",
        mean[1]
    );
    let mass = h.f64s("elements/mass").unwrap();
    let (v0, v1) = (field(first_frame, "volume"), field(last, "volume"));
    let rho = field(last, "density");
    for k in 0..mass.len() {
        assert_eq!(rho[k].to_bits(), (mass[k] / v1[k]).to_bits(), "element {k}");
    }
    let shrink = v1.iter().sum::<f64>() / v0.iter().sum::<f64>();
    let specimen = 1.0 + at(&run, "volume_change", 5.0e-4);
    assert!(
        (shrink / specimen - 1.0).abs() < 2e-3,
        "effective volumes {shrink}, specimen {specimen}"
    );
    // `--resume` reads the ended runs back from their checkpoints: the same
    // table, bit for bit (a resumed run is the bits of an unbroken one).
    let again = campaign(&["--resume", "-q"]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let r = H5Reader::open(&dir.path().join("cycle_campaign.h5")).unwrap();
    for (name, before) in [
        ("permanent_volume_change", &permanent),
        ("mean_permanent_strain", &mean),
    ] {
        let after = r.f64s(&format!("campaign/{name}")).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&after), bits(before), "{name}");
    }
}
