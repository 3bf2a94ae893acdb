//! The main job from Rust: a scene file loaded, built and run into the run file
//! `dem run` writes (the same datasets, bit for bit: tested), then the specimen's
//! permanent volume change beside the law's.
//!
//!     cargo run --release -p dem-scene --example densify -- data/scenes/silica_sphere.toml out.h5
use std::path::Path;

use dem_scene::{DensifiedState, Scene};
use dem_sim::RunEnd;

/// Runs the scene at `scene` into `output`: where it ended, and its densification.
pub fn drive(
    scene: &Path,
    output: &Path,
) -> Result<(RunEnd, Option<DensifiedState>), Box<dyn std::error::Error>> {
    let scene = Scene::load(scene)?;
    let mut run = scene.build()?;
    let end = run.run_to_file(output)?;
    Ok((end, scene.densified_state(&run.simulation)))
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene = args.first().map_or("data/scenes/silica_sphere.toml", |s| s);
    let output = args.get(1).map_or("silica_sphere.h5", |s| s);
    let (end, densified) = drive(scene.as_ref(), output.as_ref())?;
    // The last row is the last step's (a run's end is an output step).
    let change = end
        .last
        .and_then(|row| row.pressure)
        .map_or(0.0, |p| -p.volume_change);
    if let Some(d) = densified {
        println!(
            "permanent volume change {:.2} % (the law's {:.2} %), {:.1} % of the elements saturated",
            100.0 * change,
            100.0 * d.law_permanent_strain,
            100.0 * d.saturated
        );
    }
    Ok(())
}
