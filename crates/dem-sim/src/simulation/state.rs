//! The elements' state as flat arrays of `f64`, read in place and set between
//! runs: what a binding (numpy views) or a user's own analysis reads without a
//! copy.
//!
//! The arrays are allocated once, when the simulation is built: stepping,
//! [`Simulation::restore`] and [`Simulation::set_state`] write into them and never
//! reallocate, so a pointer taken from [`Simulation::state`] stays valid (and
//! shows the current state) for the simulation's life.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::SimError;
use crate::material::ParameterError;
use crate::simulation::Simulation;

/// A part of the elements' state, `n x width` values in element order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StatePart {
    /// Centres (m), `x, y, z`.
    Position,
    /// Velocities (m/s).
    Velocity,
    /// Orientations (body to world) as unit quaternions `x, y, z, w`: the scalar
    /// last, as nalgebra stores them and as scipy's `Rotation.from_quat` reads
    /// them. The run file writes them `w, x, y, z`.
    Orientation,
    /// Angular velocities in the world frame (rad/s).
    AngularVelocity,
    /// Net forces at the current state (N), as last evaluated; not settable.
    Force,
    /// Net torques (N m); not settable.
    Torque,
}

impl StatePart {
    /// Every part, in this order.
    pub const ALL: [StatePart; 6] = [
        StatePart::Position,
        StatePart::Velocity,
        StatePart::Orientation,
        StatePart::AngularVelocity,
        StatePart::Force,
        StatePart::Torque,
    ];

    /// Values per element: 4 for an orientation, else 3.
    pub fn width(self) -> usize {
        match self {
            StatePart::Orientation => 4,
            _ => 3,
        }
    }

    /// The part's name (`position`, ..., as the run file names its fields).
    pub fn name(self) -> &'static str {
        match self {
            StatePart::Position => "position",
            StatePart::Velocity => "velocity",
            StatePart::Orientation => "orientation",
            StatePart::AngularVelocity => "angular_velocity",
            StatePart::Force => "force",
            StatePart::Torque => "torque",
        }
    }

    /// Whether [`Simulation::set_state`] sets it: the loads follow from the state.
    pub fn settable(self) -> bool {
        !matches!(self, StatePart::Force | StatePart::Torque)
    }
}

/// How far from 1 a given quaternion's norm may be: it is normalised, and a norm
/// further off is a mistake (a vector, a rotation in another convention), not
/// round-off.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-6;

fn flat<T: bytemuck::Pod>(v: &[T]) -> &[f64] {
    bytemuck::cast_slice(v)
}

impl Simulation {
    /// The elements' `part`, `n x part.width()` values in element order, in place
    /// (the same memory for the simulation's life; see the [module](self)).
    pub fn state(&self, part: StatePart) -> &[f64] {
        let el = &self.elements;
        match part {
            StatePart::Position => flat(&el.position),
            StatePart::Velocity => flat(&el.velocity),
            StatePart::Orientation => flat(&el.orientation),
            StatePart::AngularVelocity => flat(&el.angular_velocity),
            StatePart::Force => flat(&el.force),
            StatePart::Torque => flat(&el.torque),
        }
    }

    /// Sets the elements' `part` between runs (`n x part.width()` values, as
    /// [`state`](Self::state) gives them), in place, and brings what depends on
    /// the state up to it: the loads are evaluated again (an imposed motion still
    /// holds its elements), the virial and elastic energy caches are dropped, and
    /// the energy balance is taken afresh from the new state (the energy the edit
    /// put in or took out is not a work of the loads: the balance's initial energy
    /// moves by it). Orientations are normalised (one whose norm is 1 to
    /// round-off, as [`state`](Self::state) gives it, is taken as it is). Refused, with nothing changed,
    /// for a part that follows from the state (forces, torques), a wrong length, a
    /// non-finite value or a quaternion whose norm is not 1.
    pub fn set_state(&mut self, part: StatePart, values: &[f64]) -> Result<(), SimError> {
        let n = self.elements.len();
        let key = part.name();
        if !part.settable() {
            return Err(ParameterError::new(
                key,
                "a new value",
                "the position, velocity, orientation or angular velocity: the loads follow from them",
            )
            .into());
        }
        if values.len() != n * part.width() {
            return Err(ParameterError::new(
                key,
                format!("{} values", values.len()),
                format!(
                    "{} x {} = {} values, one row per element",
                    n,
                    part.width(),
                    n * part.width()
                ),
            )
            .into());
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(ParameterError::new(
                key,
                format!("{} at element {}", values[i], i / part.width()),
                "finite values",
            )
            .into());
        }
        if part == StatePart::Orientation
            && let Some((i, q)) = values.chunks_exact(4).enumerate().find(|(_, q)| {
                let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
                (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE
            })
        {
            return Err(ParameterError::new(
                key,
                format!("{q:?} at element {i}"),
                format!(
                    "unit quaternions x, y, z, w (norm 1 within {QUATERNION_NORM_TOLERANCE:e})"
                ),
            )
            .into());
        }
        let before = self.energies()?;
        let kick_before = self.half_kick_of_loads();
        let el = &mut self.elements;
        let rows3 = |v: &mut [Vector3<f64>]| {
            for (x, r) in v.iter_mut().zip(values.chunks_exact(3)) {
                *x = Vector3::new(r[0], r[1], r[2]);
            }
        };
        match part {
            StatePart::Position => rows3(&mut el.position),
            StatePart::Velocity => rows3(&mut el.velocity),
            StatePart::AngularVelocity => rows3(&mut el.angular_velocity),
            StatePart::Orientation => {
                for (x, q) in el.orientation.iter_mut().zip(values.chunks_exact(4)) {
                    let q = Quaternion::new(q[3], q[0], q[1], q[2]);
                    // One read back is taken as it is (the integrator's are unit
                    // to 1e-14): normalising it again would change its last
                    // bits, and the run with them.
                    *x = if (q.norm_squared() - 1.0).abs() <= 1e-12 {
                        UnitQuaternion::new_unchecked(q)
                    } else {
                        UnitQuaternion::new_normalize(q)
                    };
                }
            }
            StatePart::Force | StatePart::Torque => unreachable!("refused above"),
        }
        self.reevaluate()?;
        // The damped runs' half-kick is a sum over the kicks: it moves by what the
        // loads' own term moved.
        self.integrator.kick_gap += self.half_kick_of_loads() - kick_before;
        let after = self.energies()?;
        let held = |e: &crate::Energies| e.kinetic - e.half_kick + e.elastic;
        self.initial_energy += held(&after) - held(&before);
        Ok(())
    }

    /// Evaluates the loads of the current state again, at the current step (no
    /// step's work is counted: the evaluation is not a step's), with every cache
    /// of the old state dropped; the pressure's and the imposed motions' last
    /// loads are this evaluation's, as after any.
    fn reevaluate(&mut self) -> Result<(), SimError> {
        let step = self.step();
        let time = self.time();
        let f = &mut self.field;
        f.bond_forces_current = false;
        f.elastic = None;
        f.energy_at = Some(step);
        if let Some(v) = f.virial.as_mut() {
            v.at = None;
        }
        if let Some(i) = f.indenter.as_mut() {
            i.settle(step, time, &self.elements, &f.radii)
                .map_err(|message| SimError::Loads { message })?;
        }
        f.evaluated = Some(step);
        let (el, field, it) = (&mut self.elements, &mut self.field, &self.integrator);
        rayon::scope(move |_| it.initialize(el, field))?;
        Ok(())
    }
}
