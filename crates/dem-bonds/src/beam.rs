//! One cohesive beam: kinematics (end rotations from quaternions) and loads (Eq. 1-4).

use std::f64::consts::PI;

use nalgebra::{UnitQuaternion, Vector3};

use crate::BondError;

/// Material and section of one beam (model.md section 2). All may change during a
/// run: densification updates `young`, `poisson`, `radius` and `rest_length`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamSection {
    /// Rest length `l` (m): the centre distance at creation.
    pub rest_length: f64,
    /// Beam radius `r_mu = r_tilde (r_1 + r_2) / 2` (m).
    pub radius: f64,
    /// Microscopic Young's modulus `E_mu` (Pa).
    pub young: f64,
    /// Microscopic Poisson's ratio `nu_mu`; `G_mu = E_mu / (2 (1 + nu_mu))`.
    pub poisson: f64,
}

impl BeamSection {
    /// The beam between spheres of radii `r1`, `r2` with `r_mu = r_tilde (r1 + r2)/2`.
    pub fn new(rest_length: f64, r1: f64, r2: f64, r_tilde: f64, young: f64, poisson: f64) -> Self {
        BeamSection {
            rest_length,
            radius: r_tilde * 0.5 * (r1 + r2),
            young,
            poisson,
        }
    }

    /// Cross-section area `S = pi r_mu^2`.
    pub fn area(&self) -> f64 {
        PI * self.radius * self.radius
    }

    /// Second moment of area `I = pi r_mu^4 / 4`.
    pub fn inertia(&self) -> f64 {
        PI * self.radius.powi(4) / 4.0
    }

    /// Polar moment `I_o = pi r_mu^4 / 2`.
    pub fn polar_inertia(&self) -> f64 {
        PI * self.radius.powi(4) / 2.0
    }

    /// Shear modulus `G = E / (2 (1 + nu))`.
    pub fn shear_modulus(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }
}

/// Where the beam's end sections sit in each element's body frame: the orientation
/// of the bond frame (x along the bond, y, z across it) relative to each element at
/// creation. Both ends start from the same world frame, so the initial twist is 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndFrames {
    /// Rotation from element 1's body frame to its end frame (x along the bond at creation).
    pub end1: UnitQuaternion<f64>,
    /// The same for element 2.
    pub end2: UnitQuaternion<f64>,
}

impl EndFrames {
    /// Frames of a bond created with elements at `p1`, `p2` oriented `q1`, `q2`.
    pub fn at_creation(
        p1: &Vector3<f64>,
        q1: &UnitQuaternion<f64>,
        p2: &Vector3<f64>,
        q2: &UnitQuaternion<f64>,
    ) -> Result<Self, BondError> {
        let d = p2 - p1;
        let len = d.norm();
        if !(len.is_finite() && len > 0.0) {
            return Err(BondError::Coincident { distance: len });
        }
        let world = bond_frame(&(d / len));
        Ok(EndFrames {
            end1: q1.inverse() * world,
            end2: q2.inverse() * world,
        })
    }
}

/// A rotation taking `e_x` to the unit vector `x` (the minimal one; 180 degrees
/// about `e_z` when `x = -e_x`).
fn bond_frame(x: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), x)
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI))
}

/// The deformation of one beam: its stretch, its local frame, the end rotations
/// relative to the chord, and the end sections' normals the exact loads need.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeamStrain {
    /// Current length minus rest length (m).
    pub dl: f64,
    /// Current length (m).
    pub length: f64,
    /// Local frame: `x` from element 1 to 2, `y`, `z` across.
    pub x: Vector3<f64>,
    /// A unit vector across the chord (the local y).
    pub y: Vector3<f64>,
    /// `x x y` (the local z).
    pub z: Vector3<f64>,
    /// Rotation of each end section relative to the chord, local components.
    /// `theta_1x = -phi/2`, `theta_2x = +phi/2`: only the relative twist `phi` is
    /// physical.
    pub theta1: Vector3<f64>,
    /// End 2's rotations about the local x, y, z (rad).
    pub theta2: Vector3<f64>,
    /// The end sections' normals `a_1`, `a_2` (world, unit): the bending angles are
    /// functions of `x . a_i` and the cross term of `a_1 . a_2`, which is what the
    /// loads differentiate.
    pub normals: [Vector3<f64>; 2],
    /// `d phi / d t`, the measured twist's slope against the swing-twist angle `t`
    /// (1 for [`RotationMeasure::Exact`], `cos(t/2)` for the half-angle sine).
    pub twist_slope: f64,
    /// How the angles are read.
    pub measure: RotationMeasure,
}

impl BeamStrain {
    /// Relative twist `phi = theta_2x - theta_1x` (rad).
    pub fn twist(&self) -> f64 {
        self.theta2.x - self.theta1.x
    }
}

/// Loads of one beam on its two elements. `F2 = -F1` (not stored).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BeamLoads {
    /// Force on element 1 (N).
    pub f1: Vector3<f64>,
    /// Torque on element 1 (N m).
    pub t1: Vector3<f64>,
    /// Torque on element 2 (N m).
    pub t2: Vector3<f64>,
}

impl BeamLoads {
    /// Force on element 2: `-f1`.
    pub fn f2(&self) -> Vector3<f64> {
        -self.f1
    }
}

/// How an end rotation of angle `a` about a unit axis `k` is measured. The paper's
/// Eq. 1-4 are linear in the angles; how angles are read off large rotations is left
/// open, so it is a choice (docs/bonds.md compares them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RotationMeasure {
    /// `a k`, the rotation vector: exact at any angle (atan2), three atan2 per bond.
    Exact,
    /// `2 sin(a/2) k`, the vector part of the rotation quaternion doubled: no
    /// transcendental call. Relative error `a^2/24`: 0.1 % at 9 degrees, 1 % at 28,
    /// 10 % at 90; it saturates at 2 (a half turn) instead of growing. The default:
    /// 1.5 times faster (docs/bonds.md), and below 10 degrees, where a linear
    /// Euler-Bernoulli beam is valid at all, it differs from `Exact` by under 0.13 %.
    #[default]
    HalfAngleSine,
}

impl RotationMeasure {
    /// Every measure, in the order a scene lists them.
    pub const ALL: [RotationMeasure; 2] = [RotationMeasure::HalfAngleSine, RotationMeasure::Exact];

    /// The name in a scene and in a run file's `measure` attribute.
    pub fn name(self) -> &'static str {
        match self {
            RotationMeasure::Exact => "exact",
            RotationMeasure::HalfAngleSine => "half_angle_sine",
        }
    }

    /// The measured angle of a rotation given by its sine `s >= 0` and cosine `c`.
    #[inline]
    fn angle(self, s: f64, c: f64) -> f64 {
        match self {
            RotationMeasure::Exact => s.atan2(c),
            // 2 sin(a/2) = sqrt(2 (1 - c)); written through s for accuracy near 0.
            RotationMeasure::HalfAngleSine => {
                if c > 0.0 {
                    s * (2.0 / (1.0 + c)).sqrt()
                } else {
                    (2.0 * (1.0 - c)).sqrt()
                }
            }
        }
    }

    /// `angle(s, c) / s` for `s > 0`: the factor that turns `sin(a) k` into the
    /// measured rotation vector, without the division for the half-angle measure.
    #[inline]
    fn per_sine(self, s: f64, c: f64) -> f64 {
        match self {
            RotationMeasure::HalfAngleSine if c > 0.0 => (2.0 / (1.0 + c)).sqrt(),
            _ => self.angle(s, c) / s,
        }
    }

    /// The same for a signed angle with sine `s` (any sign) and cosine `c`.
    #[inline]
    fn signed_angle(self, s: f64, c: f64) -> f64 {
        self.angle(s.abs(), c).copysign(s)
    }

    /// `d angle / d a` at the angle of cosine `c`: 1 for the exact angle, `cos(a/2)`
    /// for `2 sin(a/2)`.
    #[inline]
    fn slope(self, c: f64) -> f64 {
        match self {
            RotationMeasure::Exact => 1.0,
            RotationMeasure::HalfAngleSine => (0.5 * (1.0 + c)).max(0.0).sqrt(),
        }
    }

    /// One end's bending as a function of `c = x . a` (the cosine of its swing `a`
    /// from the chord): its rotation vector is `theta = h(c) (x cross a)`, whose
    /// square is `H(c) = h^2 (1 - c^2)`. Returns `(h, h', H', 1/(1 + c))`, with
    /// `s = |x cross a|` and `one_plus_c = 1 + c` given accurately by the caller.
    #[inline]
    fn bending(self, c: f64, s: f64, one_plus_c: f64) -> EndBending {
        // A swing of exactly a half turn has no axis; its floor keeps the loads
        // finite (no physical beam gets there).
        let opc = one_plus_c.max(1e-24);
        let k = 1.0 / opc;
        match self {
            RotationMeasure::HalfAngleSine => {
                // h = sqrt(2 / (1 + c)), H = 2 (1 - c).
                let h = (2.0 * k).sqrt();
                EndBending {
                    h,
                    dh: -0.5 * h * k,
                    d_square: -2.0,
                    k,
                }
            }
            RotationMeasure::Exact => {
                // h = a / sin a, H = a^2, H' = -2 h; h' = (h c - 1) / s^2, by its
                // series where that cancels.
                let a = s.atan2(c);
                let h = if s > 1e-150 {
                    a / s
                } else if c > 0.0 {
                    1.0
                } else {
                    a / 1e-150
                };
                let dh = if a < 1e-3 {
                    -(1.0 / 3.0 + 7.0 / 90.0 * a * a) * h
                } else {
                    (h * c - 1.0) / (s * s).max(1e-300)
                };
                EndBending {
                    h,
                    dh,
                    d_square: -2.0 * h,
                    k,
                }
            }
        }
    }
}

/// One end's bending function and its derivatives (see [`RotationMeasure::bending`]).
#[derive(Clone, Copy, Debug)]
struct EndBending {
    h: f64,
    dh: f64,
    /// `H'(c)`.
    d_square: f64,
    /// `1 / (1 + c)`, what the twist's gradient needs.
    k: f64,
}

/// The beam's deformation from the element positions and orientations, end
/// rotations measured exactly ([`RotationMeasure::Exact`]), for analysis.
pub fn strain(
    section: &BeamSection,
    frames: &EndFrames,
    p1: &Vector3<f64>,
    q1: &UnitQuaternion<f64>,
    p2: &Vector3<f64>,
    q2: &UnitQuaternion<f64>,
) -> Result<BeamStrain, BondError> {
    strain_with(RotationMeasure::Exact, section, frames, p1, q1, p2, q2)
}

/// The images of `e_x` and `e_y` under `q`: the first two columns of its rotation
/// matrix, read off the components (cheaper than rotating two vectors).
#[inline]
fn frame_axes(q: &UnitQuaternion<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let (xy, xz, yz, wx, wy, wz) = (x * y, x * z, y * z, w * x, w * y, w * z);
    (
        Vector3::new(1.0 - 2.0 * (yy + zz), 2.0 * (xy + wz), 2.0 * (xz - wy)),
        Vector3::new(2.0 * (xy - wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz + wx)),
    )
}

/// Undoes the minimal rotation taking the chord `x` to the section normal `a`
/// (given `w = x cross a` and `c = x . a`) on the vector `b`, without any
/// trigonometric call: `R v = c v + u x v + u (u . v) / (1 + c)`, `u = a x x = -w`.
#[inline]
fn unswing(b: &Vector3<f64>, w: &Vector3<f64>, c: f64) -> Vector3<f64> {
    if 1.0 + c > 1e-12 {
        let u = -w;
        b * c + u.cross(b) + u * (u.dot(b) / (1.0 + c))
    } else {
        // A half-turn swing about `b` itself (the normal points backwards): `b` is
        // already across the chord and is its own image.
        *b
    }
}

/// The beam's deformation, end rotations read with `measure`.
///
/// Each end section's normal `A_i` and reference direction `B_i` are the bond frame's
/// `e_x`, `e_y` carried by the element. Bending of end `i` is the minimal rotation
/// (swing) from the chord `x` to `A_i`; twist is the angle, about `x`, between the two
/// `B_i` once each end's swing is undone. This swing-twist split holds at any
/// rotation up to a half-turn swing, and rigid motions of the pair leave it zero.
#[inline]
pub fn strain_with(
    measure: RotationMeasure,
    section: &BeamSection,
    frames: &EndFrames,
    p1: &Vector3<f64>,
    q1: &UnitQuaternion<f64>,
    p2: &Vector3<f64>,
    q2: &UnitQuaternion<f64>,
) -> Result<BeamStrain, BondError> {
    let d = p2 - p1;
    let length = d.norm();
    // Coincident (or non-finite) elements have no chord: refuse rather than NaN.
    if !(length.is_finite() && length > 1e-12 * section.rest_length.abs().max(f64::MIN_POSITIVE)) {
        return Err(BondError::Coincident { distance: length });
    }
    let x = d * length.recip();
    let (a1, b1) = frame_axes(&(q1 * frames.end1));
    let (a2, b2) = frame_axes(&(q2 * frames.end2));
    let (w1, c1) = (x.cross(&a1), x.dot(&a1));
    let (w2, c2) = (x.cross(&a2), x.dot(&a2));
    // Reference directions with each swing undone: both across the chord.
    let r1 = unswing(&b1, &w1, c1);
    let r2 = unswing(&b2, &w2, c2);
    let cos_twist = r1.dot(&r2);
    let phi = measure.signed_angle(x.dot(&r1.cross(&r2)), cos_twist);
    // y halfway (in twist) between the ends, the bisector of r1 and r2: objective
    // and symmetric in 1 <-> 2. At a half-turn twist, a quarter turn from r1.
    let sum = r1 + r2;
    let n2 = sum.norm_squared();
    let y = if n2 > 1e-24 {
        sum * n2.sqrt().recip()
    } else {
        x.cross(&r1).normalize()
    };
    let z = x.cross(&y);
    let bend = |w: &Vector3<f64>, c: f64, b: &Vector3<f64>| {
        let s = w.norm();
        if s > 1e-300 {
            w * measure.per_sine(s, c)
        } else if c < 0.0 {
            b * measure.angle(0.0, c)
        } else {
            Vector3::zeros()
        }
    };
    let bend1 = bend(&w1, c1, &b1);
    let bend2 = bend(&w2, c2, &b2);
    Ok(BeamStrain {
        dl: length - section.rest_length,
        length,
        x,
        y,
        z,
        theta1: Vector3::new(-0.5 * phi, bend1.dot(&y), bend1.dot(&z)),
        theta2: Vector3::new(0.5 * phi, bend2.dot(&y), bend2.dot(&z)),
        normals: [a1, a2],
        twist_slope: measure.slope(cos_twist),
        measure,
    })
}

/// Loads of a beam in the deformation `s`: [`BeamStiffness::loads`] of the section.
#[inline]
pub fn loads(section: &BeamSection, s: &BeamStrain) -> BeamLoads {
    BeamStiffness::of(section).loads(s)
}

/// A section's stiffnesses over its rest length, the coefficients of Eq. 1-4.
///
/// Why: they are what the force loop needs per bond, so a set of beams forms them
/// once, when a section is set ([`BeamBonds::set_section`](crate::BeamBonds::set_section),
/// which densification calls when it changes one), not at every step: the block
/// kernel then reads 32 bytes per bond as before, and does about fifteen fewer
/// multiplications with a shorter dependency chain (5 % on the fused pass).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BeamStiffness {
    /// Rest length `l` (m).
    pub rest_length: f64,
    /// Axial stiffness `E S / l` (N/m).
    pub axial: f64,
    /// Bending stiffness `2 E I / l` (N m); Eq. 1's shear coefficient `6 E I / (l L)`
    /// is `3 bending / L`.
    pub bending: f64,
    /// Torsional stiffness `G I_o / l = E I / ((1 + nu) l)` (N m), since `I_o = 2 I`
    /// and `G = E / (2 (1 + nu))`.
    pub torsion: f64,
}

impl BeamStiffness {
    /// The stiffnesses of `section`.
    pub fn of(section: &BeamSection) -> Self {
        let inv_l = section.rest_length.recip();
        let ei = section.young * section.inertia();
        BeamStiffness {
            rest_length: section.rest_length,
            axial: section.young * section.area() * inv_l,
            bending: 2.0 * ei * inv_l,
            torsion: ei / (1.0 + section.poisson) * inv_l,
        }
    }

    /// Elastic energy of the beam in the deformation `s` (J): the potential whose
    /// small-strain gradient is Eq. 1-4,
    /// `1/2 (E S / l) dl^2 + 1/2 (G I_o / l) phi^2 + (2 E I / l) (t1^2 + t1 t2 + t2^2)`
    /// in each bending plane (`t` the end rotations about y, then about z).
    #[inline]
    pub fn energy(&self, s: &BeamStrain) -> f64 {
        let (a, c) = (&s.theta1, &s.theta2);
        let phi = s.twist();
        let bend = a.y * a.y + a.y * c.y + c.y * c.y + a.z * a.z + a.z * c.z + c.z * c.z;
        0.5 * (self.axial * s.dl * s.dl + self.torsion * phi * phi) + self.bending * bend
    }

    /// Loads of the beam in the deformation `s`: minus the gradient of
    /// [`energy`](Self::energy), exactly, at any rotation (Eq. 1-4 at small ones,
    /// with the twist as the difference `theta_2x - theta_1x`, model.md section 2).
    ///
    /// The energy is a function of five invariants of the pair: the length `L`, the
    /// swing cosines `c_i = x . a_i` of the end normals `a_i`, their dot product
    /// `a_1 . a_2` (the bending cross term, `theta_1 . theta_2 = h_1 h_2 (w_1 .
    /// w_2)` with `w_i = x cross a_i`), and the swing-twist angle `t`. Their
    /// gradients are closed forms: `dx = (I - x x^T) dp / L`; a rotation `delta` of
    /// element `i` turns `a_i` by `delta x a_i`; and the twist, the angle between
    /// the two ends' frames each carried onto the chord by its minimal rotation,
    /// moves by `(a_i + x) . delta / (1 + c_i)` (signed: + for end 2) and by
    /// `(w_2 / (1 + c_2) - w_1 / (1 + c_1)) . dx` when the chord turns (the
    /// holonomy of the minimal rotation, found from the energy's invariance under
    /// a rigid rotation of the pair). So force and torque balance hold exactly, a
    /// closed path of deformation does no work, and the shear force's lever arm is
    /// the current length `L`.
    #[inline]
    pub fn loads(&self, s: &BeamStrain) -> BeamLoads {
        let x = s.x;
        let [a1, a2] = s.normals;
        let (c1, c2) = (x.dot(&a1), x.dot(&a2));
        let (w1, w2) = (x.cross(&a1), x.cross(&a2));
        // 1 + c_i = |x + a_i|^2 / 2, accurate where c_i is near -1.
        let one_plus = |c: f64, a: &Vector3<f64>| {
            if c > 0.0 {
                1.0 + c
            } else {
                0.5 * (x + a).norm_squared()
            }
        };
        let e1 = s.measure.bending(c1, w1.norm(), one_plus(c1, &a1));
        let e2 = s.measure.bending(c2, w2.norm(), one_plus(c2, &a2));
        let w12 = w1.dot(&w2);
        let hh = e1.h * e2.h;
        let b = self.bending;
        // dU/dc_1, dU/dc_2 and dU/d(a_1 . a_2) of the bending energy
        // b (H(c_1) + H(c_2) + h(c_1) h(c_2) (a_1 . a_2 - c_1 c_2)).
        let bc1 = b * (e1.d_square + e1.dh * e2.h * w12 - hh * c2);
        let bc2 = b * (e2.d_square + e1.h * e2.dh * w12 - hh * c1);
        let be = b * hh;
        // dU/dt of the twist energy (G I_o / l) phi^2 / 2.
        let tau = self.torsion * s.twist() * s.twist_slope;
        // The components of a_i across the chord, and a_1 x a_2, from the w_i (no
        // cancellation at small angles).
        let (p1, p2) = (a1 - x * c1, a2 - x * c2);
        let a12 = w2 * c1 - w1 * c2 + x * x.dot(&w1.cross(&w2));
        let f1 = x * (self.axial * s.dl)
            + (p1 * bc1 + p2 * bc2 + (w2 * e2.k - w1 * e1.k) * tau) / s.length;
        let t1 = w1 * bc1 - a12 * be + (x + p1 * e1.k) * tau;
        let t2 = w2 * bc2 + a12 * be - (x + p2 * e2.k) * tau;
        BeamLoads { f1, t1, t2 }
    }
}

/// [`strain`] then [`loads`] (exact rotation measure).
pub fn beam_loads(
    section: &BeamSection,
    frames: &EndFrames,
    p1: &Vector3<f64>,
    q1: &UnitQuaternion<f64>,
    p2: &Vector3<f64>,
    q2: &UnitQuaternion<f64>,
) -> Result<BeamLoads, BondError> {
    beam_loads_with(RotationMeasure::Exact, section, frames, p1, q1, p2, q2)
}

/// [`strain_with`] then [`loads`].
pub fn beam_loads_with(
    measure: RotationMeasure,
    section: &BeamSection,
    frames: &EndFrames,
    p1: &Vector3<f64>,
    q1: &UnitQuaternion<f64>,
    p2: &Vector3<f64>,
    q2: &UnitQuaternion<f64>,
) -> Result<BeamLoads, BondError> {
    Ok(loads(
        section,
        &strain_with(measure, section, frames, p1, q1, p2, q2)?,
    ))
}

/// The beam's linear stiffness at rest, for static analysis: the 12 x 12 matrix `K`
/// with `K [u1, w1, u2, w2] = ` the loads that hold the ends displaced by `u1`, `u2`
/// (m) and rotated by the small rotation vectors `w1`, `w2` (rad), all in world
/// components; `x` is the unit bond direction from element 1 to element 2.
///
/// It is Eq. 1-4 linearised about the unstressed rest state (no geometric stiffness,
/// since no load acts there): `dl = x . (u2 - u1)`, the chord turns by
/// `psi = x cross (u2 - u1) / l`, each end section's rotation relative to the chord is
/// `w_i - psi` (its bending part across `x`), and the twist is `x . (w2 - w1)`. The
/// matrix is symmetric, positive semi-definite, and its null space is the six rigid
/// motions of the pair.
pub fn linear_stiffness(k: &BeamStiffness, x: &Vector3<f64>) -> nalgebra::SMatrix<f64, 12, 12> {
    let mut m = nalgebra::SMatrix::<f64, 12, 12>::zeros();
    for j in 0..12 {
        let mut d = [Vector3::zeros(); 4];
        d[j / 3][j % 3] = 1.0;
        let col = linear_loads(k, x, &d);
        for (block, v) in col.iter().enumerate() {
            for c in 0..3 {
                m[(3 * block + c, j)] = v[c];
            }
        }
    }
    m
}

/// [`linear_stiffness`] times one displacement `[u1, w1, u2, w2]` without forming
/// the matrix: the loads `K d` that hold the ends so displaced (force on end 1,
/// torque on end 1, force on end 2, torque on end 2), for matrix-free products
/// (the time step's spectral estimate).
pub fn linear_loads(
    k: &BeamStiffness,
    x: &Vector3<f64>,
    d: &[Vector3<f64>; 4],
) -> [Vector3<f64>; 4] {
    let l = k.rest_length;
    let [u1, w1, u2, w2] = *d;
    let du = u2 - u1;
    // The chord turns by psi; each end's rotation relative to it, across x.
    let psi = x.cross(&du) / l;
    let across = |v: Vector3<f64>| v - x * x.dot(&v);
    let (b1, b2) = (across(w1 - psi), across(w2 - psi));
    let phi = x.dot(&(w2 - w1));
    let f1 = x * (k.axial * x.dot(&du)) + x.cross(&(b1 + b2)) * (3.0 * k.bending / l);
    let f = BeamLoads {
        f1,
        t1: x * (k.torsion * phi) - (b1 * 2.0 + b2) * k.bending,
        t2: -x * (k.torsion * phi) - (b2 * 2.0 + b1) * k.bending,
    };
    // The beam's loads on its ends resist the displacement: K = -d(loads)/d(dofs).
    [-f.f1, -f.t1, f.f1, -f.t2]
}
