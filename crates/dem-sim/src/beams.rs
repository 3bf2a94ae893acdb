//! The beams of a sample as a force field, with the caches their loads need: the
//! one adapter between `dem-bonds` and `dem-integrate`, for drivers, tests and
//! benches that step beams alone.

use dem_bonds::{BeamBonds, BeamSection, BondError, Incidence, LoadBuffers};
use dem_integrate::{BondStiffness, Elements, ForceField};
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
    ) -> Result<(), String> {
        self.element_loads(el, force, torque)
            .map_err(|e| e.to_string())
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
