//! The predictive-corrective return of Jebahi et al. 2017 (Eq. 18-24), element by
//! element: predict each element's volumetric strain and virial pressure, ask the
//! law for the pressure its history allows, and return the difference into the
//! bonds, in one of two readings ([`Reading`]). The bonds themselves (forces,
//! sections) are the caller's: this module works on per-element arrays, so that it
//! runs inside any bonded code (`dem-sim` composes it as a stage).

use rayon::prelude::*;

use crate::law::{LawState, ReferenceLaw};

/// How the law's answer is returned into the bonds (docs/densification.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reading {
    /// The paper's Eq. 23, recomputed every step: each bond's force along its axis
    /// is scaled by `1 + (r_i + r_j)/2`, `r_i = (P_exp,i - P_num,i) / P_num,i`, so
    /// that an element's pressure is the law's. The permanent state exists only
    /// while the correction acts.
    ForceCorrection,
    /// The permanent volumetric strain `eps_p,i` (from the law's yield, driven by
    /// the element's own pressure) is returned into the bonds as shorter rest
    /// lengths, `l_0 (1 - eps_p)^(1/3)` with the mean of the two ends' factors:
    /// the beams hold the permanent state, no force is added.
    #[default]
    RestLength,
}

impl Reading {
    /// Both readings, in the order of the docs.
    pub const ALL: [Reading; 2] = [Reading::ForceCorrection, Reading::RestLength];

    /// The name used in scenes and files.
    pub fn name(self) -> &'static str {
        match self {
            Reading::ForceCorrection => "force_correction",
            Reading::RestLength => "rest_length",
        }
    }

    /// The reading of a name.
    pub fn from_name(name: &str) -> Option<Reading> {
        Reading::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// Which pressure and strain of an element the law reads (docs/densification.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LocalState {
    /// The element's own (Eq. 12 with the volume of Eq. 17): the paper's.
    Element,
    /// For an interior element, the mean over it and its bonded interior
    /// neighbours (the element's own virial scatters by 9 % about the mean in a
    /// hydrostatic state, its neighbourhood's by 4 %: measured); for a boundary
    /// element, the smaller of its own and its interior neighbours' mean (all its
    /// neighbours' when none is interior): its
    /// one-sided virial reads high at low pressure (it would densify before the
    /// onset), and densified by its neighbours alone its bonds go into tension and
    /// the specimen loses stability near 23 GPa (measured).
    #[default]
    Neighbourhood,
}

impl LocalState {
    /// Both, in the order of the docs.
    pub const ALL: [LocalState; 2] = [LocalState::Element, LocalState::Neighbourhood];

    /// The name used in scenes and files.
    pub fn name(self) -> &'static str {
        match self {
            LocalState::Element => "element",
            LocalState::Neighbourhood => "neighbourhood",
        }
    }
}

/// How the pressure an element's bonds give relates to the pressure the law speaks
/// of: the ratio `rho(P)` of the numerical pressure to the imposed one, measured on
/// the elastic specimen at quasi-static holds (docs/densification.md), as
/// `[imposed pressure (Pa), ratio]` points, linear in between and held beyond. The
/// law reads `P_num / rho`; the force correction aims at `rho P_exp`.
#[derive(Clone, Debug, PartialEq)]
pub struct PressureRatio {
    points: Vec<[f64; 2]>,
}

/// A pressure ratio point refused by [`PressureRatio::new`]: which, and what is
/// allowed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("pressure ratio point {point} is not allowed: expected {allowed}")]
pub struct PressureRatioError {
    /// The index of the point.
    pub point: usize,
    /// What is allowed, in words.
    pub allowed: String,
}

impl PressureRatio {
    /// No correction: `rho = 1`.
    pub fn none() -> PressureRatio {
        PressureRatio {
            points: vec![[0.0, 1.0]],
        }
    }

    /// Checks the points: at least one, the first at pressure 0, pressures strictly
    /// increasing, ratios in `(0, 2)`, and the numerical pressure `rho P`
    /// strictly increasing (so that it can be inverted). The error names the point.
    pub fn new(points: Vec<[f64; 2]>) -> Result<PressureRatio, PressureRatioError> {
        let refuse = |point: usize, allowed: &str| {
            Err(PressureRatioError {
                point,
                allowed: allowed.into(),
            })
        };
        if points.is_empty() {
            return refuse(0, "at least one [pressure, ratio] point");
        }
        for (k, &[p, r]) in points.iter().enumerate() {
            if !(p.is_finite() && r.is_finite() && r > 0.0 && r < 2.0) {
                return refuse(k, "a finite pressure and a ratio in (0, 2)");
            }
            if k == 0 && p != 0.0 {
                return refuse(k, "a first point at pressure 0");
            }
            if k > 0 {
                let [q, s] = points[k - 1];
                if !(p > q && p * r > q * s) {
                    return refuse(
                        k,
                        "pressures, and pressures times ratios, strictly increasing",
                    );
                }
            }
        }
        Ok(PressureRatio { points })
    }

    /// The points.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// `rho` at the imposed pressure `p`.
    pub fn at(&self, p: f64) -> f64 {
        let v = &self.points;
        if p <= v[0][0] || v.len() == 1 {
            return v[0][1];
        }
        let k = v.partition_point(|q| q[0] <= p);
        if k == v.len() {
            return v[k - 1][1];
        }
        let ([a, ra], [b, rb]) = (v[k - 1], v[k]);
        ra + (rb - ra) * (p - a) / (b - a)
    }

    /// The pressure whose numerical reading is `numerical`: the root of
    /// `rho(P) P = numerical` (below zero, `numerical / rho(0)`).
    pub fn law_pressure(&self, numerical: f64) -> f64 {
        let v = &self.points;
        if numerical <= 0.0 || v.len() == 1 {
            return numerical / v[0][1];
        }
        let k = v.partition_point(|q| q[0] * q[1] <= numerical);
        if k == v.len() {
            return numerical / v[k - 1][1];
        }
        // On a piece, rho P = (ra + s (P - a)) P: a quadratic in P, increasing here.
        let ([a, ra], [b, rb]) = (v[k - 1], v[k]);
        let s = (rb - ra) / (b - a);
        let (qa, qb, qc) = (s, ra - s * a, -numerical);
        if qa.abs() < 1e-30 {
            return -qc / qb;
        }
        let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
        // The root in [a, b], written without cancellation.
        2.0 * numerical / (qb + disc.sqrt())
    }
}

/// Below this fraction of the onset pressure an element's numerical pressure is
/// taken as this fraction (with its sign) in the ratio of Eq. 23: the correction
/// stays bounded by `|P_exp - P_num| / floor` times the bond force when `P_num`
/// crosses zero.
pub const PRESSURE_FLOOR: f64 = 0.05;

/// The bond parameters of a densified glass against its densified fraction:
/// `(r_tilde, E_mu)` at `s = k / (n - 1)`, from the law's `E(s)`, `nu(s)` through
/// a micro-macro relation (Eq. 7), interpolated linearly in between.
#[derive(Clone, Debug, PartialEq)]
pub struct PropertyTable {
    points: Vec<(f64, f64)>,
    max_strain: f64,
}

impl PropertyTable {
    /// Tabulates `resolve(E, nu) -> (r_tilde, E_mu)` at `n >= 2` fractions.
    pub fn new(
        law: &ReferenceLaw,
        n: usize,
        resolve: impl Fn(f64, f64) -> Result<(f64, f64), String>,
    ) -> Result<PropertyTable, String> {
        let n = n.max(2);
        let max_strain = law.max_permanent_strain();
        let points = (0..n)
            .map(|k| {
                let (e, nu) = law.moduli(max_strain * k as f64 / (n - 1) as f64);
                resolve(e, nu)
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(PropertyTable { points, max_strain })
    }

    /// `(r_tilde, E_mu)` at permanent strain `eps_p` (held beyond saturation).
    pub fn at(&self, permanent_strain: f64) -> (f64, f64) {
        let s = (permanent_strain / self.max_strain).clamp(0.0, 1.0);
        let x = s * (self.points.len() - 1) as f64;
        let k = (x.floor() as usize).min(self.points.len() - 2);
        let t = x - k as f64;
        let (a, b) = (self.points[k], self.points[k + 1]);
        (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t)
    }

    /// The tabulated points, from pristine to saturated.
    pub fn points(&self) -> &[(f64, f64)] {
        &self.points
    }
}

/// The factor of a rest length at permanent volumetric strain `eps_p`:
/// `(1 - eps_p)^(1/3)`, so that a uniformly densified network relaxes to the volume
/// `(1 - eps_p) Omega_0`.
pub fn rest_length_factor(permanent_strain: f64) -> f64 {
    (1.0 - permanent_strain).cbrt()
}

/// Elements per parallel task (fixed: results do not depend on the thread count).
const CHUNK: usize = 1024;

/// The bonds of an element are updated when its permanent strain has grown by this
/// fraction of `eps_p,max` since they were last set (or when it saturates): a
/// section change costs two beam energies (the stage's work), so updating every
/// step would cost more than the step. The lag is at most `K eps_p,max / 128`
/// of pressure (0.1 GPa for silica), and the rest-length return is solved about
/// what the bonds hold, so it does not drift.
pub const BOND_UPDATE: f64 = 1.0 / 128.0;

/// Every element's law state, and the predict-correct pass over them.
#[derive(Clone, Debug)]
pub struct Densifier {
    law: ReferenceLaw,
    reading: Reading,
    state: Vec<LawState>,
    /// The permanent strain each element's bonds were last set to.
    held: Vec<f64>,
    /// The numerical pressure at which each element yields: `rho(Y) Y` at its
    /// permanent strain (infinite once saturated).
    threshold: Vec<f64>,
    /// Each element's mean bond length at the start (m).
    mean_length0: Vec<f64>,
    pressure_ratio: PressureRatio,
}

impl Densifier {
    /// Elements whose mean bond lengths at the start are `mean_length0` (an element
    /// without bonds gives 0 and is never densified), all pristine.
    pub fn new(law: ReferenceLaw, reading: Reading, mean_length0: Vec<f64>) -> Densifier {
        Densifier {
            state: vec![LawState::default(); mean_length0.len()],
            held: vec![0.0; mean_length0.len()],
            threshold: Vec::new(),
            law,
            reading,
            mean_length0,
            pressure_ratio: PressureRatio::none(),
        }
        .with_pressure_ratio(PressureRatio::none())
    }

    /// The same, the numerical pressures read through `ratio`.
    pub fn with_pressure_ratio(mut self, ratio: PressureRatio) -> Densifier {
        self.pressure_ratio = ratio;
        self.update_thresholds();
        self
    }

    fn threshold_of(law: &ReferenceLaw, rho: &PressureRatio, e: f64) -> f64 {
        if e >= law.max_permanent_strain() {
            f64::INFINITY
        } else {
            let y = law.yield_pressure(e);
            rho.at(y) * y
        }
    }

    fn update_thresholds(&mut self) {
        let (law, rho) = (&self.law, &self.pressure_ratio);
        self.threshold = self
            .state
            .iter()
            .map(|s| Densifier::threshold_of(law, rho, s.permanent_strain))
            .collect();
    }

    /// The elements `elements` of this densifier, renumbered from 0, in their
    /// current states: the part a rank of a decomposed run densifies (each
    /// element's step depends on its own state and inputs only, so the part steps
    /// as the whole would).
    pub fn part(&self, elements: std::ops::Range<usize>) -> Densifier {
        Densifier {
            law: self.law.clone(),
            reading: self.reading,
            state: self.state[elements.clone()].to_vec(),
            held: self.held[elements.clone()].to_vec(),
            threshold: self.threshold[elements.clone()].to_vec(),
            mean_length0: self.mean_length0[elements].to_vec(),
            pressure_ratio: self.pressure_ratio.clone(),
        }
    }

    /// The law.
    pub fn law(&self) -> &ReferenceLaw {
        &self.law
    }
    /// The reading.
    pub fn reading(&self) -> Reading {
        self.reading
    }
    /// Each element's state.
    pub fn states(&self) -> &[LawState] {
        &self.state
    }
    /// The permanent strain each element's bonds were last set to.
    pub fn held(&self) -> &[f64] {
        &self.held
    }
    /// Replaces the states and the strains the bonds hold (a checkpoint's);
    /// refuses another length, a strain outside `[0, eps_p,max]`, or bonds that
    /// hold more than the element's permanent strain.
    pub fn set_states(&mut self, permanent_strain: &[f64], held: &[f64]) -> Result<(), String> {
        let n = self.state.len();
        if permanent_strain.len() != n || held.len() != n {
            return Err(format!(
                "{} permanent strains and {} held strains for {n} elements",
                permanent_strain.len(),
                held.len()
            ));
        }
        let max = self.law.max_permanent_strain();
        if let Some((e, h)) = permanent_strain
            .iter()
            .zip(held)
            .find(|(e, h)| !(**e >= 0.0 && **e <= max && **h >= 0.0 && **h <= **e))
        {
            return Err(format!(
                "a permanent strain {e} (bonds at {h}) outside 0 <= held <= permanent <= {max}"
            ));
        }
        for (s, &e) in self.state.iter_mut().zip(permanent_strain) {
            s.permanent_strain = e;
        }
        self.held.copy_from_slice(held);
        self.update_thresholds();
        Ok(())
    }

    /// The volumetric strain of an element whose mean bond length is `mean_length`:
    /// `1 - (l / l_0)^3`, the change of its effective volume (Eq. 14-17: `n_i`,
    /// `n_mean` and `c` cancel in the ratio), compaction positive.
    pub fn strain(&self, i: usize, mean_length: f64) -> f64 {
        let l0 = self.mean_length0[i];
        if l0 > 0.0 {
            1.0 - (mean_length / l0).powi(3)
        } else {
            0.0
        }
    }

    /// The step's pass. Per element: `strain`, its volumetric strain
    /// ([`strain`](Self::strain)), and `pressure`, its pressure (Eq. 12 with the
    /// volume of Eq. 17, or a mean over its neighbourhood), are what the law reads;
    /// `numerical` is the pressure its own bonds give, which the force correction
    /// scales (Eq. 23). Updates each element's history, writes the correction
    /// ratio `r_i` (force correction; 0 for an element that never densified, and
    /// for the rest-length reading), and flags the elements whose bonds are to be
    /// set to their permanent strain now ([`BOND_UPDATE`]), which
    /// [`held`](Self::held) then gives. Returns how many are flagged.
    pub fn predict_correct(
        &mut self,
        strain: &[f64],
        pressure: &[f64],
        numerical: &[f64],
        ratio: &mut [f64],
        changed: &mut [bool],
    ) -> usize {
        let (law, reading, l0) = (&self.law, self.reading, &self.mean_length0);
        let rho = &self.pressure_ratio;
        let floor = PRESSURE_FLOOR * law.spec().onset_pressure;
        let max = law.max_permanent_strain();
        let quantum = BOND_UPDATE * max;
        self.state
            .par_chunks_mut(CHUNK)
            .zip(self.held.par_chunks_mut(CHUNK))
            .zip(self.threshold.par_chunks_mut(CHUNK))
            .zip(ratio.par_chunks_mut(CHUNK))
            .zip(changed.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((((state, held), threshold), ratio), changed))| {
                let mut count = 0;
                for k in 0..state.len() {
                    let i = c * CHUNK + k;
                    ratio[k] = 0.0;
                    changed[k] = false;
                    if l0[i] <= 0.0 {
                        continue;
                    }
                    let p = numerical[i];
                    match reading {
                        Reading::ForceCorrection => {
                            let expected = law.respond(strain[i], &mut state[k]);
                            if state[k].permanent_strain > 0.0 {
                                let p_num = if p.abs() < floor {
                                    floor.copysign(p)
                                } else {
                                    p
                                };
                                ratio[k] = (rho.at(expected) * expected - p) / p_num;
                            }
                        }
                        Reading::RestLength => {
                            // Below the yield's reading no return is needed (the
                            // trial relieved to eps_p is at most the trial): the
                            // common case, without the ratio's inversion.
                            if pressure[i] > threshold[k] {
                                let trial = rho.law_pressure(pressure[i]);
                                law.return_pressure(trial, held[k], &mut state[k]);
                                threshold[k] =
                                    Densifier::threshold_of(law, rho, state[k].permanent_strain);
                            }
                        }
                    }
                    let e = state[k].permanent_strain;
                    if e - held[k] >= quantum || (e >= max && held[k] < max) {
                        held[k] = e;
                        changed[k] = true;
                        count += 1;
                    }
                }
                count
            })
            .sum()
    }

    /// Bond ratio of Eq. 23 between elements `i` and `j`: the mean of theirs, the
    /// same for both ends (Newton's third law).
    pub fn bond_ratio(ratio: &[f64], i: usize, j: usize) -> f64 {
        0.5 * (ratio[i] + ratio[j])
    }

    /// The largest factor by which the return may raise a bond's axial stiffness
    /// over the run, with `table` the bond parameters: the sections' `E_mu
    /// r_tilde^2` over their pristine value, over the shortest rest-length factor
    /// (rest-length reading); for the force correction, at least the ratio of the
    /// law's saturated bulk modulus to its pristine one (the corrected pressure's
    /// tangent is the law's). What the stable time step is divided by the square
    /// root of.
    pub fn stiffening(&self, table: Option<&PropertyTable>) -> f64 {
        let max = self.law.max_permanent_strain();
        let sections = table.map_or(1.0, |t| {
            let (r0, e0) = t.points[0];
            t.points
                .iter()
                .map(|(r, e)| e * r * r / (e0 * r0 * r0))
                .fold(1.0, f64::max)
        });
        match self.reading {
            Reading::RestLength => sections / rest_length_factor(max),
            Reading::ForceCorrection => {
                sections.max(self.law.bulk_modulus(max) / self.law.bulk_modulus(0.0))
            }
        }
    }
}
