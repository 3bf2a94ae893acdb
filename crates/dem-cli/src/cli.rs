//! Command-line arguments (clap) and dispatch.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

use crate::commands::{PackArgs, inspect_text, run_inspect, run_pack};
use crate::error::CliError;
use crate::packing_config::PackingFlags;

/// Bonded discrete element simulator for brittle continua (cohesive beams,
/// André et al. 2012; virial densification, Jebahi et al. 2017).
#[derive(Debug, Parser)]
#[command(name = "dem", version, about, propagate_version = true)]
pub struct Cli {
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true, value_name = "N")]
    pub threads: Option<usize>,
    /// Print nothing but errors.
    #[arg(short, long, global = true)]
    pub quiet: bool,
    /// Log what the run does on standard error (-v: stages, -vv: details).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    #[command(subcommand)]
    /// The subcommand.
    pub command: Command,
}

#[derive(Debug, Subcommand)]
/// The subcommands.
pub enum Command {
    /// Pack spheres into a domain, bond them, check the result, write HDF5.
    Pack(Box<PackCmd>),
    /// Print the homogeneity and isotropy checks of a domain file; exit 1 if one fails.
    Inspect(InspectCmd),
    /// Run a scene: build its pipeline, step it, write the HDF5 run file as it goes.
    Run(RunCmd),
    /// Check a scene without running it: the resolved pipeline, time step, step
    /// count, memory and run-time estimates.
    Check(CheckCmd),
    /// Draw the standard figures of a run file (pressure against volume change,
    /// every scalar series against time) as PNG and SVG.
    Plot(PlotCmd),
    /// Analyse an indentation run: the load-depth curve, hardness and reduced
    /// modulus by Oliver and Pharr's method, and the map of the section through
    /// the indenter's axis (figures as PNG and SVG)
    Indent(IndentCmd),
    /// The micro-macro relations of Eq. 7 (r_tilde = f(nu_M), E_mu = g(r_tilde) E_M)
    /// from a sweep of uniaxial tests, written as a calibration file.
    Calibrate(CalibrateCmd),
    /// The shape correction c of Eq. 17 from a run under hydrostatic pressure with
    /// the virial stage (volume "boundary_corrected"): specimen / imposed pressure.
    CalibrateShape(CalibrateShapeCmd),
    /// Write a domain file as a LAMMPS data file (BPM package, atom style
    /// bpm/sphere), so that the same bonded sample runs in LAMMPS; or a run file's
    /// trajectory as an H5MD file (MDAnalysis, VMD) or as the XDMF sidecar
    /// ParaView opens.
    Export(ExportCmd),
    /// Check a densification law (a material file, `data/materials/*.toml`) and
    /// print it with the permanent volume change of hydrostatic cycles.
    Law(LawCmd),
    /// Run a densifying scene's load-unload cycle scaled to each maximum pressure
    /// and tabulate the permanent volume change beside the law's (CSV, HDF5, figure).
    Campaign(CampaignCmd),
    /// Error against run time: a base scene run once per value of each axis of a
    /// study file; a CSV table and figures with the Pareto front.
    Study(StudyCmd),
}

#[derive(Debug, Args)]
/// `dem study`.
pub struct StudyCmd {
    /// Study file (`data/studies/*.toml`).
    pub spec: PathBuf,
    /// Directory for the runs, the table and the figures (default: the current
    /// one; made if absent).
    #[arg(short, long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Continue a study stopped early: each run whose file is in DIR resumes from
    /// its last checkpoint (a finished one is read back); the others run.
    #[arg(long)]
    pub resume: bool,
}

/// The peak pressures of `dem law` and `dem campaign` by default (Pa): the
/// issue's series, across the onset, the range and saturation.
const PEAKS: &str = "5e9,8e9,10e9,12e9,14e9,16e9,18e9,20e9,22e9,25e9,30e9";

/// The peak pressures of `dem law` and `dem campaign`.
#[derive(Debug, Args)]
pub struct Peaks {
    /// Peak pressures of the cycles (Pa), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = PEAKS,
        allow_negative_numbers = true
    )]
    pub max_pressure: Vec<f64>,
}

#[derive(Debug, Args)]
/// `dem campaign`.
pub struct CampaignCmd {
    /// Scene file with a pressure cycle and a [densification] table.
    pub scene: PathBuf,
    /// The cycles' peak pressures.
    #[command(flatten)]
    pub peaks: Peaks,
    /// Runs at once (default: the cores; each gets cores / jobs threads).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Directory for the runs, the table and the figure (default: the current
    /// one; made if absent).
    #[arg(short, long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Continue a campaign stopped early: each run whose file is in DIR resumes
    /// from its last checkpoint (a finished one is read back); the others run.
    #[arg(long)]
    pub resume: bool,
}

#[derive(Debug, Args)]
/// `dem law`.
pub struct LawCmd {
    /// Material file.
    pub file: PathBuf,
    /// The cycles' peak pressures.
    #[command(flatten)]
    pub peaks: Peaks,
}

#[derive(Debug, Args)]
/// `dem export`.
pub struct ExportCmd {
    /// A domain file written by `dem pack` (`--format lammps`), or a run file
    /// written by `dem run` (`h5md`, `xdmf`).
    pub file: PathBuf,
    /// What to write.
    #[arg(long, value_enum, default_value_t = ExportFormat::Lammps)]
    pub format: ExportFormat,
    /// The output file: needed for `lammps`; `h5md` writes FILE with the extension
    /// `.h5md` without it; a directory puts that name (`.data` for `lammps`) in
    /// it; `xdmf` always writes its sidecar beside the run file (it names the run
    /// file's datasets by the file's name).
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Element density (kg/m^3) of the LAMMPS atoms; silica at volume fraction
    /// 0.68: 2200 / 0.68.
    #[arg(long, default_value_t = 3235.294, allow_negative_numbers = true)]
    pub density: f64,
    /// The H5MD file's author (`/h5md/author@name`).
    #[arg(long, default_value = "unknown")]
    pub author: String,
    /// The H5MD positions' unit: `m` keeps the run file's values; `nm` (times
    /// 1e9) is for MDAnalysis, whose H5MD reader knows no metre.
    #[arg(long, value_enum, default_value_t = PositionUnitArg::M)]
    pub position_unit: PositionUnitArg,
}

/// `--position-unit`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[allow(missing_docs)]
pub enum PositionUnitArg {
    M,
    Nm,
}

/// What `dem export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// A LAMMPS data file of a domain file's sample.
    Lammps,
    /// A run's frames and series as an H5MD 1.1 file.
    H5md,
    /// A run's XDMF sidecar (`RUN.xdmf`), for ParaView.
    Xdmf,
}

#[derive(Debug, Args)]
/// `dem calibrate`.
pub struct CalibrateCmd {
    /// Output calibration file; a directory puts `calibration.toml` in it.
    #[arg(short, long, value_name = "FILE", default_value = "calibration.toml")]
    pub output: PathBuf,
    /// Elements per sample (a 10 x 10 x 20 mm box).
    #[arg(long, default_value_t = 10_000)]
    pub n: usize,
    /// Packing seeds, one sample each.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub seeds: Vec<u64>,
    /// The r_tilde of the sweep (default 0.2 to 1.0 by 0.1).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub r_tilde: Option<Vec<f64>>,
}

#[derive(Debug, Args)]
/// `dem calibrate-shape`.
pub struct CalibrateShapeCmd {
    /// Run file written by `dem run`.
    pub file: PathBuf,
}

#[derive(Debug, Args)]
/// `dem plot`.
pub struct PlotCmd {
    /// Run file written by `dem run`, a calibration data file (`dem calibrate`
    /// output, a size study), or a study's CSV table (`dem study`).
    pub file: PathBuf,
    /// Directory for the figures (default: the file's; made if absent).
    #[arg(short, long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Image formats (default both).
    #[arg(long, value_enum, num_args = 1.., value_delimiter = ',')]
    pub format: Option<Vec<ImageFormat>>,
}

#[derive(Debug, Args)]
/// `dem indent`.
pub struct IndentCmd {
    /// Run file written by `dem run` on a scene with a [[loading.indenter]].
    pub file: PathBuf,
    /// The unloading fit starts from this fraction of the maximum load (Oliver
    /// and Pharr fit the upper part of the unloading branch).
    #[arg(long, default_value_t = 0.5, value_name = "F")]
    pub fraction: f64,
    /// Directory for the figures (default: the file's; made if absent).
    #[arg(short, long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Image formats (default both).
    #[arg(long, value_enum, num_args = 1.., value_delimiter = ',')]
    pub format: Option<Vec<ImageFormat>>,
    /// The section map's field: `permanent-strain` (the last frame's: the
    /// densified zone after unloading) or `pressure` (the frame nearest the
    /// maximum load).
    #[arg(long, value_enum, default_value = "permanent-strain")]
    pub field: MapFieldArg,
    /// Compare the loading with the elastic contact on a layer bonded to a
    /// rigid base (Hertz's sphere or Sneddon's sharp cone, solved for the
    /// layer): Z is the base's plane, its coordinate along the indenter's axis
    /// (m), e.g. the plane below which the scene holds its elements.
    #[arg(long, value_name = "Z", allow_negative_numbers = true)]
    pub layer_base: Option<f64>,
    /// Print the results as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The fields `dem indent` maps.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
// Doc comments on the variants would become help text.
#[allow(missing_docs)]
pub enum MapFieldArg {
    PermanentStrain,
    Pressure,
}

/// Figure formats (`png`, `svg`).
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
// Doc comments on the variants would become help text in `dem plot --help`.
#[allow(missing_docs)]
pub enum ImageFormat {
    Png,
    Svg,
}

#[derive(Debug, Args)]
/// `dem run`.
pub struct RunCmd {
    /// Scene TOML file.
    pub scene: PathBuf,
    /// Output HDF5 file (overrides `output.file`); a directory puts the scene's
    /// file name in it.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Continue the run in the output file from its last checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Stop after this many steps (resumable with --resume).
    #[arg(long, value_name = "STEPS")]
    pub stop_after: Option<u64>,
    /// Also write FILE.xdmf so that ParaView opens the frames.
    #[arg(long)]
    pub xdmf: bool,
    /// Print the summary as one JSON object (also under `-q`).
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
/// `dem check`.
pub struct CheckCmd {
    /// Scene TOML file.
    pub scene: PathBuf,
    /// Output HDF5 file (overrides `output.file`); a directory puts the scene's
    /// file name in it.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Print the resolved plan as JSON (material included) instead of the report.
    #[arg(long)]
    pub json: bool,
    /// Also say how the sample would be cut over this many ranks: contiguous
    /// Morton ranges on the load pass's segments, each rank's ghosts, the cut bonds
    /// and the halo a step sends.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub ranks: Option<u32>,
}

#[derive(Debug, Args)]
/// `dem pack`.
pub struct PackCmd {
    /// TOML file with a [packing] table; flags override its values.
    #[arg(short, long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Output HDF5 file; a directory puts `domain.h5` in it.
    #[arg(short, long, value_name = "FILE", default_value = "domain.h5")]
    pub output: PathBuf,
    /// Domain shape: sphere, box or cylinder.
    #[arg(long)]
    pub shape: Option<String>,
    /// Sphere or cylinder diameter (m).
    #[arg(long, allow_negative_numbers = true)]
    pub diameter: Option<f64>,
    /// Box edge lengths x,y,z (m).
    #[arg(long, value_delimiter = ',', num_args = 1.., allow_negative_numbers = true)]
    pub lengths: Option<Vec<f64>>,
    /// Cylinder height (m).
    #[arg(long, allow_negative_numbers = true)]
    pub height: Option<f64>,
    /// Number of elements.
    #[arg(short = 'n', long = "n", allow_negative_numbers = true)]
    pub n: Option<i64>,
    /// Polydispersity: radii uniform on [r(1-chi), r(1+chi)].
    #[arg(long, allow_negative_numbers = true)]
    pub chi: Option<f64>,
    /// Target volume fraction (sphere volume / domain volume).
    #[arg(long, allow_negative_numbers = true)]
    pub volume_fraction: Option<f64>,
    /// Target mean coordination (bonds per element).
    #[arg(long, allow_negative_numbers = true)]
    pub coordination: Option<f64>,
    /// Which elements the coordination is the mean over: sample or interior.
    #[arg(long)]
    pub coordination_scope: Option<String>,
    /// Random seed.
    #[arg(long, allow_negative_numbers = true)]
    pub seed: Option<i64>,
    /// RMS net force that ends the compaction (units of stiffness x mean radius).
    #[arg(long, allow_negative_numbers = true)]
    pub force_tolerance: Option<f64>,
    /// Iteration cap of the compaction.
    #[arg(long, allow_negative_numbers = true)]
    pub max_iterations: Option<i64>,
}

#[derive(Debug, Args)]
/// `dem inspect`.
pub struct InspectCmd {
    /// Domain file written by `dem pack`.
    pub file: PathBuf,
    /// Print JSON instead of a table (also under `-q`, which otherwise prints
    /// nothing: the exit code says whether every check passed).
    #[arg(long)]
    pub json: bool,
}

pub use crate::error::{EXIT_INTERRUPTED, STOP};
pub use dem_scene::MAX_THREADS;

/// Runs the parsed command; returns the exit code (0 success, 1 failed checks,
/// 130 a run stopped by Ctrl-C).
pub fn run(cli: Cli) -> Result<i32, CliError> {
    let level = match (cli.quiet, cli.verbose) {
        (true, _) => tracing::Level::ERROR,
        (false, 0) => tracing::Level::WARN,
        (false, 1) => tracing::Level::INFO,
        (false, _) => tracing::Level::DEBUG,
    };
    let _ = tracing_subscriber::fmt()
        .with_max_level(level)
        .with_writer(std::io::stderr)
        .with_target(false)
        // Colour codes only for a terminal: a pipe or a log file gets plain text
        // (and NO_COLOR turns them off there too).
        .with_ansi(std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none())
        .try_init();
    crate::error::PROGRESS.store(
        !cli.quiet && std::io::stderr().is_terminal(),
        std::sync::atomic::Ordering::Relaxed,
    );
    if let Some(t) = cli.threads {
        if !(1..=MAX_THREADS).contains(&t) {
            return Err(CliError::Input(format!(
                "`--threads` = {t} is not allowed: expected 1 to {MAX_THREADS} (results do not depend on it; the cores are {})",
                std::thread::available_parallelism().map_or(1, |n| n.get())
            )));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| CliError::Failure(format!("cannot start {t} threads: {e}")))?;
    }
    // Ctrl-C raises STOP: a packing stops within an iteration, a run checkpoints.
    if matches!(
        cli.command,
        Command::Pack(_)
            | Command::Run(_)
            | Command::Campaign(_)
            | Command::Study(_)
            | Command::Calibrate(_)
    ) {
        let _ = ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::Relaxed));
    }
    let mut out = std::io::stdout().lock();
    match cli.command {
        Command::Pack(c) => command_pack(c, cli.quiet, &mut out),
        Command::Run(c) => command_run(c, cli.quiet, &mut out),
        Command::Plot(c) => command_plot(c, cli.quiet, &mut out),
        Command::Indent(c) => command_indent(c, cli.quiet, &mut out),
        Command::Campaign(c) => command_campaign(c, cli.quiet, &mut out),
        Command::Study(c) => command_study(c, cli.quiet, &mut out),
        Command::Law(c) => command_law(c, cli.quiet, &mut out),
        Command::Export(c) => command_export(c, cli.quiet, &mut out),
        Command::Calibrate(c) => command_calibrate(c, cli.quiet, &mut out),
        Command::CalibrateShape(c) => command_calibrate_shape(c, cli.quiet, &mut out),
        Command::Check(c) => command_check(c, cli.quiet, &mut out),
        Command::Inspect(c) => command_inspect(c, cli.quiet, &mut out),
    }
}

/// `dem pack`.
fn command_pack(c: Box<PackCmd>, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let args = PackArgs {
        config: c.config,
        output: dem_io::files::output_in(&c.output, Path::new("domain.h5")),
        progress: !quiet && std::io::stderr().is_terminal(),
        flags: PackingFlags {
            shape: c.shape,
            diameter: c.diameter,
            lengths: c.lengths,
            height: c.height,
            n: c.n,
            chi: c.chi,
            volume_fraction: c.volume_fraction,
            coordination: c.coordination,
            coordination_scope: c.coordination_scope,
            seed: c.seed,
            force_tolerance: c.force_tolerance,
            max_iterations: c.max_iterations,
        },
    };
    let o = run_pack(&args)?;
    let failed: Vec<&str> = o
        .report
        .checks
        .iter()
        .filter(|c| !c.passed)
        .map(|c| c.name)
        .collect();
    if !quiet {
        let _ = writeln!(
            out,
            "packed {} elements, {} bonds in {:.2} s ({} iterations{}), total {:.2} s -> {}",
            o.report.n,
            o.report.n_bonds,
            o.seconds_packing,
            o.iterations,
            if o.converged { "" } else { ", NOT converged" },
            o.seconds_total,
            args.output.display()
        );
        let _ = writeln!(
            out,
            "volume fraction {:.4}, coordination {:.3}, overlap mean {:.4} max {:.4} mean radii; checks: {} of {} passed",
            o.report.volume_fraction,
            o.report.coordination_mean,
            o.report.overlaps.mean,
            o.report.overlaps.max,
            o.report.checks.len() - failed.len(),
            o.report.checks.len()
        );
    }
    if !failed.is_empty() {
        eprintln!(
            "warning: checks failed: {} (see `dem inspect {}`)",
            failed.join(", "),
            args.output.display()
        );
    }
    if !o.converged {
        eprintln!(
            "warning: the compaction stopped at max_iterations before reaching force_tolerance"
        );
    }
    Ok(0)
}

/// `dem run`.
fn command_run(c: RunCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let args = crate::run::RunArgs {
        scene: c.scene,
        output: c.output,
        resume: c.resume,
        stop_after: c.stop_after,
        xdmf: c.xdmf,
        progress: !quiet && std::io::stderr().is_terminal(),
        announce: !quiet,
    };
    #[cfg(not(feature = "mpi"))]
    if let Some(size) = dem_decomp::launcher_size().filter(|&s| s > 1) {
        // Each copy would run the whole scene alone, into the same file.
        return Err(CliError::Input(format!(
            "`dem run` was started as one of {size} MPI ranks, but this dem was built without the `mpi` feature: build it with `cargo build --release -p dem-cli --features mpi` (docs/distributed.md), or run it without mpirun"
        )));
    }
    #[cfg(feature = "mpi")]
    if dem_decomp::Mpi::launched()
        && let Some(mut mpi) = dem_decomp::Mpi::init()
        && dem_decomp::Transport::size(&mpi) > 1
    {
        let root = dem_decomp::Transport::rank(&mpi) == 0;
        let args = crate::run::RunArgs {
            progress: args.progress && root,
            announce: args.announce && root,
            ..args
        };
        return match crate::run::run_scene_over(&args, &STOP, &mut mpi) {
            Ok(Some(o)) => print_run(c.json, &args, quiet, out, &o),
            Ok(None) => Ok(0),
            // Every rank stopped: rank 0 says why and gives the job its exit
            // code (a rank that exits with another first makes mpirun kill the
            // job, rank 0 perhaps before it said anything).
            Err(f) if f.everywhere => match root {
                true => Err(f.error),
                false => Ok(0),
            },
            Err(f) => {
                // The other ranks would wait for this one forever.
                let rank = dem_decomp::Transport::rank(&mpi);
                eprintln!("error: rank {rank}: {}", f.error);
                mpi.abort(f.error.exit_code())
            }
        };
    }
    let o = crate::run::run_scene(&args, &STOP)?;
    print_run(c.json, &args, quiet, out, &o)
}

/// What `dem run` prints of its outcome, and its exit code.
fn print_run(
    json: bool,
    args: &crate::run::RunArgs,
    quiet: bool,
    out: &mut dyn Write,
    o: &crate::run::RunOutcome,
) -> Result<i32, CliError> {
    if json {
        let _ = writeln!(out, "{:#}", crate::run::summary_json(o));
    } else if !quiet {
        let _ = out.write_all(crate::run::summary(o).as_bytes());
    }
    if o.interrupted && o.last_step < o.total_steps && args.stop_after.is_none() {
        Ok(EXIT_INTERRUPTED)
    } else {
        Ok(0)
    }
}

/// Where a command's figures of `file` go (`out_dir`, default the file's
/// directory, checked) and in which formats (default PNG and SVG).
fn figure_output(
    file: &Path,
    out_dir: Option<PathBuf>,
    format: Option<Vec<ImageFormat>>,
    command: &str,
) -> Result<(PathBuf, Vec<crate::plot::Format>), CliError> {
    let dir = out_dir.unwrap_or_else(|| {
        file.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or(PathBuf::from("."), |p| p.to_path_buf())
    });
    crate::commands::check_output_dir(&dir, command, "the figures, PNG and SVG")?;
    let formats = format
        .unwrap_or(vec![ImageFormat::Png, ImageFormat::Svg])
        .into_iter()
        .map(|f| match f {
            ImageFormat::Png => crate::plot::Format::Png,
            ImageFormat::Svg => crate::plot::Format::Svg,
        })
        .collect();
    Ok((dir, formats))
}

/// `dem plot`.
fn command_plot(c: PlotCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let (dir, formats) = figure_output(&c.file, c.out_dir.clone(), c.format.clone(), "dem plot")?;
    let toml = c.file.extension().is_some_and(|e| e == "toml");
    let csv = c.file.extension().is_some_and(|e| e == "csv");
    let written = if toml {
        crate::plot::plot_calibration(&c.file, &dir, &formats)?
    } else if csv && crate::campaign::is_campaign_csv(&c.file) {
        // The CSV is the spreadsheet's copy; the figure is drawn from the HDF5
        // table beside it, which keeps the law.
        let table = c.file.with_extension("h5");
        if !table.is_file() {
            return Err(CliError::Input(format!(
                "{}: a campaign's CSV table: `dem plot` draws the campaign from its HDF5 table, {}, which is not there",
                c.file.display(),
                table.display()
            )));
        }
        crate::plot::plot_campaign(&table, &dir, &formats)?
    } else if csv {
        let study = crate::study::read_csv(&c.file)?;
        crate::plot::plot_study(&study, &c.file, &dir, &formats)?
    } else {
        crate::plot::plot(&c.file, &dir, &formats)?
    };
    if !quiet {
        for p in written {
            let _ = writeln!(out, "{}", p.display());
        }
    }
    Ok(0)
}

/// `dem indent`.
fn command_indent(c: IndentCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    if !(c.fraction > 0.0 && c.fraction < 1.0) {
        return Err(CliError::Input(format!(
            "--fraction {}: expected a fraction of the maximum load in (0, 1), e.g. 0.5",
            c.fraction
        )));
    }
    let (dir, formats) = figure_output(&c.file, c.out_dir.clone(), c.format.clone(), "dem indent")?;
    let field = match c.field {
        MapFieldArg::PermanentStrain => crate::indent::MapField::PermanentStrain,
        MapFieldArg::Pressure => crate::indent::MapField::Pressure,
    };
    let a = crate::indent::analyse(&c.file, c.fraction, field, c.layer_base)?;
    let written = crate::plot::plot_indentation(&c.file, &a, &dir, &formats)?;
    if c.json {
        let mut j = crate::indent::json(&c.file, &a);
        j["figures"] = written.iter().map(|p| p.display().to_string()).collect();
        let _ = writeln!(out, "{j:#}");
    } else if !quiet {
        let _ = write!(out, "{}", crate::indent::text(&c.file, &a));
        for p in written {
            let _ = writeln!(out, "{}", p.display());
        }
    }
    Ok(0)
}

/// `dem campaign`.
fn command_campaign(c: CampaignCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let dir = c.out_dir.unwrap_or_else(|| PathBuf::from("."));
    let t0 = std::time::Instant::now();
    let (rows, file) = crate::campaign::campaign(
        &c.scene,
        &c.peaks.max_pressure,
        c.jobs,
        &dir,
        c.resume,
        &STOP,
    )?;
    let figure_dir = file.parent().unwrap_or(Path::new("."));
    crate::plot::plot_campaign(
        &file,
        figure_dir,
        &[crate::plot::Format::Png, crate::plot::Format::Svg],
    )?;
    if !quiet {
        let _ = out.write_all(crate::campaign::table(&rows).as_bytes());
        let _ = writeln!(
            out,
            "{} runs in {:.1} s; table and figure in {}",
            rows.len(),
            t0.elapsed().as_secs_f64(),
            dir.display()
        );
    }
    // A table is written either way; the code says whether every run ended.
    let interrupted = rows
        .iter()
        .any(|r| r.failure.as_deref() == Some("interrupted"));
    Ok(if interrupted {
        crate::error::EXIT_INTERRUPTED
    } else if rows.iter().any(|r| r.failure.is_some()) {
        3
    } else {
        0
    })
}

/// `dem study`.
fn command_study(c: StudyCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let dir = c.out_dir.unwrap_or_else(|| PathBuf::from("."));
    let t0 = std::time::Instant::now();
    let (study, csv) = crate::study::study(&c.spec, &dir, c.resume, &STOP)?;
    let formats = [crate::plot::Format::Png, crate::plot::Format::Svg];
    crate::plot::plot_study(&study, &csv, &dir, &formats)?;
    if !quiet {
        let _ = out.write_all(crate::study::table(&study).as_bytes());
        let _ = writeln!(
            out,
            "{} runs in {:.1} s; table and figures in {}",
            study.rows.len(),
            t0.elapsed().as_secs_f64(),
            dir.display()
        );
    }
    // A run that went unstable is a row of the table, and the work failed.
    Ok(if study.rows.iter().any(|r| r.failure.is_some()) {
        3
    } else {
        0
    })
}

/// `dem law`.
fn command_law(c: LawCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let law = crate::law::read_law(&c.file)?;
    if let Some(bad) = c
        .peaks
        .max_pressure
        .iter()
        .find(|p| !(p.is_finite() && **p >= 0.0))
    {
        return Err(CliError::Input(format!(
            "flag --max-pressure: {bad} is not allowed: expected pressures >= 0 (Pa)"
        )));
    }
    if !quiet {
        let _ =
            out.write_all(crate::law::describe(&c.file, &law, &c.peaks.max_pressure).as_bytes());
    }
    Ok(0)
}

/// `dem export`.
fn command_export(c: ExportCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let told = |text: String, out: &mut dyn Write| {
        if !quiet {
            let _ = writeln!(out, "{text}");
        }
        Ok(0)
    };
    match c.format {
        ExportFormat::Lammps => {
            let Some(output) = c.output else {
                return Err(CliError::Input(
                    "dem export --format lammps: give the data file to write with -o FILE".into(),
                ));
            };
            let output = dem_io::files::output_in(&output, &c.file.with_extension("data"));
            let (n, nb) = crate::export::export_lammps(&c.file, &output, c.density)?;
            told(
                format!(
                    "{n} atoms, {nb} bonds -> {} (LAMMPS data, atom_style bpm/sphere)",
                    output.display()
                ),
                out,
            )
        }
        ExportFormat::H5md => {
            let named = c.file.with_extension("h5md");
            let output = c
                .output
                .map_or_else(|| named.clone(), |o| dem_io::files::output_in(&o, &named));
            let unit = match c.position_unit {
                PositionUnitArg::M => dem_io::h5md::PositionUnit::Metre,
                PositionUnitArg::Nm => dem_io::h5md::PositionUnit::Nanometre,
            };
            let s = crate::export::export_h5md(&c.file, &output, &c.author, unit)?;
            told(
                format!(
                    "{} frames of {} elements ({}), {} series columns -> {} (H5MD 1.1)",
                    s.frames,
                    s.elements,
                    s.fields.join(", "),
                    s.observables,
                    output.display()
                ),
                out,
            )
        }
        ExportFormat::Xdmf => {
            if let Some(o) = c.output {
                return Err(CliError::Input(format!(
                    "dem export --format xdmf: -o {} is not allowed: the sidecar is written beside the run file, as {} (it names the run file's datasets by the file's name)",
                    o.display(),
                    crate::xdmf::sidecar(&c.file).display()
                )));
            }
            let (frames, path) = crate::export::export_xdmf(&c.file)?;
            told(
                format!("{frames} frames -> {} (XDMF, for ParaView)", path.display()),
                out,
            )
        }
    }
}

/// `dem calibrate`.
fn command_calibrate(c: CalibrateCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let args = crate::calibrate_moduli::CalibrateArgs {
        output: dem_io::files::output_in(&c.output, Path::new("calibration.toml")),
        n: c.n,
        seeds: c.seeds,
        r_tilde: c
            .r_tilde
            .unwrap_or_else(crate::calibrate_moduli::default_r_tilde),
        // As typed, with the binary named `dem` wherever it was run from.
        command: std::iter::once("dem".to_string())
            .chain(
                std::env::args()
                    .skip(1)
                    .map(|a| if a.contains(' ') { format!("'{a}'") } else { a }),
            )
            .collect::<Vec<_>>()
            .join(" "),
    };
    let o = crate::calibrate_moduli::calibrate(&args, &STOP)?;
    if !quiet {
        let _ = out.write_all(crate::calibrate_moduli::summary(&o, &args.output).as_bytes());
    }
    Ok(0)
}

/// `dem calibrate-shape`.
fn command_calibrate_shape(
    c: CalibrateShapeCmd,
    quiet: bool,
    out: &mut dyn Write,
) -> Result<i32, CliError> {
    let f = crate::calibrate::calibrate_shape(&c.file)?;
    if !quiet {
        let _ = writeln!(
            out,
            "c = {:.5}  ({} elements{}, boundary fraction {:.4}, interior c {:.5}; {} rows at p >= p_max/2, specimen/imposed {:.5} .. {:.5}; the run used c = {})",
            f.c,
            f.elements,
            f.seed.map_or(String::new(), |s| format!(", seed {s}")),
            f.boundary_fraction,
            f.c_interior,
            f.rows,
            f.ratio_range.0,
            f.ratio_range.1,
            f.c_used
        );
    }
    Ok(0)
}

/// `dem check`.
fn command_check(c: CheckCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let r = crate::check::check_scene(&c.scene, c.output.as_deref(), c.ranks)?;
    if c.json {
        let _ = writeln!(out, "{:#}", r.json());
    } else if !quiet {
        let _ = out.write_all(r.text().as_bytes());
    }
    Ok(0)
}

/// `dem inspect`.
fn command_inspect(c: InspectCmd, quiet: bool, out: &mut dyn Write) -> Result<i32, CliError> {
    let (data, report) = run_inspect(&c.file)?;
    // `-q`: the exit code alone; what `--json` asks for is printed all the same.
    if c.json || !quiet {
        let _ = out.write_all(inspect_text(&data, &report, c.json).as_bytes());
    }
    if report.passed() {
        Ok(0)
    } else {
        let failed = report.checks.iter().filter(|c| !c.passed).count();
        Err(CliError::ChecksFailed {
            failed,
            total: report.checks.len(),
        })
    }
}
