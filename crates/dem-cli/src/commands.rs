//! The subcommands: each takes parsed arguments and returns what to print.

use std::path::{Path, PathBuf};
use std::time::Instant;

use dem_geometry::checks::QualityReport;
use dem_geometry::{create_bonds, inspect, pack_observed};

use crate::error::CliError;
use crate::packing_config::{
    PackingFile, PackingFlags, PackingTable, ResolvedPacking, parse_toml, read_text,
};
use crate::report;
use dem_io::domain_file::{DomainData, read_domain, write_domain};

/// Everything `dem pack` needs.
#[derive(Debug, Clone)]
pub struct PackArgs {
    /// A `[packing]` TOML file.
    pub config: Option<PathBuf>,
    /// Flags over it.
    pub flags: PackingFlags,
    /// The domain file to write.
    pub output: PathBuf,
    /// Show the compaction's progress on standard error.
    pub progress: bool,
}

/// What `dem pack` did, for the caller to print.
pub struct PackOutcome {
    /// What was written.
    pub data: DomainData,
    /// Its checks.
    pub report: QualityReport,
    /// Seconds spent packing.
    pub seconds_packing: f64,
    /// Seconds in all.
    pub seconds_total: f64,
    /// Compaction iterations.
    pub iterations: usize,
    /// Whether the compaction converged.
    pub converged: bool,
}

/// Resolves the packing parameters of `dem pack` (file, then flags over it).
pub fn resolve_pack(args: &PackArgs) -> Result<(ResolvedPacking, Option<String>), CliError> {
    match &args.config {
        Some(path) => {
            let text = read_text(path)?;
            let file: PackingFile = parse_toml(path, &text)?;
            let r =
                ResolvedPacking::resolve(&file.packing, Some((path.as_path(), &text)), &args.flags);
            Ok((r, Some(text)))
        }
        None => Ok((
            ResolvedPacking::resolve(&PackingTable::default(), None, &args.flags),
            None,
        )),
    }
}

/// `dem pack`: generate, bond, check, write. Nothing is written unless all succeed.
pub fn run_pack(args: &PackArgs) -> Result<PackOutcome, CliError> {
    let (resolved, config_text) = resolve_pack(args)?;
    let (params, bond_params) = resolved.to_params()?;
    let inputs: Vec<(&str, &Path)> = args
        .config
        .iter()
        .map(|c| ("packing configuration", c.as_path()))
        .collect();
    let _lock = claim_output(&args.output, &inputs)?;
    check_memory(
        params.memory_estimate(),
        "the packing",
        "fewer elements (`n`)",
    )?;
    let t0 = Instant::now();
    let tolerance = params.force_tolerance;
    let stop = || !crate::error::STOP.load(std::sync::atomic::Ordering::Relaxed);
    let packing = pack_observed(
        &params,
        |s| {
        if args.progress {
            // Overwrite one line: iteration, residual against its target, elapsed.
            eprint!(
                "\rpacking: iteration {:>7}, RMS force {:.2e} (target {tolerance:.1e}), {:.0} s ",
                s.iterations,
                s.residual_force,
                t0.elapsed().as_secs_f64()
            );
        }
        },
        stop,
    )
    .map_err(|e| resolved.explain(e))?;
    if args.progress {
        eprint!("\r{:78}\r", "");
    }
    let seconds_packing = t0.elapsed().as_secs_f64();
    let bonds = create_bonds(
        &packing.positions,
        &packing.radii,
        &packing.boundary,
        &bond_params,
    )
    .map_err(|e| resolved.explain(e))?;
    let data = DomainData::from_packing(&packing, bonds, &bond_params);
    let report = inspect_data(&data)?;
    write_domain(
        &args.output,
        &data,
        Some(&packing),
        &report,
        config_text.as_deref(),
    )
    .map_err(|e| CliError::Failure(format!("cannot write {}: {e}", args.output.display())))?;
    Ok(PackOutcome {
        data,
        report,
        seconds_packing,
        seconds_total: t0.elapsed().as_secs_f64(),
        iterations: packing.stats.iterations,
        converged: packing.stats.converged,
    })
}

/// Refuses an output that cannot be written safely, then holds it: its directory
/// exists, it is not a directory, not one of the `inputs` (`(what, path)`), and no
/// other dem command writes it (the lock lasts until the returned value drops).
pub fn claim_output(
    path: &Path,
    inputs: &[(&str, &Path)],
) -> Result<dem_io::files::OutputLock, CliError> {
    check_output_path(path)?;
    dem_io::files::not_an_input(path, inputs)?;
    Ok(dem_io::files::OutputLock::acquire(path)?)
}

/// Refuses an output directory (`-o DIR` of `dem campaign`, `dem study`, `dem
/// plot`: the commands that write several files) before any work: a file, a
/// directory whose parent does not exist, or a name that reads as one of the files
/// such a command writes (`-o table.csv`). An absent directory is made by
/// [`make_output_dir`] once the input is checked.
pub fn check_output_dir(dir: &Path, command: &str, what: &str) -> Result<(), CliError> {
    const FILE_LIKE: [&str; 8] = ["h5", "h5md", "csv", "png", "svg", "toml", "xdmf", "data"];
    let several = format!(
        "`{command}` writes several files ({what}) and `-o` names the directory they go in"
    );
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(CliError::Input(format!(
            "output directory {} is a file: {several}",
            dir.display()
        ))),
        Err(_) => {
            if let Some(e) = dir.extension().and_then(|e| e.to_str())
                && FILE_LIKE.contains(&e.to_ascii_lowercase().as_str())
            {
                return Err(CliError::Input(format!(
                    "output directory {} reads as a file name (.{e}): {several}; give a directory (made if absent)",
                    dir.display()
                )));
            }
            let parent = dir
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            if parent.is_dir() {
                Ok(())
            } else {
                Err(CliError::Input(format!(
                    "output directory {} does not exist, nor does {}, which would hold it",
                    dir.display(),
                    parent.display()
                )))
            }
        }
    }
}

/// Makes the output directory [`check_output_dir`] accepted when it is absent (one
/// level, as `mkdir`).
pub fn make_output_dir(dir: &Path) -> Result<(), CliError> {
    if dir.is_dir() {
        return Ok(());
    }
    std::fs::create_dir(dir).map_err(|e| {
        CliError::Failure(format!(
            "cannot make output directory {}: {e}",
            dir.display()
        ))
    })
}

/// Refuses work whose arrays need more memory than the machine has available
/// ([`dem_scene::check_memory`]).
pub fn check_memory(bytes: usize, what: &str, instead: &str) -> Result<(), CliError> {
    Ok(dem_scene::check_memory(bytes, what, instead)?)
}

/// Refuses an output path whose directory does not exist, before any work
/// ([`dem_io::files::writable_output`]).
pub fn check_output_path(path: &Path) -> Result<(), CliError> {
    Ok(dem_io::files::writable_output(path)?)
}

fn inspect_data(d: &DomainData) -> Result<QualityReport, CliError> {
    inspect(
        &d.domain,
        &d.positions,
        &d.radii,
        &d.boundary,
        &d.bonds,
        &d.targets,
    )
    .map_err(|e| CliError::Input(format!("inconsistent domain: {e}")))
}

/// `dem inspect`: read a domain file, recompute its checks.
pub fn run_inspect(path: &Path) -> Result<(DomainData, QualityReport), CliError> {
    dem_io::files::regular_input(path)?;
    let data = read_domain(path)?;
    let report = inspect_data(&data)?;
    Ok((data, report))
}

/// The text `dem inspect` prints.
pub fn inspect_text(d: &DomainData, r: &QualityReport, as_json: bool) -> String {
    if as_json {
        let mut s = serde_json::to_string_pretty(&report::json(d, r)).unwrap_or_default();
        s.push('\n');
        s
    } else {
        report::table(d, r)
    }
}
