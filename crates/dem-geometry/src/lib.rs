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
//!   the specimen volume.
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
