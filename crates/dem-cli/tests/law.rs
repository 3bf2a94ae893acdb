//! `dem law`: the shipped silica law and the refusals of bad material files.

mod common;
use common::{assert_refused, dem, documented_errors, run, stdout};

#[test]
fn the_shipped_silica_law_leaves_its_permanent_change_after_a_cycle() {
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/materials/silica.toml");
    let o = run(dem()
        .arg("law")
        .arg(&file)
        .args(["--max-pressure", "5e9,14e9,25e9"]));
    assert!(o.status.success(), "{}", common::stderr(&o));
    let t = stdout(&o);
    // Table I's glass, K = E / (3 (1 - 2 nu)); the saturated glass +46 % and +56 %.
    assert!(t.contains("K 3.6364e10 Pa"), "{t}");
    assert!(t.contains("saturated    E 1.0512e11 Pa, nu 0.2652"), "{t}");
    // Nothing below the onset; half the densification half-way up the linear
    // branch; the whole 17.4 % beyond saturation.
    let rows: Vec<&str> = t.lines().rev().take(3).collect();
    assert!(rows[2].ends_with(" 0.000 %"), "{t}");
    assert!(rows[1].ends_with(" 8.700 %"), "{t}");
    assert!(rows[0].ends_with(" 17.400 %"), "{t}");
    let law = dem_cli::law::read_law(&file).unwrap();
    assert_eq!(law.permanent_strain_after_cycle(25e9), 0.174);
}

/// Every file in tests/bad_laws starts with `# error: <text>`: `dem law` exits 2
/// with it.
#[test]
fn bad_laws_give_their_documented_errors() {
    let cases = documented_errors("tests/bad_laws");
    assert!(cases.len() >= 8);
    for (path, expected) in cases {
        let o = run(dem()
            .current_dir(path.parent().unwrap())
            .arg("law")
            .arg(path.file_name().unwrap()));
        assert_refused(&o, &expected, &path.display().to_string());
    }
}
