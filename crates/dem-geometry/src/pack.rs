//! Random polydisperse packing at a target volume fraction.
//!
//! Method: radii are fixed first (their total volume gives the target volume fraction
//! exactly); centres start uniformly at random inside the domain; the soft-sphere
//! overlap energy `E = 1/2 sum_pairs delta^2 + 1/2 sum_walls delta^2` is then minimised
//! with FIRE (Bitzek et al., PRL 97, 170201, 2006). Below the jamming fraction
//! (about 0.64-0.65 for chi = 0.25) the minimum has no overlap at all; above it, the
//! minimum is the packing with the smallest overlaps in the least-squares sense, which
//! is what a compaction (GranOO's "cooker") approximates dynamically. Overlaps store
//! no stress in the bonded model: a bond's rest length is its length at creation.
//!
//! Determinism: forces are gathered per element from a full neighbour list (no
//! scattered writes) and every global sum is taken over fixed chunks in a fixed order,
//! so the packing is bitwise the same for a seed on any number of threads.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::domain::Domain;
use crate::grid::{CHUNK, NeighborList};
use crate::{GeometryError, morton, radii};

/// Lowest and highest volume fractions the packer accepts. Above 0.74 (the densest
/// monodisperse packing) overlaps stop being small; below 0.5 the "packing" is a gas.
pub const VOLUME_FRACTION_RANGE: (f64, f64) = (0.5, 0.74);

/// The largest element diameter may be at most this fraction of the domain's smallest
/// extent: with fewer than four elements across, the domain is not a continuum.
pub const MAX_DIAMETER_OVER_EXTENT: f64 = 0.25;

/// Everything that defines a packing. Two runs with equal parameters give bitwise
/// equal packings.
#[derive(Clone, Debug, PartialEq)]
pub struct PackingParams {
    /// The shape to fill.
    pub domain: Domain,
    /// Number of elements.
    pub n: usize,
    /// Polydispersity: radii uniform on `[r_mean (1 - chi), r_mean (1 + chi)]`.
    pub chi: f64,
    /// Target volume fraction: total sphere volume over domain volume.
    pub volume_fraction: f64,
    /// The seed: same seed, same packing, bit for bit.
    pub seed: u64,
    /// FIRE stops when the root-mean-square net force on the elements, in units of
    /// (contact stiffness x mean radius), is below this. An RMS, not a maximum: the
    /// largest force of N elements grows with N at equal quality, so a maximum would
    /// make big packings pay for their size twice.
    pub force_tolerance: f64,
    /// FIRE gives up (and says so in [`PackingStats::converged`]) after this many steps.
    pub max_iterations: usize,
}

impl PackingParams {
    /// Defaults of the paper's samples: chi = 0.25, volume fraction 0.68.
    pub fn new(domain: Domain, n: usize) -> Self {
        PackingParams {
            domain,
            n,
            chi: 0.25,
            volume_fraction: 0.68,
            seed: 1,
            force_tolerance: 2e-4,
            max_iterations: 100_000,
        }
    }

    /// Mean radius parameter that gives the target volume fraction for `n` elements.
    pub fn mean_radius(&self) -> f64 {
        let per_element = self.volume_fraction * self.domain.volume() / self.n as f64;
        (per_element / (4.0 / 3.0 * std::f64::consts::PI * radii::mean_cube_factor(self.chi)))
            .cbrt()
    }

    /// Peak bytes a packing of `n` elements and its bonds takes: 800 per element.
    /// Measured as the peak resident size of `dem pack` (packing, bonds, checks,
    /// file): 39.6 MB at 50 000 elements, 147.2 MB at 200 000, so 717 bytes per
    /// element above 3.8 MB (docs/performance.md); rounded up for the coordination
    /// and the neighbour lists of denser packings.
    pub fn memory_estimate(&self) -> usize {
        self.n.saturating_mul(800)
    }

    /// Checks every parameter, naming the first one that is out of range.
    pub fn validate(&self) -> Result<(), GeometryError> {
        self.domain.validate()?;
        radii::validate_chi(self.chi)?;
        let (lo, hi) = VOLUME_FRACTION_RANGE;
        if !(self.volume_fraction.is_finite()
            && self.volume_fraction >= lo
            && self.volume_fraction <= hi)
        {
            return Err(GeometryError::invalid(
                "volume_fraction",
                self.volume_fraction,
                format!(
                    "{lo} <= volume_fraction <= {hi} (0.63 is the floor for a continuum, 0.68 the default)"
                ),
            ));
        }
        if self.n < 2 || self.n > u32::MAX as usize {
            return Err(GeometryError::invalid(
                "n",
                self.n,
                format!("2 <= n <= {}", u32::MAX),
            ));
        }
        let d_max = 2.0 * self.mean_radius() * (1.0 + self.chi);
        let extent = self.domain.min_extent();
        if d_max > MAX_DIAMETER_OVER_EXTENT * extent {
            // Smallest n that passes, from d_max ~ n^(-1/3).
            let need =
                (self.n as f64 * (d_max / (MAX_DIAMETER_OVER_EXTENT * extent)).powi(3)).ceil();
            return Err(GeometryError::invalid(
                "n",
                self.n,
                format!(
                    "at least {need} elements for this domain: the largest diameter ({d_max:.3e} m) must be \
                     at most {MAX_DIAMETER_OVER_EXTENT} of the smallest extent ({extent:.3e} m)"
                ),
            ));
        }
        if !(self.force_tolerance.is_finite() && self.force_tolerance > 0.0) {
            return Err(GeometryError::invalid(
                "force_tolerance",
                self.force_tolerance,
                "a finite value > 0",
            ));
        }
        if self.max_iterations == 0 {
            return Err(GeometryError::invalid("max_iterations", 0, "at least 1"));
        }
        Ok(())
    }
}

/// How the minimisation went.
#[derive(Clone, Debug, PartialEq)]
pub struct PackingStats {
    /// Compaction iterations taken.
    pub iterations: usize,
    /// RMS net force at the end, units of (contact stiffness x mean radius).
    pub residual_force: f64,
    /// Largest net force on one element at the end, same units.
    pub max_residual_force: f64,
    /// Whether the residual force went below the tolerance.
    pub converged: bool,
    /// How often the neighbour lists were rebuilt.
    pub neighbor_rebuilds: usize,
}

/// A packed domain: elements sorted along a Z-order curve for locality.
#[derive(Clone, Debug)]
pub struct Packing {
    /// What was asked.
    pub params: PackingParams,
    /// Mean radius parameter `r_mean` of the radius distribution (m).
    pub r_mean: f64,
    /// Element centres (m).
    pub positions: Vec<Vector3<f64>>,
    /// Element radii (m).
    pub radii: Vec<f64>,
    /// `true` for boundary elements (see [`boundary_flags`]).
    pub boundary: Vec<bool>,
    /// How the compaction went.
    pub stats: PackingStats,
}

/// Boundary elements: centre within one mean diameter (`2 r_mean`) of the domain
/// surface (model.md section 1). The others are interior.
pub fn boundary_flags(domain: &Domain, positions: &[Vector3<f64>], r_mean: f64) -> Vec<bool> {
    positions
        .par_iter()
        .map(|p| domain.depth(p) < 2.0 * r_mean)
        .collect()
}

/// Neighbour-list skin, in mean radii: rebuilt when an element moved half of it.
const SKIN: f64 = 0.4;
/// A sphere within this distance (mean radii) of a wall leans on it.
const WALL_SLACK: f64 = 1e-9;
// FIRE parameters (Bitzek et al. 2006, their recommended values), in reduced units
// where the contact stiffness, the element mass and the mean radius are 1.
const DT_START: f64 = 0.05;
const DT_MAX: f64 = 0.25;
const N_DELAY: usize = 5;
const F_INC: f64 = 1.1;
const F_DEC: f64 = 0.5;
const ALPHA_START: f64 = 0.1;
const F_ALPHA: f64 = 0.99;

/// Packs `params.n` spheres into `params.domain`. See the module documentation.
pub fn pack(params: &PackingParams) -> Result<Packing, GeometryError> {
    pack_observed(params, |_| {}, || true)
}

/// Iterations between two calls of the observer of [`pack_observed`].
pub const OBSERVE_EVERY: usize = 100;

/// [`pack`], calling `observe` with the running statistics every
/// [`OBSERVE_EVERY`] iterations (for progress display; it cannot change the result)
/// and `go_on` before every iteration: when it answers `false` (a Ctrl-C) the
/// packing stops with [`GeometryError::Interrupted`] within one iteration.
// Long: the packing's minimisation loop with its stop tests; split, its state would be passed around in pieces.
pub fn pack_observed(
    params: &PackingParams,
    mut observe: impl FnMut(&PackingStats),
    go_on: impl Fn() -> bool,
) -> Result<Packing, GeometryError> {
    params.validate()?;
    let n = params.n;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    // Radii in units of r_mean, in [1 - chi, 1 + chi]; r_mean is then set from this
    // very sample so that the volume fraction is exact (to round-off) and every
    // radius stays within the promised bounds. Stratification keeps it within
    // O(n^-3/2) of the expectation `params.mean_radius()`.
    let mut radii = radii::stratified_uniform(n, params.chi, &mut rng);
    let cube_sum: f64 = radii.iter().map(|r| r * r * r).sum();
    let r_mean = (params.volume_fraction * params.domain.volume()
        / (4.0 / 3.0 * std::f64::consts::PI * cube_sum))
        .cbrt();
    // Reduced units: lengths in mean radii.
    let domain = params.domain.scaled(1.0 / r_mean);

    let mut x = Vec::with_capacity(n);
    for (k, &r) in radii.iter().enumerate() {
        if k % OBSERVE_EVERY == 0 && !go_on() {
            return Err(GeometryError::Interrupted);
        }
        x.push(random_point(&domain.shrunk(r), &mut rng)?);
    }
    let half = domain.half_extents();
    let (lo, hi) = (-half, half);
    permute_z_order(&mut x, &mut radii, &lo, 2.0 * half.max());

    let mut v = vec![Vector3::zeros(); n];
    let mut f = vec![Vector3::zeros(); n];
    let mut x_ref = x.clone();
    let mut nl = NeighborList::build(&x, &radii, SKIN, lo, hi);
    let mut stats = PackingStats {
        iterations: 0,
        residual_force: f64::INFINITY,
        max_residual_force: f64::INFINITY,
        converged: false,
        neighbor_rebuilds: 1,
    };
    let (mut dt, mut alpha, mut n_pos) = (DT_START, ALPHA_START, 0usize);
    for it in 0..params.max_iterations {
        if !go_on() {
            return Err(GeometryError::Interrupted);
        }
        let sums = forces(&domain, &x, &radii, &nl, &v, &mut f);
        stats.iterations = it;
        stats.residual_force = (sums.f2 / n as f64).sqrt();
        stats.max_residual_force = sums.max_f2.sqrt();
        if stats.residual_force < params.force_tolerance {
            stats.converged = true;
            break;
        }
        if it % OBSERVE_EVERY == 0 {
            observe(&stats);
        }
        let mix = if sums.power > 0.0 {
            n_pos += 1;
            if n_pos > N_DELAY {
                dt = (dt * F_INC).min(DT_MAX);
                alpha *= F_ALPHA;
            }
            Some(alpha * (sums.v2 / sums.f2.max(f64::MIN_POSITIVE)).sqrt())
        } else {
            n_pos = 0;
            dt *= F_DEC;
            alpha = ALPHA_START;
            None
        };
        // The two largest displacements since the last list: the list stays valid
        // while no pair can have closed the skin, d_1 + d_2 < skin.
        let (d1, d2) = x
            .par_chunks_mut(CHUNK)
            .zip(v.par_chunks_mut(CHUNK))
            .zip(f.par_chunks(CHUNK))
            .zip(x_ref.par_chunks(CHUNK))
            .enumerate()
            .map(|(c, (((x, v), f), x0))| {
                let mut top = (0.0f64, 0.0f64);
                for i in 0..x.len() {
                    v[i] = match mix {
                        Some(beta) => (1.0 - alpha) * v[i] + beta * f[i],
                        None => Vector3::zeros(),
                    };
                    v[i] += dt * f[i];
                    x[i] += dt * v[i];
                    domain.constrain(&mut x[i], &mut v[i], radii[c * CHUNK + i]);
                    top = top_two(top, ((x[i] - x0[i]).norm(), 0.0));
                }
                top
            })
            .reduce(|| (0.0, 0.0), top_two);
        if d1 + d2 > SKIN {
            nl = NeighborList::build(&x, &radii, SKIN, lo, hi);
            x_ref.copy_from_slice(&x);
            stats.neighbor_rebuilds += 1;
        }
    }
    permute_z_order(&mut x, &mut radii, &lo, 2.0 * half.max());
    let positions: Vec<Vector3<f64>> = x.iter().map(|p| p * r_mean).collect();
    let radii: Vec<f64> = radii.iter().map(|r| r * r_mean).collect();
    let boundary = boundary_flags(&params.domain, &positions, r_mean);
    Ok(Packing {
        params: params.clone(),
        r_mean,
        positions,
        radii,
        boundary,
        stats,
    })
}

/// The two largest of two (largest, second largest) pairs; exact in any order.
fn top_two(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    if a.0 >= b.0 {
        (a.0, a.1.max(b.0))
    } else {
        (b.0, b.1.max(a.0))
    }
}

/// Draws of [`random_point`] before it gives up. A validated domain keeps at least
/// half of its bounding box after shrinking by a radius (a sphere keeps pi/6 of
/// it: the chance that all draws miss is below 1e-300); the bound only makes the
/// loop end whatever it is given.
const MAX_DRAWS: usize = 1000;

/// Uniform point inside `domain` (rejection from the bounding box).
fn random_point(domain: &Domain, rng: &mut impl Rng) -> Result<Vector3<f64>, GeometryError> {
    let h = domain.half_extents();
    for _ in 0..MAX_DRAWS {
        let p = Vector3::new(
            h.x * (2.0 * rng.random::<f64>() - 1.0),
            h.y * (2.0 * rng.random::<f64>() - 1.0),
            h.z * (2.0 * rng.random::<f64>() - 1.0),
        );
        if domain.contains(&p) {
            return Ok(p);
        }
    }
    Err(GeometryError::Inconsistent(format!(
        "no point inside the {} domain (half extents {h:?} mean radii) in {MAX_DRAWS} draws",
        domain.kind()
    )))
}

fn permute_z_order(x: &mut Vec<Vector3<f64>>, r: &mut Vec<f64>, lo: &Vector3<f64>, size: f64) {
    let order = morton::order(x, lo, size);
    *x = order.iter().map(|&i| x[i as usize]).collect();
    *r = order.iter().map(|&i| r[i as usize]).collect();
}

struct Sums {
    power: f64,
    f2: f64,
    v2: f64,
    max_f2: f64,
}

/// Overlap forces (stiffness 1) on every element, and the sums FIRE needs, each
/// summed chunk by chunk in a fixed order.
fn forces(
    domain: &Domain,
    x: &[Vector3<f64>],
    radii: &[f64],
    nl: &NeighborList,
    v: &[Vector3<f64>],
    f: &mut [Vector3<f64>],
) -> Sums {
    let partial: Vec<Sums> = f
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, fc)| {
            let mut s = Sums {
                power: 0.0,
                f2: 0.0,
                v2: 0.0,
                max_f2: 0.0,
            };
            for (k, fi) in fc.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                let (p, r) = (x[i], radii[i]);
                let mut acc = Vector3::zeros();
                for &j in nl.of(i) {
                    // Branch-free: about a third of the listed pairs do not touch,
                    // and a mispredicted branch costs more than the arithmetic.
                    let d = p - x[j as usize];
                    let dist = d.norm_squared().sqrt().max(f64::MIN_POSITIVE);
                    let overlap = (r + radii[j as usize] - dist).max(0.0);
                    acc += d * (overlap / dist);
                }
                // Walls are hard: they take whatever pushes outward.
                domain.wall_reaction(&p, r, WALL_SLACK, &mut acc);
                *fi = acc;
                s.power += acc.dot(&v[i]);
                let a2 = acc.norm_squared();
                s.f2 += a2;
                s.v2 += v[i].norm_squared();
                s.max_f2 = s.max_f2.max(a2);
            }
            s
        })
        .collect();
    partial.into_iter().fold(
        Sums {
            power: 0.0,
            f2: 0.0,
            v2: 0.0,
            max_f2: 0.0,
        },
        |a, b| Sums {
            power: a.power + b.power,
            f2: a.f2 + b.f2,
            v2: a.v2 + b.v2,
            max_f2: a.max_f2.max(b.max_f2),
        },
    )
}
