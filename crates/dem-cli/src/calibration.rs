//! Calibration data shipped with the code (data/calibration/), compiled in so that
//! the binary carries what it was calibrated with.

use dem_geometry::CoordinationScope;
use serde::{Deserialize, Serialize};

/// The shape correction study (`bench/shape_study.sh`, docs/virial.md).
pub const SHAPE_CORRECTION_FILE: &str = "data/calibration/shape_correction.toml";
const SHAPE_CORRECTION_TOML: &str = include_str!("../../../data/calibration/shape_correction.toml");

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ShapeFile {
    shape_correction: ShapeTables,
}

/// One study per coordination scope (the packings differ at the surface).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ShapeTables {
    sample: ShapeTable,
    interior: ShapeTable,
}

#[derive(Deserialize)]
struct ShapeTable {
    /// `[elements, c]`, ascending in elements: the mean over seeds.
    table: Vec<[f64; 2]>,
}

/// The `(elements, c)` rows of the shipped shape correction study on packings
/// whose coordination is met over `scope`.
pub fn shape_correction_table(scope: CoordinationScope) -> Vec<[f64; 2]> {
    let f: ShapeFile = toml::from_str(SHAPE_CORRECTION_TOML)
        .expect("data/calibration/shape_correction.toml is valid (tested)");
    match scope {
        CoordinationScope::Sample => f.shape_correction.sample.table,
        CoordinationScope::Interior => f.shape_correction.interior.table,
    }
}

/// `c` of Eq. 17 for a sample of `n` elements packed with `scope`: interpolated
/// linearly in `log n` between the study's rows, held beyond its ends. Returns `c`
/// and a description of where it came from.
pub fn shape_correction_for(scope: CoordinationScope, n: usize) -> (f64, String) {
    let t = shape_correction_table(scope);
    let x = (n.max(1) as f64).ln();
    let c = if x <= t[0][0].ln() {
        t[0][1]
    } else if x >= t[t.len() - 1][0].ln() {
        t[t.len() - 1][1]
    } else {
        let k = t
            .windows(2)
            .position(|w| x <= w[1][0].ln())
            .expect("inside");
        let ([n0, c0], [n1, c1]) = (t[k], t[k + 1]);
        c0 + (c1 - c0) * (x - n0.ln()) / (n1.ln() - n0.ln())
    };
    (
        c,
        format!(
            "{SHAPE_CORRECTION_FILE} ({} scope) at {n} elements (study over {} to {} elements)",
            scope.name(),
            t[0][0],
            t[t.len() - 1][0]
        ),
    )
}

/// The pressure ratio of the densification stage (docs/densification.md).
pub const PRESSURE_RATIO_FILE: &str = "data/calibration/pressure_ratio.toml";
const PRESSURE_RATIO_TOML: &str = include_str!("../../../data/calibration/pressure_ratio.toml");

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RatioFile {
    pressure_ratio: toml::Spanned<RatioTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RatioTable {
    #[allow(dead_code)]
    packing: Option<toml::Value>,
    #[allow(dead_code)]
    elements: Option<u64>,
    points: toml::Spanned<Vec<toml::Spanned<crate::scene::schema::Exact<f64, 2>>>>,
}

/// Reads a pressure ratio table (`[pressure_ratio] points = [[P, rho], ...]`);
/// errors name the file, line and point.
pub fn read_pressure_ratio(
    text: &str,
    name: &str,
) -> Result<dem_densify::PressureRatio, crate::error::CliError> {
    let path = std::path::Path::new(name);
    let f: RatioFile = crate::packing_config::parse_toml(path, text)?;
    let points = &f.pressure_ratio.get_ref().points;
    dem_densify::PressureRatio::new(points.get_ref().iter().map(|p| p.get_ref().0).collect())
        .map_err(|(k, allowed)| {
            let span = points.get_ref().get(k).map_or(points.span(), |p| p.span());
            crate::error::CliError::Input(format!(
                "{}: `pressure_ratio.points[{k}]` is not allowed: expected {allowed}",
                crate::origin::Origin::in_file(path, text, span)
            ))
        })
}

/// The shipped pressure ratio.
pub fn default_pressure_ratio() -> dem_densify::PressureRatio {
    read_pressure_ratio(PRESSURE_RATIO_TOML, PRESSURE_RATIO_FILE)
        .expect("data/calibration/pressure_ratio.toml is valid (tested)")
}

/// The shipped moduli calibration (`dem calibrate`, docs/calibration.md).
pub const MODULI_FILE: &str = "data/calibration/default.toml";
const MODULI_TOML: &str = include_str!("../../../data/calibration/default.toml");

/// The shipped moduli calibration, read and checked.
pub fn default_moduli_calibration() -> ModuliCalibration {
    read_moduli_calibration(MODULI_TOML, MODULI_FILE)
        .expect("data/calibration/default.toml is valid (tested)")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_moduli_calibration_is_the_fit_of_its_points_on_the_default_packing() {
        let m = default_moduli_calibration();
        let (p, b) = crate::calibrate_moduli::packing(m.packing.n, m.packing.seeds[0]);
        assert_eq!(m.packing.coordination_scope, b.scope.name());
        assert_eq!(m.packing.coordination, b.coordination);
        assert_eq!(m.packing.volume_fraction, p.volume_fraction);
        assert_eq!(m.packing.chi, p.chi);
        assert!(m.proportionality_error < 1e-12);
        assert_eq!(m.command, "dem calibrate -o data/calibration/default.toml");
        // Table I's macroscopic silica resolves inside the calibrated range.
        let (r_tilde, young) = m.calibration.resolve(72e9, 0.17).unwrap();
        assert!(r_tilde > 0.2 && r_tilde < 1.0 && young > 72e9);
        assert!(
            m.calibration.resolve(72e9, 0.265).is_err(),
            "densified silica's nu_M is out of reach"
        );
    }

    #[test]
    fn the_shipped_tables_are_valid_and_interpolate_between_their_rows() {
        for scope in [CoordinationScope::Sample, CoordinationScope::Interior] {
            let t = shape_correction_table(scope);
            assert!(!t.is_empty());
            assert!(
                t.windows(2).all(|w| w[0][0] < w[1][0]),
                "ascending element counts"
            );
            assert!(t.iter().all(|r| r[1] > 0.0 && r[1].is_finite()));
            for r in &t {
                let (c, _) = shape_correction_for(scope, r[0] as usize);
                assert!((c - r[1]).abs() < 1e-12);
            }
            let (lo, _) = shape_correction_for(scope, 1);
            assert_eq!(lo, t[0][1]);
            let (hi, _) = shape_correction_for(scope, 100_000_000);
            assert_eq!(hi, t[t.len() - 1][1]);
        }
        // Surface elements keep fewer bonds on interior-scope packings, so the
        // specimen reads a larger pressure at every size (docs/virial.md).
        let (s, i) = (
            shape_correction_table(CoordinationScope::Sample),
            shape_correction_table(CoordinationScope::Interior),
        );
        assert!(s.iter().zip(&i).all(|(s, i)| s[0] == i[0] && i[1] > s[1]));
    }
}

/// The packing a moduli calibration was made on: a scene using it must match.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibratedPacking {
    /// `box` (the uniaxial test's prism).
    pub shape: String,
    /// Box edges (m).
    pub lengths: [f64; 3],
    /// Elements per sample.
    pub n: usize,
    /// Radius polydispersity.
    pub chi: f64,
    /// Volume fraction.
    pub volume_fraction: f64,
    /// Mean coordination.
    pub coordination: f64,
    /// Over which elements.
    pub coordination_scope: String,
    /// Compaction tolerance.
    pub force_tolerance: f64,
    /// One sample per seed.
    pub seeds: Vec<u64>,
}

/// One fitted polynomial as the calibration file holds it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FitRecord {
    coefficients: Vec<f64>,
    degree: usize,
    range: [f64; 2],
    rms_residual: f64,
    max_residual: f64,
    rms_by_degree: Vec<f64>,
}

impl From<&dem_sim::calibration::Fit> for FitRecord {
    fn from(f: &dem_sim::calibration::Fit) -> Self {
        FitRecord {
            coefficients: f.polynomial.coefficients.clone(),
            degree: f.polynomial.coefficients.len() - 1,
            range: [f.range.0, f.range.1],
            rms_residual: f.rms_residual,
            max_residual: f.max_residual,
            rms_by_degree: f.rms_by_degree.clone(),
        }
    }
}

/// The `[calibration]` table of a moduli calibration file: what `dem calibrate`
/// writes and [`read_moduli_calibration`] reads, one schema for both.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ModuliRecord {
    pub(crate) code_version: String,
    pub(crate) command: String,
    pub(crate) test: String,
    pub(crate) reading: String,
    pub(crate) young_micro: f64,
    pub(crate) poisson_micro: f64,
    pub(crate) packing: CalibratedPacking,
    /// `E_M / E_mu = h(r_tilde)`; `g = 1 / h`.
    pub(crate) young_ratio: FitRecord,
    /// `nu_M = p(r_tilde)`; `f` is its inverse.
    pub(crate) poisson: FitRecord,
    /// `[nu_M at r_tilde max, nu_M at r_tilde min]`: the targets it resolves.
    pub(crate) poisson_range: [f64; 2],
    /// `E_M(2 E_mu) / (2 E_M(E_mu)) - 1`, largest over seeds.
    pub(crate) proportionality_error: f64,
    /// `[r_tilde, seed, E_M / E_mu, nu_M]`.
    pub(crate) points: Vec<[f64; 4]>,
    pub(crate) seconds: f64,
}

/// A moduli calibration file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ModuliFile {
    pub(crate) calibration: ModuliRecord,
}

/// A moduli calibration file (`dem calibrate`), read and checked.
#[derive(Clone, Debug)]
pub struct ModuliCalibration {
    /// The relations, refitted from the file's points.
    pub calibration: dem_sim::calibration::Calibration,
    /// The packing it holds for.
    pub packing: CalibratedPacking,
    /// `nu_mu` of the sweep (the beams' own Poisson's ratio).
    pub poisson_micro: f64,
    /// `E_mu` of the sweep (Pa).
    pub young_micro: f64,
    /// The test and its reading.
    pub test: String,
    /// `bulk` or `nominal`.
    pub reading: String,
    /// Largest departure from `E_M` proportional to `E_mu`.
    pub proportionality_error: f64,
    /// What the calibration cost (s).
    pub seconds: f64,
    /// The command that made it.
    pub command: String,
    /// The code version that made it.
    pub code_version: String,
}

/// Reads a calibration file's text (`origin` names it in errors). The relations are
/// fitted again from the points and must give the file's coefficients: a file whose
/// points or coefficients were edited, or cut short, is refused as corrupt.
pub fn read_moduli_calibration(text: &str, origin: &str) -> Result<ModuliCalibration, String> {
    let f: ModuliFile = toml::from_str(text).map_err(|e| {
        format!(
            "{origin}: not a calibration file of `dem calibrate`: {}",
            e.message()
        )
    })?;
    let r = f.calibration;
    let corrupt = |why: String| format!("{origin}: corrupt calibration: {why}");
    let points: Vec<dem_sim::calibration::CalibrationPoint> = r
        .points
        .iter()
        .map(
            |&[r_tilde, seed, young_ratio, poisson]| dem_sim::calibration::CalibrationPoint {
                r_tilde,
                seed: seed as u64,
                young_ratio,
                poisson,
            },
        )
        .collect();
    let c = dem_sim::calibration::Calibration::fit(points).map_err(corrupt)?;
    for (name, stored, fitted) in [
        ("young_ratio", &r.young_ratio, &c.young),
        ("poisson", &r.poisson, &c.poisson),
    ] {
        let same = stored.coefficients.len() == fitted.polynomial.coefficients.len()
            && stored.degree + 1 == stored.coefficients.len()
            && stored
                .coefficients
                .iter()
                .zip(&fitted.polynomial.coefficients)
                .all(|(a, b)| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300));
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-300);
        let same = same
            && close(stored.range[0], fitted.range.0)
            && close(stored.range[1], fitted.range.1)
            && close(stored.rms_residual, fitted.rms_residual)
            && close(stored.max_residual, fitted.max_residual)
            && stored.rms_by_degree.len() == fitted.rms_by_degree.len();
        if !same {
            return Err(corrupt(format!(
                "the `{name}` fit is not the fit of the points (refitted: coefficients {:?}, range {:?})",
                fitted.polynomial.coefficients, fitted.range
            )));
        }
    }
    let (lo, hi) = c.poisson_range();
    if (r.poisson_range[0] - lo).abs() > 1e-9 || (r.poisson_range[1] - hi).abs() > 1e-9 {
        return Err(corrupt(format!(
            "`poisson_range` = {:?} is not that of the fit ({lo}, {hi})",
            r.poisson_range
        )));
    }
    Ok(ModuliCalibration {
        calibration: c,
        packing: r.packing,
        poisson_micro: r.poisson_micro,
        young_micro: r.young_micro,
        test: r.test,
        reading: r.reading,
        proportionality_error: r.proportionality_error,
        seconds: r.seconds,
        command: r.command,
        code_version: r.code_version,
    })
}
