//! Small deterministic samples and states for tests, benchmarks and examples, so
//! that every crate's tests build them one way.

use dem_geometry::{BondParams, Domain, PackingParams};
use dem_integrate::Elements;
use nalgebra::{UnitQuaternion, Vector3};

use dem_sim::Sample;

/// A sphere of `n` elements and this diameter (m), with the default packing
/// settings but a looser compaction (`force_tolerance` 1e-3, several times
/// faster; the checks still pass).
pub fn packing(n: usize, diameter: f64) -> PackingParams {
    let mut p = PackingParams::new(Domain::Sphere { diameter }, n);
    p.force_tolerance = 1e-3;
    p
}

/// [`packing`] packed with seed `seed` and bonded at the default coordination.
pub fn sphere(n: usize, diameter: f64, seed: u64) -> Sample {
    let mut p = packing(n, diameter);
    p.seed = seed;
    Sample::pack(&p, &BondParams::default()).expect("a sphere of the default settings packs")
}

/// The silica of Jebahi et al. 2017 (Table I's elasticity, the reference law's
/// onset and saturation at 8 and 20 GPa, hardening to 0.174 permanent strain, the
/// densified glass's moduli gains): what the densification tests run on.
pub fn silica_law() -> dem_sim::densify::ReferenceLaw {
    dem_sim::densify::ReferenceLaw::new(dem_sim::densify::LawSpec {
        young: 72e9,
        poisson: 0.17,
        density: 2200.0,
        onset_pressure: 8e9,
        saturation_pressure: 20e9,
        hardening: vec![[0.0, 8e9], [0.174, 20e9]],
        young_gain: 0.46,
        poisson_gain: 0.56,
    })
    .expect("the paper's law is valid")
}

/// The `k`-th point of three low-discrepancy sequences, each in `[-1/2, 1/2)`.
pub fn wobble(k: usize) -> Vector3<f64> {
    let k = k as f64;
    Vector3::new(
        (k * 0.618_033_988_75).fract() - 0.5,
        (k * 0.414_213_562_37).fract() - 0.5,
        (k * 0.732_050_807_57).fract() - 0.5,
    )
}

/// Moves each centre by up to `shift / 2` (m) and turns each element by up to
/// `turn / 2` (rad), deterministically: a deformed state to evaluate loads in.
pub fn deform(x: &mut [Vector3<f64>], q: &mut [UnitQuaternion<f64>], shift: f64, turn: f64) {
    for (k, (p, o)) in x.iter_mut().zip(q.iter_mut()).enumerate() {
        let w = wobble(k);
        *p += w * shift;
        *o = UnitQuaternion::from_scaled_axis(Vector3::new(w.y, w.x, 0.3) * turn) * *o;
    }
}

/// Gives each element a velocity of up to `speed / 2` (m/s) and a spin of up to
/// `spin / 2` (rad/s) per component, deterministically: a vibrating sample.
pub fn shake(el: &mut Elements, speed: f64, spin: f64) {
    for k in 0..el.len() {
        let w = wobble(k);
        el.velocity[k] = w * speed;
        el.angular_velocity[k] = Vector3::new(w.z, w.x, w.y) * spin;
    }
}
