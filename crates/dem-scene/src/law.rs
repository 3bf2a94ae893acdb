//! Material files of the densification law (`data/materials/*.toml`): read, checked
//! by `dem_densify::ReferenceLaw`, and every refusal located at its key in the file.
//! `dem law FILE` prints the law and the permanent change of hydrostatic cycles.

use std::fmt::Write;
use std::path::Path;

use dem_densify::{LawSpec, ReferenceLaw};
use serde::Deserialize;
use toml::Spanned;

use crate::error::SceneError;
use crate::origin::Origin;
use crate::packing_config::{parse_toml, read_text};
use crate::schema::Exact;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LawFile {
    elastic: Spanned<Elastic>,
    densification: Spanned<Densification>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Elastic {
    young_modulus: Spanned<f64>,
    poisson_ratio: Spanned<f64>,
    density: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Densification {
    onset_pressure: Spanned<f64>,
    saturation_pressure: Spanned<f64>,
    max_permanent_strain: Spanned<f64>,
    hardening: Spanned<Vec<Spanned<Exact<f64, 2>>>>,
    properties: Spanned<Properties>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Properties {
    young_modulus_gain: Spanned<f64>,
    poisson_ratio_gain: Spanned<f64>,
}

/// Reads and checks the law of the material file `path`.
pub fn read_law(path: &Path) -> Result<ReferenceLaw, SceneError> {
    parse_law(path, &read_text(path)?)
}

/// Checks the law of a material file's text (`path` names it in errors).
pub fn parse_law(path: &Path, text: &str) -> Result<ReferenceLaw, SceneError> {
    let text = text.to_string();
    let f: LawFile = parse_toml(path, &text)?;
    let (e, d) = (f.elastic.get_ref(), f.densification.get_ref());
    let p = d.properties.get_ref();
    let spec = LawSpec {
        young: *e.young_modulus.get_ref(),
        poisson: *e.poisson_ratio.get_ref(),
        density: *e.density.get_ref(),
        onset_pressure: *d.onset_pressure.get_ref(),
        saturation_pressure: *d.saturation_pressure.get_ref(),
        hardening: d
            .hardening
            .get_ref()
            .iter()
            .map(|p| p.get_ref().0)
            .collect(),
        young_gain: *p.young_modulus_gain.get_ref(),
        poisson_gain: *p.poisson_ratio_gain.get_ref(),
    };
    // Where each key the law may refuse was written.
    let span_of = |key: &str| -> std::ops::Range<usize> {
        if let Some(k) = key
            .strip_prefix("densification.hardening[")
            .and_then(|r| r.strip_suffix(']'))
            .and_then(|k| k.parse::<usize>().ok())
        {
            return d.hardening.get_ref()[k].span();
        }
        match key {
            "elastic.young_modulus" => e.young_modulus.span(),
            "elastic.poisson_ratio" => e.poisson_ratio.span(),
            "elastic.density" => e.density.span(),
            "densification.onset_pressure" => d.onset_pressure.span(),
            "densification.saturation_pressure" => d.saturation_pressure.span(),
            "densification.hardening" => d.hardening.span(),
            "densification.properties.young_modulus_gain" => p.young_modulus_gain.span(),
            "densification.properties.poisson_ratio_gain" => p.poisson_ratio_gain.span(),
            _ => f.densification.span(),
        }
    };
    let law = ReferenceLaw::new(spec).map_err(|e| {
        SceneError::Input(format!(
            "{}: {e}",
            Origin::in_file(path, &text, span_of(&e.key))
        ))
    })?;
    // The file states the saturated strain twice (for readers): they must agree.
    let given = *d.max_permanent_strain.get_ref();
    if given != law.max_permanent_strain() {
        return Err(SceneError::Input(format!(
            "{}: `densification.max_permanent_strain` = {given} is not allowed: expected the permanent strain of the hardening branch's last point, {}",
            Origin::in_file(path, &text, d.max_permanent_strain.span()),
            law.max_permanent_strain()
        )));
    }
    Ok(law)
}

/// What `dem law` prints: the law, and the permanent volume change a hydrostatic
/// cycle to each of `pressures` leaves.
pub fn describe(path: &Path, law: &ReferenceLaw, pressures: &[f64]) -> String {
    let s0 = law.spec();
    let mut s = String::new();
    let _ = writeln!(s, "law {}: valid", path.display());
    let (e1, nu1) = law.moduli(law.max_permanent_strain());
    let _ = writeln!(
        s,
        "pristine     E {:.4e} Pa, nu {}, K {:.4e} Pa, density {} kg/m^3",
        s0.young,
        s0.poisson,
        law.bulk_modulus(0.0),
        s0.density
    );
    let _ = writeln!(
        s,
        "densifies    from {:.4e} Pa to {:.4e} Pa, up to a permanent volumetric strain of {:.4} ({} branch points)",
        s0.onset_pressure,
        s0.saturation_pressure,
        law.max_permanent_strain(),
        s0.hardening.len()
    );
    let _ = writeln!(
        s,
        "saturated    E {e1:.4e} Pa, nu {nu1:.4}, K {:.4e} Pa",
        law.bulk_modulus(law.max_permanent_strain())
    );
    let _ = writeln!(
        s,
        "cycle to     permanent volume change -(V - V0) / V0 after unloading"
    );
    for &p in pressures {
        let e = law.permanent_strain_after_cycle(p);
        let _ = writeln!(s, "{:>9.3e} Pa {:>8.3} %", p, 100.0 * e);
    }
    s
}
