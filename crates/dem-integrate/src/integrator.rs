//! Velocity Verlet with two rotation schemes, damping, conditions and blow-up
//! detection.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::conditions::{Condition, ConditionKind};
use crate::state::{CHUNK, Elements};

/// Computes the net force and torque on every element from the current state
/// (bonds, pressure, ...) at time `time` (s; `step x dt`, so a resumed run sees the
/// same times). Both slices are to be overwritten.
pub trait ForceField {
    fn loads(
        &mut self,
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
    None,
    /// Cundall's local non-viscous damping: each force (torque) component is reduced
    /// by `coefficient` times its magnitude, against the velocity component's sign.
    /// `0 <= coefficient < 1`; 0.7 is the usual choice.
    LocalNonViscous { coefficient: f64 },
    /// Viscous damping of absolute velocities, `F -= rate m v`, `T -= rate I w`
    /// (`rate` in 1/s): velocities decay as `exp(-rate t)` without other forces.
    Viscous { rate: f64 },
}

/// A run that went unstable: what, where and when.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Instability {
    #[error("step {step}: element {element}: {quantity} is not finite")]
    NotFinite {
        step: u64,
        element: usize,
        quantity: &'static str,
    },
    #[error(
        "step {step}: kinetic energy {energy:.3e} J exceeds the ceiling {ceiling:.3e} J (fastest element {element}, {speed:.3e} m/s): the run is unstable; lower the time step"
    )]
    Runaway {
        step: u64,
        element: usize,
        energy: f64,
        ceiling: f64,
        speed: f64,
    },
    #[error(
        "step {step}: element {element} moved {distance:.3e} m in one step, more than its radius {radius:.3e} m: the run is unstable; lower the time step"
    )]
    TooFast {
        step: u64,
        element: usize,
        distance: f64,
        radius: f64,
    },
    #[error("step {step}: force field: {message}")]
    Loads { step: u64, message: String },
}

/// Advances [`Elements`] in time.
#[derive(Clone, Debug)]
pub struct Integrator {
    pub dt: f64,
    pub rotation: RotationScheme,
    pub damping: Damping,
    pub conditions: Vec<Condition>,
    /// A kinetic energy above this (J) stops the run as unstable.
    pub energy_ceiling: Option<f64>,
    /// Steps taken.
    pub step: u64,
}

/// A time step refused against the stable limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "time step {dt:.3e} s exceeds the stable limit {limit:.3e} s (safety {safety} x critical {critical:.3e} s, set by element {element}); lower it, or force it knowingly"
)]
pub struct TimeStepRefused {
    pub dt: f64,
    pub limit: f64,
    pub safety: f64,
    pub critical: f64,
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

    pub fn new(dt: f64, rotation: RotationScheme) -> Self {
        Integrator {
            dt,
            rotation,
            damping: Damping::None,
            conditions: Vec::new(),
            energy_ceiling: None,
            step: 0,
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
        let r = field.loads(self.time(), el, &mut force, &mut torque);
        el.force = force;
        el.torque = torque;
        r.map_err(|message| Instability::Loads {
            step: self.step,
            message,
        })?;
        // A non-finite load is caught where it appears, before it spreads. The fast
        // pass only says whether there is one; the slow one finds it.
        let all_finite = poison_free(el.len(), |i| poison(&el.force[i]) + poison(&el.torque[i]));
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

    /// Half a velocity kick with the current loads, damped.
    fn kick(&self, el: &mut Elements) {
        let h = 0.5 * self.dt;
        let damping = self.damping;
        el.velocity
            .par_chunks_mut(CHUNK)
            .zip(el.angular_velocity.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (v, w))| {
                for k in 0..v.len() {
                    let i = c * CHUNK + k;
                    let (m, inertia) = (el.mass[i], el.inertia[i]);
                    let f = damped(damping, el.force[i], v[k], m);
                    let t = damped(damping, el.torque[i], w[k], inertia);
                    v[k] += f * (h / m);
                    w[k] += t * (h / inertia);
                }
            });
    }

    /// Which elements have their rotation prescribed; `None` when none has.
    fn prescribed_rotation(&self, n: usize) -> Option<Vec<bool>> {
        let mut mask: Option<Vec<bool>> = None;
        for c in &self.conditions {
            if matches!(
                c.kind,
                ConditionKind::Fixed | ConditionKind::AngularVelocity(_)
            ) {
                let m = mask.get_or_insert_with(|| vec![false; n]);
                c.elements.iter().for_each(|&i| m[i as usize] = true);
            }
        }
        mask
    }

    /// Imposes the kinematic conditions on velocities.
    fn constrain(&self, el: &mut Elements) {
        for c in &self.conditions {
            for &i in &c.elements {
                let i = i as usize;
                match c.kind {
                    ConditionKind::Fixed => {
                        el.velocity[i] = Vector3::zeros();
                        el.angular_velocity[i] = Vector3::zeros();
                    }
                    ConditionKind::Velocity(v) => el.velocity[i] = v,
                    ConditionKind::AngularVelocity(w) => el.angular_velocity[i] = w,
                    _ => {}
                }
            }
        }
    }

    /// One step of `dt`: kick, drift, loads, kick (velocity Verlet, Eq. 5).
    pub fn step(
        &mut self,
        el: &mut Elements,
        field: &mut impl ForceField,
    ) -> Result<(), Instability> {
        let dt = self.dt;
        if self.rotation == RotationScheme::QuaternionVerlet {
            // Eq. 6 needs w(t) and dw/dt(t): before the kick. Elements whose rotation
            // is prescribed (fixed, imposed spin) have no angular acceleration.
            let prescribed = self.prescribed_rotation(el.len());
            let damping = self.damping;
            el.orientation
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, qs)| {
                    for (k, q) in qs.iter_mut().enumerate() {
                        let i = c * CHUNK + k;
                        let w = el.angular_velocity[i];
                        let alpha = if prescribed.as_ref().is_some_and(|p| p[i]) {
                            Vector3::zeros()
                        } else {
                            damped(damping, el.torque[i], w, el.inertia[i]) / el.inertia[i]
                        };
                        let qv = q.into_inner();
                        let wq = Quaternion::from_imag(w) * qv;
                        let d1 = wq * 0.5;
                        let d2 = Quaternion::from_imag(alpha) * qv * 0.5
                            - qv * (0.25 * w.norm_squared());
                        *q = UnitQuaternion::new_normalize(qv + d1 * dt + d2 * (0.5 * dt * dt));
                    }
                });
        }
        self.kick(el);
        self.constrain(el);
        let rotation = self.rotation;
        el.position
            .par_iter_mut()
            .zip(el.velocity.par_iter())
            .for_each(|(x, v)| *x += v * dt);
        if rotation == RotationScheme::ExponentialMap {
            el.orientation
                .par_chunks_mut(CHUNK)
                .zip(el.angular_velocity.par_chunks(CHUNK))
                .for_each(|(q, w)| rotate(q, w, dt));
        }
        self.step += 1;
        if let Err(e) = self.evaluate(el, field) {
            // A force field that fails on a state gone non-finite: report the state.
            return Err(self.check(el).err().unwrap_or(e));
        }
        self.kick(el);
        self.constrain(el);
        self.check(el)
    }

    /// Stops on a non-finite value or a kinetic energy above the ceiling.
    fn check(&self, el: &Elements) -> Result<(), Instability> {
        // One branch-free pass says whether anything is wrong; only then are the
        // element and the quantity looked for.
        let dt2 = self.dt * self.dt;
        let healthy = poison_free(el.len(), |i| {
            let q = &el.orientation[i].coords;
            let too_fast = el.velocity[i].norm_squared() * dt2 - 2.5 * el.inertia[i] / el.mass[i];
            poison(&el.position[i])
                + poison(&el.velocity[i])
                + poison(&el.angular_velocity[i])
                + (q.x + q.y + q.z + q.w) * 0.0
                // A positive margin turns into NaN: sqrt of a negative number.
                + (-too_fast.max(0.0)).sqrt()
        });
        if !healthy {
            self.locate_unhealthy(el)?;
        }
        if let Some(ceiling) = self.energy_ceiling {
            let (et, er) = el.kinetic_energy();
            if et + er > ceiling {
                let (element, speed) = el
                    .velocity
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (i, v.norm()))
                    .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                return Err(Instability::Runaway {
                    step: self.step,
                    element,
                    energy: et + er,
                    ceiling,
                    speed,
                });
            }
        }
        Ok(())
    }

    /// The first element with a non-finite value, or moving too fast, as an error.
    fn locate_unhealthy(&self, el: &Elements) -> Result<(), Instability> {
        let bad = (0..el.len()).into_par_iter().find_first(|&i| {
            !(el.position[i].iter().all(|v| v.is_finite())
                && el.velocity[i].iter().all(|v| v.is_finite())
                && el.angular_velocity[i].iter().all(|v| v.is_finite())
                && el.orientation[i].coords.iter().all(|v| v.is_finite()))
        });
        if let Some(i) = bad {
            let quantity = if !el.position[i].iter().all(|v| v.is_finite()) {
                "position"
            } else if !el.velocity[i].iter().all(|v| v.is_finite()) {
                "velocity"
            } else if !el.angular_velocity[i].iter().all(|v| v.is_finite()) {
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
        let fast = (0..el.len()).into_par_iter().find_first(|&i| {
            el.velocity[i].norm_squared() * dt2 > 2.5 * el.inertia[i] / el.mass[i]
        });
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

/// Whether `term(i)` is `0` (not NaN) for every element: sums per chunk in a
/// branch-free loop the compiler vectorises.
fn poison_free(n: usize, term: impl Fn(usize) -> f64 + Sync) -> bool {
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            (c * CHUNK..((c + 1) * CHUNK).min(n))
                .map(&term)
                .sum::<f64>()
        })
        .all(|s| !s.is_nan())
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
