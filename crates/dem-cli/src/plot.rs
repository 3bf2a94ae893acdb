//! `dem plot`: the standard figures of a run file, as PNG and SVG (plotters).
//!
//! - `pressure_volume`: imposed pressure against the volume change, when the run
//!   is loaded by a pressure;
//! - one figure per scalar series against time.
//!
//! Text is drawn with the DejaVu Sans Mono font compiled in (assets/, Bitstream Vera
//! licence), so a machine without fonts draws the same figures.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::CliError;
use dem_io::h5::H5Reader;
use dem_io::run_file::FORMAT;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSansMono.ttf");

/// Image formats `dem plot` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// PNG.
    Png,
    /// SVG.
    Svg,
}

impl Format {
    fn ext(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// One curve to draw.
struct Figure {
    name: String,
    title: String,
    x_label: String,
    y_label: String,
    x: Vec<f64>,
    y: Vec<f64>,
}

/// Draws the standard figures of the run file `file` into `dir` (named
/// `STEM_FIGURE.EXT`); returns the paths written.
pub fn plot(file: &Path, dir: &Path, formats: &[Format]) -> Result<Vec<PathBuf>, CliError> {
    let r = H5Reader::open(file)?;
    let root = r.attrs("")?;
    if root.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
        return Err(CliError::Input(format!(
            "{} is not a dem run file (format = \"{FORMAT}\"): `dem plot` draws the series of `dem run` outputs",
            file.display()
        )));
    }
    if !dir.is_dir() {
        return Err(CliError::Input(format!(
            "output directory {} does not exist",
            dir.display()
        )));
    }
    let time = r.f64s("series/time")?;
    let mut figures = Vec::new();
    let names = r.datasets("series")?;
    if names.iter().any(|n| n == "pressure") {
        let p = r.f64s("series/pressure")?;
        let dv = r.f64s("series/volume_change")?;
        figures.push(Figure {
            name: "pressure_volume".into(),
            title: "imposed pressure against volume change".into(),
            x_label: "volume change -(V - V0)/V0 (%)".into(),
            y_label: "pressure (GPa)".into(),
            x: dv.iter().map(|v| -100.0 * v).collect(),
            y: p.iter().map(|v| v / 1e9).collect(),
        });
    }
    for name in names.iter().filter(|n| *n != "time" && *n != "step") {
        let units = r
            .dataset_attrs(&format!("series/{name}"))?
            .get("units")
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        figures.push(Figure {
            name: name.clone(),
            title: format!("{name} against time"),
            x_label: "time (s)".into(),
            y_label: format!("{name} ({units})"),
            x: time.clone(),
            y: r.f64s(&format!("series/{name}"))?,
        });
    }
    // Registering the same font twice is harmless.
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| CliError::Failure("the compiled-in font is not a font".into()))?;
    let stem = file
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().into_owned());
    let mut written = Vec::new();
    for f in &figures {
        for &format in formats {
            let path = dir.join(format!("{stem}_{}.{}", f.name, format.ext()));
            let size = (900, 650);
            crate::commands::check_output_path(&path)?;
            dem_io::files::not_an_input(&path, &[("run file", file)])?;
            let _lock = dem_io::files::OutputLock::acquire(&path)?;
            // Drawn to a temporary file renamed over the figure once complete: a
            // full disk leaves the old figure, not half of a new one.
            dem_io::files::write_atomically(&path, |tmp| {
                match format {
                    Format::Png => draw(BitMapBackend::new(tmp, size).into_drawing_area(), f),
                    Format::Svg => draw(SVGBackend::new(tmp, size).into_drawing_area(), f),
                }
                .map_err(std::io::Error::other)
            })
            .map_err(|e| CliError::Failure(format!("cannot draw {}: {e}", path.display())))?;
            written.push(path);
        }
    }
    Ok(written)
}

/// A tick label: plain within 1e-3..1e4, else in exponent form.
fn tick(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-3..1e4).contains(&a) {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}

fn range(v: &[f64]) -> (f64, f64) {
    let (lo, hi) = v
        .iter()
        .filter(|x| x.is_finite())
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    if lo > hi {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.04 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (x0, x1) = range(&f.x);
    let (y0, y1) = range(&f.y);
    let mut chart = ChartBuilder::on(&root)
        .caption(&f.title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(f.x_label.as_str())
        .y_desc(f.y_label.as_str())
        .label_style(("sans-serif", 15))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()
        .map_err(e)?;
    chart
        .draw_series(LineSeries::new(
            f.x.iter().copied().zip(f.y.iter().copied()),
            BLUE.stroke_width(2),
        ))
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}
