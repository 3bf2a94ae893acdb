//! Per-element virial stress and effective volumes (docs/model.md section 4,
//! Jebahi et al. 2017, Eq. 12-17).
//!
//! Not implemented yet: reserved for issue 5; it holds no behaviour until then.
