//! The beams of a sample as a force field, with the caches their loads need: the
//! one adapter between `dem-bonds` and `dem-integrate`, for drivers, tests and
//! benches that step beams alone.

use dem_bonds::{BeamBonds, BeamSection, BondError, Incidence, LoadBuffers, linear_loads};
use dem_integrate::{BondStiffness, Elements, ForceField, SpectralEstimate, lanczos_largest};
use nalgebra::Vector3;

/// Beams and their incidence (kept in step with them: the pairs cannot change),
/// with the buffers of the fused load pass kept between evaluations.
pub struct BeamField {
    pub(crate) bonds: BeamBonds,
    pub(crate) incidence: Incidence,
    pub(crate) buffers: LoadBuffers,
}

impl BeamField {
    /// The field of `bonds` between `n` elements; `bond_forces` keeps every bond's
    /// force on end 1 after each evaluation ([`LoadBuffers::bond_forces`]).
    pub fn new(bonds: BeamBonds, n: usize, bond_forces: bool) -> BeamField {
        let incidence = bonds.incidence(n);
        BeamField {
            bonds,
            incidence,
            buffers: if bond_forces {
                LoadBuffers::with_bond_forces()
            } else {
                LoadBuffers::default()
            },
        }
    }

    /// The beams.
    pub fn bonds(&self) -> &BeamBonds {
        &self.bonds
    }

    /// Which bonds touch each element.
    pub fn incidence(&self) -> &Incidence {
        &self.incidence
    }

    /// Every bond's force on end 1 at the last evaluation, when kept.
    pub fn bond_forces(&self) -> Option<&[Vector3<f64>]> {
        self.buffers.bond_forces.as_deref()
    }

    /// Changes bond `b`'s section.
    pub fn set_section(&mut self, b: usize, section: BeamSection) {
        self.bonds.set_section(b, section);
    }

    /// The beams' elastic energy in the state `el` (J).
    pub fn elastic_energy(&self, el: &Elements) -> Result<f64, BondError> {
        self.bonds.elastic_energy(&el.position, &el.orientation)
    }

    /// Every beam's stiffnesses in the integrator's terms, for the stable step.
    pub fn stiffnesses(&self) -> Vec<BondStiffness> {
        bond_stiffnesses(&self.bonds)
    }

    /// The beams' loads on every element of `el`, overwriting `force` and `torque`.
    pub fn element_loads(
        &mut self,
        el: &Elements,
        force: &mut [Vector3<f64>],
        torque: &mut [Vector3<f64>],
    ) -> Result<(), BondError> {
        self.bonds.element_loads(
            &self.incidence,
            &el.position,
            &el.orientation,
            &mut self.buffers,
            force,
            torque,
        )
    }
}

impl ForceField for BeamField {
    fn loads(
        &mut self,
        _step: u64,
        _time: f64,
        el: &Elements,
        force: &mut [Vector3<f64>],
        torque: &mut [Vector3<f64>],
    ) -> Result<(), dem_integrate::LoadError> {
        Ok(self.element_loads(el, force, torque)?)
    }
}

/// Every beam's stiffnesses in the integrator's terms, for the stable step.
pub fn bond_stiffnesses(bonds: &BeamBonds) -> Vec<BondStiffness> {
    bonds
        .pairs
        .iter()
        .zip(bonds.stiffness())
        .map(|(&[i, j], k)| BondStiffness {
            i,
            j,
            axial: k.axial,
            bending: k.bending,
            torsion: k.torsion,
            length: k.rest_length,
        })
        .collect()
}

/// Lanczos stops when the residual is this fraction of the Ritz value: the step is
/// then within half of it (0.5 %) of the limit, on the safe side.
pub const SPECTRAL_TOLERANCE: f64 = 1e-2;

/// Lanczos products at most; packed spheres of 300 to 20 000 elements converge in
/// 11 to 22 (docs/integration.md).
pub const SPECTRAL_STEPS: usize = 120;

/// The largest eigenvalue of the beams' mass-normalised stiffness `M^-1/2 K M^-1/2`
/// (translations and rotations of every element, linearised at the state `el`,
/// [`dem_bonds::linear_loads`]), by Lanczos: the square of the highest angular
/// frequency, from which the stable time step is `2 / w`. All degrees of freedom
/// count: holding some (supports, imposed motions) can only lower it. `None`
/// without bonds.
pub fn spectral_estimate(bonds: &BeamBonds, el: &Elements) -> Option<SpectralEstimate> {
    if bonds.is_empty() {
        return None;
    }
    let n = el.len();
    let scale: Vec<[f64; 2]> = (0..n)
        .map(|e| [el.mass[e].sqrt().recip(), el.inertia[e].sqrt().recip()])
        .collect();
    let directions: Vec<Vector3<f64>> = bonds
        .pairs
        .iter()
        .map(|&[i, j]| (el.position[j as usize] - el.position[i as usize]).normalize())
        .collect();
    let block = |v: &[f64], e: usize, r: usize| {
        let s = scale[e][r];
        let o = 6 * e + 3 * r;
        Vector3::new(v[o] * s, v[o + 1] * s, v[o + 2] * s)
    };
    lanczos_largest(6 * n, SPECTRAL_TOLERANCE, SPECTRAL_STEPS, |x, y| {
        y.iter_mut().for_each(|v| *v = 0.0);
        for ((&[i, j], k), d) in bonds.pairs.iter().zip(bonds.stiffness()).zip(&directions) {
            let (i, j) = (i as usize, j as usize);
            let loads = linear_loads(
                k,
                d,
                &[
                    block(x, i, 0),
                    block(x, i, 1),
                    block(x, j, 0),
                    block(x, j, 1),
                ],
            );
            for (q, (e, r)) in [(i, 0), (i, 1), (j, 0), (j, 1)].into_iter().enumerate() {
                let s = scale[e][r];
                let o = 6 * e + 3 * r;
                for c in 0..3 {
                    y[o + c] += loads[q][c] * s;
                }
            }
        }
    })
}
