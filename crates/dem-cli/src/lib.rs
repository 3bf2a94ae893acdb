//! The `dem` command line as a library: commands, configuration, HDF5 files.
//!
//! Only this crate knows about files, TOML and HDF5; the physics crates it
//! composes (`dem-geometry`, ...) work on plain data.

#![warn(missing_docs)]

pub mod build;
pub mod calibrate;
pub mod calibration;
pub mod check;
pub mod cli;
pub mod commands;
pub mod error;
pub mod export;
pub mod origin;
pub mod packing_config;
pub mod plot;
pub mod report;
pub mod run;
pub mod scene;
pub mod xdmf;

pub use error::CliError;
