//! The Python module `dem`: scenes loaded and run as `dem run` runs them, and
//! simulations stepped from a script, their state read as numpy views in place.
//!
//! - A run releases the GIL and steps on a thread of its own, while the calling
//!   thread waits for it and checks Python's signals: Ctrl-C raises
//!   `KeyboardInterrupt` after the run has stopped at a step, checkpointed and
//!   closed its file (the run's cancel token is an `AtomicBool` its `go_on` reads
//!   on the workers).
//! - State views (`positions`, ...) are numpy arrays over the simulation's own
//!   arrays (never reallocated: `dem_sim::StatePart`), read-only, with the
//!   simulation as their base. A run holds the simulation mutably: Python's
//!   borrow check refuses every other access to it until the run returns.
//! - A callback gets a `Frame`, which reads the state (copies) only while it runs.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use dem_sim::{Cadences, Observation, Observer, RunError, SimError, StatePart};
use numpy::ndarray::ArrayView2;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(
    dem,
    SceneError,
    PyValueError,
    "A scene, material, calibration or domain file that cannot be used: the message says what, where (file:line:column and key) and what is allowed."
);
create_exception!(
    dem,
    InstabilityError,
    PyRuntimeError,
    "The run went unstable (a non-finite state, the energy balance broken, an element too fast): the message gives the step, the element and the quantity."
);
create_exception!(
    dem,
    OutputError,
    PyOSError,
    "A run file that could not be written (or read for a resume)."
);

fn scene_error(e: dem_scene::SceneError) -> PyErr {
    match e {
        dem_scene::SceneError::Input(m) => SceneError::new_err(m),
        dem_scene::SceneError::Failure(m) => PyRuntimeError::new_err(m),
        dem_scene::SceneError::Interrupted(m) => pyo3::exceptions::PyKeyboardInterrupt::new_err(m),
    }
}

fn sim_error(e: SimError) -> PyErr {
    let unstable = matches!(
        e,
        SimError::Instability(_)
            | SimError::EnergyBalance { .. }
            | SimError::EnergyCreated { .. }
            | SimError::NonFinite { .. }
            | SimError::Loads { .. }
    );
    if unstable {
        InstabilityError::new_err(e.to_string())
    } else {
        PyValueError::new_err(e.to_string())
    }
}

fn io_error(e: dem_io::IoError) -> PyErr {
    OutputError::new_err(e.to_string())
}

fn run_error(e: RunError<dem_io::IoError>) -> PyErr {
    match e {
        RunError::Simulation(e) => sim_error(e),
        RunError::Observer(e) => io_error(e),
    }
}

/// A scene file resolved: every check `dem run` makes is made here.
#[pyclass(module = "dem", frozen)]
struct Scene {
    scene: dem_scene::Scene,
}

#[pymethods]
impl Scene {
    /// Reads and resolves the scene file `path`; `output` overrides its
    /// `output.file`. A bad scene raises `SceneError` (a `ValueError`) naming
    /// the file, line, column and key.
    #[staticmethod]
    #[pyo3(signature = (path, output = None))]
    fn load(path: PathBuf, output: Option<PathBuf>) -> PyResult<Scene> {
        let scene = dem_scene::load(&path, output.as_deref()).map_err(scene_error)?;
        Ok(Scene { scene })
    }

    /// Resolves scene text as if it were the file `path` (relative paths are
    /// taken from its directory, errors name it).
    #[staticmethod]
    #[pyo3(signature = (text, path = PathBuf::from("scene.toml"), output = None))]
    fn from_str(text: &str, path: PathBuf, output: Option<PathBuf>) -> PyResult<Scene> {
        let scene = dem_scene::load_text(&path, text, output.as_deref()).map_err(scene_error)?;
        Ok(Scene { scene })
    }

    /// The scene file's path.
    #[getter]
    fn path(&self) -> PathBuf {
        self.scene.path.clone()
    }

    /// The scene's text.
    #[getter]
    fn text(&self) -> &str {
        &self.scene.text
    }

    /// The run file the scene writes.
    #[getter]
    fn output(&self) -> PathBuf {
        self.scene.output.file.clone()
    }

    /// Packs (or reads) the sample and builds the simulation at step 0, the GIL
    /// released; `threads` (else `solver.threads`, else every core) sets its
    /// thread pool. Ctrl-C stops a packing with `KeyboardInterrupt`.
    #[pyo3(signature = (threads = None))]
    fn build(&self, py: Python<'_>, threads: Option<usize>) -> PyResult<Simulation> {
        let pool = thread_pool(threads.or(self.scene.solver.threads))?;
        let stop = AtomicBool::new(false);
        let scene = &self.scene;
        let built = watched(py, &stop, pool.as_deref(), || {
            let sample =
                dem_scene::build::build_sample_until(scene, || !stop.load(Ordering::Relaxed))?;
            scene.build_on(sample)
        })?;
        let run = built.map_err(scene_error)?;
        Ok(Simulation {
            plan: Some(Plan {
                total_steps: run.total_steps,
                cadences: run.cadences,
                header: run.header,
                inputs: run.inputs,
                output: Some(scene.output.file.clone()),
            }),
            sim: run.simulation,
            pool,
        })
    }

    /// The scene's whole run, as `dem run` does it: builds, runs to the end into
    /// the scene's run file (`output` overrides it), the same file bit for bit.
    /// Returns the run's end (`RunEnd`).
    #[pyo3(signature = (output = None, threads = None))]
    fn run(
        &self,
        py: Python<'_>,
        output: Option<PathBuf>,
        threads: Option<usize>,
    ) -> PyResult<RunEnd> {
        let mut sim = self.build(py, threads)?;
        let file = output.unwrap_or_else(|| self.scene.output.file.clone());
        sim.run_inner(py, None, Some(file), 0, None)
    }

    fn __repr__(&self) -> String {
        format!("Scene.load({:?})", self.scene.path.display().to_string())
    }
}

/// What a scene gives its run: the step count, the cadences, the file's header.
struct Plan {
    total_steps: u64,
    cadences: Cadences,
    header: dem_io::RunHeader,
    inputs: Vec<(&'static str, PathBuf)>,
    /// The scene's run file (none for a simulation built in code).
    output: Option<PathBuf>,
}

fn thread_pool(threads: Option<usize>) -> PyResult<Option<Arc<rayon::ThreadPool>>> {
    let Some(t) = threads else {
        return Ok(None);
    };
    if t == 0 || t > dem_scene::MAX_THREADS {
        return Err(PyValueError::new_err(format!(
            "threads = {t}: a count from 1 to {}",
            dem_scene::MAX_THREADS
        )));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(t)
        .build()
        .map(|p| Some(Arc::new(p)))
        .map_err(|e| PyRuntimeError::new_err(format!("threads = {t}: {e}")))
}

/// Runs `work` on a thread of its own (in `pool` when given) with the GIL
/// released, while this thread checks Python's signals every 50 ms: a signal's
/// error raises `stop`, `work` is waited for, and the error is returned (after
/// `work` stopped: its file, if any, is closed and consistent).
fn watched<T: Send>(
    py: Python<'_>,
    stop: &AtomicBool,
    pool: Option<&rayon::ThreadPool>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let (out, signal) = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel();
            s.spawn(move || {
                // A panic is this module's bug: raised as a RuntimeError with
                // its message, not an abort of the interpreter.
                // On a worker of the pool: the run's own parallel loops (and
                // each step after a pause) then start there, not handed over
                // from this thread each time (100 us a pause, measured).
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match pool {
                    Some(p) => p.install(work),
                    None => {
                        let mut out = None;
                        rayon::scope(|_| out = Some(work()));
                        out.expect("the scope ran it")
                    }
                }));
                let _ = tx.send(r);
            });
            let mut signal = None;
            loop {
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(r) => return (Some(r), signal),
                    Err(mpsc::RecvTimeoutError::Disconnected) => return (None, signal),
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                }
                if signal.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    stop.store(true, Ordering::Relaxed);
                    signal = Some(e);
                }
            }
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    match out {
        Some(Ok(r)) => Ok(r),
        Some(Err(panic)) => {
            let m = (panic.downcast_ref::<String>().map(String::as_str))
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("no message");
            Err(PyRuntimeError::new_err(format!(
                "internal error (please report it): {m}"
            )))
        }
        None => Err(PyRuntimeError::new_err(
            "the run's thread ended without an answer",
        )),
    }
}

/// A simulation: a built scene (or any `dem_sim::Simulation`), stepped from
/// Python. Its state is read as numpy views in place and set between runs.
#[pyclass(module = "dem")]
struct Simulation {
    sim: dem_sim::Simulation,
    plan: Option<Plan>,
    pool: Option<Arc<rayon::ThreadPool>>,
}

/// The run's observer: its run file, if it has one.
struct Output(Option<dem_io::RunFile>);

impl Observer for Output {
    type Error = dem_io::IoError;
    fn series(
        &mut self,
        sim: &mut dem_sim::Simulation,
        row: &Observation,
    ) -> Result<(), Self::Error> {
        self.0.as_mut().map_or(Ok(()), |f| f.series(sim, row))
    }
    fn frame(&mut self, sim: &mut dem_sim::Simulation) -> Result<(), Self::Error> {
        self.0.as_mut().map_or(Ok(()), |f| Observer::frame(f, sim))
    }
    fn checkpoint(&mut self, sim: &mut dem_sim::Simulation) -> Result<(), Self::Error> {
        self.0
            .as_mut()
            .map_or(Ok(()), |f| Observer::checkpoint(f, sim))
    }
    fn commit(&mut self, step: u64, durable: bool) -> Result<(), Self::Error> {
        self.0
            .as_mut()
            .map_or(Ok(()), |f| Observer::commit(f, step, durable))
    }
}

/// Cadences that output nothing but the end (an energy balance check there).
const AT_END: Cadences = Cadences {
    frame: u64::MAX,
    series: u64::MAX,
    checkpoint: u64::MAX,
};

impl Simulation {
    fn view<'py>(slf: &Bound<'py, Self>, part: StatePart) -> PyResult<Bound<'py, PyArray2<f64>>> {
        // Refused (RuntimeError) while a run holds the simulation.
        let this = slf.try_borrow()?;
        let data = this.sim.state(part);
        let rows = data.len() / part.width();
        let view = ArrayView2::from_shape((rows, part.width()), data)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        // SAFETY: the state's arrays are never reallocated (dem_sim::StatePart),
        // and the simulation, the array's base, outlives the array.
        let array = unsafe { PyArray2::borrow_from_array(&view, slf.clone().into_any()) };
        array.getattr("flags")?.setattr("writeable", false)?;
        Ok(array)
    }

    fn set(&mut self, part: StatePart, values: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let a = values.as_array();
        let n = self.sim.elements().len();
        if a.dim() != (n, part.width()) {
            return Err(PyValueError::new_err(format!(
                "{}: an array of shape {:?}, expected ({n}, {})",
                part.name(),
                a.dim(),
                part.width()
            )));
        }
        let flat: Vec<f64> = a.iter().copied().collect();
        self.sim.set_state(part, &flat).map_err(sim_error)
    }

    /// The run of this simulation to `until`, into `file` if given, pausing every
    /// `every` steps for `callback`.
    fn run_inner(
        &mut self,
        py: Python<'_>,
        until: Option<u64>,
        file: Option<PathBuf>,
        every: u64,
        callback: Option<Py<PyAny>>,
    ) -> PyResult<RunEnd> {
        let end = match (until, self.plan.as_ref()) {
            (Some(u), _) => u,
            (None, Some(p)) => p.total_steps,
            (None, None) => {
                return Err(PyValueError::new_err(
                    "until: the step to run to (this simulation has no scene to give its step count)",
                ));
            }
        };
        if end < self.sim.step() {
            return Err(PyValueError::new_err(format!(
                "until = {end}: a step at or after the current one ({})",
                self.sim.step()
            )));
        }
        let (cadences, mut output, _lock) = match file {
            None => (AT_END, Output(None), None),
            Some(path) => {
                let plan = self.plan.as_ref().ok_or_else(|| {
                    PyValueError::new_err("file: a run file needs the run's step count and cadences (a scene's, or those given to Simulation())")
                })?;
                if self.sim.step() != 0 || self.sim.restored_at().is_some() {
                    return Err(PyValueError::new_err(format!(
                        "file: a run file starts at step 0 and this simulation is at step {}: write the file from the start, or run on without one",
                        self.sim.step()
                    )));
                }
                let inputs: Vec<(&str, &std::path::Path)> =
                    plan.inputs.iter().map(|(w, p)| (*w, p.as_path())).collect();
                dem_io::files::writable_output(&path)
                    .and_then(|()| dem_io::files::not_an_input(&path, &inputs))
                    .map_err(io_error)?;
                let lock = dem_io::files::OutputLock::acquire(&path).map_err(io_error)?;
                let f =
                    dem_io::RunFile::create(&path, &plan.header, &self.sim).map_err(io_error)?;
                (plan.cadences, Output(Some(f)), Some(lock))
            }
        };
        let stop = AtomicBool::new(false);
        let failed: std::sync::Mutex<Option<PyErr>> = std::sync::Mutex::new(None);
        let sim = &mut self.sim;
        let go_on = |_step: u64| !stop.load(Ordering::Relaxed);
        let ended = watched(py, &stop, self.pool.as_deref(), || {
            let r = match &callback {
                None => dem_sim::run(sim, end, cadences, &mut output, go_on),
                Some(cb) => {
                    dem_sim::run_pausing(sim, end, cadences, &mut output, go_on, every, |s| {
                        call_back(cb, s, &failed)
                    })
                }
            };
            let closed = output.0.map_or(Ok(()), |f| f.close());
            (r, closed)
        });
        let (ended, closed) = ended?;
        if let Some(e) = failed.lock().expect("not poisoned").take() {
            return Err(e);
        }
        let ended = ended.map_err(run_error)?;
        closed.map_err(io_error)?;
        Python::attach(|py| RunEnd::new(py, &ended))
    }
}

/// Calls `cb(frame)` with the GIL; an exception stops the run (kept in
/// `failed`, raised once the run has stopped).
fn call_back(
    cb: &Py<PyAny>,
    sim: &dem_sim::Simulation,
    failed: &std::sync::Mutex<Option<PyErr>>,
) -> bool {
    Python::attach(|py| {
        let valid = Arc::new(AtomicBool::new(true));
        let frame = Frame {
            step: sim.step(),
            time: sim.time(),
            sim: SimPtr(sim as *const _),
            valid: valid.clone(),
        };
        let r = Py::new(py, frame).and_then(|f| cb.call1(py, (f,)));
        valid.store(false, Ordering::Release);
        match r {
            Ok(_) => true,
            Err(e) => {
                *failed.lock().expect("not poisoned") = Some(e);
                false
            }
        }
    })
}

#[pymethods]
impl Simulation {
    /// A simulation built in code: `sample` (a `Sample`) of `material` (a
    /// `Material`), under the hydrostatic `pressure` schedule `[[t (s), p (Pa)],
    /// ...]` if given, with local non-viscous `damping` of this coefficient if
    /// given, at `safety` times the stable time step (or the time step `dt`),
    /// for `steps` steps or a `duration` (s), writing `frames` frames and
    /// `series` series rows (counts over the run) of the positions to a run
    /// file if `run(file=...)` asks. What a scene gives the same builds the same
    /// simulation, bit for bit.
    #[new]
    #[pyo3(signature = (sample, material, *, pressure = None, damping = None, safety = None, dt = None, steps = None, duration = None, frames = dem_scene::DEFAULT_FRAMES, series = dem_scene::DEFAULT_SERIES, threads = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        sample: &Sample,
        material: &Material,
        pressure: Option<Vec<[f64; 2]>>,
        damping: Option<f64>,
        safety: Option<f64>,
        dt: Option<f64>,
        steps: Option<u64>,
        duration: Option<f64>,
        frames: u64,
        series: u64,
        threads: Option<usize>,
    ) -> PyResult<Simulation> {
        let mut setup = dem_sim::Setup::new(material.material);
        if let Some(p) = pressure {
            setup.loading.pressure = Some(
                dem_sim::PressureSchedule::new(p)
                    .map_err(|e| PyValueError::new_err(e.to_string()))?,
            );
        }
        if let Some(c) = damping {
            setup.solver.damping = dem_sim::Damping::LocalNonViscous { coefficient: c };
        }
        setup.solver.time_step = match (safety, dt) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "safety, dt: give one of them (a fraction of the stable step, or the step)",
                ));
            }
            (Some(f), None) => dem_sim::TimeStep::Safety(f),
            (None, Some(dt)) => dem_sim::TimeStep::Given(dt),
            (None, None) => dem_sim::TimeStep::default(),
        };
        if frames == 0 || series == 0 {
            return Err(PyValueError::new_err("frames, series: counts >= 1"));
        }
        let pool = thread_pool(threads)?;
        let stop = AtomicBool::new(false);
        let sample = sample.sample.clone();
        let sim = watched(py, &stop, pool.as_deref(), || {
            dem_sim::Simulation::new(sample, setup)
        })?
        .map_err(sim_error)?;
        let total = match (steps, duration) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err("steps, duration: give one of them"));
            }
            (Some(0), None) => return Err(PyValueError::new_err("steps = 0: a count >= 1")),
            (Some(n), None) => Some(n),
            (None, Some(d)) => Some(
                dem_sim::steps_for(d, sim.dt())
                    .map_err(|e| PyValueError::new_err(e.to_string()))?,
            ),
            (None, None) => None,
        };
        let plan = total.map(|total| {
            let frame = total.div_ceil(frames).max(1);
            let series = total.div_ceil(series).max(1);
            Plan {
                total_steps: total,
                cadences: Cadences {
                    frame,
                    series,
                    checkpoint: frame,
                },
                header: dem_io::RunHeader {
                    total_steps: Some(total),
                    series_rows: Some(total / series + 1),
                    fields: vec![dem_io::FrameField::Position],
                    ..Default::default()
                },
                inputs: Vec::new(),
                output: None,
            }
        });
        Ok(Simulation { sim, plan, pool })
    }

    /// The current step.
    #[getter]
    fn step(&self) -> u64 {
        self.sim.step()
    }

    /// The current time (s).
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }

    /// The time step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.sim.dt()
    }

    /// The scene's step count (None for a simulation without a scene).
    #[getter]
    fn total_steps(&self) -> Option<u64> {
        self.plan.as_ref().map(|p| p.total_steps)
    }

    /// The run file the scene writes.
    #[getter]
    fn output(&self) -> Option<PathBuf> {
        self.plan.as_ref().and_then(|p| p.output.clone())
    }

    /// The number of elements.
    fn __len__(&self) -> usize {
        self.sim.elements().len()
    }

    /// The number of bonds.
    #[getter]
    fn bonds(&self) -> usize {
        self.sim.bonds().len()
    }

    /// Centres (m), (n, 3), a read-only view in place.
    #[getter]
    fn positions<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::view(slf, StatePart::Position)
    }

    #[setter]
    fn set_positions(&mut self, v: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        self.set(StatePart::Position, v)
    }

    /// Velocities (m/s), (n, 3), a read-only view in place.
    #[getter]
    fn velocities<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::view(slf, StatePart::Velocity)
    }

    #[setter]
    fn set_velocities(&mut self, v: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        self.set(StatePart::Velocity, v)
    }

    /// Orientations (body to world), (n, 4) unit quaternions x, y, z, w (scalar
    /// last, as scipy's Rotation.from_quat reads them; the run file writes
    /// w, x, y, z), a read-only view in place.
    #[getter]
    fn orientations<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::view(slf, StatePart::Orientation)
    }

    #[setter]
    fn set_orientations(&mut self, v: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        self.set(StatePart::Orientation, v)
    }

    /// Angular velocities in the world frame (rad/s), (n, 3), a read-only view.
    #[getter]
    fn angular_velocities<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::view(slf, StatePart::AngularVelocity)
    }

    #[setter]
    fn set_angular_velocities(&mut self, v: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        self.set(StatePart::AngularVelocity, v)
    }

    /// Net forces at the current state (N), (n, 3), a read-only view.
    #[getter]
    fn forces<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::view(slf, StatePart::Force)
    }

    /// Net torques at the current state (N m), (n, 3), a read-only view.
    #[getter]
    fn torques<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::view(slf, StatePart::Torque)
    }

    /// The elements' radii (m), (n,), a copy.
    #[getter]
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.sim.sample().radii())
    }

    /// The elements' masses (kg), (n,), a copy.
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sim.elements().mass)
    }

    /// The densification's permanent volumetric strain per element (a copy), or
    /// None without a densification stage.
    #[getter]
    fn permanent_strain<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        permanent_strain(py, &self.sim)
    }

    /// The scalar observation of the current state, as a dict named as the run
    /// file's series (step, time, kinetic_energy, ..., pressure, volume_change).
    fn observe<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let row = self.sim.observe().map_err(sim_error)?;
        observation(py, &row)
    }

    /// Steps `steps` steps on (no file; the energy balance is checked at the
    /// end), the GIL released; Ctrl-C stops it at a step with KeyboardInterrupt.
    fn advance(&mut self, py: Python<'_>, steps: u64) -> PyResult<RunEnd> {
        let end = self.sim.step().saturating_add(steps);
        self.run_inner(py, Some(end), None, 0, None)
    }

    /// Runs to step `until` (default: the scene's end) as `dem run` does, into
    /// the run file `file` if given (from step 0 only), calling `callback(frame)`
    /// every `every` steps (a `Frame`: step, time and copies of the state,
    /// readable during the call only). An exception in the callback stops the
    /// run at that step (checkpointed, the file closed) and is raised. Ctrl-C
    /// stops it likewise with KeyboardInterrupt.
    #[pyo3(signature = (until = None, file = None, every = None, callback = None))]
    fn run(
        &mut self,
        py: Python<'_>,
        until: Option<u64>,
        file: Option<PathBuf>,
        every: Option<u64>,
        callback: Option<Py<PyAny>>,
    ) -> PyResult<RunEnd> {
        let every = match (every, &callback) {
            (Some(0), _) => return Err(PyValueError::new_err("every = 0: a step count >= 1")),
            (Some(e), Some(_)) => e,
            (None, Some(_)) => 1,
            (Some(_), None) => {
                return Err(PyValueError::new_err(
                    "every: given without a callback to call",
                ));
            }
            (None, None) => 0,
        };
        self.run_inner(py, until, file, every, callback)
    }

    /// Iterates over the simulation every `every` steps to `until` (default: the
    /// scene's end), yielding the simulation itself at each stop: its views are
    /// the state there.
    #[pyo3(signature = (every, until = None))]
    fn frames(slf: Bound<'_, Self>, every: u64, until: Option<u64>) -> PyResult<Frames> {
        if every == 0 {
            return Err(PyValueError::new_err("every = 0: a step count >= 1"));
        }
        let end = match until {
            Some(u) => u,
            None => slf
                .try_borrow()?
                .plan
                .as_ref()
                .map(|p| p.total_steps)
                .ok_or_else(|| {
                    PyValueError::new_err("until: the step to run to (no scene gives it)")
                })?,
        };
        Ok(Frames {
            sim: slf.unbind(),
            every,
            end,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "<dem.Simulation: {} elements, {} bonds, step {} of {}>",
            self.sim.elements().len(),
            self.sim.bonds().len(),
            self.sim.step(),
            self.plan
                .as_ref()
                .map_or("?".into(), |p| p.total_steps.to_string())
        )
    }
}

fn permanent_strain<'py>(
    py: Python<'py>,
    sim: &dem_sim::Simulation,
) -> Option<Bound<'py, PyArray1<f64>>> {
    let d = sim.stage::<dem_sim::Densification>()?;
    Some(PyArray1::from_vec(py, d.permanent_strain()))
}

fn observation<'py>(py: Python<'py>, row: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let e = &row.energies;
    d.set_item("step", row.step)?;
    d.set_item("time", row.time)?;
    d.set_item("kinetic_energy", e.kinetic)?;
    d.set_item("elastic_energy", e.elastic)?;
    d.set_item("pressure_work", e.pressure_work)?;
    d.set_item("load_work", e.load_work)?;
    d.set_item("stage_work", e.stage_work)?;
    d.set_item("dissipated_energy", e.dissipated)?;
    d.set_item("friction_dissipated", e.friction)?;
    d.set_item("energy_imbalance", e.relative_imbalance())?;
    if let Some(p) = &row.pressure {
        d.set_item("pressure", p.pressure)?;
        d.set_item("volume", p.volume)?;
        d.set_item("volume_change", p.volume_change)?;
    }
    if let Some((s, b)) = row.virial {
        d.set_item("specimen_pressure", s)?;
        d.set_item("boundary_pressure", b)?;
    }
    if let Some(i) = &row.indenter {
        d.set_item("indenter_depth", i.depth)?;
        d.set_item("indenter_force", i.force)?;
        d.set_item("indenter_contacts", i.contacts)?;
        d.set_item("indenter_area", i.area)?;
    }
    if let Some(u) = row.unbalanced_force {
        d.set_item("unbalanced_force", u)?;
    }
    if !row.probes.is_empty() {
        d.set_item("probes", row.probes.clone())?;
    }
    Ok(d)
}

/// The bond material: the beams' Young's modulus `young` (Pa), radius ratio
/// `r_tilde`, Poisson's ratio `poisson`, the elements' `density` (kg/m^3), and
/// the surface bonds' modulus factor `skin`.
#[pyclass(module = "dem", frozen)]
#[derive(Clone)]
struct Material {
    material: dem_sim::Material,
}

#[pymethods]
impl Material {
    /// Refused (ValueError) outside the ranges: E > 0, 0 < r_tilde <= 1,
    /// -1 < nu < 0.5, density > 0, 0 < skin <= 10.
    #[new]
    #[pyo3(signature = (young, r_tilde, poisson, density, skin = dem_sim::SKIN))]
    fn new(young: f64, r_tilde: f64, poisson: f64, density: f64, skin: f64) -> PyResult<Material> {
        let material = dem_sim::Material {
            young,
            r_tilde,
            poisson,
            density,
            skin,
        };
        material
            .validate()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Material { material })
    }

    /// Silica as `dem run` gives it: Table I's E_M 72 GPa and nu_M 0.17 through
    /// the shipped calibration.
    #[staticmethod]
    fn silica() -> Material {
        Material {
            material: dem_scene::shipped::silica(),
        }
    }

    /// The bond parameters of Jebahi et al.'s Table I (129 GPa, 0.6, 0.3).
    #[staticmethod]
    fn table_i() -> Material {
        Material {
            material: dem_sim::Material::TABLE_I,
        }
    }

    #[getter]
    fn young(&self) -> f64 {
        self.material.young
    }
    #[getter]
    fn r_tilde(&self) -> f64 {
        self.material.r_tilde
    }
    #[getter]
    fn poisson(&self) -> f64 {
        self.material.poisson
    }
    #[getter]
    fn density(&self) -> f64 {
        self.material.density
    }
    #[getter]
    fn skin(&self) -> f64 {
        self.material.skin
    }

    fn __repr__(&self) -> String {
        let m = &self.material;
        format!(
            "Material(young={:e}, r_tilde={}, poisson={}, density={}, skin={})",
            m.young, m.r_tilde, m.poisson, m.density, m.skin
        )
    }
}

/// Elements and their bonds: packed, read from a domain file (`dem pack`), or
/// listed.
#[pyclass(module = "dem", frozen)]
struct Sample {
    sample: dem_sim::Sample,
}

#[pymethods]
impl Sample {
    /// A sphere of `n` elements and `diameter` (m), packed with the defaults of
    /// a scene's `[domain.packing]` and `seed`, bonded at the default
    /// coordination; the GIL released, Ctrl-C stops it.
    #[staticmethod]
    #[pyo3(signature = (n, diameter, seed = 1))]
    fn pack(py: Python<'_>, n: usize, diameter: f64, seed: u64) -> PyResult<Sample> {
        use dem_sim::geometry::{BondParams, Domain, PackingParams};
        let mut p = PackingParams::new(Domain::Sphere { diameter }, n);
        p.seed = seed;
        let stop = AtomicBool::new(false);
        let packed = watched(py, &stop, None, || {
            dem_sim::Sample::pack_until(&p, &BondParams::default(), || {
                !stop.load(Ordering::Relaxed)
            })
        })?;
        let sample = packed.map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Sample { sample })
    }

    /// The sample of a domain file (`dem pack`'s output).
    #[staticmethod]
    fn read(path: PathBuf) -> PyResult<Sample> {
        let d = dem_io::read_domain(&path).map_err(|e| SceneError::new_err(e.to_string()))?;
        let s = dem_sim::Sample::new(
            d.positions,
            d.radii,
            d.boundary,
            d.bonds.pairs,
            d.bonds.rest_length,
        )
        .map_err(|e| SceneError::new_err(format!("{}: {e}", path.display())))?;
        Ok(Sample {
            sample: match d.seed {
                Some(seed) => s.with_seed(seed),
                None => s,
            },
        })
    }

    /// Listed elements, `positions` (n, 3) and `radii` (n,) (m), and bonds
    /// `pairs` (m, 2) of element indices: rest lengths are the centres'
    /// distances.
    #[staticmethod]
    fn from_arrays(
        positions: PyReadonlyArray2<'_, f64>,
        radii: Vec<f64>,
        pairs: Vec<[u32; 2]>,
    ) -> PyResult<Sample> {
        let x = positions.as_array();
        if x.ncols() != 3 {
            return Err(PyValueError::new_err(format!(
                "positions: an array of shape {:?}, expected (n, 3)",
                x.dim()
            )));
        }
        let positions = x
            .rows()
            .into_iter()
            .map(|r| nalgebra::Vector3::new(r[0], r[1], r[2]))
            .collect();
        let sample = dem_sim::Sample::listed(positions, radii, pairs)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Sample { sample })
    }

    fn __len__(&self) -> usize {
        self.sample.len()
    }

    /// The number of bonds.
    #[getter]
    fn bonds(&self) -> usize {
        self.sample.bonds()
    }

    /// Centres (m), (n, 3), a copy.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: &[f64] = bytemuck::cast_slice(self.sample.positions());
        let view = ArrayView2::from_shape((self.sample.len(), 3), flat)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(PyArray2::from_array(py, &view))
    }

    /// Radii (m), (n,), a copy.
    #[getter]
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.sample.radii())
    }

    /// Bonds as element index pairs, (m, 2), a copy.
    #[getter]
    fn pairs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        let flat: Vec<u32> = self.sample.pairs().iter().flatten().copied().collect();
        let view = ArrayView2::from_shape((self.sample.pairs().len(), 2), &flat[..])
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(PyArray2::from_array(py, &view))
    }

    /// Whether each element is on the boundary, (n,), a copy.
    #[getter]
    fn boundary<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, self.sample.boundary())
    }

    fn __repr__(&self) -> String {
        format!(
            "<dem.Sample: {} elements, {} bonds>",
            self.sample.len(),
            self.sample.bonds()
        )
    }
}

/// Where a run ended.
#[pyclass(module = "dem", frozen, get_all)]
struct RunEnd {
    /// The step reached.
    step: u64,
    /// Stopped before the end (Ctrl-C, a callback's exception).
    interrupted: bool,
    /// Stopped at static equilibrium (solver.stop_unbalanced_force).
    equilibrium: bool,
    /// The last series row output, a dict (None when none was).
    last: Option<Py<PyDict>>,
}

impl RunEnd {
    fn new(py: Python<'_>, e: &dem_sim::RunEnd) -> PyResult<RunEnd> {
        Ok(RunEnd {
            step: e.step,
            interrupted: e.interrupted,
            equilibrium: e.equilibrium,
            last: e
                .last
                .as_ref()
                .map(|r| observation(py, r).map(Bound::unbind))
                .transpose()?,
        })
    }
}

#[pymethods]
impl RunEnd {
    fn __repr__(&self) -> String {
        format!(
            "RunEnd(step={}, interrupted={}, equilibrium={})",
            self.step,
            if self.interrupted { "True" } else { "False" },
            if self.equilibrium { "True" } else { "False" }
        )
    }
}

/// A pointer to the simulation a callback's frame reads, valid while the
/// callback runs (the run is stopped there and holds the simulation).
struct SimPtr(*const dem_sim::Simulation);
// SAFETY: the simulation is Sync, and a frame dereferences the pointer only while
// `valid` says the run is paused in the callback that got it.
unsafe impl Send for SimPtr {}
unsafe impl Sync for SimPtr {}

/// The state at a callback: step and time, and the state's copies while the
/// callback runs (reading it after raises RuntimeError: keep the copies).
#[pyclass(module = "dem", frozen)]
struct Frame {
    #[pyo3(get)]
    step: u64,
    #[pyo3(get)]
    time: f64,
    sim: SimPtr,
    valid: Arc<AtomicBool>,
}

impl Frame {
    fn sim(&self) -> PyResult<&dem_sim::Simulation> {
        if !self.valid.load(Ordering::Acquire) {
            return Err(PyRuntimeError::new_err(
                "a Frame is read during its callback only: keep copies of what you need",
            ));
        }
        // SAFETY: see SimPtr.
        Ok(unsafe { &*self.sim.0 })
    }

    fn copy<'py>(&self, py: Python<'py>, part: StatePart) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let data = self.sim()?.state(part);
        let rows = data.len() / part.width();
        let view = ArrayView2::from_shape((rows, part.width()), data)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(PyArray2::from_array(py, &view))
    }
}

#[pymethods]
impl Frame {
    /// Centres (m), (n, 3), a copy.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.copy(py, StatePart::Position)
    }
    /// Velocities (m/s), (n, 3), a copy.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.copy(py, StatePart::Velocity)
    }
    /// Orientations x, y, z, w, (n, 4), a copy.
    #[getter]
    fn orientations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.copy(py, StatePart::Orientation)
    }
    /// Angular velocities (rad/s), (n, 3), a copy.
    #[getter]
    fn angular_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.copy(py, StatePart::AngularVelocity)
    }
    /// Net forces (N), (n, 3), a copy.
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.copy(py, StatePart::Force)
    }
    /// Net torques (N m), (n, 3), a copy.
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.copy(py, StatePart::Torque)
    }
    /// The permanent volumetric strain per element, or None.
    #[getter]
    fn permanent_strain<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        Ok(permanent_strain(py, self.sim()?))
    }
    /// The energies of the state, as a dict.
    fn energies<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.sim()?.energies().map_err(sim_error)?;
        let d = PyDict::new(py);
        d.set_item("kinetic_energy", e.kinetic)?;
        d.set_item("elastic_energy", e.elastic)?;
        d.set_item("work", e.work())?;
        d.set_item("dissipated_energy", e.dissipated + e.friction)?;
        d.set_item("energy_imbalance", e.relative_imbalance())?;
        Ok(d)
    }
    fn __repr__(&self) -> String {
        format!("<dem.Frame: step {}, time {:e} s>", self.step, self.time)
    }
}

/// `Simulation.frames(every)`: each `next` runs `every` steps on and yields the
/// simulation.
#[pyclass(module = "dem")]
struct Frames {
    sim: Py<Simulation>,
    every: u64,
    end: u64,
}

#[pymethods]
impl Frames {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self, py: Python<'_>) -> PyResult<Option<Py<Simulation>>> {
        let sim = self.sim.bind(py);
        let step = sim.try_borrow()?.sim.step();
        if step >= self.end {
            return Ok(None);
        }
        let target = ((step / self.every + 1).saturating_mul(self.every)).min(self.end);
        sim.try_borrow_mut()?
            .run_inner(py, Some(target), None, 0, None)?;
        Ok(Some(self.sim.clone_ref(py)))
    }
}

/// Bonded discrete elements for brittle continua: scenes and simulations from
/// Python, the state as numpy views.
#[pymodule]
fn dem(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scene>()?;
    m.add_class::<Sample>()?;
    m.add_class::<Material>()?;
    m.add_class::<Simulation>()?;
    m.add_class::<RunEnd>()?;
    m.add_class::<Frame>()?;
    m.add_class::<Frames>()?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("InstabilityError", m.py().get_type::<InstabilityError>())?;
    m.add("OutputError", m.py().get_type::<OutputError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
