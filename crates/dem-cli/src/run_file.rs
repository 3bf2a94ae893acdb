//! The run file written by `dem run` (layout: docs/output.md, "Run files").
//!
//! Written as the run goes: the header (scene, code version, seed, the initial
//! sample and bonds) first, atomically; then every series row, frame and checkpoint
//! is a commit, so a run killed at any moment leaves a file that opens, with
//! everything committed before the kill.

use std::path::{Path, PathBuf};

use dem_integrate::Elements;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::error::CliError;
use crate::h5::{Attr, Data, H5Editor, H5Reader, H5Writer};
use crate::model::{Run, Sample};
use crate::scene::{Field, Plan};

/// Value of the root attribute `format` of a run file.
pub const FORMAT: &str = "dem-run";
pub const FORMAT_VERSION: u64 = 1;

/// One row of the scalar series.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeriesRow {
    pub step: u64,
    pub time: f64,
    pub kinetic_energy: f64,
    /// Imposed pressure (Pa), enclosed volume (m^3), `(V - V0) / V0`: when loaded.
    pub pressure: Option<(f64, f64, f64)>,
    /// Specimen and boundary numerical pressure (Pa): with the virial stage.
    pub virial: Option<(f64, f64)>,
}

/// The state a run restarts from.
pub struct Checkpoint {
    pub step: u64,
    pub position: Vec<Vector3<f64>>,
    pub velocity: Vec<Vector3<f64>>,
    pub orientation: Vec<UnitQuaternion<f64>>,
    pub angular_velocity: Vec<Vector3<f64>>,
}

/// An open run file.
pub struct RunFile {
    editor: H5Editor,
    pub path: PathBuf,
    fields: Vec<Field>,
    /// Series rows not yet staged: they go in at the next commit, one append per
    /// column.
    rows: Vec<SeriesRow>,
}

fn flat3(v: &[Vector3<f64>]) -> Data {
    Data::F64(v.iter().flat_map(|p| [p.x, p.y, p.z]).collect())
}

fn flat4(q: &[UnitQuaternion<f64>]) -> Data {
    Data::F64(q.iter().flat_map(|q| [q.w, q.i, q.j, q.k]).collect())
}

fn units(u: &str) -> Vec<(&'static str, Attr)> {
    vec![("units", Attr::from(u))]
}

fn fail(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::Failure(format!("cannot write {}: {e}", path.display()))
}

/// Series columns: name, units.
fn columns(pressure: bool, virial: bool) -> Vec<(&'static str, &'static str)> {
    let mut c = vec![("time", "s"), ("kinetic_energy", "J")];
    if pressure {
        c.extend([
            ("pressure", "Pa"),
            ("volume", "m^3"),
            ("volume_change", "1 ((V - V0) / V0)"),
        ]);
    }
    if virial {
        c.extend([
            (
                "specimen_pressure",
                "Pa (mean virial pressure of all elements)",
            ),
            (
                "boundary_pressure",
                "Pa (mean virial pressure of boundary elements)",
            ),
        ]);
    }
    c
}

impl RunFile {
    /// Writes the header of a new run file at `path` (replacing any file there),
    /// then opens it for the run.
    pub fn create(path: &Path, plan: &Plan, sample: &Sample, run: &Run) -> Result<Self, CliError> {
        let mut w = H5Writer::new();
        let n = sample.positions.len();
        w.attr("", "format", FORMAT)
            .attr("", "format_version", FORMAT_VERSION)
            .attr("", "code", "dem")
            .attr("", "code_version", env!("CARGO_PKG_VERSION"))
            .attr("", "units", "SI (m, kg, s, N, Pa)")
            .attr("", "scene", plan.text.as_str())
            .attr("", "scene_file", plan.path.display().to_string())
            .attr("", "dt", run.integrator.dt)
            .attr("", "total_steps", run.total_steps)
            .attr("", "forced_time_step", run.forced)
            .attr(
                "",
                "fields",
                plan.output
                    .fields
                    .iter()
                    .map(|f| f.name())
                    .collect::<Vec<_>>()
                    .join(","),
            )
            .attr("", "rotation", format!("{:?}", run.integrator.rotation))
            .attr("", "measure", format!("{:?}", run.model.bonds.measure));
        if let Some(st) = run.stable {
            w.attr("", "stable_dt", st.critical);
        }
        if let Some(seed) = sample.seed {
            w.attr("", "seed", seed);
        }
        w.dataset(
            "elements",
            "position",
            flat3(&sample.positions),
            &[n, 3],
            units("m"),
        );
        w.dataset(
            "elements",
            "radius",
            Data::F64(sample.radii.clone()),
            &[n],
            units("m"),
        );
        // For the XDMF sidecar's point topology.
        w.dataset(
            "elements",
            "id",
            Data::U32((0..n as u32).collect()),
            &[n],
            vec![],
        );
        w.dataset(
            "elements",
            "boundary",
            Data::U8(sample.boundary.iter().map(|&b| b as u8).collect()),
            &[n],
            vec![],
        );
        w.dataset(
            "elements",
            "mass",
            Data::F64(run.elements.mass.clone()),
            &[n],
            units("kg"),
        );
        let nb = sample.pairs.len();
        w.dataset(
            "bonds",
            "pairs",
            Data::U32(sample.pairs.iter().flatten().copied().collect()),
            &[nb, 2],
            vec![],
        );
        w.dataset(
            "bonds",
            "rest_length",
            Data::F64(sample.rest_length.clone()),
            &[nb],
            units("m"),
        );
        let pressure = run.model.pressure.is_some();
        if let Some(p) = &run.model.pressure {
            let t = &p.surface.triangles;
            w.dataset(
                "surface",
                "triangles",
                Data::U32(t.iter().flatten().copied().collect()),
                &[t.len(), 3],
                vec![(
                    "description",
                    Attr::from("element ids, counter-clockwise seen from outside"),
                )],
            );
            w.attr("surface", "volume0", p.volume0);
        }
        if let Some(v) = &run.model.virial {
            w.attr("", "virial_volume", v.params.volume.name())
                .attr("", "shape_correction", v.params.shape_correction)
                .attr("", "n_mean", v.params.n_mean);
        }
        w.series("series", "step", Data::U64(vec![]), vec![]);
        for (name, u) in columns(pressure, run.model.virial.is_some()) {
            w.series("series", name, Data::F64(vec![]), units(u));
        }
        w.attr(
            "frames",
            "description",
            "one group per frame, named by its step",
        );
        w.write(path).map_err(|e| fail(path, e))?;
        let editor = H5Editor::open(path).map_err(|e| fail(path, e))?;
        Ok(RunFile {
            editor,
            path: path.to_path_buf(),
            fields: plan.output.fields.clone(),
            rows: Vec::new(),
        })
    }

    /// Adds a series row; it is written at the next [`commit`](Self::commit).
    pub fn series(&mut self, row: SeriesRow) {
        self.rows.push(row);
    }

    /// Series rows waiting for a commit.
    pub fn pending_rows(&self) -> usize {
        self.rows.len()
    }

    fn stage_rows(&mut self) -> Result<(), CliError> {
        if self.rows.is_empty() {
            return Ok(());
        }
        let e = &self.editor;
        let f = |err| fail(&self.path, err);
        let col = |g: fn(&SeriesRow) -> f64| Data::F64(self.rows.iter().map(g).collect());
        e.append(
            "series/step",
            &Data::U64(self.rows.iter().map(|r| r.step).collect()),
        )
        .map_err(f)?;
        e.append("series/time", &col(|r| r.time)).map_err(f)?;
        e.append("series/kinetic_energy", &col(|r| r.kinetic_energy))
            .map_err(f)?;
        if self.rows[0].pressure.is_some() {
            let p = |k: usize| {
                Data::F64(
                    self.rows
                        .iter()
                        .map(|r| r.pressure.map_or(f64::NAN, |t| [t.0, t.1, t.2][k]))
                        .collect(),
                )
            };
            e.append("series/pressure", &p(0)).map_err(f)?;
            e.append("series/volume", &p(1)).map_err(f)?;
            e.append("series/volume_change", &p(2)).map_err(f)?;
        }
        if self.rows[0].virial.is_some() {
            let v = |k: usize| {
                Data::F64(
                    self.rows
                        .iter()
                        .map(|r| r.virial.map_or(f64::NAN, |t| [t.0, t.1][k]))
                        .collect(),
                )
            };
            e.append("series/specimen_pressure", &v(0)).map_err(f)?;
            e.append("series/boundary_pressure", &v(1)).map_err(f)?;
        }
        self.rows.clear();
        Ok(())
    }

    /// Stages a frame of the requested fields (`virial`: the current virial, when
    /// the stage exists).
    pub fn frame(
        &self,
        step: u64,
        time: f64,
        el: &Elements,
        virial: Option<&dem_virial::Virial>,
    ) -> Result<(), CliError> {
        let g = format!("frames/{step:010}");
        let f = |err| fail(&self.path, err);
        self.editor.group(&g).map_err(f)?;
        self.editor.attr(&g, "step", step).map_err(f)?;
        self.editor.attr(&g, "time", time).map_err(f)?;
        let n = el.len();
        for field in &self.fields {
            let data = match field {
                Field::Position => flat3(&el.position),
                Field::Orientation => flat4(&el.orientation),
                Field::Velocity => flat3(&el.velocity),
                Field::AngularVelocity => flat3(&el.angular_velocity),
                Field::Force => flat3(&el.force),
                Field::Torque => flat3(&el.torque),
                Field::Stress => Data::F64(
                    virial
                        .map(|v| v.stress.iter().flatten().copied().collect())
                        .unwrap_or_default(),
                ),
                Field::Pressure => {
                    Data::F64(virial.map(|v| v.pressure.clone()).unwrap_or_default())
                }
            };
            let shape = if field.width() == 1 {
                vec![n]
            } else {
                vec![n, field.width()]
            };
            self.editor
                .dataset(
                    &format!("{g}/{}", field.name()),
                    data,
                    &shape,
                    units(field.units()),
                )
                .map_err(f)?;
        }
        Ok(())
    }

    /// Stages the restart state, replacing the previous one.
    pub fn checkpoint(&self, step: u64, time: f64, el: &Elements) -> Result<(), CliError> {
        let f = |err| fail(&self.path, err);
        let e = &self.editor;
        if e.exists("checkpoint") {
            e.delete("checkpoint").map_err(f)?;
        }
        e.group("checkpoint").map_err(f)?;
        e.attr("checkpoint", "step", step).map_err(f)?;
        e.attr("checkpoint", "time", time).map_err(f)?;
        let n = el.len();
        e.dataset(
            "checkpoint/position",
            flat3(&el.position),
            &[n, 3],
            units("m"),
        )
        .map_err(f)?;
        e.dataset(
            "checkpoint/velocity",
            flat3(&el.velocity),
            &[n, 3],
            units("m/s"),
        )
        .map_err(f)?;
        e.dataset(
            "checkpoint/orientation",
            flat4(&el.orientation),
            &[n, 4],
            units("1"),
        )
        .map_err(f)?;
        e.dataset(
            "checkpoint/angular_velocity",
            flat3(&el.angular_velocity),
            &[n, 3],
            units("rad/s"),
        )
        .map_err(f)
    }

    /// Makes everything staged, and the waiting series rows, durable, atomically.
    pub fn commit(&mut self) -> Result<(), CliError> {
        self.stage_rows()?;
        self.editor.commit().map_err(|e| fail(&self.path, e))
    }

    pub fn close(mut self) -> Result<(), CliError> {
        self.stage_rows()?;
        let path = self.path.clone();
        self.editor.close().map_err(|e| fail(&path, e))
    }

    /// Reopens the run file of `plan` to continue it: checks that it is this
    /// scene's, drops the series rows and frames written after its checkpoint,
    /// and returns its initial sample and the checkpoint.
    pub fn resume(path: &Path, plan: &Plan) -> Result<(Self, Sample, Checkpoint), CliError> {
        let bad = |m: String| CliError::Input(format!("--resume: {}: {m}", path.display()));
        let r = H5Reader::open(path).map_err(|e| bad(e.0))?;
        let root = r.attrs("").map_err(|e| bad(e.0))?;
        if root.get("format").and_then(|v| v.as_str()) != Some(FORMAT) {
            return Err(bad(format!("not a dem run file (format = \"{FORMAT}\")")));
        }
        if root.get("scene").and_then(|v| v.as_str()) != Some(plan.text.as_str()) {
            return Err(bad(format!(
                "the scene {} is not the one this file was run with (its text differs from the root attribute `scene`); a resumed run must use the same scene",
                plan.path.display()
            )));
        }
        if !r.exists("checkpoint") {
            return Err(bad(
                "no checkpoint yet (the run stopped before its first one): start it again without --resume".into(),
            ));
        }
        let read3 = |p: &str| -> Result<Vec<Vector3<f64>>, CliError> {
            Ok(r.f64s(p)
                .map_err(|e| bad(e.0))?
                .chunks_exact(3)
                .map(|c| Vector3::new(c[0], c[1], c[2]))
                .collect())
        };
        let n_pairs = r.u32s("bonds/pairs").map_err(|e| bad(e.0))?;
        let sample = Sample {
            positions: read3("elements/position")?,
            radii: r.f64s("elements/radius").map_err(|e| bad(e.0))?,
            boundary: r
                .u8s("elements/boundary")
                .map_err(|e| bad(e.0))?
                .into_iter()
                .map(|b| b != 0)
                .collect(),
            pairs: n_pairs.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
            rest_length: r.f64s("bonds/rest_length").map_err(|e| bad(e.0))?,
            seed: root.get("seed").and_then(|v| v.as_u64()),
        };
        let ck = r.attrs("checkpoint").map_err(|e| bad(e.0))?;
        let step = ck
            .get("step")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| bad("checkpoint without a step".into()))?;
        let checkpoint = Checkpoint {
            step,
            position: read3("checkpoint/position")?,
            velocity: read3("checkpoint/velocity")?,
            orientation: r
                .f64s("checkpoint/orientation")
                .map_err(|e| bad(e.0))?
                .chunks_exact(4)
                .map(|c| UnitQuaternion::new_unchecked(Quaternion::new(c[0], c[1], c[2], c[3])))
                .collect(),
            angular_velocity: read3("checkpoint/angular_velocity")?,
        };
        let n = sample.positions.len();
        if [
            checkpoint.position.len(),
            checkpoint.velocity.len(),
            checkpoint.orientation.len(),
            checkpoint.angular_velocity.len(),
        ] != [n; 4]
        {
            return Err(bad("the checkpoint does not match the sample".into()));
        }
        // What was written after the checkpoint is written again by the resumed run.
        let steps = r.u64s("series/step").map_err(|e| bad(e.0))?;
        let keep = steps.iter().take_while(|&&s| s <= step).count();
        let pressure = r.exists("surface");
        let virial = root.contains_key("virial_volume");
        let mut truncated = Vec::new();
        if keep < steps.len() {
            truncated.push(("step".to_string(), Data::U64(steps[..keep].to_vec()), ""));
            for (name, u) in columns(pressure, virial) {
                let v = r.f64s(&format!("series/{name}")).map_err(|e| bad(e.0))?;
                truncated.push((name.to_string(), Data::F64(v[..keep].to_vec()), u));
            }
        }
        let late_frames: Vec<String> = r
            .groups("frames")
            .map_err(|e| bad(e.0))?
            .into_iter()
            .filter(|g| g.parse::<u64>().is_ok_and(|s| s > step))
            .collect();
        drop(r);
        let editor = H5Editor::open(path).map_err(|e| bad(e.0))?;
        let f = |e: crate::h5::H5Error| fail(path, e);
        for g in &late_frames {
            editor.delete(&format!("frames/{g}")).map_err(f)?;
        }
        if !truncated.is_empty() {
            // Replaced in the same commit: a kill in between keeps the old rows.
            editor.delete("series").map_err(f)?;
            editor.group("series").map_err(f)?;
            for (name, data, u) in truncated {
                editor
                    .series(
                        &format!("series/{name}"),
                        data,
                        if u.is_empty() { vec![] } else { units(u) },
                    )
                    .map_err(f)?;
            }
        }
        editor.commit().map_err(f)?;
        let fields = root
            .get("fields")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .split(',')
            .filter_map(|name| Field::ALL.iter().copied().find(|f| f.name() == name))
            .collect();
        Ok((
            RunFile {
                editor,
                path: path.to_path_buf(),
                fields,
                rows: Vec::new(),
            },
            sample,
            checkpoint,
        ))
    }
}
