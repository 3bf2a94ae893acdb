//! The uniaxial test of calibration: the simple cubic lattice's exact moduli, the
//! linearity of the test, and the isotropy of a packed box.

use dem_geometry::{BondParams, Domain, PackingParams};
use dem_sim::uniaxial::{Uniaxial, UniaxialTest};
use dem_sim::{Material, Sample};
use nalgebra::Vector3;

/// A simple cubic lattice of `k x k x m` elements of radius `r` touching, bonded to
/// their six neighbours: the box domain it fills has sides `2 r k`, `2 r k`, `2 r m`.
fn cubic(k: usize, m: usize, r: f64) -> (Sample, Domain) {
    let id = |i: usize, j: usize, l: usize| (i + k * (j + k * l)) as u32;
    let mut x = Vec::new();
    for l in 0..m {
        for j in 0..k {
            for i in 0..k {
                // Centred on the origin, like the domain it fills.
                let c = Vector3::new(i as f64, j as f64, l as f64)
                    - Vector3::new(k as f64 - 1.0, k as f64 - 1.0, m as f64 - 1.0) / 2.0;
                x.push(c * 2.0 * r);
            }
        }
    }
    let mut pairs = Vec::new();
    for l in 0..m {
        for j in 0..k {
            for i in 0..k {
                if i + 1 < k {
                    pairs.push([id(i, j, l), id(i + 1, j, l)]);
                }
                if j + 1 < k {
                    pairs.push([id(i, j, l), id(i, j + 1, l)]);
                }
                if l + 1 < m {
                    pairs.push([id(i, j, l), id(i, j, l + 1)]);
                }
            }
        }
    }
    let n = x.len();
    let s = Sample::listed(x, vec![r; n], pairs).unwrap();
    let lengths = [2.0 * r * k as f64, 2.0 * r * k as f64, 2.0 * r * m as f64];
    (s, Domain::Box { lengths })
}

#[test]
fn a_simple_cubic_lattice_has_its_exact_moduli() {
    // Along a lattice axis only the axial beams work: E_M = E_mu S / (2 r)^2 =
    // E_mu pi r_tilde^2 / 4, and nothing couples the stretch across: nu_M = 0.
    let r = 0.5e-3;
    let (sample, domain) = cubic(4, 9, r);
    // A lattice has no skin to make up for: its outer columns carry their cells
    // exactly (the skin's factor is for random packings, whose outer half diameter
    // misses the oblique bonds beyond).
    let m = Material {
        skin: 1.0,
        ..Material::TABLE_I
    };
    let test = UniaxialTest::of_domain(&domain, 2).unwrap();
    let got = Uniaxial::new(&sample, &test)
        .unwrap()
        .run(&sample, &m)
        .unwrap();
    let want = m.young * std::f64::consts::PI * m.r_tilde * m.r_tilde / 4.0;
    // Both readings: the whole section and the core inside a skin of one diameter
    // (its 2 x 2 inner columns) carry the same stress.
    for reading in [&got.nominal, &got.bulk] {
        assert!(
            (reading.young - want).abs() < 1e-9 * want,
            "E_M {:e}, exact {want:e}",
            reading.young
        );
        assert!(reading.poisson.abs() < 1e-9, "nu_M {:e}", reading.poisson);
        assert!(
            reading.fit_residual < 1e-9,
            "the field is affine: {:e}",
            reading.fit_residual
        );
    }
    assert_eq!(got.bulk.elements * 4, got.nominal.elements);
    assert!(got.support_reaction < 1e-9);
    assert!(got.section_balance.abs() < 1e-9);
}

fn packed_box(n: usize, seed: u64) -> (Sample, Domain) {
    let domain = Domain::Box {
        lengths: [0.01, 0.01, 0.01],
    };
    let mut p = PackingParams::new(domain, n);
    p.force_tolerance = 1e-3;
    p.seed = seed;
    (Sample::pack(&p, &BondParams::default()).unwrap(), domain)
}

#[test]
fn the_moduli_scale_with_the_beams_and_are_isotropic() {
    let (sample, domain) = packed_box(1500, 11);
    let m = Material::TABLE_I;
    let mut e = Vec::new();
    let mut nu = Vec::new();
    for axis in 0..3 {
        let test = UniaxialTest::of_domain(&domain, axis).unwrap();
        let t = Uniaxial::new(&sample, &test).unwrap();
        let a = t.run(&sample, &m).unwrap();
        // Linear: E_M proportional to E_mu, nu_M independent of it (to round-off),
        // and the lateral supports react nothing.
        let b = t
            .run(
                &sample,
                &Material {
                    young: 3.0 * m.young,
                    ..m
                },
            )
            .unwrap();
        for (ra, rb) in [(&a.bulk, &b.bulk), (&a.nominal, &b.nominal)] {
            assert!((rb.young - 3.0 * ra.young).abs() < 1e-9 * ra.young);
            assert!((rb.poisson - ra.poisson).abs() < 1e-9);
        }
        assert!(
            a.support_reaction < 1e-6,
            "supports react {:e}",
            a.support_reaction
        );
        // The force through the mid-plane is the end reaction (equilibrium).
        assert!(a.section_balance.abs() < 1e-9, "{:e}", a.section_balance);
        // The same imposed strain twice as large: the same moduli.
        let t2 = Uniaxial::new(
            &sample,
            &UniaxialTest {
                strain: 2e-4,
                ..test
            },
        )
        .unwrap();
        let c = t2.run(&sample, &m).unwrap();
        assert!((c.bulk.young - a.bulk.young).abs() < 1e-9 * a.bulk.young);
        e.push(a.nominal.young);
        nu.push(a.nominal.poisson);
    }
    // A random packing is isotropic to its sampling scatter: at 1500 elements, the
    // three axes agree within 5 % in E_M and 0.03 in nu_M; the moduli are those of a
    // solid (0 < nu_M < 0.5).
    let mean = e.iter().sum::<f64>() / 3.0;
    for (k, (&ek, &nk)) in e.iter().zip(&nu).enumerate() {
        assert!(
            (ek - mean).abs() < 0.05 * mean,
            "axis {k}: E_M {ek:e} against the mean {mean:e}"
        );
        assert!(nk > 0.0 && nk < 0.5, "axis {k}: nu_M {nk}");
    }
    let nu_mean = nu.iter().sum::<f64>() / 3.0;
    assert!(nu.iter().all(|n| (n - nu_mean).abs() < 0.03), "{nu:?}");
}

#[test]
fn tests_a_sample_cannot_make_are_refused() {
    let (sample, domain) = packed_box(300, 2);
    assert!(UniaxialTest::of_domain(&Domain::Sphere { diameter: 0.01 }, 2).is_err());
    assert!(
        UniaxialTest::of_domain(
            &Domain::Cylinder {
                diameter: 0.01,
                height: 0.02
            },
            0
        )
        .is_err()
    );
    assert!(UniaxialTest::of_domain(&domain, 3).is_err());
    let test = UniaxialTest::of_domain(&domain, 2).unwrap();
    for bad in [
        UniaxialTest {
            strain: 0.0,
            ..test.clone()
        },
        UniaxialTest {
            gauge: 0.0,
            ..test.clone()
        },
        UniaxialTest {
            domain: Domain::Box {
                lengths: [0.01, 0.01, -1.0],
            },
            ..test.clone()
        },
        UniaxialTest {
            end_layer: Some(f64::NAN),
            ..test.clone()
        },
        // End layers that meet: no gap to measure in.
        UniaxialTest {
            end_layer: Some(0.006),
            ..test.clone()
        },
    ] {
        assert!(Uniaxial::new(&sample, &bad).is_err(), "{bad:?} accepted");
    }
}

#[test]
fn a_sweep_of_r_tilde_is_the_single_runs_and_monotone() {
    // Thicker beams: a stiffer network (E_M / E_mu grows) whose bending resists
    // the lateral contraction more (nu_M falls); each point of the parallel sweep is
    // the single run's, bit for bit (one thread per solve).
    let domain = Domain::Box {
        lengths: [0.01, 0.01, 0.02],
    };
    let mut p = PackingParams::new(domain, 1200);
    p.force_tolerance = 1e-3;
    let bonds = BondParams {
        scope: dem_geometry::CoordinationScope::Interior,
        ..BondParams::default()
    };
    let sample = Sample::pack(&p, &bonds).unwrap();
    let t = Uniaxial::new(&sample, &UniaxialTest::of_domain(&domain, 2).unwrap()).unwrap();
    let materials: Vec<Material> = [0.2, 0.4, 0.6, 0.8, 1.0]
        .iter()
        .map(|&r_tilde| Material {
            r_tilde,
            ..Material::TABLE_I
        })
        .collect();
    let sweep = t.sweep(&sample, &materials).unwrap();
    for (m, r) in materials.iter().zip(&sweep) {
        assert_eq!(r, &t.run(&sample, m).unwrap());
    }
    for w in sweep.windows(2) {
        assert!(
            w[1].bulk.young > w[0].bulk.young && w[1].bulk.poisson < w[0].bulk.poisson,
            "{:?}",
            (
                w[0].bulk.young,
                w[0].bulk.poisson,
                w[1].bulk.young,
                w[1].bulk.poisson
            )
        );
    }
}

#[test]
fn the_explicit_damped_run_of_the_test_reaches_the_static_answer() {
    use dem_sim::{Cadences, Damping, Equilibrium, Setup, Simulation};
    // The same test, integrated in time from rest with local damping until the
    // unbalanced force is 1e-7 of the mean bond force, against the linear static
    // solve. At a strain of 1e-7 the beams' nonlinearity is of that order, and
    // the rounding of the positions sets a floor of about 3e-8 on the unbalanced
    // force; the readings must agree to 1e-6 (measured: 1.9e-8 in E_M, 5e-9 in
    // nu_M, after 5 800 steps).
    let (sample, domain) = packed_box(1000, 5);
    let m = Material::TABLE_I;
    let mut test = UniaxialTest::of_domain(&domain, 2).unwrap();
    test.strain = 1e-7;
    let t = Uniaxial::new(&sample, &test).unwrap();
    let statics = t.run(&sample, &m).unwrap();
    let mut setup = Setup::new(m);
    setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    setup.loading = t.explicit_loading(2e-6).unwrap();
    setup.stop = Some(Equilibrium {
        unbalanced_force: 1e-7,
    });
    let mut sim = Simulation::new(sample.clone(), setup).unwrap();
    let cadences = Cadences {
        frame: u64::MAX,
        series: 200,
        checkpoint: u64::MAX,
    };
    let end = dem_sim::run(&mut sim, 60_000, cadences, &mut dem_sim::Discard, |_| true).unwrap();
    assert!(end.equilibrium, "no equilibrium in {} steps", end.step);
    let row = end.last.unwrap();
    let [young, poisson, core_poisson] = t.explicit_reading(&row.probes);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(rel(young, statics.nominal.young) < 1e-6);
    assert!(rel(poisson, statics.nominal.poisson) < 1e-6);
    assert!(rel(core_poisson, statics.bulk.poisson) < 1e-6);
}

/// The skin: on a random packing, the bonds joining two surface elements take
/// `Material::skin` times the modulus (and no other bond does), and with the
/// default 1.5 the nominal reading of a box in tension is its bulk one within 2 %,
/// where without it the skin carries 5-8 % less (docs/calibration.md).
#[test]
fn the_skin_makes_the_nominal_reading_the_bulk_one() {
    let (sample, domain) = packed_box(4000, 5);
    let surface = sample.surface_elements();
    let plain = sample.sections(&Material {
        skin: 1.0,
        ..Material::TABLE_I
    });
    let skinned = sample.sections(&Material::TABLE_I);
    let mut skin_bonds = 0;
    for (b, &[i, j]) in sample.pairs().iter().enumerate() {
        let ratio = skinned[b].young / plain[b].young;
        if surface[i as usize] && surface[j as usize] {
            assert_eq!(ratio, dem_sim::SKIN, "bond {b}");
            skin_bonds += 1;
        } else {
            assert_eq!(ratio, 1.0, "bond {b}");
        }
        assert_eq!(skinned[b].radius, plain[b].radius);
    }
    assert!(skin_bonds > sample.bonds() / 20, "{skin_bonds} skin bonds");
    let test = Uniaxial::new(&sample, &UniaxialTest::of_domain(&domain, 2).unwrap()).unwrap();
    let gap = |m: &Material| {
        let r = test.run(&sample, m).unwrap();
        r.nominal.young / r.bulk.young - 1.0
    };
    let (without, with) = (
        gap(&Material {
            skin: 1.0,
            ..Material::TABLE_I
        }),
        gap(&Material::TABLE_I),
    );
    eprintln!("nominal over bulk: {without:+.4} without the skin, {with:+.4} with it");
    assert!(without < -0.03, "{without}");
    assert!(with.abs() < 0.02, "{with}");
}
