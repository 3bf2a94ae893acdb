//! The micro-macro relations of Eq. 7, `r_tilde = f(nu_M)` and
//! `E_mu = g(r_tilde) E_M`, fitted to uniaxial tests ([`crate::uniaxial`]) over a
//! sweep of `r_tilde` (model.md section 7; docs/calibration.md).
//!
//! The paper fits polynomials and does not print them. Neither `f` nor `g` is smooth
//! over the range a calibration needs: `E_mu / E_M` diverges as `r_tilde -> 0`, and
//! `nu_M` saturates (about 0.26) there, so `r_tilde` against `nu_M` has an infinite
//! slope at that end. What is smooth is the network's response to its beams, so the
//! polynomials are fitted in `r_tilde`, by least squares (faer's QR):
//!
//! - `E_M / E_mu = h(r_tilde)`, residuals relative to `h`; `g = 1 / h`;
//! - `nu_M = p(r_tilde)`, absolute residuals; `f = p^-1`, by bisection on the swept
//!   range, where `p` is checked to be strictly decreasing.
//!
//! The degree of each is the smallest whose RMS residual is within 10 % of the best
//! of degrees up to [`MAX_DEGREE`]: beyond it, a higher degree fits the seeds'
//! scatter, not the trend. Targets outside the calibrated range are refused, never
//! extrapolated.

#[cfg(feature = "statics")]
use faer::Mat;
#[cfg(feature = "statics")]
use faer::linalg::solvers::SolveLstsq;

use crate::material::ParameterError;

/// A fit refused: what is wrong with the points, in words.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct FitError(pub String);

impl From<String> for FitError {
    fn from(m: String) -> Self {
        FitError(m)
    }
}

impl From<&str> for FitError {
    fn from(m: &str) -> Self {
        FitError(m.into())
    }
}

/// The highest degree tried.
pub const MAX_DEGREE: usize = 6;

/// `sum_k c_k x^k`.
#[derive(Clone, Debug, PartialEq)]
pub struct Polynomial {
    /// `c_0, c_1, ...`.
    pub coefficients: Vec<f64>,
}

impl Polynomial {
    /// The value at `x` (Horner).
    pub fn eval(&self, x: f64) -> f64 {
        self.coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, c| acc * x + c)
    }

    /// The least-squares polynomial of `degree` through `(x, y)` with weights `w`
    /// (each residual is multiplied by its weight).
    #[cfg(feature = "statics")]
    pub fn fit(x: &[f64], y: &[f64], w: &[f64], degree: usize) -> Result<Polynomial, FitError> {
        let m = x.len();
        if y.len() != m || w.len() != m {
            return Err(format!("{m} abscissae, {} values, {} weights", y.len(), w.len()).into());
        }
        if m < degree + 1 {
            return Err(format!(
                "a degree-{degree} fit needs at least {} points, got {m}",
                degree + 1
            )
            .into());
        }
        if x.iter().chain(y).chain(w).any(|v| !v.is_finite()) {
            return Err("the points must be finite".into());
        }
        // Centred and scaled abscissae keep the Vandermonde matrix well conditioned;
        // the coefficients are mapped back to powers of x afterwards.
        let (lo, hi) = x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        let (c, s) = (0.5 * (lo + hi), if hi > lo { 0.5 * (hi - lo) } else { 1.0 });
        let a = Mat::from_fn(m, degree + 1, |i, k| w[i] * ((x[i] - c) / s).powi(k as i32));
        let b = Mat::from_fn(m, 1, |i, _| w[i] * y[i]);
        let t = a.qr().solve_lstsq(&b);
        let scaled: Vec<f64> = (0..=degree).map(|k| t[(k, 0)]).collect();
        if scaled.iter().any(|v| !v.is_finite()) {
            return Err("the fit is singular (repeated abscissae?)".into());
        }
        // p(x) = sum_k t_k ((x - c) / s)^k, expanded binomially.
        let mut coefficients = vec![0.0; degree + 1];
        for (k, &tk) in scaled.iter().enumerate() {
            let scale = tk / s.powi(k as i32);
            let mut binom = 1.0;
            for (j, coefficient) in coefficients.iter_mut().enumerate().take(k + 1) {
                // C(k, j) x^j (-c)^(k - j)
                *coefficient += scale * binom * (-c).powi((k - j) as i32);
                binom = binom * (k - j) as f64 / (j + 1) as f64;
            }
        }
        Ok(Polynomial { coefficients })
    }
}

/// One uniaxial test of the sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationPoint {
    /// Beam radius ratio.
    pub r_tilde: f64,
    /// Packing seed of the sample.
    pub seed: u64,
    /// `E_M / E_mu`.
    pub young_ratio: f64,
    /// `nu_M`.
    pub poisson: f64,
}

/// A fitted relation with what it rests on.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// The polynomial.
    pub polynomial: Polynomial,
    /// Its RMS residual (absolute for `f`, relative for `g`).
    pub rms_residual: f64,
    /// Its largest residual, same measure.
    pub max_residual: f64,
    /// RMS residual of each degree tried, from 1.
    pub rms_by_degree: Vec<f64>,
    /// Where it holds: the range of its argument over the points.
    pub range: (f64, f64),
}

/// The relations of Eq. 7 for one packing.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The tests.
    pub points: Vec<CalibrationPoint>,
    /// `E_M / E_mu` against `r_tilde` (`g = 1 / h`).
    pub young: Fit,
    /// `nu_M` against `r_tilde` (`f` is its inverse).
    pub poisson: Fit,
}

/// Fits each degree 1..=MAX_DEGREE the points allow; keeps the smallest within 10 %
/// of the best RMS residual.
#[cfg(feature = "statics")]
fn choose(x: &[f64], y: &[f64], relative: bool) -> Result<Fit, FitError> {
    let w: Vec<f64> = y
        .iter()
        .map(|v| if relative { 1.0 / v.abs() } else { 1.0 })
        .collect();
    let distinct = {
        let mut v: Vec<f64> = x.to_vec();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.len()
    };
    let top = MAX_DEGREE.min(distinct.saturating_sub(1));
    if top == 0 {
        return Err(format!("{distinct} distinct abscissa: a fit needs at least two").into());
    }
    let mut fits = Vec::new();
    for degree in 1..=top {
        let p = Polynomial::fit(x, y, &w, degree)?;
        let res: Vec<f64> = x
            .iter()
            .zip(y)
            .zip(&w)
            .map(|((&xi, &yi), &wi)| wi * (p.eval(xi) - yi))
            .collect();
        let rms = (res.iter().map(|r| r * r).sum::<f64>() / res.len() as f64).sqrt();
        let max = res.iter().map(|r| r.abs()).fold(0.0, f64::max);
        fits.push((p, rms, max));
    }
    let best = fits.iter().map(|f| f.1).fold(f64::INFINITY, f64::min);
    let rms_by_degree: Vec<f64> = fits.iter().map(|f| f.1).collect();
    let (p, rms, max) = fits
        .into_iter()
        .find(|f| f.1 <= 1.1 * best + 1e-15)
        .expect("the best is within 10 % of itself");
    let range = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    Ok(Fit {
        polynomial: p,
        rms_residual: rms,
        max_residual: max,
        rms_by_degree,
        range,
    })
}

impl Calibration {
    /// Fits `h` and `p` to the points; refuses a `p` that is not strictly decreasing
    /// over the swept range (then `f` would not be a function).
    #[cfg(feature = "statics")]
    pub fn fit(points: Vec<CalibrationPoint>) -> Result<Calibration, FitError> {
        if let Some(p) = points.iter().find(|p| {
            !(p.r_tilde > 0.0
                && p.r_tilde <= 1.0
                && p.young_ratio > 0.0
                && p.young_ratio.is_finite()
                && p.poisson.is_finite())
        }) {
            return Err(format!("a point outside the model's range: {p:?}").into());
        }
        let r: Vec<f64> = points.iter().map(|p| p.r_tilde).collect();
        let nu: Vec<f64> = points.iter().map(|p| p.poisson).collect();
        let h: Vec<f64> = points.iter().map(|p| p.young_ratio).collect();
        let c = Calibration {
            young: choose(&r, &h, true)?,
            poisson: choose(&r, &nu, false)?,
            points,
        };
        let (lo, hi) = c.poisson.range;
        let p = &c.poisson.polynomial;
        let samples = 1000;
        for k in 0..samples {
            let (a, b) = (
                lo + (hi - lo) * k as f64 / samples as f64,
                lo + (hi - lo) * (k + 1) as f64 / samples as f64,
            );
            if p.eval(b) >= p.eval(a) {
                return Err(format!(
                    "the fitted nu_M(r_tilde) is not decreasing near r_tilde = {a:.3}: nu_M cannot be inverted (more seeds, or fewer r_tilde values)"
                ).into());
            }
            if c.young.polynomial.eval(a) <= 0.0 {
                return Err(
                    format!("the fitted E_M / E_mu is not positive at r_tilde = {a:.3}").into(),
                );
            }
        }
        Ok(c)
    }

    /// The range of `nu_M` the calibration covers: `p` at the ends of the sweep.
    pub fn poisson_range(&self) -> (f64, f64) {
        let (lo, hi) = self.poisson.range;
        (
            self.poisson.polynomial.eval(hi),
            self.poisson.polynomial.eval(lo),
        )
    }

    /// `f`: the `r_tilde` of a `nu_M` within [`poisson_range`](Self::poisson_range).
    pub fn r_tilde_of(&self, poisson_macro: f64) -> Option<f64> {
        let (nu_lo, nu_hi) = self.poisson_range();
        if !(poisson_macro >= nu_lo && poisson_macro <= nu_hi) {
            return None;
        }
        let (mut a, mut b) = self.poisson.range;
        let p = &self.poisson.polynomial;
        // p decreases: p(a) >= target >= p(b). Bisection to round-off.
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if m <= a || m >= b {
                break;
            }
            if p.eval(m) > poisson_macro {
                a = m
            } else {
                b = m
            }
        }
        Some(0.5 * (a + b))
    }

    /// The swept range of `r_tilde`.
    pub fn r_tilde_range(&self) -> (f64, f64) {
        self.poisson.range
    }

    /// `nu_M` at `r_tilde` (within the swept range): the fit `p`.
    pub fn poisson_at(&self, r_tilde: f64) -> f64 {
        self.poisson.polynomial.eval(r_tilde)
    }

    /// `g`: `E_mu / E_M` at `r_tilde` (within the swept range).
    pub fn g(&self, r_tilde: f64) -> f64 {
        1.0 / self.young.polynomial.eval(r_tilde)
    }

    /// The bond parameters `(r_tilde, E_mu)` for macroscopic targets `E_M`, `nu_M`:
    /// Eq. 7. A `nu_M` outside the calibrated range is refused (it would be an
    /// extrapolation); so is a non-positive `E_M`.
    pub fn resolve(
        &self,
        young_macro: f64,
        poisson_macro: f64,
    ) -> Result<(f64, f64), ParameterError> {
        if !(young_macro.is_finite() && young_macro > 0.0) {
            return Err(ParameterError::new(
                "young_macro",
                young_macro,
                "a Young's modulus E_M > 0 (Pa)",
            ));
        }
        let Some(r_tilde) = self.r_tilde_of(poisson_macro) else {
            let (lo, hi) = self.poisson_range();
            let (rl, rh) = self.poisson.range;
            return Err(ParameterError::new(
                "poisson_macro",
                poisson_macro,
                format!(
                    "a Poisson's ratio within the calibrated range {lo:.4}..{hi:.4} (r_tilde {rl}..{rh}); the beam network reaches about 0.26 at most, as r_tilde -> 0 (docs/calibration.md)"
                ),
            ));
        };
        Ok((r_tilde, self.g(r_tilde) * young_macro))
    }
}
