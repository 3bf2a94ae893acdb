//! The specimen's outer surface: a triangulation through the outermost element
//! centres that carries the hydrostatic pressure and measures the volume
//! (model.md section 5).
//!
//! For a convex specimen it is the convex hull of the element centres, computed once
//! (parry's quickhull); its connectivity is then fixed and its areas and normals
//! follow the elements as they move. Each triangle of current area vector
//! `A n = (x2 - x1) x (x3 - x1) / 2` (outward) gives `-P A n / 3` to each of its
//! three vertices. The surface is closed, so the pressure forces sum to zero and
//! their moments too, exactly for the polyhedron and to round-off in floating
//! point: both are the integrals of `n` and `x x n` over a closed surface. The same
//! triangles give the enclosed volume by the divergence theorem,
//! `V = sum (x1 . (x2 x x3)) / 6`.

use nalgebra::{Point3, Vector3};

use crate::GeometryError;

/// A closed triangulated surface over element centres.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// Element indices of each triangle, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The elements on the surface (the triangles' vertices), ascending.
    pub vertices: Vec<u32>,
}

impl Surface {
    /// The convex hull of `positions`, oriented outward.
    pub fn convex_hull(positions: &[Vector3<f64>]) -> Result<Surface, GeometryError> {
        if positions.len() < 4 {
            return Err(GeometryError::Inconsistent(format!(
                "a closed surface needs at least 4 elements, not {}",
                positions.len()
            )));
        }
        let points: Vec<Point3<f64>> = positions.iter().map(|p| Point3::from(*p)).collect();
        let (hull_points, hull_triangles) = parry3d_f64::transformation::try_convex_hull(&points)
            .map_err(|e| {
            GeometryError::Inconsistent(format!(
                "the convex hull of the element centres failed ({e:?}): are they coplanar?"
            ))
        })?;
        // The hull's vertices are copies of input points: map them back by value.
        let mut by_bits = std::collections::HashMap::with_capacity(positions.len());
        for (i, p) in positions.iter().enumerate() {
            by_bits.entry(p.map(f64::to_bits)).or_insert(i as u32);
        }
        let index: Vec<u32> = hull_points
            .iter()
            .map(|p| {
                by_bits
                    .get(&p.coords.map(f64::to_bits))
                    .copied()
                    .ok_or_else(|| {
                        GeometryError::Inconsistent(
                            "a convex hull vertex is not an element centre".into(),
                        )
                    })
            })
            .collect::<Result<_, _>>()?;
        let centroid = hull_points
            .iter()
            .fold(Vector3::zeros(), |s, p| s + p.coords)
            / hull_points.len() as f64;
        let triangles: Vec<[u32; 3]> = hull_triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| index[k as usize]);
                let (pa, pb, pc) = (
                    positions[a as usize],
                    positions[b as usize],
                    positions[c as usize],
                );
                // Outward: the area vector points away from the interior.
                if (pb - pa).cross(&(pc - pa)).dot(&(pa - centroid)) >= 0.0 {
                    [a, b, c]
                } else {
                    [a, c, b]
                }
            })
            .collect();
        let mut vertices: Vec<u32> = triangles.iter().flatten().copied().collect();
        vertices.sort_unstable();
        vertices.dedup();
        let surface = Surface {
            triangles,
            vertices,
        };
        surface.check_closed()?;
        // A flat hull (coplanar centres) encloses nothing and carries no pressure.
        let extent = hull_points
            .iter()
            .map(|p| (p.coords - centroid).norm())
            .fold(0.0, f64::max);
        let volume = surface.volume(positions);
        if volume.is_nan() || volume <= 1e-9 * extent.powi(3) {
            return Err(GeometryError::Inconsistent(
                "the element centres are coplanar: their hull encloses no volume".into(),
            ));
        }
        Ok(surface)
    }

    /// Every edge is shared by exactly two triangles that run along it in opposite
    /// directions: the surface is closed and consistently oriented, which is what
    /// makes the pressure forces balance.
    pub fn check_closed(&self) -> Result<(), GeometryError> {
        let mut edges: Vec<(u32, u32)> = self
            .triangles
            .iter()
            .flat_map(|&[a, b, c]| [(a, b), (b, c), (c, a)])
            .collect();
        edges.sort_unstable();
        let directed_once = edges.windows(2).all(|w| w[0] != w[1]);
        let paired = edges
            .iter()
            .all(|&(a, b)| edges.binary_search(&(b, a)).is_ok());
        if directed_once && paired && !edges.is_empty() {
            Ok(())
        } else {
            Err(GeometryError::Inconsistent(
                "the surface triangulation is not closed and consistently oriented".into(),
            ))
        }
    }

    /// The enclosed volume at the current positions (m^3).
    pub fn volume(&self, positions: &[Vector3<f64>]) -> f64 {
        self.triangles
            .iter()
            .map(|&[a, b, c]| {
                let (pa, pb, pc) = (
                    positions[a as usize],
                    positions[b as usize],
                    positions[c as usize],
                );
                pa.dot(&pb.cross(&pc))
            })
            .sum::<f64>()
            / 6.0
    }

    /// The surface area at the current positions (m^2).
    pub fn area(&self, positions: &[Vector3<f64>]) -> f64 {
        self.triangles
            .iter()
            .map(|&t| area_vector(positions, t).norm())
            .sum()
    }

    /// Adds the forces of a pressure `pressure` (Pa, positive pushes inward) on the
    /// surface at the current positions to `forces`. Triangle order, so the sums do
    /// not depend on the thread count.
    pub fn add_pressure_forces(
        &self,
        positions: &[Vector3<f64>],
        pressure: f64,
        forces: &mut [Vector3<f64>],
    ) {
        if pressure == 0.0 {
            return;
        }
        let third = -pressure / 3.0;
        for &t in &self.triangles {
            let f = area_vector(positions, t) * third;
            for v in t {
                forces[v as usize] += f;
            }
        }
    }
}

/// `(x2 - x1) x (x3 - x1) / 2`: area times outward unit normal.
#[inline]
fn area_vector(positions: &[Vector3<f64>], [a, b, c]: [u32; 3]) -> Vector3<f64> {
    let pa = positions[a as usize];
    (positions[b as usize] - pa).cross(&(positions[c as usize] - pa)) * 0.5
}
