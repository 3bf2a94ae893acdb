//! Frictionless indentation of an elastic layer bonded to a rigid base by a
//! rigid axisymmetric punch (a sphere, taken as Hertz's paraboloid, or a sharp
//! cone), solved numerically for any Poisson's ratio and any contact radius
//! over thickness: the reference a block held at its base is compared with
//! (docs/indentation.md, "On a bonded layer").
//!
//! The layer's surface displacement under an axisymmetric pressure `p(r)` is
//! `w(r) = (2 / E*) int_0^inf P(k) L(k t) J0(k r) dk`, with `P(k)` the pressure's
//! Hankel transform, `E* = E / (1 - nu^2)` and, for a layer of thickness `t`
//! bonded to a rigid base with a frictionless top,
//! `L(x) = (2 kappa sinh 2x - 4x) / (2 kappa cosh 2x + 1 + kappa^2 + 4x^2)`,
//! `kappa = 3 - 4 nu` (`L = 1` is the half-space). Writing the pressure
//! through `P(k) = int_0^a g(s) cos(k s) ds` turns the mixed boundary problem
//! into a Fredholm equation of the second kind on the contact radius `a`
//! (the method of Lebedev and Ufliand 1958, J. Appl. Math. Mech. 22, 442):
//!
//! `g(s) - (1/pi) int_0^a K(s, u) g(u) du = (E*/2) A[w](s)`, `0 <= s <= a`,
//! `K(s, u) = F(s - u) + F(s + u)`, `F(z) = int_0^inf (1 - L(k t)) cos(k z) dk`,
//!
//! where `A[w](s) = (2/pi) d/ds int_0^s r w(r) / sqrt(s^2 - r^2) dr` is the
//! Abel transform of the punch's displacement `w = delta - f(r)`:
//! `(2/pi) (delta - s^2 / R)` for the paraboloid `f = r^2 / (2R)`,
//! `(2/pi) delta - s cot(alpha)` for the cone `f = r cot(alpha)`. A smooth
//! punch's pressure vanishes at the contact's edge, `g(a) = 0`, which fixes
//! the depth `delta` for a contact radius `a`; the force is
//! `P = 2 pi int_0^a g(s) ds`. With `L = 1` the kernel vanishes and this is
//! Hertz's and Sneddon's solution exactly.
//!
//! Numerically: `F` by composite Gauss-Legendre quadrature in `k t` up to 30
//! (`1 - L` has fallen below 1e-20 there), the integral equation by Nyström's
//! method on Gauss-Legendre points, and the contact radius for a given depth
//! by the Illinois variant of regula falsi. The tests check the half-space's
//! solutions, Dimitriadis et al.'s expansion for small `a / t` (2002,
//! Biophys. J. 82, 2798, Eq. 11), the thin compressible layer's limit and the
//! quadrature's convergence. The Gauss-Legendre rule is computed here (Newton
//! on the Legendre polynomial, a dozen lines) rather than taken from a crate
//! for one rule of fixed order.
//!
//! How far a flat at a cone's tip moves Sneddon's curve: on the layer of the
//! 16 000-element block of docs/indentation.md (9.41 mm, `nu = 0.17`), the
//! depth `h_eq` at which the sharp cone carries a cone's force with a flat of
//! 1.2 mean element radii (0.337 mm), over its depths of 1 to 3.3 radii, is
//! the line `h_eq = 1.02 h + 0.42 r`, as the block's curve is (0.98, 0.40).
//!
//! ```
//! use dem_sim::indentation::layer::{BondedLayer, Punch};
//! let (r, alpha) = (0.337e-3, 70.3f64.to_radians());
//! let layer = BondedLayer::new(9.41e-3, 0.17, 74.1e9).unwrap();
//! let sharp = Punch::Cone { half_angle: alpha };
//! let flat = Punch::FlatCone { half_angle: alpha, flat_radius: 1.2 * r };
//! let points: Vec<(f64, f64)> = (0..6)
//!     .map(|k| {
//!         let h = (1.0 + 2.3 * k as f64 / 5.0) * r;
//!         let ratio = layer.at_depth(flat, h).unwrap().force
//!             / layer.at_depth(sharp, h).unwrap().force;
//!         (h, h * ratio.sqrt())
//!     })
//!     .collect();
//! let (mx, my) = points.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0 / 6.0, a.1 + p.1 / 6.0));
//! let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
//! let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
//! let slope = sxy / sxx;
//! let shift = (my - slope * mx) / r;
//! assert!((slope - 1.02).abs() < 0.01 && (shift - 0.42).abs() < 0.01, "{slope} {shift}");
//! ```

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};

/// The rigid punch: its profile `f(r)` above its tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Punch {
    /// Hertz's paraboloid `f = r^2 / (2 R)`, a sphere of radius `R` (m) at
    /// contact radii small beside it.
    Sphere {
        /// `R` (m).
        radius: f64,
    },
    /// A sharp cone, `f = r cot(alpha)`.
    Cone {
        /// `alpha`, between the axis and the surface (rad), in `(0, pi/2)`.
        half_angle: f64,
    },
    /// A cone blunted by a flat of radius `b` at its tip, `f = max(0, r - b) cot(alpha)`:
    /// a sharp tip pressed on a body that cannot follow it below a length `b`.
    FlatCone {
        /// `alpha`, between the axis and the surface (rad), in `(0, pi/2)`.
        half_angle: f64,
        /// `b` (m), at least 0.
        flat_radius: f64,
    },
}

impl Punch {
    /// The half-space's force at `depth`: Hertz's `(4/3) E* sqrt(R) h^(3/2)`,
    /// Sneddon's `(2/pi) E* tan(alpha) h^2` (the sharp cone's, for a blunted
    /// one too: the reference its flat is measured against).
    pub fn half_space_force(&self, depth: f64, e_star: f64) -> f64 {
        match *self {
            Punch::Sphere { radius } => 4.0 / 3.0 * e_star * radius.sqrt() * depth.powf(1.5),
            Punch::Cone { half_angle } | Punch::FlatCone { half_angle, .. } => {
                2.0 / PI * e_star * half_angle.tan() * depth * depth
            }
        }
    }

    /// The half-space's contact radius at `depth` (`sqrt(R h)`, `2 h tan(alpha) / pi`,
    /// plus the flat): where the search for the layer's starts.
    pub fn half_space_contact_radius(&self, depth: f64) -> f64 {
        match *self {
            Punch::Sphere { radius } => (radius * depth).sqrt(),
            Punch::Cone { half_angle } => 2.0 / PI * depth * half_angle.tan(),
            Punch::FlatCone {
                half_angle,
                flat_radius,
            } => 2.0 / PI * depth * half_angle.tan() + flat_radius,
        }
    }

    /// The Abel transform of the profile, `(2/pi) s int_0^(pi/2) f'(s sin(theta)) d theta`.
    fn abel(&self, s: f64) -> f64 {
        match *self {
            Punch::Sphere { radius } => 2.0 / PI * s * s / radius,
            Punch::Cone { half_angle } => s / half_angle.tan(),
            Punch::FlatCone {
                half_angle,
                flat_radius,
            } => {
                if s <= flat_radius {
                    0.0
                } else {
                    2.0 / PI * s / half_angle.tan() * (PI / 2.0 - (flat_radius / s).asin())
                }
            }
        }
    }
}

/// Why a layer or a contact on it cannot be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LayerError {
    /// The thickness is not a positive finite number.
    #[error("the layer's thickness is {0} m: expected a positive finite number")]
    Thickness(f64),
    /// Poisson's ratio is outside `(-1, 1/2]`.
    #[error("the layer's Poisson's ratio is {0}: expected a number in (-1, 0.5]")]
    Poisson(f64),
    /// The contact modulus is not a positive finite number.
    #[error(
        "the layer's contact modulus E / (1 - nu^2) is {0} Pa: expected a positive finite number"
    )]
    Modulus(f64),
    /// The punch's radius or half-angle is out of range.
    #[error(
        "the punch is {0:?}: expected a positive radius, or a half-angle in (0, pi/2) rad (and a flat radius of at least 0)"
    )]
    Punch(Punch),
    /// The depth or contact radius is not a positive finite number.
    #[error("the {what} is {value} m: expected a positive finite number")]
    NotPositive {
        /// `"depth"` or `"contact radius"`.
        what: &'static str,
        /// What was given.
        value: f64,
    },
    /// A loading curve with too few points past first contact to fit a line.
    #[error(
        "the loading curve has {0} distinct point(s) past first contact with a force: at least 2 are needed (output the series more often)"
    )]
    TooFewPoints(usize),
    /// The contact radius is too large beside the thickness for the kernel's
    /// quadrature.
    #[error(
        "the contact radius reaches {ratio} times the layer's thickness: the solution is computed up to {MAX_RADIUS_OVER_THICKNESS} times (beyond, the layer is thin and the contact is Winkler's)"
    )]
    TooWide {
        /// `a / t`.
        ratio: f64,
    },
}

/// The largest contact radius over thickness solved.
pub const MAX_RADIUS_OVER_THICKNESS: f64 = 10.0;

/// Nyström's points on the contact radius (tested converged to 1e-7 at the
/// widest contact).
const NYSTROM_POINTS: usize = 32;
/// `1 - L(x)` is below 1e-20 beyond this `x = k t`.
const KERNEL_END: f64 = 30.0;
/// Gauss-Legendre points per panel of the kernel's quadrature.
const PANEL_POINTS: usize = 10;

/// The contact on the layer for one contact radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayerContact {
    /// `a` (m).
    pub contact_radius: f64,
    /// The punch's depth past first contact, `delta` (m).
    pub depth: f64,
    /// The force (N).
    pub force: f64,
    /// The half-space's force at the same depth (N).
    pub half_space_force: f64,
}

impl LayerContact {
    /// The force over the half-space's at the same depth: the layer's factor.
    pub fn factor(&self) -> f64 {
        self.force / self.half_space_force
    }
}

/// The depths at which the layer's force is a measured curve's, and the line
/// through them ([`BondedLayer::equivalent_depth`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EquivalentDepth {
    /// `[h, h_eq]` (m): a depth past first contact and the depth at which the
    /// layer carries the force measured there.
    pub points: Vec<[f64; 2]>,
    /// The least-squares line `h_eq = slope h + shift`: a modulus other than
    /// the layer's moves the slope from 1 (as the square root of their ratio
    /// for a cone), an offset in the depth gives the shift.
    pub slope: f64,
    /// See `slope` (m).
    pub shift: f64,
}

/// An elastic layer bonded to a rigid base, indented on its free face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondedLayer {
    thickness: f64,
    poisson: f64,
    contact_modulus: f64,
}

impl BondedLayer {
    /// A layer of `thickness` (m), Poisson's ratio `poisson` and contact
    /// modulus `E / (1 - nu^2)` (Pa) for a rigid punch.
    pub fn new(thickness: f64, poisson: f64, contact_modulus: f64) -> Result<Self, LayerError> {
        if !(thickness.is_finite() && thickness > 0.0) {
            return Err(LayerError::Thickness(thickness));
        }
        if !(poisson > -1.0 && poisson <= 0.5) {
            return Err(LayerError::Poisson(poisson));
        }
        if !(contact_modulus.is_finite() && contact_modulus > 0.0) {
            return Err(LayerError::Modulus(contact_modulus));
        }
        Ok(BondedLayer {
            thickness,
            poisson,
            contact_modulus,
        })
    }

    /// `1 - L(x)`, written so that it neither cancels at small `x` nor
    /// overflows at large: `2 kappa (cosh - sinh) = 2 kappa e^(-2x)`.
    fn compliance_deficit(&self, x: f64) -> f64 {
        let kappa = 3.0 - 4.0 * self.poisson;
        let common = 1.0 + kappa * kappa + 4.0 * x * x;
        (2.0 * kappa * (-2.0 * x).exp() + common + 4.0 * x)
            / (2.0 * kappa * (2.0 * x).cosh() + common)
    }

    /// The contact of `punch` at contact radius `a` (m).
    pub fn at_contact_radius(&self, punch: Punch, a: f64) -> Result<LayerContact, LayerError> {
        check_punch(punch)?;
        if !(a.is_finite() && a > 0.0) {
            return Err(LayerError::NotPositive {
                what: "contact radius",
                value: a,
            });
        }
        let ratio = a / self.thickness;
        if ratio > MAX_RADIUS_OVER_THICKNESS {
            return Err(LayerError::TooWide { ratio });
        }
        Ok(self.solve(punch, a, NYSTROM_POINTS, PANEL_POINTS))
    }

    /// The contact of `punch` at `depth` past first contact (m).
    pub fn at_depth(&self, punch: Punch, depth: f64) -> Result<LayerContact, LayerError> {
        check_punch(punch)?;
        if !(depth.is_finite() && depth > 0.0) {
            return Err(LayerError::NotPositive {
                what: "depth",
                value: depth,
            });
        }
        // The depth rises with the contact radius. Bracket from the
        // half-space's radius: down while the punch would sink too far (a
        // blunted one's start is a guess), then up; the layer's contact is the
        // wider one, as it is the stiffer.
        let widest = MAX_RADIUS_OVER_THICKNESS * self.thickness;
        let mut lo = punch.half_space_contact_radius(depth).min(widest);
        let mut f_lo = self.at_contact_radius(punch, lo)?.depth - depth;
        while f_lo >= 0.0 {
            if f_lo == 0.0 {
                return self.at_contact_radius(punch, lo);
            }
            lo *= 0.5;
            f_lo = self.at_contact_radius(punch, lo)?.depth - depth;
        }
        let mut hi = lo;
        let mut f_hi = f_lo;
        while f_hi < 0.0 {
            if hi >= widest {
                return Err(LayerError::TooWide {
                    ratio: hi / self.thickness,
                });
            }
            (lo, f_lo) = (hi, f_hi);
            hi = (2.0 * hi).min(widest);
            f_hi = self.at_contact_radius(punch, hi)?.depth - depth;
        }
        // Illinois: regula falsi halving the weight of an end kept twice.
        let mut side = 0;
        for _ in 0..100 {
            let a = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
            let contact = self.at_contact_radius(punch, a)?;
            let f = contact.depth - depth;
            if f.abs() <= 1e-13 * depth || (hi - lo) <= 1e-14 * hi {
                return Ok(contact);
            }
            if f < 0.0 {
                (lo, f_lo) = (a, f);
                if side == -1 {
                    f_hi *= 0.5;
                }
                side = -1;
            } else {
                (hi, f_hi) = (a, f);
                if side == 1 {
                    f_lo *= 0.5;
                }
                side = 1;
            }
        }
        self.at_contact_radius(punch, 0.5 * (lo + hi))
    }

    /// The depths `h_eq = h (P / P_layer(h))^(1/n)` at which the layer's force
    /// is the one measured at `h` (`n` the half-space's power of the depth:
    /// 3/2 for the sphere, 2 for the cones), at the rows of `loading` (depth
    /// past first contact (m), force (N), in loading order) nearest 0.3, 0.4,
    /// ..., 1 of its largest depth, and the line through them.
    pub fn equivalent_depth(
        &self,
        punch: Punch,
        loading: &[[f64; 2]],
    ) -> Result<EquivalentDepth, LayerError> {
        let power = match punch {
            Punch::Sphere { .. } => 1.5,
            Punch::Cone { .. } | Punch::FlatCone { .. } => 2.0,
        };
        let h_max = loading.iter().map(|p| p[0]).fold(0.0, f64::max);
        let mut rows: Vec<usize> = (3..=10)
            .filter_map(|k| {
                let target = 0.1 * k as f64 * h_max;
                (0..loading.len())
                    .filter(|&i| loading[i][0] > 0.0 && loading[i][1] > 0.0)
                    .min_by(|&a, &b| {
                        (loading[a][0] - target)
                            .abs()
                            .total_cmp(&(loading[b][0] - target).abs())
                    })
            })
            .collect();
        rows.dedup();
        if rows.len() < 2 {
            return Err(LayerError::TooFewPoints(rows.len()));
        }
        let points = rows
            .iter()
            .map(|&i| {
                let [h, force] = loading[i];
                let layer = self.at_depth(punch, h)?.force;
                Ok([h, h * (force / layer).powf(1.0 / power)])
            })
            .collect::<Result<Vec<_>, LayerError>>()?;
        let n = points.len() as f64;
        let (mx, my) = points
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
        let sxy: f64 = points.iter().map(|p| (p[0] - mx) * (p[1] - my)).sum();
        let sxx: f64 = points.iter().map(|p| (p[0] - mx).powi(2)).sum();
        let slope = sxy / sxx;
        Ok(EquivalentDepth {
            points,
            slope,
            shift: my - slope * mx,
        })
    }

    /// Nyström's solution with `n` points on `[0, a]` and `panel` points per
    /// panel of the kernel's quadrature.
    fn solve(&self, punch: Punch, a: f64, n: usize, panel: usize) -> LayerContact {
        let t = self.thickness;
        let (nodes, weights) = gauss_legendre(n);
        let s: Vec<f64> = nodes.iter().map(|x| 0.5 * a * (x + 1.0)).collect();
        let w: Vec<f64> = weights.iter().map(|x| 0.5 * a * x).collect();
        // F(z) = (1/t) int_0^30 (1 - L(x)) cos(x z / t) dx on panels short
        // enough for the widest argument, 2a/t: a few radians of cos per panel.
        let z_max = 2.0 * a / t;
        let width = (0.5f64).min(2.0 / z_max.max(1e-300));
        let panels = (KERNEL_END / width).ceil() as usize;
        let width = KERNEL_END / panels as f64;
        let (pn, pw) = gauss_legendre(panel);
        let mut x = Vec::with_capacity(panels * panel);
        let mut mw = Vec::with_capacity(panels * panel);
        for p in 0..panels {
            let x0 = p as f64 * width;
            for (node, weight) in pn.iter().zip(&pw) {
                let xi = x0 + 0.5 * width * (node + 1.0);
                x.push(xi);
                mw.push(0.5 * width * weight * self.compliance_deficit(xi));
            }
        }
        let kernel = |z: f64| -> f64 {
            let zt = z / t;
            x.iter()
                .zip(&mw)
                .map(|(xi, m)| m * (xi * zt).cos())
                .sum::<f64>()
                / t
        };
        let k_of = |si: f64, uj: f64| kernel((si - uj).abs()) + kernel(si + uj);
        let mut matrix = DMatrix::<f64>::identity(n, n);
        for i in 0..n {
            for j in 0..n {
                matrix[(i, j)] -= k_of(s[i], s[j]) * w[j] / PI;
            }
        }
        // The right-hand side per unit depth, and the profile's part, both
        // without the factor E*/2 (applied to the force).
        let profile = |si: f64| -punch.abel(si);
        let unit = DVector::from_element(n, 2.0 / PI);
        let shape = DVector::from_iterator(n, s.iter().map(|&si| profile(si)));
        let lu = matrix.lu();
        let g_unit = lu.solve(&unit).expect("I - K/pi is regular: K is small");
        let g_shape = lu.solve(&shape).expect("I - K/pi is regular: K is small");
        // g at s = a by Nyström's interpolation; g(a) = 0 fixes the depth.
        let at_edge = |g: &DVector<f64>, rhs: f64| {
            rhs + (0..n).map(|j| k_of(a, s[j]) * w[j] * g[j]).sum::<f64>() / PI
        };
        let edge_unit = at_edge(&g_unit, 2.0 / PI);
        let edge_shape = at_edge(&g_shape, profile(a));
        let depth = -edge_shape / edge_unit;
        let integral: f64 = (0..n)
            .map(|j| w[j] * (depth * g_unit[j] + g_shape[j]))
            .sum();
        let force = 2.0 * PI * 0.5 * self.contact_modulus * integral;
        LayerContact {
            contact_radius: a,
            depth,
            force,
            half_space_force: punch.half_space_force(depth, self.contact_modulus),
        }
    }
}

fn check_punch(punch: Punch) -> Result<(), LayerError> {
    let ok = match punch {
        Punch::Sphere { radius } => radius.is_finite() && radius > 0.0,
        Punch::Cone { half_angle } => half_angle > 0.0 && half_angle < PI / 2.0,
        Punch::FlatCone {
            half_angle,
            flat_radius,
        } => {
            half_angle > 0.0
                && half_angle < PI / 2.0
                && flat_radius >= 0.0
                && flat_radius.is_finite()
        }
    };
    if ok {
        Ok(())
    } else {
        Err(LayerError::Punch(punch))
    }
}

/// The `n`-point Gauss-Legendre rule on `[-1, 1]`: Newton's iteration on
/// `P_n` from Chebyshev's estimate of each root.
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    for i in 0..n.div_ceil(2) {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut derivative = 0.0;
        for _ in 0..100 {
            // P_n(x) and P_n'(x) by the three-term recurrence.
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let k = k as f64;
                (p0, p1) = (p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k);
            }
            derivative = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let step = p1 / derivative;
            x -= step;
            if step.abs() < 1e-16 {
                break;
            }
        }
        nodes[i] = -x;
        nodes[n - 1 - i] = x;
        let w = 2.0 / ((1.0 - x * x) * derivative * derivative);
        weights[i] = w;
        weights[n - 1 - i] = w;
    }
    (nodes, weights)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPHERE: Punch = Punch::Sphere { radius: 0.01 };

    fn cone() -> Punch {
        Punch::Cone {
            half_angle: 70.3f64.to_radians(),
        }
    }

    fn close(got: f64, expected: f64, tolerance: f64, what: &str) {
        assert!(
            (got / expected - 1.0).abs() <= tolerance,
            "{what}: {got} against {expected} (tolerance {tolerance})"
        );
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_to_degree_2n_minus_1() {
        for n in [1usize, 2, 5, 10, 32] {
            let (x, w) = gauss_legendre(n);
            for degree in 0..2 * n {
                let got: f64 = x
                    .iter()
                    .zip(&w)
                    .map(|(x, w)| w * x.powi(degree as i32))
                    .sum();
                let exact = if degree % 2 == 0 {
                    2.0 / (degree as f64 + 1.0)
                } else {
                    0.0
                };
                assert!(
                    (got - exact).abs() < 1e-13,
                    "n {n}, degree {degree}: {got} vs {exact}"
                );
            }
        }
    }

    /// On a layer a billion contact radii thick, the contact is the
    /// half-space's: Hertz's `delta = a^2 / R`, Sneddon's `delta = pi a cot(alpha) / 2`,
    /// their forces; the first correction is of order `a / t`, 1e-9.
    #[test]
    fn a_thick_layer_is_hertzs_and_sneddons_half_space() {
        let layer = BondedLayer::new(1e6, 0.17, 74e9).unwrap();
        let a = 1e-3;
        let sphere = layer.at_contact_radius(SPHERE, a).unwrap();
        close(sphere.depth, a * a / 0.01, 1e-8, "Hertz's depth");
        close(
            sphere.force,
            4.0 * 74e9 * a.powi(3) / (3.0 * 0.01),
            1e-8,
            "Hertz's force",
        );
        let sneddon = layer.at_contact_radius(cone(), a).unwrap();
        let tan = 70.3f64.to_radians().tan();
        close(sneddon.depth, PI * a / (2.0 * tan), 1e-8, "Sneddon's depth");
        close(sneddon.factor(), 1.0, 1e-8, "Sneddon's force");
        let back = layer.at_depth(cone(), sneddon.depth).unwrap();
        close(
            back.contact_radius,
            a,
            1e-10,
            "the radius found from the depth",
        );
    }

    /// To first order in `chi = a / t` the layer stiffens any smooth punch by
    /// `1 + (2 / pi) beta chi`, `beta = int_0^inf (1 - L(x)) dx` (the kernel at
    /// zero separation times the contact's width; docs/indentation.md). `beta`
    /// by a separate quadrature (the trapezoidal rule, exponentially accurate
    /// for this smooth decaying integrand); the second-order term is `chi`
    /// times smaller.
    #[test]
    fn the_first_order_stiffening_is_the_kernels_integral() {
        for nu in [0.0, 0.17, 0.3, 0.5] {
            let layer = BondedLayer::new(1.0, nu, 1.0).unwrap();
            let h = 1e-3;
            let beta: f64 = (0..=40_000)
                .map(|i| {
                    let x = i as f64 * h;
                    let weight = if i == 0 || i == 40_000 { 0.5 } else { 1.0 };
                    weight * h * layer.compliance_deficit(x)
                })
                .sum();
            for punch in [
                Punch::Sphere { radius: 1.0 },
                Punch::Cone { half_angle: 1.2 },
            ] {
                let chi = 1e-4;
                let contact = layer.at_contact_radius(punch, chi).unwrap();
                let slope = (contact.factor() - 1.0) / chi;
                close(slope, 2.0 / PI * beta, 1e-3, &format!("nu {nu}, {punch:?}"));
            }
        }
    }

    /// Dimitriadis et al. (2002, Eq. 12) for an incompressible bonded layer
    /// under a sphere: `1 + 1.133 chi + 1.283 chi^2 + 0.769 chi^3 + 0.0975 chi^4`,
    /// `chi = sqrt(R delta) / t`. Their first coefficient, from a fit of the
    /// kernel's integral over `nu`, is 0.5 % above `2 beta / pi` (1.127, the test
    /// above), which bounds the agreement at small `chi`.
    #[test]
    fn an_incompressible_layer_is_dimitriadis_expansion_at_small_chi() {
        let t = 0.01;
        let layer = BondedLayer::new(t, 0.5, 1.0).unwrap();
        for depth in [1e-6, 1e-5, 4e-5, 1e-4] {
            let contact = layer.at_depth(SPHERE, depth).unwrap();
            let chi = (0.01 * depth).sqrt() / t;
            let eq12 = 1.0
                + 1.133 * chi
                + 1.283 * chi.powi(2)
                + 0.769 * chi.powi(3)
                + 0.0975 * chi.powi(4);
            let tolerance = 0.006 * 1.133 * chi + 0.2 * chi.powi(2);
            assert!(
                (contact.factor() - eq12).abs() <= tolerance,
                "chi {chi}: {} against {eq12}",
                contact.factor()
            );
        }
    }

    /// A layer much thinner than the contact is Winkler's foundation of the
    /// constrained modulus `M = E (1 - nu) / ((1 + nu)(1 - 2 nu))`: the pressure
    /// is `M w / t` where the punch presses, so `P = pi M R delta^2 / t` for
    /// the paraboloid and `pi M tan^2(alpha) delta^3 / (3 t)` for the cone. The
    /// difference falls as `(t / a)^2` (the bending of the surface beside the
    /// contact).
    #[test]
    fn a_thin_compressible_layer_is_winklers_foundation() {
        let (t, nu, young) = (1.0, 0.17, 1.0);
        let layer = BondedLayer::new(t, nu, young / (1.0 - nu * nu)).unwrap();
        let m = young * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let tan = 1.2f64.tan();
        let cone = Punch::Cone { half_angle: 1.2 };
        let gap = |punch: Punch, a: f64| {
            let c = layer.at_contact_radius(punch, a).unwrap();
            let winkler = match punch {
                Punch::Sphere { radius } => PI * m * radius * c.depth.powi(2) / t,
                _ => PI * m * tan * tan * c.depth.powi(3) / (3.0 * t),
            };
            (c.force / winkler - 1.0).abs()
        };
        for punch in [Punch::Sphere { radius: 1.0 }, cone] {
            let (coarse, fine) = (gap(punch, 4.0), gap(punch, 8.0));
            assert!(fine < 0.01, "{punch:?}: {fine} at a = 8 t");
            let order = (coarse / fine).log2();
            assert!(
                (1.7..2.3).contains(&order),
                "{punch:?}: order {order} ({coarse}, {fine})"
            );
        }
    }

    /// Nyström's solution with the points used (32 on the contact, 10 per
    /// panel of the kernel) is the one with twice as many (64, 14) to 1e-7 on
    /// the widest contact solved, where the pressure varies over a tenth of
    /// the contact; to 1e-12 up to `a = 2 t` even with 16 and 6.
    #[test]
    fn the_quadratures_are_converged() {
        let layer = BondedLayer::new(1.0, 0.17, 1.0).unwrap();
        for punch in [SPHERE, cone()] {
            for (a, n, panel, tolerance) in [
                (0.3, 16, 6, 1e-12),
                (2.0, 16, 6, 1e-12),
                (
                    MAX_RADIUS_OVER_THICKNESS,
                    NYSTROM_POINTS,
                    PANEL_POINTS,
                    1e-7,
                ),
            ] {
                let fine = layer.solve(punch, a, 64, 14);
                let coarse = layer.solve(punch, a, n, panel);
                close(coarse.force, fine.force, tolerance, "force");
                close(coarse.depth, fine.depth, tolerance, "depth");
            }
        }
    }

    /// A cone blunted by a flat of radius `b`: with no flat it is the sharp
    /// cone; as its contact radius closes on the flat's edge it is
    /// Boussinesq's flat punch, `P = 2 E* b delta` (the cone's part of the
    /// contact vanishing); in between, the flat presses deeper than the sharp
    /// tip does at the same depth, so it carries more.
    #[test]
    fn a_flat_cone_runs_from_sneddons_cone_to_boussinesqs_punch() {
        let layer = BondedLayer::new(1e6, 0.17, 1.0).unwrap();
        let half_angle = 70.3f64.to_radians();
        let flat = |b: f64| Punch::FlatCone {
            half_angle,
            flat_radius: b,
        };
        let sharp = layer.at_contact_radius(cone(), 1e-3).unwrap();
        let none = layer.at_contact_radius(flat(0.0), 1e-3).unwrap();
        close(none.force, sharp.force, 1e-12, "no flat");
        let b = 1e-3;
        let edge = layer.at_contact_radius(flat(b), b * (1.0 + 1e-6)).unwrap();
        close(edge.force, 2.0 * b * edge.depth, 1e-3, "Boussinesq's punch");
        let blunt = layer.at_depth(flat(b), sharp.depth).unwrap();
        assert!(blunt.force > sharp.force, "{blunt:?} against {sharp:?}");
    }

    /// On a half-space `P` is a power of the depth, so a curve that is
    /// Sneddon's (Hertz's) at a depth `c` deeper gives the line `h + c`
    /// exactly, and one of twice the modulus the slope `2^(1/n)`.
    #[test]
    fn a_curve_shifted_in_depth_gives_its_shift() {
        let layer = BondedLayer::new(1e6, 0.17, 1.0).unwrap();
        for (punch, power) in [(cone(), 2.0), (SPHERE, 1.5)] {
            let c = 1e-4;
            let curve: Vec<[f64; 2]> = (0..=50)
                .map(|k| {
                    let h = 2e-5 * k as f64;
                    [h, punch.half_space_force(h + c, 1.0)]
                })
                .collect();
            let line = layer.equivalent_depth(punch, &curve).unwrap();
            assert_eq!(line.points.len(), 8);
            close(line.slope, 1.0, 1e-6, "slope");
            close(line.shift, c, 1e-5, "shift");
            let stiffer: Vec<[f64; 2]> = curve.iter().map(|p| [p[0], 2.0 * p[1]]).collect();
            let line = layer.equivalent_depth(punch, &stiffer).unwrap();
            close(line.slope, 2f64.powf(1.0 / power), 1e-6, "stiffer");
        }
        assert_eq!(
            layer.equivalent_depth(SPHERE, &[[0.0, 0.0], [1e-4, 1.0]]),
            Err(LayerError::TooFewPoints(1))
        );
    }

    #[test]
    fn bad_input_is_refused() {
        assert_eq!(
            BondedLayer::new(0.0, 0.17, 1.0),
            Err(LayerError::Thickness(0.0))
        );
        assert_eq!(
            BondedLayer::new(1.0, 0.6, 1.0),
            Err(LayerError::Poisson(0.6))
        );
        assert_eq!(
            BondedLayer::new(1.0, -1.0, 1.0),
            Err(LayerError::Poisson(-1.0))
        );
        assert!(matches!(
            BondedLayer::new(1.0, 0.2, f64::NAN),
            Err(LayerError::Modulus(_))
        ));
        let layer = BondedLayer::new(1.0, 0.17, 1.0).unwrap();
        let flat = Punch::Cone {
            half_angle: PI / 2.0,
        };
        assert_eq!(layer.at_depth(flat, 0.1), Err(LayerError::Punch(flat)));
        assert!(matches!(
            layer.at_depth(SPHERE, -1.0),
            Err(LayerError::NotPositive { what: "depth", .. })
        ));
        assert!(matches!(
            layer.at_contact_radius(SPHERE, 11.0),
            Err(LayerError::TooWide { .. })
        ));
        assert!(matches!(
            layer.at_depth(Punch::Sphere { radius: 1.0 }, 1e3),
            Err(LayerError::TooWide { .. })
        ));
    }
}
