//! The predictive-corrective densification as a stage (docs/densification.md;
//! Jebahi et al. 2017, Eq. 18-24): every step, each element's volumetric strain
//! and virial pressure go through [`dem_densify::Densifier`], and its answer is
//! returned into the bonds in the chosen [`Reading`]:
//!
//! - force correction: each bond's force along its axis is scaled by its ratio
//!   (Eq. 23, the mean of its two ends'), added as opposite forces at its two ends.
//!   Only the axial component is scaled: the pressure reads nothing else
//!   (`tr(l (x) f) = l . f`), and a central pair keeps both momenta;
//! - rest length: bonds touching an element whose permanent strain grew get the
//!   shorter rest length `l_0 (f_i + f_j)/2`, `f = (1 - eps_p)^(1/3)`.
//!
//! With a [`PropertyTable`], the bonds touching a densifying element also take the
//! densified glass's parameters: `r_tilde` and `E_mu` of each end from the table
//! (Eq. 7), their means for the bond (Eq. 24).

use dem_densify::{
    Densifier, LocalState, PressureRatio, PropertyTable, Reading, ReferenceLaw, rest_length_factor,
};
use std::ops::Range;

use dem_bonds::{BeamBonds, Incidence};
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::calibration::Calibration;
use crate::sample::Sample;
use crate::stage::{Needs, Stage, StageContext, StageState};

/// Elements per parallel task (fixed: results do not depend on the thread count).
const CHUNK: usize = 1024;

/// What the densification of a run is built from.
#[derive(Clone, Debug, PartialEq)]
pub struct DensificationSettings {
    /// The reference law each element follows.
    pub law: ReferenceLaw,
    /// How its answer is returned into the bonds.
    pub reading: Reading,
    /// Which pressure and strain of an element the law reads.
    pub local: LocalState,
    /// The ratio of numerical to imposed pressure the law's pressures are read
    /// through.
    pub pressure_ratio: PressureRatio,
    /// The bond parameters of the densified glass (Eq. 7, 24); `None` keeps the
    /// pristine ones.
    pub properties: Option<PropertyTable>,
    /// The rest-length reading runs at every this many steps (1: every step); the
    /// force correction runs at every step whatever this is (its forces are the
    /// step's).
    pub every: u64,
    /// The run's [`Material::skin`](crate::Material::skin): with evolving
    /// properties, the bonds of the skin keep this factor on the densified `E_mu`.
    pub skin: f64,
}

impl DensificationSettings {
    /// The rest-length reading's default cadence, in steps (docs/densification.md:
    /// the permanent change moves by less than 0.01 points from 1 to 4).
    pub const EVERY: u64 = 4;

    /// The settings of a run of `material` densifying along `law`, as a scene's
    /// `[densification]` table with only its law gives them: the default reading
    /// and local state, every [`EVERY`](Self::EVERY) steps, the densified bond
    /// parameters through `calibration` in [`PropertyMapping::DEFAULT`], and the
    /// law's pressures read through `pressure_ratio` (which has no neutral default:
    /// a scene's is the interior's, computed from the shape correction study).
    pub fn new(
        law: ReferenceLaw,
        calibration: &Calibration,
        pressure_ratio: PressureRatio,
        material: &crate::Material,
    ) -> Result<DensificationSettings, PropertyError> {
        let (table, _) = property_table(&law, calibration, PropertyMapping::DEFAULT)?;
        Ok(DensificationSettings {
            law,
            reading: Reading::default(),
            local: LocalState::default(),
            pressure_ratio,
            properties: Some(table),
            every: DensificationSettings::EVERY,
            skin: material.skin,
        })
    }
}

/// How the densified glass's `E(s)` and `nu(s)` (the law's, `s` the densified
/// fraction) become bond parameters `(r_tilde, E_mu)` through a calibration
/// (Eq. 7). The paper maps both; on this packing `nu_M` is reached only by thinning
/// the beams (`nu_M` 0.2455 needs `r_tilde` 0.2), which takes away their bending
/// and torsion (0.19 of the pristine bending stiffness at saturation), and the
/// surface elements held up by tangential bonds lose their support: so `nu` is
/// held from some point on, and the mappings differ in where (docs/densification.md
/// measures each).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PropertyMapping {
    /// `E(s)` alone: `nu_M` stays the pristine one, so `r_tilde` does not change and
    /// `E_mu` follows `E(s)`. Gives up the rise of `nu` (the unloading branch's bulk
    /// modulus rises by `E`'s gain only).
    Young,
    /// `E(s)` and `nu(s)`, `nu` held where `r_tilde` reaches this floor.
    RTildeFloor(f64),
    /// `E(s)` and `nu(s)` to the calibrated range's end (`r_tilde` down to the
    /// sweep's lowest).
    CalibratedRange,
}

impl PropertyMapping {
    /// The default: `E` and `nu`, `nu` held where `r_tilde` reaches 0.5. Measured
    /// on the main job (docs/densification.md): it keeps the bending support
    /// (`CalibratedRange`, down to the sweep's 0.2, spun an element loose in
    /// unloading) and gives the law's unloading bulk modulus within 2 % (`Young`,
    /// `nu` held pristine: -7 %).
    pub const DEFAULT: PropertyMapping = PropertyMapping::RTildeFloor(Self::DEFAULT_FLOOR);

    /// The floor of [`DEFAULT`](Self::DEFAULT), and of `RTildeFloor` in a scene
    /// that names the mapping without a floor.
    pub const DEFAULT_FLOOR: f64 = 0.5;

    /// The name in a scene (`densification.properties`).
    pub fn name(self) -> &'static str {
        match self {
            PropertyMapping::Young => "young",
            PropertyMapping::RTildeFloor(_) => "r_tilde_floor",
            PropertyMapping::CalibratedRange => "calibrated_range",
        }
    }
}

/// Where the evolving Poisson's ratio is held.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoissonClamp {
    /// The law's `nu` at saturation.
    pub asked: f64,
    /// The largest `nu_M` used, from `from_fraction` on.
    pub used: f64,
    /// The densified fraction from which `nu` is held.
    pub from_fraction: f64,
    /// The mapping that holds it.
    pub mapping: PropertyMapping,
}

/// Why the densified glass has no bond parameters through a calibration.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PropertyError {
    /// `PropertyMapping::RTildeFloor`'s floor outside the swept `r_tilde`.
    #[error("the r_tilde floor {floor} is outside the calibrated r_tilde {lo}..{hi}")]
    Floor {
        /// The floor asked for.
        floor: f64,
        /// The calibration's lowest `r_tilde`.
        lo: f64,
        /// Its highest.
        hi: f64,
    },
    /// A densified state the calibration does not reach (the calibration's refusal).
    #[error("{0}")]
    Unreachable(String),
}

/// The bond parameters of the law's densified glass through `calibration` (Eq. 7)
/// in `mapping`: `E(s)` and `nu(s)` at 65 fractions, `nu` held at the mapping's
/// cap (the beam network cannot reach the law's without losing its bending; the
/// pressure is the law's in the force correction and the yield's in the
/// rest-length reading, so only the deviatoric stiffness is affected), and said so.
pub fn property_table(
    law: &ReferenceLaw,
    calibration: &Calibration,
    mapping: PropertyMapping,
) -> Result<(PropertyTable, Option<PoissonClamp>), PropertyError> {
    let (lo, hi) = calibration.poisson_range();
    let (nu0, gain) = (law.spec().poisson, law.spec().poisson_gain);
    let cap = match mapping {
        PropertyMapping::Young => nu0,
        PropertyMapping::RTildeFloor(floor) => {
            let (r_lo, r_hi) = calibration.r_tilde_range();
            if !(floor >= r_lo && floor <= r_hi) {
                return Err(PropertyError::Floor {
                    floor,
                    lo: r_lo,
                    hi: r_hi,
                });
            }
            calibration.poisson_at(floor).max(nu0)
        }
        PropertyMapping::CalibratedRange => hi,
    };
    let table = PropertyTable::new(law, 65, |e, nu| {
        calibration
            .resolve(e, nu.min(cap).clamp(lo, hi))
            .map_err(|e| e.to_string())
    })
    .map_err(PropertyError::Unreachable)?;
    let asked = nu0 * (1.0 + gain);
    let used = asked.min(cap).clamp(lo, hi);
    let clamp = (used != asked).then(|| PoissonClamp {
        asked,
        used,
        mapping,
        from_fraction: if gain == 0.0 {
            0.0
        } else {
            ((used / nu0 - 1.0) / gain).clamp(0.0, 1.0)
        },
    });
    Ok((table, clamp))
}

/// The densification stage.
pub struct Densification {
    densifier: Densifier,
    properties: Option<PropertyTable>,
    pairs: Vec<[u32; 2]>,
    rest_length0: Vec<f64>,
    radii: Vec<f64>,
    boundary: Vec<bool>,
    local: LocalState,
    /// Per bond, `l . f` and `|l|` of the step.
    bond_sums: Vec<[f64; 2]>,
    /// Each element's own pressure and strain, and the neighbourhood means.
    pressure: Vec<f64>,
    strain: Vec<f64>,
    mean_pressure: Vec<f64>,
    mean_strain: Vec<f64>,
    ratio: Vec<f64>,
    changed: Vec<bool>,
    /// Each element's rest-length factor and `(r_tilde, E_mu)` at the permanent
    /// strain its bonds hold.
    factor: Vec<f64>,
    parameters: Vec<(f64, f64)>,
    /// Scratch: the bonds to update at a step.
    listed: Vec<u32>,
    /// With evolving properties, each bond's modulus over the mean of its ends'
    /// (the skin's factor).
    modulus: Vec<f64>,
    stiffening: f64,
    every: u64,
    /// The elements whose values the stage forms: all of them, or in a rank's
    /// part ([`part`](Self::part)) its own (the others are its ghosts).
    owned: Range<usize>,
    /// In a rank's part: each element's held strain where it changed at the step,
    /// -1 elsewhere, the ghosts' from their owners.
    marks: Option<Vec<f64>>,
}

/// How a rank's part of the stage gets the values of its ghosts (the far ends of
/// its cut bonds) from the ranks that own them.
pub(crate) trait Ghosts {
    /// Fills the ghost entries of each array (one value per local element) with
    /// their owners' values.
    fn fill(&mut self, arrays: &mut [&mut [f64]]) -> Result<(), crate::StageError>;
}

/// The whole sample: no ghosts.
struct Whole;

impl Ghosts for Whole {
    fn fill(&mut self, _: &mut [&mut [f64]]) -> Result<(), crate::StageError> {
        Ok(())
    }
}

/// The state of a step the stage reads (on a rank, in its local numbering).
pub(crate) struct StepState<'a> {
    pub position: &'a [Vector3<f64>],
    pub orientation: &'a [UnitQuaternion<f64>],
    pub incidence: &'a Incidence,
    /// Every bond's force on its end 1.
    pub bond_forces: &'a [Vector3<f64>],
    pub params: &'a dem_virial::VirialParams,
}

impl Densification {
    /// The stage for `sample`, all elements pristine.
    pub fn new(sample: &Sample, settings: DensificationSettings) -> Densification {
        let n = sample.len();
        let x = sample.positions();
        // Each element's mean bond length at the start: the reference of its strain.
        let (mut sum, mut count) = (vec![0.0; n], vec![0usize; n]);
        for &[i, j] in sample.pairs() {
            let l = (x[j as usize] - x[i as usize]).norm();
            for e in [i as usize, j as usize] {
                sum[e] += l;
                count[e] += 1;
            }
        }
        let mean_length0 = sum
            .iter()
            .zip(&count)
            .map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 })
            .collect();
        let densifier = Densifier::new(settings.law, settings.reading, mean_length0)
            .with_pressure_ratio(settings.pressure_ratio);
        let stiffening = densifier.stiffening(settings.properties.as_ref());
        let (properties, skin) = (settings.properties.is_some(), settings.skin);
        let parameters = settings
            .properties
            .as_ref()
            .map_or(Vec::new(), |t| vec![t.at(0.0); n]);
        Densification {
            densifier,
            properties: settings.properties,
            pairs: sample.pairs().to_vec(),
            rest_length0: sample.rest_length().to_vec(),
            radii: sample.radii().to_vec(),
            boundary: sample.boundary().to_vec(),
            local: settings.local,
            mean_pressure: if settings.local == LocalState::Neighbourhood {
                vec![0.0; n]
            } else {
                Vec::new()
            },
            mean_strain: if settings.local == LocalState::Neighbourhood {
                vec![0.0; n]
            } else {
                Vec::new()
            },
            strain: vec![0.0; n],
            bond_sums: vec![[0.0; 2]; sample.pairs().len()],
            pressure: vec![0.0; n],
            ratio: vec![0.0; n],
            changed: vec![false; n],
            factor: vec![1.0; n],
            parameters,
            listed: Vec::new(),
            modulus: if properties {
                sample.modulus_factors(skin)
            } else {
                Vec::new()
            },
            every: settings.every.max(1),
            stiffening,
            owned: 0..n,
            marks: None,
        }
    }

    /// The part of this stage a rank of a decomposed run steps, in the stage's
    /// current state: the elements `elements` (global numbers in local order),
    /// `owned` among them its own, and the bonds `bonds` (global numbers,
    /// ascending) between the local `pairs`. Every element's values are formed
    /// from the same inputs in the same order as in the whole stage, so the part
    /// densifies its own elements and changes its bonds as the whole would.
    pub(crate) fn part(
        &self,
        elements: &[u32],
        owned: Range<usize>,
        bonds: &[u32],
        pairs: &[[u32; 2]],
    ) -> Densification {
        fn pick<T: Copy>(v: &[T], at: &[u32]) -> Vec<T> {
            if v.is_empty() {
                Vec::new()
            } else {
                at.iter().map(|&k| v[k as usize]).collect()
            }
        }
        let global = match (elements.get(owned.start), owned.end.checked_sub(1)) {
            (Some(&a), Some(last)) if !owned.is_empty() => a as usize..elements[last] as usize + 1,
            _ => 0..0,
        };
        let n = elements.len();
        let neighbourhood = |v: usize| {
            if self.local == LocalState::Neighbourhood {
                vec![0.0; v]
            } else {
                Vec::new()
            }
        };
        Densification {
            densifier: self.densifier.part(global),
            properties: self.properties.clone(),
            pairs: pairs.to_vec(),
            rest_length0: pick(&self.rest_length0, bonds),
            radii: pick(&self.radii, elements),
            boundary: pick(&self.boundary, elements),
            local: self.local,
            bond_sums: vec![[0.0; 2]; bonds.len()],
            pressure: vec![0.0; n],
            strain: vec![0.0; n],
            mean_pressure: neighbourhood(n),
            mean_strain: neighbourhood(n),
            ratio: vec![0.0; n],
            changed: vec![false; n],
            factor: pick(&self.factor, elements),
            parameters: pick(&self.parameters, elements),
            listed: Vec::new(),
            modulus: pick(&self.modulus, bonds),
            stiffening: self.stiffening,
            every: self.every,
            owned,
            marks: Some(vec![-1.0; n]),
        }
    }

    /// Whether the stage runs at `step`.
    pub(crate) fn due(&self, step: u64) -> bool {
        self.reading() != Reading::RestLength || step.is_multiple_of(self.every)
    }

    /// The bonds the last step changed (in the stage's numbering, ascending).
    pub(crate) fn listed(&self) -> &[u32] {
        &self.listed
    }

    /// The strains each owned element's bonds hold (see [`Densifier::held`]).
    pub(crate) fn held(&self) -> &[f64] {
        self.densifier.held()
    }

    /// The reading.
    pub fn reading(&self) -> Reading {
        self.densifier.reading()
    }

    /// Each element's permanent volumetric strain.
    pub fn permanent_strain(&self) -> Vec<f64> {
        self.densifier
            .states()
            .iter()
            .map(|s| s.permanent_strain)
            .collect()
    }

    /// Each owned element's virial pressure (Eq. 12, the trace only) and mean bond
    /// length. A bond gives both its ends the same `l . f` (`l` and `f` both
    /// change sign) and length: one pass over the bonds, then a gather of scalars.
    /// The neighbourhood means read the ghosts' values, filled by `ghosts`.
    fn predict(
        &mut self,
        at: &StepState<'_>,
        ghosts: &mut dyn Ghosts,
    ) -> Result<(), crate::StageError> {
        let (x, pairs, forces) = (at.position, &self.pairs, at.bond_forces);
        self.bond_sums
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                for (k, o) in out.iter_mut().enumerate() {
                    let b = c * CHUNK + k;
                    let [i, j] = pairs[b];
                    let l = x[j as usize] - x[i as usize];
                    *o = [l.dot(&forces[b]), l.norm()];
                }
            });
        let (incidence, radii, sums) = (at.incidence, &self.radii, &self.bond_sums);
        let (densifier, params, o) = (&self.densifier, at.params, self.owned.clone());
        // The rest-length reading reads pressures only.
        let needs_strain = densifier.reading() == Reading::ForceCorrection;
        self.pressure[o.clone()]
            .par_chunks_mut(CHUNK)
            .zip(self.strain[o.clone()].par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (p, e))| {
                for k in 0..p.len() {
                    let i = o.start + c * CHUNK + k;
                    let (mut work, mut lengths, mut n) = (0.0, 0.0, 0usize);
                    for (b, _) in incidence.of(i) {
                        work += sums[b][0];
                        lengths += sums[b][1];
                        n += 1;
                    }
                    p[k] = dem_virial::pressure_of(params, radii[i], (work, lengths, n));
                    e[k] = if n > 0 && needs_strain {
                        densifier.strain(i - o.start, lengths / n as f64)
                    } else {
                        0.0
                    };
                }
            });
        if self.local == LocalState::Neighbourhood {
            ghosts.fill(&mut [&mut self.pressure, &mut self.strain])?;
            let (pressure, strain, boundary, pairs) =
                (&self.pressure, &self.strain, &self.boundary, &self.pairs);
            self.mean_pressure[o.clone()]
                .par_chunks_mut(CHUNK)
                .zip(self.mean_strain[o.clone()].par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, (mp, me))| {
                    for k in 0..mp.len() {
                        let i = o.start + c * CHUNK + k;
                        // Sums over the interior neighbours, and over all of them
                        // (for a boundary element with no interior neighbour).
                        let (mut sp, mut se, mut n) = if boundary[i] {
                            (0.0, 0.0, 0usize)
                        } else {
                            (pressure[i], strain[i], 1usize)
                        };
                        let (mut ap, mut ae, mut an) = (0.0, 0.0, 0usize);
                        for (b, first) in incidence.of(i) {
                            let [a, d] = pairs[b];
                            let j = if first { d } else { a } as usize;
                            if !boundary[j] {
                                sp += pressure[j];
                                se += strain[j];
                                n += 1;
                            }
                            ap += pressure[j];
                            ae += strain[j];
                            an += 1;
                        }
                        if boundary[i] && n == 0 {
                            (sp, se, n) = (ap, ae, an);
                        }
                        (mp[k], me[k]) = if !boundary[i] {
                            (sp / n as f64, se / n as f64)
                        } else if n > 0 {
                            // Not ahead of the elements beneath it (its one-sided
                            // virial reads high at low pressure), nor beyond its
                            // own bonds (which fall far below under strong
                            // compression).
                            (pressure[i].min(sp / n as f64), strain[i].min(se / n as f64))
                        } else {
                            (pressure[i], strain[i])
                        };
                    }
                });
        }
        Ok(())
    }

    /// The step's densification of the owned elements (the prediction, the
    /// return), and the bonds it changes: those touching an element whose held
    /// strain moved, the ghosts' included. Returns the change of each changed
    /// bond's energy, in the order of [`listed`](Self::listed).
    pub(crate) fn densify(
        &mut self,
        at: &StepState<'_>,
        bonds: &mut BeamBonds,
        ghosts: &mut dyn Ghosts,
    ) -> Result<Vec<f64>, crate::StageError> {
        self.listed.clear();
        self.predict(at, ghosts)?;
        let o = self.owned.clone();
        let (strain, pressure) = match self.local {
            LocalState::Element => (&self.strain, &self.pressure),
            LocalState::Neighbourhood => (&self.mean_strain, &self.mean_pressure),
        };
        let changed = self.densifier.predict_correct(
            &strain[o.clone()],
            &pressure[o.clone()],
            &self.pressure[o.clone()],
            &mut self.ratio[o.clone()],
            &mut self.changed[o.clone()],
        );
        let rest_length = self.reading() == Reading::RestLength;
        if self.marks.is_some() && !rest_length {
            // The force correction on a cut bond reads its far end's ratio.
            ghosts.fill(&mut [&mut self.ratio])?;
        }
        if !(rest_length || self.properties.is_some()) {
            return Ok(Vec::new());
        }
        if let Some(marks) = self.marks.as_mut() {
            // A cut bond changes on both sides, from the same held strains.
            let held = self.densifier.held();
            marks.fill(-1.0);
            for i in o.clone().filter(|&i| self.changed[i]) {
                marks[i] = held[i - o.start];
            }
            ghosts.fill(&mut [marks])?;
        } else if changed == 0 {
            return Ok(Vec::new());
        }
        // The bonds of the flagged elements, each once, ascending; each end's
        // factor and parameters formed once.
        for i in 0..self.changed.len() {
            let e = if o.contains(&i) {
                if !self.changed[i] {
                    continue;
                }
                self.densifier.held()[i - o.start]
            } else {
                match self.marks.as_ref().map(|m| m[i]) {
                    Some(e) if e >= 0.0 => e,
                    _ => continue,
                }
            };
            self.factor[i] = rest_length_factor(e);
            if let Some(t) = &self.properties {
                self.parameters[i] = t.at(e);
            }
            self.listed
                .extend(at.incidence.of(i).map(|(b, _)| b as u32));
        }
        self.listed.sort_unstable();
        self.listed.dedup();
        let (pairs, l0, radii) = (&self.pairs, &self.rest_length0, &self.radii);
        let (factor, parameters, modulus) = (&self.factor, &self.parameters, &self.modulus);
        let evolving = self.properties.is_some();
        Ok(
            bonds.update_listed_each(at.position, at.orientation, &self.listed, |b, s| {
                let [i, j] = pairs[b].map(|e| e as usize);
                let mut s = *s;
                if rest_length {
                    s.rest_length = l0[b] * 0.5 * (factor[i] + factor[j]);
                }
                if evolving {
                    let ((ri, ei), (rj, ej)) = (parameters[i], parameters[j]);
                    s.radius = 0.25 * (ri + rj) * (radii[i] + radii[j]);
                    s.young = 0.5 * (ei + ej) * modulus[b];
                }
                s
            }),
        )
    }
}

impl Densification {
    /// The force correction's loads (Eq. 23) added to `force` (the owned
    /// elements'): each bond's force along its axis, scaled by the mean of its
    /// ends' ratios of the step ([`densify`](Self::densify)), on its end.
    pub(crate) fn correct_forces(&self, at: &StepState<'_>, force: &mut [Vector3<f64>]) {
        if self.reading() != Reading::ForceCorrection || self.ratio.iter().all(|&r| r == 0.0) {
            return;
        }
        let (x, forces, start) = (at.position, at.bond_forces, self.owned.start);
        force
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, force)| {
                for (k, f_i) in force.iter_mut().enumerate() {
                    let i = start + c * CHUNK + k;
                    for (b, first) in at.incidence.of(i) {
                        let [a, d] = self.pairs[b];
                        let j = if first { d } else { a } as usize;
                        let r = Densifier::bond_ratio(&self.ratio, i, j);
                        if r == 0.0 {
                            continue;
                        }
                        let axis = (x[j] - x[i]).normalize();
                        let f = if first { forces[b] } else { -forces[b] };
                        *f_i += axis * (r * f.dot(&axis));
                    }
                }
            });
    }
}

impl Stage for Densification {
    fn name(&self) -> &str {
        "densification"
    }

    fn needs(&self) -> Needs {
        Needs {
            bond_forces: true,
            virial: false,
            virial_params: true,
            adds_loads: self.reading() == Reading::ForceCorrection,
        }
    }

    fn stiffening(&self) -> f64 {
        self.stiffening
    }

    fn apply(&mut self, cx: StageContext<'_>) -> Result<(), crate::StageError> {
        if !self.due(cx.step) {
            return Ok(());
        }
        let params = cx
            .virial_params
            .ok_or("the virial settings are not given")?;
        let forces = cx.bond_forces.ok_or("the bond forces are not kept")?;
        let x = &cx.elements.position;
        let at = StepState {
            position: x,
            orientation: &cx.elements.orientation,
            incidence: cx.incidence,
            bond_forces: forces,
            params,
        };
        let works = self.densify(&at, cx.bonds.bonds, &mut Whole)?;
        if !works.is_empty() {
            // Summed in list order, as `BeamBonds::update_listed_at` does.
            let mut work = 0.0;
            for w in works {
                work += w;
            }
            *cx.bonds.work += work;
        }
        self.correct_forces(&at, cx.force);
        Ok(())
    }

    fn save(&self) -> StageState {
        StageState {
            arrays: vec![
                ("permanent_strain".into(), self.permanent_strain()),
                ("held_strain".into(), self.densifier.held().to_vec()),
            ],
        }
    }

    fn restore(&mut self, state: &StageState) -> Result<(), crate::StageError> {
        let get = |name: &str| {
            state.get(name).ok_or(format!(
                "the checkpoint has no `{name}` for the densification"
            ))
        };
        self.densifier
            .set_states(get("permanent_strain")?, get("held_strain")?)?;
        // The caches of what the bonds hold.
        for (i, &e) in self.densifier.held().iter().enumerate() {
            self.factor[i] = rest_length_factor(e);
            if let Some(t) = &self.properties {
                self.parameters[i] = t.at(e);
            }
        }
        Ok(())
    }
}
