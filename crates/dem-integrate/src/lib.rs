//! Time integration: velocity Verlet, quaternion updates, damping and the stable time
//! step (docs/model.md section 3, Eq. 5-6).
//!
//! Not implemented yet: reserved for issue 3; it holds no behaviour until then.
