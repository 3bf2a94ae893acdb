//! A 100 mm silica sphere of 5 000 elements under a pressure ramp to 1 GPa, with
//! Cundall damping, written to a run file that `examples/pressure_volume.py` reads:
//!   cargo run --release -p dem-sim --example sphere_under_pressure [out.h5]
use dem_io::{FrameField, RunFile, RunHeader};
use dem_sim::geometry::{BondParams, Domain, PackingParams};
use dem_sim::{Cadences, Damping, Material, PressureSchedule, Sample, Setup, Simulation};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or("sphere_under_pressure.h5".into());
    let packing = PackingParams::new(Domain::Sphere { diameter: 0.1 }, 5000);
    let sample = Sample::pack(&packing, &BondParams::default())?;
    let mut setup = Setup::new(Material::TABLE_I);
    let ramp = vec![[0.0, 0.0], [1e-4, 1e9], [1.5e-4, 1e9]];
    setup.loading.pressure = Some(PressureSchedule::new(ramp)?);
    setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    let mut sim = Simulation::new(sample, setup)?;
    let steps = (1.5e-4 / sim.dt()).ceil() as u64;
    let header = RunHeader {
        fields: vec![FrameField::Position, FrameField::Velocity],
        total_steps: Some(steps),
        ..Default::default()
    };
    let mut file = RunFile::create(out.as_ref(), &header, &sim)?;
    let every = Cadences {
        frame: steps / 10,
        series: 10,
        checkpoint: steps / 10,
    };
    let end = dem_sim::run(&mut sim, steps, every, &mut file, |_| true)?;
    file.close()?;
    let p = end.last.and_then(|r| r.pressure).ok_or("no pressure")?;
    println!(
        "{out}: {steps} steps, p {:.3e} Pa, dV/V0 {:.4e}",
        p.pressure, p.volume_change
    );
    Ok(())
}
