//! Renders a [`QualityReport`] as a table for people or JSON for scripts.

use std::fmt::Write;

use dem_geometry::checks::QualityReport;
use serde_json::json;

use dem_io::domain_file::DomainData;

fn domain_line(d: &DomainData) -> String {
    use dem_geometry::Domain::*;
    match d.domain {
        Sphere { diameter } => format!("sphere, diameter {diameter} m"),
        Box { lengths } => format!("box {} x {} x {} m", lengths[0], lengths[1], lengths[2]),
        Cylinder { diameter, height } => {
            format!("cylinder, diameter {diameter} m, height {height} m")
        }
    }
}

/// The human-readable report: a summary, the measures, then the check table.
pub fn table(d: &DomainData, r: &QualityReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "domain   {}; {} elements ({} boundary), {} bonds; r_mean {:.4e} m, chi {}",
        domain_line(d),
        r.n,
        r.n_boundary,
        r.n_bonds,
        d.targets.r_mean,
        d.targets.chi
    );
    let _ = writeln!(
        s,
        "overlap  {} pairs, mean {:.4} and max {:.4} mean radii",
        r.overlaps.pairs, r.overlaps.mean, r.overlaps.max
    );
    let e = r.fabric_eigenvalues;
    let _ = writeln!(
        s,
        "fabric   eigenvalues {:.4} {:.4} {:.4}; anisotropy {:.4} (interior {:.4}, {} bonds)",
        e[0], e[1], e[2], r.anisotropy, r.interior_anisotropy, r.interior_bonds
    );
    let _ = writeln!(
        s,
        "bond directions  {} x {} equal-area bins (interior bonds), chi-square {:.1} on {} dof, p = {:.3e}; RMS deviation from uniform {:.4}",
        r.directions.bands,
        r.directions.sectors,
        r.directions.chi_square,
        r.directions.dof,
        r.directions.p_value,
        r.directions.deviation
    );
    if r.subvolumes.count > 0 {
        let v = r.subvolumes;
        let _ = writeln!(
            s,
            "local volume fraction  {} balls: mean {:.4}, std {:.4}, min {:.4}, max {:.4}",
            v.count, v.mean, v.std, v.min, v.max
        );
    }
    if !r.radial_profile.is_empty() {
        let shells: Vec<String> = r
            .radial_profile
            .iter()
            .map(|x| format!("{:.3}", x.volume_fraction))
            .collect();
        let _ = writeln!(s, "radial profile (surface inwards)  {}", shells.join(" "));
    }
    if let Some(bulk) = r.bulk_volume_fraction {
        let _ = writeln!(s, "bulk volume fraction (below the wall layer)  {bulk:.4}");
    }
    let hist: Vec<String> = r
        .coordination_histogram
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0)
        .map(|(k, c)| format!("{k}:{c}"))
        .collect();
    let _ = writeln!(s, "coordination histogram  {}", hist.join(" "));
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<24} {:>12}  {:<24} {:<6} what",
        "check", "value", "limit", "result"
    );
    for c in &r.checks {
        let _ = writeln!(
            s,
            "{:<24} {:>12.5}  {:<24} {:<6} {}",
            c.name,
            c.value,
            c.limit.to_string(),
            if c.passed { "pass" } else { "FAIL" },
            c.description
        );
    }
    let failed = r.checks.iter().filter(|c| !c.passed).count();
    let _ = writeln!(
        s,
        "{} checks: {} passed, {} failed",
        r.checks.len(),
        r.checks.len() - failed,
        failed
    );
    s
}

/// A check's limit as numbers: `{"min": a}`, `{"max": b}` or both.
fn limit(l: dem_geometry::checks::Limit) -> serde_json::Value {
    use dem_geometry::checks::Limit;
    match l {
        Limit::AtLeast(a) => json!({ "min": a }),
        Limit::AtMost(b) => json!({ "max": b }),
        Limit::Between(a, b) => json!({ "min": a, "max": b }),
    }
}

/// The report as one JSON object. Every number in it is finite (a domain file is
/// validated on read); a measure that does not apply to the domain (the bulk
/// volume fraction of a non-spherical one) is left out rather than null.
pub fn json(d: &DomainData, r: &QualityReport) -> serde_json::Value {
    let checks: Vec<_> = r
        .checks
        .iter()
        .map(|c| {
            json!({
                "name": c.name,
                "value": c.value,
                "limit": limit(c.limit),
                "passed": c.passed,
                "description": c.description,
            })
        })
        .collect();
    let mut j = json!({
        "domain": domain_line(d),
        "elements": r.n,
        "boundary_elements": r.n_boundary,
        "bonds": r.n_bonds,
        "r_mean": d.targets.r_mean,
        "volume_fraction": r.volume_fraction,
        "coordination_mean": r.coordination_mean,
        "coordination_histogram": r.coordination_histogram,
        "below_three_bonds": r.below_three,
        "fabric_eigenvalues": r.fabric_eigenvalues,
        "anisotropy": r.anisotropy,
        "interior_anisotropy": r.interior_anisotropy,
        "direction_chi_square": r.directions.chi_square,
        "direction_dof": r.directions.dof,
        "direction_p_value": r.directions.p_value,
        "direction_deviation": r.directions.deviation,
        "radius_ks": r.radius_ks,
        "radius_p_value": r.radius_p_value,
        "overlap": { "pairs": r.overlaps.pairs, "mean": r.overlaps.mean, "max": r.overlaps.max },
        "subvolumes": { "count": r.subvolumes.count, "mean": r.subvolumes.mean, "std": r.subvolumes.std,
                         "min": r.subvolumes.min, "max": r.subvolumes.max },
        "radial_profile": r.radial_profile.iter().map(|x| [x.inner, x.outer, x.volume_fraction]).collect::<Vec<_>>(),
        "passed": r.passed(),
        "checks": checks,
    });
    if let Some(b) = r.bulk_volume_fraction {
        j["bulk_volume_fraction"] = json!(b);
    }
    j
}
