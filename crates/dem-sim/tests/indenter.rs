//! A rigid indenter driven into a bonded sphere: its work closes the energy
//! balance with the contacts' energy, to an error that falls as the time step
//! squared; on a held base the specimen's reaction is the indenter's force; a
//! run stopped and resumed gives the bits of an uninterrupted one; a placement
//! that cannot indent is refused, naming the key, and so is a run over ranks.
//! Driven by a force, the indenter stands where the contacts push back with
//! the schedule's force, its load-depth curve is the depth drive's, and it
//! resumes bit for bit too. With Coulomb's friction on a contact the elements
//! slide over, the balance closes with the slip's dissipation, the indenter
//! meets more resistance, a force drive still holds its force, a resume is
//! bit for bit, and a zero coefficient is the frictionless run.

use dem_geometry::indenter::{Indenter, IndenterShape};
use dem_integrate::{ConditionKind, Ramp};
use dem_sim::contact::IndenterContact;
use dem_sim::{
    Cadences, Condition, Damping, Discard, IndenterDrive, IndenterLoading, Material, Observation,
    Observer, Probe, ProbeKind, Sample, Selector, Setup, Simulation, TimeStep, run,
};
use nalgebra::Vector3;

fn sample() -> Sample {
    dem_fixtures::sphere(2000, 0.01, 3)
}

/// The top of the sample (the highest point of its spheres).
fn top(sample: &Sample) -> f64 {
    (sample.positions().iter().zip(sample.radii()))
        .map(|(x, r)| x.z + r)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// A 4 mm sphere pressed 150 um into the top, from just above it, over `time`
/// (s), then held.
fn indenter(sample: &Sample, time: f64) -> IndenterLoading {
    let ind = Indenter::new(IndenterShape::Sphere { radius: 4e-3 }, 0.0).unwrap();
    IndenterLoading {
        contact: IndenterContact::new(ind, 72e9, 0.17, 1.0).unwrap(),
        tip: Vector3::new(0.0, 0.0, top(sample) + 2e-6),
        axis: Vector3::z(),
        drive: IndenterDrive::Depth(Ramp::new(vec![[0.0, 0.0], [time, 1.5e-4]]).unwrap()),
        margin: 0.0,
    }
}

fn last(sim: &mut Simulation, end: u64) -> Observation {
    let every = Cadences {
        frame: u64::MAX,
        series: 50,
        checkpoint: u64::MAX,
    };
    run(sim, end, every, &mut Discard, |_| true)
        .unwrap()
        .last
        .unwrap()
}

#[test]
fn the_indenters_work_closes_the_balance_to_second_order_in_the_step() {
    let sample = sample();
    let mut imbalance = Vec::new();
    let mut dt0 = 0.0;
    for halving in [1.0, 2.0] {
        let mut setup = Setup::new(Material::TABLE_I);
        setup.solver.damping = Damping::None;
        setup.loading.indenter = Some(indenter(&sample, 2e-6));
        if halving > 1.0 {
            setup.solver.time_step = TimeStep::Given(dt0 / halving);
        }
        let mut sim = Simulation::new(sample.clone(), setup).unwrap();
        dt0 = sim.dt() * halving;
        let steps = (3e-6 / sim.dt()).round() as u64;
        let row = last(&mut sim, steps);
        let i = row.indenter.unwrap();
        let e = row.energies;
        assert!(i.contacts >= 3 && i.force > 0.0, "{i:?}");
        assert!(e.load_work > 0.0, "the indenter did work: {e:?}");
        imbalance.push(e.relative_imbalance().abs());
    }
    // Hertz's force is not linear, so a trapezoid leaves a rest of order dt^2.
    assert!(imbalance[0] < 1e-3, "{imbalance:?}");
    let order = (imbalance[0] / imbalance[1]).log2();
    assert!((1.6..2.4).contains(&order), "{imbalance:?}: order {order}");
}

/// A damped setup with `indenter` on `sample`, its elements within 1 mm of the
/// bottom held (the base, also returned).
fn held_setup(sample: &Sample, indenter: IndenterLoading) -> (Setup, Selector) {
    let bottom = (sample.positions().iter())
        .map(|x| x.z)
        .fold(f64::INFINITY, f64::min);
    let base = Selector::Box {
        min: Vector3::new(-1.0, -1.0, -1.0),
        max: Vector3::new(1.0, 1.0, bottom + 1e-3),
    };
    let mut setup = Setup::new(Material::TABLE_I);
    setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    setup.loading.indenter = Some(indenter);
    setup.loading.conditions = vec![Condition::new(base.clone(), ConditionKind::Fixed)];
    (setup, base)
}

#[test]
fn on_a_held_base_the_reaction_is_the_indenters_force() {
    let sample = sample();
    let (mut setup, base) = held_setup(&sample, indenter(&sample, 6e-6));
    setup.loading.probes = vec![Probe {
        name: "base".into(),
        elements: base,
        kind: ProbeKind::Reaction,
    }];
    let mut sim = Simulation::new(sample, setup).unwrap();
    let steps = (24e-6 / sim.dt()).round() as u64;
    let row = last(&mut sim, steps);
    let i = row.indenter.unwrap();
    // The probe's reaction on the base, along z: it holds the sphere down
    // against the indenter's push.
    let reaction = row.probes[2];
    assert!(
        i.force > 0.0 && (reaction - i.force).abs() < 0.02 * i.force,
        "{i:?}, base {reaction}"
    );
}

/// `loading` on the free sphere for 2.5 us, whole and stopped past halfway
/// then restored into a new run: the last row and every position the same,
/// bit for bit; the last row returned.
fn resumes_bitwise(loading: IndenterLoading) -> (Observation, dem_sim::Checkpoint) {
    let sample = sample();
    let build = || {
        let mut setup = Setup::new(Material::TABLE_I);
        setup.loading.indenter = Some(loading.clone());
        Simulation::new(sample.clone(), setup).unwrap()
    };
    let mut whole = build();
    let steps = (2.5e-6 / whole.dt()).round() as u64;
    let end = last(&mut whole, steps);
    let mut first = build();
    let every = Cadences {
        frame: u64::MAX,
        series: 50,
        checkpoint: u64::MAX,
    };
    run(&mut first, steps / 2 + 7, every, &mut Discard, |_| true).unwrap();
    let ck = first.checkpoint();
    let mut rest = build();
    rest.restore(ck.clone()).unwrap();
    let resumed = last(&mut rest, steps);
    assert_eq!(format!("{resumed:?}"), format!("{end:?}"));
    assert_eq!(
        format!("{:?}", rest.elements().position),
        format!("{:?}", whole.elements().position)
    );
    (end, ck)
}

#[test]
fn an_indentation_stopped_and_resumed_gives_the_same_bits() {
    let (_, ck) = resumes_bitwise(indenter(&sample(), 2e-6));
    assert!(ck.indenter_drive.is_none());
}

#[test]
fn a_placement_that_cannot_indent_is_refused() {
    let sample = sample();
    let refused = |change: &dyn Fn(&mut IndenterLoading)| {
        let mut setup = Setup::new(Material::TABLE_I);
        let mut l = indenter(&sample, 2e-6);
        change(&mut l);
        setup.loading.indenter = Some(l);
        match Simulation::new(sample.clone(), setup) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("not refused"),
        }
    };
    let e = refused(&|l| l.tip.z -= 1e-3);
    assert!(
        e.contains("`indenter.tip`") && e.contains("overlaps the indenter"),
        "{e}"
    );
    let e = refused(&|l| {
        l.drive = IndenterDrive::Depth(Ramp::new(vec![[0.0, 0.0], [1e-6, 1e-6]]).unwrap())
    });
    assert!(
        e.contains("`indenter.depth`") && e.contains("at its deepest, the nearest"),
        "{e}"
    );
    let e = refused(&|l| {
        l.drive = IndenterDrive::Force(Ramp::new(vec![[0.0, 0.0], [1e-6, -1.0]]).unwrap())
    });
    assert!(
        e.contains("`indenter.force`") && e.contains("cannot pull"),
        "{e}"
    );
    let e = refused(&|l| {
        l.drive = IndenterDrive::Depth(Ramp::new(vec![[0.0, 1e-6], [1e-6, 2e-6]]).unwrap())
    });
    assert!(
        e.contains("`indenter.depth`") && e.contains("from 0 at the start"),
        "{e}"
    );
    // Above the sphere by more than its own radius and moving sideways, the
    // indenter's path meets nothing.
    let e = refused(&|l| {
        l.tip.z += 5e-3;
        l.axis = Vector3::x();
        l.drive = IndenterDrive::Force(Ramp::new(vec![[0.0, 0.0], [1e-6, 1.0]]).unwrap())
    });
    assert!(
        e.contains("`indenter.axis`") && e.contains("passes them all"),
        "{e}"
    );
    let e = refused(&|l| l.axis = Vector3::zeros());
    assert!(e.contains("`indenter.axis`"), "{e}");
    let e = refused(&|l| l.margin = f64::NAN);
    assert!(e.contains("`indenter.margin`"), "{e}");
    // Not over ranks yet.
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.indenter = Some(indenter(&sample, 2e-6));
    let mut sim = Simulation::new(sample.clone(), setup).unwrap();
    let rank_0 = dem_decomp::Emulated::world(2).remove(0);
    let every = Cadences {
        frame: 10,
        series: 10,
        checkpoint: 10,
    };
    let e = dem_sim::run_over(&mut sim, rank_0, 10, every, &mut Discard, |_| true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("an indenter does not run over ranks yet"), "{e}");
}

/// The indenter's depth and force at each series row.
#[derive(Default)]
struct Curve(Vec<(f64, f64, f64, usize)>);

impl Observer for Curve {
    type Error = std::convert::Infallible;
    fn series(&mut self, _: &mut Simulation, o: &Observation) -> Result<(), Self::Error> {
        let i = o.indenter.unwrap();
        self.0.push((o.time, i.depth, i.force, i.contacts));
        Ok(())
    }
    fn frame(&mut self, _: &mut Simulation) -> Result<(), Self::Error> {
        Ok(())
    }
    fn checkpoint(&mut self, _: &mut Simulation) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// The sphere on a held base, damped, indented by `drive` for `time` (s): the
/// series every 20 steps.
fn held(sample: &Sample, loading: IndenterLoading, time: f64) -> (Curve, Simulation) {
    let (setup, _) = held_setup(sample, loading);
    let mut sim = Simulation::new(sample.clone(), setup).unwrap();
    let steps = (time / sim.dt()).round() as u64;
    let every = Cadences {
        frame: u64::MAX,
        series: 20,
        checkpoint: u64::MAX,
    };
    let mut curve = Curve::default();
    run(&mut sim, steps, every, &mut curve, |_| true).unwrap();
    (curve, sim)
}

#[test]
fn a_force_drive_stands_where_the_contacts_push_back_with_its_force() {
    // The depth drive's curve, 150 um in 48 us.
    let sample = sample();
    let drive = |drive: IndenterDrive| IndenterLoading {
        drive,
        ..indenter(&sample, 1.0)
    };
    let depth = Ramp::new(vec![[0.0, 0.0], [48e-6, 1.5e-4]]).unwrap();
    let (by_depth, _) = held(&sample, drive(IndenterDrive::Depth(depth)), 48e-6);
    let peak = by_depth.0.iter().map(|r| r.2).fold(0.0, f64::max);
    // Load to most of its peak force as fast, hold, and unload to nothing.
    let top = 0.8 * peak;
    let schedule = vec![
        [0.0, 0.0],
        [40e-6, top],
        [44e-6, top],
        [52e-6, 0.0],
        [54e-6, 0.0],
    ];
    let force = Ramp::new(schedule).unwrap();
    let (by_force, sim) = held(&sample, drive(IndenterDrive::Force(force.clone())), 54e-6);
    let first = sim.indenter_first_contact().unwrap();
    // It starts on the specimen (both found by bisection, to 1e-12 and 1e-14).
    let start = by_force.0[0].1;
    assert!((start - first).abs() < 1e-9 * first, "{start:e}, {first:e}");
    for &(t, d, f, contacts) in &by_force.0 {
        let target = force.at(t);
        // The equilibrium is solved to 1e-14 of the depth: the force to a few
        // 1e-11 of its peak (the contacts' stiffness times that).
        assert!(
            (f - target).abs() <= 1e-10 * top,
            "t {t:e}: force {f:e} N for {target:e} N at depth {d:e}"
        );
        if target == 0.0 {
            // At no force it just touches: no contact presses.
            assert!(f == 0.0 && contacts == 0, "t {t:e}: {f:e} N, {contacts}");
        }
    }
    // The loading branches agree where the contact is well formed (beyond
    // half the force drive's deepest), to the difference their rates make:
    // 0.68 % over this loading, 2.0 % over one four times as fast.
    let deepest = by_force.0.iter().map(|r| r.1).fold(0.0, f64::max);
    // The depth drive loads all along, past the force drive's deepest.
    let loading = &by_depth.0;
    assert!(loading.last().unwrap().1 > deepest);
    let mut worst: f64 = 0.0;
    for &(t, d, f, _) in by_force
        .0
        .iter()
        .filter(|r| r.0 <= 40e-6 && r.1 > 0.5 * deepest)
    {
        let k = loading.partition_point(|r| r.1 < d);
        let (a, b) = (&loading[k - 1], &loading[k]);
        let expected = a.2 + (b.2 - a.2) * (d - a.1) / (b.1 - a.1);
        worst = worst.max((f / expected - 1.0).abs());
        assert!(t > 0.0 && f > 0.0);
    }
    assert!(worst < 0.015, "the drives' curves differ by {worst}");
}

#[test]
fn a_force_drive_stopped_and_resumed_gives_the_same_bits() {
    let mut l = indenter(&sample(), 1.0);
    l.drive = IndenterDrive::Force(Ramp::new(vec![[0.0, 0.0], [2e-6, 400.0]]).unwrap());
    let (end, ck) = resumes_bitwise(l);
    assert!(end.indenter.unwrap().contacts >= 3, "{end:?}");
    // The checkpoint carries where it stood.
    assert!(ck.indenter_drive.is_some());
}

/// `loading` with Coulomb's friction `mu` at its contacts.
fn rough(mut loading: IndenterLoading, mu: f64) -> IndenterLoading {
    loading.contact = loading.contact.with_friction(mu).unwrap();
    loading
}

/// A 2 mm sphere coming down on the side of the sample, 4 mm off its axis
/// (so the contact's normal is some 35 degrees off the path, and the elements
/// slide over it), from 2 um above it, 150 um deep over `time` (s) and held.
fn oblique(sample: &Sample, time: f64) -> IndenterLoading {
    let ind = Indenter::new(IndenterShape::Sphere { radius: 2e-3 }, 0.0).unwrap();
    let mut l = IndenterLoading {
        contact: IndenterContact::new(ind, 72e9, 0.17, 1.0).unwrap(),
        tip: Vector3::new(4e-3, 0.0, 6e-3),
        axis: Vector3::z(),
        drive: IndenterDrive::Depth(Ramp::new(vec![[0.0, 0.0], [1.0, 6e-3]]).unwrap()),
        margin: 0.0,
    };
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.indenter = Some(l.clone());
    let first = Simulation::new(sample.clone(), setup)
        .unwrap()
        .indenter_first_contact()
        .unwrap();
    l.tip.z -= first - 2e-6;
    l.drive = IndenterDrive::Depth(Ramp::new(vec![[0.0, 0.0], [time, 1.5e-4]]).unwrap());
    l
}

#[test]
fn friction_closes_the_balance_with_what_the_slip_dissipates() {
    let sample = sample();
    let mut dt0 = 0.0;
    let mut smooth_force = 0.0;
    for (mu, halving) in [(0.0, 1.0), (0.3, 1.0), (0.3, 2.0)] {
        let mut setup = Setup::new(Material::TABLE_I);
        setup.solver.damping = Damping::None;
        setup.loading.indenter = Some(rough(oblique(&sample, 2e-6), mu));
        if halving > 1.0 {
            setup.solver.time_step = TimeStep::Given(dt0 / halving);
        }
        let mut sim = Simulation::new(sample.clone(), setup).unwrap();
        if halving == 1.0 {
            dt0 = sim.dt();
        }
        let steps = (3e-6 / sim.dt()).round() as u64;
        let row = last(&mut sim, steps);
        let (i, e) = (row.indenter.unwrap(), row.energies);
        // The frictionless run closes to 1.9e-4 of the work at this step,
        // to second order (the first test); with friction the same bound
        // holds while the slip takes a tenth of the work. (Coulomb's force at
        // the step's end instead of its mean left 2.8e-3, of first order.)
        assert!(
            e.relative_imbalance().abs() < 2e-4,
            "mu {mu}, dt {:e}: {e:?}",
            sim.dt()
        );
        if mu == 0.0 {
            assert_eq!(e.friction, 0.0);
            smooth_force = i.force;
        } else {
            assert!(
                e.friction > 0.05 * e.load_work && e.friction < e.load_work,
                "{e:?}"
            );
            // The slip resists the indenter: it pushes harder to the same
            // depth.
            assert!(i.force > 1.1 * smooth_force, "{} {smooth_force}", i.force);
        }
    }
}

#[test]
fn no_friction_is_the_frictionless_run_bit_for_bit() {
    let sample = sample();
    let run_with = |l: IndenterLoading| {
        let mut setup = Setup::new(Material::TABLE_I);
        setup.loading.indenter = Some(l);
        let mut sim = Simulation::new(sample.clone(), setup).unwrap();
        let steps = (1.5e-6 / sim.dt()).round() as u64;
        let row = last(&mut sim, steps);
        format!("{row:?} {:?}", sim.elements().position)
    };
    let smooth = oblique(&sample, 1e-6);
    assert_eq!(run_with(rough(smooth.clone(), 0.0)), run_with(smooth));
}

#[test]
fn a_rough_indentation_stopped_and_resumed_gives_the_same_bits() {
    let (end, ck) = resumes_bitwise(rough(oblique(&sample(), 2e-6), 0.3));
    assert!(end.energies.friction > 0.0, "{end:?}");
    // The checkpoint carries the springs' displacements.
    let f = ck.indenter_friction.unwrap();
    assert!(f.dissipated > 0.0 && f.tangential.iter().any(|x| x.norm() > 0.0));
}

#[test]
fn a_force_drive_with_friction_stands_where_the_contacts_push_back_with_its_force() {
    let sample = sample();
    let peak = 1500.0;
    let schedule = vec![[0.0, 0.0], [16e-6, peak], [18e-6, peak], [26e-6, 0.0]];
    let force = Ramp::new(schedule).unwrap();
    let mut deepest = Vec::new();
    for mu in [0.0, 0.3] {
        let mut l = rough(oblique(&sample, 1.0), mu);
        l.drive = IndenterDrive::Force(force.clone());
        let (curve, _) = held(&sample, l, 26e-6);
        // The tangential forces' axial part is in the equilibrium: the force
        // is the schedule's to the solve's tolerance, loading and unloading.
        for &(t, d, f, _) in &curve.0 {
            assert!(
                (f - force.at(t)).abs() <= 1e-10 * peak,
                "mu {mu}, t {t:e}: force {f:e} N for {:e} N at depth {d:e}",
                force.at(t)
            );
        }
        deepest.push(curve.0.iter().map(|r| r.1).fold(0.0, f64::max));
    }
    // The friction holds the indenter back: the same force goes less deep
    // (some 0.1 mm).
    assert!(deepest[1] < deepest[0] && deepest[1] > 1e-4, "{deepest:?}");
}

#[test]
fn friction_a_force_drive_cannot_bound_is_refused() {
    // On a sphere the least axial share the step allows for is 1/2: a
    // coefficient of tan(60 deg) or more could hold the indenter.
    let sample = sample();
    let mut l = rough(indenter(&sample, 1.0), 1.8);
    l.drive = IndenterDrive::Force(Ramp::new(vec![[0.0, 0.0], [1e-6, 100.0]]).unwrap());
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.indenter = Some(l);
    let e = match Simulation::new(sample, setup) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("not refused"),
    };
    assert!(
        e.contains("`indenter.friction`") && e.contains("below 0.5774 for this indenter"),
        "{e}"
    );
}
