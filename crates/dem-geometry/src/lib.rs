//! Discrete domains for bonded discrete element models of continua.
//!
//! A continuum is represented by rigid spheres that fill its outer shape
//! (docs/model.md section 1, after André et al. 2012). This crate builds that
//! domain and judges it:
//!
//! - [`pack()`]: a polydisperse random packing at a target volume fraction, made by
//!   minimising the soft-sphere overlap energy with FIRE, deterministic for a seed
//!   whatever the thread count;
//! - [`bonds`]: the cohesive bonds, pairs whose gap is below a cut-off chosen so the
//!   mean coordination hits its target, with their rest lengths;
//! - [`checks`]: homogeneity and isotropy measures, each with a documented threshold;
//! - [`surface`]: the outer surface that carries a hydrostatic pressure and measures
//!   the specimen volume;
//! - [`indenter`]: rigid indenters described analytically (sphere, cone, Vickers
//!   and Berkovich pyramids), their signed distance and area function.
//!
//! The crate knows nothing about files; `dem-cli` writes what it builds.

//!
//! ```
//! use dem_geometry::{BondParams, Domain, PackingParams, create_bonds, pack};
//!
//! // 500 spheres in a 10 mm sphere at volume fraction 0.68, bonded at coordination
//! // 13.2 over the interior (the elements deeper than one mean diameter).
//! let mut params = PackingParams::new(Domain::Sphere { diameter: 0.01 }, 500);
//! params.force_tolerance = 1e-3;
//! let p = pack(&params)?;
//! let bonds = create_bonds(&p.positions, &p.radii, &p.boundary, &BondParams::default())?;
//! let interior = p.boundary.iter().filter(|&&b| !b).count() as f64;
//! let ends = bonds.pairs.iter().flatten().filter(|&&i| !p.boundary[i as usize]).count();
//! assert!((ends as f64 / interior - 13.2).abs() <= 2.0 / interior);
//! // The surface elements have fewer.
//! assert!(2.0 * bonds.len() as f64 / (p.positions.len() as f64) < 12.0);
//! // Every centre inside the domain; a bond's rest length is its centre distance.
//! assert!(p.positions.iter().all(|x| x.norm() < 0.005));
//! let [i, j] = bonds.pairs[0];
//! let d = (p.positions[j as usize] - p.positions[i as usize]).norm();
//! assert_eq!(bonds.rest_length[0], d);
//! # Ok::<(), dem_geometry::GeometryError>(())
//! ```
#![warn(missing_docs)]

use nalgebra::Vector3;

pub mod bonds;
pub mod checks;
pub mod domain;
mod grid;
mod hull;
pub mod indenter;
mod morton;
pub mod pack;
pub mod radii;
pub mod stats;
pub mod surface;

pub use bonds::{BondParams, Bonds, CoordinationScope, create_bonds};
pub use checks::{Check, Limit, QualityReport, inspect};
pub use domain::Domain;
pub use pack::{Packing, PackingParams, PackingStats, pack, pack_observed};
pub use surface::Surface;

/// What can go wrong building a domain. `key` names the parameter as it is spelled
/// in a configuration file so that the caller can point at it.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum GeometryError {
    /// A parameter outside its allowed range.
    #[error("`{key}` = {value} is not allowed: expected {allowed}")]
    Invalid {
        /// The parameter.
        key: &'static str,
        /// Its value, as written.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// Bond or check input that is inconsistent with the elements.
    #[error("inconsistent domain data: {0}")]
    Inconsistent(String),
    /// The caller asked the packing to stop (its `go_on` answered `false`).
    #[error("the packing was interrupted")]
    Interrupted,
}

/// What is wrong with the parts of a bonded sample (elements and bonds) given
/// from outside: [`check_sample_parts`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PartsError {
    #[error("the sample has {0} element(s): at least 2 are needed")]
    /// Fewer than two elements.
    TooFew(usize),
    #[error("`{what}` has {got} entries for {expected} {of}")]
    /// An array of the wrong length.
    Length {
        /// Which array.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length it must have.
        expected: usize,
        /// One entry per what.
        of: &'static str,
    },
    #[error("element {element}: position {position:?} is not finite")]
    /// A centre that is not finite.
    Position {
        /// Which element.
        element: usize,
        /// Its centre.
        position: [f64; 3],
    },
    #[error("element {element}: radius {radius} is not allowed: expected a finite radius > 0 (m)")]
    /// A radius that is not finite and positive.
    Radius {
        /// Which element.
        element: usize,
        /// Its radius.
        radius: f64,
    },
    #[error("bond {bond}: [{i}, {j}] is not allowed: expected two different element ids in 0..{n}")]
    /// A pair that is not two different elements of the sample.
    Pair {
        /// Which bond.
        bond: usize,
        /// Its end 1.
        i: u32,
        /// Its end 2.
        j: u32,
        /// The element count.
        n: usize,
    },
    #[error("bond {bond}: the pair [{i}, {j}] is bonded twice")]
    /// A pair bonded twice.
    Duplicate {
        /// The later of the two bonds.
        bond: usize,
        /// The smaller element id.
        i: u32,
        /// The larger element id.
        j: u32,
    },
    #[error("bond {bond}: rest length {length} is not allowed: expected a finite length > 0 (m)")]
    /// A rest length that is not finite and positive.
    RestLength {
        /// Which bond.
        bond: usize,
        /// Its rest length.
        length: f64,
    },
}

/// Checks the parts of a bonded sample: at least two elements, one radius and one
/// boundary flag per element and one rest length per bond, finite centres, radii
/// and rest lengths `> 0`, each pair two different elements, bonded once. The first
/// fault is named.
pub fn check_sample_parts(
    positions: &[Vector3<f64>],
    radii: &[f64],
    boundary: &[bool],
    pairs: &[[u32; 2]],
    rest_length: &[f64],
) -> Result<(), PartsError> {
    let n = positions.len();
    if n < 2 {
        return Err(PartsError::TooFew(n));
    }
    let length = |what, got, expected, of| {
        (got != expected).then_some(PartsError::Length {
            what,
            got,
            expected,
            of,
        })
    };
    if let Some(e) = length("radii", radii.len(), n, "elements")
        .or(length("boundary", boundary.len(), n, "elements"))
        .or(length(
            "rest_length",
            rest_length.len(),
            pairs.len(),
            "bonds",
        ))
    {
        return Err(e);
    }
    if let Some(k) = positions
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        let p = positions[k];
        return Err(PartsError::Position {
            element: k,
            position: [p.x, p.y, p.z],
        });
    }
    if let Some(k) = radii.iter().position(|r| !(r.is_finite() && *r > 0.0)) {
        return Err(PartsError::Radius {
            element: k,
            radius: radii[k],
        });
    }
    if let Some(b) = pairs
        .iter()
        .position(|&[i, j]| i == j || i as usize >= n || j as usize >= n)
    {
        let [i, j] = pairs[b];
        return Err(PartsError::Pair { bond: b, i, j, n });
    }
    let mut sorted: Vec<([u32; 2], usize)> = pairs
        .iter()
        .enumerate()
        .map(|(b, &[i, j])| ([i.min(j), i.max(j)], b))
        .collect();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0].0 == w[1].0) {
        let [i, j] = w[0].0;
        return Err(PartsError::Duplicate {
            bond: w[0].1.max(w[1].1),
            i,
            j,
        });
    }
    if let Some(b) = rest_length
        .iter()
        .position(|l| !(l.is_finite() && *l > 0.0))
    {
        return Err(PartsError::RestLength {
            bond: b,
            length: rest_length[b],
        });
    }
    Ok(())
}

/// Checks elements given from outside (a file, a caller): centres and radii within
/// the lengths a domain may have ([`domain::LENGTH_RANGE`]: coordinates within
/// +-1e12 m, radii in (0, 1e12] m), one radius per centre. The first bad element is
/// named. Beyond that range squared distances overflow and no check means anything.
pub fn validate_elements(positions: &[Vector3<f64>], radii: &[f64]) -> Result<(), GeometryError> {
    if positions.len() != radii.len() {
        return Err(GeometryError::Inconsistent(format!(
            "{} positions but {} radii",
            positions.len(),
            radii.len()
        )));
    }
    let max = domain::LENGTH_RANGE.1;
    if let Some(k) = positions
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite() && v.abs() <= max))
    {
        let p = positions[k];
        return Err(GeometryError::Inconsistent(format!(
            "element {k}: position [{:e}, {:e}, {:e}] is not allowed: expected finite coordinates within +-{max:e} m",
            p.x, p.y, p.z
        )));
    }
    if let Some(k) = radii
        .iter()
        .position(|r| !(r.is_finite() && *r > 0.0 && *r <= max))
    {
        return Err(GeometryError::Inconsistent(format!(
            "element {k}: radius {} is not allowed: expected a finite radius > 0 (m), at most {max:e} m",
            radii[k]
        )));
    }
    Ok(())
}

impl GeometryError {
    pub(crate) fn invalid(
        key: &'static str,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        let mut value = value.to_string();
        // `Display` writes 1e-110 with 110 zeros: numbers that long go out as 1e-110.
        if value.len() > 16
            && let Ok(x) = value.parse::<f64>()
        {
            value = format!("{x:e}");
        }
        GeometryError::Invalid {
            key,
            value,
            allowed: allowed.into(),
        }
    }
}
