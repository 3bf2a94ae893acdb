//! The predictive-corrective densification of Jebahi et al. 2017 (docs/model.md
//! section 6, Eq. 18-24).
//!
//! - [`law`]: the reference law of pressure against volumetric strain that each
//!   element follows, with its history (elastic loading, onset, hardening to
//!   saturation, elastic unloading and reloading that keep the permanent
//!   densification, elastic beyond saturation) and the evolution of the moduli
//!   inside the densification range.
//! - [`predictive`]: the predict-correct pass over the elements (their volumetric
//!   strain and virial pressure against the law) and its two readings of the
//!   return into the bonds, [`Reading::ForceCorrection`] (Eq. 23) and
//!   [`Reading::RestLength`]; the bond parameters of the densified glass
//!   ([`PropertyTable`], Eq. 7 and 24).
//!
//! The pass works on per-element arrays; `dem-sim`'s `Densification` stage composes
//! it with a run's bonds.
//!
//! A law and the permanent change of hydrostatic cycles:
//!
//! ```
//! use dem_densify::{LawSpec, ReferenceLaw};
//! let law = ReferenceLaw::new(LawSpec {
//!     young: 72e9,
//!     poisson: 0.17,
//!     density: 2200.0,
//!     onset_pressure: 8e9,
//!     saturation_pressure: 20e9,
//!     hardening: vec![[0.0, 8e9], [0.1, 14e9], [0.2, 20e9]],
//!     young_gain: 0.3,
//!     poisson_gain: 0.4,
//! })?;
//! // Below the onset a cycle leaves nothing; beyond saturation, the saturated change.
//! assert_eq!(law.permanent_strain_after_cycle(5e9), 0.0);
//! assert_eq!(law.permanent_strain_after_cycle(25e9), 0.2);
//! let mid = law.permanent_strain_after_cycle(14e9);
//! assert!(mid > 0.0 && mid < 0.2, "{mid}");
//! # Ok::<(), dem_densify::LawError>(())
//! ```
#![warn(missing_docs)]

pub mod law;
pub mod predictive;

pub use law::{LawError, LawSpec, LawState, ReferenceLaw};
pub use predictive::{
    BOND_UPDATE, Densifier, LocalState, PRESSURE_FLOOR, PressureRatio, PressureRatioError,
    PropertyTable, Reading, rest_length_factor,
};
