//! Scenes: the TOML that describes a run, checked and resolved into a [`Plan`].
//!
//! Every table denies unknown keys; every value keeps its place in the file so that
//! an error says file:line:column, the key's path, and what is allowed. The layout
//! and every key are in docs/scenes.md.

use std::path::{Path, PathBuf};

use dem_bonds::RotationMeasure;
use dem_geometry::{BondParams, PackingParams};
use dem_integrate::{Damping, RotationScheme};
use serde::Deserialize;
use toml::Spanned;

use crate::error::CliError;
use crate::origin::Origin;
use crate::packing_config::{PackingFlags, PackingTable, ResolvedPacking, parse_toml, read_text};

/// A scene file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub domain: Spanned<DomainTable>,
    pub material: Spanned<MaterialTable>,
    #[serde(default)]
    pub loading: LoadingTable,
    pub solver: Spanned<SolverTable>,
    #[serde(default)]
    pub output: OutputTable,
    /// The virial stress stage (Eq. 12-17).
    pub virial: Option<Spanned<VirialTable>>,
    /// Tables of stages not built yet: named so that the error says so.
    pub densification: Option<Spanned<toml::Value>>,
    pub calibration: Option<Spanned<toml::Value>>,
}

/// Where the elements come from: exactly one of the three.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainTable {
    /// Generate, as `dem pack` does (same keys as its `[packing]` table).
    pub packing: Option<Spanned<PackingTable>>,
    /// Load a `dem pack` output (relative to the scene file).
    pub file: Option<Spanned<String>>,
    /// List the elements; bonds are then listed too.
    pub elements: Option<Spanned<Vec<ElementEntry>>>,
    pub bonds: Option<Spanned<Vec<[i64; 2]>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElementEntry {
    pub position: [f64; 3],
    pub radius: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialTable {
    /// Microscopic Young's modulus `E_mu` (Pa).
    pub young: Spanned<f64>,
    /// Beam radius ratio `r_tilde`.
    pub r_tilde: Spanned<f64>,
    /// Microscopic Poisson's ratio `nu_mu`.
    pub poisson: Spanned<f64>,
    /// Element density (kg/m^3).
    pub density: Spanned<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadingTable {
    /// Hydrostatic pressure schedule: `[time (s), pressure (Pa)]` points,
    /// piecewise linear, held after the last one.
    pub pressure: Option<Spanned<Vec<[f64; 2]>>>,
    #[serde(default)]
    pub conditions: Vec<Spanned<ConditionTable>>,
}

/// One boundary condition: a set and exactly one of what to impose.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConditionTable {
    pub elements: Spanned<SetTable>,
    pub fixed: Option<Spanned<bool>>,
    pub velocity: Option<Spanned<[f64; 3]>>,
    pub angular_velocity: Option<Spanned<[f64; 3]>>,
    pub force: Option<Spanned<[f64; 3]>>,
    pub torque: Option<Spanned<[f64; 3]>>,
}

/// An element set: exactly one selector.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetTable {
    pub ids: Option<Vec<i64>>,
    pub boundary: Option<bool>,
    pub all: Option<bool>,
    pub half_space: Option<HalfSpace>,
    #[serde(rename = "box")]
    pub in_box: Option<BoxRegion>,
    pub shell: Option<Shell>,
}

/// Centres with `(x - point) . normal >= 0`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalfSpace {
    pub point: [f64; 3],
    pub normal: [f64; 3],
}

/// Centres inside the axis-aligned box.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxRegion {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// Centres at a distance in `[inner, outer]` from `center`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shell {
    pub center: [f64; 3],
    pub inner: f64,
    pub outer: f64,
}

/// `[virial]`: per-element virial stress, and the specimen and boundary numerical
/// pressures in the series.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirialTable {
    /// Effective volume: "constant" (Eq. 13), "variable" (Eq. 14),
    /// "boundary_corrected" (Eq. 15), "shape_corrected" (Eq. 17, default).
    pub volume: Option<Spanned<String>>,
    /// `c` of Eq. 17; default: the shipped calibration (data/calibration/).
    pub shape_correction: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverTable {
    /// Simulated time (s); or `steps`.
    pub duration: Option<Spanned<f64>>,
    pub steps: Option<Spanned<i64>>,
    /// Time step (s); or `safety`, the fraction of the stable estimate.
    pub dt: Option<Spanned<f64>>,
    pub safety: Option<Spanned<f64>>,
    /// Run a `dt` above the stable estimate anyway (the run says so).
    pub force_dt: Option<Spanned<bool>>,
    pub rotation: Option<Spanned<String>>,
    pub measure: Option<Spanned<String>>,
    pub damping: Option<Spanned<String>>,
    /// Local non-viscous damping coefficient in [0, 1).
    pub damping_coefficient: Option<Spanned<f64>>,
    /// Viscous damping rate (1/s).
    pub damping_rate: Option<Spanned<f64>>,
    pub threads: Option<Spanned<i64>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputTable {
    /// Output HDF5 file (relative to the current directory).
    pub file: Option<Spanned<String>>,
    /// Per-element frames: how many over the run, or every how many steps.
    pub frames: Option<Spanned<i64>>,
    pub frame_every: Option<Spanned<i64>>,
    /// Scalar series: every how many steps.
    pub series_every: Option<Spanned<i64>>,
    /// Per-element fields of each frame.
    pub fields: Option<Spanned<Vec<String>>>,
    /// Checkpoint (restart state) every how many steps.
    pub checkpoint_every: Option<Spanned<i64>>,
}

/// Per-element fields a frame can hold (the run file's).
pub use dem_io::FrameField as Field;

/// Where the elements come from, resolved.
#[derive(Debug, Clone)]
pub enum DomainSource {
    Packing {
        params: PackingParams,
        bonds: BondParams,
        resolved: Box<ResolvedPacking>,
    },
    File(PathBuf),
    Explicit {
        positions: Vec<[f64; 3]>,
        radii: Vec<f64>,
        pairs: Vec<[u32; 2]>,
    },
}

pub use dem_sim::Material;

/// A piecewise-linear pressure schedule (time s, pressure Pa), held after the end.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub points: Vec<[f64; 2]>,
    /// Where `loading.pressure` was written.
    pub origin: Origin,
}

impl Schedule {
    pub fn at(&self, t: f64) -> f64 {
        let p = &self.points;
        if t <= p[0][0] {
            return p[0][1];
        }
        for w in p.windows(2) {
            let ([t0, p0], [t1, p1]) = (w[0], w[1]);
            if t <= t1 {
                return if t1 > t0 {
                    p0 + (p1 - p0) * (t - t0) / (t1 - t0)
                } else {
                    p1
                };
            }
        }
        p[p.len() - 1][1]
    }
}

/// An element selector, resolved against the domain at build time.
#[derive(Debug, Clone)]
pub enum Selector {
    Ids(Vec<u32>),
    Boundary,
    All,
    HalfSpace(HalfSpace),
    Box(BoxRegion),
    Shell(Shell),
}

/// What a condition imposes (the integrator's vocabulary).
#[derive(Debug, Clone)]
pub struct ConditionPlan {
    pub selector: Selector,
    pub kind: dem_integrate::ConditionKind,
    /// `loading.conditions[k]` and where it was written.
    pub key: String,
    pub origin: Origin,
}

/// How the time step is chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeStep {
    /// This `dt`, checked against the stable estimate.
    Given(f64),
    /// `safety x` the stable estimate.
    Safety(f64),
}

/// When the run ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    Duration(f64),
    Steps(u64),
}

#[derive(Debug, Clone)]
pub struct SolverPlan {
    pub time_step: TimeStep,
    pub time_step_origin: Origin,
    pub force_dt: bool,
    pub rotation: RotationScheme,
    pub measure: RotationMeasure,
    pub damping: Damping,
    pub end: End,
    pub threads: Option<usize>,
}

/// Output cadence: how many frames, or every how many steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cadence {
    Count(u64),
    Every(u64),
}

impl Cadence {
    /// Steps between outputs for a run of `steps` steps (at least 1).
    pub fn every(self, steps: u64) -> u64 {
        match self {
            Cadence::Every(k) => k,
            Cadence::Count(n) => steps.div_ceil(n.max(1)).max(1),
        }
    }
}

/// The virial stage, resolved.
#[derive(Debug, Clone)]
pub struct VirialPlan {
    pub volume: dem_virial::EffectiveVolume,
    /// `c` given in the scene and where; `None`: the shipped calibration at the
    /// sample's element count.
    pub shape_correction: Option<(f64, Origin)>,
}

#[derive(Debug, Clone)]
pub struct OutputPlan {
    pub file: PathBuf,
    pub frames: Cadence,
    pub series: Cadence,
    pub checkpoint: Option<u64>,
    pub fields: Vec<Field>,
}

/// A scene, checked and resolved: everything needed to build and run it.
#[derive(Debug, Clone)]
pub struct Plan {
    pub path: PathBuf,
    pub text: String,
    pub domain: DomainSource,
    pub material: Material,
    pub pressure: Option<Schedule>,
    pub conditions: Vec<ConditionPlan>,
    pub solver: SolverPlan,
    pub virial: Option<VirialPlan>,
    pub output: OutputPlan,
}

/// Reads and resolves a scene file. `output` overrides `output.file`.
pub fn load(path: &Path, output: Option<&Path>) -> Result<Plan, CliError> {
    let text = read_text(path)?;
    let file: SceneFile = parse_toml(path, &text)?;
    resolve(path, &text, file, output)
}

struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Ctx<'_> {
    fn at(&self, span: std::ops::Range<usize>) -> Origin {
        Origin::in_file(self.path, self.text, span)
    }

    fn bad<T>(
        &self,
        span: std::ops::Range<usize>,
        key: &str,
        value: impl std::fmt::Display,
        allowed: &str,
    ) -> Result<T, CliError> {
        Err(CliError::Input(format!(
            "{}: `{key}` = {value} is not allowed: expected {allowed}",
            self.at(span)
        )))
    }

    fn positive(&self, v: &Spanned<f64>, key: &str, what: &str) -> Result<f64, CliError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            self.bad(v.span(), key, x, &format!("{what} > 0"))
        }
    }

    fn count(&self, v: &Spanned<i64>, key: &str, what: &str) -> Result<u64, CliError> {
        let x = *v.get_ref();
        if x >= 1 {
            Ok(x as u64)
        } else {
            self.bad(v.span(), key, x, &format!("{what} >= 1"))
        }
    }

    fn choice<T: Copy>(
        &self,
        v: &Spanned<String>,
        key: &str,
        options: &[(&str, T)],
    ) -> Result<T, CliError> {
        match options.iter().find(|(name, _)| *name == v.get_ref()) {
            Some((_, t)) => Ok(*t),
            None => {
                let names: Vec<String> = options.iter().map(|(n, _)| format!("\"{n}\"")).collect();
                self.bad(
                    v.span(),
                    key,
                    format!("\"{}\"", v.get_ref()),
                    &format!("one of {}", names.join(", ")),
                )
            }
        }
    }
}

fn resolve(
    path: &Path,
    text: &str,
    file: SceneFile,
    output: Option<&Path>,
) -> Result<Plan, CliError> {
    let cx = Ctx { path, text };
    for (name, table) in [
        ("densification", &file.densification),
        ("calibration", &file.calibration),
    ] {
        if let Some(t) = table {
            return Err(CliError::Input(format!(
                "{}: the [{name}] stage is not built yet in this version of dem; remove the table (see docs/scenes.md for what a scene can hold today)",
                cx.at(t.span())
            )));
        }
    }
    let domain = resolve_domain(&cx, &file.domain)?;
    let m = file.material.get_ref();
    let poisson = *m.poisson.get_ref();
    if !(poisson > -1.0 && poisson < 0.5) {
        return cx.bad(
            m.poisson.span(),
            "material.poisson",
            poisson,
            "-1 < nu_mu < 0.5",
        );
    }
    let material = Material {
        young: cx.positive(&m.young, "material.young", "a Young's modulus E_mu (Pa)")?,
        r_tilde: cx.positive(&m.r_tilde, "material.r_tilde", "a beam radius ratio")?,
        poisson,
        density: cx.positive(&m.density, "material.density", "a density (kg/m^3)")?,
    };
    if material.r_tilde > 1.0 {
        return cx.bad(
            m.r_tilde.span(),
            "material.r_tilde",
            material.r_tilde,
            "0 < r_tilde <= 1 (beam radius over mean element radius)",
        );
    }
    let pressure = match &file.loading.pressure {
        None => None,
        Some(p) => Some(resolve_schedule(&cx, p)?),
    };
    let conditions = file
        .loading
        .conditions
        .iter()
        .enumerate()
        .map(|(k, c)| resolve_condition(&cx, k, c))
        .collect::<Result<Vec<_>, _>>()?;
    let solver = resolve_solver(&cx, &file.solver)?;
    let virial = match &file.virial {
        None => None,
        Some(v) => Some(resolve_virial(&cx, v)?),
    };
    let output = resolve_output(&cx, path, &file.output, output)?;
    if virial.is_none()
        && let Some(f) = output.fields.iter().find(|f| f.needs_virial())
        && let Some(list) = &file.output.fields
    {
        return Err(CliError::Input(format!(
            "{}: `output.fields` has \"{}\", which the virial stage computes: add a [virial] table",
            cx.at(list.span()),
            f.name()
        )));
    }
    Ok(Plan {
        path: path.to_path_buf(),
        text: text.to_string(),
        domain,
        material,
        pressure,
        conditions,
        solver,
        virial,
        output,
    })
}

fn resolve_virial(cx: &Ctx, v: &Spanned<VirialTable>) -> Result<VirialPlan, CliError> {
    use dem_virial::EffectiveVolume as V;
    let t = v.get_ref();
    let volume = match &t.volume {
        None => V::default(),
        Some(name) => cx.choice(name, "virial.volume", &V::ALL.map(|v| (v.name(), v)))?,
    };
    let shape_correction = match &t.shape_correction {
        Some(c) => {
            if volume != V::ShapeCorrected {
                return cx.bad(
                    c.span(),
                    "virial.shape_correction",
                    c.get_ref(),
                    "no `shape_correction` unless `volume = \"shape_corrected\"` (Eq. 17)",
                );
            }
            Some((
                cx.positive(c, "virial.shape_correction", "a shape correction c")?,
                cx.at(c.span()),
            ))
        }
        None => None,
    };
    Ok(VirialPlan {
        volume,
        shape_correction,
    })
}

fn resolve_domain(cx: &Ctx, d: &Spanned<DomainTable>) -> Result<DomainSource, CliError> {
    let t = d.get_ref();
    let given = [t.packing.is_some(), t.file.is_some(), t.elements.is_some()]
        .iter()
        .filter(|&&b| b)
        .count();
    if given != 1 {
        return Err(CliError::Input(format!(
            "{}: [domain] needs exactly one of `packing` (generate), `file` (a `dem pack` output) or `elements` (listed); it has {given}",
            cx.at(d.span())
        )));
    }
    if let Some(b) = &t.bonds
        && t.elements.is_none()
    {
        return Err(CliError::Input(format!(
            "{}: `domain.bonds` lists bonds between listed `domain.elements` only; a packing or file brings its own",
            cx.at(b.span())
        )));
    }
    if let Some(p) = &t.packing {
        let resolved = ResolvedPacking::resolve(
            p.get_ref(),
            Some((cx.path, cx.text)),
            &PackingFlags::default(),
        );
        let (params, bonds) = resolved.to_params().map_err(prefix_packing)?;
        return Ok(DomainSource::Packing {
            params,
            bonds,
            resolved: Box::new(resolved),
        });
    }
    if let Some(f) = &t.file {
        let rel = Path::new(f.get_ref());
        let full = match cx.path.parent() {
            Some(dir) if rel.is_relative() => dir.join(rel),
            _ => rel.to_path_buf(),
        };
        if !full.is_file() {
            return Err(CliError::Input(format!(
                "{}: `domain.file` = \"{}\": no such file ({}; relative paths are taken from the scene's directory)",
                cx.at(f.span()),
                f.get_ref(),
                full.display()
            )));
        }
        return Ok(DomainSource::File(full));
    }
    let el = t.elements.as_ref().expect("one of three");
    let list = el.get_ref();
    if list.len() < 2 {
        return cx.bad(
            el.span(),
            "domain.elements",
            format!("{} element(s)", list.len()),
            "at least 2 elements",
        );
    }
    for (k, e) in list.iter().enumerate() {
        if !(e.radius.is_finite() && e.radius > 0.0) || e.position.iter().any(|v| !v.is_finite()) {
            return cx.bad(
                el.span(),
                &format!("domain.elements[{k}]"),
                format!("{{ position = {:?}, radius = {} }}", e.position, e.radius),
                "a finite position (m) and a radius > 0 (m)",
            );
        }
    }
    let n = list.len() as i64;
    let mut pairs = Vec::new();
    if let Some(b) = &t.bonds {
        for (k, &[i, j]) in b.get_ref().iter().enumerate() {
            if !(0..n).contains(&i) || !(0..n).contains(&j) || i == j {
                return cx.bad(
                    b.span(),
                    &format!("domain.bonds[{k}]"),
                    format!("[{i}, {j}]"),
                    &format!("two different element ids in 0..{n}"),
                );
            }
            pairs.push([i as u32, j as u32]);
        }
        let mut sorted: Vec<[u32; 2]> = pairs.iter().map(|&[i, j]| [i.min(j), i.max(j)]).collect();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return cx.bad(
                b.span(),
                "domain.bonds",
                format!("[{}, {}] twice", w[0][0], w[0][1]),
                "each pair bonded once",
            );
        }
    }
    Ok(DomainSource::Explicit {
        positions: list.iter().map(|e| e.position).collect(),
        radii: list.iter().map(|e| e.radius).collect(),
        pairs,
    })
}

/// The packing table's errors name `packing.key`; in a scene it is
/// `domain.packing.key`.
fn prefix_packing(e: CliError) -> CliError {
    match e {
        CliError::Input(m) => CliError::Input(
            m.replace("`packing.", "`domain.packing.")
                .replace("needs `packing.", "needs `domain.packing."),
        ),
        other => other,
    }
}

fn resolve_schedule(cx: &Ctx, p: &Spanned<Vec<[f64; 2]>>) -> Result<Schedule, CliError> {
    let points = p.get_ref().clone();
    let allowed = "[[time (s), pressure (Pa)], ...]: at least one point, finite values, times >= 0 and non-decreasing";
    if points.is_empty() {
        return cx.bad(p.span(), "loading.pressure", "[]", allowed);
    }
    for (k, &[t, v]) in points.iter().enumerate() {
        let backwards = k > 0 && t < points[k - 1][0];
        if !t.is_finite() || !v.is_finite() || t < 0.0 || backwards {
            return cx.bad(
                p.span(),
                &format!("loading.pressure[{k}]"),
                format!("[{t}, {v}]"),
                allowed,
            );
        }
    }
    Ok(Schedule {
        points,
        origin: cx.at(p.span()),
    })
}

fn resolve_condition(
    cx: &Ctx,
    k: usize,
    c: &Spanned<ConditionTable>,
) -> Result<ConditionPlan, CliError> {
    use dem_integrate::ConditionKind as K;
    let key = format!("loading.conditions[{k}]");
    let t = c.get_ref();
    let vec3 = |v: &Spanned<[f64; 3]>, name: &str| -> Result<nalgebra::Vector3<f64>, CliError> {
        let a = *v.get_ref();
        if a.iter().all(|x| x.is_finite()) {
            Ok(nalgebra::Vector3::from(a))
        } else {
            cx.bad(
                v.span(),
                &format!("{key}.{name}"),
                format!("{a:?}"),
                "three finite components",
            )
        }
    };
    let mut kinds = Vec::new();
    if let Some(f) = &t.fixed {
        if !*f.get_ref() {
            return cx.bad(
                f.span(),
                &format!("{key}.fixed"),
                false,
                "true (leave the key out for a free set)",
            );
        }
        kinds.push(K::Fixed);
    }
    if let Some(v) = &t.velocity {
        kinds.push(K::Velocity(vec3(v, "velocity")?));
    }
    if let Some(v) = &t.angular_velocity {
        kinds.push(K::AngularVelocity(vec3(v, "angular_velocity")?));
    }
    if let Some(v) = &t.force {
        kinds.push(K::Force(vec3(v, "force")?));
    }
    if let Some(v) = &t.torque {
        kinds.push(K::Torque(vec3(v, "torque")?));
    }
    if kinds.len() != 1 {
        return Err(CliError::Input(format!(
            "{}: `{key}` needs exactly one of `fixed = true`, `velocity`, `angular_velocity`, `force`, `torque` ([x, y, z]); it has {}",
            cx.at(c.span()),
            kinds.len()
        )));
    }
    let s = t.elements.get_ref();
    let span = t.elements.span();
    let n_selectors = [
        s.ids.is_some(),
        s.boundary.is_some(),
        s.all.is_some(),
        s.half_space.is_some(),
        s.in_box.is_some(),
        s.shell.is_some(),
    ]
    .iter()
    .filter(|&&b| b)
    .count();
    if n_selectors != 1 {
        return Err(CliError::Input(format!(
            "{}: `{key}.elements` needs exactly one of `ids`, `boundary = true`, `all = true`, `half_space`, `box`, `shell`; it has {n_selectors}",
            cx.at(span)
        )));
    }
    let finite = |a: &[f64]| a.iter().all(|x| x.is_finite());
    let selector = if let Some(ids) = &s.ids {
        if let Some(bad) = ids.iter().find(|&&i| !(0..=u32::MAX as i64).contains(&i)) {
            return cx.bad(
                span,
                &format!("{key}.elements.ids"),
                bad,
                "element ids >= 0",
            );
        }
        Selector::Ids(ids.iter().map(|&i| i as u32).collect())
    } else if let Some(b) = s.boundary {
        if !b {
            return cx.bad(span, &format!("{key}.elements.boundary"), b, "true");
        }
        Selector::Boundary
    } else if let Some(a) = s.all {
        if !a {
            return cx.bad(span, &format!("{key}.elements.all"), a, "true");
        }
        Selector::All
    } else if let Some(h) = &s.half_space {
        let n = nalgebra::Vector3::from(h.normal);
        if !(finite(&h.point) && finite(&h.normal) && n.norm() > 0.0) {
            return cx.bad(
                span,
                &format!("{key}.elements.half_space"),
                format!("point {:?}, normal {:?}", h.point, h.normal),
                "a finite point and a non-zero normal",
            );
        }
        Selector::HalfSpace(h.clone())
    } else if let Some(b) = &s.in_box {
        if !(finite(&b.min) && finite(&b.max) && (0..3).all(|i| b.min[i] <= b.max[i])) {
            return cx.bad(
                span,
                &format!("{key}.elements.box"),
                format!("min {:?}, max {:?}", b.min, b.max),
                "finite corners with min <= max on each axis",
            );
        }
        Selector::Box(b.clone())
    } else {
        let sh = s.shell.as_ref().expect("one selector");
        if !(finite(&sh.center) && sh.inner >= 0.0 && sh.outer >= sh.inner && sh.outer.is_finite())
        {
            return cx.bad(
                span,
                &format!("{key}.elements.shell"),
                format!(
                    "center {:?}, inner {}, outer {}",
                    sh.center, sh.inner, sh.outer
                ),
                "a finite center and 0 <= inner <= outer (m)",
            );
        }
        Selector::Shell(sh.clone())
    };
    Ok(ConditionPlan {
        selector,
        kind: kinds[0],
        key,
        origin: cx.at(c.span()),
    })
}

fn resolve_solver(cx: &Ctx, s: &Spanned<SolverTable>) -> Result<SolverPlan, CliError> {
    let t = s.get_ref();
    let end = match (&t.duration, &t.steps) {
        (Some(d), None) => {
            End::Duration(cx.positive(d, "solver.duration", "a simulated time (s)")?)
        }
        (None, Some(n)) => End::Steps(cx.count(n, "solver.steps", "a step count")?),
        _ => {
            return Err(CliError::Input(format!(
                "{}: [solver] needs exactly one of `duration` (s) or `steps`",
                cx.at(s.span())
            )));
        }
    };
    let (time_step, time_step_origin) = match (&t.dt, &t.safety) {
        (Some(dt), None) => (
            TimeStep::Given(cx.positive(dt, "solver.dt", "a time step (s)")?),
            cx.at(dt.span()),
        ),
        (None, Some(f)) => {
            let v = *f.get_ref();
            if !(v > 0.0 && v <= 1.0) {
                return cx.bad(
                    f.span(),
                    "solver.safety",
                    v,
                    "0 < safety <= 1 (the fraction of the stable time step estimate)",
                );
            }
            (TimeStep::Safety(v), cx.at(f.span()))
        }
        (None, None) => (TimeStep::Safety(DEFAULT_SAFETY), Origin::Default),
        (Some(dt), Some(_)) => {
            return Err(CliError::Input(format!(
                "{}: give `solver.dt` or `solver.safety`, not both",
                cx.at(dt.span())
            )));
        }
    };
    let rotation = match &t.rotation {
        None => RotationScheme::default(),
        Some(r) => cx.choice(
            r,
            "solver.rotation",
            &[
                ("exponential_map", RotationScheme::ExponentialMap),
                ("quaternion_verlet", RotationScheme::QuaternionVerlet),
            ],
        )?,
    };
    let measure = match &t.measure {
        None => RotationMeasure::default(),
        Some(m) => cx.choice(
            m,
            "solver.measure",
            &[
                ("half_angle_sine", RotationMeasure::HalfAngleSine),
                ("exact", RotationMeasure::Exact),
            ],
        )?,
    };
    let damping_name = t.damping.as_ref().map_or("none", |d| d.get_ref().as_str());
    let damping = match damping_name {
        "none" => {
            for (k, v) in [
                ("damping_coefficient", &t.damping_coefficient),
                ("damping_rate", &t.damping_rate),
            ] {
                if let Some(v) = v {
                    return cx.bad(
                        v.span(),
                        &format!("solver.{k}"),
                        v.get_ref(),
                        "no damping parameter without `solver.damping`",
                    );
                }
            }
            Damping::None
        }
        "local_non_viscous" => {
            if let Some(v) = &t.damping_rate {
                return cx.bad(
                    v.span(),
                    "solver.damping_rate",
                    v.get_ref(),
                    "`damping_coefficient` for local non-viscous damping",
                );
            }
            let c = t.damping_coefficient.as_ref().map_or(Ok(0.7), |v| {
                let x = *v.get_ref();
                if (0.0..1.0).contains(&x) {
                    Ok(x)
                } else {
                    cx.bad(
                        v.span(),
                        "solver.damping_coefficient",
                        x,
                        "0 <= coefficient < 1",
                    )
                }
            })?;
            Damping::LocalNonViscous { coefficient: c }
        }
        "viscous" => {
            if let Some(v) = &t.damping_coefficient {
                return cx.bad(
                    v.span(),
                    "solver.damping_coefficient",
                    v.get_ref(),
                    "`damping_rate` (1/s) for viscous damping",
                );
            }
            let r = t.damping_rate.as_ref().ok_or_else(|| {
                CliError::Input(format!(
                    "{}: `solver.damping` = \"viscous\" needs `solver.damping_rate` (1/s)",
                    cx.at(t.damping.as_ref().expect("named").span())
                ))
            })?;
            Damping::Viscous {
                rate: cx.positive(r, "solver.damping_rate", "a rate (1/s)")?,
            }
        }
        other => {
            return cx.bad(
                t.damping.as_ref().expect("named").span(),
                "solver.damping",
                format!("\"{other}\""),
                "one of \"none\", \"local_non_viscous\", \"viscous\"",
            );
        }
    };
    let threads = match &t.threads {
        None => None,
        Some(n) => Some(cx.count(n, "solver.threads", "a thread count")? as usize),
    };
    Ok(SolverPlan {
        time_step,
        time_step_origin,
        force_dt: t.force_dt.as_ref().is_some_and(|f| *f.get_ref()),
        rotation,
        measure,
        damping,
        end,
        threads,
    })
}

/// The default fraction of the stable time step estimate.
pub const DEFAULT_SAFETY: f64 = 0.5;
/// Default number of frames over a run.
pub const DEFAULT_FRAMES: u64 = 20;
/// Default number of scalar series rows over a run.
pub const DEFAULT_SERIES: u64 = 1000;

fn resolve_output(
    cx: &Ctx,
    scene: &Path,
    o: &OutputTable,
    flag: Option<&Path>,
) -> Result<OutputPlan, CliError> {
    let file = match (flag, &o.file) {
        (Some(f), _) => f.to_path_buf(),
        (None, Some(f)) => {
            if f.get_ref().is_empty() {
                return cx.bad(f.span(), "output.file", "\"\"", "a file name");
            }
            PathBuf::from(f.get_ref())
        }
        (None, None) => PathBuf::from(format!(
            "{}.h5",
            scene
                .file_stem()
                .map_or("run".into(), |s| s.to_string_lossy())
        )),
    };
    let frames = match (&o.frames, &o.frame_every) {
        (Some(n), None) => Cadence::Count(cx.count(n, "output.frames", "a frame count")?),
        (None, Some(k)) => Cadence::Every(cx.count(k, "output.frame_every", "a step count")?),
        (None, None) => Cadence::Count(DEFAULT_FRAMES),
        (Some(n), Some(_)) => {
            return Err(CliError::Input(format!(
                "{}: give `output.frames` or `output.frame_every`, not both",
                cx.at(n.span())
            )));
        }
    };
    let series = match &o.series_every {
        Some(k) => Cadence::Every(cx.count(k, "output.series_every", "a step count")?),
        None => Cadence::Count(DEFAULT_SERIES),
    };
    let checkpoint = match &o.checkpoint_every {
        Some(k) => Some(cx.count(k, "output.checkpoint_every", "a step count")?),
        None => None,
    };
    let fields = match &o.fields {
        None => vec![Field::Position],
        Some(list) => {
            let mut out = Vec::new();
            for name in list.get_ref() {
                let f = Field::ALL.iter().find(|f| f.name() == name).ok_or_else(|| {
                    let names: Vec<String> =
                        Field::ALL.iter().map(|f| format!("\"{}\"", f.name())).collect();
                    CliError::Input(format!(
                        "{}: `output.fields` has \"{name}\", which is not a field: expected some of {}",
                        cx.at(list.span()),
                        names.join(", ")
                    ))
                })?;
                if out.contains(f) {
                    return cx.bad(
                        list.span(),
                        "output.fields",
                        format!("\"{name}\" twice"),
                        "each field once",
                    );
                }
                out.push(*f);
            }
            out
        }
    };
    Ok(OutputPlan {
        file,
        frames,
        series,
        checkpoint,
        fields,
    })
}
