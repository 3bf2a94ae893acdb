//! Invariants of the packer and of bond creation, over random parameters.

use dem_geometry::CoordinationScope;
use dem_geometry::checks::targets_of;
use dem_geometry::{BondParams, Domain, GeometryError, PackingParams, create_bonds, inspect, pack};
use proptest::prelude::*;

fn domain_strategy() -> impl Strategy<Value = Domain> {
    prop_oneof![
        (0.05f64..2.0).prop_map(|d| Domain::Sphere { diameter: d }),
        (0.05f64..2.0, 0.7f64..1.5, 0.7f64..1.5).prop_map(|(a, b, c)| Domain::Box {
            lengths: [a, a * b, a * c]
        }),
        (0.05f64..2.0, 0.7f64..2.0).prop_map(|(d, h)| Domain::Cylinder {
            diameter: d,
            height: d * h
        }),
    ]
}

fn small_params() -> impl Strategy<Value = PackingParams> {
    (
        domain_strategy(),
        500usize..1200,
        0.0f64..0.6,
        0.55f64..0.72,
        any::<u64>(),
    )
        .prop_map(|(d, n, chi, vf, seed)| {
            let mut p = PackingParams::new(d, n);
            p.chi = chi;
            p.volume_fraction = vf;
            p.seed = seed;
            p.force_tolerance = 1e-3;
            p
        })
        // Elongated domains with wide radius ranges need more elements: keep valid
        // ones (the refusals are tested in `invalid_parameters_name_their_key`).
        .prop_filter("domain too small for n", |p| p.validate().is_ok())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    /// Every sphere inside, radii in bounds, volume fraction exact, bonds well formed,
    /// coordination on target.
    #[test]
    fn packing_invariants(params in small_params(), z in 6.0f64..16.0) {
        let p = pack(&params).unwrap();
        let n = params.n;
        prop_assert_eq!(p.positions.len(), n);
        let (lo, hi) = (p.r_mean * (1.0 - params.chi), p.r_mean * (1.0 + params.chi));
        for (x, &r) in p.positions.iter().zip(&p.radii) {
            // Projection leaves the sphere exactly on the wall at worst: allow round-off.
            prop_assert!(params.domain.depth(x) >= r - 1e-12 * p.r_mean, "sphere out of the domain");
            prop_assert!(r >= lo * (1.0 - 1e-12) && r <= hi * (1.0 + 1e-12), "radius {} outside [{}, {}]", r, lo, hi);
            prop_assert!(x.iter().all(|c| c.is_finite()));
        }
        let vol: f64 = p.radii.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
        prop_assert!((vol / params.domain.volume() - params.volume_fraction).abs() < 1e-12);
        for (x, &b) in p.positions.iter().zip(&p.boundary) {
            prop_assert_eq!(b, params.domain.depth(x) < 2.0 * p.r_mean);
        }
        let bonds = create_bonds(&p.positions, &p.radii, &p.boundary, &BondParams::sample(z)).unwrap();
        bonds.validate(n).unwrap();
        let mean = 2.0 * bonds.len() as f64 / n as f64;
        prop_assert!((mean - z).abs() <= 1.0 / n as f64 + 1e-12, "coordination {} for target {}", mean, z);
        // Over the interior: its mean is the target to within one bond end per
        // interior element, and the surface elements have fewer (so more bonds
        // are made overall only if the interior needs them: never fewer ends inside).
        let interior = p.boundary.iter().filter(|&&b| !b).count();
        if interior > 0 {
            let scoped = BondParams { coordination: z, scope: CoordinationScope::Interior };
            let ib = create_bonds(&p.positions, &p.radii, &p.boundary, &scoped).unwrap();
            ib.validate(n).unwrap();
            let c = ib.coordination(n);
            let inside: u64 = (0..n).filter(|&i| !p.boundary[i]).map(|i| c[i] as u64).sum();
            let inner_mean = inside as f64 / interior as f64;
            prop_assert!((inner_mean - z).abs() <= 2.0 / interior as f64 + 1e-12, "interior coordination {} for target {}", inner_mean, z);
            // The same cut-off rule: bonded pairs are the smallest gaps.
            for (k, &[i, j]) in ib.pairs.iter().enumerate() {
                let gap = ib.rest_length[k] - p.radii[i as usize] - p.radii[j as usize];
                prop_assert!(gap <= ib.cutoff_gap);
            }
        }
        for (k, &[i, j]) in bonds.pairs.iter().enumerate() {
            let d = (p.positions[j as usize] - p.positions[i as usize]).norm();
            prop_assert_eq!(bonds.rest_length[k], d);
            // Bonded pairs are exactly those with a gap below the cut-off.
            let gap = d - p.radii[i as usize] - p.radii[j as usize];
            prop_assert!(gap <= bonds.cutoff_gap);
        }
    }

    /// Same parameters, same packing, bit for bit.
    #[test]
    fn packing_is_deterministic(params in small_params()) {
        let a = pack(&params).unwrap();
        let b = pack(&params).unwrap();
        prop_assert_eq!(&a.positions, &b.positions);
        prop_assert_eq!(&a.radii, &b.radii);
    }
}

/// The thread count changes nothing: 1 thread and 2 threads give the same bits.
/// 5000 elements so that several parallel chunks exist.
#[test]
fn packing_independent_of_thread_count() {
    let mut params = PackingParams::new(Domain::Sphere { diameter: 1.0 }, 5000);
    params.force_tolerance = 1e-3;
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let p = pack(&params).unwrap();
            let b =
                create_bonds(&p.positions, &p.radii, &p.boundary, &BondParams::default()).unwrap();
            let r = inspect(
                &params.domain,
                &p.positions,
                &p.radii,
                &p.boundary,
                &b,
                &targets_of(&p, &dem_geometry::BondParams::default()),
            )
            .unwrap();
            (p.positions, p.radii, b, r.checks)
        })
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
    assert_eq!(one.2, two.2);
    assert_eq!(one.3, two.3);
}

/// Pairs not bonded all have a gap at or above the cut-off: the bond set is
/// exactly "gap below cut-off", not an arbitrary subset.
#[test]
fn bond_set_is_a_gap_threshold() {
    let mut params = PackingParams::new(
        Domain::Box {
            lengths: [1.0, 1.0, 1.0],
        },
        800,
    );
    params.force_tolerance = 1e-3;
    let p = pack(&params).unwrap();
    let b = create_bonds(&p.positions, &p.radii, &p.boundary, &BondParams::default()).unwrap();
    let bonded: std::collections::HashSet<[u32; 2]> = b.pairs.iter().cloned().collect();
    let n = p.positions.len();
    for i in 0..n {
        for j in i + 1..n {
            let gap = (p.positions[j] - p.positions[i]).norm() - p.radii[i] - p.radii[j];
            if !bonded.contains(&[i as u32, j as u32]) {
                assert!(
                    gap >= b.cutoff_gap,
                    "unbonded pair ({i}, {j}) has gap {gap} below the cut-off {}",
                    b.cutoff_gap
                );
            }
        }
    }
}

/// Bad parameters are refused with the key that is wrong.
#[test]
fn invalid_parameters_name_their_key() {
    let key_of = |p: &PackingParams| match p.validate() {
        Err(GeometryError::Invalid { key, .. }) => key,
        other => panic!("expected an Invalid error, got {other:?}"),
    };
    let base = PackingParams::new(Domain::Sphere { diameter: 1.0 }, 1000);
    let mut p = base.clone();
    p.chi = 1.0;
    assert_eq!(key_of(&p), "chi");
    p = base.clone();
    p.chi = -0.1;
    assert_eq!(key_of(&p), "chi");
    p = base.clone();
    p.volume_fraction = 0.8;
    assert_eq!(key_of(&p), "volume_fraction");
    p = base.clone();
    p.volume_fraction = f64::NAN;
    assert_eq!(key_of(&p), "volume_fraction");
    p = base.clone();
    p.n = 20;
    assert_eq!(key_of(&p), "n");
    p = base.clone();
    p.domain = Domain::Sphere { diameter: -1.0 };
    assert_eq!(key_of(&p), "diameter");
    p = base.clone();
    p.domain = Domain::Box {
        lengths: [1.0, 0.0, 1.0],
    };
    assert_eq!(key_of(&p), "lengths[1]");
    p = base.clone();
    p.domain = Domain::Cylinder {
        diameter: 1.0,
        height: f64::INFINITY,
    };
    assert_eq!(key_of(&p), "height");
    let err = create_bonds(&[], &[], &[], &BondParams::sample(-1.0)).unwrap_err();
    assert!(matches!(
        err,
        GeometryError::Invalid {
            key: "coordination",
            ..
        }
    ));
}
