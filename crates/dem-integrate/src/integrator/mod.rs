//! Velocity Verlet with two rotation schemes, damping, conditions and blow-up
//! detection: the public types and the stepping loop here; the sweep between two
//! evaluations in `sweep`, the checks of a state in `health`, the exponential
//! map in `rotation`.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::conditions::{Condition, ConditionKind};
use crate::state::{CHUNK, Elements};

mod health;
mod rotation;
mod sweep;

use health::loads_finite;
use sweep::{FactorCache, Factors, Imposed, Sweep};
pub use sweep::{TILE, TileFold, fold_tiles};

/// What a force field's failure is: any error (a stage's, a kernel's), boxed so
/// that an implementation returns its own with `?`.
pub type LoadError = Box<dyn std::error::Error + Send + Sync>;

/// Computes the net force and torque on every element from the current state
/// (bonds, pressure, ...) of step `step`, at time `time` (s; `step x dt`, so a
/// resumed run sees the same times). Both slices are to be overwritten.
///
/// The integrator evaluates each step once, after its drift, when the elements hold
/// the step's positions and the half-kicked velocities `v(t - dt/2)` (what a field
/// needs for the work of its loads over the step); [`Integrator::initialize`]
/// evaluates the initial step.
pub trait ForceField {
    /// The loads of the state `elements` of step `step` at `time`, written into `force` and `torque`; an error stops the run.
    fn loads(
        &mut self,
        step: u64,
        time: f64,
        elements: &Elements,
        force: &mut [Vector3<f64>],
        torque: &mut [Vector3<f64>],
    ) -> Result<(), LoadError>;
}

/// How orientations advance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RotationScheme {
    /// The paper's Eq. 6: Verlet applied to the quaternion itself,
    /// `q(t+dt) = q + dt q' + dt^2/2 q''` with `q' = 1/2 w q` and
    /// `q'' = 1/2 (dw/dt) q - 1/4 |w|^2 q` from the angular momentum law, then
    /// normalised. The velocity half of Eq. 6 is carried on `w` (`w = 2 q' q*`).
    QuaternionVerlet,
    /// Angular-velocity Verlet: half kick of `w`, then `q(t+dt) = exp(dt w_half) q`
    /// (exact for a constant `w`, unit norm by construction), half kick.
    #[default]
    ExponentialMap,
}

impl RotationScheme {
    /// Every scheme, in the order a scene lists them.
    pub const ALL: [RotationScheme; 2] = [
        RotationScheme::ExponentialMap,
        RotationScheme::QuaternionVerlet,
    ];

    /// The name in a scene and in a run file's `rotation` attribute.
    pub fn name(self) -> &'static str {
        match self {
            RotationScheme::QuaternionVerlet => "quaternion_verlet",
            RotationScheme::ExponentialMap => "exponential_map",
        }
    }
}

/// Velocity-dependent damping for quasi-static runs; `None` for dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Damping {
    #[default]
    /// No damping.
    None,
    /// Cundall's local non-viscous damping: each force (torque) component is reduced
    /// by `coefficient` times its magnitude, against the velocity component's sign.
    /// `0 <= coefficient < 1`; 0.7 is the usual choice.
    LocalNonViscous {
        /// In `[0, 1)`.
        coefficient: f64,
    },
    /// Viscous damping of absolute velocities, `F -= rate m v`, `T -= rate I w`
    /// (`rate` in 1/s): velocities decay as `exp(-rate t)` without other forces.
    Viscous {
        /// 1/s.
        rate: f64,
    },
}

impl Damping {
    /// The name in a scene and in a run file's `damping` attribute.
    pub fn name(self) -> &'static str {
        match self {
            Damping::None => "none",
            Damping::LocalNonViscous { .. } => "local_non_viscous",
            Damping::Viscous { .. } => "viscous",
        }
    }

    /// The parameter's scene key and value: `damping_coefficient` (1) or
    /// `damping_rate` (1/s); `None` without damping.
    pub fn parameter(self) -> Option<(&'static str, f64)> {
        match self {
            Damping::None => None,
            Damping::LocalNonViscous { coefficient } => Some(("damping_coefficient", coefficient)),
            Damping::Viscous { rate } => Some(("damping_rate", rate)),
        }
    }
}

/// A run that went unstable: what, where and when.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Instability {
    /// A value of the state or a load is not finite.
    #[error("step {step}: element {element}: {quantity} is not finite")]
    NotFinite {
        /// The step.
        step: u64,
        /// The first element with a non-finite value.
        element: usize,
        /// Which value.
        quantity: &'static str,
    },
    #[error(
        "step {step}: kinetic energy {energy:.3e} J exceeds the ceiling {ceiling:.3e} J (fastest element {element}, {speed:.3e} m/s): the run is unstable; lower the time step"
    )]
    /// The kinetic energy rose above [`Integrator::energy_ceiling`].
    Runaway {
        /// The step.
        step: u64,
        /// The fastest element.
        element: usize,
        /// The kinetic energy (J).
        energy: f64,
        /// The ceiling (J).
        ceiling: f64,
        /// The fastest element's speed (m/s).
        speed: f64,
    },
    #[error(
        "step {step}: element {element} moved {distance:.3e} m in one step, more than its radius {radius:.3e} m: the run is unstable; lower the time step"
    )]
    /// An element moved more than its radius in one step.
    TooFast {
        /// The step.
        step: u64,
        /// The element.
        element: usize,
        /// How far it moved in the step (m).
        distance: f64,
        /// Its radius (m).
        radius: f64,
    },
    #[error(
        "step {step}: element {element} turned {angle:.3e} rad in one step, more than {MAX_TURN} rad (its surface moved more than its radius): the run is unstable, an element spinning near 2 pi per step would look still to its bonds; lower the time step"
    )]
    /// An element turned by more than [`MAX_TURN`] in one step.
    Spinning {
        /// The step.
        step: u64,
        /// The element.
        element: usize,
        /// Its rotation in the step, `|w| dt` (rad).
        angle: f64,
    },
    /// The force field refused the state.
    #[error("step {step}: force field: {message}")]
    Loads {
        /// The step.
        step: u64,
        /// What the force field said.
        message: String,
    },
}

/// The largest rotation of an element in one step, `|w| dt` (rad), before the run
/// is stopped as unstable: the rotational twin of the speed check (a sphere's
/// surface moving by its radius). A stable explicit run turns an element by a
/// small fraction of it: a rotational vibration of amplitude `A` turns by at most
/// `2 A` times the safety per step, so 1 rad needs an amplitude far beyond the
/// beams' range. Without it, an element spun up to 2 pi per step (a runaway)
/// aliases to rest: its bonds, which read orientations, see nothing.
pub const MAX_TURN: f64 = 1.0;

/// Advances [`Elements`] in time.
#[derive(Clone, Debug)]
pub struct Integrator {
    /// The time step (s).
    pub dt: f64,
    /// How orientations advance.
    pub rotation: RotationScheme,
    /// Velocity-dependent damping.
    pub damping: Damping,
    /// Fixed elements, imposed velocities, applied loads.
    pub conditions: Vec<Condition>,
    /// A kinetic energy above this (J) stops the run as unstable.
    pub energy_ceiling: Option<f64>,
    /// Steps taken.
    pub step: u64,
    /// Energy taken out by damping since the start (J): in each half kick, the
    /// damping force's impulse times the mean of the velocities before and after,
    /// which is its exact share of the kick's change of kinetic energy. Elements
    /// whose velocity a condition imposes are left out (their reaction does the
    /// work; see `dem-sim`'s energy balance). Stays 0 without damping.
    pub dissipated: f64,
    /// With damping, `dt/4 sum f . (v_after - v_before)` over the free elements,
    /// added for each closing half kick and taken away for each opening one (J):
    /// with it, the kinetic energy minus this balances the trapezoidal work of the
    /// loads exactly for linear loads (`dem-sim`'s energy balance). Without
    /// damping the sum telescopes to `dt^2/8 sum |f|^2/m` of the state, and it is
    /// not kept.
    pub kick_gap: f64,
    /// [`Factors`] and what they were formed from, kept between calls.
    factors: FactorCache,
}

/// A time step refused against the stable limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "time step {dt:.3e} s exceeds the stable limit {limit:.3e} s (safety {safety} x critical {critical:.3e} s; stiffest bonds at element {element}); lower it, or force it knowingly"
)]
pub struct TimeStepRefused {
    /// The time step asked for (s).
    pub dt: f64,
    /// The limit it exceeds (s).
    pub limit: f64,
    /// The safety factor of the limit.
    pub safety: f64,
    /// The stable estimate (s).
    pub critical: f64,
    /// The element that sets it.
    pub element: usize,
}

impl Integrator {
    /// An integrator whose `dt` is checked against `safety x stable.critical`: above
    /// it, refused unless `force` (then the caller must say so to its user).
    pub fn checked(
        dt: f64,
        rotation: RotationScheme,
        stable: &crate::StableTimeStep,
        safety: f64,
        force: bool,
    ) -> Result<Self, TimeStepRefused> {
        let limit = safety * stable.critical;
        if !(dt > 0.0 && dt.is_finite()) || (dt > limit && !force) {
            return Err(TimeStepRefused {
                dt,
                limit,
                safety,
                critical: stable.critical,
                element: stable.element,
            });
        }
        Ok(Self::new(dt, rotation))
    }

    /// The current time, `step x dt` (s): computed, never accumulated, so that it
    /// is exact and the same after a restart.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// An integrator of step `dt` (s), unchecked.
    pub fn new(dt: f64, rotation: RotationScheme) -> Self {
        Integrator {
            dt,
            rotation,
            damping: Damping::None,
            conditions: Vec::new(),
            energy_ceiling: None,
            step: 0,
            dissipated: 0.0,
            kick_gap: 0.0,
            factors: FactorCache::default(),
        }
    }

    /// Imposes the kinematic conditions on the initial velocities, then computes the
    /// initial loads; call once before stepping.
    pub fn initialize(
        &self,
        el: &mut Elements,
        field: &mut impl ForceField,
    ) -> Result<(), Instability> {
        self.constrain(el);
        self.evaluate(el, field)
    }

    fn evaluate(&self, el: &mut Elements, field: &mut impl ForceField) -> Result<(), Instability> {
        let mut force = std::mem::take(&mut el.force);
        let mut torque = std::mem::take(&mut el.torque);
        force.resize(el.len(), Vector3::zeros());
        torque.resize(el.len(), Vector3::zeros());
        let r = field.loads(self.step, self.time(), el, &mut force, &mut torque);
        el.force = force;
        el.torque = torque;
        r.map_err(|e| Instability::Loads {
            step: self.step,
            message: e.to_string(),
        })?;
        // A non-finite load is caught where it appears, before it spreads. The fast
        // pass only says whether there is one; the slow one finds it.
        let all_finite = el
            .force
            .par_chunks(CHUNK)
            .zip(el.torque.par_chunks(CHUNK))
            .all(|(f, t)| loads_finite(f, t));
        let bad = (!all_finite)
            .then(|| {
                (0..el.len()).into_par_iter().find_first(|&i| {
                    !(el.force[i].iter().all(|v| v.is_finite())
                        && el.torque[i].iter().all(|v| v.is_finite()))
                })
            })
            .flatten();
        if let Some(i) = bad {
            let quantity = if el.force[i].iter().all(|v| v.is_finite()) {
                "torque"
            } else {
                "force"
            };
            return Err(Instability::NotFinite {
                step: self.step,
                element: i,
                quantity,
            });
        }
        let time = self.time();
        for c in &self.conditions {
            let on_axes =
                |v: Vector3<f64>| Vector3::from_fn(|k, _| if c.axes[k] { v[k] } else { 0.0 });
            match c.kind {
                ConditionKind::Force(f) => {
                    let f = on_axes(f) * c.factor(time);
                    c.elements.iter().for_each(|&i| el.force[i as usize] += f)
                }
                ConditionKind::Torque(t) => {
                    let t = on_axes(t) * c.factor(time);
                    c.elements.iter().for_each(|&i| el.torque[i as usize] += t)
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// One step of `dt`: kick, drift, loads, kick (velocity Verlet, Eq. 5).
    pub fn step(
        &mut self,
        el: &mut Elements,
        field: &mut impl ForceField,
    ) -> Result<(), Instability> {
        self.advance(el, field, self.step + 1, |_| true).map(|_| ())
    }

    /// Steps until `step == target`, or until `go_on(step)`, asked before each step,
    /// says to stop; `Ok(true)` when `target` is reached. The states are those of
    /// [`step`](Self::step) called as many times, bit for bit.
    ///
    /// Why: a step sweeps the element arrays (168 bytes an element, more than the L2
    /// of this machine at 20 000 elements) for each of its stages. Here the second
    /// half of one step (kick, conditions, checks) and the first half of the next
    /// (kick, conditions, drift, rotation) run tile by tile (`TILE` elements that
    /// stay in L1) in one sweep. Each element goes through the same operations in
    /// the same order, so nothing changes but the memory traffic.
    pub fn advance(
        &mut self,
        el: &mut Elements,
        field: &mut impl ForceField,
        target: u64,
        go_on: impl FnMut(u64) -> bool,
    ) -> Result<bool, Instability> {
        self.advance_folding(el, field, target, go_on, None)
    }

    /// [`advance`](Self::advance) with the sweeps' sums over the elements (the
    /// damping's energy, [`kick_gap`](Self::kick_gap)) handed to `fold` tile by
    /// tile: a rank of a decomposed run folds them with the other ranks', so
    /// that its totals are the serial run's ([`TileFold`]).
    pub fn advance_folded(
        &mut self,
        el: &mut Elements,
        field: &mut impl ForceField,
        target: u64,
        go_on: impl FnMut(u64) -> bool,
        fold: &mut dyn TileFold,
    ) -> Result<bool, Instability> {
        self.advance_folding(el, field, target, go_on, Some(fold))
    }

    fn advance_folding(
        &mut self,
        el: &mut Elements,
        field: &mut impl ForceField,
        target: u64,
        mut go_on: impl FnMut(u64) -> bool,
        fold: Option<&mut dyn TileFold>,
    ) -> Result<bool, Instability> {
        if self.step >= target {
            return Ok(true);
        }
        if !go_on(self.step) {
            return Ok(false);
        }
        let plan = self.imposed_plan();
        let mut cache = std::mem::take(&mut self.factors);
        cache.refresh(self.dt, el);
        let result = self.advance_with(el, field, target, go_on, (&cache.factors, &plan), fold);
        self.factors = cache;
        result
    }

    /// [`advance`](Self::advance) once its first step is granted.
    fn advance_with(
        &mut self,
        el: &mut Elements,
        field: &mut impl ForceField,
        target: u64,
        mut go_on: impl FnMut(u64) -> bool,
        (factors, plan): (&Factors, &ImposedPlan),
        mut fold: Option<&mut dyn TileFold>,
    ) -> Result<bool, Instability> {
        // The damping's share of each half kick is added in the order of the kicks
        // (a step's closing kick, then the next one's opening kick), so the total
        // is the same bits however the run is cut into calls.
        let mut sweep = |it: &mut Self, el: &mut Elements, what, m: &Values| {
            let [close, open, closing_kick, opening_kick] =
                it.sweep(el, factors, &m.close, &m.open, what, fold.as_deref_mut())?;
            it.dissipated += close;
            it.dissipated += open;
            it.kick_gap += closing_kick;
            it.kick_gap -= opening_kick;
            Ok::<(), Instability>(())
        };
        // Constant conditions are resolved once; ramped ones at every step.
        let mut values = self.values(plan, self.step);
        sweep(self, el, Sweep::Open, &values)?;
        loop {
            self.step += 1;
            if let Err(e) = self.evaluate(el, field) {
                // A force field that fails on a state gone non-finite: report the state.
                return Err(self.check(el, factors).err().unwrap_or(e));
            }
            if plan.time_dependent {
                values = self.values(plan, self.step);
            }
            if self.step < target && go_on(self.step) {
                sweep(self, el, Sweep::CloseOpen, &values)?;
            } else {
                sweep(self, el, Sweep::Close, &values)?;
                return Ok(self.step >= target);
            }
        }
    }

    /// Which condition imposes each component of each element: every condition in
    /// order, a later one taking over a component an earlier one imposed.
    fn imposed_plan(&self) -> ImposedPlan {
        let mut by_element: BTreeMap<u32, [Option<u32>; 6]> = BTreeMap::new();
        for (k, c) in self.conditions.iter().enumerate() {
            let on = c.imposed_components();
            if !on.iter().any(|&b| b) {
                continue;
            }
            for &e in &c.elements {
                let slot = by_element.entry(e).or_insert([None; 6]);
                for (s, &b) in slot.iter_mut().zip(&on) {
                    if b {
                        *s = Some(k as u32);
                    }
                }
            }
        }
        ImposedPlan {
            slots: by_element.into_iter().collect(),
            time_dependent: self.conditions.iter().any(|c| c.time_dependent()),
        }
    }

    /// The imposed components around `step`: after its closing kick (the velocity
    /// at `step dt`) and for its drift (over `[step dt, (step + 1) dt]`).
    fn values(&self, plan: &ImposedPlan, step: u64) -> Values {
        let t = step as f64 * self.dt;
        let per_condition: Vec<[[Option<f64>; 6]; 2]> = self
            .conditions
            .iter()
            .map(|c| {
                let [drift, _] = c.components(t, t + self.dt);
                let [_, at_t] = c.components(t - self.dt, t);
                [drift, at_t]
            })
            .collect();
        let pick = |which: usize| {
            plan.slots
                .iter()
                .map(|(e, src)| {
                    let get = |c: usize| src[c].and_then(|k| per_condition[k as usize][which][c]);
                    Imposed {
                        element: *e as usize,
                        velocity: [get(0), get(1), get(2)],
                        angular_velocity: [get(3), get(4), get(5)],
                    }
                })
                .collect()
        };
        Values {
            open: pick(0),
            close: pick(1),
        }
    }

    /// The kinetic energy of the imposed velocity components at `step`, from the
    /// conditions' values (J): what the reactions that change them put in.
    pub fn imposed_kinetic(&self, el: &Elements, step: u64) -> f64 {
        if !self.conditions.iter().any(|c| c.time_dependent()) {
            return 0.0;
        }
        let mut e = 0.0;
        for m in self.values(&self.imposed_plan(), step).close {
            let (mass, inertia) = (el.mass[m.element], el.inertia[m.element]);
            for c in 0..3 {
                e += 0.5 * mass * m.velocity[c].map_or(0.0, |v| v * v);
                e += 0.5 * inertia * m.angular_velocity[c].map_or(0.0, |w| w * w);
            }
        }
        e
    }

    /// Imposes the kinematic conditions on velocities (at the current step).
    fn constrain(&self, el: &mut Elements) {
        for m in self.values(&self.imposed_plan(), self.step).close {
            for c in 0..3 {
                if let Some(v) = m.velocity[c] {
                    el.velocity[m.element][c] = v;
                }
                if let Some(w) = m.angular_velocity[c] {
                    el.angular_velocity[m.element][c] = w;
                }
            }
        }
    }
}

/// Which condition imposes each component `[vx, vy, vz, wx, wy, wz]` of each
/// element whose motion is (partly) imposed, by element.
struct ImposedPlan {
    slots: Vec<(u32, [Option<u32>; 6])>,
    time_dependent: bool,
}

/// The imposed components at a step: after its closing kick, and for its drift.
struct Values {
    close: Vec<Imposed>,
    open: Vec<Imposed>,
}
