//! The material of the beams and elements, and the check every parameter passes.

/// A parameter outside what it may be: which, its value, and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{name}` = {value} is not allowed: expected {allowed}")]
pub struct ParameterError {
    /// The parameter's name as the library spells it (`young`, `r_tilde`,
    /// `pressure[2]`, ...).
    pub name: String,
    /// The value given, as written by `Display`.
    pub value: String,
    /// What is allowed, in words.
    pub allowed: String,
}

impl ParameterError {
    pub(crate) fn new(
        name: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        ParameterError {
            name: name.into(),
            value: short_number(value.to_string()),
            allowed: allowed.into(),
        }
    }
}

/// A value as a message shows it: `Display` writes 1e-300 with 300 zeros, so a
/// number longer than 16 characters goes out in exponent form.
pub fn short_number(value: String) -> String {
    match value.parse::<f64>() {
        Ok(x) if value.len() > 16 => format!("{x:e}"),
        _ => value,
    }
}

/// The cohesive beams' material (docs/model.md, "Cohesive beams") and the
/// elements' density.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Microscopic Young's modulus `E_mu` (Pa).
    pub young: f64,
    /// Beam radius over the mean radius of its two elements, `r_tilde`.
    pub r_tilde: f64,
    /// Microscopic Poisson's ratio `nu_mu` (sets `G_mu = E_mu / (2 (1 + nu_mu))`).
    pub poisson: f64,
    /// Element density (kg/m^3): the continuum's density over the volume fraction,
    /// so that the sample carries the continuum's mass.
    pub density: f64,
    /// The skin: the modulus factor of the bonds joining two surface elements (the
    /// layer the specimen's outer surface touches, [`Sample::surface_elements`]).
    /// A specimen's outer half diameter has no bonds of its own: the elements'
    /// centres lie a radius inside the skin, so the material there is carried by
    /// the surface layer's bonds or by nothing. [`SKIN`] by default (measured,
    /// docs/calibration.md); 1 leaves the skin as packed.
    ///
    /// [`Sample::surface_elements`]: crate::Sample::surface_elements
    pub skin: f64,
}

/// The default [`Material::skin`]: with it, the nominal `E_M` of packed boxes and
/// cylinders in tension is their bulk `E_M` within 1.5 % (5 000 to 40 000
/// elements, `r_tilde` 0.3 to 0.9; it was 5 to 8 % below), and a sphere under
/// pressure loads its interior with the imposed pressure within 1 % (it was 4 to
/// 7 % above): docs/calibration.md.
pub const SKIN: f64 = 1.5;

impl Material {
    /// The bond parameters of Table I of Jebahi et al. (2017): `E_mu` 129 GPa and
    /// `r_tilde` 0.6 (the paper's calibration, for volume fraction 0.68,
    /// coordination 13.2, chi 0.25), `nu_mu` 0.3, element density 2200 / 0.68
    /// kg/m^3. Not what `dem run` gives silica: on this code's packings the same
    /// targets take other parameters, the shipped calibration's
    /// (`dem_scene::shipped::silica()`, docs/calibration.md). A reference point
    /// for tests and studies of the paper's numbers.
    pub const TABLE_I: Material = Material {
        young: 129e9,
        r_tilde: 0.6,
        poisson: 0.3,
        density: 2200.0 / 0.68,
        skin: SKIN,
    };

    /// Checks every parameter: `E_mu > 0`, `0 < r_tilde <= 1`, `-1 < nu_mu < 0.5`,
    /// density `> 0`, `0 < skin <= 10`, all finite.
    pub fn validate(&self) -> Result<(), ParameterError> {
        let positive = |name: &'static str, v: f64, allowed| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ParameterError::new(name, v, allowed))
            }
        };
        positive("young", self.young, "a Young's modulus E_mu > 0 (Pa)")?;
        positive("density", self.density, "a density > 0 (kg/m^3)")?;
        if !(self.r_tilde > 0.0 && self.r_tilde <= 1.0) {
            return Err(ParameterError::new(
                "r_tilde",
                self.r_tilde,
                "0 < r_tilde <= 1 (beam radius over mean element radius)",
            ));
        }
        if !(self.poisson > -1.0 && self.poisson < 0.5) {
            return Err(ParameterError::new(
                "poisson",
                self.poisson,
                "-1 < nu_mu < 0.5",
            ));
        }
        if !(self.skin > 0.0 && self.skin <= 10.0) {
            return Err(ParameterError::new(
                "skin",
                self.skin,
                "0 < skin <= 10 (the modulus factor of the bonds between surface elements; 1: none)",
            ));
        }
        Ok(())
    }
}
