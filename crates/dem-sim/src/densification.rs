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
use nalgebra::Vector3;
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
        }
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

    /// Each element's virial pressure (Eq. 12, the trace only) and mean bond length.
    /// A bond gives both its ends the same `l . f` (`l` and `f` both change sign)
    /// and length: one pass over the bonds, then a gather of scalars.
    fn predict(
        &mut self,
        cx: &StageContext<'_>,
        params: &dem_virial::VirialParams,
        forces: &[Vector3<f64>],
    ) {
        let (x, pairs) = (&cx.elements.position, &self.pairs);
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
        let (incidence, radii, sums) = (cx.incidence, &self.radii, &self.bond_sums);
        let densifier = &self.densifier;
        // The rest-length reading reads pressures only.
        let needs_strain = densifier.reading() == Reading::ForceCorrection;
        self.pressure
            .par_chunks_mut(CHUNK)
            .zip(self.strain.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (p, e))| {
                for k in 0..p.len() {
                    let i = c * CHUNK + k;
                    let (mut work, mut lengths, mut n) = (0.0, 0.0, 0usize);
                    for (b, _) in incidence.of(i) {
                        work += sums[b][0];
                        lengths += sums[b][1];
                        n += 1;
                    }
                    p[k] = dem_virial::pressure_of(params, radii[i], (work, lengths, n));
                    e[k] = if n > 0 && needs_strain {
                        densifier.strain(i, lengths / n as f64)
                    } else {
                        0.0
                    };
                }
            });
        if self.local == LocalState::Neighbourhood {
            let (pressure, strain, boundary, pairs) =
                (&self.pressure, &self.strain, &self.boundary, &self.pairs);
            self.mean_pressure
                .par_chunks_mut(CHUNK)
                .zip(self.mean_strain.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, (mp, me))| {
                    for k in 0..mp.len() {
                        let i = c * CHUNK + k;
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

    fn apply(&mut self, mut cx: StageContext<'_>) -> Result<(), crate::StageError> {
        if self.reading() == Reading::RestLength && !cx.step.is_multiple_of(self.every) {
            return Ok(());
        }
        let params = *cx
            .virial_params
            .ok_or("the virial settings are not given")?;
        let forces = cx.bond_forces.ok_or("the bond forces are not kept")?;
        self.predict(&cx, &params, forces);
        let x = &cx.elements.position;
        let (strain, pressure) = match self.local {
            LocalState::Element => (&self.strain, &self.pressure),
            LocalState::Neighbourhood => (&self.mean_strain, &self.mean_pressure),
        };
        let changed = self.densifier.predict_correct(
            strain,
            pressure,
            &self.pressure,
            &mut self.ratio,
            &mut self.changed,
        );
        let this = &*self;
        if this.reading() == Reading::ForceCorrection && this.ratio.iter().any(|&r| r != 0.0) {
            cx.force
                .par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, force)| {
                    for (k, f_i) in force.iter_mut().enumerate() {
                        let i = c * CHUNK + k;
                        for (b, first) in cx.incidence.of(i) {
                            let [a, d] = this.pairs[b];
                            let j = if first { d } else { a } as usize;
                            let r = Densifier::bond_ratio(&this.ratio, i, j);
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
        let rest_length = self.reading() == Reading::RestLength;
        if changed > 0 && (rest_length || self.properties.is_some()) {
            // The bonds of the flagged elements, each once, ascending; each end's
            // factor and parameters formed once.
            self.listed.clear();
            for i in (0..self.changed.len()).filter(|&i| self.changed[i]) {
                let e = self.densifier.held()[i];
                self.factor[i] = rest_length_factor(e);
                if let Some(t) = &self.properties {
                    self.parameters[i] = t.at(e);
                }
                self.listed
                    .extend(cx.incidence.of(i).map(|(b, _)| b as u32));
            }
            self.listed.sort_unstable();
            self.listed.dedup();
            let (pairs, l0, radii) = (&self.pairs, &self.rest_length0, &self.radii);
            let (factor, parameters, modulus) = (&self.factor, &self.parameters, &self.modulus);
            let evolving = self.properties.is_some();
            cx.bonds.update_listed(&self.listed, |b, s| {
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
            });
        }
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
