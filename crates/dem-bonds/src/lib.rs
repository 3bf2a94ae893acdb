//! Euler-Bernoulli cohesive beam bonds (docs/model.md section 2, André et al. 2012,
//! Eq. 1-4).
//!
//! Not implemented yet: this crate is reserved for the beam kernel of issue 3 and
//! holds no behaviour until then.
