//! The predictive-corrective densification return algorithm (docs/model.md section 6,
//! Jebahi et al. 2017, Eq. 18-24).
//!
//! Not implemented yet: it holds no behaviour until its issue is taken.
#![warn(missing_docs)]
