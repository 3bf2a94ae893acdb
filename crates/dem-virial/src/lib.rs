//! Per-element virial stress and effective volumes (docs/model.md section 4; Jebahi,
//! Dau, Iordanoff, Guin, IJNME 112:1909-1925, 2017, Eq. 12-17): the bridge from the
//! bond forces of a discrete sample to a continuum stress in each element.
//!
//! Eq. 12, symmetrized:
//!
//! ```text
//! sigma_i = 1/(2 Omega_i) sum_j 1/2 (l_ij (x) f_ij + f_ij (x) l_ij),   P_i = -tr(sigma_i)/3
//! ```
//!
//! with `l_ij = p_j - p_i` and `f_ij` the force on `i` through its bond to `j`
//! (whatever the bond carries: beam force, and later the densification correction).
//! `Omega_i` is one of four effective volumes ([`EffectiveVolume`]).
//!
//! ```
//! use dem_bonds::BeamBonds;
//! use dem_virial::{EffectiveVolume, Virial, VirialParams, compute};
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! // Two elements 1 mm apart along x, their bond in tension: 10 N on element 0
//! // towards element 1.
//! let x = [Vector3::zeros(), Vector3::new(1e-3, 0.0, 0.0)];
//! let (r, q) = ([0.5e-3; 2], [UnitQuaternion::identity(); 2]);
//! let bonds = BeamBonds::with_material(&[[0, 1]], &[1e-3], &r, 0.6, 129e9, 0.3, &x, &q).unwrap();
//! let params = VirialParams { volume: EffectiveVolume::Constant, n_mean: 1.0, shape_correction: 1.0 };
//! let mut out = Virial::default();
//! let f = Vector3::new(10.0, 0.0, 0.0);
//! compute(&params, &bonds.incidence(2), &bonds.pairs, &x, &r, &|_| f, &mut out);
//! // sigma_xx = l f / (2 Omega), Omega = 4/3 pi r^3 (Eq. 12, 13); P = -tr/3 < 0 in tension.
//! let omega = 4.0 / 3.0 * std::f64::consts::PI * r[0].powi(3);
//! assert!((out.stress[0][0] - 1e-3 * 10.0 / (2.0 * omega)).abs() < 1e-9 * out.stress[0][0]);
//! assert!(out.pressure[0] < 0.0);
//! ```
//!
//! The run-level composition (bond forces of the current state, the virial at
//! outputs and for stages) is `dem-sim`'s; `crates/dem-virial/tests/lattice.rs`
//! checks Eq. 12 against the stress of a homogeneously strained lattice.

#![warn(missing_docs)]

use dem_bonds::set::Incidence;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// The effective volume of an element (model.md section 4). The paper compares the
/// four; [`EffectiveVolume::ShapeCorrected`] is the default, the only one whose
/// specimen pressure matches the imposed pressure (docs/virial.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EffectiveVolume {
    /// Eq. 13: `4/3 pi r_i^3`, the sphere itself.
    Constant,
    /// Eq. 14: `4/3 pi r_v^3` with `r_v` half the mean current bond length of `i`.
    Variable,
    /// Eq. 15: Eq. 14 times `n_i / n_mean`, `n_mean` the mean bond count of interior
    /// elements: an element with fewer bonds (at the surface) gets a smaller volume.
    BoundaryCorrected,
    /// Eq. 17: Eq. 15 times the shape correction `c`, one constant for the sample.
    #[default]
    ShapeCorrected,
}

impl EffectiveVolume {
    /// Every volume, in the paper's order.
    pub const ALL: [EffectiveVolume; 4] = [
        EffectiveVolume::Constant,
        EffectiveVolume::Variable,
        EffectiveVolume::BoundaryCorrected,
        EffectiveVolume::ShapeCorrected,
    ];

    /// The name used in scenes and files.
    pub fn name(self) -> &'static str {
        match self {
            EffectiveVolume::Constant => "constant",
            EffectiveVolume::Variable => "variable",
            EffectiveVolume::BoundaryCorrected => "boundary_corrected",
            EffectiveVolume::ShapeCorrected => "shape_corrected",
        }
    }

    /// The paper's equation.
    pub fn equation(self) -> &'static str {
        match self {
            EffectiveVolume::Constant => "Eq. 13",
            EffectiveVolume::Variable => "Eq. 14",
            EffectiveVolume::BoundaryCorrected => "Eq. 15",
            EffectiveVolume::ShapeCorrected => "Eq. 17",
        }
    }
}

/// How the stress is computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VirialParams {
    /// Which effective volume.
    pub volume: EffectiveVolume,
    /// `n_mean` of Eq. 15 (see [`n_mean`]).
    pub n_mean: f64,
    /// `c` of Eq. 17 (used by [`EffectiveVolume::ShapeCorrected`] only).
    pub shape_correction: f64,
}

/// The mean bond count of the interior elements (`boundary[i]` false), or of all
/// elements when none is interior; `None` without elements.
pub fn n_mean(incidence: &Incidence, boundary: &[bool]) -> Option<f64> {
    let interior: Vec<usize> = (0..incidence.len()).filter(|&i| !boundary[i]).collect();
    let set: Vec<usize> = if interior.is_empty() {
        (0..incidence.len()).collect()
    } else {
        interior
    };
    (!set.is_empty())
        .then(|| set.iter().map(|&i| incidence.count(i)).sum::<usize>() as f64 / set.len() as f64)
}

/// One element's bond sum: `W = sum_j l_ij (x) f_ij` (not symmetrized), the sum of
/// the bond lengths `sum_j |l_ij|`, and the bond count. `force_on_end1(b)` is the force
/// bond `b` exerts on its end 1 (`pairs[b][0]`); end 2 receives its opposite.
pub fn bond_sum(
    i: usize,
    incidence: &Incidence,
    pairs: &[[u32; 2]],
    positions: &[Vector3<f64>],
    force_on_end1: &impl Fn(usize) -> Vector3<f64>,
) -> (Matrix3<f64>, f64, usize) {
    let mut w = Matrix3::zeros();
    let mut lengths = 0.0;
    let mut n = 0;
    for (b, first) in incidence.of(i) {
        let [a, c] = pairs[b];
        let (j, f) = if first {
            (c as usize, force_on_end1(b))
        } else {
            (a as usize, -force_on_end1(b))
        };
        let l = positions[j] - positions[i];
        w += l * f.transpose();
        lengths += l.norm();
        n += 1;
    }
    (w, lengths, n)
}

/// The pressure `P_i = -tr(sigma_i)/3 = -sum_j l_ij . f_ij / (6 Omega_i)` (Eq. 12) of
/// an element of radius `r` from its sums over its bonds: `sum_j l_ij . f_ij`, `sum_j
/// |l_ij|` and the bond count (the trace of [`bond_sum`], a third of its work).
pub fn pressure_of(params: &VirialParams, r: f64, (work, lengths, n): (f64, f64, usize)) -> f64 {
    -work / (6.0 * effective_volume(params, r, lengths, n))
}

/// Voigt order of a symmetric tensor: `xx, yy, zz, yz, xz, xy`.
pub type Voigt = [f64; 6];

fn voigt(s: &Matrix3<f64>) -> Voigt {
    [
        s[(0, 0)],
        s[(1, 1)],
        s[(2, 2)],
        s[(1, 2)],
        s[(0, 2)],
        s[(0, 1)],
    ]
}

/// The per-element results.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Virial {
    /// Symmetrized stress (Pa), Voigt order.
    pub stress: Vec<Voigt>,
    /// `P_i = -tr(sigma_i)/3` (Pa, positive in compression).
    pub pressure: Vec<f64>,
    /// The effective volume `Omega_i` used (m^3).
    pub volume: Vec<f64>,
}

impl Virial {
    /// "Specimen numerical pressure": the mean of `P_i` over all elements.
    pub fn specimen_pressure(&self) -> f64 {
        mean(self.pressure.iter().copied())
    }

    /// "Boundary numerical pressure": the mean of `P_i` over the boundary elements.
    pub fn boundary_pressure(&self, boundary: &[bool]) -> f64 {
        mean(
            self.pressure
                .iter()
                .zip(boundary)
                .filter(|(_, b)| **b)
                .map(|(p, _)| *p),
        )
    }
}

/// In element order, so that it does not depend on the thread count.
fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// The effective volume of an element of radius `r` with `n` bonds of total current
/// length `lengths` (Eq. 13-17).
pub fn effective_volume(params: &VirialParams, r: f64, lengths: f64, n: usize) -> f64 {
    let ball = |a: f64| 4.0 / 3.0 * std::f64::consts::PI * a * a * a;
    if n == 0 {
        // No bond, no stress: any positive volume gives zero; keep the sphere's.
        return ball(r);
    }
    let variable = || ball(0.5 * lengths / n as f64);
    match params.volume {
        EffectiveVolume::Constant => ball(r),
        EffectiveVolume::Variable => variable(),
        EffectiveVolume::BoundaryCorrected => variable() * n as f64 / params.n_mean,
        EffectiveVolume::ShapeCorrected => {
            variable() * n as f64 / params.n_mean * params.shape_correction
        }
    }
}

/// Elements per parallel task (fixed: results do not depend on the thread count).
const CHUNK: usize = 2048;

/// The virial stress of every element (Eq. 12) into `out`.
pub fn compute(
    params: &VirialParams,
    incidence: &Incidence,
    pairs: &[[u32; 2]],
    positions: &[Vector3<f64>],
    radii: &[f64],
    force_on_end1: &(impl Fn(usize) -> Vector3<f64> + Sync),
    out: &mut Virial,
) {
    let n = positions.len();
    out.stress.resize(n, [0.0; 6]);
    out.pressure.resize(n, 0.0);
    out.volume.resize(n, 0.0);
    out.stress
        .par_chunks_mut(CHUNK)
        .zip(out.pressure.par_chunks_mut(CHUNK))
        .zip(out.volume.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, ((stress, pressure), volume))| {
            for k in 0..stress.len() {
                let i = c * CHUNK + k;
                let (w, lengths, count) = bond_sum(i, incidence, pairs, positions, force_on_end1);
                let omega = effective_volume(params, radii[i], lengths, count);
                let sigma = (w + w.transpose()) * (0.25 / omega);
                stress[k] = voigt(&sigma);
                pressure[k] = -sigma.trace() / 3.0;
                volume[k] = omega;
            }
        });
}
