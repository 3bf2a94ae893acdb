//! Rigid indenters described analytically, with no mesh: a sphere, a cone, and
//! regular pyramids (Vickers, Berkovich), the cone and the pyramids with an
//! optional tip radius. Each gives the signed distance from a point to its
//! surface (negative inside the solid) with the outward normal there, which is
//! what a contact between an element sphere and the indenter reads, and its
//! projected area at a depth (the area function of Oliver and Pharr 1992).
//!
//! Frame: the indenter's own, its axis `+z`, its lowest point (the tip) at the
//! origin and the solid above it; it indents towards `-z`. A tip of radius `rho`
//! is the sharp shape offset by `rho` (every point within `rho` of it): a sphere
//! of radius `rho` at the tip, tangent to the faces, and for a pyramid its edges
//! rounded to the same radius, as on a worn tip. The offset keeps the distance
//! exact: it is the sharp shape's minus `rho`.
//!
//! Written here rather than taken from a collision library (parry): the contact
//! needs the exact signed distance to an unbounded cone or pyramid with a rounded
//! tip, and its area function, which mesh or convex-hull shapes only approximate.

use std::f64::consts::PI;

use nalgebra::Vector3;

use crate::GeometryError;

/// The shape of a rigid indenter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IndenterShape {
    /// A sphere of this radius (m).
    Sphere {
        /// Its radius (m).
        radius: f64,
    },
    /// A cone of this half-angle, between its axis and its surface (rad).
    Cone {
        /// Between the axis and the surface (rad), in `(0, pi/2)`.
        half_angle: f64,
    },
    /// A regular pyramid of `faces` faces, each at `face_angle` to the axis (the
    /// angle between the axis and the face's centre line).
    Pyramid {
        /// At least 3.
        faces: u32,
        /// Between the axis and each face (rad), in `(0, pi/2)`.
        face_angle: f64,
    },
}

impl IndenterShape {
    /// The Vickers pyramid: four faces, 136 deg between opposite faces (68 deg
    /// from each to the axis).
    pub fn vickers() -> Self {
        IndenterShape::Pyramid {
            faces: 4,
            face_angle: 68f64.to_radians(),
        }
    }

    /// The (modified) Berkovich pyramid: three faces at 65.27 deg to the axis,
    /// whose projected area at a depth is the Vickers pyramid's.
    pub fn berkovich() -> Self {
        IndenterShape::Pyramid {
            faces: 3,
            face_angle: 65.27f64.to_radians(),
        }
    }
}

/// A rigid indenter: its shape and tip radius, in its own frame (module
/// documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Indenter {
    shape: IndenterShape,
    tip_radius: f64,
    /// A pyramid's outward face normals and its edges' upward directions (edge
    /// `k` between faces `k` and `k + 1`), of the sharp shape.
    normals: Vec<Vector3<f64>>,
    edges: Vec<Vector3<f64>>,
}

impl Indenter {
    /// The indenter of `shape` with a tip of radius `tip_radius` (m; 0 for a
    /// sharp tip, and 0 for a sphere, whose radius is its tip's).
    pub fn new(shape: IndenterShape, tip_radius: f64) -> Result<Indenter, GeometryError> {
        let invalid = |key: &'static str, value: f64, allowed: &str| GeometryError::Invalid {
            key,
            value: value.to_string(),
            allowed: allowed.into(),
        };
        let angle = |key, a: f64| {
            if a.is_finite() && a > 0.0 && a < PI / 2.0 {
                Ok(())
            } else {
                // In degrees, as written (not the radians' round-off).
                Err(invalid(
                    key,
                    (a.to_degrees() * 1e9).round() / 1e9,
                    "an angle in degrees strictly between 0 and 90",
                ))
            }
        };
        if !(tip_radius.is_finite() && tip_radius >= 0.0) {
            return Err(invalid(
                "tip_radius",
                tip_radius,
                "a finite length >= 0 (m)",
            ));
        }
        let (mut normals, mut edges) = (Vec::new(), Vec::new());
        match shape {
            IndenterShape::Sphere { radius } => {
                if !(radius.is_finite() && radius > 0.0) {
                    return Err(invalid("radius", radius, "a finite length > 0 (m)"));
                }
                if tip_radius != 0.0 {
                    return Err(invalid(
                        "tip_radius",
                        tip_radius,
                        "0 for a sphere (its radius is the tip's)",
                    ));
                }
            }
            IndenterShape::Cone { half_angle } => angle("half_angle", half_angle)?,
            IndenterShape::Pyramid { faces, face_angle } => {
                if faces < 3 {
                    return Err(invalid("faces", faces as f64, "at least 3"));
                }
                angle("face_angle", face_angle)?;
                let (s, c) = face_angle.sin_cos();
                normals = (0..faces)
                    .map(|k| {
                        let phi = 2.0 * PI * k as f64 / faces as f64;
                        Vector3::new(c * phi.cos(), c * phi.sin(), -s)
                    })
                    .collect();
                edges = (0..normals.len())
                    .map(|k| {
                        let e = normals[k].cross(&normals[(k + 1) % normals.len()]);
                        let e = e.normalize();
                        if e.z < 0.0 { -e } else { e }
                    })
                    .collect();
            }
        }
        Ok(Indenter {
            shape,
            tip_radius,
            normals,
            edges,
        })
    }

    /// The shape.
    pub fn shape(&self) -> IndenterShape {
        self.shape
    }

    /// The tip radius (m).
    pub fn tip_radius(&self) -> f64 {
        self.tip_radius
    }

    /// The signed distance from `p` (in the indenter's frame) to its surface,
    /// negative inside, and the outward unit normal of the surface at the
    /// nearest point (the gradient of the distance).
    pub fn distance(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let rho = self.tip_radius;
        // The sharp shape's apex, where the offset puts the tip at the origin.
        let q = p - Vector3::new(0.0, 0.0, rho);
        let (d, n) = match self.shape {
            IndenterShape::Sphere { radius } => {
                let c = p - Vector3::new(0.0, 0.0, radius);
                let norm = c.norm();
                let n = if norm > 0.0 { c / norm } else { -Vector3::z() };
                return (norm - radius, n);
            }
            IndenterShape::Cone { half_angle } => cone_distance(&q, half_angle),
            IndenterShape::Pyramid { .. } => self.pyramid_distance(&q),
        };
        (d - rho, n)
    }

    /// The sharp pyramid with its apex at the origin: inside, the nearest face
    /// plane; outside, the nearest of the face, its two edges and the apex. The
    /// face is the one whose centre line is nearest `p` in azimuth: the planes
    /// through the axis and each edge are planes of symmetry, so the nearest
    /// point lies in `p`'s sector, on that face or its boundary.
    fn pyramid_distance(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let m = self.normals.len();
        let sector = 2.0 * PI / m as f64;
        let k = ((p.y.atan2(p.x) / sector).round() as i64).rem_euclid(m as i64) as usize;
        let n = &self.normals[k];
        let out = n.dot(p);
        if out <= 0.0 {
            return (out, *n);
        }
        let mut best = (p.norm(), *p);
        let foot = p - n * out;
        let (before, after) = (&self.normals[(k + m - 1) % m], &self.normals[(k + 1) % m]);
        let slack = 1e-12 * p.norm();
        if out < best.0 && before.dot(&foot) <= slack && after.dot(&foot) <= slack {
            best = (out, n * out);
        }
        for e in [&self.edges[(k + m - 1) % m], &self.edges[k]] {
            let foot = e * e.dot(p).max(0.0);
            let d = (p - foot).norm();
            if d < best.0 {
                best = (d, p - foot);
            }
        }
        (best.0, best.1 / best.0)
    }

    /// The area of the indenter's cross-section at `depth` above its tip (m^2):
    /// the projected contact area at that contact depth.
    pub fn projected_area(&self, depth: f64) -> f64 {
        if depth <= 0.0 {
            return 0.0;
        }
        let rho = self.tip_radius;
        match self.shape {
            IndenterShape::Sphere { radius } => {
                let h = depth.min(radius);
                PI * h * (2.0 * radius - h)
            }
            IndenterShape::Cone { half_angle } => {
                let (s, c) = half_angle.sin_cos();
                // The tip's sphere up to where it meets the offset surface.
                let r = if depth <= rho * (1.0 - s) {
                    (rho * rho - (depth - rho).powi(2)).sqrt()
                } else {
                    (rho + (depth - rho) * s) / c
                };
                PI * r * r
            }
            IndenterShape::Pyramid { faces, face_angle } if rho == 0.0 => {
                // A regular polygon of inradius `depth tan(face_angle)`.
                let a = depth * face_angle.tan();
                faces as f64 * a * a * (PI / faces as f64).tan()
            }
            IndenterShape::Pyramid { .. } => self.section_area(depth),
        }
    }

    /// The cross-section's area at height `z`, from its boundary's radius at
    /// 4 096 azimuths (the section is convex about the axis), each found by
    /// bisection on the distance.
    fn section_area(&self, z: f64) -> f64 {
        const AZIMUTHS: usize = 4096;
        // Beyond the section: the sharp pyramid's corner radius at this height,
        // plus the offset.
        let far = match self.shape {
            IndenterShape::Pyramid { faces, face_angle } => {
                z.max(0.0) * face_angle.tan() / (PI / faces as f64).cos()
            }
            _ => z.max(0.0),
        } + 2.0 * self.tip_radius;
        let mut sum = 0.0;
        for k in 0..AZIMUTHS {
            let phi = 2.0 * PI * k as f64 / AZIMUTHS as f64;
            let (s, c) = phi.sin_cos();
            let (mut lo, mut hi) = (0.0, far);
            for _ in 0..64 {
                let mid = 0.5 * (lo + hi);
                if self.distance(&Vector3::new(mid * c, mid * s, z)).0 <= 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            sum += lo * lo;
        }
        0.5 * sum * 2.0 * PI / AZIMUTHS as f64
    }
}

/// The sharp cone of `half_angle` with its apex at the origin, in the plane of
/// the axis and `p`: the surface line where the foot lies on it, else the apex.
fn cone_distance(p: &Vector3<f64>, half_angle: f64) -> (f64, Vector3<f64>) {
    let (s, c) = half_angle.sin_cos();
    let r = p.xy().norm();
    let radial = if r > 0.0 {
        Vector3::new(p.x / r, p.y / r, 0.0)
    } else {
        Vector3::x()
    };
    // Along the surface line from the apex, and across it (outward).
    let (along, across) = (r * s + p.z * c, r * c - p.z * s);
    if along >= 0.0 {
        (across, radial * c - Vector3::z() * s)
    } else {
        let d = p.norm();
        (d, if d > 0.0 { p / d } else { -Vector3::z() })
    }
}

/// The area of the convex hull of points in a plane (m^2; 0 for fewer than
/// three, or all on a line): the projected contact area of the contact points
/// on the plane normal to an indenter's axis. Andrew's monotone chain, with
/// exact orientation signs (`robust`), so that nearly collinear points neither
/// fold the hull nor drop a corner; written here, in twenty lines, rather than
/// taken from a geometry crate for one planar hull.
pub fn hull_area(points: &[[f64; 2]]) -> f64 {
    use robust::{Coord, orient2d};
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return 0.0;
    }
    let c = |q: [f64; 2]| Coord { x: q[0], y: q[1] };
    let turns_left = |a: [f64; 2], b: [f64; 2], q: [f64; 2]| orient2d(c(a), c(b), c(q)) > 0.0;
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in [p.clone(), p.iter().rev().copied().collect::<Vec<_>>()] {
        let start = hull.len();
        for q in pass {
            while hull.len() >= start + 2
                && !turns_left(hull[hull.len() - 2], hull[hull.len() - 1], q)
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    let n = hull.len();
    0.5 * (0..n)
        .map(|k| {
            let (a, b) = (hull[k], hull[(k + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum::<f64>()
        .abs()
}
