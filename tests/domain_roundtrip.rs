//! The domain crates used together: a packing made by dem-geometry, written by the
//! CLI's HDF5 layer, read back bit for bit, judged the same way.

use dem_geometry::checks::targets_of;
use dem_geometry::{
    BondParams, CoordinationScope, Domain, PackingParams, create_bonds, inspect, pack,
};
use dem_io::domain_file::{DomainData, read_domain, write_domain};

fn roundtrip(domain: Domain, n: usize) {
    roundtrip_with(domain, n, &BondParams::default());
}

fn roundtrip_with(domain: Domain, n: usize, bond_params: &BondParams) {
    let mut params = PackingParams::new(domain, n);
    params.force_tolerance = 1e-3;
    let p = pack(&params).unwrap();
    let bonds = create_bonds(&p.positions, &p.radii, &p.boundary, bond_params).unwrap();
    let data = DomainData::from_packing(&p, bonds, bond_params);
    let report = inspect(
        &domain,
        &p.positions,
        &p.radii,
        &p.boundary,
        &data.bonds,
        &targets_of(&p, bond_params),
    )
    .unwrap();
    // The coordination check judges the mean over the scope asked for.
    let c = report
        .checks
        .iter()
        .find(|c| c.name == "coordination_target")
        .unwrap();
    assert!(c.passed, "{c:?}");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("d.h5");
    write_domain(&path, &data, Some(&p), &report, None).unwrap();

    let back = read_domain(&path).unwrap();
    assert_eq!(back.domain, domain);
    assert_eq!(back.positions, data.positions, "positions bit-exact");
    assert_eq!(back.radii, data.radii);
    assert_eq!(back.boundary, data.boundary);
    assert_eq!(
        back.bonds, data.bonds,
        "pairs, rest lengths and cut-off bit-exact"
    );
    assert_eq!(back.targets, data.targets);
    let again = inspect(
        &back.domain,
        &back.positions,
        &back.radii,
        &back.boundary,
        &back.bonds,
        &back.targets,
    )
    .unwrap();
    assert_eq!(again.checks, report.checks);
}

#[test]
fn the_coordination_scope_survives_hdf5() {
    let interior = BondParams {
        scope: CoordinationScope::Interior,
        ..BondParams::default()
    };
    roundtrip_with(
        Domain::Box {
            lengths: [0.01, 0.01, 0.02],
        },
        3000,
        &interior,
    );
}

#[test]
fn sphere_box_and_cylinder_domains_survive_hdf5() {
    roundtrip(Domain::Sphere { diameter: 0.1 }, 1200);
    roundtrip(
        Domain::Box {
            lengths: [0.01, 0.02, 0.015],
        },
        1000,
    );
    roundtrip(
        Domain::Cylinder {
            diameter: 0.02,
            height: 0.04,
        },
        1000,
    );
}
