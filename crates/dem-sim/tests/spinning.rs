//! Large rotations, undamped: a free chain of three elements spinning fast about
//! skew axes keeps its total energy, because the beam loads are the exact gradient
//! of the beam energy (model.md section 2) and the rotation scheme is the
//! exponential map; and an element that turns by more than the bound in one step
//! stops the run, naming it.

use dem_sim::{Damping, InitialMotion, Material, Sample, Selector, Setup, Simulation, TimeStep};
use nalgebra::Vector3;

/// Three elements of 1 mm radius in a row along x, bonded 0-1 and 1-2.
fn chain(r: f64) -> Sample {
    Sample::listed(
        vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(2.0 * r, 0.0, 0.0),
            Vector3::new(4.0 * r, 0.3 * r, 0.0),
        ],
        vec![r; 3],
        vec![[0, 1], [1, 2]],
    )
    .unwrap()
}

/// The chain spinning rigidly at `spin` rad/s about a skew axis through its
/// middle element, each element also spinning about its own skew axis at a
/// tenth of that: the beams bend and twist while the whole turns many times.
fn spinning(r: f64, spin: f64, own_part: f64, safety: f64) -> Simulation {
    let sample = chain(r);
    // The bare beams (no skin factor): the beam's own energy is the subject.
    let mut setup = Setup::new(Material {
        skin: 1.0,
        ..Material::TABLE_I
    });
    let axis = Vector3::new(0.3, 0.5, 0.8).normalize() * spin;
    let mut initial = InitialMotion::rigid(
        &sample,
        &Selector::All,
        Vector3::zeros(),
        axis,
        sample.positions()[1],
    )
    .unwrap();
    let own = [
        Vector3::new(1.0, -0.4, 0.2),
        Vector3::new(-0.3, 0.9, 0.5),
        Vector3::new(0.2, 0.1, -1.0),
    ];
    for (m, w) in initial.iter_mut().zip(own) {
        m.angular_velocity = Some(m.angular_velocity.unwrap() + w.normalize() * own_part * spin);
    }
    setup.loading.initial = initial;
    setup.solver.damping = Damping::None;
    setup.solver.time_step = TimeStep::Safety(safety);
    Simulation::new(sample, setup).unwrap()
}

/// Over `steps`: the swing (max - min) of the total energy over its mean, and the
/// largest end rotation of a bond (bending or twist, rad).
fn energy_swing(sim: &mut Simulation, steps: u64) -> (f64, f64) {
    let (mut lo, mut hi, mut sum, mut n) = (f64::MAX, f64::MIN, 0.0, 0.0);
    let mut rotation: f64 = 0.0;
    while sim.step() < steps {
        sim.advance(sim.step() + 1, |_| true).unwrap();
        let e = sim.energies().unwrap();
        let total = e.kinetic + e.elastic;
        (lo, hi, sum, n) = (lo.min(total), hi.max(total), sum + total, n + 1.0);
        let (el, bonds) = (sim.elements(), sim.bonds());
        for (b, &[i, j]) in bonds.pairs.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            let s = dem_sim::bonds::strain(
                &bonds.sections()[b],
                &bonds.frames[b],
                &el.position[i],
                &el.orientation[i],
                &el.position[j],
                &el.orientation[j],
            )
            .unwrap();
            let bend = s.theta1.yz().norm().max(s.theta2.yz().norm());
            rotation = rotation.max(bend).max(s.twist().abs());
        }
    }
    ((hi - lo) / (sum / n), rotation)
}

#[test]
fn a_free_spinning_chain_keeps_its_energy() {
    // 40 mm elements spun at 1e4 rad/s about skew axes (their rotational
    // frequency is about 3e4 rad/s): the bonds bend and twist by more than 0.4 rad
    // while the chain turns about 30 times. With loads that were not the energy's
    // gradient, the same chain's energy grew by 1.5 and 4.9 times itself at safety
    // 0.2 and 0.05, the ends reaching a half turn: not a time step error.
    let swings = [0.2, 0.05].map(|safety| {
        let mut sim = spinning(0.04, 1e4, 1.0, safety);
        let (swing, rotation) = energy_swing(&mut sim, (20000.0 * 0.05 / safety) as u64);
        let turns = 1e4 * sim.time() / std::f64::consts::TAU;
        eprintln!(
            "safety {safety}: energy swing {swing:e}, end rotations up to {rotation:.2} rad, {turns:.1} turns"
        );
        assert!(rotation > 0.4 && turns > 20.0, "{rotation} rad, {turns} turns");
        swing
    });
    // Measured 1.3e-4 at 0.05: the integrator's own error, second order in dt
    // (16 times less for a 4 times smaller step; measured 19.7).
    assert!(
        swings[1] < 2e-4,
        "energy swing {:e} at safety 0.05",
        swings[1]
    );
    let order = (swings[0] / swings[1]).log(4.0);
    assert!((1.6..2.4).contains(&order), "order {order} in dt");
}
