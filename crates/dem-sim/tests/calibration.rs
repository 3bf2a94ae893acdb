//! The fits of Eq. 7: exact on polynomial data, the degree the data asks for, and
//! targets resolved inside the calibrated range only.

use dem_sim::calibration::{Calibration, CalibrationPoint, Polynomial};

#[test]
fn a_polynomial_is_recovered_from_its_values() {
    let p = Polynomial {
        coefficients: vec![0.3, -1.2, 2.5, 0.7],
    };
    let x: Vec<f64> = (0..12).map(|k| 0.2 + 0.07 * k as f64).collect();
    let y: Vec<f64> = x.iter().map(|&v| p.eval(v)).collect();
    let fit = Polynomial::fit(&x, &y, &vec![1.0; x.len()], 3).unwrap();
    for (a, b) in fit.coefficients.iter().zip(&p.coefficients) {
        assert!((a - b).abs() < 1e-10, "{:?}", fit.coefficients);
    }
    assert!(
        Polynomial::fit(&x[..3], &y[..3], &[1.0; 3], 3).is_err(),
        "too few points"
    );
}

/// Points of a network whose `E_M / E_mu` is `0.1 r + 2 r^2` and whose `nu_M` falls
/// linearly with `r_tilde`, two seeds with a small alternating scatter.
fn points() -> Vec<CalibrationPoint> {
    let mut v = Vec::new();
    for k in 0..9 {
        let r = 0.2 + 0.1 * k as f64;
        for seed in [1u64, 2] {
            let jitter = if seed == 1 { 1e-4 } else { -1e-4 };
            v.push(CalibrationPoint {
                r_tilde: r,
                seed,
                young_ratio: 0.1 * r + 2.0 * r * r,
                poisson: 0.28 - 0.2 * r + jitter,
            });
        }
    }
    v
}

#[test]
fn the_degrees_follow_the_data_and_targets_resolve_inside_the_range() {
    let c = Calibration::fit(points()).unwrap();
    // nu_M is linear in r_tilde and E_M / E_mu quadratic: the degrees found are 1
    // and 2 (higher ones fit the scatter only).
    assert_eq!(
        c.poisson.polynomial.coefficients.len(),
        2,
        "{:?}",
        c.poisson.rms_by_degree
    );
    assert_eq!(
        c.young.polynomial.coefficients.len(),
        3,
        "{:?}",
        c.young.rms_by_degree
    );
    assert!(c.poisson.rms_residual < 2e-4 && c.young.rms_residual < 1e-12);
    let (lo, hi) = c.poisson_range();
    assert!(
        (lo - 0.08).abs() < 1e-4 && (hi - 0.24).abs() < 1e-4,
        "{lo} {hi}"
    );
    // Round trip: the resolved parameters give back the targets.
    let r = 0.55;
    let (e_ratio, nu) = (0.1 * r + 2.0 * r * r, 0.28 - 0.2 * r);
    let (r_tilde, young) = c.resolve(72e9, nu).unwrap();
    assert!((r_tilde - r).abs() < 1e-9, "r_tilde {r_tilde}");
    assert!((e_ratio * young / 72e9 - 1.0).abs() < 1e-9);
    // Outside the calibrated range: refused, with the range in the message.
    let e = c.resolve(72e9, 0.265).unwrap_err().to_string();
    assert!(
        e.contains("poisson_macro") && e.contains("calibrated range"),
        "{e}"
    );
    assert!(c.resolve(-1.0, nu).is_err());
    assert!(c.resolve(72e9, f64::NAN).is_err());
}

#[test]
fn a_poisson_ratio_that_does_not_fall_is_refused() {
    // nu_M rising with r_tilde cannot be inverted into r_tilde = f(nu_M).
    let mut p = points();
    for q in &mut p {
        q.poisson = 0.1 + 0.1 * q.r_tilde;
    }
    assert!(
        Calibration::fit(p)
            .unwrap_err()
            .0
            .contains("not decreasing")
    );
}
