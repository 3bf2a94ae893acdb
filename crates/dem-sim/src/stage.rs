//! The per-step stage seam: code that runs once per step, after the step's beam
//! loads, reads them (and the virial stress), and may change the bonds.
//!
//! A stage runs from step 1 on, exactly once per step: the initial state is not a
//! step, and a resumed run restarts from its checkpoint without evaluating the
//! checkpoint's step again. Everything a stage changes must be restorable: the
//! bonds' sections are in every checkpoint of a run with stages, and the stage's
//! own state is what [`Stage::save`] returns.

use dem_bonds::{BeamBonds, BeamSection};
use dem_integrate::Elements;
use nalgebra::Vector3;

/// What a stage reads, asked once when the run is built, so that a run pays only
/// for what its stages use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Needs {
    /// Every bond's force on its end 1 (24 bytes a bond).
    pub bond_forces: bool,
    /// The per-element virial stress of the step (needs the virial stage in the
    /// setup, and implies the bond forces).
    pub virial: bool,
    /// The virial settings (effective volume, `n_mean`, `c`), for a stage that
    /// forms its own pressures from the bond forces (needs the virial stage in the
    /// setup).
    pub virial_params: bool,
    /// Whether the stage adds loads ([`StageContext::force`]): their work is then
    /// summed in the energy balance (48 bytes an element more).
    pub adds_loads: bool,
}

/// A stage's state, as named arrays of numbers (per element, per bond, or any
/// length): what a checkpoint stores for it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageState {
    /// `(name, values)`.
    pub arrays: Vec<(String, Vec<f64>)>,
}

impl StageState {
    /// The array named `name`.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.arrays
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }
}

/// The bonds as a stage may change them: sections (modulus, radius, rest length),
/// never the pairs, so that the run's incidence cache stays valid. Each change is
/// weighed: the change of the beam's elastic energy at the step's state is the
/// stage's work, which the energy balance counts.
pub struct BondsMut<'a> {
    pub(crate) bonds: &'a mut BeamBonds,
    pub(crate) elements: &'a Elements,
    pub(crate) work: &'a mut f64,
}

impl BondsMut<'_> {
    /// Bonded pairs `[i, j]`.
    pub fn pairs(&self) -> &[[u32; 2]] {
        &self.bonds.pairs
    }
    /// Each bond's section.
    pub fn sections(&self) -> &[BeamSection] {
        self.bonds.sections()
    }
    /// Changes bond `b`'s section.
    pub fn set_section(&mut self, b: usize, section: BeamSection) {
        let (x, q) = (&self.elements.position, &self.elements.orientation);
        let before = self.bonds.bond_energy(b, x, q).unwrap_or(0.0);
        self.bonds.set_section(b, section);
        *self.work += self.bonds.bond_energy(b, x, q).unwrap_or(0.0) - before;
    }
    /// Changes, in parallel, the sections `f` returns `Some` for
    /// ([`BeamBonds::update_sections`]); returns how many changed.
    pub fn update_sections(
        &mut self,
        f: impl Fn(usize, &BeamSection) -> Option<BeamSection> + Sync,
    ) -> usize {
        let el = self.elements;
        let (changed, work) = self
            .bonds
            .update_sections_at(&el.position, &el.orientation, f);
        *self.work += work;
        changed
    }
    /// Changes the sections of the listed bonds (ascending, each once) to what
    /// `f` gives ([`BeamBonds::update_listed_at`]): only they are visited.
    pub fn update_listed(
        &mut self,
        bonds: &[u32],
        f: impl Fn(usize, &BeamSection) -> BeamSection + Sync,
    ) {
        let el = self.elements;
        *self.work += self
            .bonds
            .update_listed_at(&el.position, &el.orientation, bonds, f);
    }
    /// Bond count.
    pub fn len(&self) -> usize {
        self.bonds.len()
    }
    /// Whether there are no bonds.
    pub fn is_empty(&self) -> bool {
        self.bonds.is_empty()
    }
}

/// What a stage sees at a step.
pub struct StageContext<'a> {
    /// The step being taken.
    pub step: u64,
    /// `step x dt` (s).
    pub time: f64,
    /// The step's state (positions, half-kicked velocities, orientations).
    pub elements: &'a Elements,
    /// The bonds, to change their sections.
    pub bonds: BondsMut<'a>,
    /// Every bond's force on end 1 at this state, when [`Needs::bond_forces`].
    pub bond_forces: Option<&'a [Vector3<f64>]>,
    /// The virial stress of this state, when [`Needs::virial`].
    pub virial: Option<&'a dem_virial::Virial>,
    /// The virial parameters, when [`Needs::virial_params`].
    pub virial_params: Option<&'a dem_virial::VirialParams>,
    /// Which bonds touch each element.
    pub incidence: &'a dem_bonds::set::Incidence,
    /// The loads of the step so far (beams); a stage may add to them (a correction
    /// force keeps Newton's third law if it adds opposite forces at both ends).
    pub force: &'a mut [Vector3<f64>],
    /// See `force`.
    pub torque: &'a mut [Vector3<f64>],
}

/// What a stage's failure is: any error, boxed so that an implementation returns
/// its own with `?`; the run stops with it as [`SimError::Stage`](crate::SimError::Stage)
/// or as an instability naming the stage.
pub type StageError = Box<dyn std::error::Error + Send + Sync>;

/// A per-step stage: densification, or any model that changes the bonds during
/// a run. Bond changes made at step `k` act from step `k + 1`'s loads on. A run's
/// stage is reached by its type with [`Simulation::stage`](crate::Simulation::stage).
pub trait Stage: Send + Sync + std::any::Any {
    /// A name for errors and files (letters, digits and `_`).
    fn name(&self) -> &str;
    /// What the stage reads; by default nothing.
    fn needs(&self) -> Needs {
        Needs::default()
    }
    /// The largest factor by which the stage may raise a bond's stiffness over the
    /// run (1: it never stiffens them). The run's stable time step is the estimate
    /// of the pristine bonds over its square root, so that the step stays stable
    /// as the bonds stiffen, without re-estimating it mid-run.
    fn stiffening(&self) -> f64 {
        1.0
    }
    /// Runs once at each step.
    fn apply(&mut self, cx: StageContext<'_>) -> Result<(), StageError>;
    /// The stage's own state for a checkpoint; by default none.
    fn save(&self) -> StageState {
        StageState::default()
    }
    /// Takes back a state [`save`](Self::save) gave.
    fn restore(&mut self, state: &StageState) -> Result<(), StageError> {
        if state.arrays.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "the stage `{}` keeps no state, but the checkpoint has some",
                self.name()
            )
            .into())
        }
    }
}
