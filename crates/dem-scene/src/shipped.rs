//! The data the code ships and was measured with, compiled in (the binary carries
//! what it was calibrated with), as library values. Each is also readable from a
//! user's file: [`law::read_law`](crate::law::read_law),
//! [`calibration::read_moduli_calibration`](crate::calibration::read_moduli_calibration).

use dem_densify::ReferenceLaw;
use dem_sim::Material;

pub use crate::calibration::{
    MODULI_FILE, SHAPE_CORRECTION_FILE, ShapeFit, ShapeTable, shape_correction_for,
    shape_correction_table,
};

/// The silica law's material file (Jebahi et al. 2017, section 4).
pub const SILICA_LAW_FILE: &str = "data/materials/silica.toml";
/// Its text.
pub const SILICA_LAW_TOML: &str = include_str!("../../../data/materials/silica.toml");

/// The densification law of silica glass (`data/materials/silica.toml`), checked.
///
/// ```
/// let law = dem_scene::shipped::silica_law();
/// // A cycle to 25 GPa, beyond saturation, leaves the saturated change.
/// assert_eq!(law.permanent_strain_after_cycle(25e9), law.max_permanent_strain());
/// ```
pub fn silica_law() -> ReferenceLaw {
    crate::law::parse_law(std::path::Path::new(SILICA_LAW_FILE), SILICA_LAW_TOML)
        .expect("data/materials/silica.toml is valid (tested)")
}

/// The shipped moduli calibration (`dem calibrate`, docs/calibration.md).
pub fn moduli_calibration() -> crate::calibration::ModuliCalibration {
    crate::calibration::default_moduli_calibration()
}

/// Silica glass as `dem run` builds it from the main job's `[material]`: Table I's
/// macroscopic targets (`E_M` 72 GPa, `nu_M` 0.17) through the shipped moduli
/// calibration (Eq. 7), the calibration's `nu_mu`, the element density 2200 / 0.68
/// kg/m^3 and the default skin. (`Material::TABLE_I` is the paper's own bond
/// parameters, calibrated on another packing.)
///
/// ```
/// let m = dem_scene::shipped::silica();
/// assert!(m.young > 72e9 && m.r_tilde > 0.5 && m.r_tilde < 0.7);
/// assert_eq!(m.poisson, dem_scene::shipped::moduli_calibration().poisson_micro);
/// ```
pub fn silica() -> Material {
    moduli_calibration()
        .material(72e9, 0.17, 2200.0 / 0.68)
        .expect("Table I's silica is inside the shipped calibration (tested)")
}
