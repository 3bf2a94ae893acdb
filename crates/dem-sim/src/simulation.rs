//! A run built from a sample and a setup: state, force field, integrator.

use dem_bonds::{BeamBonds, BeamSection, RotationMeasure};
use dem_geometry::Surface;
use dem_integrate::{
    Condition as IntegratorCondition, ConditionKind, Damping, Elements, Integrator, RotationScheme,
    StableTimeStep, stable_time_step,
};
use dem_virial::EffectiveVolume;
use nalgebra::{UnitQuaternion, Vector3};

use crate::SimError;
use crate::beams::{BeamField, bond_stiffnesses};
use crate::energy::Energies;
use crate::field::{Applied, Field, Imposed, PressureLoad, VirialStage};
use crate::loading::{Loading, PressureSchedule, ProbeKind, Share};
use crate::material::{Material, ParameterError};
use crate::sample::Sample;
use crate::stage::{Stage, StageState};

mod state;
pub use state::{QUATERNION_NORM_TOLERANCE, StatePart};

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeStep {
    /// This fraction (`0 < f <= 1`) of the stable estimate.
    Safety(f64),
    /// This `dt` (s), refused above the stable estimate.
    Given(f64),
    /// This `dt` (s), run even above the estimate (the run says so).
    Forced(f64),
}

impl Default for TimeStep {
    /// 0.8 of the stable estimate: the Lanczos limit is the limit itself to 0.5 %,
    /// and the study of error against run time found every error flat from 0.25
    /// to 1.0 and every shipped scene stable at 0.9 (docs/accuracy.md).
    fn default() -> Self {
        TimeStep::Safety(0.8)
    }
}

/// The integration settings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Solver {
    /// How the time step is chosen.
    pub time_step: TimeStep,
    /// How orientations advance.
    pub rotation: RotationScheme,
    /// How end rotations are read off the quaternions.
    pub measure: RotationMeasure,
    /// Damping (none for dynamics).
    pub damping: Damping,
    /// How the stable time step is estimated.
    pub estimate: StepEstimate,
}

/// How the stable time step is estimated, before damping and the stages'
/// stiffening.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StepEstimate {
    /// The smaller of the block Gershgorin bound and a Lanczos estimate of the
    /// mass-normalised stiffness's largest eigenvalue ([`crate::spectral_estimate`]):
    /// the limit itself to 0.5 %, 1.3 to 1.5 times the Gershgorin step on packed
    /// samples (docs/integration.md).
    #[default]
    Lanczos,
    /// The block Gershgorin bound alone: rigorous for the linearised beams, and
    /// conservative.
    Gershgorin,
}

impl StepEstimate {
    /// The name in a scene.
    pub fn name(self) -> &'static str {
        match self {
            StepEstimate::Lanczos => "lanczos",
            StepEstimate::Gershgorin => "gershgorin",
        }
    }
}

/// How the stable time step was found: [`Simulation::step_limit`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepLimit {
    /// The undamped step of the block Gershgorin bound on the pristine bonds (s).
    pub gershgorin: f64,
    /// The Lanczos estimate, when asked for.
    pub lanczos: Option<dem_integrate::SpectralEstimate>,
    /// The stages' stiffening the limit allows for.
    pub stiffening: f64,
    /// The bonds' largest eigenvalue without the contacts (1/s^2): the
    /// Lanczos estimate's upper bound or Gershgorin's, the smaller, times the
    /// stiffening.
    pub bonds: f64,
    /// What an indenter's contacts add to the highest eigenvalue (1/s^2): their
    /// stiffest, `dF/d delta = 2 E* sqrt(R delta)` at an overlap of the whole
    /// depth the schedule reaches past the first contact (with friction, 3.5
    /// times Mindlin's tangential stiffness when larger:
    /// [`IndenterContact::step_stiffness`](crate::contact::IndenterContact::step_stiffness)),
    /// on the lightest element (adding a positive semi-definite block raises
    /// the largest eigenvalue by at most its own largest); 0 without one.
    pub contact: f64,
    /// The limit with all of it and the damping (s): [`StableTimeStep::critical`].
    pub critical: f64,
}

/// The virial stress stage (Eq. 12-17), evaluated at outputs and for stages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VirialSettings {
    /// The effective volume (Eq. 13-17).
    pub volume: EffectiveVolume,
    /// `c` of Eq. 17 (used by the shape-corrected volume only).
    pub shape_correction: f64,
}

/// Everything but the sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Setup {
    /// The beams' material and the elements' density.
    pub material: Material,
    /// What loads the sample, and its initial motion.
    pub loading: Loading,
    /// The integration settings.
    pub solver: Solver,
    /// The virial stress; `None` computes and keeps nothing for it.
    pub virial: Option<VirialSettings>,
    /// The largest relative energy imbalance ([`Energies::relative_imbalance`])
    /// an output may show: beyond it the run stops as unstable. Default 0.05.
    pub energy_tolerance: f64,
    /// Stop at static equilibrium; `None`: run to the end.
    pub stop: Option<Equilibrium>,
}

/// A stop at static equilibrium: at a series row whose
/// [`unbalanced_force`](Simulation::unbalanced_force) is at most `unbalanced_force`
/// (checked at series rows only, so their cadence sets how soon it is seen).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equilibrium {
    /// The largest unbalanced force ratio, in `(0, 1)`: 1e-2 to 1e-3 for a
    /// quasi-static state, 1e-8 and below for a static answer to 1e-6.
    pub unbalanced_force: f64,
}

impl Setup {
    /// A material, unloaded, at the default safety of the stable time step, no
    /// damping, no virial.
    pub fn new(material: Material) -> Setup {
        Setup {
            material,
            loading: Loading::default(),
            solver: Solver::default(),
            virial: None,
            energy_tolerance: 0.05,
            stop: None,
        }
    }
}

/// The pressure, the volume it encloses and its change, at a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressureState {
    /// Imposed pressure (Pa).
    pub pressure: f64,
    /// Enclosed volume (m^3).
    pub volume: f64,
    /// `(V - V0) / V0`.
    pub volume_change: f64,
}

/// The indenter at a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IndenterState {
    /// Its depth along its axis from where it started (m).
    pub depth: f64,
    /// The specimen's force on it along its axis (N), positive resisting the
    /// indentation.
    pub force: f64,
    /// The elements in contact with it.
    pub contacts: usize,
    /// The projected contact area (m^2): the hull of the contact points on the
    /// plane normal to the axis
    /// ([`IndenterContact::contact_area`](crate::contact::IndenterContact::contact_area)).
    pub area: f64,
}

/// The scalar observation of a state: one row of a run's series.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// The step.
    pub step: u64,
    /// `step x dt` (s).
    pub time: f64,
    /// The energies and the balance.
    pub energies: Energies,
    /// With a pressure schedule.
    pub pressure: Option<PressureState>,
    /// Specimen and boundary numerical pressures (Pa), with the virial stage.
    pub virial: Option<(f64, f64)>,
    /// The probes' values, in the order of [`Loading::probes`] and of each
    /// probe's [`columns`](crate::Probe::columns).
    pub probes: Vec<f64>,
    /// [`Simulation::unbalanced_force`], with an equilibrium stop.
    pub unbalanced_force: Option<f64>,
    /// With an indenter.
    pub indenter: Option<IndenterState>,
}

impl Observation {
    /// The first quantity of the row that is not finite, by its series name.
    pub fn non_finite(&self) -> Option<&'static str> {
        let e = &self.energies;
        let mut values = vec![
            ("time", self.time),
            ("kinetic_energy", e.kinetic),
            ("elastic_energy", e.elastic),
            ("pressure_work", e.pressure_work),
            ("load_work", e.load_work),
            ("stage_work", e.stage_work),
            ("dissipated_energy", e.dissipated),
        ];
        if let Some(p) = &self.pressure {
            values.extend([
                ("pressure", p.pressure),
                ("volume", p.volume),
                ("volume_change", p.volume_change),
            ]);
        }
        if let Some((s, b)) = self.virial {
            values.extend([("specimen_pressure", s), ("boundary_pressure", b)]);
        }
        if let Some(i) = self.indenter {
            values.extend([("indenter_depth", i.depth), ("indenter_force", i.force)]);
        }
        if let Some(u) = self.unbalanced_force {
            values.push(("unbalanced_force", u));
        }
        if self.probes.iter().any(|v| !v.is_finite()) {
            values.push(("probe", f64::NAN));
        }
        values
            .into_iter()
            .find(|(_, v)| !v.is_finite())
            .map(|(k, _)| k)
    }
}

/// One vector per element.
pub type Loads = Vec<Vector3<f64>>;

/// Everything a run restarts from, bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The step.
    pub step: u64,
    /// Element centres (m).
    pub position: Vec<Vector3<f64>>,
    /// Velocities (m/s).
    pub velocity: Vec<Vector3<f64>>,
    /// Orientations.
    pub orientation: Vec<UnitQuaternion<f64>>,
    /// Angular velocities (rad/s).
    pub angular_velocity: Vec<Vector3<f64>>,
    /// The loads of the state, so that a resumed run needs no evaluation of it.
    pub force: Vec<Vector3<f64>>,
    /// See `force`.
    pub torque: Vec<Vector3<f64>>,
    /// `pressure_work`, `load_work`, `dissipated`, `initial`, `stage_work` of
    /// [`Energies`], and the integrator's [`Integrator::kick_gap`].
    pub energy: [f64; 6],
    /// The loads the stages added at the last step (force, torque), with a stage
    /// that adds loads.
    pub stage_loads: Option<(Loads, Loads)>,
    /// Every bond's section, when the run has stages (they may change them).
    pub sections: Option<Vec<BeamSection>>,
    /// Each stage's state, by name.
    pub stages: Vec<(String, StageState)>,
    /// An indenter under a force drive: its depth (m), where a resumed run
    /// starts its next equilibrium from, and its largest move in a step so far
    /// (m; the energy balance's allowance).
    pub indenter_drive: Option<[f64; 2]>,
    /// An indenter with friction: its contacts' tangential displacements.
    pub indenter_friction: Option<FrictionState>,
}

/// The friction at an indenter's contacts, as a restart needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct FrictionState {
    /// Each element's tangential displacement at its contact (m; 0 out of
    /// contact).
    pub tangential: Vec<Vector3<f64>>,
    /// The energy the slip dissipated so far (J).
    pub dissipated: f64,
}

/// A run: the sample, its state, the force field and the integrator. The state
/// is read through [`elements`](Self::elements) or, as flat arrays in place,
/// [`state`](Self::state); it is changed by stepping, [`restore`](Self::restore)
/// and, between runs, [`set_state`](Self::set_state).
pub struct Simulation {
    sample: Sample,
    setup: Setup,
    elements: Elements,
    pub(crate) field: Field,
    integrator: Integrator,
    stable: Option<StableTimeStep>,
    limit: Option<StepLimit>,
    /// The stages' largest [`Stage::stiffening`].
    stiffening: f64,
    condition_sizes: Vec<usize>,
    pub(crate) initial_energy: f64,
    /// [`Energies::floor`].
    energy_floor: f64,
    /// The step of the checkpoint the run was restored from.
    pub(crate) restored_at: Option<u64>,
    /// The elements of each probe.
    probe_sets: Vec<Vec<u32>>,
    /// The imposed components' kinetic energy at step 0, from the conditions.
    imposed_kinetic0: f64,
}

impl Simulation {
    /// Builds the run of `setup` on `sample`, in its initial state, with no stage.
    pub fn new(sample: Sample, setup: Setup) -> Result<Simulation, SimError> {
        Simulation::with_stages(sample, setup, Vec::new())
    }

    /// Builds the run with per-step stages, run in the order given.
    pub fn with_stages(
        sample: Sample,
        setup: Setup,
        stages: Vec<Box<dyn Stage>>,
    ) -> Result<Simulation, SimError> {
        check_setup(&setup, &stages)?;
        let n = sample.len();
        let mut elements =
            Elements::spheres(sample.positions(), sample.radii(), setup.material.density);
        apply_initial(&sample, &setup.loading, &mut elements)?;
        let mut bonds = sample.beams_in(&setup.material, &elements.orientation)?;
        bonds.measure = setup.solver.measure;
        let stiffnesses = bond_stiffnesses(&bonds);
        check_scales(&setup.material, &elements, &stiffnesses)?;
        // The stiffest the stages may make the bonds bounds the step from the start.
        let stiffening = stages.iter().map(|s| s.stiffening()).fold(1.0, f64::max);
        let indenter = setup
            .loading
            .indenter
            .clone()
            .map(|l| indenter_field(l, &elements, sample.radii()))
            .transpose()?;
        let (mut indenter, bound) = indenter.map_or((None, 0.0), |(i, k)| (Some(i), k));
        let lightest = elements.mass.iter().copied().fold(f64::INFINITY, f64::min);
        let contact = bound / lightest;
        let limit = step_limit(
            &setup.solver,
            &elements,
            &bonds,
            &stiffnesses,
            stiffening,
            contact,
        );
        let stable = limit.map(|(l, element)| StableTimeStep {
            critical: l.critical,
            element,
        });
        let limit = limit.map(|(l, _)| l);
        let dt = time_step(setup.solver.time_step, stable)?;
        if let (Some(i), Some(l)) = (indenter.as_mut(), limit) {
            // The stiffest contact the step keeps stable, bonds stiffened as
            // far as the stages may (none checked for a forced step).
            let rest = l.bonds;
            let stable = dem_integrate::stable_omega(dt, setup.solver.damping).powi(2);
            i.stable_stiffness = match setup.solver.time_step {
                TimeStep::Forced(_) => f64::INFINITY,
                _ => ((stable - rest) * lightest).max(bound),
            };
        }
        let mut integrator = Integrator::new(dt, setup.solver.rotation);
        integrator.damping = setup.solver.damping;
        let (applied, condition_sizes) = conditions(&sample, &setup.loading, &mut integrator)?;
        let pressure = setup
            .loading
            .pressure
            .as_ref()
            .map(|s| pressure_load(s, &sample))
            .transpose()?;
        // A run pays only for what it uses: the per-bond forces only for the virial
        // or a stage that reads them, the stages' loads only for one that adds some.
        let keep_bond_forces = setup.virial.is_some()
            || setup.stop.is_some()
            || stages.iter().any(|s| s.needs().bond_forces);
        let beams = BeamField::new(bonds, n, keep_bond_forces);
        let virial = setup.virial.map(|v| VirialStage {
            params: dem_virial::VirialParams {
                volume: v.volume,
                // Eq. 15's n_mean: interior elements' mean bond count.
                n_mean: dem_virial::n_mean(&beams.incidence, sample.boundary()).unwrap_or(1.0),
                shape_correction: v.shape_correction,
            },
            out: dem_virial::Virial::default(),
            at: None,
        });
        let field = Field {
            beams,
            pressure,
            indenter,
            applied,
            imposed: imposed_elements(&integrator.conditions),
            load_work: 0.0,
            virial,
            radii: sample.radii().to_vec(),
            boundary: sample.boundary().to_vec(),
            stage_loads: stages
                .iter()
                .any(|s| s.needs().adds_loads)
                .then(|| crate::field::StageLoads::new(n)),
            stages,
            stage_work: 0.0,
            dt,
            evaluated: None,
            bond_forces_current: false,
            energy_at: Some(0),
            elastic: None,
        };
        let probe_sets = probes(&sample, &setup.loading)?;
        let imposed_kinetic0 = integrator.imposed_kinetic(&elements, 0);
        let mut sim = Simulation {
            imposed_kinetic0,
            probe_sets,
            sample,
            setup,
            elements,
            field,
            integrator,
            stable,
            limit,
            stiffening,
            condition_sizes,
            initial_energy: 0.0,
            energy_floor: 0.0,
            restored_at: None,
        };
        sim.start()?;
        Ok(sim)
    }

    /// The initial loads and energies.
    fn start(&mut self) -> Result<(), SimError> {
        self.energy_floor = self
            .field
            .beams
            .bonds
            .stiffness()
            .iter()
            .map(|k| 0.5 * k.axial * (1e-9 * k.rest_length).powi(2))
            .sum();
        {
            let (el, field, it) = (&mut self.elements, &mut self.field, &self.integrator);
            rayon::scope(move |_| it.initialize(el, field))?;
        }
        self.integrator.kick_gap = self.half_kick_of_loads();
        let e = self.energies()?;
        if !(e.kinetic.is_finite() && e.elastic.is_finite() && e.half_kick.is_finite()) {
            return Err(ParameterError::new(
                "loading",
                format!(
                    "kinetic energy {:e} J, elastic energy {:e} J, half-step load energy {:e} J at step 0",
                    e.kinetic, e.elastic, e.half_kick
                ),
                "an initial state of finite energy: a pressure, force or initial speed too large for the sample",
            )
            .into());
        }
        self.initial_energy = e.kinetic - e.half_kick + e.elastic;
        Ok(())
    }

    /// The initial sample.
    pub fn sample(&self) -> &Sample {
        &self.sample
    }
    /// What the run was built with.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }
    /// The current state.
    pub fn elements(&self) -> &Elements {
        &self.elements
    }
    /// The beams, with their current sections.
    pub fn bonds(&self) -> &BeamBonds {
        &self.field.beams.bonds
    }
    /// Steps taken.
    pub fn step(&self) -> u64 {
        self.integrator.step
    }
    /// The step of the checkpoint this run was restored from, if it was.
    pub fn restored_at(&self) -> Option<u64> {
        self.restored_at
    }

    /// `step x dt` (s).
    pub fn time(&self) -> f64 {
        self.integrator.time()
    }
    /// The time step (s).
    pub fn dt(&self) -> f64 {
        self.integrator.dt
    }
    /// The integrator (its scheme, damping, kinematic conditions).
    pub fn integrator(&self) -> &Integrator {
        &self.integrator
    }
    /// The stable time step estimate (none without bonds).
    pub fn stable_time_step(&self) -> Option<StableTimeStep> {
        self.stable
    }
    /// How the stable time step was found (none without bonds).
    pub fn step_limit(&self) -> Option<StepLimit> {
        self.limit
    }
    /// The largest factor by which the stages may stiffen the bonds
    /// ([`Stage::stiffening`]): the stable estimate is the pristine bonds' over its
    /// square root.
    pub fn stiffening(&self) -> f64 {
        self.stiffening
    }
    /// Whether `dt` is above the stable estimate (only with [`TimeStep::Forced`]).
    pub fn forced(&self) -> bool {
        self.stable.is_some_and(|s| self.dt() > s.critical)
    }
    /// Element count of each condition, in order.
    pub fn condition_sizes(&self) -> &[usize] {
        &self.condition_sizes
    }
    /// The pressure surface (triangles of element ids) and its initial volume,
    /// with a pressure schedule.
    pub fn pressure_surface(&self) -> Option<(&Surface, f64)> {
        self.field
            .pressure
            .as_ref()
            .map(|p| (&p.surface, p.volume0))
    }
    /// The depth (m) at which the indenter, with one, first touches the
    /// initial specimen: a load-depth curve's depth counts from there, and a
    /// force drive starts there.
    pub fn indenter_first_contact(&self) -> Option<f64> {
        self.field.indenter.as_ref().map(|i| i.first_contact)
    }
    /// The virial parameters, with the virial stage.
    pub fn virial_params(&self) -> Option<&dem_virial::VirialParams> {
        self.field.virial.as_ref().map(|v| &v.params)
    }
    /// Bytes held by the run's arrays: the state, the integrator's per-element
    /// factors, the beams and their incidence, the buffers kept between steps.
    pub fn memory_estimate(&self) -> usize {
        use std::mem::size_of;
        let n = self.elements.len();
        let nb = self.field.beams.bonds.len();
        let per_element = 5 * size_of::<Vector3<f64>>()
            + size_of::<UnitQuaternion<f64>>()
            + 2 * size_of::<f64>()
            + 7 * size_of::<f64>()
            + size_of::<u32>();
        let per_bond = size_of::<[u32; 2]>()
            + size_of::<BeamSection>()
            + size_of::<dem_bonds::BeamStiffness>()
            + size_of::<dem_bonds::EndFrames>()
            + 2 * size_of::<u32>()
            + if self.field.beams.buffers.bond_forces.is_some() {
                size_of::<Vector3<f64>>()
            } else {
                0
            };
        let deferred = self.field.beams.incidence.deferred().len()
            * (size_of::<dem_bonds::EndLoads>() + 3 * size_of::<u32>());
        n * per_element + nb * per_bond + deferred
    }

    /// The run's first stage of type `T` (its state, typed: the densification's
    /// permanent strains), if it has one.
    ///
    /// ```
    /// use nalgebra::Vector3;
    /// let x = vec![Vector3::zeros(), Vector3::new(1e-3, 0.0, 0.0)];
    /// let sample = dem_sim::Sample::listed(x, vec![5e-4; 2], vec![[0, 1]])?;
    /// let sim = dem_sim::Simulation::new(sample, dem_sim::Setup::new(dem_sim::Material::TABLE_I))?;
    /// assert!(sim.stage::<dem_sim::Densification>().is_none(), "no stage asked for");
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn stage<T: Stage>(&self) -> Option<&T> {
        self.field.stages.iter().find_map(|s| {
            let any: &dyn std::any::Any = &**s;
            any.downcast_ref::<T>()
        })
    }

    /// Names of the stages, in order.
    pub fn stage_names(&self) -> Vec<String> {
        self.field
            .stages
            .iter()
            .map(|s| s.name().to_string())
            .collect()
    }

    /// Steps until `target`, inside the thread pool (its parallel loops then run
    /// from a worker, not handed over from this thread each time, which costs more
    /// than a small sample's whole step). `go_on(step)` is asked before each step;
    /// `Ok(true)` when `target` is reached, `Ok(false)` when `go_on` stopped it.
    pub fn advance(
        &mut self,
        target: u64,
        go_on: impl FnMut(u64) -> bool + Send,
    ) -> Result<bool, SimError> {
        // The last evaluation is where outputs come: it sums the elastic energy too.
        self.field.energy_at = Some(target);
        let (el, field, it) = (&mut self.elements, &mut self.field, &mut self.integrator);
        Ok(rayon::scope(move |_| it.advance(el, field, target, go_on))?)
    }

    /// The energies of the current state (the elastic one is a pass over the
    /// bonds).
    pub fn energies(&self) -> Result<Energies, SimError> {
        let el = &self.elements;
        let (et, er) = el.kinetic_energy();
        // The evaluation of this step summed it, unless a stage changed bonds since.
        let elastic = match self.field.elastic {
            Some((step, e, w)) if step == self.step() && w == self.field.stage_work => e,
            _ => self
                .field
                .beams
                .bonds
                .elastic_energy(&el.position, &el.orientation)?,
        };
        // The contacts with an indenter hold elastic energy too.
        let elastic = match self.field.indenter.as_ref() {
            Some(i) => elastic + i.energy(self.step(), self.time(), el, &self.field.radii),
            None => elastic,
        };
        Ok(Energies {
            kinetic: et + er,
            half_kick: self.half_kick(),
            elastic,
            pressure_work: self.field.pressure.as_ref().map_or(0.0, |p| p.work),
            // The inertial part of the reactions that ramp an imposed velocity is
            // the change of the imposed components' kinetic energy (0 otherwise).
            load_work: self.field.load_work
                + (self.integrator.imposed_kinetic(el, self.step()) - self.imposed_kinetic0),
            stage_work: self.field.stage_work,
            dissipated: self.integrator.dissipated,
            friction: (self.field.indenter.as_ref()).map_or(0.0, |i| i.friction_dissipated),
            initial: self.initial_energy,
            floor: self.energy_floor,
            allowance: self.field.indenter.as_ref().map_or(0.0, |i| {
                i.onset_allowance(self.integrator.dt, self.sample.radii())
            }),
        })
    }

    /// [`Energies::half_kick`] of the current state: formed from the loads, or
    /// with damping (which changes each kick) the integrator's sum over the kicks
    /// ([`Integrator::kick_gap`], started at the initial state's).
    fn half_kick(&self) -> f64 {
        if self.integrator.damping != Damping::None {
            return self.integrator.kick_gap;
        }
        self.half_kick_of_loads()
    }

    fn half_kick_of_loads(&self) -> f64 {
        use rayon::prelude::*;
        const CHUNK: usize = 4096;
        let el = &self.elements;
        let h2 = self.dt() * self.dt() / 8.0;
        let term = |i: usize, on: [bool; 6]| {
            let (f, t) = (el.force[i], el.torque[i]);
            let sq = |v: Vector3<f64>, at: usize| -> f64 {
                if on[at..at + 3] == [true; 3] {
                    v.norm_squared()
                } else {
                    (0..3).filter(|&c| on[at + c]).map(|c| v[c] * v[c]).sum()
                }
            };
            h2 * (sq(f, 0) / el.mass[i] + sq(t, 3) / el.inertia[i])
        };
        let parts: Vec<f64> = (0..el.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                (c * CHUNK..((c + 1) * CHUNK).min(el.len()))
                    .map(|i| term(i, [true; 6]))
                    .sum()
            })
            .collect();
        let imposed: f64 = self
            .field
            .imposed
            .iter()
            .map(|m| term(m.element as usize, m.components))
            .sum();
        parts.iter().sum::<f64>() - imposed
    }

    /// The virial stress of the current state, with the virial stage.
    pub fn virial(&mut self) -> Result<Option<&dem_virial::Virial>, SimError> {
        if self.field.virial.is_none() {
            return Ok(None);
        }
        self.field
            .refresh_bond_forces(&self.elements)
            .map_err(|message| SimError::Loads { message })?;
        self.field
            .update_virial(self.integrator.step, &self.elements.position);
        Ok(self.field.virial.as_ref().map(|v| &v.out))
    }

    /// The scalar observation of the current state.
    pub fn observe(&mut self) -> Result<Observation, SimError> {
        let energies = self.energies()?;
        let time = self.time();
        let pressure = self.field.pressure.as_ref().map(|p| {
            let volume = p.surface.volume(&self.elements.position);
            PressureState {
                pressure: p.schedule.at(time),
                volume,
                volume_change: (volume - p.volume0) / p.volume0,
            }
        });
        let boundary = self.field.boundary.clone();
        let virial = self
            .virial()?
            .map(|v| (v.specimen_pressure(), v.boundary_pressure(&boundary)));
        let probes = self.probe_values();
        let unbalanced_force = match self.setup.stop {
            Some(_) => Some(self.unbalanced_force()?),
            None => None,
        };
        Ok(Observation {
            step: self.step(),
            time,
            energies,
            pressure,
            virial,
            probes,
            unbalanced_force,
            indenter: (self.field.indenter.as_ref())
                .map(|i| i.state(&self.elements, self.sample.radii())),
        })
    }

    /// The probes' values of the current state, flattened (see
    /// [`Observation::probes`]).
    pub fn probe_values(&self) -> Vec<f64> {
        let el = &self.elements;
        let x0 = self.sample.positions();
        let mut out = Vec::new();
        for (probe, ids) in self.setup.loading.probes.iter().zip(&self.probe_sets) {
            match probe.kind {
                ProbeKind::Reaction => {
                    let f: Vector3<f64> = ids.iter().map(|&i| el.force[i as usize]).sum();
                    out.extend((-f).iter());
                }
                ProbeKind::Strain => {
                    let u = |i: usize| el.position[i] - x0[i];
                    let (e, misfit) = crate::loading::fit_strain(x0, u, ids)
                        .expect("checked at the start: four elements not in a plane");
                    out.extend([
                        e[(0, 0)],
                        e[(1, 1)],
                        e[(2, 2)],
                        e[(1, 2)],
                        e[(0, 2)],
                        e[(0, 1)],
                        misfit,
                    ]);
                }
            }
        }
        out
    }

    /// The unbalanced force ratio of the current state: the mean over elements of
    /// the norm of the net force on their free translation components, over the
    /// mean force norm of the bonds (`|F_b|`, on one end), the criterion of YADE's
    /// `unbalancedForce`. 0 at static equilibrium; about 1 in a dynamic state.
    pub fn unbalanced_force(&mut self) -> Result<f64, SimError> {
        let el = &self.elements;
        let mut free = vec![[true; 3]; el.len()];
        for m in &self.field.imposed {
            for (c, on) in free[m.element as usize].iter_mut().zip(&m.components) {
                *c &= !on;
            }
        }
        let net: f64 = el
            .force
            .iter()
            .zip(&free)
            .map(|(f, on)| {
                (0..3)
                    .filter(|&k| on[k])
                    .map(|k| f[k] * f[k])
                    .sum::<f64>()
                    .sqrt()
            })
            .sum::<f64>()
            / el.len() as f64;
        if self.field.beams.bond_forces().is_none() {
            return Err(SimError::Loads {
                message: "the unbalanced force needs the bond forces: set `Setup::stop`".into(),
            });
        }
        self.field
            .refresh_bond_forces(&self.elements)
            .map_err(|message| SimError::Loads { message })?;
        let bonds = self.field.beams.bond_forces().expect("kept");
        let mean_bond = bonds.iter().map(|f| f.norm()).sum::<f64>() / bonds.len().max(1) as f64;
        Ok(if mean_bond > 0.0 {
            net / mean_bond
        } else if net == 0.0 {
            0.0
        } else {
            f64::INFINITY
        })
    }

    /// Stops as unstable when the damping took out more energy than went in
    /// ([`Energies::created`]), or when `energies` are off balance by more than the
    /// setup's tolerance (of [`Energies::scale`]) plus their
    /// [`allowance`](Energies::allowance).
    pub fn check_balance(&self, energies: &Energies) -> Result<(), SimError> {
        if energies.created() {
            let (element, speed, spin) = self.fastest();
            return Err(SimError::EnergyCreated {
                step: self.step(),
                dissipated: energies.dissipated,
                held: energies.kinetic + energies.elastic,
                input: energies.work().abs() + energies.initial.abs(),
                element,
                speed,
                spin,
            });
        }
        let r = energies.relative_imbalance();
        let scale = energies.scale();
        if !r.is_finite()
            || (scale > 0.0
                && energies.imbalance().abs()
                    > self.setup.energy_tolerance * scale + energies.allowance)
        {
            let (element, speed, spin) = self.fastest();
            return Err(SimError::EnergyBalance {
                step: self.step(),
                relative: r,
                tolerance: self.setup.energy_tolerance,
                energies: Box::new(*energies),
                element,
                speed,
                spin,
            });
        }
        Ok(())
    }

    /// The element of the largest kinetic energy, its speed (m/s) and angular speed
    /// (rad/s): where an unstable run's energy went.
    fn fastest(&self) -> (usize, f64, f64) {
        let el = &self.elements;
        let e = |i: usize| {
            el.mass[i] * el.velocity[i].norm_squared()
                + el.inertia[i] * el.angular_velocity[i].norm_squared()
        };
        let k = (0..el.len()).fold(0, |a, i| if e(i) > e(a) { i } else { a });
        if el.is_empty() {
            return (0, 0.0, 0.0);
        }
        (k, el.velocity[k].norm(), el.angular_velocity[k].norm())
    }

    /// The restart state.
    pub fn checkpoint(&self) -> Checkpoint {
        let el = &self.elements;
        let has_stages = !self.field.stages.is_empty();
        Checkpoint {
            step: self.step(),
            position: el.position.clone(),
            velocity: el.velocity.clone(),
            orientation: el.orientation.clone(),
            angular_velocity: el.angular_velocity.clone(),
            force: el.force.clone(),
            torque: el.torque.clone(),
            energy: [
                self.field.pressure.as_ref().map_or(0.0, |p| p.work),
                self.field.load_work,
                self.integrator.dissipated,
                self.initial_energy,
                self.field.stage_work,
                self.integrator.kick_gap,
            ],
            stage_loads: self
                .field
                .stage_loads
                .as_ref()
                .map(|s| (s.force.clone(), s.torque.clone())),
            sections: has_stages.then(|| self.field.beams.bonds.sections().to_vec()),
            stages: self
                .field
                .stages
                .iter()
                .map(|s| (s.name().to_string(), s.save()))
                .collect(),
            indenter_drive: (self.field.indenter.as_ref())
                .filter(|i| i.loading.drive.is_force())
                .map(|i| [i.depth, i.fastest_move]),
            indenter_friction: (self.field.indenter.as_ref()).and_then(|i| {
                (i.tangential.as_ref()).map(|t| FrictionState {
                    tangential: t.clone(),
                    dissipated: i.friction_dissipated,
                })
            }),
        }
    }

    /// Continues from `ck` (of a run of the same sample and setup): the next steps
    /// are those the checkpointed run would have taken, bit for bit.
    pub fn restore(&mut self, ck: Checkpoint) -> Result<(), SimError> {
        let n = self.elements.len();
        let bad = |m: String| Err(SimError::Checkpoint(m));
        if [
            ck.position.len(),
            ck.velocity.len(),
            ck.orientation.len(),
            ck.angular_velocity.len(),
            ck.force.len(),
            ck.torque.len(),
        ] != [n; 6]
        {
            return bad(format!(
                "its arrays do not have one entry per element ({n})"
            ));
        }
        let names = self.stage_names();
        let saved: Vec<&str> = ck.stages.iter().map(|(n, _)| n.as_str()).collect();
        if names.iter().map(String::as_str).ne(saved.iter().copied()) {
            return bad(format!(
                "it holds the stages {saved:?}, the run has {names:?}"
            ));
        }
        match (&ck.sections, names.is_empty()) {
            (Some(s), false) if s.len() == self.field.beams.bonds.len() => {
                for (b, s) in s.iter().enumerate() {
                    self.field.beams.bonds.set_section(b, *s);
                }
            }
            (None, true) => {}
            _ => return bad("its bond sections do not match the run's bonds and stages".into()),
        }
        for (stage, (_, state)) in self.field.stages.iter_mut().zip(&ck.stages) {
            stage
                .restore(state)
                .map_err(|m| SimError::Checkpoint(format!("stage `{}`: {m}", stage.name())))?;
        }
        match (&ck.stage_loads, self.field.stage_loads.as_mut()) {
            (Some((f, t)), Some(s)) if f.len() == n && t.len() == n => {
                s.force.clone_from(f);
                s.torque.clone_from(t);
            }
            (None, None) => {}
            _ => return bad("its stage loads do not match the run's stages".into()),
        }
        let [
            pressure_work,
            load_work,
            dissipated,
            initial,
            stage_work,
            kick_gap,
        ] = ck.energy;
        // Into the arrays, not replacing them: a view of the state stays valid
        // (state::StatePart).
        let el = &mut self.elements;
        el.position.copy_from_slice(&ck.position);
        el.velocity.copy_from_slice(&ck.velocity);
        el.orientation.copy_from_slice(&ck.orientation);
        el.angular_velocity.copy_from_slice(&ck.angular_velocity);
        el.force.copy_from_slice(&ck.force);
        el.torque.copy_from_slice(&ck.torque);
        self.integrator.step = ck.step;
        self.integrator.dissipated = dissipated;
        self.integrator.kick_gap = kick_gap;
        self.initial_energy = initial;
        let time = self.integrator.time();
        let f = &mut self.field;
        f.load_work = load_work;
        f.stage_work = stage_work;
        if let Some(p) = f.pressure.as_mut() {
            p.work = pressure_work;
            p.last = (p.schedule.at(time), p.surface.membrane_volume(&el.position));
        }
        for m in f.imposed.iter_mut() {
            let i = m.element as usize;
            m.last = (el.force[i], el.torque[i]);
        }
        for a in f.applied.iter_mut() {
            a.last_factor = a.factor(time);
        }
        if let Some(i) = f.indenter.as_mut() {
            let force = i.loading.drive.is_force();
            match (ck.indenter_drive, force) {
                (Some([d, m]), true) if d.is_finite() && m.is_finite() => {
                    (i.depth, i.fastest_move) = (d, m)
                }
                (None, false) => {}
                _ => {
                    return bad(format!(
                        "its indenter's depth and move ({:?}) do not match the run's indenter (a force drive needs them, a depth drive none)",
                        ck.indenter_drive
                    ));
                }
            }
            match (ck.indenter_friction, i.tangential.as_mut()) {
                (Some(s), Some(t)) if s.tangential.len() == n && s.dissipated.is_finite() => {
                    *t = s.tangential;
                    i.friction_dissipated = s.dissipated;
                }
                (None, None) => {}
                (s, _) => {
                    return bad(format!(
                        "its indenter's friction state ({}) does not match the run's indenter (friction {} needs one entry per element, no friction none)",
                        match s {
                            Some(s) => format!("{} entries", s.tangential.len()),
                            None => "absent".into(),
                        },
                        i.loading.contact.friction()
                    ));
                }
            }
            i.settle(ck.step, time, el, &f.radii)
                .map_err(|m| SimError::Checkpoint(format!("its indenter: {m}")))?;
        }
        f.evaluated = Some(ck.step);
        self.restored_at = Some(ck.step);
        f.bond_forces_current = false;
        f.elastic = None;
        if let Some(v) = f.virial.as_mut() {
            v.at = None;
        }
        Ok(())
    }
}

/// What the setup must satisfy before anything is built.
fn check_setup(setup: &Setup, stages: &[Box<dyn Stage>]) -> Result<(), SimError> {
    setup.material.validate()?;
    if let Some(e) = setup.stop
        && !(e.unbalanced_force > 0.0 && e.unbalanced_force < 1.0)
    {
        return Err(ParameterError::new(
            "unbalanced_force",
            e.unbalanced_force,
            "a ratio in (0, 1): 1e-3 for a quasi-static state, 1e-8 for a static answer",
        )
        .into());
    }
    if setup.energy_tolerance.is_nan() || setup.energy_tolerance <= 0.0 {
        return Err(ParameterError::new(
            "energy_tolerance",
            setup.energy_tolerance,
            "a relative imbalance > 0 (0.05 by default)",
        )
        .into());
    }
    check_damping(setup.solver.damping)?;
    if let Some(v) = &setup.virial
        && !(v.shape_correction.is_finite() && v.shape_correction > 0.0)
    {
        return Err(ParameterError::new(
            "shape_correction",
            v.shape_correction,
            "a shape correction c > 0 (Eq. 17)",
        )
        .into());
    }
    if setup.virial.is_none()
        && let Some(s) = stages
            .iter()
            .find(|s| s.needs().virial || s.needs().virial_params)
    {
        return Err(SimError::Stage {
            name: s.name().to_string(),
            message: "reads the virial stress: the setup needs `virial` settings".into(),
        });
    }
    Ok(())
}

/// Refuses a material that is valid on its own but not at the sample's scale:
/// element masses, inertias (density x r^3, x r^5) and beam stiffnesses
/// (E x area / length, ...) must be normal positive numbers, and so the stable time
/// step they give. A density of 1e-300 kg/m^3 makes masses underflow to 0, a
/// stable step of 0 s and a run that cannot advance.
fn check_scales(
    m: &Material,
    el: &Elements,
    stiffnesses: &[dem_integrate::BondStiffness],
) -> Result<(), SimError> {
    let normal = |x: f64| x.is_normal() && x > 0.0;
    if let Some(i) = (0..el.len()).find(|&i| !(normal(el.mass[i]) && normal(el.inertia[i]))) {
        return Err(ParameterError::new(
            "density",
            m.density,
            format!(
                "a density that gives normal, positive element masses and inertias (element {i}: mass {:e} kg, inertia {:e} kg m^2)",
                el.mass[i], el.inertia[i]
            ),
        )
        .into());
    }
    if let Some((b, k)) = stiffnesses
        .iter()
        .enumerate()
        .find(|(_, k)| !(normal(k.axial) && normal(k.bending) && normal(k.torsion)))
    {
        return Err(ParameterError::new(
            "young",
            m.young,
            format!(
                "a Young's modulus that gives normal, positive beam stiffnesses (bond {b}: axial {:e} N/m, bending {:e} N m, torsion {:e} N m)",
                k.axial, k.bending, k.torsion
            ),
        )
        .into());
    }
    if let Some(st) = stable_time_step(&el.mass, &el.inertia, stiffnesses)
        && !normal(st.critical)
    {
        return Err(ParameterError::new(
            "density",
            format!("{:e} kg/m^3 with young = {:e} Pa", m.density, m.young),
            format!(
                "a density and a Young's modulus whose stable time step is a normal number (it is {:e} s, set by element {})",
                st.critical, st.element
            ),
        )
        .into());
    }
    Ok(())
}

/// The conditions resolved on the sample: kinematic ones go to the integrator,
/// force and torque ones to the force field; with each condition's size.
fn conditions(
    sample: &Sample,
    loading: &Loading,
    integrator: &mut Integrator,
) -> Result<(Vec<Applied>, Vec<usize>), SimError> {
    let mut applied = Vec::new();
    let mut sizes = Vec::new();
    // Per element, the condition that imposes each of its six velocity components.
    let mut holder: Vec<[Option<usize>; 6]> = vec![[None; 6]; sample.len()];
    for (k, c) in loading.conditions.iter().enumerate() {
        let selection = |message| SimError::Selection {
            what: "condition",
            index: k,
            message,
        };
        let ids = c.elements.select(sample).map_err(selection)?;
        if ids.is_empty() {
            return Err(selection(format!(
                "selects no element of the {}",
                sample.len()
            )));
        }
        let mut ic = IntegratorCondition::new(ids.clone(), c.kind).on_axes(c.axes);
        ic.ramp = c.ramp.clone();
        if let Some(problem) = ic.problem() {
            return Err(ParameterError::new(
                format!("condition[{k}]"),
                format!("{:?}", c.kind),
                problem,
            )
            .into());
        }
        check_overlap(k, &ic, &loading.conditions, &mut holder).map_err(selection)?;
        sizes.push(ids.len());
        if !c.kind.is_load() {
            if c.share != Share::Each {
                return Err(selection(format!(
                    "a total share is for forces; `{}` imposes a motion",
                    c.kind.name()
                )));
            }
            integrator.conditions.push(ic);
            continue;
        }
        let mask = |v: Vector3<f64>| Vector3::from_fn(|i, _| if c.axes[i] { v[i] } else { 0.0 });
        let (value, torque) = match c.kind {
            ConditionKind::Force(f) => (mask(f), false),
            ConditionKind::Torque(t) => (mask(t), true),
            _ => unreachable!("a load"),
        };
        let weights = match &c.share {
            Share::Each => None,
            Share::Total { .. } if torque => {
                return Err(selection(
                    "a total share is for forces (a torque on each element is a body torque)"
                        .into(),
                ));
            }
            Share::Total { about } => {
                let about = about.unwrap_or_else(|| centre_of_mass(sample));
                let x: Vec<Vector3<f64>> = ids
                    .iter()
                    .map(|&i| sample.positions()[i as usize])
                    .collect();
                Some(crate::loading::total_force_weights(&x, &value, &about).map_err(selection)?)
            }
        };
        let factor = c.ramp.as_ref().map_or(1.0, |r| r.at(0.0));
        applied.push(Applied {
            ids,
            torque,
            value,
            weights,
            ramp: c.ramp.clone(),
            last_factor: factor,
        });
    }
    Ok((applied, sizes))
}

/// The probes' sets, checked.
fn probes(sample: &Sample, loading: &Loading) -> Result<Vec<Vec<u32>>, SimError> {
    let mut names = std::collections::BTreeSet::new();
    loading
        .probes
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let selection = |message| SimError::Selection {
                what: "probe",
                index: k,
                message,
            };
            if !names.insert(p.name.as_str()) || p.name.is_empty() {
                return Err(selection(format!(
                    "name {:?}: each probe needs a name of its own",
                    p.name
                )));
            }
            let ids = p.elements.select(sample).map_err(selection)?;
            if ids.is_empty() {
                return Err(selection("selects no element".into()));
            }
            if p.kind == ProbeKind::Strain {
                let x = sample.positions();
                let u = |_: usize| Vector3::zeros();
                if crate::loading::fit_strain(x, u, &ids).is_none() {
                    return Err(selection(format!(
                        "a strain fit needs at least four elements not in a plane; the set has {}",
                        ids.len()
                    )));
                }
            }
            Ok(ids)
        })
        .collect()
}

/// The centre of mass of the sample's elements (uniform density).
fn centre_of_mass(sample: &Sample) -> Vector3<f64> {
    let (mut m, mut mx) = (0.0, Vector3::zeros());
    for (x, r) in sample.positions().iter().zip(sample.radii()) {
        let v = r * r * r;
        m += v;
        mx += x * v;
    }
    mx / m
}

/// The rule of overlapping conditions: one condition at most imposes each velocity
/// component of an element (`fixed` all six, a velocity or displacement the
/// translation on its axes, an angular velocity the rotation on its axes), since a
/// second one would silently win; and a force (torque) component on an element
/// whose translation (rotation) component is imposed would do nothing, so it is
/// refused too. Loads on free components add up.
fn check_overlap(
    k: usize,
    c: &IntegratorCondition,
    all: &[crate::loading::Condition],
    holder: &mut [[Option<usize>; 6]],
) -> Result<(), String> {
    let imposes = c.imposed_components();
    let loads: [bool; 6] = match c.kind {
        ConditionKind::Force(_) => std::array::from_fn(|d| d < 3 && c.axes[d]),
        ConditionKind::Torque(_) => std::array::from_fn(|d| d >= 3 && c.axes[d - 3]),
        _ => [false; 6],
    };
    const DOF: [&str; 6] = [
        "x translation",
        "y translation",
        "z translation",
        "x rotation",
        "y rotation",
        "z rotation",
    ];
    for &i in &c.elements {
        for d in (0..6).filter(|&d| imposes[d] || loads[d]) {
            if let Some(h) = holder[i as usize][d] {
                let verdict = if imposes[d] {
                    "two conditions may not impose the same motion"
                } else {
                    "a load on an element whose motion is imposed does nothing"
                };
                return Err(format!(
                    "element {i}: its {} is already imposed by condition {h} ({}); {verdict}",
                    DOF[d],
                    all[h].kind.name()
                ));
            }
        }
        for d in (0..6).filter(|&d| imposes[d]) {
            holder[i as usize][d] = Some(k);
        }
    }
    Ok(())
}

/// The stable step: the estimate's highest frequency, raised by the stages'
/// stiffening, through the damping's stability bound
/// ([`dem_integrate::damped_critical`]); with the element of the stiffest Gershgorin
/// row.
fn step_limit(
    solver: &Solver,
    el: &Elements,
    bonds: &BeamBonds,
    stiffnesses: &[dem_integrate::BondStiffness],
    stiffening: f64,
    contact: f64,
) -> Option<(StepLimit, usize)> {
    let g = stable_time_step(&el.mass, &el.inertia, stiffnesses)?;
    let lanczos = match solver.estimate {
        StepEstimate::Lanczos => crate::beams::spectral_estimate(bonds, el),
        StepEstimate::Gershgorin => None,
    };
    let lambda = bonds_eigenvalue(g.critical, lanczos, stiffening);
    let critical = dem_integrate::damped_critical((lambda + contact).sqrt(), solver.damping);
    Some((
        StepLimit {
            gershgorin: g.critical,
            lanczos,
            stiffening,
            bonds: lambda,
            contact,
            critical,
        },
        g.element,
    ))
}

fn time_step(t: TimeStep, stable: Option<StableTimeStep>) -> Result<f64, SimError> {
    let (dt, checked) = match t {
        TimeStep::Safety(f) => {
            if !(f > 0.0 && f <= 1.0) {
                return Err(ParameterError::new(
                    "safety",
                    f,
                    "0 < safety <= 1 (the fraction of the stable time step estimate)",
                )
                .into());
            }
            let st = stable.ok_or(SimError::NoStableTimeStep)?;
            return Ok(f * st.critical);
        }
        TimeStep::Given(dt) => (dt, true),
        TimeStep::Forced(dt) => (dt, false),
    };
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ParameterError::new("dt", dt, "a time step > 0 (s)").into());
    }
    if let (true, Some(st)) = (checked, stable)
        && dt > st.critical
    {
        // The bound is rigorous for linear beams: a margin is the user's choice.
        return Err(SimError::TimeStep(dem_integrate::TimeStepRefused {
            dt,
            limit: st.critical,
            safety: 1.0,
            critical: st.critical,
            element: st.element,
        }));
    }
    Ok(dt)
}

fn check_damping(d: Damping) -> Result<(), SimError> {
    match d {
        Damping::LocalNonViscous { coefficient } if !(0.0..1.0).contains(&coefficient) => Err(
            ParameterError::new("damping_coefficient", coefficient, "0 <= coefficient < 1").into(),
        ),
        Damping::Viscous { rate } if !(rate.is_finite() && rate > 0.0) => {
            Err(ParameterError::new("damping_rate", rate, "a rate > 0 (1/s)").into())
        }
        _ => Ok(()),
    }
}

/// The elements whose motion a kinematic condition imposes, ascending, with the
/// components imposed.
fn imposed_elements(conditions: &[IntegratorCondition]) -> Vec<Imposed> {
    let mut by: std::collections::BTreeMap<u32, Imposed> = Default::default();
    for c in conditions {
        let on = c.imposed_components();
        if !on.iter().any(|&b| b) {
            continue;
        }
        for &e in &c.elements {
            let m = by.entry(e).or_insert(Imposed {
                element: e,
                components: [false; 6],
                last: (Vector3::zeros(), Vector3::zeros()),
            });
            for (m, &o) in m.components.iter_mut().zip(&on) {
                *m |= o;
            }
        }
    }
    by.into_values().collect()
}

/// The largest eigenvalue without the contacts (1/s^2) of the Gershgorin step
/// `gershgorin` (s) and the Lanczos estimate, the bonds stiffened as far as
/// the stages may (`stiffening`).
fn bonds_eigenvalue(
    gershgorin: f64,
    lanczos: Option<dem_integrate::SpectralEstimate>,
    stiffening: f64,
) -> f64 {
    let bound = (2.0 / gershgorin).powi(2);
    lanczos.map_or(bound, |s| s.upper().min(bound)) * stiffening
}

/// The indenter of `loading` on `elements`, refused when its placement is wrong:
/// an axis or tip that is not finite (or no axis), a tip inside the specimen at
/// the start, no element within its reach at its deepest (a depth drive) or on
/// its path (a force drive). It holds the depth of its first contact and, for
/// the time step, the stiffest contact it can make ([`StepLimit::contact`],
/// N/m), returned beside it.
fn indenter_field(
    loading: crate::loading::IndenterLoading,
    elements: &Elements,
    radii: &[f64],
) -> Result<(crate::field::IndenterField, f64), SimError> {
    use crate::loading::IndenterDrive;
    let bad = |key: &str, value: String, allowed: &str| {
        SimError::Parameter(ParameterError::new(key, value, allowed))
    };
    let show = |v: &Vector3<f64>| format!("[{}, {}, {}]", v.x, v.y, v.z);
    if !(loading.axis.iter().all(|c| c.is_finite()) && loading.axis.norm() > 0.0) {
        return Err(bad(
            "indenter.axis",
            show(&loading.axis),
            "a finite, non-zero vector",
        ));
    }
    if !loading.tip.iter().all(|c| c.is_finite()) {
        return Err(bad(
            "indenter.tip",
            show(&loading.tip),
            "a finite position (m)",
        ));
    }
    if !(loading.margin.is_finite() && loading.margin >= 0.0) {
        return Err(bad(
            "indenter.margin",
            loading.margin.to_string(),
            "a finite length >= 0 (m; 0: the largest element radius)",
        ));
    }
    let schedule = loading.drive.schedule().points();
    if schedule[0][1] != 0.0 || schedule.iter().any(|p| p[1] < 0.0) {
        let name = loading.drive.name();
        return Err(bad(
            &format!("indenter.{name}"),
            format!("{schedule:?}"),
            &format!(
                "a schedule of {name} from 0 at the start and never negative (the indenter cannot pull)"
            ),
        ));
    }
    let axis = loading.axis.normalize();
    let (tip, c) = (loading.tip, &loading.contact);
    let start = crate::contact::Pose::along(tip, axis);
    if let Some(&i) = c.near(&start, &elements.position, radii, 0.0).first() {
        return Err(bad(
            "indenter.tip",
            show(&tip),
            &format!("a tip outside the specimen at the start: element {i} overlaps the indenter"),
        ));
    }
    let largest = radii.iter().copied().fold(0.0, f64::max);
    let peak = loading.drive.peak();
    let (first, stiffest) = match &loading.drive {
        IndenterDrive::Depth(_) => {
            let deepest = crate::contact::Pose::along(tip - axis * peak, axis);
            if let Some((i, gap)) = c.nearest(&deepest, &elements.position, radii)
                && gap > 0.0
            {
                return Err(bad(
                    "indenter.depth",
                    peak.to_string(),
                    &format!(
                        "a depth at which the indenter reaches an element: at its deepest, the nearest (element {i}) is {gap:.3e} m from it"
                    ),
                ));
            }
            let first =
                (c.first_contact(tip, axis, peak, &elements.position, radii)).unwrap_or(peak);
            // No element overlaps more than the depth past the first contact.
            (first, c.step_stiffness(largest, peak - first))
        }
        IndenterDrive::Force(_) => {
            // Past this depth the tip is beyond every element.
            let through = (elements.position.iter().zip(radii))
                .map(|(x, r)| (tip - x).dot(&axis) + r)
                .fold(0.0, f64::max);
            let Some(first) = c.first_contact(tip, axis, through, &elements.position, radii) else {
                return Err(bad(
                    "indenter.axis",
                    show(&loading.axis),
                    &format!(
                        "an axis along which the indenter from its tip {} meets an element: it passes them all",
                        show(&tip)
                    ),
                ));
            };
            // One contact carries at most the whole force over its share of
            // the axis, less what its friction may take from that share when
            // it pulls the indenter in (as it does on unloading).
            let share = c.least_axial_share();
            let limit = share / (1.0 - share * share).sqrt();
            let hold = share - c.friction() * (1.0 - share * share).sqrt();
            if hold <= 0.0 {
                return Err(bad(
                    "indenter.friction",
                    c.friction().to_string(),
                    &format!(
                        "a coefficient below {limit:.4} for this indenter under a force drive (the tangent of its steepest surface's angle to the axis): at more, the friction there could hold it against any push, and no contact's force would be bounded by the schedule's"
                    ),
                ));
            }
            let most = peak / hold;
            (first, c.step_stiffness(largest, c.overlap(largest, most)))
        }
    };
    Ok((
        crate::field::IndenterField::new(loading, radii, first),
        stiffest,
    ))
}

fn pressure_load(schedule: &PressureSchedule, sample: &Sample) -> Result<PressureLoad, SimError> {
    let surface = sample
        .surface()
        .map_err(|e| SimError::Surface(e.to_string()))?;
    let volume0 = surface.volume(sample.positions());
    Ok(PressureLoad {
        schedule: schedule.clone(),
        surface,
        membrane: Default::default(),
        volume0,
        last: (0.0, volume0),
        work: 0.0,
    })
}

fn apply_initial(sample: &Sample, loading: &Loading, el: &mut Elements) -> Result<(), SimError> {
    for (k, m) in loading.initial.iter().enumerate() {
        let ids = m
            .elements
            .select(sample)
            .map_err(|message| SimError::Selection {
                what: "initial motion",
                index: k,
                message,
            })?;
        let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        if m.velocity.is_some_and(|v| !finite(&v))
            || m.angular_velocity.is_some_and(|v| !finite(&v))
            || m.orientation
                .is_some_and(|q| !q.coords.iter().all(|c| c.is_finite()))
        {
            return Err(ParameterError::new(
                "initial",
                format!("{m:?}"),
                "finite velocities and orientations",
            )
            .into());
        }
        for i in ids {
            let i = i as usize;
            if let Some(v) = m.velocity {
                el.velocity[i] = v;
            }
            if let Some(w) = m.angular_velocity {
                el.angular_velocity[i] = w;
            }
            if let Some(q) = m.orientation {
                el.orientation[i] = q;
            }
            // The kinetic energy must be a number: 1e300 m/s squares to infinity.
            let kinetic = el.mass[i] * el.velocity[i].norm_squared()
                + el.inertia[i] * el.angular_velocity[i].norm_squared();
            if !kinetic.is_finite() {
                return Err(SimError::Selection {
                    what: "initial motion",
                    index: k,
                    message: format!(
                        "element {i}: the kinetic energy of velocity {:?} m/s and angular velocity {:?} rad/s overflows; expected speeds whose squares are finite",
                        el.velocity[i].as_slice(),
                        el.angular_velocity[i].as_slice()
                    ),
                });
            }
        }
    }
    Ok(())
}
