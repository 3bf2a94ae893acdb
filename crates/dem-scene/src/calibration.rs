//! Calibration data shipped with the code (data/calibration/), compiled in so that
//! the binary carries what it was calibrated with.

use dem_geometry::{BondParams, CoordinationScope, Domain, PackingParams};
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

/// `c` against the boundary fraction `f`: the runs and their line.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeTable {
    #[allow(dead_code)]
    packing: toml::Value,
    /// `[shape, elements, seed, boundary fraction, c, interior c]`, one per run.
    pub runs: Vec<(String, u64, u64, f64, f64, f64)>,
    /// `c = intercept + slope f`, least squares over the runs.
    pub fit: ShapeFit,
    /// The same for the interior elements' own `c`.
    pub interior_fit: ShapeFit,
}

/// The line of a shape correction study.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeFit {
    /// `c` at `f = 0`.
    pub intercept: f64,
    /// `dc / df`.
    pub slope: f64,
    /// The runs' RMS departure from the line.
    pub rms: f64,
}

impl ShapeFit {
    /// The line at boundary fraction `f`.
    pub fn at(&self, f: f64) -> f64 {
        self.intercept + self.slope * f
    }
}

impl ShapeTable {
    /// The smallest and largest boundary fractions measured.
    pub fn range(&self) -> (f64, f64) {
        self.runs.iter().fold((f64::MAX, f64::MIN), |(lo, hi), r| {
            (lo.min(r.3), hi.max(r.3))
        })
    }
}

/// The shipped shape correction study on packings whose coordination is met over
/// `scope`.
pub fn shape_correction_table(scope: CoordinationScope) -> ShapeTable {
    let f: ShapeFile = toml::from_str(SHAPE_CORRECTION_TOML)
        .expect("data/calibration/shape_correction.toml is valid (tested)");
    match scope {
        CoordinationScope::Sample => f.shape_correction.sample,
        CoordinationScope::Interior => f.shape_correction.interior,
    }
}

/// `c` of Eq. 17 for a sample packed with `scope` whose elements are boundary
/// elements in the fraction `boundary_fraction`: the study's line, inside the range
/// of fractions it measured (spheres, cubes and cylinders of 2 000 to 100 000
/// elements: `c` follows the boundary fraction whatever the shape, docs/virial.md).
/// Returns `c` and where it came from, or why not.
pub fn shape_correction_for(
    scope: CoordinationScope,
    boundary_fraction: f64,
) -> Result<(f64, String), String> {
    let t = shape_correction_table(scope);
    let (lo, hi) = t.range();
    if !(boundary_fraction >= lo && boundary_fraction <= hi) {
        return Err(format!(
            "the sample's boundary fraction {boundary_fraction:.4} is outside the {lo:.4} to {hi:.4} that {SHAPE_CORRECTION_FILE} measured ({} scope): give `virial.shape_correction`, measured with `dem calibrate-shape` on an elastic run of this sample (docs/virial.md)",
            scope.name()
        ));
    }
    let c = t.fit.at(boundary_fraction);
    Ok((
        c,
        format!(
            "{SHAPE_CORRECTION_FILE} ({} scope) at boundary fraction {boundary_fraction:.4}: c = {:.4} + {:.4} f (measured over {lo:.3} to {hi:.3}, rms {:.4})",
            scope.name(),
            t.fit.intercept,
            t.fit.slope,
            t.fit.rms
        ),
    ))
}

/// The densification's pressure ratio that loads the interior with the imposed
/// pressure, for a sample packed with `scope` whose elements are boundary elements
/// in the fraction `boundary_fraction` and whose run reads the virial pressure with
/// shape correction `c`: the interior elements read the imposed pressure times their
/// own `c` (the shape correction study's, at that fraction) over `c`, whatever the
/// pressure (docs/densification.md). Returns the ratio and where it came from.
///
/// ```
/// use dem_scene::calibration::{interior_pressure_ratio, shape_correction_for};
/// let scope = dem_sim::geometry::CoordinationScope::Interior;
/// let f = 0.15;
/// let (c, _) = shape_correction_for(scope, f)?;
/// let (ratio, _) = interior_pressure_ratio(scope, f, c)?;
/// // The interior reads less than the whole sample's average, corrected: rho < 1.
/// assert!(ratio.at(1e9) > 0.8 && ratio.at(1e9) < 1.0);
/// # Ok::<(), String>(())
/// ```
pub fn interior_pressure_ratio(
    scope: CoordinationScope,
    boundary_fraction: f64,
    c: f64,
) -> Result<(dem_densify::PressureRatio, String), String> {
    let t = shape_correction_table(scope);
    let f = boundary_fraction;
    let interior = t.interior_fit.at(f);
    let rho = interior / c;
    let ratio = dem_densify::PressureRatio::new(vec![[0.0, rho]])
        .map_err(|e| format!("the interior's pressure ratio {rho}: {e}"))?;
    Ok((
        ratio,
        format!(
            "the interior's, rho = {rho:.4}: the interior elements' c ({interior:.4} at boundary fraction {f:.4}, {SHAPE_CORRECTION_FILE}, {} scope) over the run's ({c:.4})",
            scope.name()
        ),
    ))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RatioFile {
    pressure_ratio: toml::Spanned<RatioTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RatioTable {
    elements: Option<toml::Spanned<u64>>,
    points: toml::Spanned<Vec<toml::Spanned<crate::schema::Exact<f64, 2>>>>,
}

/// A pressure ratio read from a file, and the element count of the sample it
/// was measured on, when the file gives it.
pub struct RatioRead {
    /// The ratio.
    pub ratio: dem_densify::PressureRatio,
    /// `elements`, where the file says it: the sample the ratio is for.
    pub elements: Option<(u64, crate::origin::Origin)>,
}

/// Reads a pressure ratio table (`[pressure_ratio] points = [[P, rho], ...]`,
/// optionally `elements = N`, the sample it was measured on); errors name the
/// file, line and point.
pub fn read_pressure_ratio(text: &str, name: &str) -> Result<RatioRead, crate::error::SceneError> {
    let path = std::path::Path::new(name);
    let f: RatioFile = crate::packing_config::parse_toml(path, text)?;
    let table = f.pressure_ratio.get_ref();
    let elements = table.elements.as_ref().map(|e| {
        (
            *e.get_ref(),
            crate::origin::Origin::in_file(path, text, e.span()),
        )
    });
    let points = &table.points;
    dem_densify::PressureRatio::new(points.get_ref().iter().map(|p| p.get_ref().0).collect())
        .map(|ratio| RatioRead { ratio, elements })
        .map_err(|dem_densify::PressureRatioError { point: k, allowed }| {
            let span = points.get_ref().get(k).map_or(points.span(), |p| p.span());
            crate::error::SceneError::Input(format!(
                "{}: `pressure_ratio.points[{k}]` is not allowed: expected {allowed}",
                crate::origin::Origin::in_file(path, text, span)
            ))
        })
}

/// The packing calibrated: the paper's settings (volume fraction 0.68, chi 0.25,
/// coordination 13.2) in a 10 x 10 x 20 mm box, the coordination met over the
/// interior (docs/calibration.md: the moduli then do not move with the size).
pub fn packing(n: usize, seed: u64) -> (PackingParams, BondParams) {
    let mut p = PackingParams::new(
        Domain::Box {
            lengths: [0.01, 0.01, 0.02],
        },
        n,
    );
    p.seed = seed;
    (
        p,
        BondParams {
            scope: CoordinationScope::Interior,
            ..BondParams::default()
        },
    )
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
        let (p, b) = packing(m.packing.n, m.packing.seeds[0]);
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

    /// The corruptions the refit cannot see are refused, each naming its key.
    #[test]
    fn a_calibration_with_a_number_out_of_range_is_refused() {
        let cases = [
            (
                "coefficients = [-0.022027059768800705,",
                "coefficients = [inf,",
                "young_ratio.coefficients[0]` = inf",
            ),
            (
                "poisson_range = [0.06862083627118698,",
                "poisson_range = [nan,",
                "poisson_range[0]` = NaN",
            ),
            (
                "poisson_range = [0.06862083627118698, 0.2454874180117918]",
                "poisson_range = [0.06862083627118698, 0.2454874180117918, 0.3]",
                "`poisson_range` has 3 values: expected 2",
            ),
            (
                "young_micro = 129000000000.0",
                "young_micro = -129000000000.0",
                "young_micro` = -129000000000",
            ),
            (
                "[[0.2, 1.0, 0.05019238163765108,",
                "[[0.2, 1.5, 0.05019238163765108,",
                "points[0][1] (seed)` = 1.5",
            ),
            (
                "[[0.2, 1.0, 0.05019238163765108,",
                "[[0.2, 4.0, 0.05019238163765108,",
                "one of the packing's seeds [1, 2, 3]",
            ),
            ("chi = 0.25", "chi = nan", "packing.chi` = NaN"),
            (
                "[0.3, 1.0, 0.11810697932499452, 0.23471907193446345]",
                "[0.3, 1.0, 0.11810697932499452, 0.23471907193446345, 7.0]",
                "`points[1]` has 5 values: expected 4",
            ),
        ];
        for (from, to, expected) in cases {
            assert!(MODULI_TOML.contains(from), "{from}");
            let text = MODULI_TOML.replacen(from, to, 1);
            let e = read_moduli_calibration(&text, "edited.toml").unwrap_err();
            assert!(
                e.contains(expected) && e.starts_with("edited.toml: "),
                "{to}: {e}"
            );
        }
    }

    #[test]
    fn the_shipped_shape_correction_is_the_line_through_its_runs() {
        for scope in [CoordinationScope::Sample, CoordinationScope::Interior] {
            let t = shape_correction_table(scope);
            let n = t.runs.len() as f64;
            assert!(n >= 5.0);
            // The line is the least-squares one, and its rms is the runs'.
            for (fit, y) in [
                (t.fit, t.runs.iter().map(|r| r.4).collect::<Vec<_>>()),
                (t.interior_fit, t.runs.iter().map(|r| r.5).collect()),
            ] {
                let f: Vec<f64> = t.runs.iter().map(|r| r.3).collect();
                let (mf, my) = (f.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
                let cov: f64 = f.iter().zip(&y).map(|(f, y)| (f - mf) * (y - my)).sum();
                let var: f64 = f.iter().map(|f| (f - mf).powi(2)).sum();
                assert!((fit.slope - cov / var).abs() < 1e-4, "{scope:?} slope");
                assert!(
                    (fit.intercept - (my - cov / var * mf)).abs() < 1e-4,
                    "{scope:?} intercept"
                );
                let rms = (f
                    .iter()
                    .zip(&y)
                    .map(|(f, y)| (y - fit.at(*f)).powi(2))
                    .sum::<f64>()
                    / n)
                    .sqrt();
                assert!((rms - fit.rms).abs() < 1e-4, "{scope:?} rms {rms}");
            }
            // Every shape measured lies on it within three rms.
            for r in &t.runs {
                let (c, _) = shape_correction_for(scope, r.3).unwrap();
                assert!(
                    (c - r.4).abs() < 3.0 * t.fit.rms.max(1e-4),
                    "{scope:?} {r:?}"
                );
            }
            let (lo, hi) = t.range();
            assert!(shape_correction_for(scope, lo - 1e-3).is_err());
            assert!(shape_correction_for(scope, hi + 1e-3).is_err());
        }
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
pub struct FitRecord {
    /// The polynomial's coefficients, constant first.
    pub coefficients: Vec<f64>,
    /// Its degree.
    pub degree: usize,
    /// The `r_tilde` range it was fitted over.
    pub range: [f64; 2],
    /// RMS residual of the fit.
    pub rms_residual: f64,
    /// Largest residual.
    pub max_residual: f64,
    /// RMS residual of each degree tried (the degree chosen is the first that
    /// stops improving).
    pub rms_by_degree: Vec<f64>,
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
pub struct ModuliRecord {
    /// The code version that made it.
    pub code_version: String,
    /// The command that made it.
    pub command: String,
    /// The test (the uniaxial prism and its reading).
    pub test: String,
    /// `bulk` or `nominal`.
    pub reading: String,
    /// `E_mu` of the sweep (Pa).
    pub young_micro: f64,
    /// `nu_mu` of the sweep.
    pub poisson_micro: f64,
    /// The packing it was made on.
    pub packing: CalibratedPacking,
    /// `E_M / E_mu = h(r_tilde)`; `g = 1 / h`.
    pub young_ratio: FitRecord,
    /// `nu_M = p(r_tilde)`; `f` is its inverse.
    pub poisson: FitRecord,
    /// `[nu_M at r_tilde max, nu_M at r_tilde min]`: the targets it resolves.
    pub poisson_range: [f64; 2],
    /// `E_M(2 E_mu) / (2 E_M(E_mu)) - 1`, largest over seeds.
    pub proportionality_error: f64,
    /// `[r_tilde, seed, E_M / E_mu, nu_M]`.
    pub points: Vec<[f64; 4]>,
    /// What it cost (s).
    pub seconds: f64,
}

/// A moduli calibration file.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModuliFile {
    /// Its one table.
    pub calibration: ModuliRecord,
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

impl ModuliCalibration {
    /// The material whose packed specimen has the macroscopic `young_macro` (Pa)
    /// and `poisson_macro` (Eq. 7 through this calibration): its `E_mu` and
    /// `r_tilde`, the calibration's own `nu_mu` (its relations hold for no other),
    /// `density` (kg/m^3, the continuum's over the volume fraction) and the
    /// default skin ([`dem_sim::SKIN`]). Refused outside the calibrated range.
    pub fn material(
        &self,
        young_macro: f64,
        poisson_macro: f64,
        density: f64,
    ) -> Result<dem_sim::Material, dem_sim::ParameterError> {
        let (r_tilde, young) = self.calibration.resolve(young_macro, poisson_macro)?;
        let m = dem_sim::Material {
            young,
            r_tilde,
            poisson: self.poisson_micro,
            density,
            skin: dem_sim::SKIN,
        };
        m.validate()?;
        Ok(m)
    }
}

/// The fixed-length arrays of a calibration file at their lengths (serde reads
/// the first elements of a longer TOML array and drops the rest).
fn check_lengths(text: &str) -> Result<(), String> {
    let t: toml::Table = toml::from_str(text).map_err(|e| e.message().to_string())?;
    let c = t.get("calibration");
    let get = |path: &[&str]| {
        path.iter()
            .try_fold(c?, |v, k| v.get(k))
            .and_then(|v| v.as_array())
    };
    let fixed = [
        (&["poisson_range"][..], 2, "poisson_range"),
        (&["packing", "lengths"][..], 3, "packing.lengths"),
        (&["young_ratio", "range"][..], 2, "young_ratio.range"),
        (&["poisson", "range"][..], 2, "poisson.range"),
    ];
    for (path, n, key) in fixed {
        if let Some(a) = get(path).filter(|a| a.len() != n) {
            return Err(format!("`{key}` has {} values: expected {n}", a.len()));
        }
    }
    for (k, p) in get(&["points"]).into_iter().flatten().enumerate() {
        if let Some(a) = p.as_array().filter(|a| a.len() != 4) {
            return Err(format!(
                "`points[{k}]` has {} values: expected 4 ([r_tilde, seed, E_M / E_mu, nu_M])",
                a.len()
            ));
        }
    }
    Ok(())
}

/// Every number of a calibration file finite and in its range, every point a
/// sample of the packing: what the refit below cannot see (an infinite
/// coefficient compares equal to itself within any relative tolerance, a NaN bound
/// is never out of range).
fn check_record(r: &ModuliRecord) -> Result<(), String> {
    let bad = |key: &str, v: f64, allowed: &str| {
        Err(format!("`{key}` = {v} is not allowed: expected {allowed}"))
    };
    let positive = |key: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            bad(key, v, "a finite number > 0")
        }
    };
    let at_least_0 = |key: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            bad(key, v, "a finite number >= 0")
        }
    };
    let ratio = |key: &str, v: f64| {
        if v.is_finite() && v > -1.0 && v < 0.5 {
            Ok(())
        } else {
            bad(key, v, "a Poisson's ratio in (-1, 0.5)")
        }
    };
    positive("young_micro", r.young_micro)?;
    ratio("poisson_micro", r.poisson_micro)?;
    let p = &r.packing;
    if p.shape != "box" {
        return Err(format!(
            "`packing.shape` = {:?} is not allowed: expected \"box\" (the uniaxial test's prism)",
            p.shape
        ));
    }
    for (k, &l) in p.lengths.iter().enumerate() {
        positive(&format!("packing.lengths[{k}]"), l)?;
    }
    if p.n < 2 {
        return Err(format!(
            "`packing.n` = {} is not allowed: expected at least 2 elements",
            p.n
        ));
    }
    at_least_0("packing.chi", p.chi)?;
    positive("packing.volume_fraction", p.volume_fraction)?;
    positive("packing.coordination", p.coordination)?;
    positive("packing.force_tolerance", p.force_tolerance)?;
    if dem_geometry::CoordinationScope::from_name(&p.coordination_scope).is_none() {
        return Err(format!(
            "`packing.coordination_scope` = {:?} is not allowed: expected one of {:?}",
            p.coordination_scope,
            dem_geometry::CoordinationScope::NAMES
        ));
    }
    if p.seeds.is_empty() {
        return Err("`packing.seeds` is empty: expected the seed of each sample".into());
    }
    for (name, fit) in [("young_ratio", &r.young_ratio), ("poisson", &r.poisson)] {
        for (k, &c) in fit.coefficients.iter().enumerate() {
            if !c.is_finite() {
                return bad(&format!("{name}.coefficients[{k}]"), c, "a finite number");
            }
        }
        for (k, &x) in fit.range.iter().enumerate() {
            positive(&format!("{name}.range[{k}]"), x)?;
        }
        at_least_0(&format!("{name}.rms_residual"), fit.rms_residual)?;
        at_least_0(&format!("{name}.max_residual"), fit.max_residual)?;
        for (k, &x) in fit.rms_by_degree.iter().enumerate() {
            at_least_0(&format!("{name}.rms_by_degree[{k}]"), x)?;
        }
    }
    for (k, &x) in r.poisson_range.iter().enumerate() {
        ratio(&format!("poisson_range[{k}]"), x)?;
    }
    at_least_0("proportionality_error", r.proportionality_error)?;
    at_least_0("seconds", r.seconds)?;
    for (k, &[r_tilde, seed, young_ratio, poisson]) in r.points.iter().enumerate() {
        positive(&format!("points[{k}][0] (r_tilde)"), r_tilde)?;
        let integral = seed.fract() == 0.0 && (0.0..=9.007_199_254_740_992e15).contains(&seed);
        if !(integral && p.seeds.contains(&(seed as u64))) {
            return bad(
                &format!("points[{k}][1] (seed)"),
                seed,
                &format!("one of the packing's seeds {:?}", p.seeds),
            );
        }
        positive(&format!("points[{k}][2] (E_M / E_mu)"), young_ratio)?;
        ratio(&format!("points[{k}][3] (nu_M)"), poisson)?;
    }
    Ok(())
}

/// Reads a calibration file's text (`origin` names it in errors). The relations are
/// fitted again from the points and must give the file's coefficients: a file whose
/// points or coefficients were edited, or cut short, is refused as corrupt.
/// Every number must be finite and in its range, every point's seed one of the
/// packing's.
pub fn read_moduli_calibration(text: &str, origin: &str) -> Result<ModuliCalibration, String> {
    let f: ModuliFile = toml::from_str(text).map_err(|e| {
        format!(
            "{origin}: not a calibration file of `dem calibrate`: {}",
            e.message()
        )
    })?;
    let r = f.calibration;
    let corrupt = |why: String| format!("{origin}: corrupt calibration: {why}");
    check_lengths(text).map_err(corrupt)?;
    check_record(&r).map_err(corrupt)?;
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
    let c = dem_sim::calibration::Calibration::fit(points).map_err(|e| corrupt(e.0))?;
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
