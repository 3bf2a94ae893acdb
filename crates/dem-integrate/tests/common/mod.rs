//! A bonded silica sample and its beam force field, for the integration tests
//! (built with `dem-fixtures`, the one way every crate's tests build them).
#![allow(dead_code)]

pub use dem_fixtures::shake;
use dem_geometry::BondParams;
use dem_integrate::Elements;
pub use dem_sim::BeamField;
use dem_sim::{Material, Sample};

/// A silica sphere of `n` elements (Table I: E_mu 129 GPa, r_tilde 0.6, nu 0.3,
/// element density 2200 / 0.68), at rest, with its beams.
pub fn silica_sample(n: usize, diameter: f64) -> (Elements, BeamField) {
    silica_sample_chi(n, diameter, 0.25)
}

/// The same with polydispersity `chi`.
pub fn silica_sample_chi(n: usize, diameter: f64, chi: f64) -> (Elements, BeamField) {
    let mut p = dem_fixtures::packing(n, diameter);
    p.chi = chi;
    let s = Sample::pack(&p, &BondParams::default()).unwrap();
    let m = Material::TABLE_I;
    let el = Elements::spheres(s.positions(), s.radii(), m.density);
    let field = BeamField::new(s.beams(&m).unwrap(), n, false);
    (el, field)
}
