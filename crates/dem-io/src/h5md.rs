//! A run file's trajectory as an H5MD file (de Buyl, Colberg and Höfling, "H5MD:
//! a structured, efficient, and portable file format for molecular data",
//! Comput. Phys. Commun. 185 (2014) 1546; specification 1.1, with its `units`
//! module): the layout LAMMPS's `dump h5md`, MDAnalysis and VMD read.
//!
//! A run file keeps one group per frame, written as the run goes (a killed run
//! keeps every finished frame whole, and a resume drops the late ones). H5MD keeps
//! each quantity time-major, `[T, N, ...]`, which the HDF5 layer here can only
//! grow along a rank-1 dataset, so the trajectory is written after the run, from
//! its frames, into a file of its own (`dem export --format h5md`):
//!
//! - `/h5md`: `version` [1, 1], `author`, `creator` (`dem`, its version and
//!   commit), `modules/units` (`system` = "SI").
//! - `/particles/elements/FIELD/{step, time, value}` for each frame field, `value`
//!   `[T, N]`, `[T, N, k]` or `[T, N, 3, 3]` with its `unit` (H5MD's notation:
//!   `m s-1`, `kg m-3`); `position` always (the run must have written it);
//!   `radius`, `mass`, `id` as time-independent datasets `[N]`; `box` of dimension
//!   3 with non-periodic (`none`) boundaries.
//! - `/observables/COLUMN/{step, time, value}`: every series column;
//!   `/observables/bonds/FIELD/{step, time, value}` each bond field, `[T, N_b]` or
//!   `[T, N_b, 3]` (the beams are not particles).
//! - `/parameters`: the run file's root attributes (the scene, the time step,
//!   the plan), `/parameters/material`, and `/parameters/bonds/{pairs,
//!   rest_length}` (the beams, which H5MD's connectivity would need object
//!   references for).

use std::path::Path;

use crate::IoError;
use crate::h5::{Attr, Data, H5Reader, H5Writer};

/// The format this module reads: a run file's `format` attribute.
const RUN_FORMAT: &str = "dem-run";

/// The unit of the trajectory's positions. Metres keep the run file's numbers
/// bit for bit; nanometres are for readers that know only molecular lengths
/// (MDAnalysis 2.11's `H5MDReader` reads Å, nm, pm and fm, and no metre).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PositionUnit {
    /// `m`: the run file's values.
    #[default]
    Metre,
    /// `nm`: the run file's values times 1e9 (rounded once each).
    Nanometre,
}

impl PositionUnit {
    /// The factor from metres, and the unit's H5MD name.
    fn scale(self) -> (f64, &'static str) {
        match self {
            PositionUnit::Metre => (1.0, "m"),
            PositionUnit::Nanometre => (1e9, "nm"),
        }
    }
}

/// What [`write_h5md`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct H5mdSummary {
    /// Frames in the trajectory.
    pub frames: usize,
    /// Elements per frame.
    pub elements: usize,
    /// The frame fields, in file order.
    pub fields: Vec<String>,
    /// Series columns written as observables.
    pub observables: usize,
}

/// A unit as a run file's `units` attribute names it (`m/s`, `kg/m^3`, `N m`,
/// `1`), in H5MD's notation (`m s-1`, `kg m-3`, `N m`; `None` for a ratio, which
/// H5MD leaves without a unit).
pub fn h5md_unit(units: &str) -> Option<String> {
    let units = units.trim();
    if units.is_empty() || units == "1" {
        return None;
    }
    let (num, den) = units.split_once('/').unwrap_or((units, ""));
    let term = |t: &str, sign: &str| match t.split_once('^') {
        Some((base, p)) => format!("{base}{sign}{p}"),
        None if sign.is_empty() => t.to_string(),
        None => format!("{t}{sign}1"),
    };
    let mut parts: Vec<String> = num.split_whitespace().map(|t| term(t, "")).collect();
    parts.extend(den.split_whitespace().map(|t| term(t, "-")));
    Some(parts.join(" "))
}

/// The bytes the trajectory of `run` takes in memory while it is written: every
/// frame's fields at once (what a caller checks against the memory it has).
pub fn h5md_bytes(run: &Path) -> Result<usize, IoError> {
    let (r, _) = open_run(run)?;
    let frames = r.groups("frames")?;
    let Some(first) = frames.first() else {
        return Ok(0);
    };
    let mut per_frame = 0;
    for d in r.datasets(&format!("frames/{first}"))? {
        per_frame += r
            .shape(&format!("frames/{first}/{d}"))?
            .iter()
            .product::<usize>();
    }
    Ok(per_frame * frames.len() * 8)
}

/// The run file `run` and its root attributes; refuses another file.
fn open_run(
    run: &Path,
) -> Result<
    (
        H5Reader,
        std::collections::HashMap<String, hdf5_pure::AttrValue>,
    ),
    IoError,
> {
    let r = H5Reader::open(run)?;
    let root = r.attrs("")?;
    match root.get("format").and_then(|v| v.as_str()) {
        Some(RUN_FORMAT) => Ok((r, root)),
        other => Err(bad(
            run,
            format!(
                "format {:?} is not a run file's (\"{RUN_FORMAT}\", what `dem run` writes)",
                other.unwrap_or("none")
            ),
        )),
    }
}

fn bad(run: &Path, what: String) -> IoError {
    IoError::Input(format!("{}: {what}", run.display()))
}

/// Writes the trajectory and series of the run file `run` as the H5MD file `out`
/// (atomically: nothing under `out` until it is whole), positions in `unit`.
/// `author` is the H5MD author's name. Refuses a file that is not a run file, a
/// run without frames, and frames without positions.
pub fn write_h5md(
    run: &Path,
    out: &Path,
    author: &str,
    unit_of_position: PositionUnit,
) -> Result<H5mdSummary, IoError> {
    let (r, root) = open_run(run)?;
    let frames = r.groups("frames")?;
    if frames.is_empty() {
        return Err(bad(
            run,
            "the run has no frames to write as a trajectory".into(),
        ));
    }
    let first = format!("frames/{}", frames[0]);
    let mut fields = r.datasets(&first)?;
    if !fields.iter().any(|f| f == "position") {
        return Err(bad(
            run,
            "the frames have no `position`: an H5MD trajectory places the elements by it (add \"position\" to `output.fields`)".into(),
        ));
    }
    // Position first, as H5MD readers look for it.
    fields.sort_by_key(|f| f != "position");
    let n = r.shape("elements/radius")?.first().copied().unwrap_or(0);
    let mut steps = Vec::with_capacity(frames.len());
    let mut times = Vec::with_capacity(frames.len());
    for g in &frames {
        let a = r.attrs(&format!("frames/{g}"))?;
        let step = a.get("step").and_then(|v| v.as_u64());
        let time = a.get("time").and_then(|v| v.as_f64());
        let (Some(step), Some(time)) = (step, time) else {
            return Err(bad(
                run,
                format!("frame {g} has no `step` or `time` attribute"),
            ));
        };
        steps.push(step);
        times.push(time);
    }

    let mut w = H5Writer::new();
    w.attr("h5md", "version", Attr::I64s(vec![1, 1]));
    w.attr("h5md/author", "name", author);
    w.attr("h5md/creator", "name", "dem")
        .attr("h5md/creator", "version", crate::CODE_VERSION)
        .attr("h5md/creator", "commit", crate::CODE_COMMIT);
    w.attr("h5md/modules/units", "version", Attr::I64s(vec![1, 0]))
        .attr("h5md/modules/units", "system", "SI");

    let p = "particles/elements";
    w.attr(&format!("{p}/box"), "dimension", Attr::I64(3)).attr(
        &format!("{p}/box"),
        "boundary",
        Attr::Strs(vec!["none".into(); 3]),
    );
    let t = frames.len();
    for field in &fields {
        let shape = r.shape(&format!("{first}/{field}"))?;
        let mut units = r
            .dataset_attrs(&format!("{first}/{field}"))?
            .get("units")
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let (scale, name) = unit_of_position.scale();
        let scale = if field == "position" {
            units = name.to_string();
            scale
        } else {
            1.0
        };
        let per = shape.iter().product::<usize>();
        let mut value = Vec::with_capacity(per * t);
        for g in &frames {
            let path = format!("frames/{g}/{field}");
            let v = r.f64s(&path).map_err(|_| {
                bad(
                    run,
                    format!("frame {g} has no `{field}` as the first frame has"),
                )
            })?;
            if v.len() != per {
                return Err(bad(
                    run,
                    format!(
                        "/{path} holds {} values where the first frame's holds {per}",
                        v.len()
                    ),
                ));
            }
            if scale == 1.0 {
                value.extend(v);
            } else {
                value.extend(v.iter().map(|x| x * scale));
            }
        }
        let mut dims = vec![t];
        dims.extend(&shape);
        // A bond field is no particle's: an observable of the beams.
        let g = if field.starts_with("bond_") {
            format!("observables/bonds/{field}")
        } else {
            format!("{p}/{field}")
        };
        w.dataset(&g, "step", Data::U64(steps.clone()), &[t], vec![]);
        w.dataset(&g, "time", Data::F64(times.clone()), &[t], unit("s"));
        w.dataset(&g, "value", Data::F64(value), &dims, unit(&units));
    }
    w.dataset(
        p,
        "radius",
        Data::F64(r.f64s("elements/radius")?),
        &[n],
        unit("m"),
    );
    if r.exists("elements/mass") {
        w.dataset(
            p,
            "mass",
            Data::F64(r.f64s("elements/mass")?),
            &[n],
            unit("kg"),
        );
    }
    w.dataset(p, "id", Data::U64((0..n as u64).collect()), &[n], vec![]);

    let series_steps = r.u64s("series/step")?;
    let series_times = r.f64s("series/time")?;
    let rows = series_steps.len();
    let mut observables = 0;
    for column in r.datasets("series")? {
        if column == "step" || column == "time" {
            continue;
        }
        let path = format!("series/{column}");
        let v = r.f64s(&path)?;
        if v.len() != rows || series_times.len() != rows {
            return Err(bad(
                run,
                format!("/{path} has {} rows, /series/step {rows}", v.len()),
            ));
        }
        let a = r.dataset_attrs(&path)?;
        let units = a.get("units").and_then(|v| v.as_str()).unwrap_or("");
        let g = format!("observables/{column}");
        w.dataset(&g, "step", Data::U64(series_steps.clone()), &[rows], vec![]);
        w.dataset(
            &g,
            "time",
            Data::F64(series_times.clone()),
            &[rows],
            unit("s"),
        );
        let mut attrs = unit(units);
        if let Some(d) = a.get("description").and_then(|v| v.as_str()) {
            attrs.push(("description", Attr::from(d)));
        }
        w.dataset(&g, "value", Data::F64(v), &[rows], attrs);
        observables += 1;
    }

    for (k, v) in &root {
        if let Some(a) = Attr::from_hdf5(v) {
            w.attr("parameters", k, a);
        }
    }
    if let Ok(material) = r.attrs("material") {
        for (k, v) in &material {
            if let Some(a) = Attr::from_hdf5(v) {
                w.attr("parameters/material", k, a);
            }
        }
    }
    let nb = r.shape("bonds/rest_length")?.first().copied().unwrap_or(0);
    w.dataset(
        "parameters/bonds",
        "pairs",
        Data::U32(r.u32s("bonds/pairs")?),
        &[nb, 2],
        vec![(
            "description",
            Attr::from("element ids (0-based) of each beam"),
        )],
    );
    w.dataset(
        "parameters/bonds",
        "rest_length",
        Data::F64(r.f64s("bonds/rest_length")?),
        &[nb],
        unit("m"),
    );
    drop(r);
    w.write(out)
        .map_err(|e| IoError::Write(format!("cannot write {}: {e}", out.display())))?;
    Ok(H5mdSummary {
        frames: t,
        elements: n,
        fields,
        observables,
    })
}

/// The `unit` attribute of an H5MD dataset, absent for a ratio.
fn unit(units: &str) -> Vec<(&'static str, Attr)> {
    h5md_unit(units).map_or(vec![], |u| vec![("unit", Attr::from(u))])
}

#[cfg(test)]
mod tests {
    use super::h5md_unit;

    #[test]
    fn units_in_h5md_notation() {
        for (ours, theirs) in [
            ("m", Some("m")),
            ("m/s", Some("m s-1")),
            ("rad/s", Some("rad s-1")),
            ("N m", Some("N m")),
            ("m^3", Some("m3")),
            ("kg/m^3", Some("kg m-3")),
            ("Pa", Some("Pa")),
            ("1", None),
            ("", None),
        ] {
            assert_eq!(h5md_unit(ours).as_deref(), theirs, "{ours}");
        }
    }
}
