//! Element state, structure of arrays.

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Elements processed per parallel task; fixed so that sums are thread-count free.
pub(crate) const CHUNK: usize = 4096;

/// The rigid spheres: kinematics, inertia and current loads.
#[derive(Clone, Debug, Default)]
pub struct Elements {
    /// Centres (m).
    pub position: Vec<Vector3<f64>>,
    /// Velocities (m/s).
    pub velocity: Vec<Vector3<f64>>,
    /// Orientations (body to world).
    pub orientation: Vec<UnitQuaternion<f64>>,
    /// Angular velocity in the world frame (rad/s).
    pub angular_velocity: Vec<Vector3<f64>>,
    /// Masses (kg).
    pub mass: Vec<f64>,
    /// Moment of inertia about any axis (spheres: `2/5 m r^2`).
    pub inertia: Vec<f64>,
    /// Net force and torque at the current time, as last computed.
    pub force: Vec<Vector3<f64>>,
    /// See `force` (N m).
    pub torque: Vec<Vector3<f64>>,
}

impl Elements {
    /// Spheres at rest with the given centres, radii and density.
    pub fn spheres(positions: &[Vector3<f64>], radii: &[f64], density: f64) -> Self {
        let n = positions.len();
        let mass: Vec<f64> = radii
            .iter()
            .map(|r| density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
            .collect();
        let inertia = mass
            .iter()
            .zip(radii)
            .map(|(m, r)| 0.4 * m * r * r)
            .collect();
        Elements {
            position: positions.to_vec(),
            velocity: vec![Vector3::zeros(); n],
            orientation: vec![UnitQuaternion::identity(); n],
            angular_velocity: vec![Vector3::zeros(); n],
            mass,
            inertia,
            force: vec![Vector3::zeros(); n],
            torque: vec![Vector3::zeros(); n],
        }
    }

    /// Element count.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Translational and rotational kinetic energy (J), summed in fixed chunks.
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let parts: Vec<(f64, f64)> = (0..self.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut e = (0.0, 0.0);
                for i in c * CHUNK..((c + 1) * CHUNK).min(self.len()) {
                    e.0 += 0.5 * self.mass[i] * self.velocity[i].norm_squared();
                    e.1 += 0.5 * self.inertia[i] * self.angular_velocity[i].norm_squared();
                }
                e
            })
            .collect();
        parts.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    }
}
