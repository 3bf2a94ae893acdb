//! `dem calibrate-shape`: the shape correction `c` of Eq. 17 from a run
//! (model.md section 4): an elastic sample under hydrostatic pressure, the virial
//! stage on with `c` known (Eq. 15, where `c = 1`, or Eq. 17 with its `c`); then
//! `c = c_used x specimen numerical pressure / imposed pressure`.

use std::path::Path;

use crate::error::CliError;
use dem_io::h5::H5Reader;
use dem_io::run_file::FORMAT;

/// The fit and what it rests on.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeFit {
    /// The calibrated `c`.
    pub c: f64,
    /// The `c` the run used (1 for Eq. 15).
    pub c_used: f64,
    /// Rows used: those with an imposed pressure of at least half its maximum.
    pub rows: usize,
    /// Smallest and largest row ratio `specimen / imposed` among them.
    pub ratio_range: (f64, f64),
    /// Element count of the run.
    pub elements: usize,
    /// Its packing seed, when generated.
    pub seed: Option<u64>,
    /// The fraction of its elements that are boundary elements (within one mean
    /// diameter of the surface): what `c` is a function of, whatever the shape
    /// (docs/virial.md).
    pub boundary_fraction: f64,
    /// The same fit over the interior elements alone: the `c` that makes them read
    /// the imposed pressure (what the densification's law reads, through the
    /// pressure ratio `c_interior / c`).
    pub c_interior: f64,
}

/// Least-squares `specimen = r imposed` over the loaded rows of the run file.
pub fn calibrate_shape(file: &Path) -> Result<ShapeFit, CliError> {
    let r = H5Reader::open(file)?;
    let root = r.attrs("")?;
    let bad = |m: &str| CliError::Input(format!("{}: {m}", file.display()));
    if root.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
        return Err(bad("not a dem run file"));
    }
    let volume = root
        .get("virial_volume")
        .and_then(|v| v.as_str().map(str::to_string))
        .ok_or_else(|| bad("the run has no virial stage: add [virial] volume = \"boundary_corrected\" to its scene"))?;
    let c_used = match volume.as_str() {
        "boundary_corrected" => 1.0,
        "shape_corrected" => root
            .get("shape_correction")
            .and_then(|v| v.as_f64())
            .ok_or_else(|| bad("no shape_correction attribute"))?,
        other => {
            return Err(bad(&format!(
                "the run used the \"{other}\" volume; the shape correction multiplies Eq. 15, so calibrate on a run with volume = \"boundary_corrected\" (or \"shape_corrected\")"
            )));
        }
    };
    if !r.exists("series/pressure") {
        return Err(bad("the run has no pressure load (loading.pressure)"));
    }
    let imposed = r.f64s("series/pressure")?;
    let specimen = r.f64s("series/specimen_pressure")?;
    let p_max = imposed.iter().copied().fold(0.0, f64::max);
    if p_max <= 0.0 {
        return Err(bad("the imposed pressure never rises above 0"));
    }
    let rows: Vec<(f64, f64)> = imposed
        .iter()
        .zip(&specimen)
        .filter(|(p, _)| **p >= 0.5 * p_max)
        .map(|(p, s)| (*p, *s))
        .collect();
    if rows.len() < 3 {
        return Err(bad(&format!(
            "only {} series rows at half the maximum pressure or more; write more rows (output.series_every)",
            rows.len()
        )));
    }
    let ratio =
        rows.iter().map(|(p, s)| p * s).sum::<f64>() / rows.iter().map(|(p, _)| p * p).sum::<f64>();
    // The interior's mean from the specimen's and the boundary's.
    let flags = r.u8s("elements/boundary")?;
    let f = flags.iter().filter(|&&v| v != 0).count() as f64 / flags.len().max(1) as f64;
    let boundary = r.f64s("series/boundary_pressure")?;
    let interior: Vec<(f64, f64)> = imposed
        .iter()
        .zip(specimen.iter().zip(&boundary))
        .filter(|(p, _)| **p >= 0.5 * p_max)
        .map(|(p, (s, b))| (*p, (s - f * b) / (1.0 - f)))
        .collect();
    let ratio_interior = interior.iter().map(|(p, s)| p * s).sum::<f64>()
        / interior.iter().map(|(p, _)| p * p).sum::<f64>();
    let ratio_range = rows
        .iter()
        .map(|(p, s)| s / p)
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    Ok(ShapeFit {
        c: c_used * ratio,
        c_used,
        rows: rows.len(),
        ratio_range,
        elements: r.shape("elements/radius")?[0],
        seed: root.get("seed").and_then(|v| v.as_u64()),
        boundary_fraction: f,
        c_interior: c_used * ratio_interior,
    })
}
