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
#![warn(missing_docs)]

pub mod law;
pub mod predictive;

pub use law::{LawError, LawSpec, LawState, ReferenceLaw};
pub use predictive::{
    BOND_UPDATE, Densifier, LocalState, PRESSURE_FLOOR, PressureRatio, PropertyTable, Reading,
    rest_length_factor,
};
