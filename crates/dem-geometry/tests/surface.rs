//! The specimen's outer surface: which elements it touches, its closure and
//! shares, its volumes, and pressure forces that are the exact gradient of its
//! membrane's volume.

use dem_geometry::{Domain, PackingParams, Surface, pack, surface::exposures};
use nalgebra::{Rotation3, Vector3};

fn packed(domain: Domain, n: usize) -> dem_geometry::Packing {
    let mut p = PackingParams::new(domain, n);
    p.force_tolerance = 1e-3;
    pack(&p).unwrap()
}

/// The elements the surface runs through are the layer resting on the packing's
/// wall: every element whose sphere is within a tenth of a mean radius of the wall
/// is one, and none is farther than half a mean radius from it (the next layer
/// starts near 0.7). On every shape the packer makes, no element carries more
/// than five times its own section (a hull of centres gave up to 24 on a sphere
/// and 380 on a box's face), and the shares of the membrane sum to its area.
#[test]
fn the_surface_is_the_wall_layer_on_every_packed_shape() {
    for domain in [
        Domain::Sphere { diameter: 0.02 },
        Domain::Box {
            lengths: [0.016, 0.016, 0.016],
        },
        Domain::Cylinder {
            diameter: 0.016,
            height: 0.02,
        },
        // A slab of aspect 1:2.5:5: faces seen at a grazing angle from its centre.
        Domain::Box {
            lengths: [0.008, 0.02, 0.04],
        },
    ] {
        let p = packed(domain, 3000);
        let s = Surface::of_specimen(&p.positions, &p.radii).unwrap();
        s.check_closed().unwrap();
        let gap = |i: usize| domain.depth(&p.positions[i]) - p.radii[i];
        let mut on = vec![false; p.positions.len()];
        s.vertices.iter().for_each(|&i| on[i as usize] = true);
        for (i, &on_surface) in on.iter().enumerate() {
            if gap(i) < 0.1 * p.r_mean {
                assert!(
                    on_surface,
                    "{domain:?}: element {i} at {:e} of the wall is not on the surface",
                    gap(i)
                );
            }
            if on_surface {
                assert!(
                    gap(i) < 0.5 * p.r_mean,
                    "{domain:?}: element {i} is {:e} under the wall",
                    gap(i)
                );
            }
        }
        let shares = s.shares(&p.positions);
        let area = s.area(&p.positions);
        let sum: Vector3<f64> = shares.iter().sum();
        // Closed: the share vectors cancel.
        assert!(sum.norm() < 1e-12 * area, "{domain:?}: shares sum to {sum}");
        // Their norms sum to the area, less what the triangles around a vertex fold
        // (the norm of a sum of area vectors is their area only where they are
        // coplanar): measured 0.35 % short on the sphere, 2.5 % on the cylinder and
        // 4 % on the boxes, whose edge and corner elements share faces at right
        // angles (up to 1 - 1/sqrt 3 of their share at a corner).
        let norms: f64 = shares.iter().map(|s| s.norm()).sum();
        assert!(
            norms <= area * (1.0 + 1e-12) && norms > 0.95 * area,
            "{domain:?}: share norms {norms:e} against the area {area:e}"
        );
        // Across each mid-plane, the shares of one side sum to the domain's
        // section: what a pressure loads that section with. Within 3 %, the
        // membrane's rounded edges and chords.
        let h = match domain {
            Domain::Box { lengths } => lengths.map(|l| l / 2.0),
            Domain::Cylinder { diameter, height } => [diameter / 2.0, diameter / 2.0, height / 2.0],
            Domain::Sphere { diameter } => [diameter / 2.0; 3],
        };
        for a in 0..3 {
            let section = match domain {
                Domain::Box { .. } => 4.0 * h[(a + 1) % 3] * h[(a + 2) % 3],
                Domain::Cylinder { .. } if a < 2 => 4.0 * h[0] * h[2],
                _ => std::f64::consts::PI * h[(a + 1) % 3] * h[(a + 2) % 3],
            };
            let half: f64 = s
                .vertices
                .iter()
                .zip(&shares)
                .filter(|(i, _)| p.positions[**i as usize][a] > 0.0)
                .map(|(_, g)| g[a])
                .sum();
            assert!(
                (half / section - 1.0).abs() < 0.03,
                "{domain:?} axis {a}: {half:e} against {section:e}"
            );
        }
        for (&i, g) in s.vertices.iter().zip(&shares) {
            let section = std::f64::consts::PI * p.radii[i as usize].powi(2);
            assert!(
                g.norm() < 5.0 * section,
                "{domain:?}: element {i} carries {} sections",
                g.norm() / section
            );
        }
        // The membrane runs over the elements' outermost points: it encloses the
        // domain's volume but for the chords of its triangles and the rounded
        // edges, within 3 % at 3 000 elements.
        let v = s.membrane_volume(&p.positions);
        assert!(
            (v / domain.volume() - 1.0).abs() < 0.03,
            "{domain:?}: {v:e} against {:e}",
            domain.volume()
        );
        assert_eq!(
            s.volume(&p.positions),
            v,
            "{domain:?}: at rest the specimen is the membrane"
        );
    }
}

#[test]
fn the_pressure_is_minus_the_gradient_of_the_membranes_volume_and_balanced() {
    let p = packed(Domain::Sphere { diameter: 0.01 }, 600);
    // A deformed state: the elements moved by a tenth of a radius at random.
    let mut x = p.positions.clone();
    for (k, xi) in x.iter_mut().enumerate() {
        let t = k as f64;
        *xi += Vector3::new((1.3 * t).sin(), (2.1 * t).cos(), (0.7 * t).sin()) * (0.1 * p.r_mean);
    }
    let s = Surface::of_specimen(&p.positions, &p.radii).unwrap();
    let pressure = 1e8;
    let mut f = vec![Vector3::zeros(); x.len()];
    let v = s.add_pressure_forces(&x, pressure, &mut Default::default(), &mut f);
    assert_eq!(v, s.membrane_volume(&x));
    let scale = pressure * s.area(&x);
    let total: Vector3<f64> = f.iter().sum();
    let moment: Vector3<f64> = f.iter().zip(&x).map(|(f, x)| x.cross(f)).sum();
    assert!(total.norm() < 1e-13 * scale, "net force {total}");
    assert!(moment.norm() < 1e-13 * scale * 0.005, "net moment {moment}");
    // Central differences of the volume, Richardson-extrapolated, at every
    // surface element and along every axis: -P dV/dx within 1e-7 of the largest.
    let largest = f.iter().map(|f| f.norm()).fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    for &i in s.vertices.iter().step_by(7) {
        for a in 0..3 {
            let d = |h: f64| {
                let mut y = x.clone();
                y[i as usize][a] += h;
                let up = s.membrane_volume(&y);
                y[i as usize][a] -= 2.0 * h;
                (up - s.membrane_volume(&y)) / (2.0 * h)
            };
            let h = 1e-3 * p.r_mean;
            let dv = (4.0 * d(h / 2.0) - d(h)) / 3.0;
            worst = worst.max((f[i as usize][a] + pressure * dv).abs() / largest);
        }
    }
    eprintln!("forces against -P dV/dx: worst {worst:e} of the largest");
    assert!(worst < 1e-7, "{worst:e}");
    // Without the small term of the normals turning, they would not be (the
    // term is what makes the work exact): the shares alone are off by more.
    let shares = s.shares(&x);
    let off = s
        .vertices
        .iter()
        .zip(&shares)
        .map(|(&i, g)| (f[i as usize] + g * pressure).norm() / largest)
        .fold(0.0, f64::max);
    assert!(off > 1e-4, "the offset term is {off:e}");
}

#[test]
fn the_surface_follows_the_elements_and_the_specimen_volume_the_centres() {
    let p = packed(
        Domain::Cylinder {
            diameter: 0.01,
            height: 0.012,
        },
        1500,
    );
    let x = &p.positions;
    let s = Surface::of_specimen(x, &p.radii).unwrap();
    let pressure = 1e7;
    let mut f = vec![Vector3::zeros(); x.len()];
    s.add_pressure_forces(x, pressure, &mut Default::default(), &mut f);
    // The forces push every surface element inward, and only those.
    let centre = x.iter().sum::<Vector3<f64>>() / x.len() as f64;
    let mut on = vec![false; x.len()];
    s.vertices.iter().for_each(|&i| on[i as usize] = true);
    for (i, &on_surface) in on.iter().enumerate() {
        if on_surface {
            assert!(f[i].dot(&(x[i] - centre)) < 0.0, "element {i} pulled out");
        } else {
            assert_eq!(f[i], Vector3::zeros());
        }
    }
    // A rigid rotation turns the forces with it and keeps both volumes.
    let rot = Rotation3::from_euler_angles(0.3, -1.1, 2.0);
    let y: Vec<Vector3<f64>> = x.iter().map(|v| rot * v).collect();
    let mut g = vec![Vector3::zeros(); x.len()];
    s.add_pressure_forces(&y, pressure, &mut Default::default(), &mut g);
    for &i in &s.vertices {
        let (fi, gi) = (f[i as usize], g[i as usize]);
        assert!((gi - rot * fi).norm() < 1e-12 * fi.norm());
    }
    let (v0, m0) = (s.volume(x), s.membrane_volume(x));
    assert!(
        (s.volume(&y) / v0 - 1.0).abs() < 1e-13 && (s.membrane_volume(&y) / m0 - 1.0).abs() < 1e-13
    );
    // A uniform stretch of the centres: the specimen's volume (the centres'
    // change) scales by its cube; the membrane's less, its offsets being the
    // rigid elements' radii.
    let lambda = 0.98;
    let z: Vec<Vector3<f64>> = x.iter().map(|v| v * lambda).collect();
    assert!((s.volume(&z) / (lambda.powi(3) * v0) - 1.0).abs() < 1e-13);
    let membrane = s.membrane_volume(&z) / m0;
    assert!(membrane > lambda.powi(3) && membrane < 1.0, "{membrane}");
}

#[test]
fn the_exposure_test_reads_depths_below_the_envelope() {
    // Spheres of radius 1 on a square grid of spacing 2 (touching), and one of
    // radius 0.5 resting in the hollow between four of them, below their tops.
    let mut x = Vec::new();
    let mut r = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            x.push(Vector3::new(2.0 * i as f64, 2.0 * j as f64, 0.0));
            r.push(1.0);
        }
    }
    // In the hollow of (1, 1), (1, 2), (2, 1), (2, 2): its top at z = 0.5 + h.
    let h = (1.5f64.powi(2) - 2.0).sqrt();
    x.push(Vector3::new(3.0, 3.0, h));
    r.push(0.5);
    let e = exposures(&x, &r);
    // The grid's spheres are outermost along +z or -z; the small one lies below
    // their tops (z = 1) by 1 - (h + 0.5) along +z, and is outermost nowhere else.
    // The search ends at tilts of 1e-7 rad, over a reach of 4 radii: 1e-6.
    for (k, grid) in e.iter().take(25).enumerate() {
        assert!(grid.depth < 1e-6, "element {k}: {}", grid.depth);
    }
    let small = e[25];
    assert!((small.depth - (1.0 - h - 0.5)).abs() < 1e-6, "{small:?}");
    assert!((small.normal - Vector3::z()).norm() < 1e-3, "{small:?}");
}

#[test]
fn specimens_the_surface_cannot_wrap_are_refused_with_a_reason() {
    // Too few, and coplanar.
    let flat: Vec<Vector3<f64>> = (0..9)
        .map(|k| Vector3::new((k % 3) as f64, (k / 3) as f64, 0.0))
        .collect();
    let e = Surface::of_specimen(&flat[..3], &[0.5; 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("at least 4"), "{e}");
    assert!(Surface::of_specimen(&flat, &[0.5; 9]).is_err());
    // Two packed balls apart: the surface would bridge the gap between them.
    let p = packed(Domain::Sphere { diameter: 0.01 }, 400);
    let mut x = p.positions.clone();
    x.extend(p.positions.iter().map(|v| v + Vector3::new(0.03, 0.0, 0.0)));
    let mut r = p.radii.clone();
    r.extend(&p.radii);
    let e = Surface::of_specimen(&x, &r).unwrap_err().to_string();
    assert!(
        e.contains("bridges") || e.contains("convex") || e.contains("star-shaped"),
        "{e}"
    );
    // A bad radius is named.
    let mut r = p.radii.clone();
    r[7] = f64::NAN;
    let e = Surface::of_specimen(&p.positions, &r)
        .unwrap_err()
        .to_string();
    assert!(e.contains("element 7"), "{e}");
}

#[test]
fn an_open_or_inconsistent_triangulation_is_detected() {
    let p = packed(Domain::Sphere { diameter: 0.01 }, 300);
    let mut s = Surface::of_specimen(&p.positions, &p.radii).unwrap();
    assert!(s.check_closed().is_ok());
    let t = s.triangles[3];
    s.triangles[3] = [t[0], t[2], t[1]];
    assert!(s.check_closed().is_err());
    s.triangles.remove(3);
    assert!(s.check_closed().is_err());
}
