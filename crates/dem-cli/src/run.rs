//! `dem run`: a scene mapped onto `dem-sim`, stepped by its run loop, written by
//! `dem-io` (with the XDMF sidecar) as it goes.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use dem_decomp::Transport;
use dem_io::{IoError, RunFile};
use dem_sim::{Observation, Observer, RunError, Simulation};

use crate::error::CliError;
use crate::scene::{self, Scene};
use crate::xdmf;

/// What `dem run` is asked to do.
#[derive(Debug, Clone)]
pub struct RunArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Overrides `output.file`.
    pub output: Option<PathBuf>,
    /// Continue the run in the output file from its last checkpoint.
    pub resume: bool,
    /// Stop (resumably) after this many steps of this invocation.
    pub stop_after: Option<u64>,
    /// Write an XDMF sidecar for ParaView.
    pub xdmf: bool,
    /// Draw a progress bar on standard error.
    pub progress: bool,
    /// Print warnings (a forced time step) on standard error.
    pub announce: bool,
}

impl RunArgs {
    /// A fresh run of `scene` that prints nothing (no progress bar, no warnings),
    /// for commands that drive many runs (`dem campaign`, `dem study`).
    pub fn quiet(scene: PathBuf) -> RunArgs {
        RunArgs {
            scene,
            output: None,
            resume: false,
            stop_after: None,
            xdmf: false,
            progress: false,
            announce: false,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The scene file.
    pub scene: PathBuf,
    /// The run file.
    pub file: PathBuf,
    /// Element count.
    pub elements: usize,
    /// Bond count.
    pub bonds: usize,
    /// Time step (s).
    pub dt: f64,
    /// Stable estimate (s).
    pub stable_dt: Option<f64>,
    /// Whether `dt` is above it.
    pub forced: bool,
    /// The step this invocation started at.
    pub first_step: u64,
    /// The step it reached.
    pub last_step: u64,
    /// The run's total.
    pub total_steps: u64,
    /// Wall time (s).
    pub seconds: f64,
    /// The last series row.
    pub last: Observation,
    /// Stopped before the end (Ctrl-C or `--stop-after`): resumable.
    pub interrupted: bool,
    /// Stopped at static equilibrium (`solver.stop_unbalanced_force`).
    pub equilibrium: bool,
    /// Frames in the file.
    pub frames: usize,
    /// With a densification stage: its state at the end.
    pub densification: Option<DensifiedState>,
}

pub use dem_scene::DensifiedState;

/// Whether the run file at `path` can be resumed: it exists and holds a
/// checkpoint. A run killed before its first checkpoint leaves a file with
/// nothing to resume from, which a campaign or study resumed runs again.
pub fn resumable(path: &Path) -> bool {
    path.exists() && dem_io::h5::H5Reader::open(path).is_ok_and(|r| r.exists("checkpoint"))
}

/// The scene's sample, packed or read; a packing stops at Ctrl-C
/// ([`crate::error::STOP`]) and, on a terminal ([`crate::error::PROGRESS`]), shows
/// its iterations on one line of standard error.
pub fn build_sample(plan: &Scene) -> Result<dem_sim::Sample, CliError> {
    let shown = crate::error::PROGRESS.load(Ordering::Relaxed);
    let t0 = Instant::now();
    let mut drawn = false;
    let sample = crate::build::build_sample_observed(
        plan,
        |s| {
            if shown {
                drawn = true;
                eprint!(
                    "\rpacking the sample: iteration {:>7}, RMS force {:.2e}, {:.0} s ",
                    s.iterations,
                    s.residual_force,
                    t0.elapsed().as_secs_f64()
                );
            }
        },
        || !crate::error::STOP.load(Ordering::Relaxed),
    );
    if drawn {
        eprint!("\r{:78}\r", "");
    }
    Ok(sample?)
}

use crate::commands::claim_output;

fn io(e: IoError) -> CliError {
    e.into()
}

/// The run file, and the XDMF sidecar rewritten after each committed frame.
struct Outputs {
    file: RunFile,
    xdmf: bool,
    framed: bool,
    elements: usize,
    bonds: usize,
}

impl Observer for Outputs {
    type Error = IoError;
    fn series(&mut self, sim: &mut Simulation, row: &Observation) -> Result<(), IoError> {
        self.file.series(sim, row)
    }
    fn frame(&mut self, sim: &mut Simulation) -> Result<(), IoError> {
        self.framed = true;
        Observer::frame(&mut self.file, sim)
    }
    fn checkpoint(&mut self, sim: &mut Simulation) -> Result<(), IoError> {
        Observer::checkpoint(&mut self.file, sim)
    }
    fn commit(&mut self, step: u64, durable: bool) -> Result<(), IoError> {
        Observer::commit(&mut self.file, step, durable)?;
        if durable && self.framed && self.xdmf {
            self.framed = false;
            xdmf::write(
                self.file.path(),
                self.file.fields(),
                self.elements,
                self.bonds,
                self.file.frames(),
            )
            .map_err(|e| IoError::Write(e.to_string()))?;
        }
        Ok(())
    }
}

/// What a run starts from: its plan, the run built (and restored, for a
/// resume), and what opening the file for a resume will drop.
struct Prepared {
    plan: Scene,
    run: scene::Run,
    pending: Option<dem_io::PendingResume>,
}

/// The run of `plan`: new (on `sample` when given, else the plan's), or resumed
/// from the file's checkpoint, which is read and nothing of it changed. Over
/// `ranks` ranks, refused here when the run cannot go over them.
fn prepare(
    args: &RunArgs,
    plan: Scene,
    sample: Option<dem_sim::Sample>,
    ranks: Option<usize>,
) -> Result<Prepared, CliError> {
    let path = &plan.output.file;
    if args.xdmf && !plan.output.fields.contains(&scene::Field::Position) {
        return Err(CliError::Input(
            "--xdmf needs the \"position\" field in `output.fields`: ParaView places the elements by it".into(),
        ));
    }
    let (run, pending) = if args.resume {
        // Nothing of the file is dropped before the checkpoint is restored: a
        // resume that fails leaves it as it was.
        let r = RunFile::prepare_resume(path, Some(&plan.text)).map_err(io)?;
        let mut run = plan.build_on(r.sample)?;
        run.simulation
            .restore(r.checkpoint)
            .map_err(|e| CliError::Input(format!("--resume: {}: {e}", path.display())))?;
        tracing::info!(step = run.simulation.step(), "resuming from the checkpoint");
        (run, Some(r.pending))
    } else {
        let sample = match sample {
            Some(s) => s,
            None => build_sample(&plan)?,
        };
        tracing::info!(
            elements = sample.len(),
            bonds = sample.bonds(),
            "sample built"
        );
        (plan.build_on(sample)?, None)
    };
    if let Some(n) = ranks {
        dem_sim::check_over_ranks(&run.simulation, n)
            .map_err(|e| CliError::Input(format!("{}: {e}", args.scene.display())))?;
    }
    Ok(Prepared { plan, run, pending })
}

/// A progress bar on standard error (hidden unless `shown`).
fn progress_bar(shown: bool, total: u64, first: u64) -> indicatif::ProgressBar {
    if !shown {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(total);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} steps, {per_sec}, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b.set_position(first);
    b
}

/// Runs a scene. `stop` is raised by Ctrl-C: the run then checkpoints, closes
/// its file and returns as interrupted.
pub fn run_scene(args: &RunArgs, stop: &AtomicBool) -> Result<RunOutcome, CliError> {
    let plan = if args.resume {
        scene::load_resuming(&args.scene, args.output.as_deref())?
    } else {
        scene::load(&args.scene, args.output.as_deref())?
    };
    use_threads(&plan);
    run_plan(args, plan, None, stop)
}

/// Runs a resolved plan (on `sample` when given: a campaign packs once), in the
/// current thread pool.
pub fn run_plan(
    args: &RunArgs,
    plan: Scene,
    sample: Option<dem_sim::Sample>,
    stop: &AtomicBool,
) -> Result<RunOutcome, CliError> {
    // Held until the run returns: a second run on the same output is refused.
    let _lock = claim_output(&plan.output.file, &plan.inputs())?;
    let prepared = prepare(args, plan, sample, None)?;
    Ok(execute(args, prepared, stop, None)?.expect("one process outputs"))
}

/// How a run over ranks failed: `everywhere` when every rank stopped with it (a
/// scene or a sample refused while the run was prepared), else this rank alone
/// may know, and the others may wait for it.
#[derive(Debug)]
pub struct RanksFailure {
    /// What went wrong (on rank 0 the scene's error; on the others, which rank).
    pub error: CliError,
    /// Every rank knows.
    pub everywhere: bool,
}

/// Runs a scene over the ranks of `transport` (`mpirun -np N dem run`): the
/// same file as one process writes, bit for bit, written by rank 0, whose
/// outcome this is (`None` on the other ranks). Every rank prepares the run
/// (reads the scene, builds or reads the sample, reads a resume's checkpoint),
/// and they go on only if every one of them could.
pub fn run_scene_over(
    args: &RunArgs,
    stop: &AtomicBool,
    transport: &mut dyn Transport,
) -> Result<Option<RunOutcome>, RanksFailure> {
    let (rank, ranks) = (transport.rank(), transport.size());
    let prepared = (|| {
        let plan = if args.resume {
            scene::load_resuming(&args.scene, args.output.as_deref())?
        } else {
            scene::load(&args.scene, args.output.as_deref())?
        };
        use_threads(&plan);
        let lock = (rank == 0)
            .then(|| claim_output(&plan.output.file, &plan.inputs()))
            .transpose()?;
        Ok((lock, prepare(args, plan, None, Some(ranks))?))
    })();
    // Every rank learns which could not (and a resume's file is read by every
    // rank before rank 0 rewrites it).
    let everywhere = |error| RanksFailure {
        error,
        everywhere: true,
    };
    let ok = [if prepared.is_ok() { 1.0 } else { 0.0 }];
    let all = transport
        .all_gather(&ok)
        .map_err(|e| everywhere(CliError::Failure(format!("over ranks: {e}"))))?;
    let (_lock, prepared) = match prepared {
        Err(e) => return Err(everywhere(e)),
        Ok(p) => match all.iter().position(|v| v[0] != 1.0) {
            Some(k) => {
                return Err(everywhere(CliError::Failure(format!(
                    "rank {k} could not prepare the run (its error is above)"
                ))));
            }
            None => p,
        },
    };
    execute(args, prepared, stop, Some(transport)).map_err(|error| RanksFailure {
        error,
        everywhere: false,
    })
}

/// Runs what [`prepare`] built, over ranks when given: `None` on a rank other
/// than 0, which writes nothing.
fn execute(
    args: &RunArgs,
    prepared: Prepared,
    stop: &AtomicBool,
    ranks: Option<&mut dyn Transport>,
) -> Result<Option<RunOutcome>, CliError> {
    let Prepared { plan, run, pending } = prepared;
    let path = plan.output.file.clone();
    let root = ranks.as_ref().is_none_or(|t| t.rank() == 0);
    let (mut sim, total, cad) = (run.simulation, run.total_steps, run.cadences);
    let first = sim.step();
    let stop_at = args.stop_after.map_or(total, |k| total.min(first + k));
    if !root {
        // A rank other than 0: it steps its elements and outputs nothing.
        let t = ranks.expect("only a rank of several is not rank 0");
        return match dem_sim::run_over(&mut sim, t, total, cad, &mut dem_sim::Discard, |step| {
            step < stop_at && !stop.load(Ordering::Relaxed)
        }) {
            // Rank 0 reports why, and gives the job its exit code.
            Ok(_) | Err(RunError::Simulation(dem_sim::SimError::StoppedByRank0 { .. })) => Ok(None),
            Err(RunError::Observer(e)) => match e {},
            Err(RunError::Simulation(e)) => Err(CliError::Failure(e.to_string())),
        };
    }
    let file = match pending {
        Some(p) => p.open(),
        None => RunFile::create(&path, &run.header, &sim),
    }
    .map_err(io)?;
    if sim.forced() && args.announce {
        eprintln!(
            "warning: dt {:.4e} s is above the stable estimate {:.4e} s and runs only because solver.force_dt = true: the run may go unstable (the file records forced_time_step = 1)",
            sim.dt(),
            sim.stable_time_step().map_or(f64::NAN, |s| s.critical)
        );
    }
    tracing::info!(
        dt = sim.dt(),
        stable = sim.stable_time_step().map(|s| s.critical),
        steps = total,
        frame_every = cad.frame,
        series_every = cad.series,
        checkpoint_every = cad.checkpoint,
        ranks = ranks.as_ref().map_or(1, |t| t.size()),
        "pipeline ready"
    );
    let bar = progress_bar(args.progress, total, first);
    let mut out = Outputs {
        file,
        xdmf: args.xdmf,
        framed: false,
        elements: sim.elements().len(),
        bonds: sim.bonds().len(),
    };
    let t0 = Instant::now();
    let go_on = |step| {
        bar.set_position(step);
        step < stop_at && !stop.load(Ordering::Relaxed)
    };
    let ended = match ranks {
        Some(t) => dem_sim::run_over(&mut sim, t, total, cad, &mut out, go_on),
        None => dem_sim::run(&mut sim, total, cad, &mut out, go_on),
    };
    bar.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let ended = match ended {
        Ok(e) => e,
        Err(RunError::Observer(e)) => return Err(io(e)),
        Err(RunError::Simulation(e)) => {
            let frames = out.file.frames();
            // The state is not finite, ran away or broke the energy balance:
            // nothing of it is written.
            return Err(CliError::Failure(format!(
                "{e}; {} keeps everything up to its last commit (frames at steps {})",
                path.display(),
                frames
                    .last()
                    .map_or("none".to_string(), |f| format!("0..={}", f.0))
            )));
        }
    };
    let step = ended.step;
    let last = match ended.last {
        Some(r) if r.step == step => r,
        _ => sim
            .observe()
            .map_err(|e| CliError::Failure(format!("the last state: {e}")))?,
    };
    let outcome = RunOutcome {
        scene: args.scene.clone(),
        file: path,
        elements: sim.elements().len(),
        bonds: sim.bonds().len(),
        dt: sim.dt(),
        stable_dt: sim.stable_time_step().map(|s| s.critical),
        forced: sim.forced(),
        first_step: first,
        last_step: step,
        total_steps: total,
        seconds,
        last,
        interrupted: ended.interrupted,
        equilibrium: ended.equilibrium,
        frames: out.file.frames().len(),
        densification: plan.densified_state(&sim),
    };
    out.file.close().map_err(io)?;
    Ok(Some(outcome))
}

/// `solver.threads`, unless `--threads` already set the pool (the flag wins).
pub(crate) fn use_threads(plan: &Scene) {
    if let Some(t) = plan.solver.threads {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global();
    }
}

/// A path as a shell reads it back: quoted when it holds anything but letters,
/// digits and `/._-+,:@`.
fn shell_word(p: &Path) -> String {
    let s = p.display().to_string();
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+,:@".contains(c))
    {
        s
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The summary as one JSON object (`dem run --json`): every number in SI units,
/// absent where the run has no such quantity (no pressure, no densification).
pub fn summary_json(o: &RunOutcome) -> serde_json::Value {
    let e = &o.last.energies;
    serde_json::json!({
        "scene": o.scene.display().to_string(),
        "file": o.file.display().to_string(),
        "elements": o.elements,
        "bonds": o.bonds,
        "dt": o.dt,
        "stable_dt": o.stable_dt,
        "forced_time_step": o.forced,
        "first_step": o.first_step,
        "last_step": o.last_step,
        "total_steps": o.total_steps,
        "seconds": o.seconds,
        "steps_per_second": (o.last_step - o.first_step) as f64 / o.seconds.max(1e-9),
        "time": o.last.time,
        "kinetic_energy": e.kinetic,
        "elastic_energy": e.elastic,
        "energy_balance": e.relative_imbalance(),
        "pressure": o.last.pressure.map(|p| p.pressure),
        "volume_change": o.last.pressure.map(|p| p.volume_change),
        "specimen_pressure": o.last.virial.map(|v| v.0),
        "unbalanced_force": o.last.unbalanced_force,
        "frames": o.frames,
        "interrupted": o.interrupted,
        "equilibrium": o.equilibrium,
        "densification": o.densification.as_ref().map(|d| serde_json::json!({
            "mean_permanent_strain": d.mean_permanent_strain,
            "largest_permanent_strain": d.largest_permanent_strain,
            "saturated_fraction": d.saturated,
            "max_pressure": d.max_pressure,
            "law_permanent_strain": d.law_permanent_strain,
        })),
    })
}

/// The summary table `dem run` prints at the end.
// Long: the summary table row by row, in the order it prints.
pub fn summary(o: &RunOutcome) -> String {
    use std::fmt::Write;
    let done = o.last_step - o.first_step;
    let rate = done as f64 / o.seconds.max(1e-12);
    let mut rows: Vec<(&str, String)> = vec![
        ("file", o.file.display().to_string()),
        (
            "sample",
            format!("{} elements, {} bonds", o.elements, o.bonds),
        ),
        (
            "time step",
            match o.stable_dt {
                Some(st) => format!(
                    "{:.4e} s ({:.3} of the stable estimate {st:.4e} s){}",
                    o.dt,
                    o.dt / st,
                    if o.forced { ", FORCED above it" } else { "" }
                ),
                None => format!("{:.4e} s", o.dt),
            },
        ),
        (
            "steps",
            format!(
                "{done}{} -> step {} of {}",
                if o.first_step > 0 {
                    format!(" (resumed at step {})", o.first_step)
                } else {
                    String::new()
                },
                o.last_step,
                o.total_steps
            ),
        ),
        ("wall time", format!("{:.2} s", o.seconds)),
        (
            "speed",
            format!(
                "{rate:.1} steps/s, {:.3e} bond updates/s",
                rate * o.bonds as f64
            ),
        ),
        ("simulated time", format!("{:.4e} s", o.last.time)),
        (
            "kinetic energy",
            format!("{:.4e} J", o.last.energies.kinetic),
        ),
        (
            "elastic energy",
            format!("{:.4e} J", o.last.energies.elastic),
        ),
        (
            "energy balance",
            format!(
                "{:+.3e} of the energy put in ({:.4e} J of work)",
                o.last.energies.relative_imbalance(),
                o.last.energies.work()
            ),
        ),
    ];
    if let Some(ps) = o.last.pressure {
        let (p, v, dv) = (ps.pressure, ps.volume, ps.volume_change);
        rows.push(("pressure", format!("{p:.4e} Pa")));
        rows.push((
            "volume",
            format!("{v:.6e} m^3, change (V - V0)/V0 {dv:.4e}"),
        ));
        if p != 0.0 && dv != 0.0 {
            rows.push((
                "bulk modulus",
                format!("{:.4e} Pa (secant, -p / (dV/V0))", -p / dv),
            ));
        }
    }
    if let Some(d) = &o.densification {
        // The law's cycle is the imposed pressure's: without one (an indenter)
        // there is none to compare with.
        let law = if o.last.pressure.is_some() {
            format!(
                "; the law's after a cycle to {:.4e} Pa: {:.4}",
                d.max_pressure, d.law_permanent_strain
            )
        } else {
            String::new()
        };
        rows.push((
            "densification",
            format!(
                "mean permanent strain of the elements {:.4}, largest {:.4} ({:.1} % of them saturated){law}",
                d.mean_permanent_strain,
                d.largest_permanent_strain,
                100.0 * d.saturated,
            ),
        ));
        if let Some(ps) = o.last.pressure
            && ps.pressure == 0.0
        {
            rows.push((
                "permanent",
                format!(
                    "volume change {:.2} % after unloading, the law's {:.2} % ({:+.2} points)",
                    -100.0 * ps.volume_change,
                    100.0 * d.law_permanent_strain,
                    -100.0 * ps.volume_change - 100.0 * d.law_permanent_strain
                ),
            ));
        }
    }
    rows.push(("frames", o.frames.to_string()));
    if let Some(u) = o.last.unbalanced_force {
        rows.push((
            "unbalanced",
            format!(
                "{u:.3e} (mean free net force over mean bond force){}",
                if o.equilibrium {
                    ": stopped at static equilibrium"
                } else {
                    ""
                }
            ),
        ));
    }
    if o.interrupted {
        rows.push((
            "stopped",
            format!(
                "at step {}: continue with `dem run {} -o {} --resume`",
                o.last_step,
                shell_word(&o.scene),
                shell_word(&o.file)
            ),
        ));
    }
    let mut s = String::new();
    for (k, v) in rows {
        let _ = writeln!(s, "{k:<15} {v}");
    }
    s
}
