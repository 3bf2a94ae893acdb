//! The analytic indenters: their signed distance against a dense sampling of
//! their surface, the normal against the distance's gradient, the nearest point
//! on the surface, the tip at the origin, the Vickers and Berkovich angles and
//! area functions, the rounded tips' areas against the cone's closed form, and
//! bad shapes refused.

use std::f64::consts::PI;

use dem_geometry::GeometryError;
use dem_geometry::indenter::{Indenter, IndenterShape};
use nalgebra::Vector3;
use proptest::prelude::*;

fn shapes() -> Vec<Indenter> {
    let deg = |a: f64| a.to_radians();
    vec![
        Indenter::new(IndenterShape::Sphere { radius: 2.0 }, 0.0).unwrap(),
        Indenter::new(
            IndenterShape::Cone {
                half_angle: deg(70.3),
            },
            0.0,
        )
        .unwrap(),
        Indenter::new(
            IndenterShape::Cone {
                half_angle: deg(42.0),
            },
            0.3,
        )
        .unwrap(),
        Indenter::new(IndenterShape::vickers(), 0.0).unwrap(),
        Indenter::new(IndenterShape::vickers(), 0.2).unwrap(),
        Indenter::new(IndenterShape::berkovich(), 0.0).unwrap(),
        Indenter::new(IndenterShape::berkovich(), 0.1).unwrap(),
        Indenter::new(
            IndenterShape::Pyramid {
                faces: 5,
                face_angle: deg(50.0),
            },
            0.0,
        )
        .unwrap(),
    ]
}

/// Points of the sharp shape's surface up to `height` (the tip's apex at the
/// origin), at most `spacing` apart along it and across, for a brute-force
/// distance.
fn surface_points(ind: &Indenter, height: f64, spacing: f64) -> Vec<Vector3<f64>> {
    let mut out = Vec::new();
    // The rings' spacing along the surface, where it is steepest (a pyramid's
    // corners), is at most `spacing`.
    let slope = match ind.shape() {
        IndenterShape::Cone { half_angle } => half_angle.tan(),
        IndenterShape::Pyramid { faces, face_angle } => {
            face_angle.tan() / (PI / faces as f64).cos()
        }
        IndenterShape::Sphere { .. } => unreachable!("only sharp shapes"),
    };
    let rings = (height * (1.0 + slope * slope).sqrt() / spacing).ceil() as usize;
    match ind.shape() {
        IndenterShape::Cone { half_angle } => {
            for i in 0..=rings {
                let z = height * i as f64 / rings as f64;
                let r = z * half_angle.tan();
                let around = ((2.0 * PI * r / spacing).ceil() as usize).max(1);
                out.extend((0..around).map(|k| {
                    let phi = 2.0 * PI * k as f64 / around as f64;
                    Vector3::new(r * phi.cos(), r * phi.sin(), z)
                }));
            }
        }
        IndenterShape::Pyramid { faces, face_angle } => {
            let half = PI / faces as f64;
            for i in 0..=rings {
                let z = height * i as f64 / rings as f64;
                let a = z * face_angle.tan();
                // Along each face's edge of the polygon at this height.
                let width = 2.0 * a * half.tan();
                let along = ((width / spacing).ceil() as usize).max(1);
                for f in 0..faces {
                    let phi = 2.0 * half * f as f64;
                    let (normal, side) = (
                        Vector3::new(phi.cos(), phi.sin(), 0.0),
                        Vector3::new(-phi.sin(), phi.cos(), 0.0),
                    );
                    out.extend((0..=along).map(|k| {
                        let t = width * (k as f64 / along as f64 - 0.5);
                        normal * a + side * t + Vector3::z() * z
                    }));
                }
            }
        }
        IndenterShape::Sphere { .. } => unreachable!("only sharp shapes"),
    }
    out
}

#[test]
fn the_sharp_distance_is_the_nearest_surface_points() {
    for ind in shapes()
        .into_iter()
        .filter(|i| i.tip_radius() == 0.0 && !matches!(i.shape(), IndenterShape::Sphere { .. }))
    {
        let spacing = 2e-3;
        let points = surface_points(&ind, 0.6, spacing);
        for k in 0..60 {
            // Points around the tip, inside and out, whose nearest surface point
            // is at most 0.35 above the apex, inside the sampled part.
            let w = dem_wobble(k);
            let p = Vector3::new(0.6 * w.x, 0.6 * w.y, 0.4 * w.z + 0.05);
            let (d, _) = ind.distance(&p);
            let brute = points
                .iter()
                .map(|q| (p - q).norm())
                .fold(f64::INFINITY, f64::min);
            // Every surface point is within a spacing of a sampled one, so the
            // brute force reads high by at most that.
            assert!(
                d.abs() <= brute + 1e-12 && brute - d.abs() <= spacing,
                "{:?}: p {p:?}, distance {d}, sampled {brute}",
                ind.shape()
            );
        }
    }
}

/// A low-discrepancy point of `[-1/2, 1/2)^3`.
fn dem_wobble(k: usize) -> Vector3<f64> {
    let k = k as f64 + 1.0;
    Vector3::new(
        (k * 0.618_033_988_75).fract() - 0.5,
        (k * 0.754_877_666_25).fract() - 0.5,
        (k * 0.569_840_290_99).fract() - 0.5,
    )
}

proptest! {
    /// Outside, the normal is the distance's gradient (the distance to a convex
    /// solid is smooth there), and stepping back along it by the distance lands
    /// on the surface; inside, the same foot lies on the surface too.
    #[test]
    fn the_normal_is_the_gradient_and_leads_to_the_surface(
        x in -1.0f64..1.0, y in -1.0f64..1.0, z in -0.5f64..1.5, which in 0usize..8,
    ) {
        let ind = &shapes()[which];
        let p = Vector3::new(x, y, z);
        let (d, n) = ind.distance(&p);
        prop_assert!((n.norm() - 1.0).abs() < 1e-12);
        let foot = p - n * d;
        prop_assert!(ind.distance(&foot).0.abs() < 1e-9, "foot {:?} of {:?}", foot, p);
        if d > 1e-3 {
            let h = 1e-7;
            let grad = Vector3::from_fn(|k, _| {
                let mut e = Vector3::zeros();
                e[k] = h;
                (ind.distance(&(p + e)).0 - ind.distance(&(p - e)).0) / (2.0 * h)
            });
            prop_assert!((grad - n).norm() < 1e-5, "gradient {:?} normal {:?}", grad, n);
        }
    }
}

#[test]
fn the_tip_is_at_the_origin_and_the_solid_above_it() {
    for ind in shapes() {
        let s = ind.shape();
        assert!(ind.distance(&Vector3::zeros()).0.abs() < 1e-15, "{s:?}");
        let (d, n) = ind.distance(&Vector3::new(0.0, 0.0, -0.25));
        assert!(
            (d - 0.25).abs() < 1e-15 && (n + Vector3::z()).norm() < 1e-12,
            "{s:?}"
        );
        assert!(ind.distance(&Vector3::new(0.0, 0.0, 0.5)).0 < 0.0, "{s:?}");
        assert_eq!(ind.projected_area(0.0), 0.0);
    }
}

#[test]
fn vickers_and_berkovich_have_their_angles_and_area_functions() {
    let vickers = Indenter::new(IndenterShape::vickers(), 0.0).unwrap();
    // The surface in the plane of two opposite face centres: 136 deg between them.
    let edge = |ind: &Indenter, phi: f64, z: f64| {
        let (mut lo, mut hi) = (0.0, 10.0);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            let p = Vector3::new(mid * phi.cos(), mid * phi.sin(), z);
            if ind.distance(&p).0 <= 0.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        lo
    };
    let z = 0.7;
    let opposite = (edge(&vickers, 0.0, z) / z).atan() + (edge(&vickers, PI, z) / z).atan();
    assert!(
        (opposite.to_degrees() - 136.0).abs() < 1e-9,
        "{}",
        opposite.to_degrees()
    );
    // Berkovich: each face at 65.27 deg to the axis.
    let berkovich = Indenter::new(IndenterShape::berkovich(), 0.0).unwrap();
    let face = (edge(&berkovich, 0.0, z) / z).atan().to_degrees();
    assert!((face - 65.27).abs() < 1e-9, "{face}");
    // Both take 24.5 h^2 (Oliver and Pharr 1992: 24.5; 24.504 and 24.494 exactly).
    for (ind, c) in [(&vickers, 24.504), (&berkovich, 24.494)] {
        let a = ind.projected_area(2.0) / 4.0;
        assert!((a - c).abs() < 1e-3 && (a - 24.5).abs() < 0.01, "{a}");
    }
}

#[test]
fn rounded_tips_take_the_areas_of_their_sections() {
    // A pyramid of 512 faces is the cone to within 1 - cos^2(pi/512) (4e-5) of
    // its area; its rounded tip's area is the bisected section's, the cone's the
    // closed form: they agree from inside the tip's sphere to well above it.
    let (alpha, rho) = (60f64.to_radians(), 0.4);
    let cone = Indenter::new(IndenterShape::Cone { half_angle: alpha }, rho).unwrap();
    let many = Indenter::new(
        IndenterShape::Pyramid {
            faces: 512,
            face_angle: alpha,
        },
        rho,
    )
    .unwrap();
    for h in [0.01, 0.05, 0.2, 0.5, 1.0, 3.0] {
        let (a, b) = (cone.projected_area(h), many.projected_area(h));
        assert!((a - b).abs() <= 2e-4 * a, "h {h}: cone {a}, pyramid {b}");
    }
    // Within the tip's sphere, the sphere's cap; far above, the sharp shape's
    // area at the depth the offset gains.
    let cap = |h: f64| PI * h * (2.0 * rho - h);
    assert!((cone.projected_area(0.05) - cap(0.05)).abs() < 1e-12);
    let vickers = Indenter::new(IndenterShape::vickers(), 0.0).unwrap();
    let worn = Indenter::new(IndenterShape::vickers(), 1e-3).unwrap();
    let h = 1.0;
    let (sharp, round) = (vickers.projected_area(h), worn.projected_area(h));
    assert!(
        round > sharp && (round - sharp) / sharp < 0.01,
        "{sharp} {round}"
    );
}

#[test]
fn a_sphere_is_its_ball() {
    let ind = Indenter::new(IndenterShape::Sphere { radius: 2.0 }, 0.0).unwrap();
    let p = Vector3::new(1.0, -0.5, 0.3);
    let c = Vector3::new(0.0, 0.0, 2.0);
    let (d, n) = ind.distance(&p);
    assert!((d - ((p - c).norm() - 2.0)).abs() < 1e-15);
    assert!((n - (p - c).normalize()).norm() < 1e-15);
    assert!((ind.projected_area(0.5) - PI * 0.5 * 3.5).abs() < 1e-12);
    assert!((ind.projected_area(7.0) - PI * 4.0).abs() < 1e-12);
}

#[test]
fn bad_indenters_are_refused_naming_the_key() {
    let deg = |a: f64| a.to_radians();
    let key = |r: Result<Indenter, GeometryError>| match r {
        Err(GeometryError::Invalid { key, .. }) => key,
        other => panic!("not refused: {other:?}"),
    };
    let sphere = |radius| IndenterShape::Sphere { radius };
    let cone = |a| IndenterShape::Cone { half_angle: a };
    let pyramid = |faces, a| IndenterShape::Pyramid {
        faces,
        face_angle: a,
    };
    assert_eq!(key(Indenter::new(sphere(0.0), 0.0)), "radius");
    assert_eq!(key(Indenter::new(sphere(f64::NAN), 0.0)), "radius");
    assert_eq!(key(Indenter::new(sphere(1.0), 0.1)), "tip_radius");
    assert_eq!(key(Indenter::new(cone(deg(90.0)), 0.0)), "half_angle");
    assert_eq!(key(Indenter::new(cone(0.0), 0.0)), "half_angle");
    assert_eq!(key(Indenter::new(cone(deg(60.0)), -1.0)), "tip_radius");
    assert_eq!(
        key(Indenter::new(cone(deg(60.0)), f64::INFINITY)),
        "tip_radius"
    );
    assert_eq!(key(Indenter::new(pyramid(2, deg(60.0)), 0.0)), "faces");
    assert_eq!(key(Indenter::new(pyramid(4, deg(95.0)), 0.0)), "face_angle");
    let e = Indenter::new(cone(deg(120.0)), 0.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`half_angle` = 120") && e.contains("between 0 and 90"),
        "{e}"
    );
}

#[test]
fn the_hull_area_is_the_polygons() {
    use dem_geometry::indenter::hull_area;
    // A unit square with points inside, on an edge and repeated: its corners'.
    let mut p = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    p.extend([[0.5, 0.5], [0.5, 0.0], [1.0, 1.0], [0.2, 0.7]]);
    assert_eq!(hull_area(&p), 1.0);
    // Fewer than three points, or all on a line: no area.
    assert_eq!(hull_area(&p[..2]), 0.0);
    assert_eq!(
        hull_area(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]),
        0.0
    );
    // A regular 1 000-gon of unit circumradius, turned and shifted, its vertices
    // shuffled among interior points: (n/2) sin(2 pi/n).
    let n = 1000;
    let mut q: Vec<[f64; 2]> = Vec::new();
    for k in 0..n {
        let t = 2.0 * PI * (k * 7 % n) as f64 / n as f64 + 0.3;
        q.push([3.0 + t.cos(), -2.0 + t.sin()]);
        q.push([3.0 + 0.5 * t.cos(), -2.0 + 0.9 * t.sin()]);
    }
    let exact = n as f64 / 2.0 * (2.0 * PI / n as f64).sin();
    assert!(
        (hull_area(&q) - exact).abs() < 1e-12 * exact,
        "{}",
        hull_area(&q)
    );
}
