//! Homogeneity and isotropy of a discrete domain, each measure with a documented
//! pass/fail threshold (docs/packing.md gives the reasoning and measured values).
//!
//! The checks are computed from the elements and bonds alone, so they judge any
//! packing, ours or one loaded from elsewhere.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rayon::prelude::*;

use crate::bonds::Bonds;
use crate::domain::Domain;
use crate::grid::{CHUNK, CellGrid};
use crate::stats::{ball_intersection_volume, chi_square_p_value, ks_uniform};
use crate::{GeometryError, pack};

/// The volume fraction below which the domain is not a continuum (model.md 1).
pub const MIN_VOLUME_FRACTION: f64 = 0.63;
/// Allowed distance of the global volume fraction from its target.
pub const VOLUME_FRACTION_TOLERANCE: f64 = 0.005;
/// Radial shells below the wall layer (sphere) may differ from their mean, the bulk
/// volume fraction, by this much. Measured: 0.005-0.015 (docs/packing.md).
pub const RADIAL_TOLERANCE: f64 = 0.03;
/// The central shells are merged until they hold this many mean element volumes, so
/// that a shell's fraction is not dominated by counting noise.
pub const MIN_SHELL_ELEMENTS: f64 = 100.0;
/// Sampling balls of this many mean radii measure the local volume fraction.
pub const SUBVOLUME_RADIUS: f64 = 5.0;
/// Allowed coefficient of variation of the local volume fraction over sampling balls.
/// Measured: 0.004-0.008 (docs/packing.md).
pub const SUBVOLUME_MAX_CV: f64 = 0.02;
/// The mean coordination must lie within this of its target (the 0.1).
pub const COORDINATION_TOLERANCE: f64 = 0.1;
/// The model's floor on mean coordination.
pub const MIN_COORDINATION: f64 = 6.0;
/// At most this fraction of elements may have fewer than 3 bonds (none may have 0).
pub const MAX_FRACTION_BELOW_THREE: f64 = 0.001;
/// Fabric anisotropy limit: a systematic part plus four standard deviations of the
/// statistical value for independent directions (`E[a^2] = 1 / N_b`).
pub const ANISOTROPY_SYSTEMATIC: f64 = 0.02;
/// Systematic part of the allowed RMS relative deviation of the bond-direction
/// density from uniform, `D = sqrt(max(chi2 - dof, 0) / N_b)` (counting noise
/// removed). The limit is `sqrt(D_sys^2 + 4 sqrt(2 dof) / N_b)`: the systematic part
/// plus four standard deviations of chi-square under uniformity. An effect size, not
/// a p-value: with 10^5 bonds a chi-square test detects a 2 % modulation that changes
/// no elastic modulus measurably, and flat walls always leave one (the layering they
/// induce reaches 4-5 diameters in). Measured: sphere 0.002-0.013 (20 000 elements),
/// box and cylinder 0.02-0.04 (10 000) (docs/packing.md).
pub const DIRECTION_SYSTEMATIC: f64 = 0.04;
/// KS p-value below which radii do not follow the requested uniform law.
pub const MIN_RADIUS_P_VALUE: f64 = 1e-3;

/// A limit a measured value must respect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Limit {
    /// At least this.
    AtLeast(f64),
    /// At most this.
    AtMost(f64),
    /// Within these bounds.
    Between(f64, f64),
}

impl Limit {
    /// Whether `v` satisfies the limit.
    pub fn holds(&self, v: f64) -> bool {
        match *self {
            Limit::AtLeast(a) => v >= a,
            Limit::AtMost(b) => v <= b,
            Limit::Between(a, b) => v >= a && v <= b,
        }
    }
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Limit::AtLeast(a) => write!(f, ">= {a:.4}"),
            Limit::AtMost(b) => write!(f, "<= {b:.4}"),
            Limit::Between(a, b) => write!(f, "in [{a:.4}, {b:.4}]"),
        }
    }
}

/// One pass/fail check.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// The check's name, as `dem inspect` prints it.
    pub name: &'static str,
    /// What was measured.
    pub value: f64,
    /// What it must satisfy.
    pub limit: Limit,
    /// Whether it does.
    pub passed: bool,
    /// What it measures, in words.
    pub description: &'static str,
}

fn check(name: &'static str, value: f64, limit: Limit, description: &'static str) -> Check {
    Check {
        name,
        value,
        limit,
        passed: limit.holds(value),
        description,
    }
}

/// What the domain was asked to be; the checks compare against it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Targets {
    /// Mean radius asked for (m).
    pub r_mean: f64,
    /// Polydispersity asked for.
    pub chi: f64,
    /// Volume fraction asked for.
    pub volume_fraction: f64,
    /// Mean coordination asked for.
    pub coordination: f64,
    /// Over which elements it is the mean.
    pub coordination_scope: crate::CoordinationScope,
}

/// Local volume fraction in one radial shell `[inner, outer]` of a spherical domain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shell {
    /// Inner radius of the probe shell (m).
    pub inner: f64,
    /// Outer radius (m).
    pub outer: f64,
    /// Volume fraction inside it.
    pub volume_fraction: f64,
}

/// Summary of a set of values.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Spread {
    /// How many values.
    pub count: usize,
    /// Their mean.
    pub mean: f64,
    /// Their standard deviation.
    pub std: f64,
    /// The smallest.
    pub min: f64,
    /// The largest.
    pub max: f64,
}

impl Spread {
    /// The spread of `v`.
    pub fn of(v: &[f64]) -> Spread {
        if v.is_empty() {
            return Spread::default();
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        Spread {
            count: v.len(),
            mean,
            std: var.sqrt(),
            min: v.iter().cloned().fold(f64::INFINITY, f64::min),
            max: v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// Overlaps between elements, as fractions of the mean radius.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Overlaps {
    /// Number of overlapping pairs.
    pub pairs: usize,
    /// Mean and largest overlap `(r_i + r_j - d) / r_mean` over overlapping pairs.
    pub mean: f64,
    /// The largest overlap over the mean radius.
    pub max: f64,
    /// For each element, its largest overlap (0 when it touches nobody).
    pub per_element: Vec<f64>,
}

/// Equal-area histogram of bond directions on the upper hemisphere (`n` and `-n` are
/// the same bond): `bands` bands of equal height in `z` (equal area, Archimedes) by
/// `sectors` equal sectors in azimuth.
#[derive(Clone, Debug, PartialEq)]
pub struct DirectionHistogram {
    /// Latitude bands of the equal-area histogram.
    pub bands: usize,
    /// Sectors per band.
    pub sectors: usize,
    /// Row-major `[band][sector]`, band 0 at the equator.
    pub counts: Vec<u64>,
    /// Pearson's chi-square of the counts against a uniform distribution.
    pub chi_square: f64,
    /// Its degrees of freedom.
    pub dof: usize,
    /// Its p-value.
    pub p_value: f64,
    /// RMS relative deviation of the bin densities from uniform, counting noise
    /// removed: `sqrt(max(chi_square - dof, 0) / N)`.
    pub deviation: f64,
}

/// Everything `dem inspect` reports.
#[derive(Clone, Debug)]
pub struct QualityReport {
    /// Element count.
    pub n: usize,
    /// Bond count.
    pub n_bonds: usize,
    /// Boundary element count.
    pub n_boundary: usize,
    /// Volume fraction of the spheres in the domain.
    pub volume_fraction: f64,
    /// Sphere domains only, from the surface inwards, shells one mean diameter wide
    /// (the central ones merged, see [`MIN_SHELL_ELEMENTS`]).
    pub radial_profile: Vec<Shell>,
    /// Volume fraction below the wall layer (all shells but the outermost).
    pub bulk_volume_fraction: Option<f64>,
    /// Local volume fraction in balls of `SUBVOLUME_RADIUS` mean radii inside the domain.
    pub subvolumes: Spread,
    /// Mean bonds per element.
    pub coordination_mean: f64,
    /// `coordination_histogram[k]` = number of elements with `k` bonds.
    pub coordination_histogram: Vec<u64>,
    /// Elements with fewer than three bonds.
    pub below_three: usize,
    /// Elements with no bond.
    pub isolated: usize,
    /// The fabric tensor `(1/N_b) sum n (x) n` (isotropic: `I/3`).
    pub fabric: Matrix3<f64>,
    /// Its eigenvalues, ascending.
    pub fabric_eigenvalues: [f64; 3],
    /// `sqrt(3/2) |F - I/3|`: 0 isotropic, 1 all bonds parallel; all bonds.
    pub anisotropy: f64,
    /// The same over interior bonds (both ends interior), which the check judges.
    pub interior_anisotropy: f64,
    /// Bonds with both ends interior.
    pub interior_bonds: usize,
    /// The equal-area histogram of bond directions.
    pub directions: DirectionHistogram,
    /// The spread of the radii.
    pub radius: Spread,
    /// Kolmogorov-Smirnov distance of the radii from the uniform law asked for.
    pub radius_ks: f64,
    /// Its p-value.
    pub radius_p_value: f64,
    /// Overlaps of bonded spheres.
    pub overlaps: Overlaps,
    /// Largest protrusion of a sphere out of the domain, in mean radii (<= 0 inside).
    pub max_protrusion: f64,
    /// Every check, with its verdict.
    pub checks: Vec<Check>,
}

impl QualityReport {
    /// Whether every check passed.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.passed)
    }
}

/// Computes every measure and check of a domain.
// Long: one check after another, each with its threshold and message beside it: the report's order.
pub fn inspect(
    domain: &Domain,
    positions: &[Vector3<f64>],
    radii: &[f64],
    boundary: &[bool],
    bonds: &Bonds,
    targets: &Targets,
) -> Result<QualityReport, GeometryError> {
    let n = positions.len();
    if radii.len() != n || boundary.len() != n {
        return Err(GeometryError::Inconsistent(format!(
            "{n} positions, {} radii, {} boundary flags",
            radii.len(),
            boundary.len()
        )));
    }
    if n == 0 {
        return Err(GeometryError::Inconsistent("no elements".into()));
    }
    crate::validate_elements(positions, radii)?;
    domain.validate()?;
    bonds.validate(n)?;
    if !(targets.r_mean.is_finite() && targets.r_mean > 0.0) {
        return Err(GeometryError::invalid(
            "r_mean",
            targets.r_mean,
            "a finite mean radius > 0 (m)",
        ));
    }
    let r_mean = targets.r_mean;
    let grid_lo = -domain.half_extents() - Vector3::repeat(r_mean);
    let grid_hi = domain.half_extents() + Vector3::repeat(r_mean);
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let grid = CellGrid::build(positions, grid_lo, grid_hi, 2.0 * r_max);

    let sphere_volume: f64 = radii
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let volume_fraction = sphere_volume / domain.volume();
    let mean_element_volume = sphere_volume / n as f64;
    let radial_profile =
        radial_profile(domain, positions, radii, 2.0 * r_mean, mean_element_volume);
    let subvolumes =
        subvolume_fractions(domain, positions, radii, &grid, SUBVOLUME_RADIUS * r_mean);

    let coord = bonds.coordination(n);
    let zmax = coord.iter().cloned().max().unwrap_or(0) as usize;
    let mut coordination_histogram = vec![0u64; zmax + 1];
    coord
        .iter()
        .for_each(|&c| coordination_histogram[c as usize] += 1);
    let coordination_mean = 2.0 * bonds.len() as f64 / n as f64;
    // The mean the target is set over (the interior's when asked so).
    let scoped_mean = match targets.coordination_scope {
        crate::CoordinationScope::Sample => coordination_mean,
        crate::CoordinationScope::Interior => {
            let (sum, count) = coord
                .iter()
                .zip(boundary)
                .filter(|(_, b)| !**b)
                .fold((0u64, 0u64), |(s, k), (&c, _)| (s + c as u64, k + 1));
            if count == 0 {
                0.0
            } else {
                sum as f64 / count as f64
            }
        }
    };
    let below_three = coord.iter().filter(|&&c| c < 3).count();
    let isolated = coordination_histogram[0] as usize;

    let dirs: Vec<Vector3<f64>> = bonds
        .pairs
        .par_iter()
        .map(|&[i, j]| (positions[j as usize] - positions[i as usize]).normalize())
        .collect();
    let interior: Vec<Vector3<f64>> = bonds
        .pairs
        .iter()
        .zip(&dirs)
        .filter(|(p, _)| !boundary[p[0] as usize] && !boundary[p[1] as usize])
        .map(|(_, d)| *d)
        .collect();
    let fabric = fabric_tensor(&dirs);
    let eig = SymmetricEigen::new(fabric).eigenvalues;
    let mut fabric_eigenvalues = [eig[0], eig[1], eig[2]];
    fabric_eigenvalues.sort_by(f64::total_cmp);
    let anisotropy = anisotropy_of(&fabric);
    let interior_anisotropy = anisotropy_of(&fabric_tensor(&interior));
    let directions = direction_histogram(&interior);

    let radius = Spread::of(radii);
    let (lo, hi) = (r_mean * (1.0 - targets.chi), r_mean * (1.0 + targets.chi));
    let (radius_ks, radius_p_value) = ks_uniform(radii, lo, hi);
    let overlaps = overlaps(positions, radii, &grid, r_mean);
    let max_protrusion = positions
        .par_iter()
        .zip(radii.par_iter())
        .map(|(p, r)| (r - domain.depth(p)) / r_mean)
        .reduce(|| f64::NEG_INFINITY, f64::max);

    let mut checks = vec![
        check(
            "volume_fraction_floor",
            volume_fraction,
            Limit::AtLeast(MIN_VOLUME_FRACTION),
            "global volume fraction (sphere volume / domain volume)",
        ),
        check(
            "volume_fraction_target",
            volume_fraction - targets.volume_fraction,
            Limit::Between(-VOLUME_FRACTION_TOLERANCE, VOLUME_FRACTION_TOLERANCE),
            "global volume fraction minus its target",
        ),
    ];
    let bulk_volume_fraction = bulk_fraction(&radial_profile);
    if let Some(bulk) = bulk_volume_fraction {
        let worst = radial_profile
            .iter()
            .skip(1)
            .map(|s| (s.volume_fraction - bulk).abs())
            .fold(0.0, f64::max);
        checks.push(check(
            "radial_profile",
            worst,
            Limit::AtMost(RADIAL_TOLERANCE),
            "largest |shell - bulk| volume fraction over the shells below the wall layer",
        ));
    }
    if subvolumes.count >= 2 {
        checks.push(check(
            "subvolume_spread",
            subvolumes.std / subvolumes.mean,
            Limit::AtMost(SUBVOLUME_MAX_CV),
            "coefficient of variation of the local volume fraction",
        ));
    }
    checks.extend([
        check(
            "coordination_target",
            scoped_mean - targets.coordination,
            Limit::Between(-COORDINATION_TOLERANCE, COORDINATION_TOLERANCE),
            match targets.coordination_scope {
                crate::CoordinationScope::Sample => "mean coordination minus its target",
                crate::CoordinationScope::Interior => {
                    "mean coordination of the interior elements minus its target"
                }
            },
        ),
        check(
            "coordination_floor",
            coordination_mean,
            Limit::AtLeast(MIN_COORDINATION),
            "mean coordination (bonds per element)",
        ),
        check(
            "isolated_elements",
            isolated as f64,
            Limit::AtMost(0.0),
            "elements without any bond",
        ),
        check(
            "below_three_bonds",
            below_three as f64 / n as f64,
            Limit::AtMost(MAX_FRACTION_BELOW_THREE),
            "fraction of elements with fewer than 3 bonds",
        ),
    ]);
    if !interior.is_empty() {
        checks.push(check(
            "fabric_anisotropy",
            interior_anisotropy,
            Limit::AtMost(ANISOTROPY_SYSTEMATIC + 4.0 / (interior.len() as f64).sqrt()),
            "sqrt(3/2)|F - I/3| over interior bonds",
        ));
        checks.push(check(
            "direction_uniformity",
            directions.deviation,
            Limit::AtMost(
                (DIRECTION_SYSTEMATIC.powi(2)
                    + 4.0 * (2.0 * directions.dof as f64).sqrt() / interior.len() as f64)
                    .sqrt(),
            ),
            "RMS deviation of interior bond-direction density from uniform, noise removed",
        ));
    }
    checks.extend([
        check(
            "radius_distribution",
            radius_p_value,
            Limit::AtLeast(MIN_RADIUS_P_VALUE),
            "Kolmogorov-Smirnov p-value against uniform [r(1-chi), r(1+chi)]",
        ),
        check(
            "radius_bounds",
            (radius.min - lo).min(hi - radius.max) / r_mean,
            Limit::AtLeast(-1e-9),
            "distance of the extreme radii inside the requested bounds (mean radii)",
        ),
        check(
            "inside_domain",
            max_protrusion,
            Limit::AtMost(1e-9),
            "largest protrusion of a sphere out of the domain (mean radii)",
        ),
    ]);
    Ok(QualityReport {
        n,
        n_bonds: bonds.len(),
        n_boundary: boundary.iter().filter(|&&b| b).count(),
        volume_fraction,
        radial_profile,
        bulk_volume_fraction,
        subvolumes,
        coordination_mean,
        coordination_histogram,
        below_three,
        isolated,
        fabric,
        fabric_eigenvalues,
        anisotropy,
        interior_anisotropy,
        interior_bonds: interior.len(),
        directions,
        radius,
        radius_ks,
        radius_p_value,
        overlaps,
        max_protrusion,
        checks,
    })
}

/// Targets of a packing made by [`pack::pack`] with these bond settings.
pub fn targets_of(p: &pack::Packing, bonds: &crate::BondParams) -> Targets {
    Targets {
        r_mean: p.r_mean,
        chi: p.params.chi,
        volume_fraction: p.params.volume_fraction,
        coordination: bonds.coordination,
        coordination_scope: bonds.scope,
    }
}

/// `F = (1/N_b) sum n (x) n`.
pub fn fabric_tensor(dirs: &[Vector3<f64>]) -> Matrix3<f64> {
    if dirs.is_empty() {
        return Matrix3::zeros();
    }
    let sum = dirs
        .par_chunks(CHUNK)
        .map(|c| {
            c.iter()
                .fold(Matrix3::zeros(), |m, d| m + d * d.transpose())
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold(Matrix3::zeros(), |a, b| a + b);
    sum / dirs.len() as f64
}

/// `sqrt(3/2) |F - I/3|_F`: 0 for isotropy, 1 when all bonds are parallel.
pub fn anisotropy_of(f: &Matrix3<f64>) -> f64 {
    let dev = f - Matrix3::identity() * (f.trace() / 3.0);
    (1.5 * dev.norm_squared()).sqrt()
}

/// Bins directions in an equal-area grid of the upper hemisphere and tests them
/// against uniform. The grid has about 50 expected counts per bin, 2 to 8 bands.
pub fn direction_histogram(dirs: &[Vector3<f64>]) -> DirectionHistogram {
    let bands = ((dirs.len() as f64 / 100.0).sqrt().floor() as usize).clamp(2, 8);
    let sectors = 2 * bands;
    let mut counts = vec![0u64; bands * sectors];
    for d in dirs {
        let d = if d.z < 0.0 { -d } else { *d };
        let b = ((d.z * bands as f64) as usize).min(bands - 1);
        let phi = d.y.atan2(d.x) + std::f64::consts::PI;
        let s = ((phi / (2.0 * std::f64::consts::PI) * sectors as f64) as usize).min(sectors - 1);
        counts[b * sectors + s] += 1;
    }
    let expected = dirs.len() as f64 / counts.len() as f64;
    let chi_square = if expected > 0.0 {
        counts
            .iter()
            .map(|&c| (c as f64 - expected).powi(2) / expected)
            .sum()
    } else {
        0.0
    };
    let dof = counts.len() - 1;
    let deviation = if dirs.is_empty() {
        0.0
    } else {
        ((chi_square - dof as f64).max(0.0) / dirs.len() as f64).sqrt()
    };
    DirectionHistogram {
        bands,
        sectors,
        counts,
        chi_square,
        dof,
        deviation,
        p_value: if expected > 0.0 {
            chi_square_p_value(chi_square, dof)
        } else {
            f64::NAN
        },
    }
}

/// Exact volume fraction in spherical shells of width `width`, from the surface in;
/// the central shells are merged so that each holds `MIN_SHELL_ELEMENTS` elements.
fn radial_profile(
    domain: &Domain,
    positions: &[Vector3<f64>],
    radii: &[f64],
    width: f64,
    element_volume: f64,
) -> Vec<Shell> {
    let Domain::Sphere { diameter } = *domain else {
        return Vec::new();
    };
    let big = diameter / 2.0;
    let ball = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let min_volume = MIN_SHELL_ELEMENTS * element_volume;
    // Edges from the surface inwards; what is left at the centre when it is too
    // small for a shell of its own joins the last shell.
    let mut edges = vec![big];
    loop {
        let outer = *edges.last().unwrap_or(&big);
        let inner = (outer - width).max(0.0);
        if inner <= 0.0 || ball(inner) < min_volume {
            edges.push(0.0);
            break;
        }
        edges.push(inner);
    }
    while edges.len() > 2 {
        let k = edges.len() - 2;
        if ball(edges[k]) - ball(edges[k + 1]) >= min_volume {
            break;
        }
        edges.remove(k);
    }
    let count = edges.len() - 1;
    let mut solid = vec![0.0; count];
    for (p, &r) in positions.iter().zip(radii) {
        let d = p.norm();
        for (k, s) in solid.iter_mut().enumerate() {
            let (outer, inner) = (edges[k], edges[k + 1]);
            if d - r > outer || d + r < inner {
                continue;
            }
            let inside = |rad: f64| {
                if rad <= 0.0 {
                    0.0
                } else {
                    ball_intersection_volume(rad, r, d)
                }
            };
            *s += inside(outer) - inside(inner);
        }
    }
    (0..count)
        .map(|k| Shell {
            inner: edges[k + 1],
            outer: edges[k],
            volume_fraction: solid[k] / (ball(edges[k]) - ball(edges[k + 1])),
        })
        .collect()
}

/// Volume-weighted fraction of all shells but the outermost (the wall layer).
fn bulk_fraction(profile: &[Shell]) -> Option<f64> {
    if profile.len() < 2 {
        return None;
    }
    let (mut solid, mut vol) = (0.0, 0.0);
    for s in &profile[1..] {
        let v = s.outer.powi(3) - s.inner.powi(3);
        solid += s.volume_fraction * v;
        vol += v;
    }
    Some(solid / vol)
}

/// Local volume fraction in balls of radius `radius` centred on a cubic lattice of
/// spacing `2 radius`, keeping only balls entirely inside the domain.
fn subvolume_fractions(
    domain: &Domain,
    positions: &[Vector3<f64>],
    radii: &[f64],
    grid: &CellGrid,
    radius: f64,
) -> Spread {
    let h = domain.half_extents();
    let steps = [0, 1, 2].map(|a| (h[a] / (2.0 * radius)).floor() as i64);
    let mut centres = Vec::new();
    for z in -steps[2]..=steps[2] {
        for y in -steps[1]..=steps[1] {
            for x in -steps[0]..=steps[0] {
                let c = Vector3::new(x as f64, y as f64, z as f64) * (2.0 * radius);
                if domain.depth(&c) >= radius {
                    centres.push(c);
                }
            }
        }
    }
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let vol = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let fractions: Vec<f64> = centres
        .par_iter()
        .map(|c| {
            let mut s = 0.0;
            grid.for_each_within(c, radius + r_max, |j| {
                s += ball_intersection_volume(radius, radii[j], (positions[j] - c).norm());
            });
            s / vol
        })
        .collect();
    Spread::of(&fractions)
}

fn overlaps(positions: &[Vector3<f64>], radii: &[f64], grid: &CellGrid, r_mean: f64) -> Overlaps {
    let per: Vec<(f64, f64, usize)> = positions
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let (mut worst, mut sum, mut count) = (0.0f64, 0.0, 0usize);
            grid.for_each_near(p, |j| {
                if j != i {
                    let o = (radii[i] + radii[j] - (positions[j] - p).norm()) / r_mean;
                    if o > 0.0 {
                        worst = worst.max(o);
                        sum += o;
                        count += 1;
                    }
                }
            });
            (worst, sum, count)
        })
        .collect();
    // Each pair was seen from both ends.
    let pairs = per.iter().map(|x| x.2).sum::<usize>() / 2;
    let total: f64 = per.iter().map(|x| x.1).sum::<f64>() / 2.0;
    Overlaps {
        pairs,
        mean: if pairs > 0 { total / pairs as f64 } else { 0.0 },
        max: per.iter().map(|x| x.0).fold(0.0, f64::max),
        per_element: per.iter().map(|x| x.0).collect(),
    }
}
