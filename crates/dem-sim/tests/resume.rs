//! A run stopped and resumed from its run file is bitwise the run that went on,
//! also when a stage changes the bonds every step (the stage seam: sections and
//! the stage's own state are in the checkpoint, and no step is applied twice).

use dem_io::{FrameField, RunFile, RunHeader};
use dem_sim::geometry::{BondParams, Domain, PackingParams};
use dem_sim::{
    Cadences, Damping, Material, Needs, PressureSchedule, Sample, Setup, Simulation, Stage,
    StageContext, StageState, run,
};

/// Softens a third of the bonds by 1e-3 of their modulus each step, adds a
/// correction of 1 % of the bond force on both ends of every tenth bond (Newton's
/// third law kept), and counts its steps.
struct Soften {
    steps: f64,
}

impl Stage for Soften {
    fn name(&self) -> &str {
        "soften"
    }
    fn needs(&self) -> Needs {
        Needs {
            bond_forces: true,
            adds_loads: true,
            ..Needs::default()
        }
    }
    fn apply(&mut self, mut cx: StageContext<'_>) -> Result<(), dem_sim::StageError> {
        let forces = cx.bond_forces.ok_or("no bond forces")?;
        let k = cx.step as usize % 3;
        let changed = cx.bonds.update_sections(|b, s| {
            (b % 3 == k && forces[b].norm() > 0.0).then(|| {
                let mut s = *s;
                s.young *= 1.0 - 1e-3;
                s
            })
        });
        if changed == 0 {
            return Err("nothing to soften".into());
        }
        for b in (0..forces.len()).step_by(10) {
            let [i, j] = cx.bonds.pairs()[b];
            cx.force[i as usize] += forces[b] * 0.01;
            cx.force[j as usize] -= forces[b] * 0.01;
        }
        self.steps += 1.0;
        Ok(())
    }
    fn save(&self) -> StageState {
        StageState {
            arrays: vec![("steps".into(), vec![self.steps])],
        }
    }
    fn restore(&mut self, s: &StageState) -> Result<(), dem_sim::StageError> {
        self.steps = s.get("steps").ok_or("no `steps`")?[0];
        Ok(())
    }
}

fn build(sample: &Sample) -> Simulation {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.pressure = Some(PressureSchedule::new(vec![[0.0, 0.0], [2e-6, 5e8]]).unwrap());
    setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    Simulation::with_stages(sample.clone(), setup, vec![Box::new(Soften { steps: 0.0 })]).unwrap()
}

#[test]
fn a_resumed_run_with_a_bond_changing_stage_is_bitwise_the_uninterrupted_one() {
    let mut p = PackingParams::new(Domain::Sphere { diameter: 0.01 }, 400);
    p.force_tolerance = 1e-3;
    let sample = Sample::pack(&p, &BondParams::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let every = Cadences {
        frame: 40,
        series: 10,
        checkpoint: 40,
    };
    let end = 200;
    let header = RunHeader {
        fields: vec![FrameField::Position, FrameField::Velocity],
        series_rows: Some(end / every.series + 1),
        ..Default::default()
    };

    let mut whole = build(&sample);
    let path = dir.path().join("whole.h5");
    let mut file = RunFile::create(&path, &header, &whole).unwrap();
    run(&mut whole, end, every, &mut file, |_| true).unwrap();
    file.close().unwrap();

    // Stopped at step 93 (a checkpoint there, between outputs), then resumed from
    // the file in a new simulation.
    let mut first = build(&sample);
    let path = dir.path().join("cut.h5");
    let mut file = RunFile::create(&path, &header, &first).unwrap();
    let e = run(&mut first, end, every, &mut file, |s| s < 93).unwrap();
    assert!(e.interrupted && e.step == 93);
    file.close().unwrap();
    drop(first);
    let (mut file, sample_back, ck) = RunFile::resume(&path, None).unwrap();
    assert_eq!(sample_back, sample);
    assert!(ck.sections.is_some() && ck.stages[0].1.get("steps") == Some(&[93.0][..]));
    let mut resumed = build(&sample_back);
    resumed.restore(ck).unwrap();
    run(&mut resumed, end, every, &mut file, |_| true).unwrap();
    file.close().unwrap();

    // The series read back the same, in the chunks the run was created with (21
    // rows: 32 values, not 1 024).
    let (hw, hc) = (
        dem_io::h5::H5Reader::open(&dir.path().join("whole.h5")).unwrap(),
        dem_io::h5::H5Reader::open(&path).unwrap(),
    );
    for name in ["series/step", "series/time", "series/kinetic_energy"] {
        assert_eq!(hw.chunk_len(name).unwrap(), Some(32), "{name}");
        assert_eq!(hc.chunk_len(name).unwrap(), Some(32), "{name}");
    }
    assert_eq!(
        hw.u64s("series/step").unwrap(),
        hc.u64s("series/step").unwrap()
    );
    let bits = |h: &dem_io::h5::H5Reader, n: &str| -> Vec<u64> {
        h.f64s(n).unwrap().iter().map(|x| x.to_bits()).collect()
    };
    assert_eq!(
        bits(&hw, "series/elastic_energy"),
        bits(&hc, "series/elastic_energy")
    );
    assert_eq!(hw.u64s("series/step").unwrap().len(), 21);
    let (a, b) = (whole.elements(), resumed.elements());
    assert_eq!(a.position, b.position);
    assert_eq!(a.velocity, b.velocity);
    assert_eq!(a.orientation, b.orientation);
    assert_eq!(a.angular_velocity, b.angular_velocity);
    assert_eq!(whole.bonds().sections(), resumed.bonds().sections());
    assert_eq!(whole.energies().unwrap(), resumed.energies().unwrap());
    // The stage ran: the moduli changed, once per step (200 steps of 1e-3 on a
    // third of the bonds).
    let softened = whole
        .bonds()
        .sections()
        .iter()
        .filter(|s| s.young < 129e9)
        .count();
    assert!(softened * 3 >= whole.bonds().len() - 3, "{softened}");
    assert_eq!(whole.checkpoint().stages, resumed.checkpoint().stages);
    // The stage's work is in the balance: softening and corrections accounted.
    // A change is weighed at the step's state but acts from the next step's loads:
    // first order in the change times a step's displacement (1.3e-4 measured,
    // against 4 % of the work for the softening itself, unaccounted).
    let e = whole.energies().unwrap();
    assert!(
        e.stage_work < -0.03 * e.work(),
        "softening releases energy: {e:?}"
    );
    assert!(e.relative_imbalance().abs() < 1e-3, "{e:?}");
}

/// A run killed after a checkpoint whose rows were not yet committed to the
/// series (the checkpoint's commit does not carry them: they wait in the
/// checkpoint) resumes to the series of an unbroken run, bit for bit.
#[test]
fn rows_waiting_at_a_checkpoint_are_in_the_resumed_series() {
    let sample = dem_fixtures::sphere(300, 0.01, 2);
    let dir = tempfile::tempdir().unwrap();
    let every = Cadences {
        frame: 40,
        series: 10,
        checkpoint: 40,
    };
    let build = || Simulation::new(sample.clone(), Setup::new(Material::TABLE_I)).unwrap();
    let header = RunHeader::default();
    let mut whole = build();
    let path = dir.path().join("whole.h5");
    let mut file = RunFile::create(&path, &header, &whole).unwrap();
    run(&mut whole, 120, every, &mut file, |_| true).unwrap();
    file.close().unwrap();

    // Stopped at step 93 (a checkpoint there), then dropped without closing, as a
    // kill leaves it: no row commit came before (the run takes well under a
    // second, the rows' first commit waits a second), so every row waits in the
    // checkpoint.
    let mut first = build();
    let cut = dir.path().join("cut.h5");
    let mut file = RunFile::create(&cut, &header, &first).unwrap();
    run(&mut first, 120, every, &mut file, |s| s < 93).unwrap();
    drop(file);
    let h = dem_io::h5::H5Reader::open(&cut).unwrap();
    assert!(
        h.u64s("series/step").unwrap().is_empty(),
        "rows went in: not the case tested"
    );
    assert_eq!(
        h.u64s("checkpoint/waiting_step").unwrap(),
        vec![0, 10, 20, 30, 40, 50, 60, 70, 80, 90]
    );
    drop(h);
    let (mut file, back, ck) = RunFile::resume(&cut, None).unwrap();
    let mut resumed = Simulation::new(back, Setup::new(Material::TABLE_I)).unwrap();
    resumed.restore(ck).unwrap();
    run(&mut resumed, 120, every, &mut file, |_| true).unwrap();
    file.close().unwrap();
    let (a, b) = (
        dem_io::h5::H5Reader::open(&path).unwrap(),
        dem_io::h5::H5Reader::open(&cut).unwrap(),
    );
    assert_eq!(
        a.u64s("series/step").unwrap(),
        b.u64s("series/step").unwrap()
    );
    for name in a
        .datasets("series")
        .unwrap()
        .iter()
        .filter(|n| *n != "step")
    {
        let bits = |r: &dem_io::h5::H5Reader| -> Vec<u64> {
            let v = r.f64s(&format!("series/{name}")).unwrap();
            v.iter().map(|x| x.to_bits()).collect()
        };
        assert_eq!(bits(&a), bits(&b), "series/{name}");
    }
}

/// Reading a run file for a resume changes nothing; only opening it for the
/// resumed run drops the rows past the checkpoint (so a resume that fails to
/// restore leaves the file resumable).
#[test]
fn preparing_a_resume_leaves_the_file_as_it_was() {
    use dem_sim::Observer;
    let sample = dem_fixtures::sphere(300, 0.01, 2);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.h5");
    let mut sim = Simulation::new(sample, Setup::new(Material::TABLE_I)).unwrap();
    let header = RunHeader {
        series_rows: Some(5),
        ..Default::default()
    };
    let mut file = RunFile::create(&path, &header, &sim).unwrap();
    let every = Cadences {
        frame: 40,
        series: 10,
        checkpoint: 40,
    };
    run(&mut sim, 40, every, &mut file, |_| true).unwrap();
    // A row past the checkpoint, as a run killed between checkpoints leaves.
    sim.advance(50, |_| true).unwrap();
    let row = sim.observe().unwrap();
    file.series(&mut sim, &row).unwrap();
    file.close().unwrap();
    let bytes = std::fs::read(&path).unwrap();

    let r = RunFile::prepare_resume(&path, None).unwrap();
    assert_eq!(r.checkpoint.step, 40);
    drop(r);
    assert_eq!(std::fs::read(&path).unwrap(), bytes, "nothing was dropped");

    let r = RunFile::prepare_resume(&path, None).unwrap();
    r.pending.open().unwrap().close().unwrap();
    let h = dem_io::h5::H5Reader::open(&path).unwrap();
    assert_eq!(h.u64s("series/step").unwrap(), vec![0, 10, 20, 30, 40]);
    // Rewritten without the late row, in the chunks they had (5 rows: 16 values).
    assert_eq!(h.chunk_len("series/step").unwrap(), Some(16));
    assert_eq!(h.chunk_len("series/time").unwrap(), Some(16));
}
