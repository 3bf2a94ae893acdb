//! The convex hull of points in convex position (the surface elements' directions
//! on the unit sphere), by incremental insertion with exact orientation tests.
//!
//! Written here rather than taken from a geometry library because the job is
//! narrow and the libraries are wide: every point must end up a vertex (a point
//! left inside is an error the caller names, not a point to drop), the hull is
//! needed once per specimen, and the collision-detection library that offered it
//! (parry3d, with its spatial trees and shape zoo) was the largest dependency of
//! the run loop for this one call. The sign of every orientation is exact
//! (Shewchuk's adaptive predicates, the `robust` crate), so the topology is
//! consistent however close to coplanar four points are.
//!
//! Each point is inserted in the caller's order (the surface's slots follow the
//! elements' spatial order, so consecutive points are neighbours): a walk from the
//! last face created finds the face the ray from an interior point towards the new
//! point crosses, the faces the point sees are grown from it, and the hole is
//! closed by a fan of new faces on its horizon.

use nalgebra::Vector3;
use robust::{Coord3D, orient3d};

type V = Vector3<f64>;

/// Why no hull of the points exists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum HullError {
    /// Fewer than four points, or all of them in one plane.
    Flat,
    /// Point `k` is inside the hull of the others, or on it without being a corner.
    Inside(usize),
}

const NONE: u32 = u32::MAX;

fn c(p: &V) -> Coord3D<f64> {
    Coord3D {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

/// Positive when `d` is on the side of the plane through `a`, `b`, `c` that sees
/// them counter-clockwise (the side `(b - a) x (c - a)` points to), exactly.
fn above(a: &V, b: &V, cc: &V, d: &V) -> f64 {
    -orient3d(c(a), c(b), c(cc), c(d))
}

struct Hull<'a> {
    p: &'a [V],
    /// Vertices of each face, counter-clockwise seen from outside.
    face: Vec<[u32; 3]>,
    /// `next[f][e]`: the face across edge `e` of `f`, from corner `e` to `e + 1`.
    next: Vec<[u32; 3]>,
    alive: Vec<bool>,
    /// A point strictly inside every hull built from the first tetrahedron on.
    inner: V,
}

impl Hull<'_> {
    /// The face whose cone from `inner` holds `q`, walking from `start`.
    fn locate(&self, start: u32, q: &V) -> u32 {
        let mut f = start;
        // The walk turns through the edges starting at a different one each step,
        // so it cannot circle on a triangulation where a fixed order would.
        let limit = 4 * self.face.len() + 16;
        for step in 0..limit {
            let v = self.face[f as usize];
            let mut moved = false;
            for k in 0..3 {
                let e = (k + step) % 3;
                let (a, b) = (&self.p[v[e] as usize], &self.p[v[(e + 1) % 3] as usize]);
                let third = &self.p[v[(e + 2) % 3] as usize];
                let side_q = above(&self.inner, a, b, q);
                let side_c = above(&self.inner, a, b, third);
                if side_q != 0.0 && side_q.signum() != side_c.signum() {
                    f = self.next[f as usize][e];
                    moved = true;
                    break;
                }
            }
            if !moved {
                return f;
            }
        }
        // Not reached on the triangulations seen; a scan is always right.
        (0..self.face.len() as u32)
            .find(|&f| self.alive[f as usize] && self.in_cone(f, q))
            .unwrap_or(start)
    }

    fn in_cone(&self, f: u32, q: &V) -> bool {
        let v = self.face[f as usize];
        (0..3).all(|e| {
            let (a, b) = (&self.p[v[e] as usize], &self.p[v[(e + 1) % 3] as usize]);
            let third = &self.p[v[(e + 2) % 3] as usize];
            let side_q = above(&self.inner, a, b, q);
            side_q == 0.0 || side_q.signum() == above(&self.inner, a, b, third).signum()
        })
    }

    fn sees(&self, f: u32, q: &V) -> bool {
        let [a, b, cc] = self.face[f as usize].map(|k| &self.p[k as usize]);
        above(a, b, cc, q) > 0.0
    }

    fn add_face(&mut self, v: [u32; 3]) -> u32 {
        self.face.push(v);
        self.next.push([NONE; 3]);
        self.alive.push(true);
        (self.face.len() - 1) as u32
    }

    /// Inserts point `k`, seen from face `f0`; returns one of the new faces.
    fn insert(&mut self, k: u32, f0: u32) -> u32 {
        let q = self.p[k as usize];
        // The faces `k` sees, grown from `f0` (they form one patch), and the
        // patch's border: (from, to, the face outside).
        let mut seen = vec![f0];
        self.alive[f0 as usize] = false;
        let mut horizon: Vec<(u32, u32, u32)> = Vec::new();
        let mut i = 0;
        while i < seen.len() {
            let f = seen[i];
            i += 1;
            for e in 0..3 {
                let g = self.next[f as usize][e];
                if !self.alive[g as usize] {
                    continue;
                }
                if self.sees(g, &q) {
                    self.alive[g as usize] = false;
                    seen.push(g);
                } else {
                    let v = self.face[f as usize];
                    horizon.push((v[e], v[(e + 1) % 3], g));
                }
            }
        }
        let first = self.face.len() as u32;
        for &(a, b, g) in &horizon {
            let f = self.add_face([a, b, k]);
            self.next[f as usize][0] = g;
            let ge = (0..3)
                .find(|&e| self.face[g as usize][e] == b && self.face[g as usize][(e + 1) % 3] == a)
                .expect("the outside face shares the border edge");
            self.next[g as usize][ge] = f;
        }
        // Fan: the new face on (a, b) meets the one on (b, _) across (b, k) and the
        // one on (_, a) across (k, a).
        let fan: Vec<(u32, u32)> = horizon.iter().map(|&(a, b, _)| (a, b)).collect();
        for (j, &(a, b)) in fan.iter().enumerate() {
            let f = first + j as u32;
            let after = fan
                .iter()
                .position(|&(x, _)| x == b)
                .expect("closed border");
            let before = fan
                .iter()
                .position(|&(_, y)| y == a)
                .expect("closed border");
            self.next[f as usize][1] = first + after as u32;
            self.next[f as usize][2] = first + before as u32;
        }
        first
    }
}

/// The hull's faces, each counter-clockwise seen from outside, with every point a
/// corner of some face.
pub(crate) fn convex_hull(p: &[V]) -> Result<Vec<[u32; 3]>, HullError> {
    let n = p.len();
    if n < 4 {
        return Err(HullError::Flat);
    }
    // A first tetrahedron: the point farthest from the first, then from their line,
    // then from their plane (the last test exact).
    let i0 = 0;
    let i1 = (0..n)
        .max_by(|&a, &b| {
            (p[a] - p[i0])
                .norm_squared()
                .total_cmp(&(p[b] - p[i0]).norm_squared())
        })
        .expect("points");
    let line = p[i1] - p[i0];
    let i2 = (0..n)
        .max_by(|&a, &b| {
            let da = line.cross(&(p[a] - p[i0])).norm_squared();
            da.total_cmp(&line.cross(&(p[b] - p[i0])).norm_squared())
        })
        .expect("points");
    let i3 = (0..n)
        .max_by(|&a, &b| {
            let da = above(&p[i0], &p[i1], &p[i2], &p[a]).abs();
            da.total_cmp(&above(&p[i0], &p[i1], &p[i2], &p[b]).abs())
        })
        .expect("points");
    let side = above(&p[i0], &p[i1], &p[i2], &p[i3]);
    if side == 0.0 {
        return Err(HullError::Flat);
    }
    // (i0, i1, i2) counter-clockwise seen from outside: i3 below it.
    let [a, b, cc, d] = if side < 0.0 {
        [i0, i1, i2, i3]
    } else {
        [i0, i2, i1, i3]
    }
    .map(|k| k as u32);
    let inner = (p[a as usize] + p[b as usize] + p[cc as usize] + p[d as usize]) / 4.0;
    let mut h = Hull {
        p,
        face: vec![[a, b, cc], [a, d, b], [b, d, cc], [cc, d, a]],
        next: vec![[1, 2, 3], [3, 2, 0], [1, 3, 0], [2, 1, 0]],
        alive: vec![true; 4],
        inner,
    };
    // Rounding could put the centroid of a very flat tetrahedron on a face.
    let below = |f: &[u32; 3]| {
        let [a, b, cc] = f.map(|k| &p[k as usize]);
        above(a, b, cc, &inner) < 0.0
    };
    if !h.face.iter().all(below) {
        return Err(HullError::Flat);
    }
    let mut last = 0u32;
    for k in 0..n as u32 {
        if [a, b, cc, d].contains(&k) {
            continue;
        }
        let q = &p[k as usize];
        let f = h.locate(last, q);
        if !h.sees(f, q) {
            return Err(HullError::Inside(k as usize));
        }
        last = h.insert(k, f);
    }
    let faces: Vec<[u32; 3]> = h
        .face
        .iter()
        .zip(&h.alive)
        .filter(|(_, alive)| **alive)
        .map(|(f, _)| *f)
        .collect();
    let mut corner = vec![false; n];
    faces
        .iter()
        .flatten()
        .for_each(|&k| corner[k as usize] = true);
    match corner.iter().position(|c| !c) {
        Some(k) => Err(HullError::Inside(k)),
        None => Ok(faces),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashMap;

    fn on_sphere(seed: u64, n: usize) -> Vec<V> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let v = V::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                v.normalize()
            })
            .collect()
    }

    /// A closed oriented surface: every directed edge once, its reverse once.
    fn closed(faces: &[[u32; 3]]) -> bool {
        let mut edges = HashMap::new();
        for f in faces {
            for e in 0..3 {
                *edges.entry((f[e], f[(e + 1) % 3])).or_insert(0) += 1;
            }
        }
        edges
            .iter()
            .all(|(&(a, b), &m)| m == 1 && edges.get(&(b, a)) == Some(&1))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Points on a sphere: a closed surface of genus 0 (F = 2n - 4), every
        /// point a corner, no point above any face (the definition of the hull).
        #[test]
        fn points_on_a_sphere(seed in 0u64..1_000_000, n in 4usize..160) {
            let p = on_sphere(seed, n);
            let faces = convex_hull(&p).expect("points on a sphere are in convex position");
            prop_assert_eq!(faces.len(), 2 * n - 4);
            prop_assert!(closed(&faces));
            for f in &faces {
                let [a, b, cc] = f.map(|k| &p[k as usize]);
                for q in &p {
                    prop_assert!(above(a, b, cc, q) <= 0.0);
                }
            }
        }
    }

    #[test]
    fn orientation_sign_matches_the_normal() {
        let (a, b, cc) = (V::zeros(), V::x(), V::y());
        assert!(above(&a, &b, &cc, &V::z()) > 0.0);
        assert!(above(&a, &b, &cc, &-V::z()) < 0.0);
        assert_eq!(above(&a, &b, &cc, &V::new(0.3, 0.4, 0.0)), 0.0);
    }

    /// The corners of a cube (six square faces, each split in two, four
    /// co-circular points on each): exact tests keep the surface closed.
    #[test]
    fn cube_corners_with_coplanar_quadruples() {
        let p: Vec<V> = (0..8)
            .map(|k| V::new((k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64))
            .collect();
        let faces = convex_hull(&p).unwrap();
        assert_eq!(faces.len(), 12);
        assert!(closed(&faces));
    }

    #[test]
    fn a_point_inside_or_a_flat_set_is_refused() {
        let mut p = on_sphere(7, 50);
        p.push(V::new(0.01, -0.02, 0.03));
        assert_eq!(convex_hull(&p), Err(HullError::Inside(50)));
        let flat: Vec<V> = (0..10)
            .map(|k| V::new(k as f64, (k * k) as f64, 0.0))
            .collect();
        assert_eq!(convex_hull(&flat), Err(HullError::Flat));
        assert_eq!(convex_hull(&flat[..3]), Err(HullError::Flat));
    }
}
