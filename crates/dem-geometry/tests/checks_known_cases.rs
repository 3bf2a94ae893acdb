//! The checks against constructed cases whose answers are known exactly.

use dem_geometry::checks::{Targets, anisotropy_of, direction_histogram, fabric_tensor, inspect};
use dem_geometry::pack::boundary_flags;
use dem_geometry::{BondParams, Domain, create_bonds};
use nalgebra::{Matrix3, Vector3};

/// A simple cubic lattice of spacing `a` filling a box of `k^3` cells, spheres of
/// radius `r` at the cell centres.
fn cubic_lattice(k: usize, a: f64) -> (Domain, Vec<Vector3<f64>>) {
    let l = k as f64 * a;
    let mut x = Vec::new();
    for i in 0..k {
        for j in 0..k {
            for m in 0..k {
                x.push(
                    Vector3::new(i as f64 + 0.5, j as f64 + 0.5, m as f64 + 0.5) * a
                        - Vector3::repeat(l / 2.0),
                );
            }
        }
    }
    (Domain::Box { lengths: [l; 3] }, x)
}

fn targets(r: f64, vf: f64, z: f64) -> Targets {
    Targets {
        r_mean: r,
        chi: 0.0,
        volume_fraction: vf,
        coordination: z,
        coordination_scope: Default::default(),
    }
}

#[test]
fn simple_cubic_lattice_fabric_is_isotropic_and_coordination_six() {
    let (a, k) = (1.0, 16);
    let (domain, x) = cubic_lattice(k, a);
    let r = 0.5 * a;
    let radii = vec![r; x.len()];
    // An infinite lattice has coordination 6; a finite one has fewer bonds at its
    // faces: N_b = 3 k^2 (k - 1). Ask for exactly that many.
    let nb = 3 * k * k * (k - 1);
    let z = 2.0 * nb as f64 / x.len() as f64;
    let bonds = create_bonds(&x, &radii, &vec![false; x.len()], &BondParams::sample(z)).unwrap();
    assert_eq!(bonds.len(), nb);
    // Exactly the nearest neighbours: every rest length is the spacing.
    assert!(bonds.rest_length.iter().all(|&l| (l - a).abs() < 1e-12));
    // The cut-off lies between the contact gap 0 and the diagonal gap (sqrt 2 - 1) a.
    assert!(bonds.cutoff_gap > 0.0 && bonds.cutoff_gap < (2f64.sqrt() - 1.0) * a);
    let coord = bonds.coordination(x.len());
    let interior = x
        .iter()
        .zip(&coord)
        .filter(|(p, _)| domain.depth(p) > a)
        .map(|(_, c)| *c)
        .collect::<Vec<_>>();
    assert!(interior.iter().all(|&c| c == 6));

    let dirs: Vec<Vector3<f64>> = bonds
        .pairs
        .iter()
        .map(|&[i, j]| (x[j as usize] - x[i as usize]).normalize())
        .collect();
    let f = fabric_tensor(&dirs);
    assert!((f - Matrix3::identity() / 3.0).norm() < 1e-12, "fabric {f}");
    assert!(anisotropy_of(&f) < 1e-12);
    // The fabric cannot see cubic order; the direction histogram must: every bond is
    // along an axis, so the density is far from uniform.
    let h = direction_histogram(&dirs);
    assert!(
        h.deviation > 1.0,
        "cubic directions deviation {}",
        h.deviation
    );
    assert!(h.p_value < 1e-12);

    let vf = std::f64::consts::PI / 6.0; // a sphere of radius a/2 per cube a^3
    let boundary = boundary_flags(&domain, &x, r);
    let report = inspect(&domain, &x, &radii, &boundary, &bonds, &targets(r, vf, z)).unwrap();
    assert!((report.volume_fraction - vf).abs() < 1e-12);
    let by_name = |n: &str| report.checks.iter().find(|c| c.name == n).unwrap().clone();
    assert!(by_name("fabric_anisotropy").passed);
    assert!(!by_name("direction_uniformity").passed);
    // pi/6 = 0.5236 is below the 0.63 floor of a continuum.
    assert!(!by_name("volume_fraction_floor").passed);
    // Touching spheres: no overlap.
    assert_eq!(report.overlaps.pairs, 0);
    // Sub-volumes of a lattice vary only through how the balls cut the lattice.
    assert!(report.subvolumes.count > 1);
    assert!((report.subvolumes.mean - vf).abs() < 0.05);
}

/// A lattice twice as dense in one half as in the other fails the sub-volume check.
#[test]
fn inhomogeneous_domain_fails_subvolume_spread() {
    let (a, k) = (1.0, 24);
    let (domain, x) = cubic_lattice(k, a);
    // Small spheres on the x < 0 side, large on the other: a volume-fraction step.
    let radii: Vec<f64> = x
        .iter()
        .map(|p| if p.x < 0.0 { 0.36 } else { 0.5 })
        .collect();
    let r_mean = radii.iter().sum::<f64>() / radii.len() as f64;
    let bonds = create_bonds(&x, &radii, &vec![false; x.len()], &BondParams::sample(5.0)).unwrap();
    let boundary = boundary_flags(&domain, &x, r_mean);
    let report = inspect(
        &domain,
        &x,
        &radii,
        &boundary,
        &bonds,
        &targets(r_mean, 0.4, 5.0),
    )
    .unwrap();
    let spread = report
        .checks
        .iter()
        .find(|c| c.name == "subvolume_spread")
        .unwrap();
    assert!(
        !spread.passed,
        "a 2.7x volume-fraction step must fail, got {}",
        spread.value
    );
}

/// Independent uniform directions: the histogram test accepts them and the
/// anisotropy is at the statistical level `1/sqrt(N)`.
#[test]
fn uniform_random_directions_pass_isotropy() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let n = 100_000;
    let dirs: Vec<Vector3<f64>> = (0..n)
        .map(|_| {
            let z: f64 = rng.random_range(-1.0..1.0);
            let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let s = (1.0 - z * z).sqrt();
            Vector3::new(s * phi.cos(), s * phi.sin(), z)
        })
        .collect();
    let h = direction_histogram(&dirs);
    assert!(h.p_value > 1e-3, "p = {}", h.p_value);
    assert!(h.deviation < 0.02, "deviation {}", h.deviation);
    let a = anisotropy_of(&fabric_tensor(&dirs));
    // E[a^2] = 1/N: 5 sigma-ish bound.
    assert!(a < 5.0 / (n as f64).sqrt(), "anisotropy {a}");
}

/// One sphere at the centre of a spherical domain: the radial profile puts all of
/// its volume in the innermost shell and none elsewhere.
#[test]
fn radial_profile_is_exact_for_a_central_sphere() {
    let domain = Domain::Sphere { diameter: 20.0 };
    let x = vec![Vector3::zeros(), Vector3::new(8.0, 0.0, 0.0)];
    let radii = vec![1.0, 1.0];
    let bonds = dem_geometry::Bonds::default();
    let report = inspect(
        &domain,
        &x,
        &radii,
        &[false, true],
        &bonds,
        &targets(1.0, 0.68, 0.0),
    )
    .unwrap();
    let prof = &report.radial_profile;
    let vol = |a: f64, b: f64| 4.0 / 3.0 * std::f64::consts::PI * (b.powi(3) - a.powi(3));
    let total: f64 = prof
        .iter()
        .map(|s| s.volume_fraction * vol(s.inner, s.outer))
        .sum();
    assert!(
        (total - 2.0 * 4.0 / 3.0 * std::f64::consts::PI).abs() < 1e-9,
        "total solid {total}"
    );
    let central = prof.last().unwrap();
    assert_eq!(central.inner, 0.0);
    assert!(central.volume_fraction > 0.0);
}

/// Equal radii are not uniform on [r(1-chi), r(1+chi)]: the KS check says so.
#[test]
fn radius_check_detects_the_wrong_distribution() {
    let (domain, x) = cubic_lattice(10, 1.0);
    let radii = vec![0.5; x.len()];
    let bonds = create_bonds(&x, &radii, &vec![false; x.len()], &BondParams::sample(5.0)).unwrap();
    let boundary = boundary_flags(&domain, &x, 0.5);
    let mut t = targets(0.5, 0.52, 5.0);
    t.chi = 0.25;
    let report = inspect(&domain, &x, &radii, &boundary, &bonds, &t).unwrap();
    let c = report
        .checks
        .iter()
        .find(|c| c.name == "radius_distribution")
        .unwrap();
    assert!(!c.passed);
    t.chi = 0.0;
    let report = inspect(&domain, &x, &radii, &boundary, &bonds, &t).unwrap();
    let inside = report
        .checks
        .iter()
        .find(|c| c.name == "inside_domain")
        .unwrap();
    assert!(inside.passed);
}
