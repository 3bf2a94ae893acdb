//! The run loop: steps between outputs inside the thread pool, and at each output
//! step checks the energy balance, then hands the state to an [`Observer`] (a run
//! file, a plot, a test).

use crate::SimError;
use crate::material::ParameterError;
use crate::simulation::{Observation, Simulation};

/// The most steps a run may take: 1e12, a year at 30 000 steps/s. A count beyond
/// it comes from a time step far below what anything needs (`dt = 1e-300`), and
/// would overflow the step counter's arithmetic downstream.
pub const MAX_STEPS: u64 = 1_000_000_000_000;

/// The step count that covers `duration` (s) at `dt` (s): `ceil(duration / dt)`
/// (a ratio within 1e-9 of an integer is that integer), at least 1, refused
/// beyond [`MAX_STEPS`].
pub fn steps_for(duration: f64, dt: f64) -> Result<u64, ParameterError> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(ParameterError::new(
            "duration",
            duration,
            "a simulated time > 0 (s)",
        ));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(ParameterError::new("dt", dt, "a time step > 0 (s)"));
    }
    // 1e-5 / 1e-7 is 100.00000000000001 in floating point: a ratio within
    // round-off of an integer is that integer, not one step more.
    let q = duration / dt;
    let steps = if (q - q.round()).abs() <= 1e-9 * q {
        q.round()
    } else {
        q.ceil()
    }
    .max(1.0);
    if steps > MAX_STEPS as f64 {
        return Err(ParameterError::new(
            "duration",
            format!("{duration:e} s at dt = {dt:e} s ({steps:.3e} steps)"),
            format!("at most {MAX_STEPS:e} steps: a shorter duration or a larger time step"),
        ));
    }
    Ok(steps as u64)
}

/// Every how many steps each output comes (each at least 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cadences {
    /// Steps between frames.
    pub frame: u64,
    /// Steps between series rows.
    pub series: u64,
    /// Steps between checkpoints.
    pub checkpoint: u64,
}

impl Cadences {
    /// What is due at `step` of a run to `end`: `[series, frame, checkpoint]`
    /// (everything at the end).
    pub fn due(&self, step: u64, end: u64) -> [bool; 3] {
        let due = |c: u64| step.is_multiple_of(c.max(1)) || step == end;
        [due(self.series), due(self.frame), due(self.checkpoint)]
    }

    /// The first step after `step` at which something is output.
    pub fn next_output(&self, step: u64) -> u64 {
        [self.frame, self.series, self.checkpoint]
            .iter()
            .map(|&c| (step / c.max(1) + 1) * c.max(1))
            .min()
            .expect("three cadences")
    }
}

/// What a run's outputs go to. Each method sees the simulation at an output step;
/// [`commit`](Self::commit) ends the outputs of that step.
pub trait Observer {
    /// What an output can fail with.
    type Error;
    /// A series row.
    fn series(&mut self, sim: &mut Simulation, row: &Observation) -> Result<(), Self::Error>;
    /// A frame of per-element fields.
    fn frame(&mut self, sim: &mut Simulation) -> Result<(), Self::Error>;
    /// A restart state ([`Simulation::checkpoint`]).
    fn checkpoint(&mut self, sim: &mut Simulation) -> Result<(), Self::Error>;
    /// The end of a step's outputs; `durable` when a frame or checkpoint was
    /// among them (the observer should then make everything so far durable).
    fn commit(&mut self, _step: u64, _durable: bool) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// An observer that keeps nothing: for runs read through [`RunEnd::last`] and the
/// simulation itself (a static answer reached by an explicit run, a benchmark).
#[derive(Clone, Copy, Debug, Default)]
pub struct Discard;

impl Observer for Discard {
    type Error = std::convert::Infallible;
    fn series(&mut self, _: &mut Simulation, _: &Observation) -> Result<(), Self::Error> {
        Ok(())
    }
    fn frame(&mut self, _: &mut Simulation) -> Result<(), Self::Error> {
        Ok(())
    }
    fn checkpoint(&mut self, _: &mut Simulation) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// Why a run loop returned early.
#[derive(Debug, thiserror::Error)]
pub enum RunError<E> {
    #[error(transparent)]
    /// The simulation refused or went unstable.
    Simulation(#[from] SimError),
    #[error("output: {0}")]
    /// The observer failed to output.
    Observer(E),
}

/// Where a run loop ended.
#[derive(Clone, Debug, PartialEq)]
pub struct RunEnd {
    /// The step reached.
    pub step: u64,
    /// Stopped by `go_on` before `end`: a checkpoint of this step was output.
    pub interrupted: bool,
    /// The last series row output (of `step` when `step` was an output step).
    pub last: Option<Observation>,
    /// Stopped at static equilibrium ([`Setup::stop`](crate::Setup::stop)) before
    /// `end`: a frame and a checkpoint of this step were output.
    pub equilibrium: bool,
}

/// Runs `sim` to step `end`, outputting at `cadences` and at `end`. A new run at
/// step 0 first outputs its initial state (a restored one has it already). `go_on(step)` is asked before each step
/// (from a worker thread): when it says no, the run outputs a checkpoint of where
/// it stopped and returns as interrupted. Before any output, an energy imbalance
/// beyond the setup's tolerance stops the run with
/// [`SimError::EnergyBalance`] (or [`SimError::EnergyCreated`]): nothing of that state is output. With an
/// equilibrium stop, a series row whose unbalanced force is below its tolerance
/// ends the run there, with a frame and a checkpoint.
pub fn run<O: Observer>(
    sim: &mut Simulation,
    end: u64,
    cadences: Cadences,
    observer: &mut O,
    go_on: impl Fn(u64) -> bool + Sync,
) -> Result<RunEnd, RunError<O::Error>> {
    let (start, fresh) = (sim.step(), sim.step() == 0 && sim.restored_at().is_none());
    let mut state = (sim, observer);
    run_loop(
        &mut state,
        start,
        fresh,
        end,
        cadences,
        |(sim, _), target| Ok((sim.advance(target, &go_on)?, sim.step())),
        |(sim, observer), what| {
            output(sim, *observer, what).map(|(row, at_rest)| (Some(row), at_rest))
        },
    )
}

/// [`run`], which also stops at every multiple of `every` steps (output steps or
/// not) to hand the state to `pause`, on the calling thread: a script's callback.
/// The steps and outputs are [`run`]'s, bit for bit; at an output step the pause
/// comes before the outputs. When `pause` says no, the run stops there as
/// [`run`] does when `go_on` says no (a checkpoint, then interrupted).
pub fn run_pausing<O: Observer>(
    sim: &mut Simulation,
    end: u64,
    cadences: Cadences,
    observer: &mut O,
    go_on: impl Fn(u64) -> bool + Sync,
    every: u64,
    mut pause: impl FnMut(&Simulation) -> bool,
) -> Result<RunEnd, RunError<O::Error>> {
    let every = every.max(1);
    let (start, fresh) = (sim.step(), sim.step() == 0 && sim.restored_at().is_none());
    let mut state = (sim, observer);
    run_loop(
        &mut state,
        start,
        fresh,
        end,
        cadences,
        |(sim, _), target| loop {
            let at = ((sim.step() / every + 1).saturating_mul(every)).min(target);
            if !sim.advance(at, &go_on)? {
                return Ok((false, sim.step()));
            }
            if at.is_multiple_of(every) && !pause(sim) {
                return Ok((false, at));
            }
            if at == target {
                return Ok((true, at));
            }
        },
        |(sim, observer), what| {
            output(sim, *observer, what).map(|(row, at_rest)| (Some(row), at_rest))
        },
    )
}

/// The loop of [`run`] and of [`run_over`](crate::run_over), from step `start`:
/// outputs the initial state when `fresh`, then advances to each output step (`advance`:
/// whether it got there, and the step reached) and outputs there (`output`: the
/// row when this process outputs one, and whether the state is at rest), until
/// `end`, an interruption or the equilibrium stop.
#[allow(clippy::type_complexity)]
pub(crate) fn run_loop<S, E>(
    state: &mut S,
    start: u64,
    fresh: bool,
    end: u64,
    cadences: Cadences,
    mut advance: impl FnMut(&mut S, u64) -> Result<(bool, u64), RunError<E>>,
    mut output: impl FnMut(&mut S, [bool; 3]) -> Result<(Option<Observation>, bool), RunError<E>>,
) -> Result<RunEnd, RunError<E>> {
    if end > MAX_STEPS {
        return Err(SimError::Parameter(ParameterError::new(
            "end",
            end,
            format!("at most {MAX_STEPS} steps"),
        ))
        .into());
    }
    let mut last = None;
    let mut step = start;
    if fresh {
        last = output(state, [true; 3])?.0;
    }
    let ended = |step, last, interrupted, equilibrium| RunEnd {
        step,
        interrupted,
        last,
        equilibrium,
    };
    while step < end {
        let target = cadences.next_output(step).min(end);
        let reached;
        (reached, step) = advance(state, target)?;
        if !reached {
            output(state, [false, false, true])?;
            return Ok(ended(step, last, true, false));
        }
        let what = cadences.due(step, end);
        let (row, at_rest) = output(state, what)?;
        if what[0] && row.is_some() {
            last = row;
        }
        if at_rest && step < end {
            return Ok(ended(step, last, false, true));
        }
    }
    Ok(ended(step, last, false, false))
}

/// The outputs `[series, frame, checkpoint]` of the current step, after the
/// energy balance check; and whether a series row found the state at rest (then
/// a frame and a checkpoint are output too).
pub(crate) fn output<O: Observer>(
    sim: &mut Simulation,
    observer: &mut O,
    [series, mut frame, mut checkpoint]: [bool; 3],
) -> Result<(Observation, bool), RunError<O::Error>> {
    let row = sim.observe()?;
    let at_rest = series
        && sim.step() > 0
        && matches!(
            (sim.setup().stop, row.unbalanced_force),
            (Some(e), Some(u)) if u <= e.unbalanced_force
        );
    frame |= at_rest;
    checkpoint |= at_rest;
    if let Some(quantity) = row.non_finite() {
        return Err(SimError::NonFinite {
            step: row.step,
            quantity,
        }
        .into());
    }
    sim.check_balance(&row.energies)?;
    if series {
        observer.series(sim, &row).map_err(RunError::Observer)?;
    }
    if frame {
        observer.frame(sim).map_err(RunError::Observer)?;
    }
    if checkpoint {
        observer.checkpoint(sim).map_err(RunError::Observer)?;
    }
    observer
        .commit(sim.step(), frame || checkpoint)
        .map_err(RunError::Observer)?;
    Ok((row, at_rest))
}
