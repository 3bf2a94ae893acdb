//! Velocity Verlet with two rotation schemes, damping, conditions and blow-up
//! detection.

use std::collections::BTreeMap;
use std::ops::Range;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::conditions::{Condition, ConditionKind};
use crate::state::{CHUNK, Elements};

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
    ) -> Result<(), String>;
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
    /// The force field refused the state.
    #[error("step {step}: force field: {message}")]
    Loads {
        /// The step.
        step: u64,
        /// What the force field said.
        message: String,
    },
}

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
    "time step {dt:.3e} s exceeds the stable limit {limit:.3e} s (safety {safety} x critical {critical:.3e} s, set by element {element}); lower it, or force it knowingly"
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
        r.map_err(|message| Instability::Loads {
            step: self.step,
            message,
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
        for c in &self.conditions {
            match c.kind {
                ConditionKind::Force(f) => {
                    c.elements.iter().for_each(|&i| el.force[i as usize] += f)
                }
                ConditionKind::Torque(t) => {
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
    /// (kick, conditions, drift, rotation) run tile by tile ([`TILE`] elements that
    /// stay in L1) in one sweep. Each element goes through the same operations in
    /// the same order, so nothing changes but the memory traffic.
    pub fn advance(
        &mut self,
        el: &mut Elements,
        field: &mut impl ForceField,
        target: u64,
        mut go_on: impl FnMut(u64) -> bool,
    ) -> Result<bool, Instability> {
        if self.step >= target {
            return Ok(true);
        }
        if !go_on(self.step) {
            return Ok(false);
        }
        let imposed = self.imposed();
        let mut cache = std::mem::take(&mut self.factors);
        cache.refresh(self.dt, el);
        let result = self.advance_with(el, field, target, go_on, &cache.factors, &imposed);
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
        factors: &Factors,
        imposed: &[Imposed],
    ) -> Result<bool, Instability> {
        // The damping's share of each half kick is added in the order of the kicks
        // (a step's closing kick, then the next one's opening kick), so the total
        // is the same bits however the run is cut into calls.
        let sweep = |it: &mut Self, el: &mut Elements, what| {
            let [close, open, closing_kick, opening_kick] = it.sweep(el, factors, imposed, what)?;
            it.dissipated += close;
            it.dissipated += open;
            it.kick_gap += closing_kick;
            it.kick_gap -= opening_kick;
            Ok::<(), Instability>(())
        };
        sweep(self, el, Sweep::Open)?;
        loop {
            self.step += 1;
            if let Err(e) = self.evaluate(el, field) {
                // A force field that fails on a state gone non-finite: report the state.
                return Err(self.check(el, factors).err().unwrap_or(e));
            }
            if self.step < target && go_on(self.step) {
                sweep(self, el, Sweep::CloseOpen)?;
            } else {
                sweep(self, el, Sweep::Close)?;
                return Ok(self.step >= target);
            }
        }
    }

    /// The kinematic conditions resolved per element, by element: what imposing
    /// every condition in scene order leaves.
    fn imposed(&self) -> Vec<Imposed> {
        let mut by_element: BTreeMap<u32, Imposed> = BTreeMap::new();
        for c in &self.conditions {
            let (v, w) = match c.kind {
                ConditionKind::Fixed => (Some(Vector3::zeros()), Some(Vector3::zeros())),
                ConditionKind::Velocity(v) => (Some(v), None),
                ConditionKind::AngularVelocity(w) => (None, Some(w)),
                ConditionKind::Force(_) | ConditionKind::Torque(_) => continue,
            };
            for &e in &c.elements {
                let slot = by_element.entry(e).or_insert(Imposed {
                    element: e as usize,
                    velocity: None,
                    angular_velocity: None,
                });
                slot.velocity = v.or(slot.velocity);
                slot.angular_velocity = w.or(slot.angular_velocity);
            }
        }
        by_element.into_values().collect()
    }

    /// Imposes the kinematic conditions on velocities.
    fn constrain(&self, el: &mut Elements) {
        for m in self.imposed() {
            if let Some(v) = m.velocity {
                el.velocity[m.element] = v;
            }
            if let Some(w) = m.angular_velocity {
                el.angular_velocity[m.element] = w;
            }
        }
    }

    /// One sweep over the elements, tile by tile, in parallel parts of [`CHUNK`].
    /// A tile found unhealthy at the end of a step is not advanced further, so that
    /// the element at fault is then found in the state it had.
    fn sweep(
        &self,
        el: &mut Elements,
        factors: &Factors,
        imposed: &[Imposed],
        what: Sweep,
    ) -> Result<[f64; 4], Instability> {
        let energy = self.energy_ceiling.is_some() && what != Sweep::Open;
        let found: Vec<Found> = parts(el, factors)
            .into_par_iter()
            .map(|p| {
                // Compiled for AVX-512 too, chosen at run time; plain products and
                // sums only, so both give the same bits.
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx512f") {
                    #[target_feature(enable = "avx512f")]
                    fn wide(it: &Integrator, p: Part, m: &[Imposed], w: Sweep, e: bool) -> Found {
                        it.sweep_part(p, m, w, e)
                    }
                    // SAFETY: the processor has AVX-512F (checked above).
                    return unsafe { wide(self, p, imposed, what, energy) };
                }
                self.sweep_part(p, imposed, what, energy)
            })
            .collect();
        self.verdict(el, &found, energy)?;
        Ok(found.iter().fold([0.0; 4], |a, f| {
            [
                a[0] + f.dissipated[0],
                a[1] + f.dissipated[1],
                a[2] + f.kicked[0],
                a[3] + f.kicked[1],
            ]
        }))
    }

    /// [`sweep`](Self::sweep) on one part, tile by tile.
    #[inline(always)]
    fn sweep_part(&self, mut p: Part, imposed: &[Imposed], what: Sweep, energy: bool) -> Found {
        let mut found = Found::default();
        for start in (0..p.len()).step_by(TILE) {
            let r = start..(start + TILE).min(p.len());
            let here = within(imposed, p.first + r.start..p.first + r.end);
            if what != Sweep::Open {
                let (taken, kicked) = self.kick(&mut p, r.clone(), here);
                found.dissipated[0] += taken;
                found.kicked[0] += kicked;
                p.constrain(here);
                let v = p.view(r.clone());
                if !v.healthy(self.dt) {
                    found.unhealthy.push(p.first + r.start..p.first + r.end);
                    continue;
                }
                if energy {
                    v.add_energy(&mut found);
                }
                if what == Sweep::Close {
                    continue;
                }
            }
            if self.rotation == RotationScheme::QuaternionVerlet {
                self.quaternion_verlet(&mut p, r.clone(), here);
            }
            let (taken, kicked) = self.kick(&mut p, r.clone(), here);
            found.dissipated[1] += taken;
            found.kicked[1] += kicked;
            p.constrain(here);
            let dt = self.dt;
            // On the components as one array: the loop then vectorises with whole
            // vector loads, not gathers of every third number.
            let (x, v) = (&mut p.x[r.clone()], &p.v[r.clone()]);
            let x: &mut [f64] = bytemuck::cast_slice_mut(x);
            for (x, v) in x.iter_mut().zip(bytemuck::cast_slice::<_, f64>(v)) {
                *x += v * dt;
            }
            if self.rotation == RotationScheme::ExponentialMap {
                rotate_with(&mut p.q[r.clone()], &p.w[r], dt);
            }
        }
        found
    }

    /// Half a velocity kick with the current loads, damped. Returns, over the
    /// tile's free elements, the energy the damping took out and `dt/4 sum f .
    /// (v_after - v_before)` (J); both 0 without damping.
    #[inline(always)]
    fn kick(&self, p: &mut Part, r: Range<usize>, imposed: &[Imposed]) -> (f64, f64) {
        if self.damping == Damping::None {
            // Componentwise, on the components as one array: the loop then
            // vectorises with whole vector loads, not gathers of every third number.
            let (v, w) = (&mut p.v[r.clone()], &mut p.w[r.clone()]);
            kick_flat(v, &p.f[r.clone()], &p.kv[r.clone()], |f, _| f);
            kick_flat(w, &p.t[r.clone()], &p.kw[r], |f, _| f);
            return (0.0, 0.0);
        }
        // The share of elements whose velocity is imposed, formed before the kick
        // from the same operations, is taken out again.
        let mut imposed_share = [0.0; 2];
        let mut leave_out = |(vb, d): (Vector3<f64>, f64), v: Vector3<f64>, f: Vector3<f64>| {
            imposed_share[0] += d;
            imposed_share[1] += f.dot(&(vb - v));
        };
        for m in imposed {
            let k = m.element - p.first;
            if m.velocity.is_some() {
                let kicked = self.damped_kick(p.v[k], p.f[k], p.kv[k][0], p.m[k]);
                leave_out(kicked, p.v[k], p.f[k]);
            }
            if m.angular_velocity.is_some() {
                let kicked = self.damped_kick(p.w[k], p.t[k], p.kw[k][0], p.inertia[k]);
                leave_out(kicked, p.w[k], p.t[k]);
            }
        }
        let (v, w) = (&mut p.v[r.clone()], &mut p.w[r.clone()]);
        let (f, t) = (&p.f[r.clone()], &p.t[r.clone()]);
        let (kv, kw) = (&p.kv[r.clone()], &p.kw[r.clone()]);
        let taken = match self.damping {
            Damping::LocalNonViscous { coefficient } => {
                let local = |f: f64, v: f64| f - coefficient * f.abs() * sign(v);
                let (a, b) = (
                    damping_share(v, f, kv, local),
                    damping_share(w, t, kw, local),
                );
                kick_flat(v, f, kv, local);
                kick_flat(w, t, kw, local);
                [a[0] + b[0], a[1] + b[1]]
            }
            _ => {
                let (m, inertia) = (&p.m[r.clone()], &p.inertia[r]);
                let mut taken = [0.0; 2];
                for k in 0..v.len() {
                    let (vb, dv) = self.damped_kick(v[k], f[k], kv[k][0], m[k]);
                    let (wb, dw) = self.damped_kick(w[k], t[k], kw[k][0], inertia[k]);
                    taken[0] += dv + dw;
                    taken[1] += f[k].dot(&(vb - v[k])) + t[k].dot(&(wb - w[k]));
                    (v[k], w[k]) = (vb, wb);
                }
                taken
            }
        };
        let q = 0.25 * self.dt;
        (
            (taken[0] - imposed_share[0]) * q,
            (taken[1] - imposed_share[1]) * q,
        )
    }

    /// One element's damped half kick: the new velocity, and the damping's share of
    /// the kick in units of `4 / dt` J (`(f - f_damped) . (v_before + v_after)`).
    #[inline(always)]
    fn damped_kick(
        &self,
        v: Vector3<f64>,
        f: Vector3<f64>,
        k: f64,
        inertia: f64,
    ) -> (Vector3<f64>, f64) {
        match self.damping {
            Damping::LocalNonViscous { coefficient } => {
                let fd = Vector3::from_fn(|c, _| f[c] - coefficient * f[c].abs() * sign(v[c]));
                let vb = Vector3::from_fn(|c, _| v[c] + fd[c] * k);
                (vb, (0..3).map(|c| (f[c] - fd[c]) * (v[c] + vb[c])).sum())
            }
            _ => {
                let fd = damped(self.damping, f, v, inertia);
                let vb = v + fd * k;
                (vb, (f - fd).dot(&(v + vb)))
            }
        }
    }

    /// Eq. 6 on the tile's orientations; it needs `w(t)` and `dw/dt(t)`, so it runs
    /// before the kick. Elements whose rotation is prescribed (fixed, imposed spin)
    /// have no angular acceleration.
    fn quaternion_verlet(&self, p: &mut Part, r: Range<usize>, imposed: &[Imposed]) {
        let dt = self.dt;
        for k in r {
            let i = p.first + k;
            let w = p.w[k];
            let prescribed = imposed
                .binary_search_by_key(&i, |m| m.element)
                .is_ok_and(|j| imposed[j].angular_velocity.is_some());
            let alpha = if prescribed {
                Vector3::zeros()
            } else {
                damped(self.damping, p.t[k], w, p.inertia[k]) / p.inertia[k]
            };
            let qv = p.q[k].into_inner();
            let wq = Quaternion::from_imag(w) * qv;
            let d1 = wq * 0.5;
            let d2 = Quaternion::from_imag(alpha) * qv * 0.5 - qv * (0.25 * w.norm_squared());
            p.q[k] = UnitQuaternion::new_normalize(qv + d1 * dt + d2 * (0.5 * dt * dt));
        }
    }

    /// Stops on a non-finite value or a kinetic energy above the ceiling.
    fn check(&self, el: &Elements, factors: &Factors) -> Result<(), Instability> {
        let energy = self.energy_ceiling.is_some();
        let found: Vec<Found> = (0..el.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let r = c * CHUNK..((c + 1) * CHUNK).min(el.len());
                let v = View::of(el, factors, r.clone());
                let mut found = Found::default();
                if !v.healthy(self.dt) {
                    found.unhealthy.push(r);
                } else if energy {
                    v.add_energy(&mut found);
                }
                found
            })
            .collect();
        self.verdict(el, &found, energy)
    }

    /// What the checks of a sweep found, as the run's error: a non-finite value or
    /// an element too fast first, then a kinetic energy above the ceiling.
    fn verdict(&self, el: &Elements, found: &[Found], energy: bool) -> Result<(), Instability> {
        let unhealthy: Vec<Range<usize>> = found
            .iter()
            .flat_map(|f| f.unhealthy.iter().cloned())
            .collect();
        if !unhealthy.is_empty() {
            return self.locate_unhealthy(el, &unhealthy);
        }
        if let (true, Some(ceiling)) = (energy, self.energy_ceiling) {
            // Summed as `Elements::kinetic_energy`: chunk by chunk, then in order.
            let (et, er) = found
                .iter()
                .fold((0.0, 0.0), |a, f| (a.0 + f.energy.0, a.1 + f.energy.1));
            if et + er > ceiling {
                let (element, v2) = found
                    .iter()
                    .map(|f| f.fastest)
                    .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                return Err(Instability::Runaway {
                    step: self.step,
                    element,
                    energy: et + er,
                    ceiling,
                    speed: v2.sqrt(),
                });
            }
        }
        Ok(())
    }

    /// The first element of `ranges` with a non-finite value, or else the first
    /// moving too fast, as an error.
    fn locate_unhealthy(&self, el: &Elements, ranges: &[Range<usize>]) -> Result<(), Instability> {
        let all = || ranges.iter().flat_map(|r| r.clone());
        let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        let bad = all().find(|&i| {
            !(finite(&el.position[i])
                && finite(&el.velocity[i])
                && finite(&el.angular_velocity[i])
                && el.orientation[i].coords.iter().all(|v| v.is_finite()))
        });
        if let Some(i) = bad {
            let quantity = if !finite(&el.position[i]) {
                "position"
            } else if !finite(&el.velocity[i]) {
                "velocity"
            } else if !finite(&el.angular_velocity[i]) {
                "angular velocity"
            } else {
                "orientation"
            };
            return Err(Instability::NotFinite {
                step: self.step,
                element: i,
                quantity,
            });
        }
        // No stable explicit run moves an element by its own radius in one step
        // (spheres: r^2 = 5/2 I/m); an unstable one does long before it overflows.
        let dt2 = self.dt * self.dt;
        let fast =
            all().find(|&i| el.velocity[i].norm_squared() * dt2 > 2.5 * el.inertia[i] / el.mass[i]);
        if let Some(i) = fast {
            return Err(Instability::TooFast {
                step: self.step,
                element: i,
                distance: el.velocity[i].norm() * self.dt,
                radius: (2.5 * el.inertia[i] / el.mass[i]).sqrt(),
            });
        }
        Ok(())
    }
}

/// Elements per tile of a sweep: a tile's state (224 bytes an element with the factors, 28 KiB) stays
/// in L1 while every stage of the sweep runs over it.
const TILE: usize = 128;

/// A kinematic condition resolved on one element.
#[derive(Clone, Copy, Debug)]
struct Imposed {
    element: usize,
    velocity: Option<Vector3<f64>>,
    angular_velocity: Option<Vector3<f64>>,
}

/// The entries of `imposed` (sorted by element) in `range`.
fn within(imposed: &[Imposed], range: Range<usize>) -> &[Imposed] {
    let lo = imposed.partition_point(|m| m.element < range.start);
    let hi = imposed.partition_point(|m| m.element < range.end);
    &imposed[lo..hi]
}

/// What a sweep does to each tile.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Sweep {
    /// The first half of a step: (Eq. 6,) kick, conditions, drift, (rotation).
    Open,
    /// The second half: kick, conditions, checks.
    Close,
    /// The second half of a step, then the first half of the next.
    CloseOpen,
}

/// What the checks of a sweep found in one part, at the end of the step it closed.
#[derive(Default)]
struct Found {
    /// Tiles with a non-finite value or an element too fast.
    unhealthy: Vec<Range<usize>>,
    /// Kinetic energy of translation and rotation, summed as `Elements::kinetic_energy`.
    energy: (f64, f64),
    /// The first element of largest `|v|^2`, and that value.
    fastest: (usize, f64),
    /// Energy taken by damping in the closing and in the opening kicks (J).
    dissipated: [f64; 2],
    /// [`Integrator::kick_gap`]'s shares of the closing and the opening kicks.
    kicked: [f64; 2],
}

/// Per element, `(dt/2) / m` and `(dt/2) / I`, each three times (one per
/// component, so that the kicks run on the components as one array), and
/// `5/2 I / m`, the square of the radius a step must not exceed: the kick's and
/// the speed check's quotients, formed once instead of three divisions per element
/// and step (the same bits).
#[derive(Clone, Debug, Default)]
struct Factors {
    kv: Vec<[f64; 3]>,
    kw: Vec<[f64; 3]>,
    limit: Vec<f64>,
}

/// [`Factors`] with the time step, masses and inertias they were formed from:
/// formed again only when one of these changed (the state's fields are public).
#[derive(Clone, Debug, Default)]
struct FactorCache {
    dt: f64,
    mass: Vec<f64>,
    inertia: Vec<f64>,
    factors: Factors,
}

impl FactorCache {
    fn refresh(&mut self, dt: f64, el: &Elements) {
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        if dt.to_bits() == self.dt.to_bits()
            && same(&self.mass, &el.mass)
            && same(&self.inertia, &el.inertia)
        {
            return;
        }
        let h = 0.5 * dt;
        self.factors = Factors {
            kv: el.mass.par_iter().map(|&m| [h / m; 3]).collect(),
            kw: el.inertia.par_iter().map(|&i| [h / i; 3]).collect(),
            limit: el
                .mass
                .par_iter()
                .zip(el.inertia.par_iter())
                .map(|(&m, &i)| 2.5 * i / m)
                .collect(),
        };
        (self.dt, self.mass, self.inertia) = (dt, el.mass.clone(), el.inertia.clone());
    }
}

/// `v += damped(f, v) k` on every component, the vectors seen as one array.
#[inline(always)]
fn kick_flat(
    v: &mut [Vector3<f64>],
    f: &[Vector3<f64>],
    k: &[[f64; 3]],
    damped: impl Fn(f64, f64) -> f64,
) {
    let v: &mut [f64] = bytemuck::cast_slice_mut(v);
    let (f, k): (&[f64], &[f64]) = (bytemuck::cast_slice(f), bytemuck::cast_slice(k));
    for ((v, f), k) in v.iter_mut().zip(f).zip(k) {
        *v += damped(*f, *v) * k;
    }
}

/// What [`kick_flat`] with `damped` would do to `v`, as two sums over the
/// components: `(f - damped) (v_before + v_after)` and `f (v_after - v_before)`.
/// Read only, before the kick (the same operations give the same `v_after`), and
/// in eight lanes so that the loop vectorises as the kick itself does.
#[inline(always)]
fn damping_share(
    v: &[Vector3<f64>],
    f: &[Vector3<f64>],
    k: &[[f64; 3]],
    damped: impl Fn(f64, f64) -> f64,
) -> [f64; 2] {
    const L: usize = 8;
    let v: &[f64] = bytemuck::cast_slice(v);
    let (f, k): (&[f64], &[f64]) = (bytemuck::cast_slice(f), bytemuck::cast_slice(k));
    let (mut taken, mut kicked) = ([0.0; L], [0.0; L]);
    let term = |c: usize| {
        let (v, f) = (v[c], f[c]);
        let fd = damped(f, v);
        let vb = v + fd * k[c];
        ((f - fd) * (v + vb), f * (vb - v))
    };
    let full = v.len() - v.len() % L;
    for ((v, f), k) in v[..full]
        .chunks_exact(L)
        .zip(f[..full].chunks_exact(L))
        .zip(k[..full].chunks_exact(L))
    {
        for l in 0..L {
            let fd = damped(f[l], v[l]);
            let vb = v[l] + fd * k[l];
            taken[l] += (f[l] - fd) * (v[l] + vb);
            kicked[l] += f[l] * (vb - v[l]);
        }
    }
    for c in full..v.len() {
        let (t, q) = term(c);
        taken[0] += t;
        kicked[0] += q;
    }
    [taken.iter().sum(), kicked.iter().sum()]
}

/// One parallel part of the state: elements `first..first + len`, disjoint slices.
struct Part<'a> {
    first: usize,
    x: &'a mut [Vector3<f64>],
    v: &'a mut [Vector3<f64>],
    w: &'a mut [Vector3<f64>],
    q: &'a mut [UnitQuaternion<f64>],
    f: &'a [Vector3<f64>],
    t: &'a [Vector3<f64>],
    m: &'a [f64],
    inertia: &'a [f64],
    /// [`Factors`].
    kv: &'a [[f64; 3]],
    kw: &'a [[f64; 3]],
    limit: &'a [f64],
}

impl Part<'_> {
    fn len(&self) -> usize {
        self.x.len()
    }

    fn constrain(&mut self, imposed: &[Imposed]) {
        for m in imposed {
            let k = m.element - self.first;
            if let Some(v) = m.velocity {
                self.v[k] = v;
            }
            if let Some(w) = m.angular_velocity {
                self.w[k] = w;
            }
        }
    }

    fn view(&self, r: Range<usize>) -> View<'_> {
        View {
            first: self.first + r.start,
            x: &self.x[r.clone()],
            v: &self.v[r.clone()],
            w: &self.w[r.clone()],
            q: &self.q[r.clone()],
            m: &self.m[r.clone()],
            inertia: &self.inertia[r.clone()],
            limit: &self.limit[r],
        }
    }
}

/// The state in parts of [`CHUNK`] elements.
fn parts<'a>(el: &'a mut Elements, factors: &'a Factors) -> Vec<Part<'a>> {
    let n = el.len();
    let mut parts = Vec::with_capacity(n.div_ceil(CHUNK));
    let (mut x, mut v) = (&mut el.position[..], &mut el.velocity[..]);
    let (mut w, mut q) = (&mut el.angular_velocity[..], &mut el.orientation[..]);
    for first in (0..n).step_by(CHUNK) {
        let len = CHUNK.min(n - first);
        let r = first..first + len;
        let (xs, xr) = std::mem::take(&mut x).split_at_mut(len);
        let (vs, vr) = std::mem::take(&mut v).split_at_mut(len);
        let (ws, wr) = std::mem::take(&mut w).split_at_mut(len);
        let (qs, qr) = std::mem::take(&mut q).split_at_mut(len);
        (x, v, w, q) = (xr, vr, wr, qr);
        parts.push(Part {
            first,
            x: xs,
            v: vs,
            w: ws,
            q: qs,
            f: &el.force[r.clone()],
            t: &el.torque[r.clone()],
            m: &el.mass[r.clone()],
            inertia: &el.inertia[r.clone()],
            kv: &factors.kv[r.clone()],
            kw: &factors.kw[r.clone()],
            limit: &factors.limit[r],
        });
    }
    parts
}

/// Elements `first..first + len` of the state, read only: what the checks read.
struct View<'a> {
    first: usize,
    x: &'a [Vector3<f64>],
    v: &'a [Vector3<f64>],
    w: &'a [Vector3<f64>],
    q: &'a [UnitQuaternion<f64>],
    m: &'a [f64],
    inertia: &'a [f64],
    limit: &'a [f64],
}

impl View<'_> {
    fn of<'a>(el: &'a Elements, factors: &'a Factors, r: Range<usize>) -> View<'a> {
        View {
            first: r.start,
            x: &el.position[r.clone()],
            v: &el.velocity[r.clone()],
            w: &el.angular_velocity[r.clone()],
            q: &el.orientation[r.clone()],
            m: &el.mass[r.clone()],
            inertia: &el.inertia[r.clone()],
            limit: &factors.limit[r],
        }
    }

    /// No non-finite value and no element moving its radius in one step.
    #[inline(always)]
    fn healthy(&self, dt: f64) -> bool {
        let dt2 = dt * dt;
        nan_free(self.x.len(), |k| {
            let q = &self.q[k].coords;
            let too_fast = self.v[k].norm_squared() * dt2 > self.limit[k];
            poison(&self.x[k])
                + poison(&self.v[k])
                + poison(&self.w[k])
                + (q.x + q.y + q.z + q.w) * 0.0
                + if too_fast { f64::NAN } else { 0.0 }
        })
    }

    /// Adds the kinetic energy and the fastest element to `found`.
    #[inline(always)]
    fn add_energy(&self, found: &mut Found) {
        for k in 0..self.x.len() {
            let v2 = self.v[k].norm_squared();
            found.energy.0 += 0.5 * self.m[k] * v2;
            found.energy.1 += 0.5 * self.inertia[k] * self.w[k].norm_squared();
            if v2 > found.fastest.1 {
                found.fastest = (self.first + k, v2);
            }
        }
    }
}

/// `0` for a finite vector, NaN otherwise (`0 x inf` and `0 x NaN` are NaN).
#[inline]
fn poison(v: &Vector3<f64>) -> f64 {
    (v.x + v.y + v.z) * 0.0
}

/// Rotations per step (rad) up to which [`rotate`] uses the series.
const SERIES_LIMIT: f64 = 1e-2;

/// Whether a rotation of squared angle `a2` is served by the series (not NaN).
#[inline(always)]
fn in_series(a2: f64) -> bool {
    a2 < SERIES_LIMIT * SERIES_LIMIT
}

/// `q <- exp(w dt) q`, the exponential map of each element's rotation in a step:
/// `(cos(a/2), sin(a/2) h/a)` for `h = w dt`, `a = |h|`. Below [`SERIES_LIMIT`] the
/// two functions are their Taylor series to `a^6` (the first term left out is
/// below `1e-23`, under the rounding of the result), so the loop vectorises; the
/// rare larger rotation is then redone with `sin_cos`.
///
/// Runs inside the sweep, which is compiled for AVX-512 too (eight lanes instead
/// of SSE2's two).
#[inline(always)]
fn rotate_with(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
    // Blocks of eight elements, copied into one array per component, because the
    // loop vectoriser does not take the 3- and 4-component records as they are.
    const L: usize = 8;
    let mut large = false;
    for (q, w) in q.chunks_mut(L).zip(w.chunks(L)) {
        let n = q.len();
        let (mut h, mut p) = ([[0.0; L]; 3], [[0.0; L]; 4]);
        for k in 0..n {
            let (wk, qk) = (w[k] * dt, &q[k].coords);
            (h[0][k], h[1][k], h[2][k]) = (wk.x, wk.y, wk.z);
            (p[0][k], p[1][k], p[2][k], p[3][k]) = (qk.w, qk.x, qk.y, qk.z);
        }
        let mut small = [false; L];
        for k in 0..L {
            let (hx, hy, hz) = (h[0][k], h[1][k], h[2][k]);
            let a2 = hx * hx + hy * hy + hz * hz;
            let c = 1.0 + a2 * (-1.0 / 8.0 + a2 * (1.0 / 384.0 + a2 * (-1.0 / 46080.0)));
            let s = 0.5 + a2 * (-1.0 / 48.0 + a2 * (1.0 / 3840.0 + a2 * (-1.0 / 645120.0)));
            let (ex, ey, ez) = (hx * s, hy * s, hz * s);
            let (pw, px, py, pz) = (p[0][k], p[1][k], p[2][k], p[3][k]);
            // (c, e) (pw, p), Hamilton product.
            p[0][k] = c * pw - (ex * px + ey * py + ez * pz);
            p[1][k] = pw * ex + c * px + (ey * pz - ez * py);
            p[2][k] = pw * ey + c * py + (ez * px - ex * pz);
            p[3][k] = pw * ez + c * pz + (ex * py - ey * px);
            small[k] = in_series(a2);
        }
        for k in 0..n {
            if small[k] {
                q[k] = UnitQuaternion::new_unchecked(Quaternion::new(
                    p[0][k], p[1][k], p[2][k], p[3][k],
                ));
            } else {
                large = true;
            }
        }
    }
    if large {
        for (q, w) in q.iter_mut().zip(w) {
            let h = w * dt;
            if !in_series(h.norm_squared()) {
                *q = UnitQuaternion::from_scaled_axis(h) * *q;
            }
        }
    }
}

/// Whether `term(k)` is `0`, not NaN, for every `k < n`: one branch-free sum, in
/// eight lanes so that the loop vectorises (only whether it is NaN matters, not
/// its order).
#[inline(always)]
fn nan_free(n: usize, term: impl Fn(usize) -> f64) -> bool {
    let mut lanes = [0.0f64; 8];
    let full = n - n % 8;
    for b in (0..full).step_by(8) {
        for (l, lane) in lanes.iter_mut().enumerate() {
            *lane += term(b + l);
        }
    }
    for k in full..n {
        lanes[0] += term(k);
    }
    !lanes.iter().sum::<f64>().is_nan()
}

/// Whether every force and torque is finite.
fn loads_finite(f: &[Vector3<f64>], t: &[Vector3<f64>]) -> bool {
    #[inline(always)]
    fn with(f: &[Vector3<f64>], t: &[Vector3<f64>]) -> bool {
        let n = f.len().min(t.len());
        nan_free(n, |k| poison(&f[k]) + poison(&t[k]))
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        #[target_feature(enable = "avx512f")]
        fn wide(f: &[Vector3<f64>], t: &[Vector3<f64>]) -> bool {
            with(f, t)
        }
        // SAFETY: the processor has AVX-512F (checked above).
        return unsafe { wide(f, t) };
    }
    with(f, t)
}

/// The load after damping, given the velocity it acts on and the inertia.
#[inline]
fn damped(d: Damping, f: Vector3<f64>, v: Vector3<f64>, inertia: f64) -> Vector3<f64> {
    match d {
        Damping::None => f,
        Damping::LocalNonViscous { coefficient } => {
            Vector3::from_fn(|k, _| f[k] - coefficient * f[k].abs() * sign(v[k]))
        }
        Damping::Viscous { rate } => f - v * (rate * inertia),
    }
}

#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`rotate_with`] as the sweep runs it on this processor.
    fn rotate(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
        // Compiled for AVX-512 too, chosen at run time: eight lanes instead of SSE2's
        // two. Plain products and sums only, so both give the same bits.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            #[target_feature(enable = "avx512f")]
            fn wide(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
                rotate_with(q, w, dt)
            }
            // SAFETY: the processor has AVX-512F (checked above).
            return unsafe { wide(q, w, dt) };
        }
        rotate_with(q, w, dt)
    }

    /// The series agrees with `sin_cos` to the rounding of the result below the
    /// limit, and above it the rotation is `sin_cos`'s, bit for bit.
    #[test]
    fn rotation_series_matches_sin_cos() {
        let q0 = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        let mut worst: f64 = 0.0;
        for k in 0..400 {
            let a = 10f64.powf(-12.0 + 10.0 * k as f64 / 399.0) * 0.999;
            let axis = Vector3::new((k as f64).sin(), (k as f64 * 1.7).cos(), 0.3).normalize();
            let w = axis * (a / 1e-7);
            let mut q = [q0];
            rotate(&mut q, &[w], 1e-7);
            let exact = UnitQuaternion::from_scaled_axis(w * 1e-7) * q0;
            let err = (q[0].coords - exact.coords).amax();
            worst = worst.max(err);
            if a >= SERIES_LIMIT {
                assert_eq!(q[0], exact, "above the limit, a = {a}");
            }
        }
        // Unit quaternions: a few units in the last place of 1.
        assert!(worst < 4.0 * f64::EPSILON, "worst difference {worst:e}");
    }

    /// A slice is rotated element by element: blocks of eight, a partial last
    /// block, and large rotations among small ones give each element the bits it
    /// gets alone, on the wide build and the portable one.
    #[test]
    fn rotation_pass_is_elementwise() {
        let n = 8 * 5 + 3;
        let w: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                let t = k as f64;
                let a = if k % 7 == 3 { 0.3 } else { 1e-6 * (1.0 + t) };
                Vector3::new(t.sin(), (1.3 * t).cos(), 0.5).normalize() * (a / 1e-7)
            })
            .collect();
        let q0: Vec<UnitQuaternion<f64>> = (0..n)
            .map(|k| UnitQuaternion::from_euler_angles(0.1 * k as f64, -0.2, 0.05 * k as f64))
            .collect();
        let mut all = q0.clone();
        rotate(&mut all, &w, 1e-7);
        // The portable build of the same pass (the dispatched one is AVX-512 here).
        let mut portable = q0.clone();
        rotate_with(&mut portable, &w, 1e-7);
        assert_eq!(all, portable);
        for k in 0..n {
            let mut one = [q0[k]];
            rotate(&mut one, &w[k..k + 1], 1e-7);
            assert_eq!(all[k], one[0], "element {k}");
            assert_ne!(all[k], q0[k], "element {k} did not turn");
        }
    }
}
