//! The files of `dem`, written and read without the command line: domain files
//! (what `dem pack` writes: elements, bonds, the packing record and its checks)
//! and run files (what a run writes as it goes: the initial sample, series,
//! frames, checkpoints). Layouts: docs/output.md. HDF5 through `hdf5-pure`
//! (pure Rust: a fresh machine needs no libhdf5).
//!
//! A Rust driver of `dem-sim` writes the same run file as `dem run` by handing a
//! `RunFile` to `dem_sim::run` as its observer (feature `run`, on by default: it
//! is the only part that needs the run loop; without it the crate depends on
//! `dem-geometry` alone, for tools that read and write domain files):
//!
//! ```
//! use dem_io::{FrameField, RunFile, RunHeader};
//! use dem_sim::geometry::{BondParams, Domain, PackingParams};
//! use dem_sim::{Cadences, Material, Sample, Setup, Simulation};
//!
//! let mut packing = PackingParams::new(Domain::Sphere { diameter: 0.01 }, 300);
//! packing.force_tolerance = 1e-3;
//! let sample = Sample::pack(&packing, &BondParams::default())?;
//! let mut sim = Simulation::new(sample, Setup::new(Material::TABLE_I))?;
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("run.h5");
//! let header = RunHeader { fields: vec![FrameField::Position], ..Default::default() };
//! let mut file = RunFile::create(&path, &header, &sim)?;
//! let every = Cadences { frame: 50, series: 10, checkpoint: 50 };
//! dem_sim::run(&mut sim, 100, every, &mut file, |_| true)?;
//! assert_eq!(file.frames().len(), 3); // steps 0, 50, 100
//! file.close()?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod domain_file;
pub mod files;
pub mod h5;
pub mod h5md;
#[cfg(feature = "run")]
pub mod run_file;

pub use domain_file::{DomainData, read_domain, write_domain};
#[cfg(feature = "run")]
pub use run_file::{
    FLUSH, FrameField, PendingResume, Resumption, RunFile, RunHeader, RunIndenter, read_indenter,
};

/// The version of the code that writes the files (`code_version`).
pub const CODE_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The commit the code was built from (`code_commit`): 40 hexadecimal digits,
/// followed by `-modified` when the build's tracked files differed from that
/// commit; `unknown` when built outside a git checkout.
pub const CODE_COMMIT: &str = env!("DEM_CODE_COMMIT");

/// Writes the root attributes every file of `dem` opens with: `format` and
/// `format_version` (the layout, docs/output.md), `code` = "dem", `code_version`,
/// `code_commit` ([`CODE_COMMIT`]) and `unit_system` = "SI" (every number is in
/// SI units; each dataset's `units` attribute names its unit as pint and UDUNITS
/// parse it).
pub fn write_provenance(w: &mut h5::H5Writer, format: &str, format_version: u64) {
    w.attr("", "format", format)
        .attr("", "format_version", format_version)
        .attr("", "code", "dem")
        .attr("", "code_version", CODE_VERSION)
        .attr("", "code_commit", CODE_COMMIT)
        .attr("", "unit_system", "SI");
}

/// What reading or writing a file can fail with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IoError {
    /// The file is not what it should be (not found, another format, a mismatch):
    /// bad input.
    #[error("{0}")]
    Input(String),
    /// Writing failed.
    #[error("{0}")]
    Write(String),
}

impl From<h5::H5Error> for IoError {
    fn from(e: h5::H5Error) -> Self {
        IoError::Input(e.0)
    }
}
