//! Boundary conditions on sets of elements.

use nalgebra::Vector3;

/// What a condition imposes on its elements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConditionKind {
    /// No translation and no rotation (all six components; takes no axes).
    Fixed,
    /// Translation at this velocity (m/s) on the condition's axes; the other
    /// components and the rotation stay free.
    Velocity(Vector3<f64>),
    /// Rotation at this angular velocity (rad/s) about the condition's axes;
    /// translation stays free.
    AngularVelocity(Vector3<f64>),
    /// A displacement from the position at time 0 (m) on the condition's axes,
    /// `d r(t)` with the condition's ramp `r` (which a non-zero displacement needs):
    /// each step moves the element by `d (r(t + dt) - r(t))`, so the displacement
    /// is exact at every step. Its imposed velocity is that of the current step.
    Displacement(Vector3<f64>),
    /// An external force (N) added to each element of the set.
    Force(Vector3<f64>),
    /// An external torque (N m) added to each element of the set.
    Torque(Vector3<f64>),
}

impl ConditionKind {
    /// Whether it imposes translation components.
    pub fn imposes_translation(&self) -> bool {
        matches!(
            self,
            ConditionKind::Fixed | ConditionKind::Velocity(_) | ConditionKind::Displacement(_)
        )
    }

    /// Whether it imposes rotation components.
    pub fn imposes_rotation(&self) -> bool {
        matches!(
            self,
            ConditionKind::Fixed | ConditionKind::AngularVelocity(_)
        )
    }

    /// Whether it is a load (force or torque), not a motion.
    pub fn is_load(&self) -> bool {
        matches!(self, ConditionKind::Force(_) | ConditionKind::Torque(_))
    }

    /// Its name in configuration files.
    pub fn name(&self) -> &'static str {
        match self {
            ConditionKind::Fixed => "fixed",
            ConditionKind::Velocity(_) => "velocity",
            ConditionKind::AngularVelocity(_) => "angular_velocity",
            ConditionKind::Displacement(_) => "displacement",
            ConditionKind::Force(_) => "force",
            ConditionKind::Torque(_) => "torque",
        }
    }
}

/// The value at `t` of the piecewise-linear function through `[time, value]`
/// points (times non-decreasing, at least one point), held before the first and
/// after the last; at two points of one time, the later value.
pub fn piecewise_linear(points: &[[f64; 2]], t: f64) -> f64 {
    let p = points;
    if t <= p[0][0] {
        return p[0][1];
    }
    for w in p.windows(2) {
        let ([t0, v0], [t1, v1]) = (w[0], w[1]);
        if t <= t1 {
            return if t1 > t0 {
                v0 + (v1 - v0) * (t - t0) / (t1 - t0)
            } else {
                v1
            };
        }
    }
    p[p.len() - 1][1]
}

/// A factor against time, piecewise linear through `[time (s), factor]` points and
/// held before the first and after the last: how a condition's value is ramped.
#[derive(Clone, Debug, PartialEq)]
pub struct Ramp {
    points: Vec<[f64; 2]>,
}

/// A ramp refused: why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("ramp point {index}: {value}: allowed: {allowed}")]
pub struct RampError {
    /// The point at fault.
    pub index: usize,
    /// The point as given.
    pub value: String,
    /// What is allowed.
    pub allowed: &'static str,
}

impl Ramp {
    /// What a ramp's points must be.
    pub const ALLOWED: &'static str =
        "[[time (s), factor], ...]: at least one point, finite values, times >= 0 and increasing";

    /// Checks the points: at least one, finite, times `>= 0` and increasing.
    pub fn new(points: Vec<[f64; 2]>) -> Result<Ramp, RampError> {
        let bad = |index: usize, value: String| RampError {
            index,
            value,
            allowed: Self::ALLOWED,
        };
        if points.is_empty() {
            return Err(bad(0, "[]".into()));
        }
        for (k, &[t, f]) in points.iter().enumerate() {
            if !t.is_finite() || !f.is_finite() || t < 0.0 || (k > 0 && t <= points[k - 1][0]) {
                return Err(bad(k, format!("[{t}, {f}]")));
            }
        }
        Ok(Ramp { points })
    }

    /// The points, `[time (s), factor]`.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The factor at time `t`.
    pub fn at(&self, t: f64) -> f64 {
        piecewise_linear(&self.points, t)
    }

    /// `integral_0^t r` (s): exact for the piecewise-linear factor.
    pub fn integral(&self, t: f64) -> f64 {
        let p = &self.points;
        let mut sum = p[0][1] * t.min(p[0][0]).max(0.0);
        for w in p.windows(2) {
            let ([t0, f0], [t1, _]) = (w[0], w[1]);
            if t <= t0 {
                return sum;
            }
            let b = t.min(t1);
            sum += 0.5 * (f0 + self.at(b)) * (b - t0);
        }
        let [tn, fnl] = p[p.len() - 1];
        sum + fnl * (t - tn).max(0.0)
    }

    /// The mean factor over `[t0, t1]`, `t1 > t0`.
    pub fn mean(&self, t0: f64, t1: f64) -> f64 {
        (self.integral(t1) - self.integral(t0)) / (t1 - t0)
    }
}

/// A condition on the elements listed in `elements`.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    /// The elements it applies to.
    pub elements: Vec<u32>,
    /// What it imposes.
    pub kind: ConditionKind,
    /// The components it imposes, x, y, z (of the translation for a velocity or
    /// displacement, of the rotation for an angular velocity, of the vector for a
    /// load): the others stay free. `Fixed` takes all three.
    pub axes: [bool; 3],
    /// The value's factor against time; `None`: 1 at all times.
    pub ramp: Option<Ramp>,
}

impl Condition {
    /// A condition on `elements`, on all three axes, not ramped.
    pub fn new(elements: Vec<u32>, kind: ConditionKind) -> Self {
        Condition {
            elements,
            kind,
            axes: [true; 3],
            ramp: None,
        }
    }

    /// The same on `axes` only.
    pub fn on_axes(mut self, axes: [bool; 3]) -> Self {
        self.axes = axes;
        self
    }

    /// The same, ramped.
    pub fn ramped(mut self, ramp: Ramp) -> Self {
        self.ramp = Some(ramp);
        self
    }

    /// The value's factor at time `t`.
    pub fn factor(&self, t: f64) -> f64 {
        self.ramp.as_ref().map_or(1.0, |r| r.at(t))
    }

    /// What is wrong with it, if anything: a `Fixed` on some axes only, no axis, a
    /// non-finite value, a non-zero displacement without a ramp.
    pub fn problem(&self) -> Option<String> {
        if !self.axes.iter().any(|&a| a) {
            return Some("no axis: a condition imposes at least one component".into());
        }
        let v = match self.kind {
            ConditionKind::Fixed => {
                return (self.axes != [true; 3]).then(|| {
                    "`fixed` holds all six components and takes no axes; to hold some translations only, impose a velocity of 0 on those axes".into()
                });
            }
            ConditionKind::Velocity(v)
            | ConditionKind::AngularVelocity(v)
            | ConditionKind::Displacement(v)
            | ConditionKind::Force(v)
            | ConditionKind::Torque(v) => v,
        };
        if !v.iter().all(|c| c.is_finite()) {
            return Some(format!("{}: finite components needed", self.kind.name()));
        }
        if let ConditionKind::Displacement(d) = self.kind
            && self.ramp.is_none()
            && d != Vector3::zeros()
        {
            return Some(
                "a non-zero displacement needs a ramp from 0 (a jump at the first step is a shock)"
                    .into(),
            );
        }
        None
    }

    /// The imposed velocity components `[vx, vy, vz, wx, wy, wz]` over the step
    /// `[t0, t1]` (the drift's) and at `t1` (after the closing kick), `None` where
    /// free (all of them for a load).
    pub(crate) fn components(&self, t0: f64, t1: f64) -> [[Option<f64>; 6]; 2] {
        let (rotation, drift, at_end) = match self.kind {
            ConditionKind::Fixed => return [[Some(0.0); 6]; 2],
            ConditionKind::Velocity(v) | ConditionKind::AngularVelocity(v) => {
                let (mean, end) = match &self.ramp {
                    Some(r) => (r.mean(t0, t1), r.at(t1)),
                    None => (1.0, 1.0),
                };
                (
                    matches!(self.kind, ConditionKind::AngularVelocity(_)),
                    v * mean,
                    v * end,
                )
            }
            ConditionKind::Displacement(d) => {
                let step = match &self.ramp {
                    Some(r) => d * ((r.at(t1) - r.at(t0)) / (t1 - t0)),
                    None => Vector3::zeros(),
                };
                (false, step, step)
            }
            ConditionKind::Force(_) | ConditionKind::Torque(_) => return [[None; 6]; 2],
        };
        let at = if rotation { 3 } else { 0 };
        let pick = |v: Vector3<f64>| {
            let mut out = [None; 6];
            for c in 0..3 {
                out[at + c] = self.axes[c].then_some(v[c]);
            }
            out
        };
        [pick(drift), pick(at_end)]
    }

    /// Which of `[vx, vy, vz, wx, wy, wz]` it imposes.
    pub fn imposed_components(&self) -> [bool; 6] {
        match self.kind {
            ConditionKind::Fixed => [true; 6],
            ConditionKind::Velocity(_) | ConditionKind::Displacement(_) => {
                let a = self.axes;
                [a[0], a[1], a[2], false, false, false]
            }
            ConditionKind::AngularVelocity(_) => {
                let a = self.axes;
                [false, false, false, a[0], a[1], a[2]]
            }
            ConditionKind::Force(_) | ConditionKind::Torque(_) => [false; 6],
        }
    }

    /// Whether its value changes with time.
    pub fn time_dependent(&self) -> bool {
        self.ramp.is_some()
    }
}
