//! Small statistics used by the checks: lens volumes, goodness-of-fit p-values.

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Volume of the intersection of a ball of radius `big` with a ball of radius
/// `small` whose centre is `d` away (the classical lens formula).
pub fn ball_intersection_volume(big: f64, small: f64, d: f64) -> f64 {
    use std::f64::consts::PI;
    if d >= big + small {
        0.0
    } else if d + small <= big {
        4.0 / 3.0 * PI * small.powi(3)
    } else if d + big <= small {
        4.0 / 3.0 * PI * big.powi(3)
    } else {
        let (r, s) = (big, small);
        PI * (r + s - d).powi(2)
            * (d * d + 2.0 * d * s - 3.0 * s * s + 2.0 * d * r + 6.0 * s * r - 3.0 * r * r)
            / (12.0 * d)
    }
}

/// Probability that a chi-square variable with `dof` degrees of freedom exceeds `x`.
pub fn chi_square_p_value(x: f64, dof: usize) -> f64 {
    match ChiSquared::new(dof as f64) {
        Ok(d) => d.sf(x),
        Err(_) => f64::NAN,
    }
}

/// Kolmogorov-Smirnov statistic of `sample` against the uniform law on `[a, b]`
/// and its asymptotic p-value (Stephens' finite-n correction).
pub fn ks_uniform(sample: &[f64], a: f64, b: f64) -> (f64, f64) {
    let n = sample.len();
    if n == 0 || !(a.is_finite() && b.is_finite()) || b < a {
        return (f64::NAN, f64::NAN);
    }
    if b == a {
        // A point mass (chi = 0): its CDF is a step at a, so D is 0 when every
        // value is a (to round-off of the radius scaling) and 1 otherwise.
        let tol = 1e-12 * a.abs();
        let d = if sample.iter().all(|x| (x - a).abs() <= tol) {
            0.0
        } else {
            1.0
        };
        return (d, 1.0 - d);
    }
    let mut s: Vec<f64> = sample.to_vec();
    s.sort_unstable_by(f64::total_cmp);
    let mut d = 0.0f64;
    for (k, &x) in s.iter().enumerate() {
        let cdf = ((x - a) / (b - a)).clamp(0.0, 1.0);
        d = d
            .max((k as f64 + 1.0) / n as f64 - cdf)
            .max(cdf - k as f64 / n as f64);
    }
    let sn = (n as f64).sqrt();
    (d, kolmogorov_sf((sn + 0.12 + 0.11 / sn) * d))
}

/// `P(K > lambda)` for the Kolmogorov distribution.
fn kolmogorov_sf(lambda: f64) -> f64 {
    if lambda < 0.2 {
        return 1.0;
    }
    let mut sum = 0.0;
    for k in 1..200 {
        let term = (-2.0 * (k * k) as f64 * lambda * lambda).exp();
        sum += if k % 2 == 1 { term } else { -term };
        if term < 1e-16 {
            break;
        }
    }
    (2.0 * sum).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lens_volume_limits() {
        let v = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((ball_intersection_volume(2.0, 1.0, 0.5) - v(1.0)).abs() < 1e-12);
        assert_eq!(ball_intersection_volume(2.0, 1.0, 3.0), 0.0);
        // Two unit balls at distance 1: 5 pi / 12.
        let lens = ball_intersection_volume(1.0, 1.0, 1.0);
        assert!((lens - 5.0 * std::f64::consts::PI / 12.0).abs() < 1e-12);
        // Continuity at tangency, internal and external.
        assert!((ball_intersection_volume(2.0, 1.0, 1.0 + 1e-12) - v(1.0)).abs() < 1e-9);
        assert!(ball_intersection_volume(2.0, 1.0, 3.0 - 1e-12).abs() < 1e-9);
    }

    #[test]
    fn p_values_of_known_cases() {
        // The median of chi-square(1) is 0.4549.
        assert!((chi_square_p_value(0.454936, 1) - 0.5).abs() < 1e-5);
        // Kolmogorov: P(K > 1.3581) = 0.05.
        assert!((kolmogorov_sf(1.3581) - 0.05).abs() < 1e-4);
        let uniform: Vec<f64> = (0..1000).map(|k| (k as f64 + 0.5) / 1000.0).collect();
        let (d, p) = ks_uniform(&uniform, 0.0, 1.0);
        assert!(d <= 0.0005 + 1e-12 && p > 0.99);
        let (d, p) = ks_uniform(&uniform, 0.0, 2.0);
        assert!((d - 0.5).abs() < 1e-3 && p < 1e-10);
    }
}
