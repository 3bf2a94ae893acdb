//! The element-indenter contact: Hertz's force of a sphere on a rigid surface
//! along the surface's normal, its potential, the reaction on the indenter,
//! the same in any pose, and the search that finds every contact.

use std::f64::consts::PI;

use dem_geometry::indenter::{Indenter, IndenterShape};
use dem_sim::contact::{IndenterContact, Pose};
use nalgebra::{UnitQuaternion, Vector3};

const YOUNG: f64 = 72e9;
const POISSON: f64 = 0.17;

fn cone() -> IndenterContact {
    let ind = Indenter::new(IndenterShape::Cone { half_angle: 1.2 }, 0.0).unwrap();
    IndenterContact::new(ind, YOUNG, POISSON, 1.0).unwrap()
}

#[test]
fn a_sphere_on_a_face_takes_hertzs_force_along_its_normal() {
    let c = cone();
    let (r, delta) = (1e-4, 2e-7);
    // A point on the cone's face well away from the tip, and its outward normal.
    let alpha = 1.2f64;
    let foot = Vector3::new(3e-3 * alpha.sin(), 0.0, 3e-3 * alpha.cos());
    let n = Vector3::new(alpha.cos(), 0.0, -alpha.sin());
    let x = foot + n * (r - delta);
    let pose = Pose::along(Vector3::zeros(), Vector3::z());
    let mut force = vec![Vector3::zeros()];
    let sums = c.add_loads(&pose, &[x], &[r], &[0], &mut force);
    let e_star = YOUNG / (1.0 - POISSON * POISSON);
    let hertz = 4.0 / 3.0 * e_star * r.sqrt() * delta.powf(1.5);
    assert!(
        (force[0] - n * hertz).norm() < 1e-9 * hertz,
        "{:?}",
        force[0]
    );
    assert_eq!(sums.contacts, 1);
    // Newton's third law: the indenter takes the opposite.
    assert!((sums.force + force[0]).norm() < 1e-12 * hertz);
    // The energy is the force's potential: dU/d(delta) = F.
    let h = 1e-12;
    let du = (c.law(r, delta + h).1 - c.law(r, delta - h).1) / (2.0 * h);
    assert!((du - hertz).abs() < 1e-6 * hertz, "{du} {hertz}");
    assert!((sums.energy - 8.0 / 15.0 * e_star * r.sqrt() * delta.powf(2.5)).abs() < 1e-12);
    // No overlap, no force.
    let apart = foot + n * (r + 1e-9);
    let mut force = vec![Vector3::zeros()];
    let sums = c.add_loads(&pose, &[apart], &[r], &[0], &mut force);
    assert_eq!((force[0], sums.contacts), (Vector3::zeros(), 0));
}

#[test]
fn a_spherical_indenter_combines_the_two_radii() {
    let (r, big, delta): (f64, f64, f64) = (1e-4, 3e-4, 1e-7);
    let ind = Indenter::new(IndenterShape::Sphere { radius: big }, 0.0).unwrap();
    let c = IndenterContact::new(ind, YOUNG, POISSON, 2.0).unwrap();
    let e_star = 2.0 * YOUNG / (1.0 - POISSON * POISSON);
    let reff: f64 = r * big / (r + big);
    let expected = 4.0 / 3.0 * e_star * reff.sqrt() * delta.powf(1.5);
    assert!((c.law(r, delta).0 - expected).abs() < 1e-12 * expected);
}

#[test]
fn the_contact_is_the_same_in_any_pose() {
    let c = cone();
    let r = 1e-4;
    // Spheres about the cone's surface, some touching it, at every azimuth.
    let alpha = 1.2f64;
    let x: Vec<Vector3<f64>> = (0..40)
        .map(|k| {
            let (phi, up) = (k as f64 * 2.4, 1e-4 + 2e-5 * k as f64);
            let radial = Vector3::new(phi.cos(), phi.sin(), 0.0);
            let foot = radial * (up * alpha.sin()) + Vector3::z() * (up * alpha.cos());
            let n = radial * alpha.cos() - Vector3::z() * alpha.sin();
            foot + n * (r * (0.5 + 0.03 * (k % 40) as f64))
        })
        .collect();
    let radii = vec![r; x.len()];
    let all: Vec<u32> = (0..x.len() as u32).collect();
    let base = Pose::along(Vector3::zeros(), Vector3::z());
    let mut f0 = vec![Vector3::zeros(); x.len()];
    let s0 = c.add_loads(&base, &x, &radii, &all, &mut f0);
    assert!(s0.contacts > 5, "{s0:?}");
    // The elements and the indenter turned and moved together.
    let turn = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
    let shift = Vector3::new(0.1, -0.2, 0.05);
    let moved: Vec<_> = x.iter().map(|p| turn * p + shift).collect();
    let pose = Pose {
        tip: shift,
        rotation: turn,
    };
    let mut f1 = vec![Vector3::zeros(); x.len()];
    let s1 = c.add_loads(&pose, &moved, &radii, &all, &mut f1);
    assert_eq!(s1.contacts, s0.contacts);
    for (a, b) in f0.iter().zip(&f1) {
        assert!(
            (turn * a - b).norm() <= 1e-9 * (1.0 + a.norm()),
            "{a:?} {b:?}"
        );
    }
    assert!((s1.energy - s0.energy).abs() <= 1e-9 * s0.energy);
    // An axis pointing down is half a turn.
    let down = Pose::along(Vector3::zeros(), -Vector3::z());
    assert!((down.rotation * Vector3::z() + Vector3::z()).norm() < 1e-15);
}

#[test]
fn the_search_finds_every_contact() {
    let c = cone();
    let x: Vec<Vector3<f64>> = (0..2000)
        .map(|k| {
            let t = k as f64;
            Vector3::new(
                ((t * 0.618_034).fract() - 0.5) * 2e-3,
                ((t * 0.754_878).fract() - 0.5) * 2e-3,
                ((t * 0.569_840).fract() - 0.5) * 1e-3,
            )
        })
        .collect();
    let radii: Vec<f64> = (0..x.len()).map(|k| 4e-5 + 1e-5 * (k % 3) as f64).collect();
    let pose = Pose::along(Vector3::new(0.0, 0.0, 2e-4), Vector3::z());
    let near = c.near(&pose, &x, &radii, 5e-5);
    let all: Vec<u32> = (0..x.len() as u32).collect();
    let (mut f_near, mut f_all) = (
        vec![Vector3::zeros(); x.len()],
        vec![Vector3::zeros(); x.len()],
    );
    let a = c.add_loads(&pose, &x, &radii, &near, &mut f_near);
    let b = c.add_loads(&pose, &x, &radii, &all, &mut f_all);
    assert!(
        a.contacts > 5 && near.len() > a.contacts && near.len() < x.len() / 4,
        "{a:?} {}",
        near.len()
    );
    assert_eq!((a.contacts, f_near), (b.contacts, f_all));
}

#[test]
fn a_bad_contact_is_refused_naming_the_key() {
    let ind = || Indenter::new(IndenterShape::vickers(), 0.0).unwrap();
    for (young, poisson, factor, key) in [
        (0.0, 0.2, 1.0, "young"),
        (72e9, 0.5, 1.0, "poisson"),
        (72e9, 0.2, 0.0, "contact_stiffness_factor"),
        (72e9, 0.2, f64::NAN, "contact_stiffness_factor"),
    ] {
        let e = IndenterContact::new(ind(), young, poisson, factor).unwrap_err();
        assert!(e.to_string().contains(&format!("`{key}`")), "{e}");
    }
}

/// A square grid of elements (spacing `s`) with their tops on a plane, under a
/// sphere pressed `delta` below them: the elements whose centres lie within
/// `rho_c = sqrt(2 (R + r) delta - delta^2)` of the axis touch it, their contact
/// points within `rho_c R / (R + r - delta)`, so the hull of those points lies
/// between that disc and the disc one grid diagonal smaller.
#[test]
fn the_contact_area_is_the_hull_of_the_contact_points() {
    let (r, s, big, delta) = (0.5e-3, 1e-3, 20e-3, 0.2e-3);
    let indenter = Indenter::new(IndenterShape::Sphere { radius: big }, 0.0).unwrap();
    let contact = IndenterContact::new(indenter, 72e9, 0.17, 1.0).unwrap();
    let mut position = Vec::new();
    for i in -30..=30 {
        for j in -30..=30 {
            // Off the axis by a fraction of the spacing: no symmetric ties.
            position.push(Vector3::new(
                i as f64 * s + 0.13 * s,
                j as f64 * s + 0.29 * s,
                -r,
            ));
        }
    }
    let radius = vec![r; position.len()];
    let pose = Pose::along(Vector3::new(0.0, 0.0, -delta), Vector3::z());
    let near = contact.near(&pose, &position, &radius, r);
    let area = contact.contact_area(&pose, &position, &radius, &near);
    let rho_c = (2.0 * (big + r) * delta - delta * delta).sqrt();
    let outer = rho_c * big / (big + r - delta);
    let inner = outer - s * 2f64.sqrt();
    assert!(
        area <= PI * outer * outer && area >= PI * inner * inner,
        "hull {area} m^2 outside [{}, {}]",
        PI * inner * inner,
        PI * outer * outer
    );
    // Without a contact, or with one, there is no area.
    let above = Pose::along(Vector3::new(0.0, 0.0, 1e-3), Vector3::z());
    assert_eq!(contact.contact_area(&above, &position, &radius, &near), 0.0);
}
