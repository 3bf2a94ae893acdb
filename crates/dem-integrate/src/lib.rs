//! Explicit time integration of rigid spherical elements (docs/model.md section 3).
//!
//! - [`Elements`]: the per-element state as contiguous arrays.
//! - [`Integrator`]: velocity Verlet for translation (Eq. 5) and one of two rotation
//!   schemes ([`RotationScheme`]): the paper's quaternion Verlet (Eq. 6) or an
//!   angular-velocity Verlet with an exponential-map update of the quaternion.
//! - [`Damping`]: none, local non-viscous (Cundall) or viscous.
//! - [`Condition`]: fixed elements, imposed velocities, applied forces and torques.
//! - [`stable_time_step`]: a bound from the stiffest bonds and lightest elements.
//!
//! Forces come from a [`ForceField`], so this crate knows no bond model.

#![warn(missing_docs)]

mod conditions;
mod integrator;
mod state;
mod timestep;

pub use conditions::{Condition, ConditionKind};
pub use integrator::{
    Damping, ForceField, Instability, Integrator, RotationScheme, TimeStepRefused,
};
pub use state::Elements;
pub use timestep::{BondStiffness, StableTimeStep, stable_time_step};
