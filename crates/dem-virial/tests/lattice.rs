//! The virial stress of a regular lattice under a uniform strain against its exact
//! continuum stress; symmetry; the pressure the symmetrization leaves unchanged; the
//! four effective volumes.

use dem_bonds::{BeamBonds, BeamLoads};
use dem_virial::{
    EffectiveVolume, Virial, VirialParams, bond_sum, compute, effective_volume, n_mean,
};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

const A: f64 = 1e-3; // lattice spacing (m)
const R: f64 = 0.5e-3; // element radius: touching spheres
const E: f64 = 70e9;
const M: usize = 6; // elements per edge

/// A simple cubic lattice of M^3 elements with nearest-neighbour beams.
fn lattice() -> (Vec<Vector3<f64>>, BeamBonds) {
    let id = |x: usize, y: usize, z: usize| (x + M * (y + M * z)) as u32;
    let mut p = Vec::new();
    let mut pairs = Vec::new();
    for z in 0..M {
        for y in 0..M {
            for x in 0..M {
                p.push(Vector3::new(x as f64, y as f64, z as f64) * A);
                if x + 1 < M {
                    pairs.push([id(x, y, z), id(x + 1, y, z)]);
                }
                if y + 1 < M {
                    pairs.push([id(x, y, z), id(x, y + 1, z)]);
                }
                if z + 1 < M {
                    pairs.push([id(x, y, z), id(x, y, z + 1)]);
                }
            }
        }
    }
    let rest: Vec<f64> = pairs.iter().map(|_| A).collect();
    let q = vec![UnitQuaternion::identity(); p.len()];
    let radii = vec![R; p.len()];
    let bonds = BeamBonds::with_material(&pairs, &rest, &radii, 0.6, E, 0.3, &p, &q).unwrap();
    (p, bonds)
}

fn interior(p: &Vector3<f64>) -> bool {
    (0..3).all(|k| p[k] > 0.5 * A && p[k] < (M as f64 - 1.5) * A)
}

/// Loads, then the virial with the given volume; the interior elements' mask.
fn virial(
    x: &[Vector3<f64>],
    bonds: &BeamBonds,
    volume: EffectiveVolume,
) -> (Virial, Vec<BeamLoads>, Vec<bool>) {
    let q = vec![UnitQuaternion::identity(); x.len()];
    let mut loads = Vec::new();
    bonds.compute(x, &q, &mut loads).unwrap();
    let inc = bonds.incidence(x.len());
    let boundary: Vec<bool> = x.iter().map(|p| !interior(p)).collect();
    let params = VirialParams {
        volume,
        n_mean: n_mean(&inc, &boundary).unwrap(),
        shape_correction: 1.25,
    };
    let mut out = Virial::default();
    let radii = vec![R; x.len()];
    compute(
        &params,
        &inc,
        &bonds.pairs,
        x,
        &radii,
        &|b| loads[b].f1,
        &mut out,
    );
    (out, loads, boundary)
}

#[test]
fn a_uniformly_strained_lattice_has_its_exact_continuum_stress() {
    let (x0, bonds) = lattice();
    let eps = [2e-5, -1e-5, 0.5e-5];
    let x: Vec<Vector3<f64>> = x0
        .iter()
        .map(|p| {
            Vector3::new(
                p.x * (1.0 + eps[0]),
                p.y * (1.0 + eps[1]),
                p.z * (1.0 + eps[2]),
            )
        })
        .collect();
    let (v, _, boundary) = virial(&x, &bonds, EffectiveVolume::Constant);
    // Exact: each bond along axis k carries E S eps_k (axial only: no rotation), over
    // the current cross-section of its cell; the Cauchy stress is diagonal,
    // sigma_kk = E S eps_k / (a^2 (1 + eps_m)(1 + eps_n)). The virial with a volume
    // Omega equals it times (cell volume / Omega): Eq. 13's sphere is pi/6 of the
    // undeformed cell.
    let s = std::f64::consts::PI * (0.6 * R).powi(2);
    let cell = A.powi(3) * (1.0 + eps[0]) * (1.0 + eps[1]) * (1.0 + eps[2]);
    let omega = 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let mut checked = 0;
    for i in (0..x.len()).filter(|&i| !boundary[i]) {
        let st = v.stress[i];
        for k in 0..3 {
            let (m, n) = ((k + 1) % 3, (k + 2) % 3);
            let exact = E * s * eps[k] / (A * A * (1.0 + eps[m]) * (1.0 + eps[n]));
            let got = st[k] * omega / cell;
            // Round-off on strains of 1e-5 in positions of 1e-3: 1e-9 relative.
            assert!(
                (got - exact).abs() < 1e-9 * exact.abs(),
                "element {i}, {k}: {got} vs {exact}"
            );
        }
        for k in 3..6 {
            assert!(st[k].abs() < 1e-9 * st[0].abs(), "shear {k}: {}", st[k]);
        }
        let p_exact = -(st[0] + st[1] + st[2]) / 3.0;
        assert_eq!(v.pressure[i], p_exact);
        checked += 1;
    }
    assert_eq!(checked, (M - 2).pow(3));
}

#[test]
fn a_sheared_lattice_gives_a_symmetric_stress_with_the_pressure_of_the_raw_sum() {
    let (x0, bonds) = lattice();
    let gamma = 1e-5;
    // u = gamma y e_x, no rotation: each y-bond is a clamped-clamped beam offset by
    // gamma a, with shear force 12 E I (gamma a) / a^3 (to first order in gamma),
    // pulling each element along its neighbours' displacement.
    let x: Vec<Vector3<f64>> = x0
        .iter()
        .map(|p| p + Vector3::x() * (gamma * p.y))
        .collect();
    let (v, loads, boundary) = virial(&x, &bonds, EffectiveVolume::Constant);
    let inc = bonds.incidence(x.len());
    let inertia = std::f64::consts::PI * (0.6 * R).powi(4) / 4.0;
    let f = 12.0 * E * inertia * gamma / (A * A);
    let omega = 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    for i in (0..x.len()).filter(|&i| !boundary[i]) {
        let (w, _, n) = bond_sum(i, &inc, &bonds.pairs, &x, &|b| loads[b].f1);
        assert_eq!(n, 6);
        // The raw sum is not symmetric: only the y-bonds' l_y f_x term, 2 a F...
        assert!(
            (w[(1, 0)] - 2.0 * A * f).abs() < 1e-4 * A * f,
            "{}",
            w[(1, 0)]
        );
        assert!(w[(0, 1)].abs() < 1e-3 * A * f);
        // ... the stress is its symmetric part over 2 Omega: sigma_xy = a F / (2 Omega).
        let st = v.stress[i];
        let expected = A * f / (2.0 * omega);
        assert!(
            (st[5] - expected).abs() < 1e-4 * expected.abs(),
            "{} vs {expected}",
            st[5]
        );
        let sigma = Matrix3::new(
            st[0], st[5], st[4], st[5], st[1], st[3], st[4], st[3], st[2],
        );
        assert_eq!(sigma, sigma.transpose());
        // Symmetrizing keeps the trace: the pressure is the raw sum's.
        let p_raw = -w.trace() / (2.0 * omega) / 3.0;
        assert!((v.pressure[i] - p_raw).abs() <= 1e-12 * p_raw.abs().max(1e-30 * f));
    }
}

#[test]
fn the_four_effective_volumes_follow_eq_13_to_17() {
    let (x0, bonds) = lattice();
    // Uniform expansion by 1 %: half the mean bond length is 0.505 a.
    let x: Vec<Vector3<f64>> = x0.iter().map(|p| p * 1.01).collect();
    let inc = bonds.incidence(x.len());
    let boundary: Vec<bool> = x0.iter().map(|p| !interior(p)).collect();
    let nm = n_mean(&inc, &boundary).unwrap();
    assert_eq!(nm, 6.0);
    let ball = |a: f64| 4.0 / 3.0 * std::f64::consts::PI * a.powi(3);
    let c = 1.25;
    for volume in EffectiveVolume::ALL {
        let params = VirialParams {
            volume,
            n_mean: nm,
            shape_correction: c,
        };
        for i in [0usize, 1, M + 1, M * M + M + 1] {
            let (_, lengths, n) = bond_sum(i, &inc, &bonds.pairs, &x, &|_| Vector3::zeros());
            let got = effective_volume(&params, R, lengths, n);
            let rv = 0.505 * A;
            let expected = match volume {
                EffectiveVolume::Constant => ball(R),
                EffectiveVolume::Variable => ball(rv),
                EffectiveVolume::BoundaryCorrected => ball(rv) * n as f64 / 6.0,
                EffectiveVolume::ShapeCorrected => ball(rv) * n as f64 / 6.0 * c,
            };
            assert!(
                (got - expected).abs() < 1e-12 * expected,
                "{volume:?} element {i}"
            );
        }
    }
    // A corner has 3 bonds: Eq. 15 halves its volume.
    let (_, lengths, n) = bond_sum(0, &inc, &bonds.pairs, &x, &|_| Vector3::zeros());
    assert_eq!(n, 3);
    let p15 = VirialParams {
        volume: EffectiveVolume::BoundaryCorrected,
        n_mean: nm,
        shape_correction: 1.0,
    };
    let p14 = VirialParams {
        volume: EffectiveVolume::Variable,
        ..p15
    };
    let ratio = effective_volume(&p15, R, lengths, n) / effective_volume(&p14, R, lengths, n);
    assert!((ratio - 0.5).abs() < 1e-15);
}
