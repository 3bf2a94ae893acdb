//! The element-indenter contact: Hertz's force of a sphere on a rigid surface
//! along the surface's normal, its potential, the reaction on the indenter,
//! the same in any pose, and the search that finds every contact. With
//! friction: Mindlin's tangential spring sticks, then slips at Coulomb's force,
//! dissipating that force over the slip; a reversed slide sticks over twice
//! the spring's reach first; the spring's energy is a potential of the overlap
//! too; a turned normal carries the spring's displacement with it; in a step
//! the elements' motion drives it, and its moment turns them.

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
    for mu in [-0.1, f64::NAN, f64::INFINITY] {
        let c = IndenterContact::new(ind(), 72e9, 0.2, 1.0).unwrap();
        let e = c.with_friction(mu).unwrap_err();
        assert!(e.to_string().contains("`friction`"), "{e}");
    }
}

const MU: f64 = 0.3;

fn rough() -> IndenterContact {
    cone().with_friction(MU).unwrap()
}

/// A contact on the plane `z` (normal `+z`) of overlap `delta` slid along `x`
/// by `steps` steps of `ds` from `xi`: the displacement it ends with, the
/// dissipation, and whether every step from the `stuck_for`-th on slipped.
fn slide(
    c: &IndenterContact,
    delta: f64,
    mut xi: Vector3<f64>,
    ds: f64,
    steps: usize,
) -> (Vector3<f64>, f64, Vec<bool>) {
    let (r, n) = (1e-4, Vector3::z());
    let mut dissipated = 0.0;
    let mut stuck = Vec::new();
    for _ in 0..steps {
        let t = c.tangential(r, delta, &n, &xi, &Vector3::new(ds, 0.0, 0.0));
        dissipated += t.dissipated;
        stuck.push(t.stuck);
        // The force is the spring's, never beyond Coulomb's.
        assert!((t.force + t.stiffness * t.displacement).norm() <= 1e-12 * t.force.norm());
        assert!(t.force.norm() <= MU * c.law(r, delta).0 * (1.0 + 1e-12));
        xi = t.displacement;
    }
    (xi, dissipated, stuck)
}

#[test]
fn a_slide_sticks_then_slips_at_coulombs_force() {
    let c = rough();
    let (r, delta) = (1e-4, 2e-7);
    let f = c.law(r, delta).0;
    let kt = c.tangential(
        r,
        delta,
        &Vector3::z(),
        &Vector3::zeros(),
        &Vector3::zeros(),
    );
    // Mindlin's ratio for an elastic sphere on a rigid body.
    let ratio = 2.0 * (1.0 - POISSON) / (2.0 - POISSON);
    assert!((kt.stiffness - ratio * c.stiffness(r, delta)).abs() <= 1e-12 * kt.stiffness);
    let reach = MU * f / kt.stiffness;
    // Three reaches forward in steps that do not divide one: it sticks until
    // the spring carries mu F, then slips, and dissipates mu F per unit slip
    // (exactly: the steady slide's work).
    let ds = reach / 7.3;
    let steps = 22;
    let (xi, dissipated, stuck) = slide(&c, delta, Vector3::zeros(), ds, steps);
    let sticks = stuck.iter().take_while(|s| **s).count();
    assert_eq!(sticks, 7, "{stuck:?}");
    assert!(stuck[sticks..].iter().all(|s| !s));
    assert!((xi.x - reach).abs() <= 1e-12 * reach && xi.y == 0.0 && xi.z == 0.0);
    let slip = steps as f64 * ds - reach;
    assert!(
        (dissipated - MU * f * slip).abs() <= 1e-9 * MU * f * slip,
        "{dissipated} J against {} J",
        MU * f * slip
    );
    // Reversed, the spring unloads and reloads the other way over twice its
    // reach without slipping, then slips at minus mu F.
    let back = reach / 5.5;
    let (xi, dissipated, stuck) = slide(&c, delta, xi, -back, 16);
    assert_eq!(stuck.iter().take_while(|s| **s).count(), 11, "{stuck:?}");
    assert!((xi.x + reach).abs() <= 1e-12 * reach);
    let slip = 16.0 * back - 2.0 * reach;
    assert!((dissipated - MU * f * slip).abs() <= 1e-9 * MU * f * slip);
}

#[test]
fn the_springs_energy_is_a_potential_of_the_overlap() {
    let c = rough();
    let (r, delta, n) = (1e-4, 2e-7, Vector3::z());
    let xi = Vector3::new(3e-10, -2e-10, 0.0);
    let at = |d: f64| c.tangential(r, d, &n, &xi, &Vector3::zeros());
    let t = at(delta);
    assert!(t.stuck && t.energy > 0.0, "{t:?}");
    assert!((t.energy - 0.5 * t.stiffness * xi.norm_squared()).abs() <= 1e-12 * t.energy);
    // dU/d(delta) at fixed xi is the outward normal force the spring adds.
    let h = 1e-12;
    let du = (at(delta + h).energy - at(delta - h).energy) / (2.0 * h);
    assert!(
        (du - t.normal).abs() <= 1e-6 * t.normal,
        "{du} {}",
        t.normal
    );
    // A turned normal carries the displacement onto its tangent plane, its
    // length kept.
    let tilted = Vector3::new(0.2, 0.1, 1.0).normalize();
    let turned = c.tangential(r, delta, &tilted, &xi, &Vector3::zeros());
    let d = turned.displacement;
    assert!(d.dot(&tilted).abs() <= 1e-12 * d.norm());
    assert!((d.norm() - xi.norm()).abs() <= 1e-12 * xi.norm());
    // A slide along the normal is no tangential slide, and without friction
    // there is no spring.
    let along = c.tangential(r, delta, &n, &Vector3::zeros(), &(n * 1e-9));
    assert_eq!(along.force, Vector3::zeros());
    let smooth = cone().tangential(
        r,
        delta,
        &n,
        &Vector3::zeros(),
        &Vector3::new(1e-9, 0.0, 0.0),
    );
    assert_eq!(smooth, dem_sim::contact::Tangential::default());
}

#[test]
fn a_step_drives_the_spring_by_the_contact_points_motion_and_its_moment_turns_the_element() {
    let c = rough();
    let (r, delta) = (1e-4, 2e-7);
    // An element on the cone's face, as in the first test.
    let alpha = 1.2f64;
    let foot = Vector3::new(3e-3 * alpha.sin(), 0.0, 3e-3 * alpha.cos());
    let n = Vector3::new(alpha.cos(), 0.0, -alpha.sin());
    let x = [foot + n * (r - delta)];
    let pose = Pose::along(Vector3::zeros(), Vector3::z());
    let t = Vector3::y();
    // It rolls without sliding its contact point: v + w x lever = 0 there.
    let lever = -n * (r - delta);
    let w = n.cross(&t) * 1.0;
    let v = -w.cross(&lever);
    let dt = 1e-9;
    // One step of the contact from rest: its force, torque, spring and sums.
    let step = |v: Vector3<f64>, w: Vector3<f64>, tip_move: Vector3<f64>| {
        let (mut force, mut torque) = (vec![Vector3::zeros()], vec![Vector3::zeros()]);
        let mut xi = vec![Vector3::zeros()];
        let sums = c.add_loads_sliding(
            &pose,
            &x,
            &[r],
            &[0],
            &mut force,
            Some(dem_sim::contact::Sliding {
                tangential: &mut xi,
                motion: Some(dem_sim::contact::StepMotion {
                    velocity: &[v],
                    angular_velocity: &[w],
                    dt,
                    tip_move,
                }),
                torque: &mut torque,
            }),
        );
        (force, torque, xi, sums)
    };
    let (_, _, xi, rolled) = step(v, w, Vector3::zeros());
    assert!(
        v.norm() > 0.0 && xi[0].norm() <= 1e-12 * v.norm() * dt,
        "{:?}",
        xi[0]
    );
    assert_eq!(rolled.contacts, 1);
    // The indenter moving by s along t slides the contact point by -s: the
    // spring pulls the element along with the indenter, and turns it about
    // lever x force.
    let s = 1e-10;
    let (force, torque, xi, sums) = step(Vector3::zeros(), Vector3::zeros(), t * s);
    // The overlap as the positions' rounding leaves it (to ~1e-12).
    let k = c
        .tangential(r, delta, &n, &Vector3::zeros(), &Vector3::zeros())
        .stiffness;
    assert!((xi[0] + t * s).norm() <= 1e-12 * s);
    let hertz = c.law(r, delta).0;
    let expected = n * (hertz + 0.25 * k * s * s / delta) + t * (k * s);
    assert!(
        (force[0] - expected).norm() <= 1e-9 * hertz,
        "{:?}",
        force[0]
    );
    assert!((force[0] - expected).dot(&t).abs() <= 1e-9 * k * s);
    assert!((torque[0] - lever.cross(&(t * (k * s)))).norm() <= 1e-9 * k * s * r);
    assert!((sums.force + force[0]).norm() <= 1e-12 * hertz);
    // The step's bound allows for the spring on the translation and the turn.
    assert!((sums.stiffest.0 - 3.5 * k).abs() <= 1e-9 * k);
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
