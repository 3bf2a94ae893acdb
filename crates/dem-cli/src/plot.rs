//! `dem plot`: the standard figures of a run file, as PNG and SVG (plotters).
//!
//! - `pressure_volume`: imposed pressure against the volume change, when the run
//!   is loaded by a pressure;
//! - one figure per scalar series against time.
//!
//! And of the calibration data files (docs/calibration.md): a `dem calibrate` file
//! gives `young_ratio` (`E_M / E_mu` against `r_tilde`, the points and the fit) and
//! `poisson` (`nu_M` against `r_tilde`); a size study
//! (`data/calibration/size_study.toml`) gives `young` (`E_M` against the element
//! count, by coordination scope and reading).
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
        }
    }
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
        let mut f = Figure::line(
            "pressure_volume".into(),
            "imposed pressure against volume change".into(),
            "volume change -(V - V0)/V0 (%)".into(),
            "pressure (GPa)".into(),
            dv.iter().map(|v| -100.0 * v).collect(),
            p.iter().map(|v| v / 1e9).collect(),
        );
        // A densifying run: the reference law's cycle to the run's largest pressure.
        if let Some(text) = root.get("densification_law").and_then(|v| v.as_str()) {
            let name = root
                .get("densification_law_file")
                .and_then(|v| v.as_str())
                .unwrap_or("the run's law");
            let law = crate::law::parse_law(Path::new(name), text)?;
            let name = Path::new(name)
                .file_name()
                .map_or(name.into(), |f| f.to_string_lossy());
            let (x, y) = law_cycle(&law, p.iter().copied().fold(0.0, f64::max));
            f.series[0].label = "specimen".into();
            f.series.push(Series {
                label: format!("reference law ({name})"),
                x,
                y,
                points: false,
            });
            f.title = "imposed pressure against volume change, beside the law".into();
        }
        figures.push(f);
    }
    for name in names.iter().filter(|n| *n != "time" && *n != "step") {
        let units = r
            .dataset_attrs(&format!("series/{name}"))?
            .get("units")
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        figures.push(Figure::line(
            name.clone(),
            format!("{name} against time"),
            "time (s)".into(),
            format!("{name} ({units})"),
            time.clone(),
            r.f64s(&format!("series/{name}"))?,
        ));
    }
    draw_all(file, dir, formats, &figures)
}

/// The figure of a campaign: the specimen's permanent volume change against the
/// cycle's largest pressure, beside the law's prediction, as
/// `STEM_permanent.png` and `.svg` beside the campaign's table `STEM.h5`.
pub fn plot_campaign(
    rows: &[crate::campaign::CampaignRow],
    table: &Path,
) -> Result<Vec<PathBuf>, CliError> {
    let done: Vec<&crate::campaign::CampaignRow> =
        rows.iter().filter(|r| r.failure.is_none()).collect();
    let mut law_x: Vec<f64> = rows.iter().map(|r| r.max_pressure / 1e9).collect();
    law_x.sort_by(f64::total_cmp);
    let law_y = law_x
        .iter()
        .map(|&p| {
            rows.iter()
                .find(|r| r.max_pressure / 1e9 == p)
                .map_or(f64::NAN, |r| 100.0 * r.law)
        })
        .collect();
    let f = Figure {
        name: "permanent".into(),
        title: "permanent volume change after a hydrostatic cycle".into(),
        x_label: "largest pressure of the cycle (GPa)".into(),
        y_label: "permanent volume change (%)".into(),
        series: vec![
            Series {
                label: "reference law".into(),
                x: law_x,
                y: law_y,
                points: false,
            },
            Series {
                label: "specimen".into(),
                x: done.iter().map(|r| r.max_pressure / 1e9).collect(),
                y: done.iter().map(|r| 100.0 * r.permanent).collect(),
                points: true,
            },
        ],
        log_x: false,
        log_y: false,
    };
    let dir = table.parent().unwrap_or(Path::new("."));
    draw_all(table, dir, &[Format::Png, Format::Svg], &[f])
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
            let mut series = vec![Series {
                label: "Pareto front".into(),
                x: front.iter().map(|p| p.0).collect(),
                y: front.iter().map(|p| p.1).collect(),
                points: false,
            }];
            for a in &axes {
                let rows: Vec<_> = s.rows.iter().filter(ok).filter(|r| r.axis == *a).collect();
                series.push(Series {
                    label: a.to_string(),
                    x: rows.iter().map(|r| r.seconds).collect(),
                    y: rows.iter().map(|r| 100.0 * r.errors[k]).collect(),
                    points: true,
                });
            }
            Figure {
                name: name.into(),
                title: format!("{} against run time", name.replace('_', " ")),
                x_label: "wall time of the run (s)".into(),
                y_label: format!("{} (%)", name.replace('_', " ")),
                series,
                log_x: true,
                log_y: true,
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
    if !dir.is_dir() {
        return Err(CliError::Input(format!(
            "output directory {} does not exist",
            dir.display()
        )));
    }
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
                x_label: "r_tilde".into(),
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
            }
        };
    vec![
        figure(
            "young_ratio",
            "E_M / E_mu against r_tilde (Eq. 7)",
            "E_M / E_mu",
            c.points.iter().map(|p| p.young_ratio).collect(),
            &c.young,
        ),
        figure(
            "poisson",
            "nu_M against r_tilde (Eq. 7)",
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
        title: "E_M against the element count (Table I beams)".into(),
        x_label: "elements".into(),
        y_label: "E_M (GPa)".into(),
        series,
        log_x: false,
        log_y: false,
    }])
}

/// Draws `figures` into `dir` as `STEM_NAME.EXT`.
fn draw_all(
    file: &Path,
    dir: &Path,
    formats: &[Format],
    figures: &[Figure],
) -> Result<Vec<PathBuf>, CliError> {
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

// Long: one figure, drawn in plotters' order (mesh, series, legend), every call's error mapped where it happens.
fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let xs: Vec<f64> = f.series.iter().flat_map(|s| s.x.iter().copied()).collect();
    let ys: Vec<f64> = f.series.iter().flat_map(|s| s.y.iter().copied()).collect();
    let (y0, y1) = range(&ys);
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
        BLACK,
        RGBColor(230, 140, 0),
        RGBColor(120, 60, 170),
        RGBColor(140, 90, 40),
        RGBColor(120, 130, 0),
        RGBColor(0, 120, 120),
        RGBColor(128, 128, 128),
    ];
    let legend = f.series.len() > 1;
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(f.x_label.as_str())
                .y_desc(f.y_label.as_str())
                .label_style(("sans-serif", 15))
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .draw()
                .map_err(e)?;
            for (k, s) in f.series.iter().enumerate() {
                let colour = colours[k % colours.len()];
                let data = s.x.iter().copied().zip(s.y.iter().copied());
                let drawn = if s.points {
                    chart
                        .draw_series(data.map(|p| Circle::new(p, 4, colour.filled())))
                        .map_err(e)?
                } else {
                    chart
                        .draw_series(LineSeries::new(data, colour.stroke_width(2)))
                        .map_err(e)?
                };
                if legend {
                    drawn.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                    });
                }
            }
            if legend {
                // The corner the first curve leaves empty: upper left when it rises.
                let s = &f.series[0];
                let rises = s.x.len() > 1
                    && (s.y[s.y.len() - 1] - s.y[0]) * (s.x[s.x.len() - 1] - s.x[0]) > 0.0;
                chart
                    .configure_series_labels()
                    .position(if rises {
                        SeriesLabelPosition::UpperLeft
                    } else {
                        SeriesLabelPosition::UpperRight
                    })
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 14))
                    .draw()
                    .map_err(e)?;
            }
        }};
    }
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
    match (f.log_x && decades(&xs), f.log_y && decades(&ys)) {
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
