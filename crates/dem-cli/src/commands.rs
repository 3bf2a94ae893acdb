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
    check_output_path(&args.output)?;
    let t0 = Instant::now();
    let tolerance = params.force_tolerance;
    let packing = pack_observed(&params, |s| {
        if args.progress {
            // Overwrite one line: iteration, residual against its target, elapsed.
            eprint!(
                "\rpacking: iteration {:>7}, RMS force {:.2e} (target {tolerance:.1e}), {:.0} s ",
                s.iterations,
                s.residual_force,
                t0.elapsed().as_secs_f64()
            );
        }
    })
    .map_err(|e| resolved.explain(e))?;
    if args.progress {
        eprint!("\r{:78}\r", "");
    }
    let seconds_packing = t0.elapsed().as_secs_f64();
    let bonds = create_bonds(&packing.positions, &packing.radii, &bond_params)
        .map_err(|e| resolved.explain(e))?;
    let data = DomainData::from_packing(&packing, bonds, bond_params.coordination);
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
