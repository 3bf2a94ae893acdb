//! Cohesive bonds created once from the packing (model.md section 1).
//!
//! A pair is bonded when its gap `|p_j - p_i| - (r_i + r_j)` is below a cut-off; the
//! cut-off is chosen so that the mean coordination hits its target, either over the
//! whole sample (`2 N_b / N`) or over its interior elements only
//! ([`CoordinationScope`]). The rest length of a bond is its centre distance at
//! creation, so an overlap left by the packing stores no stress.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::GeometryError;
use crate::grid::{CHUNK, CellGrid};

/// Which elements the coordination target is the mean over.
///
/// Elements near the domain surface miss the neighbours beyond it and have fewer
/// bonds; with one cut-off for all, a target met over the whole sample leaves the
/// interior above it, the more so the smaller the sample (docs/calibration.md
/// measures 14.3 inside a 10 000-element box bonded at 13.2 overall). Met over the
/// interior, the bulk has the target coordination at every size and the surface
/// elements simply have fewer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CoordinationScope {
    /// The mean over every element (the paper's wording).
    Sample,
    /// The mean over the interior elements (not flagged boundary: deeper than one
    /// mean diameter). The default: the bulk's moduli then hold at every size.
    #[default]
    Interior,
}

impl CoordinationScope {
    /// Names as used in configuration files.
    pub const NAMES: [&'static str; 2] = ["sample", "interior"];

    /// The name of this scope.
    pub fn name(self) -> &'static str {
        match self {
            CoordinationScope::Sample => "sample",
            CoordinationScope::Interior => "interior",
        }
    }

    /// The scope of a name, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "sample" => Some(CoordinationScope::Sample),
            "interior" => Some(CoordinationScope::Interior),
            _ => None,
        }
    }
}

/// How bonds are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondParams {
    /// Target mean number of bonds per element (the paper: 13.2).
    pub coordination: f64,
    /// Over which elements the target is the mean.
    pub scope: CoordinationScope,
}

impl Default for BondParams {
    fn default() -> Self {
        BondParams {
            coordination: 13.2,
            scope: CoordinationScope::Interior,
        }
    }
}

impl BondParams {
    /// The target `coordination` met over the whole sample.
    pub fn sample(coordination: f64) -> Self {
        BondParams {
            coordination,
            scope: CoordinationScope::Sample,
        }
    }
}

/// Largest target coordination accepted: beyond the second neighbour shell a "bond"
/// links elements that do not touch.
pub const MAX_COORDINATION: f64 = 30.0;

/// Bonds as contiguous arrays, one entry per pair, `pairs[k][0] < pairs[k][1]`,
/// sorted lexicographically.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bonds {
    /// Bonded pairs `[i, j]`, `i < j`, sorted.
    pub pairs: Vec<[u32; 2]>,
    /// Centre distance at creation (m).
    pub rest_length: Vec<f64>,
    /// The gap cut-off that was found (m); pairs with a smaller gap are bonded.
    pub cutoff_gap: f64,
}

impl Bonds {
    /// Bond count.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether there are no bonds.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Number of bonds of each element.
    pub fn coordination(&self, n: usize) -> Vec<u32> {
        let mut c = vec![0u32; n];
        for &[i, j] in &self.pairs {
            c[i as usize] += 1;
            c[j as usize] += 1;
        }
        c
    }

    /// Checks that pairs are in range, ordered, unique, that lengths match and that
    /// every rest length is finite and positive.
    pub fn validate(&self, n: usize) -> Result<(), GeometryError> {
        if self.pairs.len() != self.rest_length.len() {
            return Err(GeometryError::Inconsistent(format!(
                "{} bond pairs but {} rest lengths",
                self.pairs.len(),
                self.rest_length.len()
            )));
        }
        for (k, &[i, j]) in self.pairs.iter().enumerate() {
            if i >= j || j as usize >= n {
                return Err(GeometryError::Inconsistent(format!(
                    "bond {k} = ({i}, {j}): need i < j < {n} (no self bonds)"
                )));
            }
            if k > 0 && self.pairs[k - 1] >= self.pairs[k] {
                return Err(GeometryError::Inconsistent(format!(
                    "bond {k} = ({i}, {j}) is duplicated or out of order"
                )));
            }
            let l = self.rest_length[k];
            if !(l.is_finite() && l > 0.0) {
                return Err(GeometryError::Inconsistent(format!(
                    "bond {k} = ({i}, {j}): rest length {l} is not allowed: expected a finite length > 0 (m)"
                )));
            }
        }
        Ok(())
    }
}

impl BondParams {
    /// Checks the coordination target: `0 < z <= MAX_COORDINATION`.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let z = self.coordination;
        if z.is_finite() && z > 0.0 && z <= MAX_COORDINATION {
            return Ok(());
        }
        Err(GeometryError::invalid(
            "coordination",
            z,
            format!(
                "0 < coordination <= {MAX_COORDINATION} (bonds per element; the paper uses 13.2)"
            ),
        ))
    }
}

/// Creates the bonds so that the mean coordination over `params.scope` is
/// `params.coordination` to within `1/N` of that scope: the bonds are the smallest
/// gaps, as many as make `round(N_scope * target)` bond ends in the scope
/// (`round(N * target / 2)` bonds over the whole sample). `boundary` flags the
/// elements outside the interior.
///
/// The cut-off is placed halfway between the last bonded and the first unbonded gap,
/// so a small perturbation of the packing does not change the bond set.
pub fn create_bonds(
    positions: &[Vector3<f64>],
    radii: &[f64],
    boundary: &[bool],
    params: &BondParams,
) -> Result<Bonds, GeometryError> {
    let n = positions.len();
    if radii.len() != n || boundary.len() != n {
        return Err(GeometryError::Inconsistent(format!(
            "{n} positions, {} radii, {} boundary flags",
            radii.len(),
            boundary.len()
        )));
    }
    params.validate()?;
    let z = params.coordination;
    crate::validate_elements(positions, radii)?;
    // Bond ends wanted in the scope, and how many a pair gives.
    let interior = params.scope == CoordinationScope::Interior;
    let ends_of = |&[i, j]: &[u32; 2]| {
        if interior {
            (!boundary[i as usize]) as usize + (!boundary[j as usize]) as usize
        } else {
            2
        }
    };
    let members = if interior {
        boundary.iter().filter(|&&b| !b).count()
    } else {
        n
    };
    if params.scope == CoordinationScope::Interior && members == 0 && n >= 2 {
        return Err(GeometryError::invalid(
            "coordination_scope",
            "interior",
            "a sample with interior elements (every element is within one mean diameter of the surface): use coordination_scope = \"sample\"",
        ));
    }
    // Over the sample, `round(N z / 2)` bonds (two ends each); over the interior,
    // `round(N_interior z)` ends inside.
    let wanted_ends = if interior {
        (members as f64 * z).round() as usize
    } else {
        2 * (n as f64 * z / 2.0).round() as usize
    };
    if n < 2 || wanted_ends == 0 {
        return Ok(Bonds::default());
    }
    let r_mean = radii.iter().sum::<f64>() / n as f64;
    // Collect candidates with a generous gap; widen until there are enough.
    let mut reach = 0.5 * r_mean;
    let ends = |c: &[(f64, [u32; 2])]| c.iter().map(|p| ends_of(&p.1)).sum::<usize>();
    let mut cand = loop {
        let c = candidate_pairs(positions, radii, reach);
        if ends(&c) > wanted_ends || reach > 8.0 * r_mean {
            break c;
        }
        reach *= 2.0;
    };
    if ends(&cand) < wanted_ends {
        return Err(GeometryError::invalid(
            "coordination",
            z,
            format!(
                "at most {:.2} for this packing over its {} (pairs closer than {} mean radii)",
                ends(&cand) as f64 / members as f64,
                params.scope.name(),
                reach / r_mean
            ),
        ));
    }
    // Total order on (gap, i, j): ties are broken by the indices, deterministically.
    cand.par_sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // The fewest smallest gaps that give the wanted ends.
    let mut wanted = 0;
    let mut got = 0;
    while got < wanted_ends {
        got += ends_of(&cand[wanted].1);
        wanted += 1;
    }
    let cutoff_gap = cutoff_between(&cand, wanted);
    let mut bonded: Vec<(f64, [u32; 2])> = cand.into_iter().take(wanted).collect();
    bonded.par_sort_unstable_by(|a, b| a.1.cmp(&b.1));
    let pairs: Vec<[u32; 2]> = bonded.iter().map(|b| b.1).collect();
    let rest_length = pairs
        .par_iter()
        .map(|&[i, j]| (positions[j as usize] - positions[i as usize]).norm())
        .collect();
    Ok(Bonds {
        pairs,
        rest_length,
        cutoff_gap,
    })
}

/// The cut-off that bonds exactly the `wanted` smallest gaps: halfway between the
/// last bonded and the first unbonded gap. This is where a bisection on the cut-off
/// converges, found directly on the sorted gaps, so it is exact and costs one sort.
fn cutoff_between(sorted: &[(f64, [u32; 2])], wanted: usize) -> f64 {
    let last_in = sorted[wanted - 1].0;
    match sorted.get(wanted) {
        Some(c) => 0.5 * (last_in + c.0),
        None => last_in,
    }
}

/// Every pair `i < j` with gap below `max_gap`, with its gap.
fn candidate_pairs(
    positions: &[Vector3<f64>],
    radii: &[f64],
    max_gap: f64,
) -> Vec<(f64, [u32; 2])> {
    let n = positions.len();
    let (lo, hi) = bounds(positions);
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let grid = CellGrid::build(positions, lo, hi, 2.0 * r_max + max_gap);
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .flat_map_iter(|c| {
            let mut out = Vec::new();
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let (p, r) = (positions[i], radii[i]);
                grid.for_each_near(&p, |j| {
                    if j > i {
                        let gap = (positions[j] - p).norm() - r - radii[j];
                        if gap < max_gap {
                            out.push((gap, [i as u32, j as u32]));
                        }
                    }
                });
            }
            out
        })
        .collect()
}

fn bounds(points: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    points.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    )
}
