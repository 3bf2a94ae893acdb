//! A scene, checked and resolved: the library's types, each with where the scene
//! wrote it, so that an error found later (when the sample exists) can say so.

use std::path::PathBuf;

use dem_geometry::{BondParams, PackingParams};
use dem_sim::{Damping, PressureSchedule, RotationMeasure, RotationScheme, Selector, TimeStep};

use crate::origin::Origin;
use crate::packing_config::ResolvedPacking;

/// Per-element fields a frame can hold (the run file's).
pub use dem_io::FrameField as Field;
pub use dem_sim::Material;

/// Where the elements come from, resolved.
#[derive(Debug, Clone)]
pub enum DomainSource {
    /// Generated, as `dem pack` does.
    Packing {
        /// The packer's parameters.
        params: PackingParams,
        /// The bond creation's.
        bonds: BondParams,
        /// Where each came from, to explain the packer's errors.
        resolved: Box<ResolvedPacking>,
    },
    /// A `dem pack` output.
    File(PathBuf),
    /// Listed in the scene.
    Explicit {
        /// Centres (m).
        positions: Vec<[f64; 3]>,
        /// Radii (m).
        radii: Vec<f64>,
        /// Bonded pairs.
        pairs: Vec<[u32; 2]>,
    },
}

/// A pressure schedule and where `loading.pressure` was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// The checked schedule.
    pub schedule: PressureSchedule,
    /// Where it was written.
    pub origin: Origin,
}

/// A condition on a set, and where it was written.
#[derive(Debug, Clone)]
pub struct ConditionPlan {
    /// The set.
    pub selector: Selector,
    /// What it imposes (the integrator's vocabulary).
    pub kind: dem_integrate::ConditionKind,
    /// The components imposed.
    pub axes: [bool; 3],
    /// Its factor against time.
    pub ramp: Option<dem_integrate::Ramp>,
    /// How a force is shared.
    pub share: dem_sim::Share,
    /// `loading.conditions[k]`.
    pub key: String,
    /// Where it was written.
    pub origin: Origin,
}

/// A probe, and where it was written.
#[derive(Debug, Clone)]
pub struct ProbePlan {
    /// The probe.
    pub probe: dem_sim::Probe,
    /// `loading.probes[k]`.
    pub key: String,
    /// Where it was written.
    pub origin: Origin,
}

/// An initial motion of a set, and where it was written.
#[derive(Debug, Clone)]
pub struct InitialPlan {
    /// The motion.
    pub motion: dem_sim::InitialMotion,
    /// `loading.initial[k]`.
    pub key: String,
    /// Where it was written.
    pub origin: Origin,
}

/// The indenter, and where its keys were written.
#[derive(Debug, Clone)]
pub struct IndenterPlan {
    /// The loading it becomes.
    pub loading: dem_sim::IndenterLoading,
    /// `loading.indenter[0]`.
    pub key: String,
    /// Where the table was written.
    pub origin: Origin,
    /// Where `tip`, `axis`, `depth` and `margin` were written (the library's
    /// refusals of the placement name them).
    pub keys: Vec<(&'static str, Origin)>,
}

impl IndenterPlan {
    /// Where `name` (`tip`, `depth`, ...) was written; the table's place for a
    /// key left to its default.
    pub fn origin_of(&self, name: &str) -> &Origin {
        self.keys
            .iter()
            .find(|(k, _)| *k == name)
            .map_or(&self.origin, |(_, o)| o)
    }
}

/// When the run ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    /// After this simulated time (s).
    Duration(f64),
    /// After this many steps.
    Steps(u64),
}

/// The solver settings.
#[derive(Debug, Clone)]
pub struct SolverPlan {
    /// How the time step is chosen (a forced one with `force_dt`).
    pub time_step: TimeStep,
    /// Where `dt` or `safety` was written.
    pub time_step_origin: Origin,
    /// How orientations advance.
    pub rotation: RotationScheme,
    /// How end rotations are read off the quaternions.
    pub measure: RotationMeasure,
    /// How the stable time step is estimated.
    pub estimate: dem_sim::StepEstimate,
    /// Damping.
    pub damping: Damping,
    /// When the run ends.
    pub end: End,
    /// Where `duration` or `steps` was written.
    pub end_origin: Origin,
    /// `solver.threads`.
    pub threads: Option<usize>,
    /// `solver.energy_tolerance`.
    pub energy_tolerance: f64,
    /// `solver.stop_unbalanced_force`.
    pub stop: Option<dem_sim::Equilibrium>,
}

/// Output cadence: how many frames, or every how many steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cadence {
    /// This many over the run.
    Count(u64),
    /// Every this many steps.
    Every(u64),
}

impl Cadence {
    /// Steps between outputs for a run of `steps` steps (at least 1).
    pub fn every(self, steps: u64) -> u64 {
        match self {
            Cadence::Every(k) => k,
            Cadence::Count(n) => steps.div_ceil(n.max(1)).max(1),
        }
    }
}

/// The virial stage, resolved.
#[derive(Debug, Clone)]
pub struct VirialPlan {
    /// The effective volume.
    pub volume: dem_virial::EffectiveVolume,
    /// `c` given in the scene and where; `None`: the shipped calibration of the
    /// packing's scope at the sample's boundary fraction.
    pub shape_correction: Option<(f64, Origin)>,
    /// The coordination scope of the domain's packing (which shipped table).
    pub scope: dem_geometry::CoordinationScope,
    /// Where the `[virial]` table is.
    pub origin: Origin,
}

/// The densification stage, resolved.
#[derive(Debug, Clone)]
pub struct DensificationPlan {
    /// The law each element follows.
    pub law: dem_densify::ReferenceLaw,
    /// Its material file.
    pub law_path: PathBuf,
    /// That file's text as read (the run file keeps it).
    pub law_text: String,
    /// How its answer is returned into the bonds.
    pub reading: dem_densify::Reading,
    /// Which pressure and strain of an element the law reads.
    pub local: dem_densify::LocalState,
    /// The rest-length reading's cadence (steps).
    pub every: u64,
    /// The pressure ratio the law's pressures are read through, and its source;
    /// `None`: the interior's, computed for the sample
    /// ([`crate::build::pressure_ratio`]).
    pub pressure_ratio: Option<(dem_densify::PressureRatio, String)>,
    /// The pressure ratio's file, when the scene names one.
    pub pressure_ratio_file: Option<PathBuf>,
    /// The element count the pressure ratio's file says it was measured on, and
    /// where: the sample must have as many.
    pub pressure_ratio_elements: Option<(u64, Origin)>,
    /// The densified glass's bond parameters (Eq. 7, 24), and where its Poisson's
    /// ratio leaves the calibrated range; `None`: constant properties.
    pub properties: Option<(dem_densify::PropertyTable, Option<dem_sim::PoissonClamp>)>,
    /// Where the table was written.
    pub origin: Origin,
}

/// What is written, and when.
#[derive(Debug, Clone)]
pub struct OutputPlan {
    /// The run file.
    pub file: PathBuf,
    /// Frame cadence.
    pub frames: Cadence,
    /// Series cadence.
    pub series: Cadence,
    /// Checkpoint cadence (steps); `None`: with the frames.
    pub checkpoint: Option<u64>,
    /// The fields of each frame.
    pub fields: Vec<Field>,
}

/// A scene, checked and resolved: everything needed to build and run it.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file.
    pub path: PathBuf,
    /// Its text (stored in the run file).
    pub text: String,
    /// Where the elements come from.
    pub domain: DomainSource,
    /// Where listed elements' bonds (or the `[domain]` table) were written.
    pub domain_origin: Origin,
    /// The packing's targets of a domain file (volume fraction, polydispersity,
    /// coordination and its scope): kept in the run file, so that a resume reads
    /// them there when the domain file is gone.
    pub domain_targets: Option<dem_geometry::checks::Targets>,
    /// The material.
    pub material: Material,
    /// Where the `[material]` table was written.
    pub material_origin: Origin,
    /// Where `young` and `r_tilde` came from: "given", or the calibration and targets.
    pub material_source: String,
    /// The macroscopic targets `[young_macro (Pa), poisson_macro]` the material
    /// was read from a calibration at; `None` when `young` and `r_tilde` were given.
    pub material_targets: Option<[f64; 2]>,
    /// The calibration file the targets went through, when the scene names one.
    pub calibration_file: Option<PathBuf>,
    /// The pressure schedule.
    pub pressure: Option<Schedule>,
    /// The conditions, in order.
    pub conditions: Vec<ConditionPlan>,
    /// The probes, in order.
    pub probes: Vec<ProbePlan>,
    /// The initial motions, in order.
    pub initial: Vec<InitialPlan>,
    /// The indenter.
    pub indenter: Option<IndenterPlan>,
    /// The solver.
    pub solver: SolverPlan,
    /// The virial stage.
    pub virial: Option<VirialPlan>,
    /// The densification stage.
    pub densification: Option<DensificationPlan>,
    /// The outputs.
    pub output: OutputPlan,
}

impl Scene {
    /// The files the run reads, `(what, path)`: an output may be none of them.
    pub fn inputs(&self) -> Vec<(&'static str, &std::path::Path)> {
        let mut v = vec![("scene file", self.path.as_path())];
        if let DomainSource::File(f) = &self.domain {
            v.push(("domain file", f.as_path()));
        }
        if let Some(f) = &self.calibration_file {
            v.push(("calibration file", f.as_path()));
        }
        if let Some(d) = &self.densification {
            v.push(("law file", d.law_path.as_path()));
            if let Some(f) = &d.pressure_ratio_file {
                v.push(("pressure ratio file", f.as_path()));
            }
        }
        v
    }
}
