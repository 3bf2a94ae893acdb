//! The domain file written by `dem pack` and read by `dem inspect` and scenes.
//! Layout (docs/output.md): `/elements`, `/bonds`, `/packing`, `/checks`.

use std::path::Path;

use dem_geometry::CoordinationScope;
use dem_geometry::checks::{QualityReport, Targets};
use dem_geometry::{Bonds, Domain, Packing};
use nalgebra::Vector3;

use crate::h5::{Attr, Data, H5Error, H5Reader, H5Writer};

/// Value of the root attribute `format` of a domain file.
pub const FORMAT: &str = "dem-domain";
/// Bumped on any incompatible change of the layout.
pub const FORMAT_VERSION: u64 = 1;

/// A domain as stored: elements, bonds and what they were asked to be.
#[derive(Clone, Debug)]
pub struct DomainData {
    /// The domain the sample fills.
    pub domain: Domain,
    /// Element centres (m).
    pub positions: Vec<Vector3<f64>>,
    /// Element radii (m).
    pub radii: Vec<f64>,
    /// Whether each element is within one mean diameter of the domain surface.
    pub boundary: Vec<bool>,
    /// Bonded pairs and their rest lengths.
    pub bonds: Bonds,
    /// What the sample was asked to be (volume fraction, coordination): the checks' targets.
    pub targets: Targets,
    /// The seed, when the domain was generated.
    pub seed: Option<u64>,
}

impl DomainData {
    /// The record of a packing and its bonds.
    pub fn from_packing(p: &Packing, bonds: Bonds, params: &dem_geometry::BondParams) -> Self {
        DomainData {
            domain: p.params.domain,
            positions: p.positions.clone(),
            radii: p.radii.clone(),
            boundary: p.boundary.clone(),
            bonds,
            targets: dem_geometry::checks::targets_of(p, params),
            seed: Some(p.params.seed),
        }
    }
}

fn domain_attrs(w: &mut H5Writer, group: &str, d: &Domain) {
    w.attr(group, "shape", d.kind());
    match *d {
        Domain::Sphere { diameter } => {
            w.attr(group, "diameter", diameter);
        }
        Domain::Box { lengths } => {
            w.attr(group, "lengths", Attr::F64s(lengths.to_vec()));
        }
        Domain::Cylinder { diameter, height } => {
            w.attr(group, "diameter", diameter);
            w.attr(group, "height", height);
        }
    }
}

/// Writes the domain file atomically. `packing` adds the generation record and
/// `config` the TOML text the run was configured with.
// Long: each dataset written with its units in the file's layout order.
pub fn write_domain(
    path: &Path,
    d: &DomainData,
    packing: Option<&Packing>,
    report: &QualityReport,
    config: Option<&str>,
) -> std::io::Result<()> {
    let mut w = H5Writer::new();
    let n = d.positions.len();
    crate::write_provenance(&mut w, FORMAT, FORMAT_VERSION);
    if let Some(text) = config {
        w.attr("", "config", text);
    }
    domain_attrs(&mut w, "domain", &d.domain);
    w.attr("domain", "volume", d.domain.volume());

    let flat: Vec<f64> = d.positions.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let m = || vec![("units", Attr::from("m"))];
    w.dataset("elements", "position", Data::F64(flat), &[n, 3], m());
    w.dataset("elements", "radius", Data::F64(d.radii.clone()), &[n], m());
    w.dataset(
        "elements",
        "boundary",
        Data::U8(d.boundary.iter().map(|&b| b as u8).collect()),
        &[n],
        vec![(
            "description",
            Attr::from("1: within one mean diameter of the domain surface"),
        )],
    );
    w.dataset(
        "elements",
        "max_overlap",
        Data::F64(report.overlaps.per_element.clone()),
        &[n],
        vec![
            ("units", Attr::from("1")),
            (
                "description",
                Attr::from("largest overlap r_i + r_j - d with any other element, in mean radii"),
            ),
        ],
    );
    let coordination = d.bonds.coordination(n);
    w.dataset(
        "elements",
        "coordination",
        Data::U32(coordination),
        &[n],
        vec![("description", Attr::from("the element's bond count"))],
    );

    let nb = d.bonds.len();
    let pairs: Vec<u32> = d.bonds.pairs.iter().flat_map(|p| *p).collect();
    w.dataset(
        "bonds",
        "pairs",
        Data::U32(pairs),
        &[nb, 2],
        vec![(
            "description",
            Attr::from("element indices (i < j), rows sorted"),
        )],
    );
    w.dataset(
        "bonds",
        "rest_length",
        Data::F64(d.bonds.rest_length.clone()),
        &[nb],
        m(),
    );
    w.attr("bonds", "cutoff_gap", d.bonds.cutoff_gap);
    write_targets(&mut w, &d.targets);
    if let Some(seed) = d.seed {
        w.attr("packing", "seed", seed);
    }
    if let Some(p) = packing {
        let s = &p.stats;
        w.attr("packing", "n", p.params.n)
            .attr(
                "packing",
                "method",
                "FIRE minimisation of soft-sphere overlap energy",
            )
            .attr("packing", "force_tolerance", p.params.force_tolerance)
            .attr("packing", "max_iterations", p.params.max_iterations)
            .attr("packing", "iterations", s.iterations)
            .attr("packing", "residual_force", s.residual_force)
            .attr("packing", "max_residual_force", s.max_residual_force)
            .attr("packing", "converged", s.converged)
            .attr("packing", "neighbor_rebuilds", s.neighbor_rebuilds);
    }
    write_checks(&mut w, report);
    w.write(path)
}

// Long: each check's datasets written with their units, in the report's order.
fn write_checks(w: &mut H5Writer, r: &QualityReport) {
    let k = r.checks.len();
    let g = "checks";
    w.dataset(
        g,
        "name",
        Data::Strings(r.checks.iter().map(|c| c.name.to_string()).collect()),
        &[k],
        vec![],
    );
    w.dataset(
        g,
        "value",
        Data::F64(r.checks.iter().map(|c| c.value).collect()),
        &[k],
        vec![],
    );
    w.dataset(
        g,
        "limit",
        Data::Strings(r.checks.iter().map(|c| c.limit.to_string()).collect()),
        &[k],
        vec![],
    );
    w.dataset(
        g,
        "passed",
        Data::U8(r.checks.iter().map(|c| c.passed as u8).collect()),
        &[k],
        vec![],
    );
    w.dataset(
        g,
        "description",
        Data::Strings(r.checks.iter().map(|c| c.description.to_string()).collect()),
        &[k],
        vec![],
    );
    w.attr(g, "passed_all", r.passed())
        .attr(g, "volume_fraction", r.volume_fraction)
        .attr(g, "coordination_mean", r.coordination_mean)
        .attr(
            g,
            "fabric_eigenvalues",
            Attr::F64s(r.fabric_eigenvalues.to_vec()),
        )
        .attr(g, "anisotropy", r.anisotropy)
        .attr(g, "interior_anisotropy", r.interior_anisotropy)
        .attr(g, "direction_chi_square", r.directions.chi_square)
        .attr(g, "direction_dof", r.directions.dof)
        .attr(g, "direction_p_value", r.directions.p_value)
        .attr(g, "direction_deviation", r.directions.deviation)
        .attr(g, "radius_ks", r.radius_ks)
        .attr(g, "radius_p_value", r.radius_p_value)
        .attr(g, "overlap_pairs", r.overlaps.pairs)
        .attr(g, "overlap_mean", r.overlaps.mean)
        .attr(g, "overlap_max", r.overlaps.max)
        .attr(g, "subvolume_count", r.subvolumes.count)
        .attr(g, "subvolume_mean", r.subvolumes.mean)
        .attr(g, "subvolume_std", r.subvolumes.std)
        .attr(g, "subvolume_min", r.subvolumes.min)
        .attr(g, "subvolume_max", r.subvolumes.max);
    if let Some(bulk) = r.bulk_volume_fraction {
        w.attr(g, "bulk_volume_fraction", bulk);
    }
    let hist: Vec<u64> = r.coordination_histogram.clone();
    let h = hist.len();
    w.dataset(g, "coordination_histogram", Data::U64(hist), &[h], vec![]);
    w.dataset(
        g,
        "fabric",
        Data::F64(r.fabric.transpose().as_slice().to_vec()),
        &[3, 3],
        vec![],
    );
    let dirs = &r.directions;
    w.dataset(
        g,
        "direction_counts",
        Data::U64(dirs.counts.clone()),
        &[dirs.bands, dirs.sectors],
        vec![(
            "description",
            Attr::from("interior bond directions, upper hemisphere; rows: equal-height z bands from the equator; columns: azimuth sectors from -pi"),
        )],
    );
    if !r.radial_profile.is_empty() {
        let rows: Vec<f64> = r
            .radial_profile
            .iter()
            .flat_map(|s| [s.inner, s.outer, s.volume_fraction])
            .collect();
        w.dataset(
            g,
            "radial_profile",
            Data::F64(rows),
            &[r.radial_profile.len(), 3],
            vec![(
                "columns",
                Attr::from("inner radius (m), outer radius (m), volume fraction"),
            )],
        );
    }
}

fn attr_f64(
    attrs: &std::collections::HashMap<String, hdf5_pure::AttrValue>,
    group: &str,
    name: &str,
    file: &Path,
) -> Result<f64, H5Error> {
    attrs.get(name).and_then(|v| v.as_f64()).ok_or_else(|| {
        H5Error(format!(
            "{}: attribute /{group}@{name} is missing or not a number",
            file.display()
        ))
    })
}

/// The packing's targets (`/packing@r_mean`, `chi`, `target_volume_fraction`,
/// `/bonds@target_coordination`, `coordination_scope`) of a domain file, or of a
/// run file of a sample read from one (it keeps them), reading nothing else.
pub fn read_targets(path: &Path) -> Result<Targets, H5Error> {
    targets_of(&H5Reader::open(path)?, path)
}

/// Writes the packing's targets where [`read_targets`] reads them.
pub fn write_targets(w: &mut H5Writer, t: &Targets) {
    w.attr("bonds", "target_coordination", t.coordination);
    w.attr("bonds", "coordination_scope", t.coordination_scope.name());
    w.attr("packing", "r_mean", t.r_mean)
        .attr("packing", "chi", t.chi)
        .attr("packing", "target_volume_fraction", t.volume_fraction);
}

fn targets_of(r: &H5Reader, path: &Path) -> Result<Targets, H5Error> {
    let invalid = |e: String| H5Error(format!("{}: {e}", path.display()));
    let pa = r.attrs("packing")?;
    let ba = r.attrs("bonds")?;
    let targets = Targets {
        r_mean: attr_f64(&pa, "packing", "r_mean", path)?,
        chi: attr_f64(&pa, "packing", "chi", path)?,
        volume_fraction: attr_f64(&pa, "packing", "target_volume_fraction", path)?,
        coordination: attr_f64(&ba, "bonds", "target_coordination", path)?,
        // Files written before the scope existed met the target over the sample.
        coordination_scope: match ba.get("coordination_scope") {
            None => CoordinationScope::Sample,
            Some(v) => v
                .as_str()
                .and_then(CoordinationScope::from_name)
                .ok_or_else(|| {
                    invalid(format!(
                        "/bonds@coordination_scope = {v:?}: expected one of {:?}",
                        CoordinationScope::NAMES
                    ))
                })?,
        },
    };
    for (name, v) in [
        ("/packing@r_mean", targets.r_mean),
        ("/packing@target_volume_fraction", targets.volume_fraction),
        ("/bonds@target_coordination", targets.coordination),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(format!(
                "{name} = {v}: expected a finite number > 0"
            )));
        }
    }
    if !(targets.chi.is_finite() && (0.0..1.0).contains(&targets.chi)) {
        return Err(invalid(format!(
            "/packing@chi = {}: expected 0 <= chi < 1",
            targets.chi
        )));
    }
    Ok(targets)
}

/// Reads a domain file, checking that it is one and that its arrays agree.
// Long: each dataset read and checked against the others in the file's layout order.
pub fn read_domain(path: &Path) -> Result<DomainData, H5Error> {
    let r = H5Reader::open(path)?;
    let shown = path.display();
    let root = r.attrs("")?;
    match root.get("format").and_then(|v| v.as_str()) {
        Some(FORMAT) => {}
        Some(other) => {
            return Err(H5Error(format!(
                "{shown} is a \"{other}\" file, not a dem domain file (format = \"{FORMAT}\")"
            )));
        }
        None => {
            return Err(H5Error(format!(
                "{shown} is an HDF5 file but not a dem domain file (no root attribute format = \"{FORMAT}\")"
            )));
        }
    }
    let version = root
        .get("format_version")
        .and_then(|v| v.as_u64())
        .unwrap_or(0);
    if version != FORMAT_VERSION {
        return Err(H5Error(format!(
            "{shown}: domain format version {version}, this dem reads version {FORMAT_VERSION}"
        )));
    }
    let da = r.attrs("domain")?;
    let shape = da.get("shape").and_then(|v| v.as_str()).unwrap_or("");
    let domain = match shape {
        "sphere" => Domain::Sphere {
            diameter: attr_f64(&da, "domain", "diameter", path)?,
        },
        "cylinder" => Domain::Cylinder {
            diameter: attr_f64(&da, "domain", "diameter", path)?,
            height: attr_f64(&da, "domain", "height", path)?,
        },
        "box" => {
            let l = da
                .get("lengths")
                .and_then(|v| v.to_f64s())
                .unwrap_or_default();
            let lengths: [f64; 3] = l
                .try_into()
                .map_err(|_| H5Error(format!("{shown}: /domain@lengths must hold 3 numbers")))?;
            Domain::Box { lengths }
        }
        other => {
            return Err(H5Error(format!(
                "{shown}: unknown /domain@shape \"{other}\""
            )));
        }
    };
    let expect = |name: &str, shape: &[usize], want: &[usize]| {
        if shape == want {
            Ok(())
        } else {
            Err(H5Error(format!(
                "{shown}: /{name} has shape {shape:?}, expected {want:?}"
            )))
        }
    };
    let pshape = r.shape("elements/position")?;
    let n = pshape.first().copied().unwrap_or(0);
    expect("elements/position", &pshape, &[n, 3])?;
    expect("elements/radius", &r.shape("elements/radius")?, &[n])?;
    expect("elements/boundary", &r.shape("elements/boundary")?, &[n])?;
    let flat = r.floats("elements/position")?;
    let positions: Vec<Vector3<f64>> = flat
        .chunks_exact(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect();
    let radii = r.floats("elements/radius")?;
    let boundary: Vec<bool> = r
        .u8s("elements/boundary")?
        .into_iter()
        .map(|b| b != 0)
        .collect();
    let bshape = r.shape("bonds/pairs")?;
    let nb = bshape.first().copied().unwrap_or(0);
    expect("bonds/pairs", &bshape, &[nb, 2])?;
    expect("bonds/rest_length", &r.shape("bonds/rest_length")?, &[nb])?;
    let pairs = r
        .u32s("bonds/pairs")?
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let ba = r.attrs("bonds")?;
    let bonds = Bonds {
        pairs,
        rest_length: r.floats("bonds/rest_length")?,
        cutoff_gap: attr_f64(&ba, "bonds", "cutoff_gap", path)?,
    };
    let invalid = |e: String| H5Error(format!("{shown}: {e}"));
    domain
        .validate()
        .map_err(|e| invalid(format!("/domain: {e}")))?;
    dem_geometry::check_sample_parts(
        &positions,
        &radii,
        &boundary,
        &bonds.pairs,
        &bonds.rest_length,
    )
    .map_err(|e| invalid(e.to_string()))?;
    dem_geometry::validate_elements(&positions, &radii).map_err(|e| invalid(e.to_string()))?;
    bonds.validate(n).map_err(|e| invalid(e.to_string()))?;
    let targets = targets_of(&r, path)?;
    let pa = r.attrs("packing")?;
    Ok(DomainData {
        domain,
        positions,
        radii,
        boundary,
        bonds,
        targets,
        seed: pa.get("seed").and_then(|v| v.as_u64()),
    })
}
