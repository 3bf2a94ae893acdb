//! The beam kernel for the default
//! [`RotationMeasure::HalfAngleSine`](crate::RotationMeasure::HalfAngleSine), written
//! for the loop vectoriser.
//!
//! Why: LLVM does not vectorise the scalar kernel across bonds (its branches stop
//! it). Here the bonds go through in blocks of [`BLOCK`]: one branch-free loop over
//! the block reads the two elements' positions and orientations (vector gathers) and
//! the bond's own arrays, computes the regular case (every swing and the twist below
//! a quarter turn, a proper chord) and stores one array per load component; any
//! other bond is then recomputed by the scalar kernel
//! ([`strain_with`](crate::strain_with)), which defines the semantics. The block
//! loop is compiled once per instruction set (`#[target_feature]`) and chosen at run
//! time ([`Isa::best`]). The block's loads are then either copied out
//! ([`BeamBonds::compute`]) or summed on the elements at once
//! ([`BeamBonds::element_loads`]).
//!
//! The kernel's products and sums are fused multiply-adds where it writes them
//! (`f64::mul_add`, one rounding), and plain operations elsewhere (Rust never
//! contracts `a * b + c` on its own). A fused multiply-add is one instruction under
//! AVX2+FMA, AVX-512 and on aarch64, and the C library's correctly rounded `fma`
//! elsewhere; IEEE division and square root are exact too. So every instruction
//! set, and the scalar remainder of a vector loop, gives bitwise the same loads:
//! results depend neither on the thread count nor on the machine. (The portable
//! build on an x86-64 without FMA, before 2013, is correct but several times slower.)

use nalgebra::{UnitQuaternion, Vector3};

use crate::BondError;
use crate::beam::{BeamLoads, BeamStiffness, EndFrames, RotationMeasure, strain_with};
use crate::set::{BeamBonds, EndLoads, locate};

/// Bonds per block: a block's bond data and loads (11 KiB) stay in L1. Blocks of 16,
/// 64 and 128 measured the same within the machine's noise
/// (examples/kernel_speed.rs).
const BLOCK: usize = 64;

type V = Vector3<f64>;

/// `a b + c` with one rounding (a fused multiply-add on every instruction set this
/// is compiled for, and the correctly rounded `fma` of the C library elsewhere, so
/// all give the same bits).
#[inline(always)]
fn fma(a: f64, b: f64, c: f64) -> f64 {
    a.mul_add(b, c)
}

#[inline(always)]
fn dot(a: &V, b: &V) -> f64 {
    fma(a.x, b.x, fma(a.y, b.y, a.z * b.z))
}

#[inline(always)]
fn cross(a: &V, b: &V) -> V {
    V::new(
        fma(a.y, b.z, -(a.z * b.y)),
        fma(a.z, b.x, -(a.x * b.z)),
        fma(a.x, b.y, -(a.y * b.x)),
    )
}

/// `a s + c`, by components.
#[inline(always)]
fn axpy(a: &V, s: f64, c: &V) -> V {
    V::new(fma(a.x, s, c.x), fma(a.y, s, c.y), fma(a.z, s, c.z))
}

/// Hamilton product of `(w, v)` quaternions.
#[inline(always)]
fn qmul(aw: f64, av: V, bw: f64, bv: V) -> (f64, V) {
    let c = cross(&av, &bv);
    (
        fma(aw, bw, -dot(&av, &bv)),
        axpy(&av, bw, &axpy(&bv, aw, &c)),
    )
}

/// The image of `e_x` under the unit quaternion `(w, v)`.
#[inline(always)]
fn axis_x(w: f64, v: V) -> V {
    let (y2, z2) = (2.0 * v.y, 2.0 * v.z);
    V::new(
        fma(-v.y, y2, fma(-v.z, z2, 1.0)),
        fma(v.x, y2, w * z2),
        fma(v.x, z2, -(w * y2)),
    )
}

/// The loads of every lane of the block, regular case: [`strain_with`] under
/// HalfAngleSine and [`BeamStiffness::loads`] with the branches resolved for swing
/// cosines > 0.
///
/// Two rewrites make it cheaper than the scalar kernel, both exact in real
/// arithmetic. The three reciprocals (`1/L`, `1/(1 + c_i)`) come from one division
/// of their product (prefix products, then back): a division costs ten to twenty
/// multiplications on this hardware; the section's own (`1/l`, `1/(1 + nu)`) are in
/// its [`BeamStiffness`]. And the twist comes from quaternions, not from the end
/// frames' `y` axes: with `s_i = (1 + c_i, a_i x x)` the unnormalised swing that
/// turns end `i`'s axis `a_i` onto the chord `x`, `V = s_2 m_2 m_1* s_1*` is the
/// relative rotation of the two swung frames, a turn about `x` by the twist angle
/// `t`, of squared norm `4 (1 + c_1)(1 + c_2)`; `V . x = U . (x + a_1)` and
/// `V_w = U_w (1 + c_1) + U . (a_1 x x)` for `U = s_2 m_2 m_1*` (`s_1 . x = 0`).
/// The energy needs `phi^2 = 4 sin^2(t/2) = (V . x)^2 k_1 k_2` and the loads
/// `phi cos(t/2) = sin t = (V . x) V_w k_1 k_2 / 2` (`k_i = 1/(1 + c_i)`): no sign,
/// no division and no root of their own. The one root left is `sqrt(k_1 k_2)`, the
/// product of the two ends' half-angle factors over 2.
#[inline(always)]
fn compute<S: Sink>(
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    pairs: &[[u32; 2]],
    frames: &[EndFrames],
    stiffness: &[BeamStiffness],
    out: &mut S,
    regular: &mut [bool; BLOCK],
) {
    let n = pairs.len();
    let (frames, stiffness, pairs) = (&frames[..n], &stiffness[..n], &pairs[..n]);
    let top = pairs.iter().fold(0u32, |m, p| m.max(p[0]).max(p[1])) as usize;
    assert!(top < positions.len() && top < orientations.len());
    for k in 0..n {
        let [i, j] = pairs[k];
        // SAFETY: every index of the block is below both lengths (checked above).
        let (pi, pj, oi, oj) = unsafe {
            (
                positions.get_unchecked(i as usize),
                positions.get_unchecked(j as usize),
                orientations.get_unchecked(i as usize),
                orientations.get_unchecked(j as usize),
            )
        };
        let (p1, p2) = (*pi, *pj);
        let ((q1w, q1v), (q2w, q2v)) = ((oi.w, oi.imag()), (oj.w, oj.imag()));
        let f = &frames[k];
        let (e1w, e1v) = (f.end1.w, f.end1.imag());
        let (e2w, e2v) = (f.end2.w, f.end2.imag());
        let s = &stiffness[k];
        let rest = s.rest_length;

        // Strain.
        let d = p2 - p1;
        let length = dot(&d, &d).sqrt();
        let (m1w, m1v) = qmul(q1w, q1v, e1w, e1v);
        let (m2w, m2v) = qmul(q2w, q2v, e2w, e2v);
        let (a1, a2) = (axis_x(m1w, m1v), axis_x(m2w, m2v));
        // u_i = L (1 + c_i), formed before 1/L so that one division serves all.
        let (da1, da2) = (dot(&d, &a1), dot(&d, &a2));
        let (u1, u2) = (length + da1, length + da2);
        let lu1 = length * u1;
        let product = lu1 * u2;
        let r = 1.0 / product;
        let inv_u2 = r * lu1;
        let r = r * u2;
        let inv_u1 = r * length;
        let inv_length = r * u1;
        let x = d * inv_length;
        let (c1, c2) = (da1 * inv_length, da2 * inv_length);
        let (k1, k2) = (length * inv_u1, length * inv_u2);
        let (w1, w2) = (cross(&x, &a1), cross(&x, &a2));
        // Twist: U = s_2 (m_2 m_1*), with s_2 = (1 + c_2, -w_2) (see above).
        let (pw, pv) = qmul(m2w, m2v, m1w, -m1v);
        let (uw, uv) = qmul(1.0 + c2, -w2, pw, pv);
        let along = dot(&uv, &(x + a1));
        let vw = fma(uw, 1.0 + c1, -dot(&uv, &w1));

        out.put(
            k,
            s,
            &Strain {
                x,
                dl: length - rest,
                inv_length,
                w1,
                w2,
                p1: axpy(&x, -c1, &a1),
                p2: axpy(&x, -c2, &a2),
                c1,
                c2,
                k1,
                k2,
                root: (k1 * k2).sqrt(),
                along,
                vw,
            },
        );
        // NaN fails every comparison, so non-finite input goes to the scalar kernel,
        // and so does a product outside the normal range (reciprocals inexact).
        // `&`, not `&&`: no branch in the vector loop.
        regular[k] = (length > (1e-12 * rest).abs().max(f64::MIN_POSITIVE))
            & (product > f64::MIN_POSITIVE)
            & (product < f64::MAX)
            & (c1 > 0.0)
            & (c2 > 0.0);
    }
}

/// A bond's deformation as the block loop has it (see [`compute`]): the chord's
/// direction, the stretch, `1/L`, per end `w_i = x cross a_i`, the normal's part
/// across the chord `a_i - c_i x`, `c_i`, `k_i = 1/(1 + c_i)`; `sqrt(k_1 k_2)`, and
/// the twist's `V . x` and `V_w`.
struct Strain {
    x: V,
    dl: f64,
    inv_length: f64,
    w1: V,
    w2: V,
    p1: V,
    p2: V,
    c1: f64,
    c2: f64,
    k1: f64,
    k2: f64,
    root: f64,
    along: f64,
    vw: f64,
}

/// What the block loop makes of each bond's deformation.
trait Sink {
    fn put(&mut self, k: usize, s: &BeamStiffness, e: &Strain);
}

impl Sink for BlockLoads {
    /// Loads ([`BeamStiffness::loads`] under the half-angle measure: `h_i =
    /// sqrt(2 k_i)`, `h_i' = -h_i k_i / 2`, `H' = -2`).
    #[inline(always)]
    fn put(&mut self, k: usize, s: &BeamStiffness, e: &Strain) {
        let (x, w1, w2) = (&e.x, &e.w1, &e.w2);
        let b = s.bending;
        let w12 = dot(w1, w2);
        let bc1 = -b * fma(e.root, fma(e.k1, w12, 2.0 * e.c2), 2.0);
        let bc2 = -b * fma(e.root, fma(e.k2, w12, 2.0 * e.c1), 2.0);
        let be = 2.0 * b * e.root;
        let tau = s.torsion * (0.5 * e.along * e.vw) * (e.k1 * e.k2);
        let a12 = axpy(x, dot(x, &cross(w1, w2)), &axpy(w2, e.c1, &(w1 * -e.c2)));
        let shear = axpy(
            &e.p1,
            bc1,
            &axpy(&e.p2, bc2, &(axpy(w2, e.k2, &(w1 * -e.k1)) * tau)),
        );
        let f1 = axpy(x, s.axial * e.dl, &(shear * e.inv_length));
        let t1 = axpy(w1, bc1, &axpy(&a12, -be, &(axpy(&e.p1, e.k1, x) * tau)));
        let t2 = axpy(w2, bc2, &axpy(&a12, be, &(axpy(&e.p2, e.k2, x) * -tau)));
        self.set(k, &BeamLoads { f1, t1, t2 });
    }
}

/// A block's elastic energies ([`BeamStiffness::energy`]).
struct BlockEnergy([f64; BLOCK]);

impl Sink for BlockEnergy {
    #[inline(always)]
    fn put(&mut self, k: usize, s: &BeamStiffness, e: &Strain) {
        let (w1, w2) = (&e.w1, &e.w2);
        // |theta_i|^2 = 2 k_i |w_i|^2, theta_1 . theta_2 = 2 sqrt(k_1 k_2) w_1 . w_2.
        let bend = 2.0
            * fma(
                e.k1,
                dot(w1, w1),
                fma(e.k2, dot(w2, w2), e.root * dot(w1, w2)),
            );
        let phi2 = e.along * e.along * (e.k1 * e.k2);
        self.0[k] = 0.5 * (s.axial * e.dl * e.dl + s.torsion * phi2) + s.bending * bend;
    }
}

/// The elastic energy of bonds `first .. first + count`, a block at a time, summed
/// in bond order; the error of the first bad bond.
#[inline(always)]
fn run_energy(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    first: usize,
    count: usize,
) -> Result<f64, BondError> {
    let mut regular = [false; BLOCK];
    let mut out = BlockEnergy([0.0; BLOCK]);
    let mut total = 0.0;
    for b0 in (first..first + count).step_by(BLOCK) {
        let b1 = (b0 + BLOCK).min(first + count);
        if bonds.measure == RotationMeasure::HalfAngleSine {
            compute(
                positions,
                orientations,
                &bonds.pairs[b0..b1],
                &bonds.frames[b0..b1],
                &bonds.stiffness()[b0..b1],
                &mut out,
                &mut regular,
            );
        } else {
            regular.fill(false);
        }
        for (k, &regular) in regular[..b1 - b0].iter().enumerate() {
            if !regular {
                out.0[k] = bonds.bond_energy(b0 + k, positions, orientations)?;
            }
            total += out.0[k];
        }
    }
    Ok(total)
}

/// A block's loads, one array per component: the vector loop stores whole
/// vectors, and what reads them back (a copy, the end-1 sums) reads them from L1.
struct BlockLoads([[f64; BLOCK]; 9]);

impl BlockLoads {
    fn new() -> Box<Self> {
        Box::new(BlockLoads([[0.0; BLOCK]; 9]))
    }

    #[inline(always)]
    fn set(&mut self, k: usize, l: &BeamLoads) {
        let c = &mut self.0;
        (c[0][k], c[1][k], c[2][k]) = (l.f1.x, l.f1.y, l.f1.z);
        (c[3][k], c[4][k], c[5][k]) = (l.t1.x, l.t1.y, l.t1.z);
        (c[6][k], c[7][k], c[8][k]) = (l.t2.x, l.t2.y, l.t2.z);
    }

    #[inline(always)]
    fn vector(&self, c: usize, k: usize) -> Vector3<f64> {
        Vector3::new(self.0[c][k], self.0[c + 1][k], self.0[c + 2][k])
    }

    #[inline(always)]
    fn f1(&self, k: usize) -> Vector3<f64> {
        self.vector(0, k)
    }

    #[inline(always)]
    fn t1(&self, k: usize) -> Vector3<f64> {
        self.vector(3, k)
    }

    #[inline(always)]
    fn t2(&self, k: usize) -> Vector3<f64> {
        self.vector(6, k)
    }
}

/// Loads of bonds `b0 .. b1` (at most a block) into `out`: the block kernel for
/// HalfAngleSine, any irregular bond and every bond under Exact by the scalar kernel.
/// `None` or the error of the first bad bond.
#[inline(always)]
fn block(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    range: (usize, usize),
    out: &mut BlockLoads,
    regular: &mut [bool; BLOCK],
) -> Option<BondError> {
    block_with::<false>(bonds, positions, orientations, range, out, None, regular)
}

/// [`block`], and with `ENERGY` each bond's elastic energy into `energy` too (the
/// same loads: the energy is formed from the strain the loads are).
#[inline(always)]
fn block_with<const ENERGY: bool>(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    (b0, b1): (usize, usize),
    out: &mut BlockLoads,
    mut energy: Option<&mut BlockEnergy>,
    regular: &mut [bool; BLOCK],
) -> Option<BondError> {
    if bonds.measure == RotationMeasure::HalfAngleSine {
        let (pairs, frames, stiffness) = (
            &bonds.pairs[b0..b1],
            &bonds.frames[b0..b1],
            &bonds.stiffness()[b0..b1],
        );
        match energy.as_deref_mut() {
            Some(e) if ENERGY => {
                let mut both = Both(out, e);
                compute(
                    positions,
                    orientations,
                    pairs,
                    frames,
                    stiffness,
                    &mut both,
                    regular,
                );
            }
            _ => compute(
                positions,
                orientations,
                pairs,
                frames,
                stiffness,
                out,
                regular,
            ),
        }
    } else {
        regular.fill(false);
    }
    for (k, &regular) in regular[..b1 - b0].iter().enumerate() {
        if !regular {
            let mut slot = BeamLoads::default();
            if let Some(e) = scalar(bonds, positions, orientations, b0 + k, &mut slot) {
                return Some(e);
            }
            out.set(k, &slot);
            if let (true, Some(e)) = (ENERGY, energy.as_deref_mut()) {
                match bonds.bond_energy(b0 + k, positions, orientations) {
                    Ok(u) => e.0[k] = u,
                    Err(err) => return Some(err),
                }
            }
        }
    }
    None
}

/// Loads and energies at once.
struct Both<'a>(&'a mut BlockLoads, &'a mut BlockEnergy);

impl Sink for Both<'_> {
    #[inline(always)]
    fn put(&mut self, k: usize, s: &BeamStiffness, e: &Strain) {
        self.0.put(k, s, e);
        self.1.put(k, s, e);
    }
}

/// Loads of bonds `first .. first + out.len()`, a block at a time; `None` or the
/// error of the first bad bond.
#[inline(always)]
fn run(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    first: usize,
    out: &mut [BeamLoads],
) -> Option<BondError> {
    let mut regular = [false; BLOCK];
    let mut loads = BlockLoads::new();
    // A loop, not a closure: closures do not inherit `#[target_feature]`.
    for (n, slots) in out.chunks_mut(BLOCK).enumerate() {
        let b0 = first + n * BLOCK;
        let range = (b0, b0 + slots.len());
        if let Some(e) = block(
            bonds,
            positions,
            orientations,
            range,
            &mut loads,
            &mut regular,
        ) {
            return Some(e);
        }
        for (k, slot) in slots.iter_mut().enumerate() {
            *slot = BeamLoads {
                f1: loads.f1(k),
                t1: loads.t1(k),
                t2: loads.t2(k),
            };
        }
    }
    None
}

/// One segment of the fused pass ([`BeamBonds::element_loads`]) and what it writes.
pub(crate) struct Segment<'a> {
    pub first_bond: usize,
    pub bonds: usize,
    /// The segment owns elements `first_element..first_element + forces.len()`.
    pub first_element: usize,
    pub forces: &'a mut [Vector3<f64>],
    pub torques: &'a mut [Vector3<f64>],
    /// The far ends outside the segment, in bond order.
    pub deferred: &'a mut [EndLoads],
    /// Every bond's force on end 1, or empty when not asked for.
    pub bond_forces: &'a mut [Vector3<f64>],
    /// Whether to sum the segment's elastic energy too.
    pub energy: bool,
}

/// The loads of a segment's bonds a block at a time, each summed at once, in bond
/// order, on the elements of the segment: the end-1 loads over each run of bonds
/// with the same end 1 (kept in registers), the end-2 loads when end 2 is in the
/// segment; the other far ends are kept for the far-end pass. The block's loads
/// stay in L1; the full loads never go to memory.
#[inline(always)]
fn segment(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    out: Segment,
) -> (Option<BondError>, f64) {
    if out.energy {
        segment_with::<true>(bonds, positions, orientations, out)
    } else {
        segment_with::<false>(bonds, positions, orientations, out)
    }
}

/// [`segment`]; with `ENERGY`, also the elastic energy of its bonds, summed in bond
/// order.
#[inline(always)]
fn segment_with<const ENERGY: bool>(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    out: Segment,
) -> (Option<BondError>, f64) {
    let Segment {
        first_bond,
        bonds: n,
        first_element,
        forces,
        torques,
        deferred,
        bond_forces,
        ..
    } = out;
    let mut loads = BlockLoads::new();
    let mut energies = BlockEnergy([0.0; BLOCK]);
    let mut total = 0.0;
    let mut regular = [false; BLOCK];
    let mut sums = Sums::new(first_element, forces, torques, deferred, bond_forces);
    for (c, pairs) in bonds.pairs[first_bond..first_bond + n]
        .chunks(BLOCK)
        .enumerate()
    {
        let b0 = first_bond + c * BLOCK;
        let b1 = b0 + pairs.len();
        if let Some(e) = block_with::<ENERGY>(
            bonds,
            positions,
            orientations,
            (b0, b1),
            &mut loads,
            ENERGY.then_some(&mut energies),
            &mut regular,
        ) {
            return (Some(e), total);
        }
        sums.add(&loads, pairs, c * BLOCK);
        if ENERGY {
            total += energies.0[..pairs.len()].iter().sum::<f64>();
        }
    }
    sums.finish();
    (None, total)
}

/// The sums of a segment on its elements, a block at a time (see [`segment`]).
struct Sums<'a> {
    first_element: usize,
    forces: &'a mut [Vector3<f64>],
    torques: &'a mut [Vector3<f64>],
    deferred: &'a mut [EndLoads],
    bond_forces: &'a mut [Vector3<f64>],
    /// The current run of bonds with the same end 1 and its sums, kept in
    /// registers (bonds sorted by end 1 make every element one run).
    run: usize,
    f: Vector3<f64>,
    t: Vector3<f64>,
    /// The next deferred far end.
    next: usize,
}

impl<'a> Sums<'a> {
    fn new(
        first_element: usize,
        forces: &'a mut [Vector3<f64>],
        torques: &'a mut [Vector3<f64>],
        deferred: &'a mut [EndLoads],
        bond_forces: &'a mut [Vector3<f64>],
    ) -> Self {
        assert_eq!(forces.len(), torques.len());
        forces.fill(Vector3::zeros());
        torques.fill(Vector3::zeros());
        Sums {
            first_element,
            forces,
            torques,
            deferred,
            bond_forces,
            run: usize::MAX,
            f: Vector3::zeros(),
            t: Vector3::zeros(),
            next: 0,
        }
    }

    /// Adds a block's loads, the block starting at bond `offset` of the segment.
    /// Not inlined: on its own the loop keeps its state in registers, where inside
    /// the block kernel's function it reloaded it from the stack at every bond.
    #[inline(never)]
    fn add(&mut self, loads: &BlockLoads, pairs: &[[u32; 2]], offset: usize) {
        if self.bond_forces.is_empty() {
            self.add_with::<false>(loads, pairs, offset)
        } else {
            self.add_with::<true>(loads, pairs, offset)
        }
    }

    /// [`add`](Self::add), with or without every bond's force kept.
    #[inline(always)]
    fn add_with<const KEEP_FORCES: bool>(
        &mut self,
        loads: &BlockLoads,
        pairs: &[[u32; 2]],
        offset: usize,
    ) {
        let owned = self.forces.len();
        let first = self.first_element;
        // One length for both, so that one comparison checks both indices.
        let (forces, torques) = (&mut self.forces[..], &mut self.torques[..owned]);
        let (mut run, mut f, mut t, mut next) = (self.run, self.f, self.t, self.next);
        for (k, pair) in pairs.iter().enumerate() {
            let i = pair[0] as usize - first;
            let f1 = loads.f1(k);
            if i != run {
                if run != usize::MAX {
                    forces[run] += f;
                    torques[run] += t;
                }
                (run, f, t) = (i, Vector3::zeros(), Vector3::zeros());
            }
            f += f1;
            t += loads.t1(k);
            let j = (pair[1] as usize).wrapping_sub(first);
            if j < owned {
                forces[j] -= f1;
                torques[j] += loads.t2(k);
            } else {
                self.deferred[next] = EndLoads {
                    f1,
                    t2: loads.t2(k),
                };
                next += 1;
            }
            if KEEP_FORCES {
                self.bond_forces[offset + k] = f1;
            }
        }
        (self.run, self.f, self.t, self.next) = (run, f, t, next);
    }

    fn finish(self) {
        if self.run != usize::MAX {
            self.forces[self.run] += self.f;
            self.torques[self.run] += self.t;
        }
        debug_assert_eq!(self.next, self.deferred.len());
    }
}

/// One bond by the scalar kernel.
#[inline(never)]
pub(crate) fn scalar(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    b: usize,
    slot: &mut BeamLoads,
) -> Option<BondError> {
    let [i, j] = bonds.pairs[b];
    let (i_, j_) = (i as usize, j as usize);
    match strain_with(
        bonds.measure,
        &bonds.sections()[b],
        &bonds.frames[b],
        &positions[i_],
        &orientations[i_],
        &positions[j_],
        &orientations[j_],
    ) {
        Ok(s) => {
            *slot = bonds.stiffness()[b].loads(&s);
            None
        }
        Err(e) => Some(locate(e, b, i, j)),
    }
}

/// The instruction sets the block kernel is compiled for. All give bitwise the same
/// loads; [`Isa::best`] is what [`BeamBonds::compute`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// Whatever the compilation target has (two lanes of SSE2 on plain x86-64).
    Portable,
    /// Four lanes (x86-64 with AVX2 and FMA).
    Avx2,
    /// Eight lanes (x86-64).
    Avx512,
}

impl Isa {
    /// The widest this processor runs.
    pub fn best() -> Isa {
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .find(|isa| isa.available())
            .unwrap_or(Isa::Portable)
    }

    /// Whether this processor runs it.
    pub fn available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }
}

/// Compiles `$body` (a call of an `#[inline(always)]` function) once per
/// instruction set and runs the one for `$isa`, which the caller has checked this
/// processor has ([`Isa::available`]).
macro_rules! dispatch {
    ($isa:expr, $ret:ty, ($($arg:ident: $ty:ty),*), $body:expr) => {{
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn avx2($($arg: $ty),*) -> $ret {
            $body
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,fma")]
        fn avx512($($arg: $ty),*) -> $ret {
            $body
        }
        fn portable($($arg: $ty),*) -> $ret {
            $body
        }
        match $isa {
            Isa::Portable => portable($($arg),*),
            // SAFETY: the caller checked `isa.available()`.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { avx2($($arg),*) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { avx512($($arg),*) },
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => portable($($arg),*),
        }
    }};
}

/// [`run`] with `isa`, which the caller has checked this processor has.
pub(crate) fn loads(
    isa: Isa,
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    first: usize,
    out: &mut [BeamLoads],
) -> Option<BondError> {
    dispatch!(
        isa,
        Option<BondError>,
        (
            bonds: &BeamBonds,
            positions: &[Vector3<f64>],
            orientations: &[UnitQuaternion<f64>],
            first: usize,
            out: &mut [BeamLoads]
        ),
        run(bonds, positions, orientations, first, out)
    )
}

/// [`segment`] with `isa`, which the caller has checked this processor has.
pub(crate) fn fused(
    isa: Isa,
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    out: Segment,
) -> (Option<BondError>, f64) {
    dispatch!(
        isa,
        (Option<BondError>, f64),
        (
            bonds: &BeamBonds,
            positions: &[Vector3<f64>],
            orientations: &[UnitQuaternion<f64>],
            out: Segment
        ),
        segment(bonds, positions, orientations, out)
    )
}

/// [`run_energy`] with `isa`, which the caller has checked this processor has.
pub(crate) fn energy(
    isa: Isa,
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    first: usize,
    count: usize,
) -> Result<f64, BondError> {
    dispatch!(
        isa,
        Result<f64, BondError>,
        (
            bonds: &BeamBonds,
            positions: &[Vector3<f64>],
            orientations: &[UnitQuaternion<f64>],
            first: usize,
            count: usize
        ),
        run_energy(bonds, positions, orientations, first, count)
    )
}
