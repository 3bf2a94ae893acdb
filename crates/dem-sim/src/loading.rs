//! What acts on a sample: a pressure schedule on its outer surface, conditions on
//! sets of elements, and the initial motion of sets.

use dem_integrate::ConditionKind;
use nalgebra::{UnitQuaternion, Vector3};

use crate::material::ParameterError;
use crate::sample::Sample;

/// A hydrostatic pressure against time: piecewise linear through `[time (s),
/// pressure (Pa)]` points, held before the first and after the last.
#[derive(Clone, Debug, PartialEq)]
pub struct PressureSchedule {
    points: Vec<[f64; 2]>,
}

impl PressureSchedule {
    /// Checks the points: at least one, finite, times `>= 0` and non-decreasing.
    pub fn new(points: Vec<[f64; 2]>) -> Result<Self, ParameterError> {
        const ALLOWED: &str = "[[time (s), pressure (Pa)], ...]: at least one point, finite values, times >= 0 and non-decreasing";
        if points.is_empty() {
            return Err(ParameterError::new("pressure", "[]", ALLOWED));
        }
        for (k, &[t, p]) in points.iter().enumerate() {
            let backwards = k > 0 && t < points[k - 1][0];
            if !t.is_finite() || !p.is_finite() || t < 0.0 || backwards {
                return Err(ParameterError::new(
                    format!("pressure[{k}]"),
                    format!("[{t}, {p}]"),
                    ALLOWED,
                ));
            }
        }
        Ok(PressureSchedule { points })
    }

    /// The points, `[time (s), pressure (Pa)]`.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The pressure at time `t` (Pa).
    pub fn at(&self, t: f64) -> f64 {
        let p = &self.points;
        if t <= p[0][0] {
            return p[0][1];
        }
        for w in p.windows(2) {
            let ([t0, p0], [t1, p1]) = (w[0], w[1]);
            if t <= t1 {
                return if t1 > t0 {
                    p0 + (p1 - p0) * (t - t0) / (t1 - t0)
                } else {
                    p1
                };
            }
        }
        p[p.len() - 1][1]
    }

    /// The largest magnitude of the schedule (Pa).
    pub fn peak(&self) -> f64 {
        self.points.iter().map(|q| q[1].abs()).fold(0.0, f64::max)
    }
}

/// A set of elements, picked from the sample when the run is built.
#[derive(Clone, Debug, PartialEq)]
pub enum Selector {
    /// These ids.
    Ids(Vec<u32>),
    /// The elements flagged as boundary.
    Boundary,
    /// Every element.
    All,
    /// Centres with `(x - point) . normal >= 0`.
    HalfSpace {
        /// A point of the bounding plane (m).
        point: Vector3<f64>,
        /// The normal pointing into the half space.
        normal: Vector3<f64>,
    },
    /// Centres inside the axis-aligned box.
    Box {
        /// The lower corner (m).
        min: Vector3<f64>,
        /// The upper corner (m).
        max: Vector3<f64>,
    },
    /// Centres at a distance in `[inner, outer]` from `center`.
    Shell {
        /// The centre (m).
        center: Vector3<f64>,
        /// Inner radius (m).
        inner: f64,
        /// Outer radius (m).
        outer: f64,
    },
}

impl Selector {
    /// The ids of the sample's elements in the set, ascending; an error says why
    /// the selector cannot be used (an id out of range, a degenerate region).
    pub fn select(&self, s: &Sample) -> Result<Vec<u32>, String> {
        let n = s.len();
        let x = s.positions();
        let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        let pick = |f: &dyn Fn(usize) -> bool| (0..n).filter(|&i| f(i)).map(|i| i as u32).collect();
        Ok(match self {
            Selector::Ids(ids) => {
                if let Some(&bad) = ids.iter().find(|&&i| i as usize >= n) {
                    return Err(format!(
                        "id {bad} is not an element: the sample has ids 0..{}",
                        n - 1
                    ));
                }
                let mut v = ids.clone();
                v.sort_unstable();
                v.dedup();
                v
            }
            Selector::Boundary => pick(&|i| s.boundary()[i]),
            Selector::All => pick(&|_| true),
            Selector::HalfSpace { point, normal } => {
                if !(finite(point) && finite(normal) && normal.norm() > 0.0) {
                    return Err("a half space needs a finite point and a non-zero normal".into());
                }
                pick(&|i| (x[i] - point).dot(normal) >= 0.0)
            }
            Selector::Box { min, max } => {
                if !(finite(min) && finite(max) && (0..3).all(|k| min[k] <= max[k])) {
                    return Err("a box needs finite corners with min <= max on each axis".into());
                }
                pick(&|i| (0..3).all(|k| x[i][k] >= min[k] && x[i][k] <= max[k]))
            }
            Selector::Shell {
                center,
                inner,
                outer,
            } => {
                if !(finite(center) && *inner >= 0.0 && outer >= inner && outer.is_finite()) {
                    return Err("a shell needs a finite center and 0 <= inner <= outer (m)".into());
                }
                pick(&|i| {
                    let d = (x[i] - center).norm();
                    d >= *inner && d <= *outer
                })
            }
        })
    }
}

/// A condition on a set: fixed, an imposed (angular) velocity, or an applied force
/// or torque on each element of the set.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    /// The set.
    pub elements: Selector,
    /// What it imposes (the integrator's vocabulary).
    pub kind: ConditionKind,
}

/// The initial motion (and orientation) of a set: what is not given stays at rest
/// and unrotated. Applied in order, so a later entry overrides an earlier one on
/// the elements both pick.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialMotion {
    /// The set.
    pub elements: Selector,
    /// m/s.
    pub velocity: Option<Vector3<f64>>,
    /// rad/s, world frame.
    pub angular_velocity: Option<Vector3<f64>>,
    /// The initial orientation; bonds are created in it, so it stresses nothing.
    pub orientation: Option<UnitQuaternion<f64>>,
}

impl InitialMotion {
    /// A set moving rigidly: translating at `velocity` and spinning at
    /// `angular_velocity` about `center`, so that element `i` starts at
    /// `velocity + angular_velocity x (x_i - center)`. Returns one entry per
    /// element of the set (the velocity differs from element to element).
    pub fn rigid(
        sample: &Sample,
        elements: &Selector,
        velocity: Vector3<f64>,
        angular_velocity: Vector3<f64>,
        center: Vector3<f64>,
    ) -> Result<Vec<InitialMotion>, String> {
        Ok(elements
            .select(sample)?
            .into_iter()
            .map(|i| InitialMotion {
                elements: Selector::Ids(vec![i]),
                velocity: Some(
                    velocity + angular_velocity.cross(&(sample.positions()[i as usize] - center)),
                ),
                angular_velocity: Some(angular_velocity),
                orientation: None,
            })
            .collect())
    }
}

/// Everything that loads the sample.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loading {
    /// A pressure on the convex hull of the element centres (a closed surface is
    /// needed: the sample must span a volume).
    pub pressure: Option<PressureSchedule>,
    /// Conditions, in order. Two that impose the same motion (translation or
    /// rotation) of an element, or a load on an element whose motion is imposed,
    /// are refused by [`Simulation::new`](crate::Simulation::new); loads add up.
    pub conditions: Vec<Condition>,
    /// The initial motion of sets of elements.
    pub initial: Vec<InitialMotion>,
}
