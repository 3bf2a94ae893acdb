//! A run over emulated ranks (`run_over`, each rank a thread) outputs what the
//! serial run outputs, bit for bit: every series row, frame and checkpoint of a
//! damped sphere under a ramped pressure, on 2, 3 and 4 ranks; stopped on some
//! ranks and resumed on others; and what does not run over ranks yet is refused.

use dem_decomp::Emulated;
use dem_sim::densify::{LocalState, PressureRatio, PropertyTable, Reading};
use dem_sim::{
    Cadences, Damping, Densification, DensificationSettings, EffectiveVolume, Material,
    Observation, Observer, PressureSchedule, Sample, Setup, Simulation, VirialSettings, run,
    run_over,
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
        let permanent = sim.stage::<Densification>().map(|d| d.permanent_strain());
        let virial = sim.virial().unwrap().map(|v| format!("{v:?}"));
        let el = sim.elements();
        self.frames.push(format!(
            "{} {:?} {:?} {:?} {:?} {permanent:?} {virial:?}",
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
    let build = || Simulation::new(sample.clone(), setup()).unwrap();
    run_on_ranks(&build, ranks, resume, stop, END, EVERY)
}

/// The run `build` makes on `ranks` emulated ranks, to `end` with outputs at
/// `every`, from `resume` (or the start), stopped before step `stop`: rank 0's
/// outputs.
fn run_on_ranks(
    build: &(dyn Fn() -> Simulation + Sync),
    ranks: usize,
    resume: Option<&dem_sim::Checkpoint>,
    stop: u64,
    end: u64,
    every: Cadences,
) -> (Capture, dem_sim::RunEnd) {
    let mut ends: Vec<(Capture, dem_sim::RunEnd)> = std::thread::scope(|s| {
        let handles: Vec<_> = Emulated::world(ranks)
            .into_iter()
            .map(|transport| {
                s.spawn(move || {
                    let mut sim = build();
                    if let Some(ck) = resume {
                        sim.restore(ck.clone()).unwrap();
                    }
                    let mut cap = Capture::default();
                    let end =
                        run_over(&mut sim, transport, end, every, &mut cap, |s| s < stop).unwrap();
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
        cap.assert_same(&serial, &format!("{ranks} ranks"));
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

impl Capture {
    /// Asserts that these outputs are `serial`'s: every row, frame and checkpoint.
    fn assert_same(&self, serial: &Capture, what: &str) {
        same(&self.rows, &serial.rows, &format!("{what}: series"));
        same(&self.frames, &serial.frames, &format!("{what}: frames"));
        same(
            &self.checkpoints,
            &serial.checkpoints,
            &format!("{what}: checkpoints"),
        );
    }

    /// Asserts that these outputs of a resumed run end as `serial`'s: its rows
    /// are the serial run's last, its last checkpoint the serial run's.
    fn assert_resumed(&self, serial: &Capture, what: &str) {
        let tail = |v: &[String], k: usize| v[v.len() - k.min(v.len())..].to_vec();
        same(
            &self.rows,
            &tail(&serial.rows, self.rows.len()),
            &format!("{what}: series"),
        );
        same(
            &tail(&self.checkpoints, 1),
            &tail(&serial.checkpoints, 1),
            &format!("{what}: last checkpoint"),
        );
    }
}

/// Asserts `a == b`, naming the first entry that differs (the entries are long).
fn same(a: &[String], b: &[String], what: &str) {
    if let Some(k) = (0..a.len().max(b.len())).find(|&k| a.get(k) != b.get(k)) {
        let cut = |s: Option<&String>| s.map(|s| s.chars().take(1500).collect::<String>());
        panic!(
            "{what}: entry {k} of {} and {} differs:\n{:?}\n{:?}",
            a.len(),
            b.len(),
            cut(a.get(k)),
            cut(b.get(k))
        );
    }
}

/// A densifying run of `sample` in the main job's reading (rest lengths every
/// 4 steps, neighbourhood pressures, evolving bond parameters through a table
/// of its own) or in `local`'s, under a pressure that passes the onset within
/// the run, with the virial stress in every frame.
fn densifying(sample: &Sample, reading: Reading, local: LocalState, every: u64) -> Simulation {
    let mut setup = setup();
    setup.loading.pressure =
        Some(PressureSchedule::new(vec![[0.0, 0.0], [2e-6, 18e9], [6e-6, 18e9]]).unwrap());
    setup.virial = Some(VirialSettings {
        volume: EffectiveVolume::ShapeCorrected,
        shape_correction: 1.16,
    });
    setup.energy_tolerance = 0.1;
    let law = dem_fixtures::silica_law();
    // Stiffer and thinner beams as the glass densifies: both parameters move.
    let table = PropertyTable::new(&law, 17, |e, nu| {
        Ok((0.6 - 0.5 * (nu - 0.17), Material::TABLE_I.young * e / 72e9))
    })
    .unwrap();
    let stage = Densification::new(
        sample,
        DensificationSettings {
            law,
            reading,
            local,
            pressure_ratio: PressureRatio::none(),
            properties: Some(table),
            every,
            skin: Material::TABLE_I.skin,
        },
    );
    Simulation::with_stages(sample.clone(), setup, vec![Box::new(stage)]).unwrap()
}

/// The densification over ranks densifies each element and changes each bond
/// as the serial run does: every row (the stage's work in the energy balance),
/// frame (permanent strains, virial stress) and checkpoint (sections, strains)
/// bitwise on 2-4 ranks, in the main job's reading and in the element's own; and
/// a run stopped on 2 ranks resumes on 3 as the serial run went on.
#[test]
fn a_densifying_run_over_ranks_outputs_the_serial_runs_bits() {
    let sample = sample();
    let every = Cadences {
        frame: 50,
        series: 10,
        checkpoint: 100,
    };
    let end = 300;
    for (reading, local, cadence) in [
        (Reading::RestLength, LocalState::Neighbourhood, 4),
        (Reading::RestLength, LocalState::Element, 1),
        (Reading::ForceCorrection, LocalState::Neighbourhood, 1),
    ] {
        let build = || densifying(&sample, reading, local, cadence);
        let mut sim = build();
        let mut serial = Capture::default();
        let last = run(&mut sim, end, every, &mut serial, |_| true).unwrap();
        // It densified, and the sections changed: the stage did work.
        let densified = sim
            .stage::<Densification>()
            .unwrap()
            .permanent_strain()
            .iter()
            .filter(|&&e| e > 0.0)
            .count();
        let e = last.last.as_ref().unwrap().energies;
        assert!(
            densified > 100 && e.stage_work != 0.0,
            "{reading:?}, {local:?}: {densified} elements densified, stage work {}",
            e.stage_work
        );
        for ranks in [2, 3, 4] {
            let (cap, end_r) = run_on_ranks(&build, ranks, None, u64::MAX, end, every);
            assert_eq!(end_r.step, end);
            cap.assert_same(&serial, &format!("{reading:?}, {local:?}, {ranks} ranks"));
        }
        let (first, stopped) = run_on_ranks(&build, 2, None, 173, end, every);
        assert_eq!(stopped.step, 173);
        let ck = first.last.expect("a checkpoint where it stopped");
        let (rest, _) = run_on_ranks(&build, 3, Some(&ck), u64::MAX, end, every);
        // The rows from step 180 on.
        assert_eq!(rest.rows.len(), serial.rows.len() - 18, "rows after 173");
        rest.assert_resumed(&serial, &format!("{reading:?}, {local:?}, resumed"));
    }
}

/// The equilibrium stop over ranks stops every rank at the series row where the
/// serial run stops (step 170 of 3 000, 60 steps into the hold), with the same
/// outputs.
#[test]
fn a_run_over_ranks_stops_at_rest_where_the_serial_run_does() {
    let sample = sample();
    let build = || {
        let mut s = setup();
        s.stop = Some(dem_sim::Equilibrium {
            unbalanced_force: 2e-3,
        });
        Simulation::new(sample.clone(), s).unwrap()
    };
    let (every, end) = (EVERY, 3000);
    let mut sim = build();
    let mut serial = Capture::default();
    let stopped = run(&mut sim, end, every, &mut serial, |_| true).unwrap();
    assert!(stopped.equilibrium && stopped.step < end, "{stopped:?}");
    for ranks in [2, 3] {
        let (cap, at) = run_on_ranks(&build, ranks, None, u64::MAX, end, every);
        assert_eq!(
            (at.step, at.equilibrium),
            (stopped.step, true),
            "{ranks} ranks"
        );
        cap.assert_same(&serial, &format!("{ranks} ranks"));
    }
}

/// Force, torque and kinematic conditions over ranks: a held base, a top pushed
/// down at a ramped velocity, a total force and a torque on two flanks, with a
/// reaction and a strain probe, under the pressure. Each condition's work is a sum
/// over its set in the set's order, gathered from the ranks that own its elements:
/// every row (the load work, the probes), frame and checkpoint bitwise on 2-4
/// ranks, and stopped on 2 ranks, resumed on 3.
#[test]
fn conditions_over_ranks_do_the_serial_runs_work() {
    use dem_sim::{Condition, ConditionKind, Probe, ProbeKind, Ramp, Selector, Share};
    use nalgebra::Vector3;
    let sample = sample();
    let boxed = |min: [f64; 3], max: [f64; 3]| Selector::Box {
        min: Vector3::from(min),
        max: Vector3::from(max),
    };
    let build = || {
        let mut s = setup();
        let mut push = Condition::new(
            boxed([-0.01, -0.01, 0.0042], [0.01, 0.01, 0.01]),
            ConditionKind::Velocity(Vector3::new(0.0, 0.0, -2.0)),
        );
        push.ramp = Some(Ramp::new(vec![[0.0, 0.0], [2e-6, 1.0]]).unwrap());
        let mut pull = Condition::new(
            boxed([0.0042, -0.01, -0.004], [0.01, 0.01, 0.004]),
            ConditionKind::Force(Vector3::new(50.0, 0.0, 20.0)),
        );
        pull.share = Share::Total {
            about: Some(Vector3::new(0.0045, 0.0, 0.0)),
        };
        let mut twist = Condition::new(
            boxed([-0.01, -0.01, -0.004], [-0.0042, 0.01, 0.004]),
            ConditionKind::Torque(Vector3::new(0.0, 0.0, 1e-3)),
        );
        twist.ramp = Some(Ramp::new(vec![[0.0, 0.0], [3e-6, 1.0]]).unwrap());
        s.loading.conditions = vec![
            Condition::new(
                boxed([-0.01, -0.01, -0.01], [0.01, 0.01, -0.0042]),
                ConditionKind::Fixed,
            ),
            push,
            pull,
            twist,
        ];
        s.loading.probes = vec![
            Probe {
                name: "base".into(),
                elements: boxed([-0.01, -0.01, -0.01], [0.01, 0.01, -0.0042]),
                kind: ProbeKind::Reaction,
            },
            Probe {
                name: "core".into(),
                elements: boxed([-0.002; 3], [0.002; 3]),
                kind: ProbeKind::Strain,
            },
        ];
        Simulation::new(sample.clone(), s).unwrap()
    };
    let mut sim = build();
    let sizes = sim.condition_sizes().to_vec();
    assert!(sizes.iter().all(|&n| n > 20), "condition sizes {sizes:?}");
    let mut serial = Capture::default();
    let end = run(&mut sim, END, EVERY, &mut serial, |_| true).unwrap();
    let e = end.last.as_ref().unwrap().energies;
    assert!(e.load_work != 0.0, "the conditions did work: {e:?}");
    for ranks in [2, 3, 4] {
        let (cap, _) = run_on_ranks(&build, ranks, None, u64::MAX, END, EVERY);
        cap.assert_same(&serial, &format!("{ranks} ranks"));
    }
    // Stopped on 2 ranks, resumed on 3: the conditions' state (ramps, the
    // reactions' last loads, the work) comes back from the checkpoint.
    let (first, _) = run_on_ranks(&build, 2, None, 137, END, EVERY);
    let ck = first.last.expect("a checkpoint where it stopped");
    let (rest, _) = run_on_ranks(&build, 3, Some(&ck), u64::MAX, END, EVERY);
    assert_eq!(
        rest.rows.len(),
        serial.rows.len() - 14,
        "rows after step 137"
    );
    rest.assert_resumed(&serial, "resumed");
}

/// What does not run over ranks yet is refused, naming it; one rank is the
/// serial run itself.
#[test]
fn what_does_not_run_over_ranks_is_refused() {
    /// A user's stage, which the ranks cannot split.
    struct Own;
    impl dem_sim::Stage for Own {
        fn name(&self) -> &str {
            "own"
        }
        fn apply(&mut self, _: dem_sim::StageContext<'_>) -> Result<(), dem_sim::StageError> {
            Ok(())
        }
    }
    // Rank 0 of a world of `ranks`, alone: each refusal comes before any message.
    let refusal = |sim: &mut Simulation, ranks: usize, end: u64| {
        let rank_0 = Emulated::world(ranks).remove(0);
        run_over(sim, rank_0, end, EVERY, &mut Capture::default(), |_| true)
            .unwrap_err()
            .to_string()
    };
    let sample = dem_fixtures::sphere(3000, 0.01, 5);
    let mut sim = Simulation::with_stages(sample.clone(), setup(), vec![Box::new(Own)]).unwrap();
    let e = refusal(&mut sim, 2, 10);
    assert!(
        e.contains("a stage other than the densification does not run over ranks yet"),
        "{e}"
    );
    // More ranks than the load pass has segments.
    let mut sim = Simulation::new(sample, setup()).unwrap();
    let e = refusal(&mut sim, 64, 10);
    assert!(e.contains("64 ranks asked for"), "{e}");
    // An end beyond what a run takes, as `run` refuses it.
    let e = refusal(&mut sim, 2, dem_sim::MAX_STEPS + 1);
    assert!(e.contains("at most 1000000000000 steps"), "{e}");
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
