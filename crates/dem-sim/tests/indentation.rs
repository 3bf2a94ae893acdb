//! Oliver and Pharr's analysis on curves with known answers: Sneddon's elastic
//! cone and Hertz's sphere give back their reduced modulus and their contact
//! depth; an elastic-plastic unloading gives back its fit; bad curves are
//! refused, saying why.

use std::f64::consts::PI;

use dem_geometry::indenter::{Indenter, IndenterShape};
use dem_sim::indentation::{Constants, IndentationError, oliver_pharr};

/// `load(h)` from 0 to `h_max` and `unload(h)` from `h_max` back to `h_end`, 60
/// points each.
fn curve(
    h_max: f64,
    h_end: f64,
    load: impl Fn(f64) -> f64,
    unload: impl Fn(f64) -> f64,
) -> Vec<[f64; 2]> {
    let n = 60;
    let up = (0..=n)
        .map(|k| h_max * k as f64 / n as f64)
        .map(|h| [h, load(h)]);
    let down = (1..=n)
        .map(|k| h_max - (h_max - h_end) * k as f64 / n as f64)
        .map(|h| [h, unload(h)]);
    up.chain(down).collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn sneddons_cone_gives_back_its_modulus_and_contact_depth() {
    // An elastic cone (Sneddon 1965): P = (2/pi) E_r tan(alpha) h^2, loading and
    // unloading alike; its contact depth is (2/pi) h_max.
    let (e_r, alpha) = (70e9, 70.3f64.to_radians());
    let cone = Indenter::new(IndenterShape::Cone { half_angle: alpha }, 0.0).unwrap();
    let p = |h: f64| 2.0 / PI * e_r * alpha.tan() * h * h;
    let h_max = 1e-6;
    let op = oliver_pharr(&cone, &curve(h_max, 0.2e-6, p, p), 0.5).unwrap();
    assert!(rel(op.exponent, 2.0) < 1e-6, "{op:?}");
    assert!(op.final_depth.abs() < 1e-12, "{op:?}");
    assert!(rel(op.contact_depth, 2.0 / PI * h_max) < 1e-6, "{op:?}");
    assert!(rel(op.reduced_modulus, e_r) < 1e-6, "{op:?}");
    // The mean pressure under an elastic cone: E_r / (2 tan(alpha)).
    assert!(rel(op.hardness, e_r / (2.0 * alpha.tan())) < 1e-6, "{op:?}");
    // The points fitted: the unloading ones above half the load, h >= h_max / sqrt(2).
    let above = curve(h_max, 0.2e-6, p, p)[60..]
        .iter()
        .filter(|q| q[0] >= h_max / 2f64.sqrt())
        .count();
    assert_eq!((op.max_depth, op.fitted), (h_max, above));
}

#[test]
fn hertzs_sphere_gives_back_its_modulus_and_mean_pressure() {
    // P = (4/3) E_r sqrt(R) h^(3/2), contact depth h/2, contact radius sqrt(R h),
    // at h = R / 1000, where the sphere is its paraboloid to 1e-4.
    let (e_r, r) = (70e9, 10e-6);
    let sphere = Indenter::new(IndenterShape::Sphere { radius: r }, 0.0).unwrap();
    let p = |h: f64| 4.0 / 3.0 * e_r * r.sqrt() * h.powf(1.5);
    let h_max = r / 1000.0;
    let op = oliver_pharr(&sphere, &curve(h_max, 0.0, p, p), 0.5).unwrap();
    assert!(rel(op.exponent, 1.5) < 1e-6, "{op:?}");
    assert!(rel(op.contact_depth, h_max / 2.0) < 1e-6, "{op:?}");
    assert!(rel(op.reduced_modulus, e_r) < 1e-3, "{op:?}");
    let mean_pressure = p(h_max) / (PI * r * h_max);
    assert!(rel(op.hardness, mean_pressure) < 1e-3, "{op:?}");
}

#[test]
fn an_elastic_plastic_unloading_gives_back_its_fit_and_the_pyramids_constants() {
    // Loading as h^2, unloading as alpha (h - h_f)^1.38 to a residual depth.
    let berkovich = Indenter::new(IndenterShape::berkovich(), 0.0).unwrap();
    let (h_max, h_f, m): (f64, f64, f64) = (2e-6, 1.1e-6, 1.38);
    let p_max = 0.05;
    let alpha = p_max / (h_max - h_f).powf(m);
    let load = |h: f64| p_max * (h / h_max).powi(2);
    let unload = |h: f64| alpha * (h - h_f).max(0.0).powf(m);
    let op = oliver_pharr(&berkovich, &curve(h_max, h_f, load, unload), 0.3).unwrap();
    assert!(
        rel(op.exponent, m) < 1e-6 && rel(op.final_depth, h_f) < 1e-6,
        "{op:?}"
    );
    assert!(rel(op.alpha, alpha) < 1e-4 && op.residual < 1e-9, "{op:?}");
    let s = m * p_max / (h_max - h_f);
    assert!(rel(op.stiffness, s) < 1e-6, "{op:?}");
    let h_c = h_max - 0.75 * p_max / s;
    assert!(rel(op.contact_area, 24.494 * h_c * h_c) < 1e-4, "{op:?}");
    let c = Constants::of(&berkovich);
    assert_eq!((c.epsilon, c.beta), (0.75, 1.034));
    let e_r = PI.sqrt() * s / (2.0 * 1.034 * op.contact_area.sqrt());
    assert!(rel(op.reduced_modulus, e_r) < 1e-6, "{op:?}");
    // A hold at the largest depth (the load relaxing): unloading starts at its
    // end.
    let mut held = curve(h_max, h_f, load, unload);
    held.insert(61, [h_max, 0.9 * p_max]);
    held.insert(61, [h_max, 0.95 * p_max]);
    let after = oliver_pharr(&berkovich, &held, 0.3).unwrap();
    assert_eq!((after.max_depth, after.max_load), (h_max, 0.9 * p_max));
}

#[test]
fn curves_that_cannot_be_analysed_are_refused() {
    let cone = Indenter::new(IndenterShape::Cone { half_angle: 1.2 }, 0.0).unwrap();
    let p = |h: f64| 1e10 * h * h;
    let good = curve(1e-6, 0.5e-6, p, p);
    for f in [0.0, 1.0, f64::NAN] {
        assert!(matches!(
            oliver_pharr(&cone, &good, f),
            Err(IndentationError::Fraction(_))
        ));
    }
    let mut bad = good.clone();
    bad[70][1] = f64::NAN;
    let e = oliver_pharr(&cone, &bad, 0.5).unwrap_err();
    assert!(
        matches!(e, IndentationError::NotFinite { index: 70, .. }),
        "{e}"
    );
    // Unloading cut short: its first point and the next only.
    let short: Vec<[f64; 2]> = good[..62].to_vec();
    let e = oliver_pharr(&cone, &short, 0.5).unwrap_err();
    assert_eq!(
        e,
        IndentationError::TooFewPoints {
            got: 2,
            fraction: 0.5
        }
    );
    assert!(e.to_string().contains("at least 3 are needed"), "{e}");
    let flat = vec![[0.0, 0.0], [1e-7, 0.0], [0.5e-7, 0.0]];
    assert!(matches!(
        oliver_pharr(&cone, &flat, 0.5),
        Err(IndentationError::NoLoad(_))
    ));
    assert!(oliver_pharr(&cone, &[], 0.5).is_err());
}
