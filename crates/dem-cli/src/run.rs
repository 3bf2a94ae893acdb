//! `dem run` and `dem check`: a scene's pipeline built, stepped and written.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::error::CliError;
use crate::model::{Run, build_run, build_sample};
use crate::run_file::{RunFile, SeriesRow};
use crate::scene::{self, Plan};
use crate::xdmf;

/// What `dem run` is asked to do.
#[derive(Debug, Clone)]
pub struct RunArgs {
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

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub file: PathBuf,
    pub elements: usize,
    pub bonds: usize,
    pub dt: f64,
    pub stable_dt: Option<f64>,
    pub forced: bool,
    pub first_step: u64,
    pub last_step: u64,
    pub total_steps: u64,
    pub seconds: f64,
    pub last: SeriesRow,
    /// Stopped before the end (Ctrl-C or `--stop-after`): resumable.
    pub interrupted: bool,
    pub frames: usize,
}

/// Longest wall time between two commits of series rows.
pub const FLUSH: std::time::Duration = std::time::Duration::from_secs(1);

/// The cadences of a run, in steps.
#[derive(Debug, Clone, Copy)]
pub struct Cadences {
    pub frame: u64,
    pub series: u64,
    pub checkpoint: u64,
}

impl Cadences {
    /// The first step after `step` at which something is written.
    pub fn next_output(&self, step: u64) -> u64 {
        [self.frame, self.series, self.checkpoint]
            .iter()
            .map(|&c| (step / c + 1) * c)
            .min()
            .expect("three cadences")
    }

    pub fn of(plan: &Plan, total: u64) -> Cadences {
        let frame = plan.output.frames.every(total);
        Cadences {
            frame,
            series: plan.output.series.every(total),
            checkpoint: plan.output.checkpoint.unwrap_or(frame),
        }
    }
}

/// The series row of the current state (evaluates the virial when the stage exists).
fn row(run: &mut Run) -> SeriesRow {
    run.model.update_virial(&run.elements.position);
    let virial = run.model.virial.as_ref().map(|v| {
        (
            v.out.specimen_pressure(),
            v.out.boundary_pressure(&v.boundary),
        )
    });
    let el = &run.elements;
    let (et, er) = el.kinetic_energy();
    let time = run.integrator.time();
    SeriesRow {
        step: run.integrator.step,
        time,
        kinetic_energy: et + er,
        pressure: run.model.pressure.as_ref().map(|p| {
            let v = p.surface.volume(&el.position);
            (p.schedule.at(time), v, (v - p.volume0) / p.volume0)
        }),
        virial,
    }
}

use crate::commands::check_output_path as check_output;

/// Runs a scene. `stop` is raised by Ctrl-C: the run then checkpoints, closes
/// its file and returns as interrupted.
pub fn run_scene(args: &RunArgs, stop: &AtomicBool) -> Result<RunOutcome, CliError> {
    let plan = scene::load(&args.scene, args.output.as_deref())?;
    let path = plan.output.file.clone();
    check_output(&path)?;
    use_threads(&plan);
    if args.xdmf && !plan.output.fields.contains(&scene::Field::Position) {
        return Err(CliError::Input(
            "--xdmf needs the \"position\" field in `output.fields`: ParaView places the elements by it".into(),
        ));
    }
    let (mut file, mut run, mut frames) = if args.resume {
        let (file, sample, ck) = RunFile::resume(&path, &plan)?;
        let mut run = build_run(&plan, &sample)?;
        let el = &mut run.elements;
        el.position = ck.position;
        el.velocity = ck.velocity;
        el.orientation = ck.orientation;
        el.angular_velocity = ck.angular_velocity;
        run.integrator.step = ck.step;
        // The loads at the checkpoint are a function of the state and the time: the
        // same bits as when the run was there.
        run.integrator
            .initialize(&mut run.elements, &mut run.model)
            .map_err(|e| CliError::Failure(format!("loads at the checkpoint: {e}")))?;
        let frames = xdmf::frames_in(&path, ck.step)?;
        tracing::info!(step = ck.step, "resuming from the checkpoint");
        (file, run, frames)
    } else {
        let sample = build_sample(&plan)?;
        tracing::info!(
            elements = sample.positions.len(),
            bonds = sample.pairs.len(),
            "sample built"
        );
        let run = build_run(&plan, &sample)?;
        let file = RunFile::create(&path, &plan, &sample, &run)?;
        (file, run, Vec::new())
    };
    if run.forced && args.announce {
        eprintln!(
            "warning: dt {:.4e} s is above the stable estimate {:.4e} s and runs only because solver.force_dt = true: the run may go unstable (the file records forced_time_step = 1)",
            run.integrator.dt,
            run.stable.map_or(f64::NAN, |s| s.critical)
        );
    }
    let cad = Cadences::of(&plan, run.total_steps);
    let total = run.total_steps;
    let first = run.integrator.step;
    tracing::info!(
        dt = run.integrator.dt,
        stable = run.stable.map(|s| s.critical),
        steps = total,
        frame_every = cad.frame,
        series_every = cad.series,
        checkpoint_every = cad.checkpoint,
        pressure_surface_triangles = run
            .model
            .pressure
            .as_ref()
            .map(|p| p.surface.triangles.len()),
        "pipeline ready"
    );
    // The current series row (it evaluates the virial of this state, which the
    // first frame reuses); the summary reuses the last one when it is current.
    let mut last_row = row(&mut run);
    if first == 0 {
        file.series(last_row);
        file.frame(
            0,
            0.0,
            &run.elements,
            run.model.virial.as_ref().map(|v| &v.out),
        )?;
        file.checkpoint(0, 0.0, &run.elements)?;
        file.commit()?;
        frames.push((0, 0.0));
        if args.xdmf {
            xdmf::write(&path, &plan.output.fields, run.elements.len(), &frames)?;
        }
    }
    let bar = if args.progress {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} steps, {per_sec}, ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(first);
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let t0 = Instant::now();
    let end = match args.stop_after {
        Some(k) => total.min(first + k),
        None => total,
    };
    let mut interrupted = false;
    let mut step = first;
    let mut last_commit = Instant::now();
    while step < end {
        // Step up to the next output inside the thread pool: its parallel loops then
        // run from a worker, without handing each one over from this thread (which
        // costs more than a small sample's whole step).
        let target = cad.next_output(step).min(end);
        let stepped: Result<bool, dem_integrate::Instability> = {
            let (el, model, integrator) = (&mut run.elements, &mut run.model, &mut run.integrator);
            let bar = &bar;
            rayon::scope(move |_| {
                integrator.advance(el, model, target, |step| {
                    bar.set_position(step);
                    !stop.load(Ordering::Relaxed)
                })
            })
        };
        match stepped {
            Ok(true) => {}
            Ok(false) => {
                step = run.integrator.step;
                interrupted = true;
                break;
            }
            Err(e) => {
                bar.finish_and_clear();
                // The state is not finite or ran away: nothing of it is written.
                return Err(CliError::Failure(format!(
                    "the run went unstable: {e}; {} keeps everything up to its last commit (frames at steps {})",
                    path.display(),
                    frames
                        .last()
                        .map_or("none".to_string(), |f| format!("0..={}", f.0))
                )));
            }
        }
        step = run.integrator.step;
        let last = step == total;
        // Series rows are committed with frames and checkpoints, and at least once a
        // second (FLUSH) between them: a kill loses at most that much of the series.
        let mut staged = false;
        if step % cad.series == 0 || last {
            last_row = row(&mut run);
            file.series(last_row);
            staged = file.pending_rows() > 0 && last_commit.elapsed() >= FLUSH;
        }
        let framed = step % cad.frame == 0 || last;
        if framed {
            if !(step % cad.series == 0 || last) {
                run.model.update_virial(&run.elements.position);
            }
            file.frame(
                step,
                run.integrator.time(),
                &run.elements,
                run.model.virial.as_ref().map(|v| &v.out),
            )?;
            frames.push((step, run.integrator.time()));
            staged = true;
        }
        if step % cad.checkpoint == 0 || last {
            file.checkpoint(step, run.integrator.time(), &run.elements)?;
            staged = true;
        }
        if staged {
            file.commit()?;
            last_commit = Instant::now();
            if framed && args.xdmf {
                xdmf::write(&path, &plan.output.fields, run.elements.len(), &frames)?;
            }
        }
    }
    if step < total {
        interrupted = true;
        // A resumable stop: the state where it stopped.
        file.checkpoint(step, run.integrator.time(), &run.elements)?;
        file.commit()?;
    }
    bar.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let outcome = RunOutcome {
        file: path,
        elements: run.elements.len(),
        bonds: run.model.bonds.len(),
        dt: run.integrator.dt,
        stable_dt: run.stable.map(|s| s.critical),
        forced: run.forced,
        first_step: first,
        last_step: step,
        total_steps: total,
        seconds,
        last: if last_row.step == step {
            last_row
        } else {
            row(&mut run)
        },
        interrupted,
        frames: frames.len(),
    };
    file.close()?;
    Ok(outcome)
}

/// `solver.threads`, unless `--threads` already set the pool (the flag wins).
fn use_threads(plan: &Plan) {
    if let Some(t) = plan.solver.threads {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global();
    }
}

/// The summary table `dem run` prints at the end.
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
        ("kinetic energy", format!("{:.4e} J", o.last.kinetic_energy)),
    ];
    if let Some((p, v, dv)) = o.last.pressure {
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
    rows.push(("frames", o.frames.to_string()));
    if o.interrupted {
        rows.push((
            "stopped",
            format!(
                "at step {}: continue with `dem run SCENE --resume`",
                o.last_step
            ),
        ));
    }
    let mut s = String::new();
    for (k, v) in rows {
        let _ = writeln!(s, "{k:<15} {v}");
    }
    s
}

/// What `dem check` reports: the resolved pipeline, before any step.
pub struct CheckReport {
    pub plan: Plan,
    pub run: Run,
    pub cadences: Cadences,
    /// Measured cost of one step (s), over a few steps on a copy of the state.
    pub seconds_per_step: f64,
}

/// Builds the scene's pipeline and times a few steps, writing nothing.
pub fn check_scene(scene: &Path, output: Option<&Path>) -> Result<CheckReport, CliError> {
    let plan = scene::load(scene, output)?;
    check_output(&plan.output.file)?;
    use_threads(&plan);
    let sample = build_sample(&plan)?;
    let mut run = build_run(&plan, &sample)?;
    let cadences = Cadences::of(&plan, run.total_steps);
    // Time a few steps as a run takes them (inside the pool). Nothing the report
    // shows depends on the state they leave.
    let probe = 20.min(run.total_steps).max(1);
    let t0 = Instant::now();
    {
        let (el, model, integrator) = (&mut run.elements, &mut run.model, &mut run.integrator);
        let target = integrator.step + probe;
        rayon::scope(move |_| integrator.advance(el, model, target, |_| true))
            .map_err(|e| CliError::Failure(format!("the first steps went unstable: {e}")))?;
    }
    let seconds_per_step = t0.elapsed().as_secs_f64() / probe as f64;
    Ok(CheckReport {
        plan,
        run,
        cadences,
        seconds_per_step,
    })
}

/// Bytes held per element and per bond by the run's arrays (docs/integration.md).
pub const BYTES_PER_ELEMENT: usize = 168;
pub const BYTES_PER_BOND: usize = 164;

impl CheckReport {
    /// The text `dem check` prints.
    pub fn text(&self) -> String {
        use std::fmt::Write;
        let (p, r, c) = (&self.plan, &self.run, &self.cadences);
        let n = r.elements.len();
        let nb = r.model.bonds.len();
        let mut s = String::new();
        let _ = writeln!(s, "scene {}: valid", p.path.display());
        let _ = writeln!(s, "stages:");
        let source = match &p.domain {
            scene::DomainSource::Packing { params, .. } => {
                format!("generated ({}, seed {})", params.domain.kind(), params.seed)
            }
            scene::DomainSource::File(f) => format!("read from {}", f.display()),
            scene::DomainSource::Explicit { .. } => "listed in the scene".into(),
        };
        let _ = writeln!(s, "  sample       {n} elements, {nb} bonds, {source}");
        let _ = writeln!(
            s,
            "  beams        E_mu {:.4e} Pa, r_tilde {}, nu_mu {}, rotation measure {:?}",
            p.material.young, p.material.r_tilde, p.material.poisson, r.model.bonds.measure
        );
        match &r.model.pressure {
            Some(pr) => {
                let pts: Vec<String> = pr
                    .schedule
                    .points
                    .iter()
                    .map(|[t, v]| format!("({t:e} s, {v:e} Pa)"))
                    .collect();
                let _ = writeln!(
                    s,
                    "  pressure     {} on a surface of {} triangles over {} elements, V0 {:.6e} m^3",
                    pts.join(" "),
                    pr.surface.triangles.len(),
                    pr.surface.vertices.len(),
                    pr.volume0
                );
            }
            None => {
                let _ = writeln!(s, "  pressure     none (no loading.pressure)");
            }
        }
        match &r.model.virial {
            Some(v) => {
                let _ = writeln!(
                    s,
                    "  virial       Eq. 12, volume {} ({}), n_mean {:.3}{}; evaluated at outputs only",
                    v.params.volume.name(),
                    v.params.volume.equation(),
                    v.params.n_mean,
                    if v.params.volume == dem_virial::EffectiveVolume::ShapeCorrected {
                        format!(
                            ", c = {:.4} from {}",
                            v.params.shape_correction, v.shape_correction_origin
                        )
                    } else {
                        String::new()
                    }
                );
            }
            None => {
                let _ = writeln!(s, "  virial       none (no [virial] table)");
            }
        }
        for (k, (cp, size)) in p.conditions.iter().zip(&r.condition_sizes).enumerate() {
            let _ = writeln!(s, "  condition {k}  {:?} on {size} elements", cp.kind);
        }
        let _ = writeln!(
            s,
            "  integrator   velocity Verlet, rotation {:?}, damping {:?}",
            r.integrator.rotation, r.integrator.damping
        );
        let _ = writeln!(s, "time step:");
        match r.stable {
            Some(st) => {
                let _ = writeln!(
                    s,
                    "  dt {:.4e} s = {:.3} of the stable estimate {:.4e} s (set by element {}){}",
                    r.integrator.dt,
                    r.integrator.dt / st.critical,
                    st.critical,
                    st.element,
                    if r.forced {
                        "; ABOVE IT, forced by solver.force_dt"
                    } else {
                        ""
                    }
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "  dt {:.4e} s (no bonds: no stable estimate)",
                    r.integrator.dt
                );
            }
        }
        let total = r.total_steps;
        let _ = writeln!(
            s,
            "  {total} steps, {:.4e} s simulated",
            total as f64 * r.integrator.dt
        );
        let frames = total / c.frame + 1 + u64::from(total % c.frame != 0);
        let rows = total / c.series + 1 + u64::from(total % c.series != 0);
        let fields: Vec<&str> = p.output.fields.iter().map(|f| f.name()).collect();
        let width: usize = p.output.fields.iter().map(|f| f.width()).sum();
        let file_bytes = frames as usize * n * width * 8
            + (2 * n * 3 + 2 * n * 3 + n * 2) * 8
            + nb * 16
            + rows as usize * 8 * 6;
        let _ = writeln!(s, "output {}:", p.output.file.display());
        let _ = writeln!(
            s,
            "  {frames} frames (every {} steps) of {}; {rows} series rows (every {} steps); checkpoint every {} steps",
            c.frame,
            fields.join(", "),
            c.series,
            c.checkpoint
        );
        let mem = n * BYTES_PER_ELEMENT + nb * BYTES_PER_BOND;
        let _ = writeln!(
            s,
            "estimates: memory {:.1} MiB (state and bonds), file {:.1} MiB, run time {:.1} s ({:.3} ms per step, measured over {} steps)",
            mem as f64 / 1048576.0,
            file_bytes as f64 / 1048576.0,
            self.seconds_per_step * total as f64,
            self.seconds_per_step * 1e3,
            20.min(total).max(1)
        );
        s
    }
}
