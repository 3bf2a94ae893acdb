//! The specimen's outer surface: the membrane that carries a hydrostatic pressure
//! and measures the specimen's volume (model.md section 5).
//!
//! **Which elements.** The pressure acts on the outer surface of the continuum the
//! elements stand for, and every element that surface touches carries its share.
//! An element is on the surface when, in some direction `n`, no element within
//! [`REACH`] mean radii rises above its outermost point `x_i + r_i n` by more than
//! [`TOUCH`] mean radii: it is locally outermost, within a tolerance, seen from
//! outside. The test is local, so it needs no domain shape; on a packing it picks
//! the layer that rests against the packing's wall (a packing presses its outer
//! layer onto the wall: at 20 000 elements 99 % of that layer's gaps to the wall
//! are below 0.1 mean radii and the next layer starts near 0.7, docs/model.md).
//! It does not favour small elements, as a hull of centres does (a small element
//! against a wall has its centre further out than a large one beside it).
//!
//! **How they are joined.** The surface elements' contact points (their outermost
//! points along `n`, on the envelope) are triangulated as the convex hull of the
//! points each lifted along its `n` by a concave function of its distance from the
//! specimen's centre, at most a mean radius. On a flat face that is the paraboloid
//! lifting, whose hull is the face's Delaunay triangulation; it makes every point
//! extreme, so every surface element is a vertex; across edges and corners the hull
//! keeps the specimen's convexity. This needs a convex specimen: an element left
//! inside the hull, or an edge that bridges a gap many radii wide (a concave part),
//! is refused, naming the elements.
//!
//! **The membrane.** The triangulation, fixed from then on, runs through the
//! elements' outermost points `y_i = x_i + r_i nu_i`, `nu_i` the unit normal of
//! the triangulation of the centres at `i` (its triangles' area vectors summed):
//! the specimen's skin, not a surface half an element inside it. The pressure's
//! forces are the exact gradient of the membrane's volume
//! `V_m = sum (y_a . (y_b x y_c)) / 6` at the centres, `F = -P dV_m/dx`: each
//! element receives `-P G_i`, `G_i` a third of its triangles' area vectors (its
//! share of the membrane), plus the small term from `nu` turning with its
//! neighbours. So the forces sum to zero and so do their moments (`V_m` is
//! invariant under rigid motions), they pass through the centres (a fluid exerts
//! no torque on a sphere), and the pressure's work is `-integral P dV_m` exactly.
//!
//! **The volume.** The elements are rigid: an element's outer half moves with its
//! centre, so the membrane's change leaves out the strain of the material between
//! the outermost centres and the skin. The specimen's volume is the membrane's at
//! rest times the relative change of the volume the same triangles enclose through
//! the centres, which is the material's strain ([`Surface::volume`]).

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::GeometryError;
use crate::grid::CellGrid;
use crate::hull::{HullError, convex_hull};

type V = Vector3<f64>;

/// How far (in mean radii, from an element's centre) the elements it is compared
/// with reach: past the first ring of neighbours that would cover it.
pub const REACH: f64 = 4.0;

/// How far below its neighbours' envelope (in mean radii) an element's outermost
/// point may lie and still be touched by the surface: between the wall layer's gaps
/// (below 0.1) and the next layer's (from about 0.7).
pub const TOUCH: f64 = 0.3;

/// The longest edge the surface accepts between elements `a` and `b`, in units of
/// `r_a + r_b` (or of a mean diameter when larger): edges across a hole in the wall
/// layer reach about 2.5 (measured on packed spheres, boxes, cylinders, slabs and
/// rods of 2 000 to 50 000 elements); more means the triangulation bridges a
/// concave part of the specimen.
pub const LONGEST_EDGE: f64 = 3.0;

/// A closed triangulated membrane through the outermost points of the surface
/// elements.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// Element indices of each triangle, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The elements on the surface (the triangles' vertices), ascending.
    pub vertices: Vec<u32>,
    /// Each vertex's offset from its centre to the membrane (its radius, m).
    offsets: Vec<f64>,
    /// At rest: the membrane's volume and the volume the same triangles enclose
    /// through the centres (m^3).
    rest: (f64, f64),
    /// The triangles in vertex slots (indices into `vertices`).
    local: Vec<[u32; 3]>,
    /// Each slot's triangles (CSR).
    start: Vec<u32>,
    incident: Vec<u32>,
}

/// Working arrays of [`Surface::add_pressure_forces`], kept between calls so that a
/// step allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct Membrane {
    /// Per slot: the centre, the unit normal `nu`, the norm of the summed area
    /// vectors it comes from, the membrane point `y`, the share `G`, the offset's
    /// `h` and its gradient term.
    x: Vec<V>,
    nu: Vec<V>,
    norm: Vec<f64>,
    y: Vec<V>,
    share: Vec<V>,
    turn: Vec<V>,
    pull: Vec<V>,
    /// Per triangle: the area vector, first of the centres', then of the membrane;
    /// and each corner's part of the normals' turning term.
    area: Vec<V>,
    corner: Vec<[V; 3]>,
}

/// What the surface test found for one element: how far its outermost point lies
/// below its neighbours' envelope in the best direction, and that direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// `min_n max_j (n . x_j + r_j) - (n . x_i + r_i)` over the elements `j` within
    /// reach (itself included, so `>= 0`): 0 for an element that is outermost in
    /// some direction (m).
    pub depth: f64,
    /// The direction `n` that attains it (unit).
    pub normal: V,
}

/// The elements near each element, to compare its outermost point with theirs.
struct Envelope<'a> {
    positions: &'a [V],
    radii: &'a [f64],
    grid: CellGrid,
    reach: f64,
    r_mean: f64,
}

impl<'a> Envelope<'a> {
    fn new(positions: &'a [V], radii: &'a [f64]) -> Self {
        let r_mean = radii.iter().sum::<f64>() / positions.len() as f64;
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let reach = (REACH * r_mean).max(2.5 * r_max);
        let (lo, hi) = bounds(positions);
        Envelope {
            grid: CellGrid::build(positions, lo, hi, reach),
            positions,
            radii,
            reach,
            r_mean,
        }
    }

    /// The elements within reach of element `i` (itself included), as their
    /// centre's offset from `i`'s and their radius minus `i`'s.
    fn near(&self, i: usize) -> Vec<(V, f64)> {
        let p = self.positions[i];
        let mut near = Vec::with_capacity(96);
        self.grid.for_each_within(&p, self.reach, |j| {
            let d = self.positions[j] - p;
            if d.norm_squared() < self.reach * self.reach {
                near.push((d, self.radii[j] - self.radii[i]));
            }
        });
        near
    }

    /// Element `i`'s [`Exposure`], from the direction away from its neighbours and
    /// a fixed set of starts, then a pattern search.
    fn exposure(&self, i: usize, starts: &[V]) -> Exposure {
        let near = self.near(i);
        let mut best = (f64::INFINITY, V::z());
        let mut try_dir = |n: V| {
            let g = lift(&near, &n);
            if g < best.0 {
                best = (g, n);
            }
        };
        let away: V = -near.iter().map(|(d, _)| *d).sum::<V>();
        if away.norm() > 0.0 {
            try_dir(away.normalize());
        }
        starts.iter().for_each(|s| try_dir(*s));
        // Deep inside (no start within 3 mean radii): not resolved further. A
        // surface element has a start within 15 degrees of its normal, which reads
        // at most about one radius.
        let mut step: f64 = if best.0 > 3.0 * self.r_mean {
            0.0
        } else {
            0.25
        };
        // Pattern search: eight tilts of the best direction, halving.
        while step > 1e-7 {
            let n0 = best.1;
            let (u, v) = across(&n0);
            let mut moved = false;
            for k in 0..8 {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                let t = (u * a.cos() + v * a.sin()) * step.sin() + n0 * step.cos();
                let g = lift(&near, &t);
                if g < best.0 {
                    best = (g, t);
                    moved = true;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        Exposure {
            depth: best.0,
            normal: best.1,
        }
    }
}

/// How far the elements `near` rise above the outermost point (along `n`) of the
/// element they are relative to: `max_j (n . d_j + dr_j)`, `>= 0`.
fn lift(near: &[(V, f64)], n: &V) -> f64 {
    near.iter().map(|(d, r)| d.dot(n) + r).fold(0.0, f64::max)
}

/// For every element, its [`Exposure`]: the depth of its outermost point below
/// the envelope of the elements within `REACH` mean radii, in its best direction
/// (a pattern search over the sphere of directions from a fixed set of starts).
/// Depths beyond about `REACH - 2` mean radii are not resolved (only compared).
pub fn exposures(positions: &[V], radii: &[f64]) -> Vec<Exposure> {
    let env = Envelope::new(positions, radii);
    let starts = fibonacci(64);
    (0..positions.len())
        .into_par_iter()
        .map(|i| env.exposure(i, &starts))
        .collect()
}

/// The surface's normal at each surface element: the normal of the plane fitted to
/// the outermost points `tops` of the surface elements within `radius` (least
/// squares), turned like `outward`. On a face it is the face's; at an edge or a
/// corner, where an element is outermost over a whole range of directions, it is
/// the middle of that range.
fn fitted_normals(tops: &[V], outward: &[V], radius: f64) -> Vec<V> {
    let (lo, hi) = bounds(tops);
    let grid = CellGrid::build(tops, lo, hi, radius);
    tops.par_iter()
        .zip(outward)
        .map(|(t, out)| {
            let mut pts = Vec::with_capacity(16);
            grid.for_each_within(t, radius, |j| {
                if (tops[j] - t).norm_squared() < radius * radius {
                    pts.push(tops[j]);
                }
            });
            if pts.len() < 3 {
                return *out;
            }
            let mean = pts.iter().sum::<V>() / pts.len() as f64;
            let cov = pts
                .iter()
                .map(|p| (p - mean) * (p - mean).transpose())
                .sum::<nalgebra::Matrix3<f64>>();
            let e = cov.symmetric_eigen();
            let k = e.eigenvalues.imin();
            let n: V = e.eigenvectors.column(k).into();
            if n.dot(out) >= 0.0 { n } else { -n }
        })
        .collect()
}

impl Surface {
    /// The outer surface of the specimen made of spheres at `positions` with
    /// `radii` (see the module documentation).
    pub fn of_specimen(positions: &[V], radii: &[f64]) -> Result<Surface, GeometryError> {
        crate::validate_elements(positions, radii)?;
        Surface::from_exposures(positions, radii, &exposures(positions, radii))
    }

    /// [`of_specimen`](Self::of_specimen) from the elements' [`exposures`],
    /// computed once by the caller (a sample keeps them: they also tell its skin).
    pub fn from_exposures(
        positions: &[V],
        radii: &[f64],
        found: &[Exposure],
    ) -> Result<Surface, GeometryError> {
        let n = positions.len();
        if found.len() != n || radii.len() != n {
            return Err(GeometryError::Inconsistent(format!(
                "{n} positions, {} radii and {} exposures: one of each per element",
                radii.len(),
                found.len()
            )));
        }
        if n < 4 {
            return Err(GeometryError::Inconsistent(format!(
                "a closed surface needs at least 4 elements, not {n}"
            )));
        }
        let env = Envelope::new(positions, radii);
        let r_mean = env.r_mean;
        let vertices: Vec<u32> = (0..n as u32)
            .filter(|&i| found[i as usize].depth <= TOUCH * r_mean)
            .collect();
        if vertices.len() < 4 {
            return Err(GeometryError::Inconsistent(format!(
                "only {} element(s) on the outer surface: a closed surface needs at least 4",
                vertices.len()
            )));
        }
        // The surface's normal at each (fitted to its neighbours' outermost points),
        // and the contact point on the envelope along it.
        let tops: Vec<V> = vertices
            .iter()
            .map(|&i| {
                let (i, e) = (i as usize, &found[i as usize]);
                positions[i] + e.normal * (radii[i] + e.depth)
            })
            .collect();
        let outward: Vec<V> = vertices.iter().map(|&i| found[i as usize].normal).collect();
        let fitted = fitted_normals(&tops, &outward, 2.5 * r_mean);
        // The fitted normal where the element is outermost along it too (an edge,
        // a corner, a curved face), else its own best direction (a face element
        // beside an edge, whose fit leans towards the other face).
        let (normals, contact): (Vec<V>, Vec<V>) = vertices
            .par_iter()
            .zip(&fitted)
            .map(|(&i, fit)| {
                let (i, e) = (i as usize, &found[i as usize]);
                let near = env.near(i);
                let along = lift(&near, fit);
                let (nu, rise) = if along <= e.depth + 1e-3 * r_mean {
                    (*fit, along)
                } else {
                    (e.normal, e.depth)
                };
                (nu, positions[i] + nu * (radii[i] + rise))
            })
            .unzip();
        let centre = positions.iter().sum::<V>() / n as f64;
        let local = sphere_triangulation(&contact, &normals, 0.0, &centre, &vertices)?;
        let mut surface = Surface::from_slots(vertices, local, radii);
        surface.flip_to_delaunay(&contact, &centre);
        surface.check_closed()?;
        surface.check_shape(&contact, &centre, radii, r_mean)?;
        let mut m = Membrane::default();
        surface.shape(positions, &mut m);
        let (outer, inner) = (
            volume_of(&m.y, &surface.local),
            volume_of(&m.x, &surface.local),
        );
        if !(outer > 0.0 && inner > 0.0) {
            return Err(GeometryError::Inconsistent(
                "the elements' outer surface encloses no volume (are they coplanar?)".into(),
            ));
        }
        surface.rest = (outer, inner);
        Ok(surface)
    }

    /// A surface from its triangles in slots of `vertices` (element ids, ascending).
    fn from_slots(vertices: Vec<u32>, local: Vec<[u32; 3]>, radii: &[f64]) -> Surface {
        let mut s = Surface {
            triangles: Vec::new(),
            offsets: vertices.iter().map(|&i| radii[i as usize]).collect(),
            rest: (0.0, 0.0),
            vertices,
            local,
            start: Vec::new(),
            incident: Vec::new(),
        };
        s.index();
        s
    }

    /// `triangles` and the incidence from `local`, the triangles first put in the
    /// order of their vertices (each turned to start at its lowest slot, keeping
    /// its orientation): the slots follow the elements' spatial order, so the
    /// membrane's gathers then read nearby memory.
    fn index(&mut self) {
        for t in &mut self.local {
            let low = (0..3).min_by_key(|&c| t[c]).expect("three corners");
            t.rotate_left(low);
        }
        self.local.sort_unstable();
        self.triangles = self
            .local
            .iter()
            .map(|t| t.map(|k| self.vertices[k as usize]))
            .collect();
        let mut start = vec![0u32; self.vertices.len() + 1];
        for t in &self.local {
            for &k in t {
                start[k as usize + 1] += 1;
            }
        }
        for k in 0..self.vertices.len() {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut incident = vec![0u32; 3 * self.local.len()];
        for (t, tri) in self.local.iter().enumerate() {
            for &k in tri {
                incident[fill[k as usize] as usize] = t as u32;
                fill[k as usize] += 1;
            }
        }
        (self.start, self.incident) = (start, incident);
    }

    /// The triangles of slot `k`.
    fn around(&self, k: usize) -> &[u32] {
        &self.incident[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// Lawson's flips to the Delaunay triangulation of `points` (per slot): an edge
    /// whose two opposite angles sum to more than a half turn is replaced by the
    /// other diagonal of its quadrilateral, unless either new triangle would face
    /// the centre or the two would join vertices already joined. The view from the
    /// centre stretches the triangles where a face is oblique to it (a slab's
    /// ends); the flips make them the surface's own.
    fn flip_to_delaunay(&mut self, points: &[V], centre: &V) {
        use std::collections::{HashMap, HashSet};
        let angle = |a: &V, b: &V, c: &V| {
            let (u, v) = (a - b, c - b);
            u.cross(&v).norm().atan2(u.dot(&v))
        };
        let outward = |t: &[u32; 3]| {
            let [a, b, c] = t.map(|k| points[k as usize]);
            (b - a).cross(&(c - a)).dot(&((a + b + c) / 3.0 - centre)) > 0.0
        };
        let mut tris = self.local.clone();
        for _ in 0..256 {
            // Directed edge -> (triangle, opposite vertex).
            let mut edges: HashMap<(u32, u32), (usize, u32)> = HashMap::new();
            for (t, &[a, b, c]) in tris.iter().enumerate() {
                edges.insert((a, b), (t, c));
                edges.insert((b, c), (t, a));
                edges.insert((c, a), (t, b));
            }
            let mut keys: Vec<(u32, u32)> = edges.keys().copied().filter(|(a, b)| a < b).collect();
            keys.sort_unstable();
            let mut touched = vec![false; tris.len()];
            let mut created = HashSet::new();
            let mut flipped = false;
            for (a, c) in keys {
                let (Some(&(t1, b)), Some(&(t2, d))) = (edges.get(&(a, c)), edges.get(&(c, a)))
                else {
                    continue;
                };
                let joined = edges.contains_key(&(b, d)) || created.contains(&(b.min(d), b.max(d)));
                if touched[t1] || touched[t2] || joined {
                    continue;
                }
                let [pa, pb, pc, pd] = [a, b, c, d].map(|k| points[k as usize]);
                if angle(&pa, &pb, &pc) + angle(&pc, &pd, &pa) <= std::f64::consts::PI + 1e-9 {
                    continue;
                }
                // (a, c, b) and (c, a, d) become (a, d, b) and (d, c, b).
                let (new1, new2) = ([a, d, b], [d, c, b]);
                if !(outward(&new1) && outward(&new2)) {
                    continue;
                }
                (tris[t1], tris[t2]) = (new1, new2);
                (touched[t1], touched[t2]) = (true, true);
                created.insert((b.min(d), b.max(d)));
                flipped = true;
            }
            if !flipped {
                break;
            }
        }
        self.local = tris;
        self.index();
    }

    /// Every triangle faces away from `centre` and no edge is longer than
    /// [`LONGEST_EDGE`] times its two radii, on the contact points.
    fn check_shape(
        &self,
        points: &[V],
        centre: &V,
        radii: &[f64],
        r_mean: f64,
    ) -> Result<(), GeometryError> {
        for (t, &[a, b, c]) in self.local.iter().enumerate() {
            let [pa, pb, pc] = [a, b, c].map(|k| points[k as usize]);
            let mid = (pa + pb + pc) / 3.0 - centre;
            if (pb - pa).cross(&(pc - pa)).dot(&mid) <= 0.0 {
                let [i, j, k] = self.triangles[t];
                return Err(GeometryError::Inconsistent(format!(
                    "the outer surface folds at elements {i}, {j}, {k}: the pressure needs a specimen star-shaped about its centre"
                )));
            }
            for (u, v) in [(a, b), (b, c), (c, a)] {
                let (i, j) = (self.vertices[u as usize], self.vertices[v as usize]);
                let span = (points[u as usize] - points[v as usize]).norm();
                let reach = (radii[i as usize] + radii[j as usize]).max(2.0 * r_mean);
                if span > LONGEST_EDGE * reach {
                    return Err(GeometryError::Inconsistent(format!(
                        "the outer surface bridges {span:.3e} m between elements {i} and {j} ({:.1} times their radii): the specimen is not convex at the scale of its elements, which the pressure needs",
                        span / reach
                    )));
                }
            }
        }
        Ok(())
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

    /// Each surface element's offset to the membrane (its radius, m), by slot.
    pub fn offsets(&self) -> &[f64] {
        &self.offsets
    }

    /// The membrane at `positions`: `m.x`, `m.nu`, `m.norm`, `m.y` per slot and the
    /// membrane triangles' area vectors in `m.area`.
    fn shape(&self, positions: &[V], m: &mut Membrane) {
        let nv = self.vertices.len();
        m.x.resize(nv, V::zeros());
        m.x.par_chunks_mut(PASS)
            .zip(self.vertices.par_chunks(PASS))
            .for_each(|(x, ids)| {
                for (x, &i) in x.iter_mut().zip(ids) {
                    *x = positions[i as usize];
                }
            });
        self.shape_of_centres(m);
    }

    /// [`shape`](Self::shape) from the centres already in `m.x`, by slot.
    fn shape_of_centres(&self, m: &mut Membrane) {
        let (nv, nt) = (self.vertices.len(), self.local.len());
        m.area.resize(nt, V::zeros());
        let areas = |area: &mut [V], points: &[V]| {
            area.par_chunks_mut(PASS)
                .zip(self.local.par_chunks(PASS))
                .for_each(|(a, t)| {
                    for (a, t) in a.iter_mut().zip(t) {
                        *a = area_vector(points, t);
                    }
                });
        };
        areas(&mut m.area, &m.x);
        m.nu.resize(nv, V::zeros());
        m.norm.resize(nv, 0.0);
        m.y.resize(nv, V::zeros());
        let area = &m.area;
        let x = &m.x;
        m.nu.par_chunks_mut(PASS)
            .zip(m.norm.par_chunks_mut(PASS))
            .zip(m.y.par_chunks_mut(PASS))
            .enumerate()
            .for_each(|(c, ((nu, norm), y))| {
                for (j, ((nu, norm), y)) in nu.iter_mut().zip(norm).zip(y).enumerate() {
                    let k = c * PASS + j;
                    let sum: V = self.around(k).iter().map(|&t| area[t as usize]).sum();
                    *norm = sum.norm();
                    *nu = sum / *norm;
                    *y = x[k] + *nu * self.offsets[k];
                }
            });
        areas(&mut m.area, &m.y);
    }

    /// The membrane's enclosed volume at the current positions (m^3): what the
    /// pressure's forces are the gradient of, and its work `-integral P dV`.
    pub fn membrane_volume(&self, positions: &[V]) -> f64 {
        let mut m = Membrane::default();
        self.shape(positions, &mut m);
        volume_of(&m.y, &self.local)
    }

    /// The specimen's volume at the current positions (m^3): the membrane's at
    /// rest times the relative change of the volume the same triangles enclose
    /// through the centres. The elements are rigid, so the membrane's own change
    /// leaves out the strain of the material between the outermost centres and
    /// the skin (an element's outer half moves with its centre): it would read a
    /// specimen stiffer by about `r / R` (5 % at 5 000 elements). The centres' is
    /// the material's strain.
    pub fn volume(&self, positions: &[V]) -> f64 {
        let x: Vec<V> = self
            .vertices
            .iter()
            .map(|&i| positions[i as usize])
            .collect();
        // The ratio first: at rest it is exactly 1.
        self.rest.0 * (volume_of(&x, &self.local) / self.rest.1)
    }

    /// The membrane's area at the current positions (m^2).
    pub fn area(&self, positions: &[V]) -> f64 {
        let mut m = Membrane::default();
        self.shape(positions, &mut m);
        m.area.iter().map(|a| a.norm()).sum()
    }

    /// Each surface element's share of the membrane at the current positions, by
    /// slot: a third of its triangles' area vectors (m^2, outward). They sum to
    /// zero (closed), their norms to at most the membrane's area (less where a
    /// vertex's triangles fold, at edges and corners); `-P` times it is the
    /// element's pressure force but for the small term of the normals turning.
    pub fn shares(&self, positions: &[V]) -> Vec<V> {
        let mut m = Membrane::default();
        self.shape(positions, &mut m);
        (0..self.vertices.len())
            .map(|k| {
                self.around(k)
                    .iter()
                    .map(|&t| m.area[t as usize])
                    .sum::<V>()
                    / 3.0
            })
            .collect()
    }

    /// Adds the forces of a pressure `pressure` (Pa, positive pushes inward) on the
    /// membrane at the current positions to `forces`, `-P dV/dx` (module
    /// documentation), and returns the enclosed volume. `m` is scratch kept between
    /// calls. Triangle and slot order, so the sums do not depend on the thread count.
    pub fn add_pressure_forces(
        &self,
        positions: &[V],
        pressure: f64,
        m: &mut Membrane,
        forces: &mut [V],
    ) -> f64 {
        self.shape(positions, m);
        let volume = volume_of(&m.y, &self.local);
        if pressure == 0.0 {
            return volume;
        }
        self.pressure_terms(pressure, m);
        for k in 0..self.vertices.len() {
            forces[self.vertices[k] as usize] -= (m.share[k] + m.pull[k]) * pressure;
        }
        volume
    }

    /// [`add_pressure_forces`](Self::add_pressure_forces) from the surface
    /// elements' centres alone, by slot (`centres[k]` that of `vertices[k]`): each
    /// slot's pressure force into `forces` (resized, `-P dV/dx`), and the enclosed
    /// volume. The same bits as the whole sample's: a rank of a decomposed run
    /// gathers the surface elements from every rank, runs the membrane, and adds
    /// its own elements' forces (`forces[k]`, added once to each).
    pub fn pressure_forces_by_slot(
        &self,
        centres: &[V],
        pressure: f64,
        m: &mut Membrane,
        forces: &mut Vec<V>,
    ) -> Result<f64, GeometryError> {
        let nv = self.vertices.len();
        if centres.len() != nv {
            return Err(GeometryError::Inconsistent(format!(
                "the membrane takes one centre per surface element: {nv} of them, {} centres given",
                centres.len()
            )));
        }
        m.x.clear();
        m.x.extend_from_slice(centres);
        self.shape_of_centres(m);
        let volume = volume_of(&m.y, &self.local);
        forces.clear();
        if pressure == 0.0 {
            forces.resize(nv, V::zeros());
            return Ok(volume);
        }
        self.pressure_terms(pressure, m);
        forces.extend((0..nv).map(|k| -((m.share[k] + m.pull[k]) * pressure)));
        Ok(volume)
    }

    /// `m.share` and `m.pull` per slot, after [`shape`](Self::shape): the
    /// membrane's gradient `dV/dx = G + pull` (module documentation).
    fn pressure_terms(&self, pressure: f64, m: &mut Membrane) {
        debug_assert!(pressure != 0.0);
        let nv = self.vertices.len();
        m.share.resize(nv, V::zeros());
        m.turn.resize(nv, V::zeros());
        m.pull.resize(nv, V::zeros());
        // G_k, and h_k = r_k (I - nu nu^T) G_k / |M_k| (M_k the summed area vectors
        // nu_k comes from): dV/dx = G + the offset's part, sum_k (d nu_k/dx)^T r_k G_k.
        let (area, nu, norm) = (&m.area, &m.nu, &m.norm);
        m.share
            .par_chunks_mut(PASS)
            .zip(m.turn.par_chunks_mut(PASS))
            .enumerate()
            .for_each(|(c, (share, turn))| {
                for (j, (g, h)) in share.iter_mut().zip(turn).enumerate() {
                    let k = c * PASS + j;
                    *g = self.around(k).iter().map(|&t| area[t as usize]).sum::<V>() / 3.0;
                    *h = (*g - nu[k] * nu[k].dot(g)) * (self.offsets[k] / norm[k]);
                }
            });
        // d(h . A_t)/dx_v = (x_next - x_prev) x h / 2 for each vertex v of a triangle
        // t of the centres, h summed over t's vertices (each has t in its M): per
        // triangle for its three corners, then gathered per vertex over its
        // triangles, so the sum's order is fixed.
        let (turn, x) = (&m.turn, &m.x);
        m.corner.resize(self.local.len(), [V::zeros(); 3]);
        m.corner
            .par_chunks_mut(PASS)
            .zip(self.local.par_chunks(PASS))
            .for_each(|(corner, tris)| {
                for (g, &[a, b, c]) in corner.iter_mut().zip(tris) {
                    let (a, b, c) = (a as usize, b as usize, c as usize);
                    let h = (turn[a] + turn[b] + turn[c]) * 0.5;
                    *g = [
                        (x[b] - x[c]).cross(&h),
                        (x[c] - x[a]).cross(&h),
                        (x[a] - x[b]).cross(&h),
                    ];
                }
            });
        let corner = &m.corner;
        m.pull
            .par_chunks_mut(PASS)
            .enumerate()
            .for_each(|(c, pull)| {
                for (j, p) in pull.iter_mut().enumerate() {
                    let k = (c * PASS + j) as u32;
                    *p = self
                        .around(k as usize)
                        .iter()
                        .map(|&t| {
                            let tri = &self.local[t as usize];
                            let at = if k == tri[0] {
                                0
                            } else if k == tri[1] {
                                1
                            } else {
                                2
                            };
                            corner[t as usize][at]
                        })
                        .sum();
                }
            });
    }
}

/// `sum (y_a . (y_b x y_c)) / 6` over the triangles.
/// Summed chunk by chunk of [`PASS`] triangles, then the chunks in order: the same
/// bits on any thread count.
fn volume_of(y: &[V], local: &[[u32; 3]]) -> f64 {
    let parts: Vec<f64> = local
        .par_chunks(PASS)
        .map(|t| {
            t.iter()
                .map(|&[a, b, c]| y[a as usize].dot(&y[b as usize].cross(&y[c as usize])))
                .sum::<f64>()
        })
        .collect();
    parts.iter().sum::<f64>() / 6.0
}

/// Vertices or triangles per parallel task of the membrane's passes: fixed, so the
/// results do not depend on the thread count.
const PASS: usize = 512;

/// The triangulation (in slots) of the contact points `points` with their outward
/// `normals`: each moved out along its normal by `offset`, seen from `centre`, and
/// triangulated on the unit sphere of directions (the convex hull of points on a
/// sphere is their Delaunay triangulation, and every point is one of its
/// vertices), oriented outward.
fn sphere_triangulation(
    points: &[V],
    normals: &[V],
    offset: f64,
    centre: &V,
    vertices: &[u32],
) -> Result<Vec<[u32; 3]>, GeometryError> {
    let dirs: Vec<V> = points
        .iter()
        .zip(normals)
        .map(|(p, n)| (p + n * offset - centre).normalize())
        .collect();
    let mut by_bits = std::collections::HashSet::with_capacity(dirs.len());
    for (k, p) in dirs.iter().enumerate() {
        if !by_bits.insert(p.map(f64::to_bits)) {
            return Err(GeometryError::Inconsistent(format!(
                "two surface elements (one is {}) are seen in the same direction from the specimen's centre",
                vertices[k]
            )));
        }
    }
    let triangles = convex_hull(&dirs).map_err(|e| match e {
        HullError::Inside(k) => GeometryError::Inconsistent(format!(
            "surface element {} is seen through its neighbours from the specimen's centre: the pressure needs a convex specimen",
            vertices[k]
        )),
        HullError::Flat => GeometryError::Inconsistent(
            "the triangulation of the outer surface failed: its elements are seen in one plane from the specimen's centre".into(),
        ),
    })?;
    Ok(triangles)
}

/// `(x2 - x1) x (x3 - x1) / 2`: area times outward unit normal.
#[inline]
fn area_vector(p: &[V], [a, b, c]: &[u32; 3]) -> V {
    let pa = p[*a as usize];
    (p[*b as usize] - pa).cross(&(p[*c as usize] - pa)) * 0.5
}

/// Two unit vectors across the unit vector `n`.
fn across(n: &V) -> (V, V) {
    let t = if n.x.abs() < 0.9 { V::x() } else { V::y() };
    let u = n.cross(&t).normalize();
    (u, n.cross(&u))
}

/// `count` directions spread evenly over the sphere (Fibonacci lattice).
fn fibonacci(count: usize) -> Vec<V> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / count as f64;
            let s = (1.0 - z * z).sqrt();
            let a = golden * k as f64;
            V::new(s * a.cos(), s * a.sin(), z)
        })
        .collect()
}

/// The bounding box of `points`.
fn bounds(points: &[V]) -> (V, V) {
    points.iter().fold(
        (V::repeat(f64::INFINITY), V::repeat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    )
}
