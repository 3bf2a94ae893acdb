//! The analysis of a load-depth curve by the method of Oliver and Pharr (1992,
//! J. Mater. Res. 7, 1564): hardness and reduced modulus from the unloading
//! branch and the indenter's area function (docs/indentation.md).
//!
//! The unloading branch's upper part is fitted with `P = alpha (h - h_f)^m`;
//! its slope at the start of unloading is the contact stiffness
//! `S = m alpha (h_max - h_f)^(m - 1)`; the contact depth is
//! `h_c = h_max - epsilon P_max / S` (the surface's elastic sink-in beside the
//! contact); the projected contact area `A = A(h_c)` from the indenter's area
//! function; then `H = P_max / A` and `E_r = sqrt(pi) S / (2 beta sqrt(A))`.

pub mod layer;

use std::f64::consts::PI;

use dem_geometry::indenter::{Indenter, IndenterShape};

/// What the analysis found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OliverPharr {
    /// The depth and load where unloading starts (m, N).
    pub max_depth: f64,
    /// See `max_depth`.
    pub max_load: f64,
    /// The fit `P = alpha (h - h_f)^m` of the unloading branch's upper part:
    /// `alpha` (N m^-m), `m`, and the final depth `h_f` (m).
    pub alpha: f64,
    /// See `alpha`.
    pub exponent: f64,
    /// See `alpha`.
    pub final_depth: f64,
    /// The points fitted, and the root mean square of the fit's residuals in
    /// `ln P`.
    pub fitted: usize,
    /// See `fitted`.
    pub residual: f64,
    /// The contact stiffness `dP/dh` at the start of unloading (N/m).
    pub stiffness: f64,
    /// The contact depth (m) and projected contact area (m^2).
    pub contact_depth: f64,
    /// See `contact_depth`.
    pub contact_area: f64,
    /// The hardness `P_max / A` (Pa).
    pub hardness: f64,
    /// The reduced modulus (Pa).
    pub reduced_modulus: f64,
}

/// The geometric constants of the method for an indenter: the sink-in factor
/// `epsilon` and the shape factor `beta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Constants {
    /// `h_c = h_max - epsilon P_max / S`: `2 (pi - 2) / pi` (0.727) for a cone,
    /// 0.75 for a paraboloid (a sphere at small depth), and the pyramids
    /// (Oliver and Pharr's value for the Berkovich indenter).
    pub epsilon: f64,
    /// `E_r = sqrt(pi) S / (2 beta sqrt(A))`: 1 for a body of revolution, 1.012
    /// for a square pyramid and 1.034 for a triangular one (King 1987), 1 for
    /// other pyramids.
    pub beta: f64,
}

impl Constants {
    /// The constants for `indenter`.
    pub fn of(indenter: &Indenter) -> Constants {
        match indenter.shape() {
            IndenterShape::Sphere { .. } => Constants {
                epsilon: 0.75,
                beta: 1.0,
            },
            IndenterShape::Cone { .. } => Constants {
                epsilon: 2.0 * (PI - 2.0) / PI,
                beta: 1.0,
            },
            IndenterShape::Pyramid { faces, .. } => Constants {
                epsilon: 0.75,
                beta: match faces {
                    3 => 1.034,
                    4 => 1.012,
                    _ => 1.0,
                },
            },
        }
    }
}

/// Why a curve cannot be analysed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IndentationError {
    /// A depth or load that is not finite.
    #[error("point {index} of the load-depth curve is not finite: ({depth}, {load})")]
    NotFinite {
        /// Its place in the curve.
        index: usize,
        /// Its depth (m).
        depth: f64,
        /// Its load (N).
        load: f64,
    },
    /// The unloading branch has too few points in the fitted part.
    #[error(
        "the unloading branch has {got} point(s) with a load of at least {fraction} of the maximum load: at least 3 are needed (unload further, or output the series more often)"
    )]
    TooFewPoints {
        /// How many.
        got: usize,
        /// The fraction of the maximum load the fit starts from.
        fraction: f64,
    },
    /// The maximum load is not positive: no contact.
    #[error("the maximum load is {0} N: the indenter never pressed on the specimen")]
    NoLoad(f64),
    /// The fit's contact depth is not positive.
    #[error(
        "the contact depth is {0} m: the unloading branch is too stiff for its depth (not an elastic-plastic unloading)"
    )]
    NoContact(f64),
    /// The fraction of the maximum load is not in `(0, 1)`.
    #[error("the fit's fraction of the maximum load is {0}: expected a number in (0, 1)")]
    Fraction(f64),
}

/// Oliver and Pharr's analysis of `curve`, the load-depth record of an
/// indentation `[depth (m), load (N)]` in time order (loading, any hold,
/// unloading), with `indenter`'s area function and constants. Unloading starts
/// at the last point of the largest depth; the fit takes the unloading points
/// whose load is at least `fraction` of the load there (Oliver and Pharr fit the
/// upper part of the branch; 0.5 is a common choice).
pub fn oliver_pharr(
    indenter: &Indenter,
    curve: &[[f64; 2]],
    fraction: f64,
) -> Result<OliverPharr, IndentationError> {
    if !(fraction > 0.0 && fraction < 1.0) {
        return Err(IndentationError::Fraction(fraction));
    }
    if let Some((index, &[depth, load])) =
        (curve.iter().enumerate()).find(|(_, p)| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(IndentationError::NotFinite { index, depth, load });
    }
    // `max_by` keeps the last of equal depths.
    let start = (0..curve.len())
        .max_by(|&a, &b| curve[a][0].total_cmp(&curve[b][0]))
        .ok_or(IndentationError::TooFewPoints { got: 0, fraction })?;
    let [h_max, p_max] = curve[start];
    if p_max <= 0.0 {
        return Err(IndentationError::NoLoad(p_max));
    }
    // The unloading branch's upper part, down to where the load first falls
    // below the fraction.
    let fit: Vec<[f64; 2]> = curve[start..]
        .iter()
        .take_while(|p| p[1] >= fraction * p_max)
        .copied()
        .collect();
    if fit.len() < 3 {
        return Err(IndentationError::TooFewPoints {
            got: fit.len(),
            fraction,
        });
    }
    let (alpha, m, h_f, residual) = fit_power_law(&fit);
    let stiffness = m * alpha * (h_max - h_f).powf(m - 1.0);
    let c = Constants::of(indenter);
    let contact_depth = h_max - c.epsilon * p_max / stiffness;
    if contact_depth.is_nan() || contact_depth <= 0.0 {
        return Err(IndentationError::NoContact(contact_depth));
    }
    let contact_area = indenter.projected_area(contact_depth);
    Ok(OliverPharr {
        max_depth: h_max,
        max_load: p_max,
        alpha,
        exponent: m,
        final_depth: h_f,
        fitted: fit.len(),
        residual,
        stiffness,
        contact_depth,
        contact_area,
        hardness: p_max / contact_area,
        reduced_modulus: PI.sqrt() * stiffness / (2.0 * c.beta * contact_area.sqrt()),
    })
}

/// `P = alpha (h - h_f)^m` through `points` in least squares of `ln P`: for a
/// given `h_f` the fit is linear in `(ln alpha, m)`; `h_f` (below the smallest
/// depth fitted) minimises the residual, scanned on a logarithmic scale of its
/// distance below that depth and refined by golden section. Returns `(alpha,
/// m, h_f, rms residual)`. Written here: three parameters, one of them
/// nonlinear, need no general solver.
fn fit_power_law(points: &[[f64; 2]]) -> (f64, f64, f64, f64) {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[0]), b.max(p[0]))
        });
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    // `h_f = lo - span e^u`.
    let at = |u: f64| {
        let h_f = lo - span * u.exp();
        let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
        let n = points.len() as f64;
        for p in points {
            let (x, y) = ((p[0] - h_f).ln(), p[1].max(f64::MIN_POSITIVE).ln());
            (sx, sy, sxx, sxy) = (sx + x, sy + y, sxx + x * x, sxy + x * y);
        }
        let m = (n * sxy - sx * sy) / (n * sxx - sx * sx);
        let ln_alpha = (sy - m * sx) / n;
        let ss: f64 = points
            .iter()
            .map(|p| {
                let r = p[1].max(f64::MIN_POSITIVE).ln() - ln_alpha - m * (p[0] - h_f).ln();
                r * r
            })
            .sum();
        ((ss / n).sqrt(), ln_alpha.exp(), m, h_f)
    };
    let (u0, u1, steps) = (-14.0, 6.0, 400);
    let du = (u1 - u0) / steps as f64;
    let best = (0..=steps)
        .map(|k| u0 + du * k as f64)
        .min_by(|&a, &b| at(a).0.total_cmp(&at(b).0))
        .expect("steps");
    let (mut a, mut b) = (best - du, best + du);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..100 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if at(c).0 < at(d).0 {
            b = d;
        } else {
            a = c;
        }
    }
    let (residual, alpha, m, h_f) = at(0.5 * (a + b));
    (alpha, m, h_f, residual)
}
