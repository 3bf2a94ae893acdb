//! A scene's plan mapped onto `dem-sim`: the sample, the setup, the simulation;
//! the library's errors given the scene's file, line and key.

use dem_sim::{Condition, Loading, Sample, SimError, Simulation, Solver, VirialSettings};
use nalgebra::Vector3;

use crate::error::SceneError;
use crate::{DomainSource, End, Scene};

/// Builds the initial sample the plan describes (a packing refused first if its
/// arrays need more memory than the machine has available).
pub fn build_sample(plan: &Scene) -> Result<Sample, SceneError> {
    build_sample_until(plan, || true)
}

/// [`build_sample`], with a packing that stops (as [`SceneError::Interrupted`])
/// when `keep_going` returns false: a Ctrl-C.
pub fn build_sample_until(
    plan: &Scene,
    keep_going: impl Fn() -> bool,
) -> Result<Sample, SceneError> {
    build_sample_observed(plan, |_| {}, keep_going)
}

/// [`build_sample_until`], handing `observe` the packing's progress (when the
/// scene packs its sample).
pub fn build_sample_observed(
    plan: &Scene,
    observe: impl FnMut(&dem_geometry::PackingStats),
    keep_going: impl Fn() -> bool,
) -> Result<Sample, SceneError> {
    match &plan.domain {
        DomainSource::Packing {
            params,
            bonds,
            resolved,
        } => {
            crate::check_memory(
                params.memory_estimate(),
                "the scene's packing",
                "fewer elements (`domain.packing.n`)",
            )?;
            Sample::pack_observed(params, bonds, observe, keep_going).map_err(|e| match e {
                dem_sim::SampleError::Packing(g) => resolved.explain(g),
                other => SceneError::Failure(format!("the packing: {other}")),
            })
        }
        DomainSource::File(path) => {
            let d = dem_io::read_domain(path)
                .map_err(|e| SceneError::Input(format!("domain.file: {e}")))?;
            let s = Sample::new(
                d.positions,
                d.radii,
                d.boundary,
                d.bonds.pairs,
                d.bonds.rest_length,
            )
            .map_err(|e| SceneError::Input(format!("domain.file {}: {e}", path.display())))?;
            Ok(match d.seed {
                Some(seed) => s.with_seed(seed),
                None => s,
            })
        }
        DomainSource::Explicit {
            positions,
            radii,
            pairs,
        } => Sample::listed(
            positions.iter().map(|p| Vector3::from(*p)).collect(),
            radii.clone(),
            pairs.clone(),
        )
        .map_err(|e| {
            let key = match e {
                dem_sim::SampleError::Coincident { .. } => "domain.bonds",
                _ => "domain",
            };
            SceneError::Input(format!("{}: `{key}`: {e}", plan.domain_origin))
        }),
    }
}

/// The shape correction of the virial stage and where it came from, for
/// `sample`: the scene's, or the shipped study's at the sample's boundary
/// fraction (refused outside what it measured).
pub fn shape_correction(
    plan: &Scene,
    sample: &Sample,
) -> Result<Option<(f64, String)>, SceneError> {
    let Some(v) = plan.virial.as_ref() else {
        return Ok(None);
    };
    Ok(Some(match &v.shape_correction {
        Some((c, o)) => (*c, o.to_string()),
        None if v.volume != dem_virial::EffectiveVolume::ShapeCorrected => (1.0, String::new()),
        None => crate::calibration::shape_correction_for(v.scope, sample.boundary_fraction())
            .map_err(|m| SceneError::Input(format!("{}: `virial`: {m}", v.origin)))?,
    }))
}

/// The setup of a plan for `sample`.
pub fn setup(plan: &Scene, sample: &Sample) -> Result<dem_sim::Setup, SceneError> {
    let s = &plan.solver;
    let mut setup = dem_sim::Setup::new(plan.material);
    setup.loading = Loading {
        pressure: plan.pressure.as_ref().map(|p| p.schedule.clone()),
        conditions: plan
            .conditions
            .iter()
            .map(|c| Condition {
                elements: c.selector.clone(),
                kind: c.kind,
                axes: c.axes,
                ramp: c.ramp.clone(),
                share: c.share.clone(),
            })
            .collect(),
        initial: plan.initial.iter().map(|i| i.motion.clone()).collect(),
        probes: plan.probes.iter().map(|p| p.probe.clone()).collect(),
        indenter: plan.indenter.as_ref().map(|i| i.loading.clone()),
    };
    setup.solver = Solver {
        time_step: s.time_step,
        rotation: s.rotation,
        measure: s.measure,
        estimate: s.estimate,
        damping: s.damping,
    };
    setup.virial = plan.virial.as_ref().map(|v| VirialSettings {
        volume: v.volume,
        shape_correction: 1.0,
    });
    if let Some(v) = setup.virial.as_mut() {
        v.shape_correction = shape_correction(plan, sample)?.map_or(1.0, |c| c.0);
    }
    setup.energy_tolerance = s.energy_tolerance;
    setup.stop = s.stop;
    Ok(setup)
}

/// Builds the simulation of `plan` on `sample` (at rest, in its initial state).
pub fn build_run(plan: &Scene, sample: Sample) -> Result<Simulation, SceneError> {
    let setup = setup(plan, &sample)?;
    let origin = &plan.solver.time_step_origin;
    let stages = stages(plan, &sample)?;
    Simulation::with_stages(sample, setup, stages).map_err(|e| match e {
        SimError::TimeStep(t) => SceneError::Input(format!(
            "{origin}: `solver.dt`: {t} (`solver.force_dt = true`)"
        )),
        SimError::NoStableTimeStep => SceneError::Input(format!("{origin}: {e}: give `solver.dt`")),
        SimError::Selection {
            what: "initial motion",
            index,
            message,
        } => {
            let i = &plan.initial[index];
            SceneError::Input(format!("{}: `{}.elements`: {message}", i.origin, i.key))
        }
        SimError::Selection {
            what: "probe",
            index,
            message,
        } => {
            let p = &plan.probes[index];
            SceneError::Input(format!("{}: `{}.elements`: {message}", p.origin, p.key))
        }
        SimError::Selection { index, message, .. } => {
            let c = &plan.conditions[index];
            let sep = if message.starts_with("selects") {
                " "
            } else {
                ": "
            };
            SceneError::Input(format!("{}: `{}.elements`{sep}{message}", c.origin, c.key))
        }
        SimError::Surface(m) => SceneError::Input(format!(
            "{}: `loading.pressure` needs a closed outer surface around the elements: {m}",
            plan.pressure
                .as_ref()
                .map_or(String::new(), |p| p.origin.to_string())
        )),
        SimError::Bonds(b) => SceneError::Input(format!("the sample's bonds: {b}")),
        SimError::Parameter(p) => match p.name.as_str() {
            "young" | "density" | "r_tilde" | "poisson" => SceneError::Input(format!(
                "{}: `material.{}` = {} is not allowed: expected {}",
                plan.material_origin, p.name, p.value, p.allowed
            )),
            name if name.starts_with("indenter.") && plan.indenter.is_some() => {
                let i = plan.indenter.as_ref().expect("an indenter");
                let k = &name["indenter.".len()..];
                SceneError::Input(format!(
                    "{}: `{}.{k}` = {} is not allowed: expected {}",
                    i.origin_of(k),
                    i.key,
                    p.value,
                    p.allowed
                ))
            }
            "loading" => SceneError::Input(format!(
                "{}: the loads and initial motion give {}; expected {}",
                plan.pressure
                    .as_ref()
                    .map_or(plan.path.display().to_string(), |p| p.origin.to_string()),
                p.value,
                p.allowed
            )),
            _ => SceneError::Input(format!("{}: {p}", plan.path.display())),
        },
        SimError::Sample(e @ dem_sim::SampleError::Coincident { .. }) => {
            SceneError::Input(format!("{}: `domain.bonds`: {e}", plan.domain_origin))
        }
        other => SceneError::Failure(format!("initial loads: {other}")),
    })
}

/// The densification's pressure ratio on `sample` and where it came from: the
/// scene's, or the interior's, computed: the interior elements read the imposed
/// pressure times their own `c` (the shape correction study's, at the sample's
/// boundary fraction) over the run's `c`, whatever the pressure
/// (docs/densification.md).
pub fn pressure_ratio(
    plan: &Scene,
    sample: &Sample,
) -> Result<Option<(dem_densify::PressureRatio, String)>, SceneError> {
    let Some(d) = &plan.densification else {
        return Ok(None);
    };
    if let Some((n, at)) = &d.pressure_ratio_elements
        && *n != sample.len() as u64
    {
        return Err(SceneError::Input(format!(
            "{at}: `pressure_ratio.elements` = {n}: the ratio was measured on a sample of {n} elements, and this scene's has {}: expected the ratio of this sample (or no `elements`)",
            sample.len()
        )));
    }
    if let Some(r) = &d.pressure_ratio {
        return Ok(Some(r.clone()));
    }
    let (c, _) = shape_correction(plan, sample)?.unwrap_or((1.0, String::new()));
    let scope = plan.virial.as_ref().map_or(Default::default(), |v| v.scope);
    crate::calibration::interior_pressure_ratio(scope, sample.boundary_fraction(), c)
        .map(Some)
        .map_err(|m| SceneError::Input(format!("{}: {m}", d.origin)))
}

/// The plan's stages on `sample`: what its tables ask for, nothing else.
pub fn stages(plan: &Scene, sample: &Sample) -> Result<Vec<Box<dyn dem_sim::Stage>>, SceneError> {
    let mut stages: Vec<Box<dyn dem_sim::Stage>> = Vec::new();
    if let Some(d) = &plan.densification {
        let (ratio, _) = pressure_ratio(plan, sample)?.expect("a densification");
        stages.push(Box::new(dem_sim::Densification::new(
            sample,
            dem_sim::DensificationSettings {
                law: d.law.clone(),
                reading: d.reading,
                local: d.local,
                pressure_ratio: ratio,
                properties: d.properties.as_ref().map(|p| p.0.clone()),
                every: d.every,
                skin: plan.material.skin,
            },
        )));
    }
    Ok(stages)
}

/// The run's step count at time step `dt`, at most [`dem_sim::MAX_STEPS`].
pub fn total_steps(plan: &Scene, dt: f64) -> Result<u64, SceneError> {
    let steps = match plan.solver.end {
        End::Steps(k) => k,
        End::Duration(d) => dem_sim::steps_for(d, dt).map_err(|e| {
            SceneError::Input(format!(
                "{}: `solver.{}` = {} is not allowed: expected {}",
                plan.solver.end_origin, e.name, e.value, e.allowed
            ))
        })?,
    };
    if steps > dem_sim::MAX_STEPS {
        return Err(SceneError::Input(format!(
            "{}: `solver.steps` = {steps} is not allowed: expected at most {} steps",
            plan.solver.end_origin,
            dem_sim::MAX_STEPS
        )));
    }
    Ok(steps)
}
