//! The `[packing]` table: how a domain is generated, from TOML and/or flags.
//!
//! ```toml
//! [packing]
//! shape = "sphere"          # sphere | box | cylinder
//! diameter = 0.1            # m (sphere, cylinder)
//! # lengths = [0.1, 0.1, 0.2]  # m (box)
//! # height = 0.2            # m (cylinder)
//! n = 20000                 # elements
//! chi = 0.25                # radii uniform on [r(1-chi), r(1+chi)]
//! volume_fraction = 0.68
//! coordination = 13.2       # mean bonds per element
//! coordination_scope = "interior"  # the mean over: interior (default) | sample
//! seed = 1
//! force_tolerance = 2e-4    # RMS net force that ends the compaction (k r_mean units)
//! max_iterations = 100000
//! ```

use std::path::Path;

use dem_geometry::{BondParams, CoordinationScope, Domain, GeometryError, PackingParams};
use serde::Deserialize;
use toml::Spanned;

use crate::error::SceneError;
use crate::origin::{Origin, Sourced};

/// The default domain: the paper's silica sphere, 100 mm, 20 000 elements.
pub const DEFAULT_DIAMETER: f64 = 0.1;
/// The default element count.
pub const DEFAULT_N: usize = 20_000;

/// The `[packing]` table as written in TOML; every key is optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingTable {
    /// `sphere`, `box` or `cylinder`.
    pub shape: Option<Spanned<String>>,
    /// Sphere and cylinder diameter (m).
    pub diameter: Option<Spanned<f64>>,
    /// Box edge lengths (m).
    pub lengths: Option<Spanned<Vec<f64>>>,
    /// Cylinder height (m).
    pub height: Option<Spanned<f64>>,
    /// Element count.
    pub n: Option<Spanned<i64>>,
    /// Radius polydispersity.
    pub chi: Option<Spanned<f64>>,
    /// Sphere volume over domain volume.
    pub volume_fraction: Option<Spanned<f64>>,
    /// Mean bonds per element.
    pub coordination: Option<Spanned<f64>>,
    /// Over which elements: `sample` or `interior`.
    pub coordination_scope: Option<Spanned<String>>,
    /// Packing seed.
    pub seed: Option<Spanned<i64>>,
    /// RMS net force ending the compaction.
    pub force_tolerance: Option<Spanned<f64>>,
    /// Compaction cap.
    pub max_iterations: Option<Spanned<i64>>,
}

/// A file that holds only a `[packing]` table (the input of `dem pack --config`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingFile {
    /// The `[packing]` table.
    pub packing: PackingTable,
}

/// Values given on the command line; they override the file.
#[derive(Debug, Default, Clone)]
pub struct PackingFlags {
    /// `sphere`, `box` or `cylinder`.
    pub shape: Option<String>,
    /// Sphere and cylinder diameter (m).
    pub diameter: Option<f64>,
    /// Box edge lengths (m).
    pub lengths: Option<Vec<f64>>,
    /// Cylinder height (m).
    pub height: Option<f64>,
    /// Element count.
    pub n: Option<i64>,
    /// Radius polydispersity.
    pub chi: Option<f64>,
    /// Sphere volume over domain volume.
    pub volume_fraction: Option<f64>,
    /// Mean bonds per element.
    pub coordination: Option<f64>,
    /// Over which elements: `sample` or `interior`.
    pub coordination_scope: Option<String>,
    /// Packing seed.
    pub seed: Option<i64>,
    /// RMS net force ending the compaction.
    pub force_tolerance: Option<f64>,
    /// Compaction cap.
    pub max_iterations: Option<i64>,
}

/// Every packing value with its origin.
#[derive(Debug, Clone)]
pub struct ResolvedPacking {
    /// `sphere`, `box` or `cylinder`.
    pub shape: Sourced<String>,
    /// Sphere and cylinder diameter (m).
    pub diameter: Option<Sourced<f64>>,
    /// Box edge lengths (m).
    pub lengths: Option<Sourced<Vec<f64>>>,
    /// Cylinder height (m).
    pub height: Option<Sourced<f64>>,
    /// Element count.
    pub n: Sourced<i64>,
    /// Radius polydispersity.
    pub chi: Sourced<f64>,
    /// Sphere volume over domain volume.
    pub volume_fraction: Sourced<f64>,
    /// Mean bonds per element.
    pub coordination: Sourced<f64>,
    /// Over which elements: `sample` or `interior`.
    pub coordination_scope: Sourced<String>,
    /// Packing seed.
    pub seed: Sourced<i64>,
    /// RMS net force ending the compaction.
    pub force_tolerance: Sourced<f64>,
    /// Compaction cap.
    pub max_iterations: Sourced<i64>,
}

/// Parses TOML text into `T`, turning syntax and schema errors into messages with
/// the file, line and column.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, SceneError> {
    toml::from_str(text).map_err(|e| {
        let (place, key) = match e.span() {
            Some(span) => (
                Origin::in_file(path, text, span.clone()).to_string(),
                key_at(text, span.start),
            ),
            None => (path.display().to_string(), None),
        };
        let message = e.message().trim_end();
        match key {
            // The parser's own words for a number out of range name no key.
            Some(key) if message.contains("overflowed") || message.contains("out of range") => {
                SceneError::Input(format!(
                    "{place}: `{key}`: the number is out of range: expected a float within +-1.8e308 or an integer within +-9.2e18"
                ))
            }
            Some(key) if !message.contains('`') => {
                SceneError::Input(format!("{place}: `{key}`: {message}"))
            }
            _ => SceneError::Input(format!("{place}: {message}")),
        }
    })
}

/// The dotted key whose value is at byte `offset` of a TOML text (`table.key`),
/// read off the line (`key = ...`) and the last table header above it: what a
/// parser error leaves out. `None` when the line holds no `key =`.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next().unwrap_or("");
    let (key, _) = line.split_once('=')?;
    let key = key.trim();
    if key.is_empty() || key.starts_with('[') || key.starts_with('#') {
        return None;
    }
    let table = text[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|h| h.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// Reads a configuration file, with a clear message when it cannot be read (a
/// directory, a FIFO that would block, not UTF-8).
pub fn read_text(path: &Path) -> Result<String, SceneError> {
    dem_io::files::regular_input(path)?;
    std::fs::read_to_string(path)
        .map_err(|e| SceneError::Input(format!("cannot read {}: {e}", path.display())))
}

fn pick<T: Clone>(
    flag: &Option<T>,
    flag_name: &'static str,
    table: &Option<Spanned<T>>,
    file: Option<(&Path, &str)>,
) -> Option<Sourced<T>> {
    if let Some(v) = flag {
        return Some(Sourced::new(v.clone(), Origin::Flag(flag_name)));
    }
    match (table, file) {
        (Some(s), Some((path, text))) => Some(Sourced::new(
            s.get_ref().clone(),
            Origin::in_file(path, text, s.span()),
        )),
        _ => None,
    }
}

impl ResolvedPacking {
    /// Merges flags over a table (read from `file` = (path, text), if any) over defaults.
    pub fn resolve(
        table: &PackingTable,
        file: Option<(&Path, &str)>,
        flags: &PackingFlags,
    ) -> ResolvedPacking {
        let d = PackingParams::new(
            Domain::Sphere {
                diameter: DEFAULT_DIAMETER,
            },
            DEFAULT_N,
        );
        let bd = BondParams::default();
        let or = |v: Option<Sourced<f64>>, default: f64| {
            v.unwrap_or_else(|| Sourced::default_value(default))
        };
        let ori = |v: Option<Sourced<i64>>, default: i64| {
            v.unwrap_or_else(|| Sourced::default_value(default))
        };
        ResolvedPacking {
            shape: pick(&flags.shape, "--shape", &table.shape, file)
                .unwrap_or_else(|| Sourced::default_value("sphere".into())),
            diameter: pick(&flags.diameter, "--diameter", &table.diameter, file),
            lengths: pick(&flags.lengths, "--lengths", &table.lengths, file),
            height: pick(&flags.height, "--height", &table.height, file),
            n: ori(pick(&flags.n, "--n", &table.n, file), DEFAULT_N as i64),
            chi: or(pick(&flags.chi, "--chi", &table.chi, file), d.chi),
            volume_fraction: or(
                pick(
                    &flags.volume_fraction,
                    "--volume-fraction",
                    &table.volume_fraction,
                    file,
                ),
                d.volume_fraction,
            ),
            coordination: or(
                pick(
                    &flags.coordination,
                    "--coordination",
                    &table.coordination,
                    file,
                ),
                bd.coordination,
            ),
            coordination_scope: pick(
                &flags.coordination_scope,
                "--coordination-scope",
                &table.coordination_scope,
                file,
            )
            .unwrap_or_else(|| Sourced::default_value(bd.scope.name().to_string())),
            seed: ori(
                pick(&flags.seed, "--seed", &table.seed, file),
                d.seed as i64,
            ),
            force_tolerance: or(
                pick(
                    &flags.force_tolerance,
                    "--force-tolerance",
                    &table.force_tolerance,
                    file,
                ),
                d.force_tolerance,
            ),
            max_iterations: ori(
                pick(
                    &flags.max_iterations,
                    "--max-iterations",
                    &table.max_iterations,
                    file,
                ),
                d.max_iterations as i64,
            ),
        }
    }

    /// The domain, packing and bond parameters, validated; an error names the key,
    /// where it was set and what is allowed.
    // Long: the packing keys in the table's order, each checked where it is read.
    pub fn to_params(&self) -> Result<(PackingParams, BondParams), SceneError> {
        let bad = |key: &str, origin: &Origin, value: &dyn std::fmt::Display, allowed: &str| {
            SceneError::Input(format!(
                "{origin}: `packing.{key}` = {value} is not allowed: expected {allowed}"
            ))
        };
        let unused = |key: &str, s: &Option<Sourced<f64>>| match s {
            Some(v) => Err(bad(
                key,
                &v.origin,
                &v.value,
                &format!("no `{key}` for shape = \"{}\"", self.shape.value),
            )),
            None => Ok(()),
        };
        let need = |key: &str, s: &Option<Sourced<f64>>| {
            s.as_ref().map(|v| v.value).ok_or_else(|| {
                SceneError::Input(format!(
                    "{}: shape = \"{}\" needs `packing.{key}` (m), which is missing",
                    self.shape.origin, self.shape.value
                ))
            })
        };
        let domain = match self.shape.value.as_str() {
            "sphere" => {
                unused("height", &self.height)?;
                if let Some(l) = &self.lengths {
                    return Err(bad(
                        "lengths",
                        &l.origin,
                        &format!("{:?}", l.value),
                        "no `lengths` for shape = \"sphere\"",
                    ));
                }
                Domain::Sphere {
                    diameter: self.diameter.as_ref().map_or(DEFAULT_DIAMETER, |d| d.value),
                }
            }
            "cylinder" => {
                if let Some(l) = &self.lengths {
                    return Err(bad(
                        "lengths",
                        &l.origin,
                        &format!("{:?}", l.value),
                        "no `lengths` for shape = \"cylinder\"",
                    ));
                }
                Domain::Cylinder {
                    diameter: need("diameter", &self.diameter)?,
                    height: need("height", &self.height)?,
                }
            }
            "box" => {
                unused("diameter", &self.diameter)?;
                unused("height", &self.height)?;
                let l = self.lengths.as_ref().ok_or_else(|| {
                    SceneError::Input(format!("{}: shape = \"box\" needs `packing.lengths` = [x, y, z] (m), which is missing", self.shape.origin))
                })?;
                let lengths: [f64; 3] = l.value.clone().try_into().map_err(|_| {
                    bad(
                        "lengths",
                        &l.origin,
                        &format!("{:?}", l.value),
                        "three edge lengths [x, y, z] (m)",
                    )
                })?;
                Domain::Box { lengths }
            }
            other => {
                return Err(bad(
                    "shape",
                    &self.shape.origin,
                    &format!("\"{other}\""),
                    "one of \"sphere\", \"box\", \"cylinder\"",
                ));
            }
        };
        let n = &self.n;
        if n.value < 2 {
            return Err(bad("n", &n.origin, &n.value, "an element count >= 2"));
        }
        if self.seed.value < 0 {
            return Err(bad(
                "seed",
                &self.seed.origin,
                &self.seed.value,
                "an integer >= 0",
            ));
        }
        if self.max_iterations.value < 1 {
            return Err(bad(
                "max_iterations",
                &self.max_iterations.origin,
                &self.max_iterations.value,
                "an integer >= 1",
            ));
        }
        let mut params = PackingParams::new(domain, n.value as usize);
        params.chi = self.chi.value;
        params.volume_fraction = self.volume_fraction.value;
        params.seed = self.seed.value as u64;
        params.force_tolerance = self.force_tolerance.value;
        params.max_iterations = self.max_iterations.value as usize;
        let scope =
            CoordinationScope::from_name(&self.coordination_scope.value).ok_or_else(|| {
                bad(
                    "coordination_scope",
                    &self.coordination_scope.origin,
                    &format!("\"{}\"", self.coordination_scope.value),
                    &format!("one of {:?}", CoordinationScope::NAMES),
                )
            })?;
        let bonds = BondParams {
            coordination: self.coordination.value,
            scope,
        };
        params.validate().map_err(|e| self.explain(e))?;
        bonds.validate().map_err(|e| self.explain(e))?;
        Ok((params, bonds))
    }

    /// Turns a library error into one that says where the key was set.
    pub fn explain(&self, e: GeometryError) -> SceneError {
        match e {
            GeometryError::Invalid {
                key,
                value,
                allowed,
            } => {
                let origin = match key {
                    "diameter" => self.diameter.as_ref().map(|s| s.origin.clone()),
                    "height" => self.height.as_ref().map(|s| s.origin.clone()),
                    k if k.starts_with("lengths") => {
                        self.lengths.as_ref().map(|s| s.origin.clone())
                    }
                    "n" => Some(self.n.origin.clone()),
                    "chi" => Some(self.chi.origin.clone()),
                    "volume_fraction" => Some(self.volume_fraction.origin.clone()),
                    "coordination" => Some(self.coordination.origin.clone()),
                    "coordination_scope" => Some(self.coordination_scope.origin.clone()),
                    "force_tolerance" => Some(self.force_tolerance.origin.clone()),
                    "max_iterations" => Some(self.max_iterations.origin.clone()),
                    _ => None,
                }
                .unwrap_or(Origin::Default);
                SceneError::Input(format!(
                    "{origin}: `packing.{key}` = {value} is not allowed: expected {allowed}"
                ))
            }
            GeometryError::Interrupted => SceneError::Interrupted(
                "the packing was stopped by Ctrl-C; nothing was written".into(),
            ),
            other => SceneError::Input(other.to_string()),
        }
    }
}
