//! Boundary conditions on sets of elements.

use nalgebra::Vector3;

/// What a condition imposes on its elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConditionKind {
    /// No translation and no rotation.
    Fixed,
    /// Translation at this velocity (m/s); rotation stays free.
    Velocity(Vector3<f64>),
    /// Rotation at this angular velocity (rad/s); translation stays free.
    AngularVelocity(Vector3<f64>),
    /// An external force (N) added to each element of the set.
    Force(Vector3<f64>),
    /// An external torque (N m) added to each element of the set.
    Torque(Vector3<f64>),
}

/// A condition on the elements listed in `elements`.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    /// The elements it applies to.
    pub elements: Vec<u32>,
    /// What it imposes.
    pub kind: ConditionKind,
}

impl Condition {
    /// A condition on `elements`.
    pub fn new(elements: Vec<u32>, kind: ConditionKind) -> Self {
        Condition { elements, kind }
    }
}
