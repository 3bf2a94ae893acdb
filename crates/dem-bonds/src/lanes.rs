//! The beam kernel for the default
//! [`RotationMeasure::HalfAngleSine`](crate::RotationMeasure::HalfAngleSine), written
//! for the loop vectoriser.
//!
//! Why: LLVM does not vectorise the scalar kernel across bonds (its branches, and
//! elements gathered through indices, stop it). Here the bonds go through in blocks
//! of [`BLOCK`]: a scalar gather copies the two elements' positions and orientations
//! into one contiguous array per component, one branch-free loop over the block
//! computes the regular case (every swing and the twist below a quarter turn, a
//! proper chord) from those and the bond's own arrays, and any other bond is then
//! recomputed by the scalar kernel ([`strain_with`](crate::strain_with)), which
//! defines the semantics. The block loop is compiled once per instruction set
//! (`#[target_feature]`) and chosen at run time ([`Isa::best`]).
//!
//! Rust never contracts `a * b + c` into a fused multiply-add, and IEEE division and
//! square root are exact, so every instruction set, and the scalar remainder of a
//! vector loop, gives bitwise the same loads: results depend neither on the thread
//! count nor on the machine.

use nalgebra::{UnitQuaternion, Vector3};

use crate::BondError;
use crate::beam::{BeamLoads, BeamSection, EndFrames, RotationMeasure, loads, strain_with};
use crate::set::{BeamBonds, locate};

/// Bonds per block: a block's gathered inputs (7 KiB) and its bond data and loads
/// (11 KiB) stay in L1. Blocks of 16, 64 and 128 measure the same within this
/// machine's noise (41-43 M bonds per second at best, examples/kernel_speed.rs).
const BLOCK: usize = 64;

type Lanes = [f64; BLOCK];

/// A block's element inputs, one array per scalar quantity.
struct Gathered {
    /// Positions and orientations (w, i, j, k) of ends 1 and 2.
    p1: [Lanes; 3],
    p2: [Lanes; 3],
    q1: [Lanes; 4],
    q2: [Lanes; 4],
}

impl Gathered {
    fn new() -> Box<Self> {
        let zero = [0.0; BLOCK];
        Box::new(Gathered {
            p1: [zero; 3],
            p2: [zero; 3],
            q1: [zero; 4],
            q2: [zero; 4],
        })
    }

    #[inline(always)]
    fn fill(
        &mut self,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        pairs: &[[u32; 2]],
    ) {
        let quat = |q: &mut [Lanes; 4], k: usize, o: &UnitQuaternion<f64>| {
            q[0][k] = o.w;
            q[1][k] = o.i;
            q[2][k] = o.j;
            q[3][k] = o.k;
        };
        let point = |p: &mut [Lanes; 3], k: usize, v: &Vector3<f64>| {
            p[0][k] = v.x;
            p[1][k] = v.y;
            p[2][k] = v.z;
        };
        for (k, &[i, j]) in pairs.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            point(&mut self.p1, k, &positions[i]);
            point(&mut self.p2, k, &positions[j]);
            quat(&mut self.q1, k, &orientations[i]);
            quat(&mut self.q2, k, &orientations[j]);
        }
    }
}

type V = Vector3<f64>;

/// Hamilton product of `(w, v)` quaternions.
#[inline(always)]
fn qmul(aw: f64, av: V, bw: f64, bv: V) -> (f64, V) {
    (aw * bw - av.dot(&bv), bv * aw + av * bw + av.cross(&bv))
}

/// The images of `e_x` and `e_y` under the unit quaternion `(w, v)`.
#[inline(always)]
fn axes(w: f64, v: V) -> (V, V) {
    let (x, y, z) = (v.x, v.y, v.z);
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let (xy, xz, yz, wx, wy, wz) = (x * y, x * z, y * z, w * x, w * y, w * z);
    (
        V::new(1.0 - 2.0 * (yy + zz), 2.0 * (xy + wz), 2.0 * (xz - wy)),
        V::new(2.0 * (xy - wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz + wx)),
    )
}

/// The loads of every lane of the block, regular case: [`strain_with`] under
/// HalfAngleSine and [`loads`] with the branches resolved for cosines > 0.
#[inline(always)]
fn compute(
    g: &Gathered,
    frames: &[EndFrames],
    sections: &[BeamSection],
    out: &mut [BeamLoads],
    regular: &mut [bool; BLOCK],
) {
    let n = out.len();
    let (frames, sections) = (&frames[..n], &sections[..n]);
    for k in 0..n {
        let v3 = |a: &[Lanes; 3]| V::new(a[0][k], a[1][k], a[2][k]);
        let q = |a: &[Lanes; 4]| (a[0][k], V::new(a[1][k], a[2][k], a[3][k]));
        let (p1, p2) = (v3(&g.p1), v3(&g.p2));
        let ((q1w, q1v), (q2w, q2v)) = (q(&g.q1), q(&g.q2));
        let f = &frames[k];
        let (e1w, e1v) = (f.end1.w, f.end1.imag());
        let (e2w, e2v) = (f.end2.w, f.end2.imag());
        let s = &sections[k];
        let (rest, radius, young, poisson) = (s.rest_length, s.radius, s.young, s.poisson);

        // Strain.
        let d = p2 - p1;
        let length = d.dot(&d).sqrt();
        let x = d * (1.0 / length);
        let (m1w, m1v) = qmul(q1w, q1v, e1w, e1v);
        let (m2w, m2v) = qmul(q2w, q2v, e2w, e2v);
        let (a1, b1) = axes(m1w, m1v);
        let (a2, b2) = axes(m2w, m2v);
        let (w1, c1) = (x.cross(&a1), x.dot(&a1));
        let (w2, c2) = (x.cross(&a2), x.dot(&a2));
        let k1 = 1.0 / (1.0 + c1);
        let k2 = 1.0 / (1.0 + c2);
        // Swing undone: R b = c b - w x b + w (w . b) / (1 + c).
        let r1 = b1 * c1 - w1.cross(&b1) + w1 * (w1.dot(&b1) * k1);
        let r2 = b2 * c2 - w2.cross(&b2) + w2 * (w2.dot(&b2) * k2);
        let ct = r1.dot(&r2);
        let phi = x.dot(&r1.cross(&r2)) * (2.0 / (1.0 + ct)).sqrt();
        let sum = r1 + r2;
        let y = sum * (1.0 / sum.dot(&sum).sqrt());
        let z = x.cross(&y);
        let bend1 = w1 * (2.0 * k1).sqrt();
        let bend2 = w2 * (2.0 * k2).sqrt();
        let (t1y, t1z) = (bend1.dot(&y), bend1.dot(&z));
        let (t2y, t2z) = (bend2.dot(&y), bend2.dot(&z));

        // Loads (Eq. 1-4).
        let inv_l = 1.0 / rest;
        let rr = radius * radius;
        let area = std::f64::consts::PI * rr;
        let inertia = std::f64::consts::FRAC_PI_4 * rr * rr;
        let ei = young * inertia;
        let axial = young * area * (length - rest) * inv_l;
        let shear = 6.0 * ei * inv_l / length;
        let f1 = x * axial + (z * (t2y + t1y) - y * (t2z + t1z)) * shear;
        let torsion = young / (2.0 * (1.0 + poisson)) * (2.0 * inertia) * phi * inv_l;
        let bb = 2.0 * ei * inv_l;
        let t1 = x * torsion - (y * (t2y + 2.0 * t1y) + z * (t2z + 2.0 * t1z)) * bb;
        let t2 = x * -torsion - (y * (2.0 * t2y + t1y) + z * (2.0 * t2z + t1z)) * bb;
        out[k] = BeamLoads { f1, t1, t2 };
        // NaN fails every comparison, so non-finite input goes to the scalar kernel.
        // `&`, not `&&`: no branch in the vector loop.
        regular[k] = (length > (1e-12 * rest).abs().max(f64::MIN_POSITIVE))
            & (length < f64::INFINITY)
            & (c1 > 0.0)
            & (c2 > 0.0)
            & (ct > 0.0);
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
    let mut g = Gathered::new();
    let mut regular = [false; BLOCK];
    for (n, slots) in out.chunks_mut(BLOCK).enumerate() {
        let b0 = first + n * BLOCK;
        let b1 = b0 + slots.len();
        g.fill(positions, orientations, &bonds.pairs[b0..b1]);
        compute(
            &g,
            &bonds.frames[b0..b1],
            &bonds.sections[b0..b1],
            slots,
            &mut regular,
        );
        for (k, slot) in slots.iter_mut().enumerate() {
            if !regular[k]
                && let Some(e) = scalar(bonds, positions, orientations, b0 + k, slot)
            {
                return Some(e);
            }
        }
    }
    None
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
        &bonds.sections[b],
        &bonds.frames[b],
        &positions[i_],
        &orientations[i_],
        &positions[j_],
        &orientations[j_],
    ) {
        Ok(s) => {
            *slot = loads(&bonds.sections[b], &s);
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
    /// Four lanes (x86-64).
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
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }
}

/// [`run`] on the HalfAngleSine bonds `first ..`, with `isa`, which the caller has
/// checked this processor has ([`Isa::available`]).
pub(crate) fn half_angle_sine(
    isa: Isa,
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    first: usize,
    out: &mut [BeamLoads],
) -> Option<BondError> {
    debug_assert_eq!(bonds.measure, RotationMeasure::HalfAngleSine);
    match isa {
        Isa::Portable => run(bonds, positions, orientations, first, out),
        // SAFETY: the caller checked `isa.available()`.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { run_avx2(bonds, positions, orientations, first, out) },
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { run_avx512(bonds, positions, orientations, first, out) },
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx2 | Isa::Avx512 => run(bonds, positions, orientations, first, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    first: usize,
    out: &mut [BeamLoads],
) -> Option<BondError> {
    run(bonds, positions, orientations, first, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn run_avx512(
    bonds: &BeamBonds,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    first: usize,
    out: &mut [BeamLoads],
) -> Option<BondError> {
    run(bonds, positions, orientations, first, out)
}
