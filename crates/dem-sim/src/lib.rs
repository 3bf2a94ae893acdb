//! A bonded discrete element run as a library: the composition the `dem` command
//! line runs, for a researcher's own Rust driver (the model: docs/model.md).
//!
//! - [`Sample`]: elements and bonds, checked where they enter (packed with
//!   `dem-geometry`, read from a file by `dem-io`, or listed).
//! - [`Setup`]: a validated [`Material`], the [`Loading`] (a pressure schedule on
//!   the outer surface, conditions and initial motions on selected sets), the
//!   [`Solver`] (time step, rotation scheme, damping) and optional stages (the
//!   virial stress; per-step [`Stage`]s such as densification).
//! - [`Simulation`]: owns the state, the beams and their caches, the integrator;
//!   steps inside the thread pool, observes energies ([`Energies`]) and pressures,
//!   checkpoints and restores bit for bit.
//! - [`run`]: the loop with outputs at [`Cadences`], handed to an [`Observer`]
//!   (`dem-io`'s run file is one), stopping on an energy imbalance.
//! - With the `statics` feature (faer): `statics`, the linear static equilibrium
//!   of the beam network; `uniaxial`, the calibration's uniaxial test; and the
//!   fits of [`calibration`]. A run needs none of them.
//!
//! Silica as `dem run` gives it, the shipped law and calibrations, and scene files
//! are `dem-scene`'s (`dem_scene::shipped::silica()`); [`Material::TABLE_I`] is the
//! paper's own bond parameters.
//!
//! ```
//! use dem_sim::{Material, PressureSchedule, Sample, Setup, Simulation};
//! use dem_sim::geometry::{BondParams, Domain, PackingParams};
//!
//! // A 10 mm silica sphere of 500 elements under a pressure ramp to 100 MPa.
//! let mut packing = PackingParams::new(Domain::Sphere { diameter: 0.01 }, 500);
//! packing.force_tolerance = 1e-3;
//! let sample = Sample::pack(&packing, &BondParams::default())?;
//! let mut setup = Setup::new(Material::TABLE_I);
//! setup.loading.pressure = Some(PressureSchedule::new(vec![[0.0, 0.0], [2e-6, 1e8]])?);
//! let mut sim = Simulation::new(sample, setup)?;
//! sim.advance(200, |_| true)?;
//! let row = sim.observe()?;
//! let p = row.pressure.unwrap();
//! assert!(p.volume_change < 0.0, "compressed");
//! // Undamped, at the default 0.8 of the stable step: the balance holds to 1 %.
//! assert!(row.energies.relative_imbalance().abs() < 0.01);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A whole driver, `examples/sphere_under_pressure.rs`, writes the run file that
//! `dem plot`, the examples and h5py read (docs/output.md):
//!
#![doc = concat!("```no_run\n", include_str!("../examples/sphere_under_pressure.rs"), "```")]
#![warn(missing_docs)]

mod beams;
pub mod calibration;
pub mod contact;
mod densification;
mod energy;
mod field;
pub mod indentation;
mod loading;
mod material;
mod ranks;
mod runner;
mod sample;
mod simulation;
mod stage;
#[cfg(feature = "statics")]
pub mod statics;
#[cfg(feature = "statics")]
pub mod uniaxial;

pub use beams::{
    BeamField, SPECTRAL_STEPS, SPECTRAL_TOLERANCE, bond_stiffnesses, spectral_estimate,
};
pub use densification::{
    Densification, DensificationSettings, PoissonClamp, PropertyError, PropertyMapping,
    property_table,
};
pub use energy::{ENERGY_CREATED, Energies};
pub use loading::{
    Condition, IndenterDrive, IndenterLoading, InitialMotion, Loading, PressureSchedule, Probe,
    ProbeKind, Selector, Share, fit_strain, total_force_weights,
};
pub use material::{Material, ParameterError, SKIN, short_number};
pub use ranks::{check_over_ranks, run_over};
pub use runner::{
    Cadences, Discard, MAX_STEPS, Observer, RunEnd, RunError, run, run_pausing, steps_for,
};
pub use sample::{Sample, SampleError};
pub use simulation::{
    Checkpoint, Equilibrium, FrictionState, IndenterState, Loads, Observation, PressureState,
    QUATERNION_NORM_TOLERANCE, Setup, Simulation, Solver, StatePart, StepEstimate, StepLimit,
    TimeStep, VirialSettings,
};
pub use stage::{BondsMut, Needs, Stage, StageContext, StageError, StageState};

/// The crates a run is made of, for their types.
pub use dem_bonds as bonds;
pub use dem_bonds::RotationMeasure;
pub use dem_densify as densify;
pub use dem_geometry as geometry;
pub use dem_integrate as integrate;
pub use dem_integrate::{ConditionKind, Damping, Ramp, RotationScheme};
pub use dem_virial as virial;
pub use dem_virial::EffectiveVolume;

/// What building or stepping a run can refuse, or how it can fail.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A parameter outside its range.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// A sample that cannot be run.
    #[error(transparent)]
    Sample(#[from] SampleError),
    /// Bonds that cannot be formed (coincident elements).
    #[error("the sample's bonds: {0}")]
    Bonds(#[from] dem_bonds::BondError),
    /// A given time step above the stable estimate.
    #[error(transparent)]
    TimeStep(#[from] dem_integrate::TimeStepRefused),
    /// A fraction of the stable step asked for a sample without bonds.
    #[error(
        "the sample has no bonds, so there is no stable time step to take a fraction of: give the time step itself"
    )]
    NoStableTimeStep,
    /// A selector that cannot be used, or selects nothing.
    #[error("{what} {index}: {message}")]
    Selection {
        /// `condition` or `initial motion`.
        what: &'static str,
        /// Its place in the list.
        index: usize,
        /// Why.
        message: String,
    },
    /// A pressure on a sample without a closed outer surface.
    #[error("the pressure needs a closed outer surface around the elements: {0}")]
    Surface(String),
    /// A stage that cannot run.
    #[error("stage `{name}`: {message}")]
    Stage {
        /// The stage's name.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// The run went unstable (non-finite state, an element too fast, a failed
    /// force evaluation).
    #[error("the run went unstable: {0}")]
    Instability(#[from] dem_integrate::Instability),
    /// The energy balance is broken beyond the tolerance: the run is unstable.
    #[error(
        "the run went unstable: step {step}: the energy balance is off by {:.2} % of the energy put in (tolerance {:.2} %): kinetic {:.3e} J + elastic {:.3e} J - work {:.3e} J + dissipated {:.3e} J - initial {:.3e} J; element {element} is the fastest ({speed:.3e} m/s, {spin:.3e} rad/s); lower the time step (if a smaller one stops at the same state, the sample has left the beams' range: docs/accuracy.md)",
        relative * 100.0, tolerance * 100.0, energies.kinetic, energies.elastic, energies.work(), energies.dissipated, energies.initial
    )]
    EnergyBalance {
        /// The step of the state.
        step: u64,
        /// Its relative imbalance.
        relative: f64,
        /// The setup's tolerance.
        tolerance: f64,
        /// The energies of the state (boxed: the error stays small).
        energies: Box<Energies>,
        /// The element of the largest kinetic energy.
        element: usize,
        /// Its speed (m/s).
        speed: f64,
        /// Its angular speed (rad/s).
        spin: f64,
    },
    /// The damping took out more energy than ever went in: the integration creates
    /// it (a time step above the damped limit, which the damping's accounting hides
    /// from the balance).
    #[error(
        "the run went unstable: step {step}: damping took out {dissipated:.3e} J, more than {ENERGY_CREATED} times the {input:.3e} J that went in (|work| + initial) plus the {held:.3e} J the sample holds: energy is being created; element {element} is the fastest ({speed:.3e} m/s, {spin:.3e} rad/s); lower the time step"
    )]
    EnergyCreated {
        /// The step of the state.
        step: u64,
        /// The energy the damping took out (J).
        dissipated: f64,
        /// Kinetic plus elastic energy (J).
        held: f64,
        /// `|work| + |initial|` (J).
        input: f64,
        /// The element of the largest kinetic energy.
        element: usize,
        /// Its speed (m/s).
        speed: f64,
        /// Its angular speed (rad/s).
        spin: f64,
    },
    /// A run that cannot go over ranks, or ranks that stopped talking.
    #[error("over ranks: {0}")]
    Ranks(String),
    /// Over ranks: rank 0 stopped the run at an output (its own error says why:
    /// an observer that failed, an energy balance broken).
    #[error("over ranks: rank 0 stopped the run at step {step} (its error says why)")]
    StoppedByRank0 {
        /// The step of the output.
        step: u64,
    },
    /// Loads that could not be evaluated outside a step.
    #[error("loads: {message}")]
    Loads {
        /// What the force field said.
        message: String,
    },
    /// A state whose observation is not finite (nothing of it is output).
    #[error("the run went unstable: step {step}: {quantity} is not finite")]
    NonFinite {
        /// The step of the state.
        step: u64,
        /// The quantity, as the series names it.
        quantity: &'static str,
    },
    /// A checkpoint that does not belong to this run.
    #[error("the checkpoint does not fit this run: {0}")]
    Checkpoint(String),
}
