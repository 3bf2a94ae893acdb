//! The sweep between two evaluations: kicks (damped, with the damping's share
//! summed), conditions, drift and rotation, tile by tile.

use std::ops::Range;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::health::View;
use super::rotation::rotate_with;
use super::{Damping, Instability, Integrator, LoadError, RotationScheme};
use crate::state::{CHUNK, Elements};

impl Integrator {
    /// One sweep over the elements, tile by tile, in parallel parts of [`CHUNK`].
    /// A tile found unhealthy at the end of a step is not advanced further, so that
    /// the element at fault is then found in the state it had.
    pub(crate) fn sweep(
        &self,
        el: &mut Elements,
        factors: &Factors,
        close: &[Imposed],
        open: &[Imposed],
        what: Sweep,
        fold: Option<&mut (dyn TileFold + '_)>,
    ) -> Result<[f64; 4], Instability> {
        let energy = self.energy_ceiling.is_some() && what != Sweep::Open;
        let tiles = fold.is_some();
        let found: Vec<Found> = parts(el, factors)
            .into_par_iter()
            .map(|p| {
                // Compiled for AVX-512 too, chosen at run time; plain products and
                // sums only, so both give the same bits.
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx512f") {
                    #[target_feature(enable = "avx512f")]
                    fn wide(
                        it: &Integrator,
                        p: Part,
                        m: [&[Imposed]; 2],
                        w: Sweep,
                        e: [bool; 2],
                    ) -> Found {
                        it.sweep_part(p, m, w, e)
                    }
                    // SAFETY: the processor has AVX-512F (checked above).
                    return unsafe { wide(self, p, [close, open], what, [energy, tiles]) };
                }
                self.sweep_part(p, [close, open], what, [energy, tiles])
            })
            .collect();
        self.verdict(el, &found, energy)?;
        if let Some(fold) = fold {
            let tiles: Vec<[f64; 4]> = found.iter().flat_map(|f| f.tiles.iter().copied()).collect();
            return fold.fold(&tiles).map_err(|e| Instability::Loads {
                step: self.step,
                message: format!("folding the sweep's sums: {e}"),
            });
        }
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
    fn sweep_part(
        &self,
        mut p: Part,
        [close, open]: [&[Imposed]; 2],
        what: Sweep,
        [energy, tiles]: [bool; 2],
    ) -> Found {
        let mut found = Found::default();
        for start in (0..p.len()).step_by(TILE) {
            let r = start..(start + TILE).min(p.len());
            // The tile's own shares, for a caller's fold.
            let mut share = [0.0; 4];
            // The same elements in both lists, with other values.
            let span = within(close, p.first + r.start..p.first + r.end);
            let (here_close, here) = (&close[span.clone()], &open[span]);
            if what != Sweep::Open {
                let (taken, kicked) = self.kick(&mut p, r.clone(), here_close);
                found.dissipated[0] += taken;
                found.kicked[0] += kicked;
                (share[0], share[2]) = (taken, kicked);
                p.constrain(here_close);
                let v = p.view(r.clone());
                if !v.healthy(self.dt) {
                    found.unhealthy.push(p.first + r.start..p.first + r.end);
                    continue;
                }
                if energy {
                    v.add_energy(&mut found);
                }
                if what == Sweep::Close {
                    if tiles {
                        found.tiles.push(share);
                    }
                    continue;
                }
            }
            if self.rotation == RotationScheme::QuaternionVerlet {
                self.quaternion_verlet(&mut p, r.clone(), here);
            }
            let (taken, kicked) = self.kick(&mut p, r.clone(), here);
            found.dissipated[1] += taken;
            found.kicked[1] += kicked;
            (share[1], share[3]) = (taken, kicked);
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
            if tiles {
                found.tiles.push(share);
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
        let mut leave_out = |(vb, d): (Vector3<f64>, Vector3<f64>),
                             v: Vector3<f64>,
                             f: Vector3<f64>,
                             on: [Option<f64>; 3]| {
            for c in (0..3).filter(|&c| on[c].is_some()) {
                imposed_share[0] += d[c];
                imposed_share[1] += f[c] * (vb[c] - v[c]);
            }
        };
        for m in imposed {
            let k = m.element - p.first;
            if m.velocity.iter().any(Option::is_some) {
                let kicked = self.damped_kick(p.v[k], p.f[k], p.kv[k][0], p.m[k]);
                leave_out(kicked, p.v[k], p.f[k], m.velocity);
            }
            if m.angular_velocity.iter().any(Option::is_some) {
                let kicked = self.damped_kick(p.w[k], p.t[k], p.kw[k][0], p.inertia[k]);
                leave_out(kicked, p.w[k], p.t[k], m.angular_velocity);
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
                    taken[0] += dv.sum() + dw.sum();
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
    /// the kick in units of `4 / dt` J, by component (`(f - f_damped) (v_before +
    /// v_after)`).
    #[inline(always)]
    fn damped_kick(
        &self,
        v: Vector3<f64>,
        f: Vector3<f64>,
        k: f64,
        inertia: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let fd = match self.damping {
            Damping::LocalNonViscous { coefficient } => {
                Vector3::from_fn(|c, _| f[c] - coefficient * f[c].abs() * sign(v[c]))
            }
            _ => damped(self.damping, f, v, inertia),
        };
        let vb = Vector3::from_fn(|c, _| v[c] + fd[c] * k);
        (vb, Vector3::from_fn(|c, _| (f[c] - fd[c]) * (v[c] + vb[c])))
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
                .map_or([None; 3], |j| imposed[j].angular_velocity);
            let free = damped(self.damping, p.t[k], w, p.inertia[k]) / p.inertia[k];
            let alpha = Vector3::from_fn(|c, _| {
                if prescribed[c].is_some() {
                    0.0
                } else {
                    free[c]
                }
            });
            let qv = p.q[k].into_inner();
            let wq = Quaternion::from_imag(w) * qv;
            let d1 = wq * 0.5;
            let d2 = Quaternion::from_imag(alpha) * qv * 0.5 - qv * (0.25 * w.norm_squared());
            p.q[k] = UnitQuaternion::new_normalize(qv + d1 * dt + d2 * (0.5 * dt * dt));
        }
    }
}

/// Elements per tile of a sweep: a tile's state (224 bytes an element with the factors, 28 KiB) stays
/// in L1 while every stage of the sweep runs over it. A sweep's sums are formed tile
/// by tile ([`TileFold`]).
pub const TILE: usize = 128;

/// Where a sweep's sums over the elements go when a caller folds them: the
/// damping's energy and [`Integrator::kick_gap`]'s share, of the closing and of
/// the opening kick (`[dissipated close, dissipated open, kick close, kick
/// open]`), one partial per tile of [`TILE`] elements in element order. A rank
/// of a decomposed run (`dem-decomp`) gathers every rank's tiles and folds them
/// with [`fold_tiles`], as one process does: the totals are the serial ones to
/// the bit whenever the ranks' ranges start on tiles.
pub trait TileFold {
    /// The sweep's totals from this integrator's tiles.
    fn fold(&mut self, tiles: &[[f64; 4]]) -> Result<[f64; 4], LoadError>;
}

/// The totals of a sweep from its tiles, in the order one process sums them:
/// the tiles of each part of [`CHUNK`] elements in order from zero, then the
/// parts in order from zero.
pub fn fold_tiles(tiles: &[[f64; 4]]) -> [f64; 4] {
    tiles.chunks(CHUNK / TILE).fold([0.0; 4], |a, part| {
        let s = part.iter().fold([0.0; 4], |s, t| {
            [s[0] + t[0], s[1] + t[1], s[2] + t[2], s[3] + t[3]]
        });
        [a[0] + s[0], a[1] + s[1], a[2] + s[2], a[3] + s[3]]
    })
}

/// A kinematic condition resolved on one element.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Imposed {
    pub(crate) element: usize,
    /// The imposed components, `None` where free.
    pub(crate) velocity: [Option<f64>; 3],
    pub(crate) angular_velocity: [Option<f64>; 3],
}

/// Where the entries of `imposed` (sorted by element) in `range` are.
pub(crate) fn within(imposed: &[Imposed], range: Range<usize>) -> Range<usize> {
    let lo = imposed.partition_point(|m| m.element < range.start);
    let hi = imposed.partition_point(|m| m.element < range.end);
    lo..hi
}

/// What a sweep does to each tile.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Sweep {
    /// The first half of a step: (Eq. 6,) kick, conditions, drift, (rotation).
    Open,
    /// The second half: kick, conditions, checks.
    Close,
    /// The second half of a step, then the first half of the next.
    CloseOpen,
}

/// What the checks of a sweep found in one part, at the end of the step it closed.
#[derive(Default)]
pub(crate) struct Found {
    /// Tiles with a non-finite value or an element too fast.
    pub(crate) unhealthy: Vec<Range<usize>>,
    /// Kinetic energy of translation and rotation, summed as `Elements::kinetic_energy`.
    pub(crate) energy: (f64, f64),
    /// The first element of largest `|v|^2`, and that value.
    pub(crate) fastest: (usize, f64),
    /// Energy taken by damping in the closing and in the opening kicks (J).
    pub(crate) dissipated: [f64; 2],
    /// [`Integrator::kick_gap`]'s shares of the closing and the opening kicks.
    pub(crate) kicked: [f64; 2],
    /// With a [`TileFold`]: each tile's share of `dissipated` and `kicked`.
    pub(crate) tiles: Vec<[f64; 4]>,
}

/// Per element, `(dt/2) / m` and `(dt/2) / I`, each three times (one per
/// component, so that the kicks run on the components as one array), and
/// `5/2 I / m`, the square of the radius a step must not exceed: the kick's and
/// the speed check's quotients, formed once instead of three divisions per element
/// and step (the same bits).
#[derive(Clone, Debug, Default)]
pub(crate) struct Factors {
    pub(crate) kv: Vec<[f64; 3]>,
    pub(crate) kw: Vec<[f64; 3]>,
    pub(crate) limit: Vec<f64>,
}

/// [`Factors`] with the time step, masses and inertias they were formed from:
/// formed again only when one of these changed (the state's fields are public).
#[derive(Clone, Debug, Default)]
pub(crate) struct FactorCache {
    pub(crate) dt: f64,
    pub(crate) mass: Vec<f64>,
    pub(crate) inertia: Vec<f64>,
    pub(crate) factors: Factors,
}

impl FactorCache {
    pub(crate) fn refresh(&mut self, dt: f64, el: &Elements) {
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
pub(crate) fn kick_flat(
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
pub(crate) fn damping_share(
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
pub(crate) struct Part<'a> {
    pub(crate) first: usize,
    pub(crate) x: &'a mut [Vector3<f64>],
    pub(crate) v: &'a mut [Vector3<f64>],
    pub(crate) w: &'a mut [Vector3<f64>],
    pub(crate) q: &'a mut [UnitQuaternion<f64>],
    pub(crate) f: &'a [Vector3<f64>],
    pub(crate) t: &'a [Vector3<f64>],
    pub(crate) m: &'a [f64],
    pub(crate) inertia: &'a [f64],
    /// [`Factors`].
    pub(crate) kv: &'a [[f64; 3]],
    pub(crate) kw: &'a [[f64; 3]],
    pub(crate) limit: &'a [f64],
}

impl Part<'_> {
    fn len(&self) -> usize {
        self.x.len()
    }

    fn constrain(&mut self, imposed: &[Imposed]) {
        for m in imposed {
            let k = m.element - self.first;
            for c in 0..3 {
                if let Some(v) = m.velocity[c] {
                    self.v[k][c] = v;
                }
                if let Some(w) = m.angular_velocity[c] {
                    self.w[k][c] = w;
                }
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
pub(crate) fn parts<'a>(el: &'a mut Elements, factors: &'a Factors) -> Vec<Part<'a>> {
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

/// The load after damping, given the velocity it acts on and the inertia.
#[inline]
pub(crate) fn damped(d: Damping, f: Vector3<f64>, v: Vector3<f64>, inertia: f64) -> Vector3<f64> {
    match d {
        Damping::None => f,
        Damping::LocalNonViscous { coefficient } => {
            Vector3::from_fn(|k, _| f[k] - coefficient * f[k].abs() * sign(v[k]))
        }
        Damping::Viscous { rate } => f - v * (rate * inertia),
    }
}

#[inline]
pub(crate) fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
