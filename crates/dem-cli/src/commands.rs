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
    let stop = || !crate::cli::STOP.load(std::sync::atomic::Ordering::Relaxed);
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

/// Refuses work whose arrays need more memory than the machine has available
/// (Linux `MemAvailable`), before allocating any: an allocation beyond it aborts
/// the process (exit 134) or swaps for hours.
pub fn check_memory(bytes: usize, what: &str, instead: &str) -> Result<(), CliError> {
    let Some(available) = available_memory() else {
        return Ok(());
    };
    if bytes > available {
        let gib = |b: usize| b as f64 / (1u64 << 30) as f64;
        return Err(CliError::Input(format!(
            "{what} needs about {:.1} GiB of memory and this machine has {:.1} GiB available: ask for {instead}",
            gib(bytes),
            gib(available)
        )));
    }
    Ok(())
}

fn available_memory() -> Option<usize> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuses an output path whose directory does not exist, before any work.
pub fn check_output_path(path: &Path) -> Result<(), CliError> {
    if path.as_os_str().is_empty() {
        return Err(CliError::Input("the output path is empty".into()));
    }
    if path.is_dir() {
        return Err(CliError::Input(format!(
            "output {} is a directory; give a file name",
            path.display()
        )));
    }
    // A device or FIFO would be replaced by the final rename (`-o /dev/null` run
    // as root would delete the device).
    if let Ok(m) = std::fs::metadata(path)
        && !m.is_file()
    {
        return Err(CliError::Input(format!(
            "output {} exists and is not a regular file (a device, FIFO or socket); give a file name",
            path.display()
        )));
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(CliError::Input(format!(
            "output directory {} does not exist (output {})",
            dir.display(),
            path.display()
        )));
    }
    Ok(())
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
