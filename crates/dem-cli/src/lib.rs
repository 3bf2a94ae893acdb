//! The `dem` command line as a library: argument parsing, commands and printing
//! over the scene layer.
//!
//! A scene is resolved and built by `dem-scene` (re-exported here as [`scene`],
//! [`build`], [`calibration`], [`law`]) and run with `dem-io`'s run file ([`run`]);
//! this crate adds what a terminal needs: flags, progress, reports, figures,
//! campaigns and studies, XDMF. A Rust driver needs only `dem-scene`. A scene
//! checked from Rust, as `dem check` does:
//!
//! ```
//! let dir = tempfile::tempdir()?;
//! let scene = dir.path().join("bar.toml");
//! std::fs::write(&scene, r#"
//! [domain]
//! elements = [{ position = [0.0, 0.0, 0.0], radius = 5e-4 },
//!             { position = [1e-3, 0.0, 0.0], radius = 5e-4 }]
//! bonds = [[0, 1]]
//! [material]
//! young = 129e9
//! r_tilde = 0.6
//! poisson = 0.3
//! density = 3235.0
//! [[loading.conditions]]
//! elements = { ids = [0] }
//! fixed = true
//! [solver]
//! steps = 100
//! "#)?;
//! let report = dem_cli::check::check_scene(&scene, Some(&dir.path().join("bar.h5")), None)?;
//! assert!(report.text().contains("2 elements, 1 bonds"));
//! assert!(!dir.path().join("bar.h5").exists(), "a check writes nothing");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod calibrate;
pub mod calibrate_moduli;
pub mod campaign;
pub mod check;
pub mod cli;
pub mod commands;
pub mod error;
pub mod export;
pub mod indent;
pub mod plot;
pub mod report;
pub mod run;
pub mod study;
pub mod xdmf;

pub use error::CliError;

// The scene layer, as the commands name it.
/// Scenes (the `dem-scene` crate).
pub use dem_scene as scene;
pub use dem_scene::{build, calibration, law, origin, packing_config};
