//! The predictive-corrective densification of Jebahi et al. 2017 (docs/model.md
//! section 6, Eq. 18-24).
//!
//! - [`law`]: the reference law of pressure against volumetric strain that each
//!   element follows, with its history (elastic loading, onset, hardening to
//!   saturation, elastic unloading and reloading that keep the permanent
//!   densification, elastic beyond saturation) and the evolution of the moduli
//!   inside the densification range.
//!
//! The return into the bonds (the stage) is not implemented yet.
#![warn(missing_docs)]

pub mod law;

pub use law::{LawError, LawSpec, LawState, ReferenceLaw};
