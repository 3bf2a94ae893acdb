//! A run over emulated ranks (`run_over`, each rank a thread) outputs what the
//! serial run outputs, bit for bit: every series row, frame and checkpoint of a
//! damped sphere under a ramped pressure, on 2, 3 and 4 ranks; stopped on some
//! ranks and resumed on others; and what does not run over ranks yet is refused.

use dem_decomp::Emulated;
use dem_sim::{
    Cadences, Damping, Material, Observation, Observer, PressureSchedule, Sample, Setup,
    Simulation, VirialSettings, run, run_over,
};

/// Everything a run outputs, as text that keeps every bit (`{:?}` of an `f64`
/// is the shortest text that reads back as the same bits).
#[derive(Default, Debug, PartialEq)]
struct Capture {
    rows: Vec<String>,
    frames: Vec<String>,
    checkpoints: Vec<String>,
    last: Option<dem_sim::Checkpoint>,
}

impl Observer for Capture {
    type Error = std::convert::Infallible;
    fn series(&mut self, _: &mut Simulation, row: &Observation) -> Result<(), Self::Error> {
        self.rows.push(format!("{row:?}"));
        Ok(())
    }
    fn frame(&mut self, sim: &mut Simulation) -> Result<(), Self::Error> {
        let el = sim.elements();
        self.frames.push(format!(
            "{} {:?} {:?} {:?} {:?}",
            sim.step(),
            el.position,
            el.velocity,
            el.force,
            el.orientation
        ));
        Ok(())
    }
    fn checkpoint(&mut self, sim: &mut Simulation) -> Result<(), Self::Error> {
        let ck = sim.checkpoint();
        self.checkpoints.push(format!("{ck:?}"));
        self.last = Some(ck);
        Ok(())
    }
}

fn sample() -> Sample {
    dem_fixtures::sphere(8000, 0.01, 5)
}

fn setup() -> Setup {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.pressure =
        Some(PressureSchedule::new(vec![[0.0, 0.0], [3e-6, 1e9], [5e-6, 1e9]]).unwrap());
    setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    setup
}

const EVERY: Cadences = Cadences {
    frame: 60,
    series: 10,
    checkpoint: 90,
};
const END: u64 = 240;

/// The run on `ranks` emulated ranks from `resume` (or the start), stopped
/// before step `stop`: rank 0's outputs.
fn over_ranks(
    sample: &Sample,
    ranks: usize,
    resume: Option<&dem_sim::Checkpoint>,
    stop: u64,
) -> (Capture, dem_sim::RunEnd) {
    let mut ends: Vec<(Capture, dem_sim::RunEnd)> = std::thread::scope(|s| {
        let handles: Vec<_> = Emulated::world(ranks)
            .into_iter()
            .map(|transport| {
                s.spawn(move || {
                    let mut sim = Simulation::new(sample.clone(), setup()).unwrap();
                    if let Some(ck) = resume {
                        sim.restore(ck.clone()).unwrap();
                    }
                    let mut cap = Capture::default();
                    let end =
                        run_over(&mut sim, transport, END, EVERY, &mut cap, |s| s < stop).unwrap();
                    (cap, end)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    // Only rank 0 outputs; every rank ends at the same step.
    assert!(ends[1..].iter().all(|(c, e)| {
        *c == Capture::default()
            && e.step == ends[0].1.step
            && e.interrupted == ends[0].1.interrupted
    }));
    ends.swap_remove(0)
}

#[test]
fn a_run_over_ranks_outputs_the_serial_runs_bits() {
    let sample = sample();
    let mut sim = Simulation::new(sample.clone(), setup()).unwrap();
    let mut serial = Capture::default();
    let end = run(&mut sim, END, EVERY, &mut serial, |_| true).unwrap();
    assert_eq!(end.step, END);
    // 25 rows, 5 frames (0, 60, .., 240), checkpoints at 0, 90, 180, 240.
    assert_eq!(
        (
            serial.rows.len(),
            serial.frames.len(),
            serial.checkpoints.len()
        ),
        (25, 5, 4)
    );
    // The pressure did work and the damping took some out: every column moves.
    let e = end.last.as_ref().unwrap().energies;
    assert!(e.pressure_work > 0.0 && e.dissipated > 0.0 && e.elastic > 0.0);
    for ranks in [2, 3, 4] {
        let (cap, end) = over_ranks(&sample, ranks, None, u64::MAX);
        assert_eq!(end.step, END);
        assert_eq!(cap.rows, serial.rows, "{ranks} ranks: series");
        assert_eq!(cap.frames, serial.frames, "{ranks} ranks: frames");
        assert_eq!(
            cap.checkpoints, serial.checkpoints,
            "{ranks} ranks: checkpoints"
        );
    }
}

/// Stopped on 2 ranks, the run checkpoints where it stopped; resumed from that
/// checkpoint on 3 ranks it ends as the serial run that went on.
#[test]
fn a_run_stopped_over_ranks_resumes_on_another_rank_count() {
    let sample = sample();
    let mut sim = Simulation::new(sample.clone(), setup()).unwrap();
    let mut serial = Capture::default();
    run(&mut sim, END, EVERY, &mut serial, |_| true).unwrap();

    let (first, end) = over_ranks(&sample, 2, None, 137);
    assert!(end.interrupted);
    assert_eq!(end.step, 137);
    let ck = first.last.expect("a checkpoint where it stopped");
    assert_eq!(ck.step, 137);
    let (rest, end) = over_ranks(&sample, 3, Some(&ck), u64::MAX);
    assert_eq!(end.step, END);
    // The rows and frames after the stop are the serial run's.
    let after = |rows: &[String], from: usize| rows[from..].to_vec();
    assert_eq!(rest.rows, after(&serial.rows, 14), "rows after step 137");
    assert_eq!(
        rest.frames,
        after(&serial.frames, 3),
        "frames after step 137"
    );
    assert_eq!(rest.checkpoints.last(), serial.checkpoints.last());
}

/// What does not run over ranks yet is refused, naming it; one rank is the
/// serial run itself.
#[test]
fn what_does_not_run_over_ranks_is_refused() {
    let sample = dem_fixtures::sphere(3000, 0.01, 5);
    let mut s = setup();
    s.virial = Some(VirialSettings {
        volume: dem_sim::EffectiveVolume::ShapeCorrected,
        shape_correction: 1.0,
    });
    let mut sim = Simulation::new(sample.clone(), s).unwrap();
    let mut transport = Emulated::world(2);
    let e = run_over(
        &mut sim,
        transport.remove(0),
        10,
        EVERY,
        &mut Capture::default(),
        |_| true,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("the virial stage (`[virial]`) does not run over ranks yet"),
        "{e}"
    );
    // More ranks than the load pass has segments.
    let mut sim = Simulation::new(sample, setup()).unwrap();
    let mut world = Emulated::world(64);
    let e = run_over(
        &mut sim,
        world.remove(0),
        10,
        EVERY,
        &mut Capture::default(),
        |_| true,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("64 ranks asked for"), "{e}");
}

/// An output that fails on rank 0 stops every rank at that output: rank 0 with
/// its observer's error, the others told that rank 0 stopped the run.
#[test]
fn an_output_that_fails_on_rank_0_stops_every_rank() {
    struct FailsAt(u64);
    impl Observer for FailsAt {
        type Error = String;
        fn series(&mut self, sim: &mut Simulation, _: &Observation) -> Result<(), String> {
            match sim.step() >= self.0 {
                true => Err(format!("disk full at step {}", sim.step())),
                false => Ok(()),
            }
        }
        fn frame(&mut self, _: &mut Simulation) -> Result<(), String> {
            Ok(())
        }
        fn checkpoint(&mut self, _: &mut Simulation) -> Result<(), String> {
            Ok(())
        }
    }
    let sample = dem_fixtures::sphere(3000, 0.01, 5);
    let errors: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = Emulated::world(2)
            .into_iter()
            .map(|transport| {
                let sample = &sample;
                s.spawn(move || {
                    let mut sim = Simulation::new(sample.clone(), setup()).unwrap();
                    run_over(&mut sim, transport, END, EVERY, &mut FailsAt(30), |_| true)
                        .unwrap_err()
                        .to_string()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(errors[0], "output: disk full at step 30");
    assert_eq!(
        errors[1],
        "over ranks: rank 0 stopped the run at step 30 (its error says why)"
    );
}
