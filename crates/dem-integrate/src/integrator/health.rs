//! The checks of a state: non-finite values, elements too fast or spinning, a kinetic energy
//! above the ceiling, found where they appear.

use std::ops::Range;

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::sweep::{Factors, Found};
use super::{Instability, Integrator, MAX_TURN};
use crate::state::{CHUNK, Elements};

impl Integrator {
    /// Stops on a non-finite value or a kinetic energy above the ceiling.
    pub(crate) fn check(&self, el: &Elements, factors: &Factors) -> Result<(), Instability> {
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
    pub(crate) fn verdict(
        &self,
        el: &Elements,
        found: &[Found],
        energy: bool,
    ) -> Result<(), Instability> {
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
    pub(crate) fn locate_unhealthy(
        &self,
        el: &Elements,
        ranges: &[Range<usize>],
    ) -> Result<(), Instability> {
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
        let turn2 = MAX_TURN * MAX_TURN;
        if let Some(i) = all().find(|&i| el.angular_velocity[i].norm_squared() * dt2 > turn2) {
            return Err(Instability::Spinning {
                step: self.step,
                element: i,
                angle: el.angular_velocity[i].norm() * self.dt,
            });
        }
        Ok(())
    }
}

/// Elements `first..first + len` of the state, read only: what the checks read.
pub(crate) struct View<'a> {
    pub(crate) first: usize,
    pub(crate) x: &'a [Vector3<f64>],
    pub(crate) v: &'a [Vector3<f64>],
    pub(crate) w: &'a [Vector3<f64>],
    pub(crate) q: &'a [UnitQuaternion<f64>],
    pub(crate) m: &'a [f64],
    pub(crate) inertia: &'a [f64],
    pub(crate) limit: &'a [f64],
}

impl View<'_> {
    pub(crate) fn of<'a>(el: &'a Elements, factors: &'a Factors, r: Range<usize>) -> View<'a> {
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

    /// No non-finite value, no element moving its radius in one step and none
    /// turning by more than [`MAX_TURN`].
    #[inline(always)]
    pub(crate) fn healthy(&self, dt: f64) -> bool {
        let dt2 = dt * dt;
        let turn2 = MAX_TURN * MAX_TURN;
        nan_free(self.x.len(), |k| {
            let q = &self.q[k].coords;
            let too_fast = (self.v[k].norm_squared() * dt2 > self.limit[k])
                | (self.w[k].norm_squared() * dt2 > turn2);
            poison(&self.x[k])
                + poison(&self.v[k])
                + poison(&self.w[k])
                + (q.x + q.y + q.z + q.w) * 0.0
                + if too_fast { f64::NAN } else { 0.0 }
        })
    }

    /// Adds the kinetic energy and the fastest element to `found`.
    #[inline(always)]
    pub(crate) fn add_energy(&self, found: &mut Found) {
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
pub(crate) fn poison(v: &Vector3<f64>) -> f64 {
    (v.x + v.y + v.z) * 0.0
}

/// Whether `term(k)` is `0`, not NaN, for every `k < n`: one branch-free sum, in
/// eight lanes so that the loop vectorises (only whether it is NaN matters, not
/// its order).
#[inline(always)]
pub(crate) fn nan_free(n: usize, term: impl Fn(usize) -> f64) -> bool {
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
pub(crate) fn loads_finite(f: &[Vector3<f64>], t: &[Vector3<f64>]) -> bool {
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
