//! The pressure surface: exact volumes, closed-surface balance, and forces that
//! follow the deformation.

use dem_geometry::{Domain, PackingParams, Surface, pack};
use nalgebra::{Rotation3, Vector3};

fn cube_with_interior() -> Vec<Vector3<f64>> {
    let mut p = Vec::new();
    for i in 0..8 {
        p.push(Vector3::new(
            (i & 1) as f64,
            ((i >> 1) & 1) as f64,
            ((i >> 2) & 1) as f64,
        ));
    }
    // Interior points are not on the hull.
    p.push(Vector3::new(0.5, 0.5, 0.5));
    p.push(Vector3::new(0.2, 0.7, 0.4));
    p
}

#[test]
fn a_cube_has_unit_volume_and_only_its_corners_on_the_surface() {
    let p = cube_with_interior();
    let s = Surface::convex_hull(&p).unwrap();
    assert_eq!(s.vertices, (0..8).collect::<Vec<u32>>());
    assert_eq!(s.triangles.len(), 12);
    assert!((s.volume(&p) - 1.0).abs() < 1e-15);
    assert!((s.area(&p) - 6.0).abs() < 1e-14);
    // Uniform pressure on a cube: each face pushes its corners inward, P A / 3 per
    // triangle vertex; corner (0,0,0) gets P/... along +x, +y, +z, equal components.
    let mut f = vec![Vector3::zeros(); p.len()];
    s.add_pressure_forces(&p, 3.0, &mut f);
    let total: Vector3<f64> = f.iter().sum();
    assert!(total.norm() < 1e-14);
    assert!(f[0].x > 0.0 && f[0].y > 0.0 && f[0].z > 0.0);
    assert!(f[7].x < 0.0 && f[7].y < 0.0 && f[7].z < 0.0);
    assert!(f[8].norm() == 0.0 && f[9].norm() == 0.0);
    // The total of the forces with one sign per face is P times the face area: the
    // +x face (area 1) carries -P e_x in total.
    let plus_x: f64 = [1usize, 3, 5, 7].iter().map(|&i| f[i].x).sum();
    let minus_x: f64 = [0usize, 2, 4, 6].iter().map(|&i| f[i].x).sum();
    assert!((plus_x + 3.0).abs() < 1e-14 && (minus_x - 3.0).abs() < 1e-14);
}

#[test]
fn on_a_packed_sphere_the_pressure_is_balanced_and_the_volume_scales_exactly() {
    let p = pack(&PackingParams::new(Domain::Sphere { diameter: 0.1 }, 2000)).unwrap();
    let x = &p.positions;
    let s = Surface::convex_hull(x).unwrap();
    // The hull runs through the outermost centres, about r_mean inside the wall:
    // its volume lies between the spheres of radius R - 2 r_mean and R - r_mean/2.
    let v = s.volume(x);
    let (r, rm) = (0.05, p.r_mean);
    let ball = |a: f64| 4.0 / 3.0 * std::f64::consts::PI * a.powi(3);
    assert!(v > ball(r - 2.0 * rm) && v < ball(r - 0.5 * rm), "{v}");
    // Every surface vertex is a boundary element.
    assert!(s.vertices.iter().all(|&i| p.boundary[i as usize]));
    let pressure = 1e8;
    let mut f = vec![Vector3::zeros(); x.len()];
    s.add_pressure_forces(x, pressure, &mut f);
    let total: Vector3<f64> = f.iter().sum();
    let moment: Vector3<f64> = f.iter().zip(x).map(|(f, x)| x.cross(f)).sum();
    // Scale: the pressure times the area, and that times the radius. Round-off of a
    // sum over ~4000 triangles: 1e-13 relative is a margin of about 100.
    let scale = pressure * s.area(x);
    assert!(total.norm() < 1e-13 * scale, "net force {total}");
    assert!(moment.norm() < 1e-13 * scale * r, "net moment {moment}");
    // The forces point inward: each surface element is pushed towards the centre.
    assert!(
        s.vertices
            .iter()
            .all(|&i| f[i as usize].dot(&x[i as usize]) < 0.0)
    );
    // Follows the deformation: rotate and stretch the sample. The volume scales by
    // the determinant, the net force stays zero, the forces rotate with it.
    let rot = Rotation3::from_euler_angles(0.3, -1.1, 2.0);
    let lambda = 0.98;
    let y: Vec<Vector3<f64>> = x.iter().map(|v| rot * v * lambda).collect();
    assert!((s.volume(&y) - lambda.powi(3) * v).abs() < 1e-13 * v);
    let mut g = vec![Vector3::zeros(); x.len()];
    s.add_pressure_forces(&y, pressure, &mut g);
    for &i in &s.vertices {
        let (fi, gi) = (f[i as usize], g[i as usize]);
        assert!((gi - rot * fi * (lambda * lambda)).norm() < 1e-12 * fi.norm());
    }
    let total: Vector3<f64> = g.iter().sum();
    assert!(total.norm() < 1e-13 * scale);
}

#[test]
fn too_few_or_coplanar_centres_are_refused() {
    let four_flat = vec![
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(1.0, 1.0, 0.0),
    ];
    assert!(Surface::convex_hull(&four_flat).is_err());
    assert!(Surface::convex_hull(&four_flat[..3]).is_err());
}

#[test]
fn an_open_or_inconsistent_triangulation_is_detected() {
    let p = cube_with_interior();
    let mut s = Surface::convex_hull(&p).unwrap();
    assert!(s.check_closed().is_ok());
    let t = s.triangles[3];
    s.triangles[3] = [t[0], t[2], t[1]];
    assert!(s.check_closed().is_err());
    s.triangles.remove(3);
    assert!(s.check_closed().is_err());
}

#[test]
fn flat_walls_of_a_box_specimen_still_give_a_closed_balanced_surface() {
    // Centres along a flat wall are nearly coplanar: the hull's hard case.
    let p = pack(&PackingParams::new(
        Domain::Box {
            lengths: [0.02, 0.02, 0.04],
        },
        1500,
    ))
    .unwrap();
    let s = Surface::convex_hull(&p.positions).unwrap();
    assert!(s.check_closed().is_ok());
    let mut f = vec![Vector3::zeros(); p.positions.len()];
    s.add_pressure_forces(&p.positions, 1e6, &mut f);
    let total: Vector3<f64> = f.iter().sum();
    assert!(total.norm() < 1e-13 * 1e6 * s.area(&p.positions));
    let v = s.volume(&p.positions);
    assert!(
        v < 0.02 * 0.02 * 0.04 && v > (0.02 - 4.0 * p.r_mean).powi(2) * (0.04 - 4.0 * p.r_mean)
    );
}
