//! The densification stage on small spheres: what the law allows and forbids,
//! Newton's third law for the force correction, and resume equality.
//!
//! A 1 000-element sphere of 20 mm, Table I beams (constant properties: the
//! evolution through the calibration is checked in dem-cli's tests), local damping
//! 0.7, hydrostatic cycles of 100 us ramps (about 25 wave transits).

use dem_sim::densify::{LocalState, PressureRatio, Reading};
use dem_sim::{
    Damping, Densification, DensificationSettings, EffectiveVolume, Material, PressureSchedule,
    Sample, Setup, Simulation, VirialSettings,
};

fn sample() -> Sample {
    dem_fixtures::sphere(1000, 0.02, 3)
}

/// A run of `sample` along `schedule` (`[t, P]` points) densifying in `reading`.
fn build(sample: &Sample, reading: Reading, schedule: Vec<[f64; 2]>) -> Simulation {
    let mut setup = Setup::new(Material::TABLE_I);
    setup.loading.pressure = Some(PressureSchedule::new(schedule).unwrap());
    setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    setup.virial = Some(VirialSettings {
        volume: EffectiveVolume::ShapeCorrected,
        shape_correction: 1.16,
    });
    // Beyond 20 % volume change the beams' forces and energy part at O(stretch).
    setup.energy_tolerance = 0.1;
    let stage = Densification::new(
        sample,
        DensificationSettings {
            law: dem_fixtures::silica_law(),
            reading,
            local: LocalState::Neighbourhood,
            pressure_ratio: PressureRatio::none(),
            properties: None,
            every: 1,
            skin: Material::TABLE_I.skin,
        },
    );
    Simulation::with_stages(sample.clone(), setup, vec![Box::new(stage)]).unwrap()
}

/// Steps for `t` seconds.
fn steps(sim: &Simulation, t: f64) -> u64 {
    (t / sim.dt()).round() as u64
}

fn permanent_strain(sim: &Simulation) -> Vec<f64> {
    sim.checkpoint().stages[0]
        .1
        .get("permanent_strain")
        .unwrap()
        .to_vec()
}

/// A cycle to `p` and back: 100 us up, 100 us down, 50 us at rest.
fn cycle(p: f64) -> Vec<[f64; 2]> {
    vec![[0.0, 0.0], [1e-4, p], [2e-4, 0.0], [2.5e-4, 0.0]]
}

#[test]
fn below_the_onset_nothing_densifies_and_the_sphere_comes_back() {
    // 5 GPa: the onset less three standard deviations of the boundary elements'
    // local pressure (10 %, docs/densification.md); at 6 GPa one boundary element
    // in a thousand reads above the onset here.
    let s = sample();
    let mut sim = build(&s, Reading::RestLength, cycle(5e9));
    let sections0 = sim.bonds().sections().to_vec();
    let end = steps(&sim, 2.5e-4);
    sim.advance(end, |_| true).unwrap();
    assert!(permanent_strain(&sim).iter().all(|&e| e == 0.0));
    // No bond was touched, and the unloaded sphere is back to its volume (the
    // residue is the damped motion left: 1e-5 measured).
    assert_eq!(sim.bonds().sections(), &sections0[..]);
    let dv = sim.observe().unwrap().pressure.unwrap().volume_change;
    assert!(dv.abs() < 1e-4, "{dv}");
}

#[test]
fn reloading_is_elastic_keeps_the_densification_and_nothing_passes_saturation() {
    let s = sample();
    let law = dem_fixtures::silica_law();
    let max = law.max_permanent_strain();
    // To 14 GPa and back, twice; then to 25 GPa (past the 20 GPa saturation).
    let schedule = vec![
        [0.0, 0.0],
        [1e-4, 14e9],
        [2e-4, 0.0],
        [2.5e-4, 0.0],
        [3.5e-4, 14e9],
        [4.5e-4, 0.0],
        [5e-4, 0.0],
    ];
    let mut sim = build(&s, Reading::RestLength, schedule);
    let dv = |sim: &mut Simulation| -sim.observe().unwrap().pressure.unwrap().volume_change;
    let at = steps(&sim, 2.5e-4);
    sim.advance(at, |_| true).unwrap();
    let (first, v1) = (permanent_strain(&sim), dv(&mut sim));
    let end = steps(&sim, 5e-4);
    sim.advance(end, |_| true).unwrap();
    let (second, v2) = (permanent_strain(&sim), dv(&mut sim));
    // The first cycle densified (how close to the law's 8.7 % is dem-cli's test,
    // with the calibrated material and the shipped pressure ratio).
    assert!((law.permanent_strain_after_cycle(14e9) - 0.087).abs() < 1e-12);
    assert!(v1 > 0.03, "{v1}");
    // The second cycle to the same pressure is elastic: the permanent strains and
    // the permanent volume change are kept (to one bond-update quantum and 0.1
    // point: the dynamic overshoot of a reload; 1e-3 and 0.02 points measured).
    let moved = first
        .iter()
        .zip(&second)
        .map(|(a, b)| b - a)
        .fold(0.0, f64::max);
    assert!(
        moved < 0.01 * max,
        "an element densified by {moved} on reloading"
    );
    assert!(
        first.iter().zip(&second).all(|(a, b)| b >= a),
        "eps_p never decreases"
    );
    assert!((v2 - v1).abs() < 1e-3, "{v1} then {v2}");
    // Past saturation: elastic, every permanent strain at most eps_p,max.
    let mut sim = build(&s, Reading::RestLength, cycle(25e9));
    let end = steps(&sim, 2.5e-4);
    sim.advance(end, |_| true).unwrap();
    let e = permanent_strain(&sim);
    assert!(e.iter().all(|&x| (0.0..=max).contains(&x)));
    let saturated = e.iter().filter(|&&x| x == max).count();
    assert!(
        saturated * 2 > e.len(),
        "{saturated} of {} saturated",
        e.len()
    );
}

#[test]
fn the_force_correction_keeps_newtons_third_law_and_both_momenta() {
    let s = sample();
    let mut sim = build(&s, Reading::ForceCorrection, vec![[0.0, 0.0], [1e-4, 14e9]]);
    let end = steps(&sim, 1e-4);
    sim.advance(end, |_| true).unwrap();
    let ck = sim.checkpoint();
    let (f, t) = ck.stage_loads.as_ref().expect("the correction adds loads");
    let x = &sim.elements().position;
    let scale: f64 = f.iter().map(|v| v.norm()).sum();
    assert!(scale > 0.0, "the correction acted");
    let net: nalgebra::Vector3<f64> = f.iter().sum();
    let arm = x.iter().map(|p| p.norm()).fold(0.0, f64::max);
    let moment: nalgebra::Vector3<f64> = x
        .iter()
        .zip(f)
        .map(|(p, f)| p.cross(f))
        .sum::<nalgebra::Vector3<f64>>()
        + t.iter().sum::<nalgebra::Vector3<f64>>();
    // Equal and opposite at the two ends of each bond, along it: the sums cancel
    // to round-off of the sum itself.
    assert!(net.norm() < 1e-13 * scale, "{net:?} of {scale}");
    assert!(moment.norm() < 1e-13 * scale * arm, "{moment:?}");
    assert!(t.iter().all(|v| *v == nalgebra::Vector3::zeros()));
}

#[test]
fn a_resumed_densifying_run_is_bitwise_the_uninterrupted_one() {
    let s = sample();
    for reading in Reading::ALL {
        let schedule = vec![[0.0, 0.0], [1e-4, 14e9]];
        let mut whole = build(&s, reading, schedule.clone());
        let (cut, end) = (steps(&whole, 0.7e-4), steps(&whole, 1e-4));
        whole.advance(end, |_| true).unwrap();
        let mut first = build(&s, reading, schedule.clone());
        first.advance(cut, |_| true).unwrap();
        let ck = first.checkpoint();
        drop(first);
        let mut resumed = build(&s, reading, schedule);
        resumed.restore(ck).unwrap();
        resumed.advance(end, |_| true).unwrap();
        let (a, b) = (whole.elements(), resumed.elements());
        assert_eq!(a.position, b.position, "{reading:?}");
        assert_eq!(a.velocity, b.velocity, "{reading:?}");
        assert_eq!(whole.bonds().sections(), resumed.bonds().sections());
        assert_eq!(whole.checkpoint().stages, resumed.checkpoint().stages);
        assert!(
            permanent_strain(&whole).iter().any(|&e| e > 0.0),
            "{reading:?} densified"
        );
    }
}
