//! `dem plot`: the standard figures of a run file, as PNG and SVG (plotters).
//!
//! - `pressure_volume`: imposed pressure against the volume change, when the run
//!   is loaded by a pressure;
//! - one figure per scalar series against time, titled by the column's
//!   description, in the units a reader takes in at a glance (time in us or ms,
//!   pressures in GPa, the volume change in %: `value_unit`).
//!
//! Of a campaign's HDF5 table (or its CSV, through the table beside it): the
//! permanent volume change at each peak beside the law's own curve. Of a study's
//! CSV table: each error against wall time, the Pareto front in black rings.
//!
//! And of the calibration data files (docs/calibration.md): a `dem calibrate` file
//! gives `young_ratio` (`E_M / E_mu` against `r_tilde`, the points and the fit) and
//! `poisson` (`nu_M` against `r_tilde`); a size study
//! (`data/calibration/size_study.toml`) gives `young` (`E_M` against the element
//! count, by coordination scope and reading).
//!
//! Text is drawn with the DejaVu Sans font compiled in (assets/, Bitstream Vera
//! licence), so a machine without fonts draws the same figures.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::campaign::CAMPAIGN_FORMAT;
use crate::error::CliError;
use dem_io::h5::H5Reader;
use dem_io::run_file::FORMAT;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The label of a study's Pareto front: drawn in black, as rings joined by a line.
const PARETO: &str = "Pareto front";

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

/// One figure to draw.
struct Figure {
    name: String,
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<Series>,
    /// A logarithmic x axis.
    log_x: bool,
    /// A logarithmic y axis.
    log_y: bool,
    /// A map of elements instead of curves (`dem indent`'s section).
    map: Option<Box<Map>>,
}

/// Elements drawn as discs coloured by a value, at their true size, axes to
/// the same scale, with a colour bar.
struct Map {
    /// Per element: horizontal and vertical position, radius (the axes'
    /// units), value.
    discs: Vec<[f64; 4]>,
    /// The window: `[x0, x1, y0, y1]` in the axes' units.
    window: [f64; 4],
    /// The colour bar's label.
    bar: String,
}

/// A curve (or points) of a figure.
struct Series {
    label: String,
    x: Vec<f64>,
    y: Vec<f64>,
    /// Markers, not a line.
    points: bool,
}

impl Figure {
    /// A single curve.
    fn line(
        name: String,
        title: String,
        x_label: String,
        y_label: String,
        x: Vec<f64>,
        y: Vec<f64>,
    ) -> Figure {
        Figure {
            name,
            title,
            x_label,
            y_label,
            series: vec![Series {
                label: String::new(),
                x,
                y,
                points: false,
            }],
            log_x: false,
            log_y: false,
            map: None,
        }
    }
}

/// Draws the standard figures of the run file `file` into `dir` (named
/// `STEM_FIGURE.EXT`), or a campaign's figure when `file` is its HDF5 table
/// ([`plot_campaign`]); returns the paths written.
pub fn plot(file: &Path, dir: &Path, formats: &[Format]) -> Result<Vec<PathBuf>, CliError> {
    let r = H5Reader::open(file)?;
    let root = r.attrs("")?;
    match root.get("format").and_then(|v| v.as_str()) {
        Some(FORMAT) => {}
        Some(CAMPAIGN_FORMAT) => return campaign_figure(&r, &root, file, dir, formats),
        other => {
            let is = match other {
                Some(f) => format!("has format \"{f}\""),
                None => "has no format attribute".to_string(),
            };
            return Err(CliError::Input(format!(
                "{} is not a dem run file (format = \"{FORMAT}\") nor a campaign table (\"{CAMPAIGN_FORMAT}\"): it {is}; `dem plot` draws the series of `dem run` outputs, a campaign's table (HDF5 or CSV), a study's CSV and calibration TOML files",
                file.display()
            )));
        }
    }
    let time = r.f64s("series/time")?;
    let (t_factor, t_unit) = time_unit(&time);
    let t_shown: Vec<f64> = time.iter().map(|t| t * t_factor).collect();
    let mut figures = Vec::new();
    let names = r.datasets("series")?;
    if names.iter().any(|n| n == "pressure") {
        let p = r.f64s("series/pressure")?;
        let dv = r.f64s("series/volume_change")?;
        let mut f = Figure::line(
            "pressure_volume".into(),
            "Imposed pressure against volume change".into(),
            "volume change -(V - V0)/V0 (%)".into(),
            "imposed pressure (GPa)".into(),
            dv.iter().map(|v| -100.0 * v).collect(),
            p.iter().map(|v| v / 1e9).collect(),
        );
        // A densifying run: the reference law's cycle to the run's largest pressure.
        if let Some(law) = law_of(&root)? {
            let (x, y) = law_cycle(&law.0, p.iter().copied().fold(0.0, f64::max));
            f.series[0].label = "specimen".into();
            f.series.push(Series {
                label: format!("reference law ({})", law.1),
                x,
                y,
                points: false,
            });
            f.title = "Imposed pressure against volume change, beside the law".into();
        }
        figures.push(f);
    }
    for name in names.iter().filter(|n| *n != "time" && *n != "step") {
        let a = r.dataset_attrs(&format!("series/{name}"))?;
        let text = |k: &str| a.get(k).and_then(|v| v.as_str().map(str::to_string));
        let units = text("units").unwrap_or_default();
        let values = r.f64s(&format!("series/{name}"))?;
        let (factor, unit) = value_unit(name, &units, &values);
        let words = name.replace('_', " ");
        // The description up to its first comma or colon: what it is, in words.
        let what = text("description")
            .map(|d| d.split([',', ':']).next().unwrap_or("").trim().to_string())
            .filter(|d| !d.is_empty())
            .unwrap_or_else(|| words.clone());
        figures.push(Figure::line(
            name.clone(),
            format!("{} against time", capitalised(&what)),
            format!("time ({t_unit})"),
            if unit.is_empty() {
                words
            } else {
                format!("{words} ({unit})")
            },
            t_shown.clone(),
            values.iter().map(|v| v * factor).collect(),
        ));
    }
    draw_all(file, dir, formats, &figures)
}

/// The densification law a run or campaign file keeps (`densification_law`, its
/// text, and `densification_law_file`), parsed, with the file's name.
fn law_of(
    attrs: &std::collections::HashMap<String, hdf5_pure::AttrValue>,
) -> Result<Option<(dem_densify::ReferenceLaw, String)>, CliError> {
    let Some(text) = attrs.get("densification_law").and_then(|v| v.as_str()) else {
        return Ok(None);
    };
    let name = attrs
        .get("densification_law_file")
        .and_then(|v| v.as_str())
        .unwrap_or("the run's law");
    let law = crate::law::parse_law(Path::new(name), text)?;
    let shown = Path::new(name)
        .file_name()
        .map_or(name.into(), |f| f.to_string_lossy().into_owned());
    Ok(Some((law, shown)))
}

/// `s` with its first letter upper case.
fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
}

/// The unit a time axis reads best in, from the run's duration: its factor from
/// seconds and its name.
fn time_unit(t: &[f64]) -> (f64, &'static str) {
    let end = t
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0, f64::max);
    if end < 1e-3 {
        (1e6, "\u{b5}s")
    } else if end < 1.0 {
        (1e3, "ms")
    } else {
        (1.0, "s")
    }
}

/// The unit a series column reads best in: its factor from the file's unit and its
/// name. Pressures, forces and energies take the SI prefix that puts their
/// largest magnitude in 1..1000; a volume change is in %; volumes in cm^3 below
/// a cubic metre; other ratios stay ratios (no unit).
fn value_unit(name: &str, units: &str, v: &[f64]) -> (f64, String) {
    let max = v
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(0.0_f64, |m, x| m.max(x.abs()));
    match units {
        "1" | "" if name == "volume_change" => (100.0, "%".into()),
        "1" | "" => (1.0, String::new()),
        "m^3" if max < 1.0 => (1e6, "cm\u{b3}".into()),
        "m^3" => (1.0, "m\u{b3}".into()),
        "Pa" | "N" | "J" => {
            // (smallest magnitude, factor, prefix)
            let prefixes = [
                (1e-9, 1e9, "n"),
                (1e-6, 1e6, "\u{b5}"),
                (1e-3, 1e3, "m"),
                (1.0, 1.0, ""),
                (1e3, 1e-3, "k"),
                (1e6, 1e-6, "M"),
                (1e9, 1e-9, "G"),
                (1e12, 1e-12, "T"),
            ];
            let (_, factor, prefix) = prefixes
                .iter()
                .rev()
                .find(|(p, _, _)| max >= *p)
                .copied()
                .unwrap_or((1.0, 1.0, ""));
            (factor, format!("{prefix}{units}"))
        }
        other => (1.0, other.to_string()),
    }
}

/// The figure of a campaign, from its HDF5 table `table` (`STEM_campaign.h5`):
/// the specimen's permanent volume change against the cycle's largest pressure,
/// the runs that ran to the end as markers, beside the law's own curve (the law
/// the table keeps, evaluated from 0 to the largest peak), as
/// `STEM_campaign_permanent.png` and `.svg` in `dir`.
pub fn plot_campaign(
    table: &Path,
    dir: &Path,
    formats: &[Format],
) -> Result<Vec<PathBuf>, CliError> {
    let r = H5Reader::open(table)?;
    let root = r.attrs("")?;
    if root.get("format").and_then(|v| v.as_str()) != Some(CAMPAIGN_FORMAT) {
        return Err(CliError::Input(format!(
            "{} is not a campaign table (format = \"{CAMPAIGN_FORMAT}\")",
            table.display()
        )));
    }
    campaign_figure(&r, &root, table, dir, formats)
}

/// [`plot_campaign`] of a table already open, its root attributes read.
fn campaign_figure(
    r: &H5Reader,
    root: &std::collections::HashMap<String, hdf5_pure::AttrValue>,
    table: &Path,
    dir: &Path,
    formats: &[Format],
) -> Result<Vec<PathBuf>, CliError> {
    let peaks = r.f64s("campaign/max_pressure")?;
    let permanent = r.f64s("campaign/permanent_volume_change")?;
    let stopped = if r.exists("campaign/stopped/max_pressure") {
        r.f64s("campaign/stopped/max_pressure")?
    } else {
        Vec::new()
    };
    let top = peaks.iter().chain(&stopped).copied().fold(0.0, f64::max);
    let mut series = Vec::new();
    if let Some((law, name)) = law_of(root)? {
        let (x, y): (Vec<f64>, Vec<f64>) = (0..=200)
            .map(|k| {
                let p = top * 1.05 * k as f64 / 200.0;
                (p / 1e9, 100.0 * law.permanent_strain_after_cycle(p))
            })
            .unzip();
        series.push(Series {
            label: format!("reference law ({name})"),
            x,
            y,
            points: false,
        });
    } else {
        // A table written before it kept the law: the law at each peak.
        let law = r.f64s("campaign/law_permanent_strain")?;
        let mut pts: Vec<(f64, f64)> = peaks
            .iter()
            .map(|p| p / 1e9)
            .zip(law.iter().map(|l| 100.0 * l))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        series.push(Series {
            label: "reference law, at the peaks".into(),
            x: pts.iter().map(|p| p.0).collect(),
            y: pts.iter().map(|p| p.1).collect(),
            points: true,
        });
    }
    series.push(Series {
        label: format!("specimen ({} runs)", peaks.len()),
        x: peaks.iter().map(|p| p / 1e9).collect(),
        y: permanent.iter().map(|v| 100.0 * v).collect(),
        points: true,
    });
    let f = Figure {
        name: "permanent".into(),
        title: "Permanent volume change after a hydrostatic cycle".into(),
        x_label: "largest pressure of the cycle (GPa)".into(),
        y_label: "permanent volume change (%)".into(),
        series,
        log_x: false,
        log_y: false,
        map: None,
    };
    draw_all(table, dir, formats, &[f])
}

/// A study's figures: each error (%) against wall time (s), log-log, one marker
/// series per axis and the Pareto front as a line; `STEM_NAME.png/svg` beside the
/// CSV table `table` (named after it).
pub fn plot_study(
    s: &crate::study::Study,
    table: &Path,
    dir: &Path,
    formats: &[Format],
) -> Result<Vec<PathBuf>, CliError> {
    let mut axes: Vec<&str> = Vec::new();
    for r in &s.rows {
        if !axes.contains(&r.axis.as_str()) {
            axes.push(&r.axis);
        }
    }
    let ok = |r: &&crate::study::StudyRow| r.failure.is_none();
    let figures = (0..2)
        .map(|k| {
            let name = s.measure.errors()[k];
            let mut front: Vec<(f64, f64)> = s
                .rows
                .iter()
                .zip(&s.front[k])
                .filter(|(_, on)| **on)
                .map(|(r, _)| (r.seconds, 100.0 * r.errors[k]))
                .collect();
            front.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut series = Vec::new();
            for a in &axes {
                let rows: Vec<_> = s.rows.iter().filter(ok).filter(|r| r.axis == *a).collect();
                series.push(Series {
                    label: a.to_string(),
                    x: rows.iter().map(|r| r.seconds).collect(),
                    y: rows.iter().map(|r| 100.0 * r.errors[k]).collect(),
                    points: true,
                });
            }
            // Last, so that it is drawn over the markers (in black: `draw`).
            series.push(Series {
                label: PARETO.into(),
                x: front.iter().map(|p| p.0).collect(),
                y: front.iter().map(|p| p.1).collect(),
                points: false,
            });
            Figure {
                name: name.into(),
                title: format!("{} against run time", capitalised(&name.replace('_', " "))),
                x_label: "wall time of the run (s)".into(),
                y_label: format!("{} (%)", name.replace('_', " ")),
                series,
                log_x: true,
                log_y: true,
                map: None,
            }
        })
        .collect::<Vec<_>>();
    draw_all(table, dir, formats, &figures)
}

/// The law's hydrostatic cycle to `max_pressure` and back to zero: volume change
/// (%) and pressure (GPa), in strain steps of 1e-4.
fn law_cycle(law: &dem_densify::ReferenceLaw, max_pressure: f64) -> (Vec<f64>, Vec<f64>) {
    let mut state = dem_densify::LawState::default();
    let (mut x, mut y) = (vec![0.0], vec![0.0]);
    let mut eps = 0.0;
    let de = 1e-4;
    while eps < 0.95 {
        eps += de;
        let p = law.respond(eps, &mut state);
        x.push(100.0 * eps);
        y.push(p / 1e9);
        if p >= max_pressure {
            break;
        }
    }
    while eps > 0.0 {
        eps -= de;
        let p = law.respond(eps, &mut state);
        if p <= 0.0 {
            x.push(100.0 * state.permanent_strain);
            y.push(0.0);
            break;
        }
        x.push(100.0 * eps);
        y.push(p / 1e9);
    }
    (x, y)
}

/// The figures of a calibration data file (a `dem calibrate` output or a size
/// study); the same file naming as a run's.
pub fn plot_calibration(
    file: &Path,
    dir: &Path,
    formats: &[Format],
) -> Result<Vec<PathBuf>, CliError> {
    let text = crate::packing_config::read_text(file)?;
    let shown = file.display().to_string();
    let table: toml::Table = toml::from_str(&text)
        .map_err(|e| CliError::Input(format!("{shown}: not a TOML file: {e}")))?;
    let figures = if table.contains_key("calibration") {
        let m =
            crate::calibration::read_moduli_calibration(&text, &shown).map_err(CliError::Input)?;
        calibration_figures(&m.calibration)
    } else if table.contains_key("size_study") {
        size_figures(&text, &shown)?
    } else {
        return Err(CliError::Input(format!(
            "{shown}: `dem plot` draws run files, `dem calibrate` files ([calibration]) and size studies ([size_study]); this TOML has neither table"
        )));
    };
    draw_all(file, dir, formats, &figures)
}

/// `E_M / E_mu` and `nu_M` against `r_tilde`: the points, and the fits over their
/// range.
fn calibration_figures(c: &dem_sim::calibration::Calibration) -> Vec<Figure> {
    let (lo, hi) = c.young.range;
    let grid: Vec<f64> = (0..=100)
        .map(|k| lo + (hi - lo) * k as f64 / 100.0)
        .collect();
    let r: Vec<f64> = c.points.iter().map(|p| p.r_tilde).collect();
    let figure =
        |name: &str, title: &str, y_label: &str, y: Vec<f64>, fit: &dem_sim::calibration::Fit| {
            Figure {
                name: name.into(),
                title: title.into(),
                x_label: "beam radius over the elements' mean radius, r_tilde".into(),
                y_label: y_label.into(),
                series: vec![
                    Series {
                        label: format!("uniaxial tests ({} points)", y.len()),
                        x: r.clone(),
                        y,
                        points: true,
                    },
                    Series {
                        label: format!(
                            "fit, degree {} (RMS residual {:.1e})",
                            fit.polynomial.coefficients.len() - 1,
                            fit.rms_residual
                        ),
                        x: grid.clone(),
                        y: grid.iter().map(|&x| fit.polynomial.eval(x)).collect(),
                        points: false,
                    },
                ],
                log_x: false,
                log_y: false,
                map: None,
            }
        };
    vec![
        figure(
            "young_ratio",
            "Macroscopic over beam Young's modulus (Eq. 7)",
            "E_M / E_mu",
            c.points.iter().map(|p| p.young_ratio).collect(),
            &c.young,
        ),
        figure(
            "poisson",
            "Macroscopic Poisson's ratio (Eq. 7)",
            "nu_M",
            c.points.iter().map(|p| p.poisson).collect(),
            &c.poisson,
        ),
    ]
}

/// A size study: `E_M` of each run against its element count.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SizeStudyFile {
    size_study: SizeStudy,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SizeStudy {
    #[allow(dead_code)]
    command: String,
    runs: Vec<SizeRun>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SizeRun {
    elements: u64,
    #[allow(dead_code)]
    seed: u64,
    scope: String,
    bulk_young: f64,
    nominal_young: f64,
    #[allow(dead_code)]
    bulk_poisson: f64,
    #[allow(dead_code)]
    nominal_poisson: f64,
}

fn size_figures(text: &str, shown: &str) -> Result<Vec<Figure>, CliError> {
    let f: SizeStudyFile = toml::from_str(text)
        .map_err(|e| CliError::Input(format!("{shown}: not a size study: {e}")))?;
    let mut series = Vec::new();
    for scope in ["sample", "interior"] {
        for (reading, pick) in [
            ("bulk", (|r: &SizeRun| r.bulk_young) as fn(&SizeRun) -> f64),
            ("nominal", |r: &SizeRun| r.nominal_young),
        ] {
            let runs: Vec<&SizeRun> = f
                .size_study
                .runs
                .iter()
                .filter(|r| r.scope == scope)
                .collect();
            if runs.is_empty() {
                continue;
            }
            series.push(Series {
                label: format!("{reading} reading, coordination over the {scope}"),
                x: runs.iter().map(|r| r.elements as f64).collect(),
                y: runs.iter().map(|r| pick(r) / 1e9).collect(),
                points: true,
            });
        }
    }
    Ok(vec![Figure {
        name: "young".into(),
        title: "Macroscopic Young's modulus against the element count (Table I beams)".into(),
        x_label: "elements".into(),
        y_label: "E_M (GPa)".into(),
        series,
        log_x: false,
        log_y: false,
        map: None,
    }])
}

/// Draws `figures` into `dir` as `STEM_NAME.EXT`.
fn draw_all(
    file: &Path,
    dir: &Path,
    formats: &[Format],
    figures: &[Figure],
) -> Result<Vec<PathBuf>, CliError> {
    // Made here, once the input has given its figures: a bad input leaves no
    // directory behind.
    crate::commands::make_output_dir(dir)?;
    // Registering the same font twice is harmless.
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| CliError::Failure("the compiled-in font is not a font".into()))?;
    let stem = file
        .file_stem()
        .map_or("run".into(), |s| s.to_string_lossy().into_owned());
    let mut written = Vec::new();
    for f in figures {
        for &format in formats {
            let path = dir.join(format!("{stem}_{}.{}", f.name, format.ext()));
            let size = (900, 650);
            crate::commands::check_output_path(&path)?;
            dem_io::files::not_an_input(&path, &[("input", file)])?;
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

/// A tick label: plain within 1e-3..1e4, else in exponent form; a value within
/// 1e-9 of the axis' span of zero is the zero that rounding missed, drawn as 0.
fn tick(v: f64, span: f64) -> String {
    let a = v.abs();
    if a <= 1e-9 * span {
        "0".into()
    } else if (1e-3..1e4).contains(&a) {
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

/// The corner of the plot whose legend box would cover the fewest of the
/// figures' points (and of the midpoints of its lines), in the axes' own scale:
/// the box is about 0.42 of the width and a line of text per series high.
fn legend_corner(f: &Figure, (log_x, log_y): (bool, bool)) -> SeriesLabelPosition {
    let scaled = |v: f64, log: bool| {
        if log {
            v.max(f64::MIN_POSITIVE).ln()
        } else {
            v
        }
    };
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for s in &f.series {
        let p: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.y)
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(&x, &y)| (scaled(x, log_x), scaled(y, log_y)))
                .collect();
        pts.extend(&p);
        if !s.points {
            pts.extend(
                p.windows(2)
                    .map(|w| ((w[0].0 + w[1].0) / 2.0, (w[0].1 + w[1].1) / 2.0)),
            );
        }
    }
    let span = |v: Vec<f64>| {
        let (lo, hi) = range(&v);
        (lo, (hi - lo).max(f64::MIN_POSITIVE))
    };
    let (x0, dx) = span(pts.iter().map(|p| p.0).collect());
    let (y0, dy) = span(pts.iter().map(|p| p.1).collect());
    let (w, h) = (0.42, 0.06 + 0.05 * f.series.len() as f64);
    let covered = |left: bool, top: bool| {
        pts.iter()
            .filter(|(x, y)| {
                let (u, v) = ((x - x0) / dx, (y - y0) / dy);
                (if left { u <= w } else { u >= 1.0 - w })
                    && (if top { v >= 1.0 - h } else { v <= h })
            })
            .count()
    };
    [
        (SeriesLabelPosition::UpperLeft, covered(true, true)),
        (SeriesLabelPosition::UpperRight, covered(false, true)),
        (SeriesLabelPosition::LowerRight, covered(false, false)),
        (SeriesLabelPosition::LowerLeft, covered(true, false)),
    ]
    .into_iter()
    .min_by_key(|c| c.1)
    .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
}

// Long: one figure, drawn in plotters' order (mesh, series, legend), every call's error mapped where it happens.
fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    if let Some(m) = &f.map {
        return draw_map(root, f, m);
    }
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let xs: Vec<f64> = f.series.iter().flat_map(|s| s.x.iter().copied()).collect();
    let ys: Vec<f64> = f.series.iter().flat_map(|s| s.y.iter().copied()).collect();
    let (y0, y1) = range(&ys);
    let (x_span, y_span) = {
        let (a, b) = range(&xs);
        (b - a, y1 - y0)
    };
    let x_tick = move |v: &f64| tick(*v, x_span);
    let y_tick = move |v: &f64| tick(*v, y_span);
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(&f.title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(90);
    let colours = [
        BLUE,
        RED,
        GREEN,
        MAGENTA,
        CYAN,
        // Not black: a study's Pareto front is.
        RGBColor(200, 0, 120),
        RGBColor(230, 140, 0),
        RGBColor(120, 60, 170),
        RGBColor(140, 90, 40),
        RGBColor(120, 130, 0),
        RGBColor(0, 120, 120),
        RGBColor(128, 128, 128),
    ];
    let legend = f.series.len() > 1;
    let log_range = |v: &[f64]| {
        let lo = v
            .iter()
            .copied()
            .filter(|x| *x > 0.0 && x.is_finite())
            .fold(f64::MAX, f64::min);
        let hi = v
            .iter()
            .copied()
            .filter(|x| x.is_finite())
            .fold(f64::MIN, f64::max);
        if lo <= hi {
            (lo / 1.2, hi * 1.2)
        } else {
            (1.0, 10.0)
        }
    };
    // A log axis over less than a decade would have no labelled tick: linear then.
    let decades = |v: &[f64]| {
        let (lo, hi) = log_range(v);
        hi / lo > 12.0
    };
    let log_axes = (f.log_x && decades(&xs), f.log_y && decades(&ys));
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(f.x_label.as_str())
                .y_desc(f.y_label.as_str())
                .label_style(("sans-serif", 15))
                .x_label_formatter(&x_tick)
                .y_label_formatter(&y_tick)
                .draw()
                .map_err(e)?;
            for (k, s) in f.series.iter().enumerate() {
                // A study's Pareto front in black over its coloured markers.
                let front = s.label == PARETO;
                let colour = if front {
                    BLACK
                } else {
                    colours[k % colours.len()]
                };
                let data = s.x.iter().copied().zip(s.y.iter().copied());
                let drawn = if s.points {
                    chart
                        .draw_series(data.map(|p| Circle::new(p, 4, colour.filled())))
                        .map_err(e)?
                } else if front {
                    // Rings as well as the line: a front of one point is visible.
                    chart
                        .draw_series(
                            data.clone()
                                .map(|p| Circle::new(p, 8, colour.stroke_width(2))),
                        )
                        .map_err(e)?;
                    chart
                        .draw_series(LineSeries::new(data, colour.stroke_width(2)))
                        .map_err(e)?
                } else {
                    chart
                        .draw_series(LineSeries::new(data, colour.stroke_width(2)))
                        .map_err(e)?
                };
                if legend {
                    // The legend shows a marker for markers, a line for a line.
                    let points = s.points;
                    drawn.label(s.label.as_str()).legend(move |(x, y)| {
                        let marker = if front {
                            Circle::new((x + 10, y), 6, colour.stroke_width(2))
                        } else {
                            Circle::new((x + 10, y), if points { 4 } else { 0 }, colour.filled())
                        };
                        let line = PathElement::new(
                            if points {
                                vec![]
                            } else {
                                vec![(x, y), (x + 20, y)]
                            },
                            colour.stroke_width(3),
                        );
                        EmptyElement::at((0, 0)) + marker + line
                    });
                }
            }
            if legend {
                chart
                    .configure_series_labels()
                    .position(legend_corner(f, log_axes))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 14))
                    .draw()
                    .map_err(e)?;
            }
        }};
    }
    match log_axes {
        (true, true) => {
            let ((x0, x1), (y0, y1)) = (log_range(&xs), log_range(&ys));
            finish!(
                builder
                    .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                    .map_err(e)?
            );
        }
        (true, false) => {
            let (x0, x1) = log_range(&xs);
            finish!(
                builder
                    .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                    .map_err(e)?
            );
        }
        (false, true) => {
            let ((x0, x1), (y0, y1)) = (range(&xs), log_range(&ys));
            finish!(
                builder
                    .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                    .map_err(e)?
            );
        }
        (false, false) => {
            let (x0, x1) = range(&xs);
            finish!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(e)?);
        }
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Viridis (matplotlib's perceptually uniform map, readable in grey), at ten
/// evenly spaced points, interpolated linearly.
const VIRIDIS: [(u8, u8, u8); 10] = [
    (0x44, 0x01, 0x54),
    (0x48, 0x28, 0x78),
    (0x3e, 0x49, 0x89),
    (0x31, 0x68, 0x8e),
    (0x26, 0x82, 0x8e),
    (0x1f, 0x9e, 0x89),
    (0x35, 0xb7, 0x79),
    (0x6e, 0xce, 0x58),
    (0xb5, 0xde, 0x2b),
    (0xfd, 0xe7, 0x25),
];

/// The colour of `t` in `[0, 1]` on [`VIRIDIS`].
fn viridis(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let u = x - k as f64;
    let mix = |a: u8, b: u8| (a as f64 + u * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

// Long: the map's chart to the same scale on both axes, its discs, and the colour bar beside it.
fn draw_map<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    f: &Figure,
    m: &Map,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let (w, _) = root.dim_in_pixel();
    let (left, right) = root.split_horizontally(w as i32 - 150);
    let [x0, x1, y0, y1] = m.window;
    let hi = m.discs.iter().map(|d| d[3]).fold(0.0, f64::max);
    let lo = m.discs.iter().map(|d| d[3]).fold(hi, f64::min).min(0.0);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut chart = ChartBuilder::on(&left)
        .caption(&f.title, ("sans-serif", 22))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    let (xs, ys) = (x1 - x0, y1 - y0);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(f.x_label.as_str())
        .y_desc(f.y_label.as_str())
        .label_style(("sans-serif", 15))
        .x_label_formatter(&|v| tick(*v, xs))
        .y_label_formatter(&|v| tick(*v, ys))
        .draw()
        .map_err(e)?;
    let (pw, _) = chart.plotting_area().dim_in_pixel();
    let px_per_unit = pw as f64 / xs;
    chart
        .draw_series(m.discs.iter().map(|d| {
            let size = (d[2] * px_per_unit).max(1.0);
            Circle::new((d[0], d[1]), size, viridis((d[3] - lo) / span).filled())
        }))
        .map_err(e)?;
    // The colour bar: 100 bands from the smallest value to the largest.
    let mut bar = ChartBuilder::on(&right)
        .margin_top(60)
        .margin_bottom(70)
        .margin_right(10)
        .y_label_area_size(70)
        .caption(&m.bar, ("sans-serif", 14))
        .build_cartesian_2d(0.0..1.0, lo..lo + span)
        .map_err(e)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 13))
        .y_label_formatter(&|v| tick(*v, span))
        .draw()
        .map_err(e)?;
    bar.draw_series((0..100).map(|k| {
        let (a, b) = (k as f64 / 100.0, (k + 1) as f64 / 100.0);
        Rectangle::new(
            [(0.0, lo + a * span), (1.0, lo + b * span)],
            viridis((a + b) / 2.0).filled(),
        )
    }))
    .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// A length unit for values up to `max` (m): the factor to it and its name.
fn length_unit(max: f64) -> (f64, &'static str) {
    match max.abs() {
        m if m < 1e-6 => (1e9, "nm"),
        m if m < 1e-3 => (1e6, "um"),
        m if m < 1.0 => (1e3, "mm"),
        _ => (1.0, "m"),
    }
}

/// `dem indent`'s figures of `a` (from the run file `file`) into `dir`:
/// `STEM_load_depth` (the curve, and the Oliver-Pharr fit of its unloading
/// branch with the tangent at the start of unloading) and `STEM_section` (the
/// map of the section through the axis).
pub fn plot_indentation(
    file: &Path,
    a: &crate::indent::Indentation,
    dir: &Path,
    formats: &[Format],
) -> Result<Vec<PathBuf>, CliError> {
    let h_max = a.curve.iter().map(|p| p[0]).fold(0.0, f64::max);
    let f_max = a.curve.iter().map(|p| p[1]).fold(0.0, f64::max);
    let (hf, hu) = length_unit(h_max);
    let (ff, fu) = match f_max {
        f if f < 1e-3 => (1e6, "uN"),
        f if f < 1.0 => (1e3, "mN"),
        f if f < 1e3 => (1.0, "N"),
        _ => (1e-3, "kN"),
    };
    // The loaded part only: before the first contact the depth is negative.
    let shown: Vec<[f64; 2]> = a
        .curve
        .iter()
        .filter(|p| p[0] >= 0.0 || p[1] > 0.0)
        .copied()
        .collect();
    let mut curve = Figure::line(
        "load_depth".into(),
        format!(
            "Load against depth: {}",
            crate::indent::shape_words(&a.indenter.indenter)
        ),
        format!("depth from first contact h ({hu})"),
        format!("indenter force P ({fu})"),
        shown.iter().map(|p| p[0] * hf).collect(),
        shown.iter().map(|p| p[1] * ff).collect(),
    );
    curve.series[0].label = "run".into();
    if let Ok(op) = &a.analysis {
        let h_low = op.final_depth + (a.fraction * op.max_load / op.alpha).powf(1.0 / op.exponent);
        let hs: Vec<f64> = (0..=50)
            .map(|k| h_low + (op.max_depth - h_low) * k as f64 / 50.0)
            .collect();
        curve.series.push(Series {
            label: format!(
                "Oliver-Pharr fit: H = {:.3} GPa, E_r = {:.3} GPa",
                op.hardness / 1e9,
                op.reduced_modulus / 1e9
            ),
            x: hs.iter().map(|h| h * hf).collect(),
            y: hs
                .iter()
                .map(|h| op.alpha * (h - op.final_depth).max(0.0).powf(op.exponent) * ff)
                .collect(),
            points: false,
        });
        // The tangent of slope S from the maximum down to no load.
        let h_s = op.max_depth - op.max_load / op.stiffness;
        curve.series.push(Series {
            label: format!("contact stiffness S = {:.3e} N/m", op.stiffness),
            x: vec![h_s * hf, op.max_depth * hf],
            y: vec![0.0, op.max_load * ff],
            points: false,
        });
    }
    let mut figures = vec![curve];
    if let Some(m) = &a.map {
        let (lf, lu) = length_unit(
            m.elements
                .iter()
                .map(|d| d[0].abs().max(d[1].abs()))
                .fold(0.0, f64::max),
        );
        // The window: the specimen's section about the axis, twice as wide as the
        // field's extent where it is not zero, and at least four contact radii.
        let reach = (a.indenter.indenter.projected_area(h_max.max(0.0)).max(0.0)
            / std::f64::consts::PI)
            .sqrt();
        let extent = m
            .elements
            .iter()
            .map(|d| d[0].abs().max(-d[1] / 1.6))
            .fold(0.0, f64::max);
        let nonzero = m
            .elements
            .iter()
            .filter(|d| d[3] != 0.0)
            .map(|d| d[0].abs().max(-d[1]))
            .fold(0.0, f64::max);
        let half = (2.0 * nonzero).max(4.0 * reach).min(extent);
        let inside = |d: &&[f64; 4]| d[0].abs() <= half && d[1] >= -1.6 * half;
        let discs: Vec<[f64; 4]> = m
            .elements
            .iter()
            .filter(inside)
            .map(|d| [d[0] * lf, d[1] * lf, d[2] * lf, d[3]])
            .collect();
        let pad = 0.1 * half * lf;
        let (name, bar) = match m.field {
            "permanent_strain" => (
                "permanent volumetric strain",
                "permanent strain".to_string(),
            ),
            _ => ("pressure", "pressure (Pa)".to_string()),
        };
        figures.push(Figure {
            name: "section".into(),
            title: format!(
                "{} on the axial section, t = {:.3e} s{}",
                capitalised(name),
                m.time,
                if nonzero == 0.0 {
                    " (zero everywhere)"
                } else {
                    ""
                }
            ),
            x_label: format!("across the section ({lu})"),
            y_label: format!("along the axis from the surface ({lu})"),
            series: Vec::new(),
            log_x: false,
            log_y: false,
            map: Some(Box::new(Map {
                window: [
                    -half * lf - pad,
                    half * lf + pad,
                    -1.6 * half * lf - pad,
                    pad + 0.1 * half * lf,
                ],
                discs,
                bar,
            })),
        });
    }
    draw_all(file, dir, formats, &figures)
}

#[cfg(test)]
mod tests {
    use super::{Figure, SeriesLabelPosition, legend_corner, tick, time_unit, value_unit};

    #[test]
    fn the_legend_goes_where_the_curves_are_not() {
        let line = |x: Vec<f64>, y: Vec<f64>| {
            Figure::line(
                String::new(),
                String::new(),
                String::new(),
                String::new(),
                x,
                y,
            )
        };
        let t: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
        // Rising: the upper left is empty.
        let rising = line(t.clone(), t.clone());
        assert!(matches!(
            legend_corner(&rising, (false, false)),
            SeriesLabelPosition::UpperLeft
        ));
        // Falling: the upper right.
        let falling = line(t.clone(), t.iter().map(|x| 1.0 - x).collect());
        assert!(matches!(
            legend_corner(&falling, (false, false)),
            SeriesLabelPosition::UpperRight
        ));
        // A load-unload loop that fills the top right and the bottom (the main
        // job's pressure against volume change): the upper left.
        let mut x: Vec<f64> = t.iter().map(|v| 0.4 * v).collect();
        x.extend(t.iter().map(|v| 0.4 + 0.6 * v));
        let mut y: Vec<f64> = t.iter().map(|v| 0.2 * v).collect();
        y.extend(t.iter().map(|v| 0.2 + 0.8 * v));
        assert!(matches!(
            legend_corner(&line(x, y), (false, false)),
            SeriesLabelPosition::UpperLeft
        ));
    }

    #[test]
    fn axes_read_in_units_a_reader_takes_in() {
        // A tick that rounding left at 1e-20 of a 25-unit axis is zero.
        assert_eq!(tick(1.36e-20, 25.0), "0");
        assert_eq!(tick(2.5, 25.0), "2.5");
        assert_eq!(tick(2.5e-7, 1e-6), "2.50e-7");
        assert_eq!(time_unit(&[0.0, 6e-4]), (1e6, "\u{b5}s"));
        assert_eq!(time_unit(&[0.0, 0.2]), (1e3, "ms"));
        assert_eq!(time_unit(&[0.0, 3.0]), (1.0, "s"));
        assert_eq!(
            value_unit("pressure", "Pa", &[0.0, 2.5e10]),
            (1e-9, "GPa".into())
        );
        assert_eq!(value_unit("pressure", "Pa", &[-3e5]), (1e-3, "kPa".into()));
        assert_eq!(
            value_unit("kinetic_energy", "J", &[1.5e-3]),
            (1e3, "mJ".into())
        );
        assert_eq!(
            value_unit("volume_change", "1", &[-0.17]),
            (100.0, "%".into())
        );
        assert_eq!(
            value_unit("energy_balance", "1", &[1e-8]),
            (1.0, String::new())
        );
        assert_eq!(
            value_unit("volume", "m^3", &[5.2e-4]),
            (1e6, "cm\u{b3}".into())
        );
        // Nothing finite to scale by: the file's unit as it is.
        assert_eq!(
            value_unit("pressure", "Pa", &[f64::NAN]),
            (1.0, "Pa".into())
        );
    }
}
