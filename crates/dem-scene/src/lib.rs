//! Scenes as a library: the TOML file a run is described by, checked where it was
//! written, and built into `dem-sim`'s objects; the shipped silica law and
//! calibrations as values. `dem run` is this crate plus argument parsing and
//! printing: a driver that goes through [`Scene`] makes every check `dem run`
//! makes, and writes the same file.
//!
//! - [`schema`]: the tables as written; every table denies unknown keys and every
//!   value keeps its place in the file.
//! - [`Scene`]: the resolved scene, in the library's types ([`Scene::load`]); an
//!   error says file:line:column, the key's path, and what is allowed. The layout
//!   and every key are in docs/scenes.md.
//! - [`build`]: a scene mapped onto `dem-sim` (the sample, the setup, the stages);
//!   [`Scene::build`] gives the whole [`Run`].
//! - [`shipped`]: the data the code was calibrated with (the silica law, the moduli
//!   calibration, the shape correction study), each also readable from a user's file.
//!
//! A scene run from Rust, as `dem run` runs it:
//!
//! ```
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("bar.toml");
//! std::fs::write(&path, r#"
//! [domain]
//! elements = [{ position = [0.0, 0.0, 0.0], radius = 5e-4 },
//!             { position = [1e-3, 0.0, 0.0], radius = 5e-4 }]
//! bonds = [[0, 1]]
//! [material]
//! young = 129e9
//! r_tilde = 0.6
//! poisson = 0.3
//! density = 3235.0
//! [[loading.conditions]]
//! elements = { ids = [0] }
//! fixed = true
//! [[loading.initial]]
//! elements = { ids = [1] }
//! velocity = [0.01, 0.0, 0.0]
//! [solver]
//! steps = 100
//! "#)?;
//! let scene = dem_scene::Scene::load(&path)?;
//! let mut run = scene.build()?;
//! let end = run.run_to_file(&dir.path().join("bar.h5"))?;
//! assert_eq!(end.step, 100);
//! // The free end oscillates about its rest place: the bond is stretched or
//! // compressed by a small fraction of its length, never broken.
//! let x = run.simulation.elements().position[1].x;
//! assert!((x - 1e-3).abs() < 1e-5, "{x}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod build;
pub mod calibration;
pub mod error;
pub mod law;
pub mod origin;
pub mod packing_config;
mod resolve;
pub mod scene;
pub mod schema;
pub mod shipped;

use std::path::Path;

use dem_io::h5::Attr;
use dem_io::{IoError, RunFile, RunHeader};
use dem_sim::{Cadences, Observer, RunEnd, RunError, Sample, Simulation};

pub use error::SceneError;
pub use resolve::{DEFAULT_FRAMES, DEFAULT_SAFETY, DEFAULT_SERIES, load, load_resuming, load_text};
pub use scene::*;

/// The most worker threads `--threads` and `solver.threads` accept: each is an
/// OS thread with its own stack, so a million of them never finish starting.
pub const MAX_THREADS: usize = 1024;

impl Scene {
    /// Reads and resolves the scene file `path` (its output file as the scene says).
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        resolve::load(path, None)
    }

    /// Packs or reads the scene's sample and builds its [`Run`].
    pub fn build(&self) -> Result<Run, SceneError> {
        self.build_on(build::build_sample(self)?)
    }

    /// Builds the scene's [`Run`] on `sample` (a campaign packs once for many
    /// scenes).
    pub fn build_on(&self, sample: Sample) -> Result<Run, SceneError> {
        let simulation = build::build_run(self, sample)?;
        let total_steps = build::total_steps(self, simulation.dt())?;
        Ok(Run {
            inputs: self
                .inputs()
                .into_iter()
                .map(|(what, p)| (what, p.to_path_buf()))
                .collect(),
            cadences: self.cadences(total_steps),
            header: self.run_header(total_steps),
            total_steps,
            simulation,
        })
    }

    /// The output cadences of a run of `total` steps: `output.frames` (a count or
    /// a cadence), `output.series_every`, `output.checkpoint_every` (default: each
    /// frame).
    pub fn cadences(&self, total: u64) -> Cadences {
        let frame = self.output.frames.every(total);
        Cadences {
            frame,
            series: self.output.series.every(total),
            checkpoint: self.output.checkpoint.unwrap_or(frame),
        }
    }

    /// The run file's header for a run of `total` steps: the scene's text, the
    /// fields, and the densification law's material file (what `dem plot` draws the
    /// run beside).
    pub fn run_header(&self, total: u64) -> RunHeader {
        RunHeader {
            scene: Some((self.text.clone(), self.path.display().to_string())),
            total_steps: Some(total),
            series_rows: Some(total / self.output.series.every(total).max(1) + 1),
            targets: self.domain_targets,
            fields: self.output.fields.clone(),
            attributes: self.run_attributes(),
        }
    }

    /// The run file's attributes beside the simulation's: where the material came
    /// from (and the macroscopic targets it was calibrated for), and the
    /// densification law's material file.
    fn run_attributes(&self) -> Vec<(String, Attr)> {
        let mut a: Vec<(String, Attr)> = vec![(
            "material/source".into(),
            self.material_source.as_str().into(),
        )];
        if let Some([young, poisson]) = self.material_targets {
            a.push(("material/young_macro".into(), young.into()));
            a.push(("material/poisson_macro".into(), poisson.into()));
        }
        if let Some(f) = &self.calibration_file {
            a.push((
                "material/calibration_file".into(),
                f.display().to_string().into(),
            ));
        }
        if let Some(d) = &self.densification {
            a.push(("densification_law".into(), d.law_text.as_str().into()));
            a.push((
                "densification_law_file".into(),
                d.law_path.display().to_string().into(),
            ));
        }
        a
    }

    /// The densification of `sim` (a run of this scene) beside the law, if the
    /// scene densifies.
    pub fn densified_state(&self, sim: &Simulation) -> Option<DensifiedState> {
        let d = self.densification.as_ref()?;
        let e = sim.stage::<dem_sim::Densification>()?.permanent_strain();
        let n = e.len().max(1) as f64;
        let max = d.law.max_permanent_strain();
        let max_pressure = self.pressure.as_ref().map_or(0.0, |p| {
            p.schedule.points().iter().map(|q| q[1]).fold(0.0, f64::max)
        });
        Some(DensifiedState {
            mean_permanent_strain: e.iter().sum::<f64>() / n,
            largest_permanent_strain: e.iter().copied().fold(0.0, f64::max),
            saturated: e.iter().filter(|&&x| x >= max).count() as f64 / n,
            max_pressure,
            law_permanent_strain: d.law.permanent_strain_after_cycle(max_pressure),
        })
    }
}

/// Refuses work whose arrays need more memory than the machine has available
/// (Linux `MemAvailable`), before allocating any: an allocation beyond it aborts
/// the process (exit 134) or swaps for hours.
pub fn check_memory(bytes: usize, what: &str, instead: &str) -> Result<(), SceneError> {
    let Some(available) = available_memory() else {
        return Ok(());
    };
    if bytes > available {
        let gib = |b: usize| b as f64 / (1u64 << 30) as f64;
        return Err(SceneError::Input(format!(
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

/// The densification at the end of a run, beside the law.
#[derive(Debug, Clone, PartialEq)]
pub struct DensifiedState {
    /// The elements' mean permanent volumetric strain.
    pub mean_permanent_strain: f64,
    /// The largest element's.
    pub largest_permanent_strain: f64,
    /// The fraction of elements at saturation.
    pub saturated: f64,
    /// The largest pressure of the schedule (Pa).
    pub max_pressure: f64,
    /// The law's permanent strain after a cycle to it.
    pub law_permanent_strain: f64,
}

/// A scene built: the simulation at rest and what its run needs.
pub struct Run {
    /// The simulation, at step 0.
    pub simulation: Simulation,
    /// The run's step count (`solver.steps` or `solver.duration` at the time step).
    pub total_steps: u64,
    /// When frames, series rows and checkpoints are output.
    pub cadences: Cadences,
    /// The run file's header.
    pub header: RunHeader,
    /// The files the scene reads, `(what, path)`: an output may be none of them.
    pub inputs: Vec<(&'static str, std::path::PathBuf)>,
}

impl Run {
    /// Steps the simulation to the end, outputting to `observer` at the cadences.
    pub fn run<O: Observer>(&mut self, observer: &mut O) -> Result<RunEnd, RunError<O::Error>> {
        dem_sim::run(
            &mut self.simulation,
            self.total_steps,
            self.cadences,
            observer,
            |_| true,
        )
    }

    /// Runs to the end into a new run file at `path` (what `dem run` writes),
    /// closed on return. Refused, as `dem run` refuses it, when `path` cannot be
    /// written safely, is one of the scene's inputs, or is being written by
    /// another run (a lock held until the return).
    pub fn run_to_file(&mut self, path: &Path) -> Result<RunEnd, RunError<IoError>> {
        let inputs: Vec<(&str, &Path)> =
            self.inputs.iter().map(|(w, p)| (*w, p.as_path())).collect();
        dem_io::files::writable_output(path)
            .and_then(|()| dem_io::files::not_an_input(path, &inputs))
            .map_err(RunError::Observer)?;
        let _lock = dem_io::files::OutputLock::acquire(path).map_err(RunError::Observer)?;
        let mut file =
            RunFile::create(path, &self.header, &self.simulation).map_err(RunError::Observer)?;
        let end = self.run(&mut file)?;
        file.close().map_err(RunError::Observer)?;
        Ok(end)
    }
}
