//! The pipeline a scene asks for: elements, beams, and (when loaded) the pressure
//! surface, composed into one force field; plus the integrator set up for it.
//!
//! A stage the scene does not ask for is not built: no pressure schedule, no
//! surface, no volume in the series.

use dem_bonds::{BeamBonds, LoadBuffers, set::Incidence};
use dem_geometry::{Surface, create_bonds, pack};
use dem_integrate::{
    BondStiffness, Condition, Elements, ForceField, Integrator, StableTimeStep, stable_time_step,
};
use nalgebra::{UnitQuaternion, Vector3};

use crate::domain_file::read_domain;
use crate::error::CliError;
use crate::scene::{DomainSource, Plan, Schedule, Selector, TimeStep};

/// The initial sample: what a run file stores, and what a resumed run rebuilds
/// its bonds from.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub positions: Vec<Vector3<f64>>,
    pub radii: Vec<f64>,
    pub boundary: Vec<bool>,
    pub pairs: Vec<[u32; 2]>,
    pub rest_length: Vec<f64>,
    /// The packing seed, when generated.
    pub seed: Option<u64>,
}

/// Builds the initial sample the plan describes.
pub fn build_sample(plan: &Plan) -> Result<Sample, CliError> {
    match &plan.domain {
        DomainSource::Packing {
            params,
            bonds,
            resolved,
        } => {
            let p = pack(params).map_err(|e| resolved.explain(e))?;
            let b = create_bonds(&p.positions, &p.radii, bonds).map_err(|e| resolved.explain(e))?;
            Ok(Sample {
                positions: p.positions,
                radii: p.radii,
                boundary: p.boundary,
                pairs: b.pairs,
                rest_length: b.rest_length,
                seed: Some(params.seed),
            })
        }
        DomainSource::File(path) => {
            let d = read_domain(path).map_err(|e| CliError::Input(format!("domain.file: {e}")))?;
            Ok(Sample {
                positions: d.positions,
                radii: d.radii,
                boundary: d.boundary,
                pairs: d.bonds.pairs,
                rest_length: d.bonds.rest_length,
                seed: d.seed,
            })
        }
        DomainSource::Explicit {
            positions,
            radii,
            pairs,
        } => {
            let positions: Vec<Vector3<f64>> =
                positions.iter().map(|p| Vector3::from(*p)).collect();
            // Listed elements: the boundary is the convex hull's vertices when the
            // centres span a volume, else every element.
            let boundary = match Surface::convex_hull(&positions) {
                Ok(s) => {
                    let mut b = vec![false; positions.len()];
                    s.vertices.iter().for_each(|&i| b[i as usize] = true);
                    b
                }
                Err(_) => vec![true; positions.len()],
            };
            let rest_length = pairs
                .iter()
                .map(|&[i, j]| (positions[j as usize] - positions[i as usize]).norm())
                .collect();
            Ok(Sample {
                positions,
                radii: radii.clone(),
                boundary,
                pairs: pairs.clone(),
                rest_length,
                seed: None,
            })
        }
    }
}

/// The force field of a run: beams, and the pressure on the outer surface.
pub struct Model {
    pub bonds: BeamBonds,
    pub incidence: Incidence,
    /// The fused pass's buffers; they keep every bond's force on end 1 of the last
    /// evaluation (the current state's) only when the virial stress needs it.
    pub loads: LoadBuffers,
    /// Present only when the scene loads the specimen with a pressure.
    pub pressure: Option<Pressure>,
    /// Present only when the scene asks for the virial stress.
    pub virial: Option<VirialStage>,
}

/// The virial stage: evaluated only when an output needs it.
pub struct VirialStage {
    pub params: dem_virial::VirialParams,
    /// Where `c` came from.
    pub shape_correction_origin: String,
    pub radii: Vec<f64>,
    pub boundary: Vec<bool>,
    pub out: dem_virial::Virial,
}

impl Model {
    /// The virial stress of the current state (Eq. 12), when the stage exists.
    pub fn update_virial(&mut self, positions: &[Vector3<f64>]) -> Option<&dem_virial::Virial> {
        let v = self.virial.as_mut()?;
        let loads = self
            .loads
            .bond_forces
            .as_deref()
            .expect("bond forces are kept when the virial stage exists");
        dem_virial::compute(
            &v.params,
            &self.incidence,
            &self.bonds.pairs,
            positions,
            &v.radii,
            &|b| loads[b],
            &mut v.out,
        );
        Some(&v.out)
    }
}

/// A pressure schedule on a surface.
pub struct Pressure {
    pub schedule: Schedule,
    pub surface: Surface,
    /// The enclosed volume at the start (m^3).
    pub volume0: f64,
}

impl ForceField for Model {
    fn loads(
        &mut self,
        time: f64,
        el: &Elements,
        force: &mut [Vector3<f64>],
        torque: &mut [Vector3<f64>],
    ) -> Result<(), String> {
        self.bonds
            .element_loads(
                &self.incidence,
                &el.position,
                &el.orientation,
                &mut self.loads,
                force,
                torque,
            )
            .map_err(|e| e.to_string())?;
        if let Some(p) = &self.pressure {
            p.surface
                .add_pressure_forces(&el.position, p.schedule.at(time), force);
        }
        Ok(())
    }
}

/// Everything a run steps: state, force field, integrator.
pub struct Run {
    pub elements: Elements,
    pub model: Model,
    pub integrator: Integrator,
    /// The stable time step estimate (none without bonds).
    pub stable: Option<StableTimeStep>,
    /// Whether `dt` is above the estimate (forced).
    pub forced: bool,
    /// Steps of the whole run.
    pub total_steps: u64,
    /// Element count of each condition, in scene order.
    pub condition_sizes: Vec<usize>,
}

/// The stiffnesses of every beam, for the stable step estimate.
pub fn stiffnesses(bonds: &BeamBonds) -> Vec<BondStiffness> {
    bonds
        .pairs
        .iter()
        .zip(bonds.sections())
        .map(|(&[i, j], s)| {
            let l = s.rest_length;
            BondStiffness {
                i,
                j,
                axial: s.young * s.area() / l,
                bending: s.young * s.inertia() / l,
                torsion: s.shear_modulus() * s.polar_inertia() / l,
                length: l,
            }
        })
        .collect()
}

/// Builds the run of `plan` on `sample` (at rest, in its initial state).
pub fn build_run(plan: &Plan, sample: &Sample) -> Result<Run, CliError> {
    let n = sample.positions.len();
    let m = &plan.material;
    let mut elements = Elements::spheres(&sample.positions, &sample.radii, m.density);
    let orientations = vec![UnitQuaternion::identity(); n];
    let mut bonds = BeamBonds::with_material(
        &sample.pairs,
        &sample.rest_length,
        &sample.radii,
        m.r_tilde,
        m.young,
        m.poisson,
        &sample.positions,
        &orientations,
    )
    .map_err(|e| CliError::Input(format!("the sample's bonds: {e}")))?;
    bonds.measure = plan.solver.measure;
    let incidence = bonds.incidence(n);

    let pressure = match &plan.pressure {
        None => None,
        Some(schedule) => {
            let surface = Surface::convex_hull(&sample.positions).map_err(|e| {
                CliError::Input(format!(
                    "{}: `loading.pressure` needs a closed outer surface through the element centres: {e}",
                    schedule.origin
                ))
            })?;
            let volume0 = surface.volume(&sample.positions);
            Some(Pressure {
                schedule: schedule.clone(),
                surface,
                volume0,
            })
        }
    };

    let stable = stable_time_step(&elements.mass, &elements.inertia, &stiffnesses(&bonds));
    let s = &plan.solver;
    let (dt, limit) = match (s.time_step, stable) {
        (TimeStep::Given(dt), Some(st)) => (dt, st.critical),
        (TimeStep::Given(dt), None) => (dt, f64::INFINITY),
        (TimeStep::Safety(f), Some(st)) => (f * st.critical, st.critical),
        (TimeStep::Safety(_), None) => {
            return Err(CliError::Input(format!(
                "{}: the sample has no bonds, so there is no stable time step to take a fraction of: give `solver.dt`",
                s.time_step_origin
            )));
        }
    };
    let forced = dt > limit;
    let mut integrator = match stable {
        // A given dt is checked against the estimate itself (safety 1): the bound
        // is rigorous for linear beams, the margin is the user's choice.
        Some(st) => Integrator::checked(dt, s.rotation, &st, 1.0, s.force_dt).map_err(|e| {
            CliError::Input(format!(
                "{}: `solver.dt`: {e} (`solver.force_dt = true`)",
                s.time_step_origin
            ))
        })?,
        None => Integrator::new(dt, s.rotation),
    };
    integrator.damping = s.damping;
    let total_steps = match s.end {
        crate::scene::End::Steps(k) => k,
        crate::scene::End::Duration(d) => (d / dt).ceil().max(1.0) as u64,
    };

    let mut condition_sizes = Vec::new();
    for c in &plan.conditions {
        let ids = select(&c.selector, sample, n)
            .map_err(|m| CliError::Input(format!("{}: `{}.elements`: {m}", c.origin, c.key)))?;
        if ids.is_empty() {
            return Err(CliError::Input(format!(
                "{}: `{}.elements` selects no element of the {n}",
                c.origin, c.key
            )));
        }
        condition_sizes.push(ids.len());
        integrator.conditions.push(Condition::new(ids, c.kind));
    }
    // Kinetic energy cannot exceed the work of the pressure, at most p_max V0, when
    // the pressure is all that loads the sample: ten times that is a runaway.
    if let Some(p) = &pressure
        && plan.conditions.is_empty()
    {
        let p_max = p
            .schedule
            .points
            .iter()
            .map(|q| q[1].abs())
            .fold(0.0, f64::max);
        if p_max > 0.0 {
            integrator.energy_ceiling = Some(10.0 * p_max * p.volume0);
        }
    }
    let virial = plan.virial.as_ref().map(|v| {
        // Eq. 15's n_mean: interior elements' mean bond count.
        let n_mean = dem_virial::n_mean(&incidence, &sample.boundary).unwrap_or(1.0);
        let (c, origin) = match &v.shape_correction {
            Some((c, o)) => (*c, o.to_string()),
            None => crate::calibration::shape_correction_for(n),
        };
        VirialStage {
            params: dem_virial::VirialParams {
                volume: v.volume,
                n_mean,
                shape_correction: c,
            },
            shape_correction_origin: origin,
            radii: sample.radii.clone(),
            boundary: sample.boundary.clone(),
            out: dem_virial::Virial::default(),
        }
    });
    // A scene pays only for what it uses: the per-bond forces only with the virial.
    let loads = if virial.is_some() {
        LoadBuffers::with_bond_forces()
    } else {
        LoadBuffers::default()
    };
    let mut model = Model {
        bonds,
        incidence,
        loads,
        pressure,
        virial,
    };
    integrator
        .initialize(&mut elements, &mut model)
        .map_err(|e| CliError::Failure(format!("initial loads: {e}")))?;
    Ok(Run {
        elements,
        model,
        integrator,
        stable,
        forced,
        total_steps,
        condition_sizes,
    })
}

/// The element ids a selector picks, ascending.
fn select(sel: &Selector, s: &Sample, n: usize) -> Result<Vec<u32>, String> {
    let pick = |f: &dyn Fn(usize) -> bool| (0..n).filter(|&i| f(i)).map(|i| i as u32).collect();
    Ok(match sel {
        Selector::Ids(ids) => {
            if let Some(&bad) = ids.iter().find(|&&i| i as usize >= n) {
                return Err(format!(
                    "id {bad} is not an element: the sample has ids 0..{}",
                    n - 1
                ));
            }
            let mut v = ids.clone();
            v.sort_unstable();
            v.dedup();
            v
        }
        Selector::Boundary => pick(&|i| s.boundary[i]),
        Selector::All => pick(&|_| true),
        Selector::HalfSpace(h) => {
            let (p, nrm) = (Vector3::from(h.point), Vector3::from(h.normal));
            pick(&|i| (s.positions[i] - p).dot(&nrm) >= 0.0)
        }
        Selector::Box(b) => pick(&|i| {
            (0..3).all(|k| {
                let x = s.positions[i][k];
                x >= b.min[k] && x <= b.max[k]
            })
        }),
        Selector::Shell(sh) => {
            let c = Vector3::from(sh.center);
            pick(&|i| {
                let d = (s.positions[i] - c).norm();
                d >= sh.inner && d <= sh.outer
            })
        }
    })
}
