//! Euler-Bernoulli cohesive beam bonds (docs/model.md section 2; André, Iordanoff,
//! Charles, Néauport, CMAME 213-216:113-125, 2012, Eq. 1-4).
//!
//! - [`beam`]: one bond: end rotations from the element quaternions, then forces and
//!   torques. Pure functions of plain data.
//! - [`set`]: all bonds of a sample as contiguous arrays, evaluated in parallel with
//!   results that do not depend on the thread count.

#![warn(missing_docs)]
//!
//! ```
//! use dem_bonds::{BeamSection, EndFrames, beam_loads};
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! // A tension bar: two elements 1 mm apart, end 2 pulled by 1 um along the bond.
//! let (q, l) = (UnitQuaternion::identity(), 1e-3);
//! let (p1, p2) = (Vector3::zeros(), Vector3::new(l, 0.0, 0.0));
//! let section = BeamSection::new(l, 0.5e-3, 0.5e-3, 0.6, 129e9, 0.3);
//! let frames = EndFrames::at_creation(&p1, &q, &p2, &q)?;
//! let stretched = Vector3::new(l + 1e-6, 0.0, 0.0);
//! let loads = beam_loads(&section, &frames, &p1, &q, &stretched, &q)?;
//! // F = E S dl / l pulls end 1 towards end 2; no torque.
//! let f = section.young * section.area() * 1e-6 / l;
//! assert!((loads.f1.x - f).abs() < 1e-9 * f && loads.t1.norm() < 1e-12 * f);
//! # Ok::<(), dem_bonds::BondError>(())
//! ```

pub mod beam;
mod lanes;
pub mod set;

pub use beam::{
    BeamLoads, BeamSection, BeamStiffness, BeamStrain, EndFrames, RotationMeasure, beam_loads,
    beam_loads_with, linear_loads, linear_stiffness, loads, strain, strain_with,
};
pub use lanes::Isa;
pub use set::{BeamBonds, EndLoads, Incidence, LoadBuffers};

/// What a bond evaluation can refuse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BondError {
    /// The two elements are at the same place (or a coordinate is not finite): the
    /// bond has no direction.
    #[error("bonded elements are coincident or not finite (distance {distance:e} m)")]
    Coincident {
        /// Their distance (m).
        distance: f64,
    },
    /// The same, located in a set of bonds.
    #[error(
        "bond {bond} (elements {i}, {j}): elements coincident or not finite (distance {distance:e} m)"
    )]
    CoincidentBond {
        /// Which bond.
        bond: usize,
        /// Its end 1.
        i: u32,
        /// Its end 2.
        j: u32,
        /// Their distance (m).
        distance: f64,
    },
    /// A plan of the load pass or a selection of bonds that does not fit the set.
    #[error("bond layout: {detail}")]
    Layout {
        /// What does not fit.
        detail: String,
    },
}
