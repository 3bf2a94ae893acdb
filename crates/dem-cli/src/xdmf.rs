//! The XDMF sidecar (`FILE.xdmf` beside `FILE.h5`) through which ParaView opens a
//! run: one point per element, with its radius and the frame's fields, one grid per
//! frame in a temporal collection; with bond fields, a second collection of one
//! line cell per beam carrying them. The data stay in the HDF5 file; the sidecar only
//! points at them, and is rewritten (atomically) after each frame.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use crate::error::CliError;
use crate::scene::Field;
use dem_io::h5::H5Reader;

/// `run.h5` -> `run.xdmf`.
pub fn sidecar(h5: &Path) -> PathBuf {
    h5.with_extension("xdmf")
}

/// Steps and times of the frames of a run file, up to `upto` (for a resumed run).
pub fn frames_in(h5: &Path, upto: u64) -> Result<Vec<(u64, f64)>, CliError> {
    let r = H5Reader::open(h5).map_err(|e| CliError::Failure(e.0))?;
    let mut out = Vec::new();
    for g in r.groups("frames").map_err(|e| CliError::Failure(e.0))? {
        let Ok(step) = g.parse::<u64>() else { continue };
        if step > upto {
            continue;
        }
        let time = r
            .attrs(&format!("frames/{g}"))
            .map_err(|e| CliError::Failure(e.0))?
            .get("time")
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN);
        out.push((step, time));
    }
    Ok(out)
}

/// Writes the sidecar of `h5` for `n` elements and the given frames.
pub fn write(
    h5: &Path,
    fields: &[Field],
    n: usize,
    bonds: usize,
    frames: &[(u64, f64)],
) -> Result<(), CliError> {
    let name = h5
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let item = |dims: &str, number: &str, precision: u8, path: &str| {
        format!(
            "<DataItem Dimensions=\"{dims}\" NumberType=\"{number}\" Precision=\"{precision}\" Format=\"HDF\">{name}:{path}</DataItem>"
        )
    };
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\" ?>");
    let _ = writeln!(s, "<Xdmf Version=\"3.0\">");
    let _ = writeln!(s, " <Domain>");
    // A temporal collection: per frame, a grid of the frame's time, `topology`,
    // the frame's positions as geometry, and the attributes `attributes(group)`.
    let collection = |s: &mut String,
                      name: &str,
                      grid: &dyn Fn(u64) -> String,
                      topology: &str,
                      attributes: &dyn Fn(&str) -> String| {
        let _ = writeln!(
            s,
            "  <Grid Name=\"{name}\" GridType=\"Collection\" CollectionType=\"Temporal\">"
        );
        for &(step, time) in frames {
            let g = format!("/frames/{step:010}");
            let _ = writeln!(s, "   <Grid Name=\"{}\" GridType=\"Uniform\">", grid(step));
            let _ = writeln!(s, "    <Time Value=\"{time:e}\"/>");
            let _ = writeln!(s, "    {topology}");
            let _ = writeln!(
                s,
                "    <Geometry GeometryType=\"XYZ\">{}</Geometry>",
                item(&format!("{n} 3"), "Float", 8, &format!("{g}/position"))
            );
            s.push_str(&attributes(&g));
            let _ = writeln!(s, "   </Grid>");
        }
        let _ = writeln!(s, "  </Grid>");
    };
    let attribute = |name: &str, kind: &str, center: &str, dims: &str, g: &str| {
        format!(
            "    <Attribute Name=\"{name}\" AttributeType=\"{kind}\" Center=\"{center}\">{}</Attribute>\n",
            item(dims, "Float", 8, &format!("{g}/{name}"))
        )
    };
    collection(
        &mut s,
        "elements",
        &|step| format!("step {step}"),
        &format!(
            "<Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\">{}</Topology>",
            item(&n.to_string(), "UInt", 4, "/elements/id")
        ),
        &|g| {
            let mut a = attribute("radius", "Scalar", "Node", &n.to_string(), "/elements");
            for f in fields
                .iter()
                .filter(|f| **f != Field::Position && !f.is_bond())
            {
                // The stress as the nine entries: ParaView's readers disagree on
                // the order of `Tensor6`'s six (docs/output.md).
                let (kind, dims) = match f.width() {
                    1 => ("Scalar", n.to_string()),
                    3 => ("Vector", format!("{n} 3")),
                    9 => ("Tensor", format!("{n} 3 3")),
                    w => ("Matrix", format!("{n} {w}")),
                };
                a.push_str(&attribute(f.name(), kind, "Node", &dims, g));
            }
            a
        },
    );
    // The beams, with the bond fields: one line cell per bond between its two
    // elements' positions of the frame.
    let bond_fields: Vec<&Field> = fields.iter().filter(|f| f.is_bond()).collect();
    if !bond_fields.is_empty() {
        collection(
            &mut s,
            "bonds",
            &|step| format!("bonds at step {step}"),
            &format!(
                "<Topology TopologyType=\"Polyline\" NumberOfElements=\"{bonds}\" NodesPerElement=\"2\">{}</Topology>",
                item(&format!("{bonds} 2"), "UInt", 4, "/bonds/pairs")
            ),
            &|g| {
                let mut a = String::new();
                for f in &bond_fields {
                    let (kind, dims) = match f.width() {
                        1 => ("Scalar", bonds.to_string()),
                        w => ("Vector", format!("{bonds} {w}")),
                    };
                    a.push_str(&attribute(f.name(), kind, "Cell", &dims, g));
                }
                a
            },
        );
    }
    let _ = writeln!(s, " </Domain>");
    let _ = writeln!(s, "</Xdmf>");
    let target = sidecar(h5);
    dem_io::files::write_atomically(&target, |tmp| std::fs::write(tmp, s))
        .map_err(|e| CliError::Failure(format!("cannot write {}: {e}", target.display())))
}
