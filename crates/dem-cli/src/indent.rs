//! `dem indent RUN.h5`: the analysis of an indentation run. The load-depth
//! curve (depth from where the indenter first touched the specimen), hardness
//! and reduced modulus by Oliver and Pharr's method on the unloading branch
//! with the indenter's own area function (`dem_sim::indentation`), and the map
//! of a per-element field on the section through the axis (the permanent
//! volumetric strain of the last frame that holds it, else its pressure).

use std::path::Path;

use dem_io::h5::H5Reader;
use dem_io::run_file::FORMAT;
use dem_sim::indentation::{OliverPharr, oliver_pharr};
use nalgebra::Vector3;

use crate::error::CliError;

/// What `dem indent` found in a run file.
pub struct Indentation {
    /// The indenter.
    pub indenter: dem_io::RunIndenter,
    /// `[depth from first contact (m), force (N)]`, one per series row.
    pub curve: Vec<[f64; 2]>,
    /// The analysis of the unloading branch, or why there is none.
    pub analysis: Result<OliverPharr, String>,
    /// The fraction of the maximum load the fit starts from.
    pub fraction: f64,
    /// The projected contact area of the contact points' hull at the maximum
    /// load (m^2), from the series.
    pub hull_area: Option<f64>,
    /// The section's map, when a frame holds a field to draw.
    pub map: Option<SectionMap>,
    /// The loading beside the elastic contact on a bonded layer, when asked.
    pub layer: Option<LayerComparison>,
}

/// A per-element field on the section through the indenter's axis.
pub struct SectionMap {
    /// The field's name and its units.
    pub field: &'static str,
    /// See `field`.
    pub units: &'static str,
    /// The frame's step and time (s).
    pub step: u64,
    /// See `step`.
    pub time: f64,
    /// The half-thickness of the slab the elements are taken from (m).
    pub slab: f64,
    /// Per element in the slab: along the section (m), along the axis from the
    /// surface point (m, negative into the specimen), radius (m), value.
    pub elements: Vec<[f64; 4]>,
}

/// The field a section map shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapField {
    /// The permanent volumetric strain of the last frame: the densified zone
    /// left after unloading.
    PermanentStrain,
    /// The elements' virial pressure of the frame nearest the maximum load.
    Pressure,
}

/// Reads and analyses the indentation run `file`, fitting the unloading branch
/// from `fraction` of the maximum load down, mapping `field`, and comparing
/// the loading with a layer bonded to a rigid base on the plane `layer_base`
/// (its coordinate along the axis) when given.
pub fn analyse(
    file: &Path,
    fraction: f64,
    field: MapField,
    layer_base: Option<f64>,
) -> Result<Indentation, CliError> {
    let r = H5Reader::open(file)?;
    let root = r.attrs("")?;
    if root.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
        return Err(CliError::Input(format!(
            "{} is not a dem run file (format = \"{FORMAT}\"): `dem indent` analyses the output of `dem run` on a scene with a [[loading.indenter]]",
            file.display()
        )));
    }
    let Some(indenter) = dem_io::read_indenter(&r)? else {
        return Err(CliError::Input(format!(
            "{}: the run has no indenter: `dem indent` analyses runs of scenes with a [[loading.indenter]] table",
            file.display()
        )));
    };
    let h0 = indenter.first_contact_depth.unwrap_or(0.0);
    let depth = r.f64s("series/indenter_depth")?;
    let force = r.f64s("series/indenter_force")?;
    let curve: Vec<[f64; 2]> = depth
        .iter()
        .zip(&force)
        .map(|(&d, &f)| [d - h0, f])
        .collect();
    let hull_area = if r.exists("series/indenter_area") {
        let area = r.f64s("series/indenter_area")?;
        (0..force.len().min(area.len()))
            .max_by(|&a, &b| force[a].total_cmp(&force[b]))
            .map(|k| area[k])
    } else {
        None
    };
    let analysis = oliver_pharr(&indenter.indenter, &curve, fraction).map_err(|e| e.to_string());
    let peak = (r.f64s("series/time")?.into_iter())
        .zip(force.iter().copied())
        .fold(
            (0.0, f64::NEG_INFINITY),
            |a, (t, f)| if f > a.1 { (t, f) } else { a },
        )
        .0;
    let map = section_map(&r, &indenter, field, peak)?;
    let layer = match layer_base {
        Some(base) => Some(compare_with_layer(file, &r, &indenter, &curve, base)?),
        None => None,
    };
    Ok(Indentation {
        indenter,
        curve,
        analysis,
        fraction,
        hull_area,
        map,
        layer,
    })
}
/// The loading curve beside the elastic contact on a layer bonded to a rigid
/// base (`dem indent --layer-base`): Hertz's paraboloid or Sneddon's cone on
/// the layer from the surface (where the indenter first touched) down to the
/// base, solved by `dem_sim::indentation::layer`.
pub struct LayerComparison {
    /// The base's plane, its coordinate along the indenter's axis (m).
    pub base: f64,
    /// The layer's thickness (m).
    pub thickness: f64,
    /// The material's Poisson's ratio (`poisson_macro`).
    pub poisson: f64,
    /// The elements' mean radius (m).
    pub mean_radius: f64,
    /// At a quarter, a half, three quarters and all of the loading's depth.
    pub rows: Vec<LayerRow>,
    /// `(slope, shift)` of the line `h_eq = slope h + shift` fitted over the
    /// upper 70 % of the loading's depth, `h_eq` the depth at which the
    /// layer's force is the measured one.
    pub equivalent_depth: (f64, f64),
}

/// One depth of [`LayerComparison`].
pub struct LayerRow {
    /// Past first contact (m).
    pub depth: f64,
    /// The layer solution's contact radius (m).
    pub contact_radius: f64,
    /// Elements in contact, from the series.
    pub contacts: Option<f64>,
    /// The measured force (N).
    pub force: f64,
    /// The half-space's force (Hertz's, Sneddon's) at that depth (N).
    pub half_space: f64,
    /// The layer's force at that depth (N).
    pub layer: f64,
}

/// The comparison of `curve` (depth from first contact, force) with the
/// bonded layer on the base plane `base`.
fn compare_with_layer(
    file: &Path,
    r: &H5Reader,
    indenter: &dem_io::RunIndenter,
    curve: &[[f64; 2]],
    base: f64,
) -> Result<LayerComparison, CliError> {
    use dem_geometry::indenter::IndenterShape;
    use dem_sim::indentation::layer::{BondedLayer, Punch};
    let input = |what: String| CliError::Input(format!("{}: --layer-base: {what}", file.display()));
    let i = &indenter.indenter;
    let punch = match i.shape() {
        IndenterShape::Sphere { radius } => Punch::Sphere { radius },
        IndenterShape::Cone { half_angle } if i.tip_radius() == 0.0 => Punch::Cone { half_angle },
        _ => {
            return Err(input(format!(
                "the layer's solution is for a sphere or a sharp cone; this run's indenter is a {}",
                shape_words(i)
            )));
        }
    };
    let poisson = r
        .attrs("material")?
        .get("poisson_macro")
        .and_then(|v| v.as_f64())
        .ok_or_else(|| {
            input("the run's material has no poisson_macro, the layer's Poisson's ratio".into())
        })?;
    let surface = indenter.tip.dot(&indenter.axis) - indenter.first_contact_depth.unwrap_or(0.0);
    let thickness = surface - base;
    let e_star = indenter.contact_modulus / indenter.contact_stiffness_factor;
    let layer = BondedLayer::new(thickness, poisson, e_star).map_err(|e| {
        input(format!(
            "{e} (the base at {base} m along the axis, the surface at {surface} m; the base must lie below the surface)"
        ))
    })?;
    let radii = r.f64s("elements/radius")?;
    let mean_radius = radii.iter().sum::<f64>() / radii.len().max(1) as f64;
    let contacts = if r.exists("series/indenter_contacts") {
        Some(r.f64s("series/indenter_contacts")?)
    } else {
        None
    };
    // The loading: up to the first row at the largest depth.
    let h_max = curve.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
    let end = curve.iter().position(|p| p[0] == h_max).unwrap_or(0);
    if h_max.is_nan() || h_max <= 0.0 {
        return Err(input("the indenter never passed its first contact".into()));
    }
    let nearest = |share: f64| {
        (0..=end)
            .min_by(|&a, &b| {
                (curve[a][0] - share * h_max)
                    .abs()
                    .total_cmp(&(curve[b][0] - share * h_max).abs())
            })
            .unwrap_or(0)
    };
    let row = |k: usize| -> Result<LayerRow, CliError> {
        let [depth, force] = curve[k];
        let contact = layer
            .at_depth(punch, depth)
            .map_err(|e| input(format!("at depth {depth:e} m: {e}")))?;
        Ok(LayerRow {
            depth,
            contact_radius: contact.contact_radius,
            contacts: contacts.as_ref().and_then(|c| c.get(k).copied()),
            force,
            half_space: contact.half_space_force,
            layer: contact.force,
        })
    };
    let rows = [0.25, 0.5, 0.75, 1.0]
        .iter()
        .map(|&share| row(nearest(share)))
        .collect::<Result<Vec<_>, _>>()?;
    let line = layer
        .equivalent_depth(punch, &curve[..=end])
        .map_err(|e| input(e.to_string()))?;
    Ok(LayerComparison {
        base,
        thickness,
        poisson,
        mean_radius,
        rows,
        equivalent_depth: (line.slope, line.shift),
    })
}

/// The elements of a frame whose centres lie within the mean radius of the
/// plane through the axis and the indenter's own x direction (for a Vickers
/// pyramid on `+z`, through the middle of two opposite faces): the last frame
/// holding the permanent strain, or the frame holding the pressure nearest the
/// time `peak` of the maximum load.
fn section_map(
    r: &H5Reader,
    ind: &dem_io::RunIndenter,
    field: MapField,
    peak: f64,
) -> Result<Option<SectionMap>, CliError> {
    let (name, units) = match field {
        MapField::PermanentStrain => ("permanent_strain", "1"),
        MapField::Pressure => ("pressure", "Pa"),
    };
    let mut frames = Vec::new();
    for g in r.groups("frames")? {
        if r.exists(&format!("frames/{g}/{name}")) && r.exists(&format!("frames/{g}/position")) {
            let a = r.attrs(&format!("frames/{g}"))?;
            let step = a.get("step").and_then(|v| v.as_u64()).unwrap_or(0);
            let time = a.get("time").and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
            frames.push((step, time, g));
        }
    }
    frames.sort_by_key(|f| f.0);
    let chosen = match field {
        MapField::PermanentStrain => frames.last(),
        MapField::Pressure => frames
            .iter()
            .min_by(|a, b| (a.1 - peak).abs().total_cmp(&(b.1 - peak).abs())),
    };
    let Some((step, time, g)) = chosen else {
        return Ok(None);
    };
    let radius = r.f64s("elements/radius")?;
    let x = r.f64s(&format!("frames/{g}/position"))?;
    let v = r.f64s(&format!("frames/{g}/{name}"))?;
    let pose = dem_sim::contact::Pose::along(ind.tip, ind.axis);
    let e1 = pose.rotation.transform_vector(&Vector3::x());
    let e2 = ind.axis.cross(&e1);
    let surface = ind.tip - ind.axis * ind.first_contact_depth.unwrap_or(0.0);
    let slab = radius.iter().sum::<f64>() / radius.len().max(1) as f64;
    let elements = (0..radius.len().min(x.len() / 3).min(v.len()))
        .filter_map(|i| {
            let p = Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]) - surface;
            (p.dot(&e2).abs() <= slab).then(|| [p.dot(&e1), p.dot(&ind.axis), radius[i], v[i]])
        })
        .collect();
    Ok(Some(SectionMap {
        field: name,
        units,
        step: *step,
        time: *time,
        slab,
        elements,
    }))
}

/// The text `dem indent` prints.
pub fn text(file: &Path, a: &Indentation) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let ind = &a.indenter;
    let _ = writeln!(s, "indentation run {}", file.display());
    let _ = writeln!(
        s,
        "  indenter       {}; first contact at depth {} m (the curve's depth is measured from there)",
        crate::indent::shape_words(&ind.indenter),
        ind.first_contact_depth
            .map_or("(not found: 0)".to_string(), |d| format!("{d:.4e}"))
    );
    let _ = writeln!(
        s,
        "  contact        Hertz, E* {:.4e} Pa times the stiffness factor {}; {}",
        ind.contact_modulus / ind.contact_stiffness_factor,
        ind.contact_stiffness_factor,
        match ind.friction {
            0.0 => "frictionless".to_string(),
            mu => format!("Coulomb friction {mu}"),
        }
    );
    match &a.analysis {
        Ok(op) => {
            let _ = writeln!(
                s,
                "  maximum        load {:.4e} N at depth {:.4e} m",
                op.max_load, op.max_depth
            );
            let _ = writeln!(
                s,
                "  unloading fit  P = {:.4e} (h - {:.4e} m)^{:.4} over {} points from {} of the maximum load (rms {:.2e} in ln P)",
                op.alpha, op.final_depth, op.exponent, op.fitted, a.fraction, op.residual
            );
            let _ = writeln!(
                s,
                "  contact        stiffness S {:.4e} N/m, depth h_c {:.4e} m, projected area A(h_c) {:.4e} m^2{}",
                op.stiffness,
                op.contact_depth,
                op.contact_area,
                a.hull_area.map_or(String::new(), |h| format!(
                    " (the contact points' hull at the maximum load: {h:.4e} m^2)"
                ))
            );
            let _ = writeln!(
                s,
                "  hardness       H = P_max / A = {:.4} GPa",
                op.hardness / 1e9
            );
            let _ = writeln!(
                s,
                "  reduced modulus E_r = {:.4} GPa (the specimen's E* without the stiffness factor: {:.4} GPa)",
                op.reduced_modulus / 1e9,
                ind.contact_modulus / ind.contact_stiffness_factor / 1e9
            );
        }
        Err(e) => {
            let _ = writeln!(s, "  no Oliver-Pharr analysis: {e}");
        }
    }
    match &a.map {
        Some(m) => {
            let max = m.elements.iter().map(|e| e[3]).fold(0.0, f64::max);
            let _ = writeln!(
                s,
                "  section map    {} of step {} ({:.4e} s): {} elements within {:.3e} m of the plane, largest {:.4e} {}",
                m.field,
                m.step,
                m.time,
                m.elements.len(),
                m.slab,
                max,
                m.units
            );
        }
        None => {
            let _ = writeln!(
                s,
                "  section map    none: no frame holds the field (add `permanent_strain` or `pressure` to `output.fields`)"
            );
        }
    }
    if let Some(l) = &a.layer {
        let _ = writeln!(
            s,
            "  bonded layer   {:.4e} m from the surface to the base at {:e} m along the axis, nu {} (the material's poisson_macro); mean element radius {:.4e} m",
            l.thickness, l.base, l.poisson, l.mean_radius
        );
        let _ = writeln!(
            s,
            "    depth (m)    a/t     a/r  contacts   force (N)  /half-space  layer factor  /layer"
        );
        for row in &l.rows {
            let _ = writeln!(
                s,
                "    {:.4e}  {:.3}  {:6.2}  {:>8}  {:.4e}  {:11.4}  {:12.4}  {:6.4}",
                row.depth,
                row.contact_radius / l.thickness,
                row.contact_radius / l.mean_radius,
                row.contacts.map_or("-".into(), |c| format!("{c}")),
                row.force,
                row.force / row.half_space,
                row.layer / row.half_space,
                row.force / row.layer
            );
        }
        let (slope, shift) = l.equivalent_depth;
        let _ = writeln!(
            s,
            "    equivalent depth h_eq = {slope:.4} h {} {:.3} r (the layer's force at h_eq is the measured one; fitted over the upper 70 % of the loading)",
            if shift < 0.0 { "-" } else { "+" },
            shift.abs() / l.mean_radius
        );
    }
    s
}

/// The JSON `dem indent --json` prints.
pub fn json(file: &Path, a: &Indentation) -> serde_json::Value {
    use serde_json::json;
    let op = a.analysis.as_ref().ok();
    json!({
        "file": file.display().to_string(),
        "indenter": shape_words(&a.indenter.indenter),
        "first_contact_depth": a.indenter.first_contact_depth,
        "contact_modulus": a.indenter.contact_modulus,
        "contact_stiffness_factor": a.indenter.contact_stiffness_factor,
        "friction": a.indenter.friction,
        "fraction": a.fraction,
        "hull_area_at_max_load": a.hull_area,
        "oliver_pharr": op.map(|o| json!({
            "max_load": o.max_load,
            "max_depth": o.max_depth,
            "alpha": o.alpha,
            "exponent": o.exponent,
            "final_depth": o.final_depth,
            "fitted": o.fitted,
            "residual": o.residual,
            "stiffness": o.stiffness,
            "contact_depth": o.contact_depth,
            "contact_area": o.contact_area,
            "hardness": o.hardness,
            "reduced_modulus": o.reduced_modulus,
        })),
        "analysis_error": a.analysis.as_ref().err(),
        "map": a.map.as_ref().map(|m| json!({
            "field": m.field,
            "step": m.step,
            "elements": m.elements.len(),
            "largest": m.elements.iter().map(|e| e[3]).fold(0.0, f64::max),
        })),
        "layer": a.layer.as_ref().map(|l| json!({
            "base": l.base,
            "thickness": l.thickness,
            "poisson": l.poisson,
            "mean_radius": l.mean_radius,
            "rows": l.rows.iter().map(|r| json!({
                "depth": r.depth,
                "contact_radius": r.contact_radius,
                "contacts": r.contacts,
                "force": r.force,
                "half_space_force": r.half_space,
                "layer_force": r.layer,
            })).collect::<Vec<_>>(),
            "equivalent_depth_slope": l.equivalent_depth.0,
            "equivalent_depth_shift": l.equivalent_depth.1,
        })),
    })
}

/// An indenter in words.
pub fn shape_words(i: &dem_geometry::indenter::Indenter) -> String {
    use dem_geometry::indenter::IndenterShape;
    let mut s = match i.shape() {
        IndenterShape::Sphere { radius } => format!("sphere of radius {radius:e} m"),
        IndenterShape::Cone { half_angle } => {
            format!("cone of half-angle {:.4} deg", half_angle.to_degrees())
        }
        IndenterShape::Pyramid { faces, face_angle } => {
            let named = [
                (IndenterShape::vickers(), "Vickers pyramid"),
                (IndenterShape::berkovich(), "Berkovich pyramid"),
            ];
            match named.iter().find(|(s, _)| *s == i.shape()) {
                Some((_, name)) => name.to_string(),
                None => format!(
                    "{faces}-face pyramid, faces at {:.4} deg to the axis",
                    face_angle.to_degrees()
                ),
            }
        }
    };
    if i.tip_radius() > 0.0 {
        s += &format!(", tip radius {:e} m", i.tip_radius());
    }
    s
}
