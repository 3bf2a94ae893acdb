//! What the geometry refuses where data enters it: sizes whose powers leave the
//! range of `f64`, elements that are not finite, bonds without length; and the
//! monodisperse radius check, which used to be NaN.

use dem_geometry::checks::Targets;
use dem_geometry::domain::LENGTH_RANGE;
use dem_geometry::{
    BondParams, Bonds, Domain, GeometryError, PackingParams, create_bonds, inspect, pack,
    validate_elements,
};
use nalgebra::Vector3;

#[test]
fn domain_sizes_outside_the_length_range_are_refused_by_key() {
    for d in [1e-110, 1e300, -1.0, 0.0, f64::NAN] {
        let e = Domain::Sphere { diameter: d }.validate().unwrap_err();
        assert!(
            matches!(
                e,
                GeometryError::Invalid {
                    key: "diameter",
                    ..
                }
            ),
            "{d}: {e}"
        );
    }
    for d in [LENGTH_RANGE.0, 0.1, LENGTH_RANGE.1] {
        Domain::Sphere { diameter: d }.validate().unwrap();
    }
    // Long values are written in exponent form, not with 110 zeros.
    let e = Domain::Sphere { diameter: 1e-110 }.validate().unwrap_err();
    assert!(e.to_string().contains("= 1e-110 is not allowed"), "{e}");
}

#[test]
fn a_monodisperse_packing_passes_its_radius_check_with_a_finite_value() {
    let mut p = PackingParams::new(Domain::Sphere { diameter: 0.01 }, 400);
    p.chi = 0.0;
    p.force_tolerance = 1e-3;
    let packing = pack(&p).unwrap();
    let bonds = create_bonds(
        &packing.positions,
        &packing.radii,
        &packing.boundary,
        &BondParams::default(),
    )
    .unwrap();
    let targets = dem_geometry::checks::targets_of(&packing, &dem_geometry::BondParams::default());
    let r = inspect(
        &p.domain,
        &packing.positions,
        &packing.radii,
        &packing.boundary,
        &bonds,
        &targets,
    )
    .unwrap();
    for c in &r.checks {
        assert!(c.value.is_finite(), "{}: {}", c.name, c.value);
    }
    let c = r
        .checks
        .iter()
        .find(|c| c.name == "radius_distribution")
        .unwrap();
    assert!(c.passed && c.value == 1.0, "{c:?}");
}

#[test]
fn elements_and_bonds_from_outside_are_checked() {
    let x = vec![Vector3::zeros(), Vector3::new(0.002, 0.0, 0.0)];
    validate_elements(&x, &[1e-3, 1e-3]).unwrap();
    for (x, r) in [
        (
            vec![Vector3::zeros(), Vector3::new(f64::NAN, 0.0, 0.0)],
            vec![1e-3, 1e-3],
        ),
        (
            vec![Vector3::zeros(), Vector3::new(1e300, 0.0, 0.0)],
            vec![1e-3, 1e-3],
        ),
        (x.clone(), vec![1e-3, 0.0]),
        (x.clone(), vec![1e-3]),
    ] {
        assert!(validate_elements(&x, &r).is_err(), "{x:?} {r:?}");
    }
    let bonds = Bonds {
        pairs: vec![[0, 1]],
        rest_length: vec![0.0],
        cutoff_gap: 0.0,
    };
    let e = bonds.validate(2).unwrap_err().to_string();
    assert!(e.contains("rest length 0 is not allowed"), "{e}");
    // `inspect` refuses zero radii instead of indexing an empty cell grid.
    let targets = Targets {
        r_mean: 1e-3,
        chi: 0.25,
        volume_fraction: 0.68,
        coordination: 13.2,
        coordination_scope: Default::default(),
    };
    let no_bonds = Bonds::default();
    let domain = Domain::Sphere { diameter: 0.01 };
    let e = inspect(&domain, &x, &[0.0, 0.0], &[true, true], &no_bonds, &targets).unwrap_err();
    assert!(e.to_string().contains("radius 0 is not allowed"), "{e}");
}
