//! The quasi-static uniaxial test of calibration (model.md section 7), solved
//! statically: the macroscopic `E_M` and `nu_M` a sample's beams give.
//!
//! A prism (box, or cylinder along z) is stretched along an axis: the elements of
//! its two end layers have their axial translation imposed (`-d/2` and `+d/2`) and
//! are free across it, so the ends contract freely (no lateral clamping). Three more
//! lateral translations of the first end (two of the element nearest the axis, one of
//! the element farthest from it) hold the two lateral translations and the spin about
//! the axis; with no lateral load, those supports react nothing. The answer is the
//! linear static equilibrium ([`Statics`]).
//!
//! Two readings of the same solve:
//!
//! - *Nominal*, as on a test machine: the axial reaction of the second end layer
//!   over the prism's cross-section (the domain's), and the strain of an affine fit
//!   `u = u_0 + H (x - x_0)`, `epsilon = sym(H)`, to the displacements of every
//!   element of the central *gauge* part of the length (away from the end layers,
//!   where the imposed displacements disturb the field).
//! - *Bulk*, the material's: the same with the outer *skin* (one mean element
//!   diameter under the lateral surface, where elements miss the neighbours beyond
//!   the wall and the network is softer) left out: the stress is the axial force
//!   the bonds crossing the mid-plane carry inside the skin over the area inside
//!   it, and the strain is fitted to the gauge elements inside it. This is what a
//!   calibration needs: it does not move with the sample's surface-to-volume ratio.
//!
//! In both, `E_M = sigma / epsilon_aa` and
//! `nu_M = -(epsilon_bb + epsilon_cc) / (2 epsilon_aa)`.
//!
//! The test is linear: `E_M` is proportional to `E_mu` and `nu_M` independent of it,
//! whatever the imposed strain.

use dem_bonds::{BeamStiffness, linear_stiffness};
use dem_geometry::Domain;
use nalgebra::{Matrix3, SVector, Vector3};

use crate::material::{Material, ParameterError};
use crate::sample::Sample;
use crate::statics::{DOFS, Dof, StaticError, Statics};

/// How the test is set up.
#[derive(Clone, Debug, PartialEq)]
pub struct UniaxialTest {
    /// The axis stretched: 0, 1, 2 for x, y, z.
    pub axis: usize,
    /// The prism: a box (any axis) or a cylinder (along z), centred at the origin.
    pub domain: Domain,
    /// The imposed strain, end displacement over the distance of the end layers'
    /// inner faces; any small value gives the same moduli (the test is linear).
    pub strain: f64,
    /// Thickness of each end layer (m): the elements whose centre is that close to
    /// the extreme centre along the axis. `None`: one mean element diameter.
    pub end_layer: Option<f64>,
    /// The gauge part: the central fraction of the length between the end layers
    /// whose elements the strain is fitted to.
    pub gauge: f64,
}

impl UniaxialTest {
    /// The test along `axis` of a sample packed in `domain`: a box along any axis, a
    /// cylinder along its own (z). Imposed strain 1e-4, gauge one half.
    pub fn of_domain(domain: &Domain, axis: usize) -> Result<UniaxialTest, ParameterError> {
        let test = UniaxialTest {
            axis,
            domain: *domain,
            strain: 1e-4,
            end_layer: None,
            gauge: 0.5,
        };
        test.validate()?;
        Ok(test)
    }

    /// The cross-section inside a skin of thickness `skin` under the lateral
    /// surface (m^2); `skin = 0` gives the whole section.
    pub fn area(&self, skin: f64) -> f64 {
        let a = self.axis;
        match &self.domain {
            Domain::Box { lengths } => {
                (lengths[(a + 1) % 3] - 2.0 * skin).max(0.0)
                    * (lengths[(a + 2) % 3] - 2.0 * skin).max(0.0)
            }
            Domain::Cylinder { diameter, .. } => {
                let r = (0.5 * diameter - skin).max(0.0);
                std::f64::consts::PI * r * r
            }
            Domain::Sphere { .. } => 0.0,
        }
    }

    /// Depth of `p` under the lateral surface (m).
    fn lateral_depth(&self, p: &Vector3<f64>) -> f64 {
        let a = self.axis;
        match &self.domain {
            Domain::Box { lengths } => [(a + 1) % 3, (a + 2) % 3]
                .iter()
                .map(|&b| 0.5 * lengths[b] - p[b].abs())
                .fold(f64::INFINITY, f64::min),
            Domain::Cylinder { diameter, .. } => 0.5 * diameter - (p.x * p.x + p.y * p.y).sqrt(),
            Domain::Sphere { .. } => f64::NEG_INFINITY,
        }
    }

    fn validate(&self) -> Result<(), ParameterError> {
        match (&self.domain, self.axis) {
            (_, a) if a > 2 => {
                return Err(ParameterError::new("axis", a as f64, "0, 1 or 2 (x, y, z)"));
            }
            (Domain::Box { .. }, _) | (Domain::Cylinder { .. }, 2) => {}
            (Domain::Cylinder { .. }, a) => {
                return Err(ParameterError::new(
                    "axis",
                    a as f64,
                    "2: a cylinder is tested along its axis (z)",
                ));
            }
            (Domain::Sphere { .. }, _) => {
                return Err(ParameterError::new(
                    "domain",
                    "sphere",
                    "a prism: a uniaxial test needs a constant cross-section (box or cylinder)",
                ));
            }
        }
        self.domain
            .validate()
            .map_err(|e| ParameterError::new("domain", e.to_string(), "a valid box or cylinder"))?;
        if !(self.strain.is_finite() && self.strain != 0.0 && self.strain.abs() <= 1e-2) {
            return Err(ParameterError::new(
                "strain",
                self.strain,
                "a small non-zero strain, |strain| <= 1e-2 (the test is linear)",
            ));
        }
        if let Some(t) = self.end_layer
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(ParameterError::new("end_layer", t, "a thickness >= 0 (m)"));
        }
        if !(self.gauge > 0.0 && self.gauge <= 1.0) {
            return Err(ParameterError::new(
                "gauge",
                self.gauge,
                "a fraction of the length in (0, 1]",
            ));
        }
        Ok(())
    }
}

/// One reading of the test: stress, fitted strain, moduli.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// Young's modulus `E_M` (Pa).
    pub young: f64,
    /// Poisson's ratio `nu_M`.
    pub poisson: f64,
    /// The axial stress (Pa).
    pub stress: f64,
    /// The fitted small strain tensor.
    pub strain: Matrix3<f64>,
    /// Elements the strain was fitted to.
    pub elements: usize,
    /// The affine fit's residual: RMS misfit over RMS displacement.
    pub fit_residual: f64,
}

/// What the test measured.
#[derive(Clone, Debug, PartialEq)]
pub struct UniaxialResult {
    /// The material's moduli, skin left out (the calibration's reading).
    pub bulk: Reading,
    /// The moduli of the whole prism, as a test machine reads them.
    pub nominal: Reading,
    /// Elements held at each end.
    pub end_elements: [usize; 2],
    /// The skin left out of the bulk reading (m).
    pub skin: f64,
    /// The axial force the bonds crossing the mid-plane carry, over the end
    /// reaction, minus one: zero by equilibrium (a check of the reading).
    pub section_balance: f64,
    /// The solve's relative residual.
    pub solve_residual: f64,
    /// The largest lateral support reaction over the axial force (zero in theory).
    pub support_reaction: f64,
}

/// What can stop a uniaxial test.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UniaxialError {
    /// A parameter of the test or material outside its range.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// The static problem refused.
    #[error(transparent)]
    Static(#[from] StaticError),
    /// The sample does not make the test (too few elements in a layer or the gauge).
    #[error("uniaxial test: {0}")]
    Sample(String),
    /// The explicit run refused or went unstable.
    #[error("uniaxial test in time: {0}")]
    Explicit(String),
}

/// A uniaxial test that can be repeated with other beams (a sweep of `r_tilde`)
/// on the same sample: the supports and the symbolic factorisation are kept.
pub struct Uniaxial {
    test: UniaxialTest,
    /// `None` when set up for explicit runs only ([`Uniaxial::explicit`]).
    statics: Option<Statics>,
    values: Vec<f64>,
    /// Indices in `values` (and reactions) of the second end's axial dofs.
    far_end: Vec<usize>,
    lateral: std::ops::Range<usize>,
    gauge: Vec<u32>,
    /// The gauge elements inside the skin.
    core: Vec<u32>,
    /// Bonds crossing the mid-plane, `[lower, upper]` end, with whether the crossing
    /// point is inside the skin.
    crossing: Vec<(usize, [u32; 2], bool)>,
    skin: f64,
    ends: [usize; 2],
    positions: Vec<Vector3<f64>>,
    pairs: Vec<[u32; 2]>,
    /// The end layers' elements.
    layers: [Vec<u32>; 2],
    /// The lateral supports: element and axis.
    supports: [(u32, usize); 3],
    /// The imposed end displacement (m).
    stretch: f64,
}

impl Uniaxial {
    /// Sets up `test` on `sample`: picks the end layers, supports and gauge, and
    /// analyses the stiffness pattern.
    pub fn new(sample: &Sample, test: &UniaxialTest) -> Result<Uniaxial, UniaxialError> {
        Uniaxial::set_up(sample, test, true)
    }

    /// The same test for explicit runs only ([`explicit_loading`](Self::explicit_loading)):
    /// no stiffness analysis, so it reaches sizes whose factor does not fit in
    /// memory (beyond about 60 000 elements the factor's entries overflow its
    /// 32-bit indices); [`run`](Self::run) then refuses.
    pub fn explicit(sample: &Sample, test: &UniaxialTest) -> Result<Uniaxial, UniaxialError> {
        Uniaxial::set_up(sample, test, false)
    }

    // Long: the test's geometry in order (end layers, gauge, skin, crossings, supports), each step refusing a sample that cannot make it.
    fn set_up(
        sample: &Sample,
        test: &UniaxialTest,
        statics: bool,
    ) -> Result<Uniaxial, UniaxialError> {
        test.validate()?;
        let x = sample.positions();
        let a = test.axis;
        let (lo, hi) = x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p[a]), h.max(p[a]))
            });
        let mean_d = 2.0 * sample.radii().iter().sum::<f64>() / sample.len() as f64;
        let t = test.end_layer.unwrap_or(mean_d);
        let first: Vec<u32> = (0..x.len() as u32)
            .filter(|&i| x[i as usize][a] <= lo + t)
            .collect();
        let second: Vec<u32> = (0..x.len() as u32)
            .filter(|&i| x[i as usize][a] >= hi - t)
            .collect();
        let (inner_lo, inner_hi) = (lo + t, hi - t);
        if first.len() < 3 || second.len() < 3 || inner_hi <= inner_lo {
            return Err(UniaxialError::Sample(format!(
                "end layers of {t:e} m hold {} and {} elements of a sample {:e} m long along axis {a}: each needs at least three, and a gap between them",
                first.len(),
                second.len(),
                hi - lo
            )));
        }
        let mid = 0.5 * (inner_lo + inner_hi);
        let half = 0.5 * test.gauge * (inner_hi - inner_lo);
        let gauge: Vec<u32> = (0..x.len() as u32)
            .filter(|&i| (x[i as usize][a] - mid).abs() <= half)
            .collect();
        if gauge.len() < 4 {
            return Err(UniaxialError::Sample(format!(
                "the gauge part holds {} elements: an affine fit needs at least four not in a plane",
                gauge.len()
            )));
        }
        let skin = mean_d;
        let core: Vec<u32> = gauge
            .iter()
            .copied()
            .filter(|&i| test.lateral_depth(&x[i as usize]) >= skin)
            .collect();
        if core.len() < 4 || test.area(skin) <= 0.0 {
            return Err(UniaxialError::Sample(format!(
                "inside a skin of one element diameter ({skin:e} m) the gauge part holds {} elements: the prism is too thin for a bulk reading (at least four, better hundreds)",
                core.len()
            )));
        }
        let mut crossing = Vec::new();
        for (b, &[i, j]) in sample.pairs().iter().enumerate() {
            let (pi, pj) = (x[i as usize], x[j as usize]);
            if (pi[a] < mid) == (pj[a] < mid) {
                continue;
            }
            let (lower, upper) = if pi[a] < mid { (i, j) } else { (j, i) };
            let t = (mid - pi[a]) / (pj[a] - pi[a]);
            let at = pi + (pj - pi) * t;
            crossing.push((b, [lower, upper], test.lateral_depth(&at) >= skin));
        }
        let d = test.strain * (inner_hi - inner_lo);
        let mut dofs = Vec::new();
        let mut values = Vec::new();
        for &i in &first {
            dofs.push(Dof::translation(i, a));
            values.push(-0.5 * d);
        }
        let far_start = dofs.len();
        for &i in &second {
            dofs.push(Dof::translation(i, a));
            values.push(0.5 * d);
        }
        let far_end = (far_start..dofs.len()).collect();
        // Lateral supports in the first layer: the element nearest the axis line
        // through the layer's centroid holds both lateral translations, the farthest
        // from it the one across their join.
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let across = |p: &Vector3<f64>| Vector3::new(p[b], p[c], 0.0);
        let centre = first
            .iter()
            .map(|&i| across(&x[i as usize]))
            .sum::<Vector3<f64>>()
            / first.len() as f64;
        let near = *first
            .iter()
            .min_by(|&&i, &&j| {
                (across(&x[i as usize]) - centre)
                    .norm()
                    .total_cmp(&(across(&x[j as usize]) - centre).norm())
            })
            .expect("three or more");
        let far = *first
            .iter()
            .max_by(|&&i, &&j| {
                (across(&x[i as usize]) - across(&x[near as usize]))
                    .norm()
                    .total_cmp(&(across(&x[j as usize]) - across(&x[near as usize])).norm())
            })
            .expect("three or more");
        let join = across(&x[far as usize]) - across(&x[near as usize]);
        let lateral_start = dofs.len();
        // Across the join: the lateral axis the join is least along.
        let supports = [
            (near, b),
            (near, c),
            (far, if join.x.abs() > join.y.abs() { c } else { b }),
        ];
        for (e, axis) in supports {
            dofs.push(Dof::translation(e, axis));
        }
        values.extend([0.0; 3]);
        let statics = match statics {
            true => Some(Statics::new(x, sample.pairs(), &dofs)?),
            false => None,
        };
        Ok(Uniaxial {
            test: test.clone(),
            statics,
            values,
            far_end,
            lateral: lateral_start..lateral_start + 3,
            gauge,
            core,
            crossing,
            skin,
            ends: [first.len(), second.len()],
            positions: x.to_vec(),
            pairs: sample.pairs().to_vec(),
            layers: [first, second],
            supports,
            stretch: d,
        })
    }

    /// The same test as an explicit run's loading: the end layers' axial
    /// displacements (`-d/2`, `+d/2`) reached linearly over `ramp` seconds and then
    /// held, the three lateral supports held, and three probes: `end` (the
    /// reaction on the second end layer), `gauge` and `core` (the strains of the
    /// gauge elements, and of those inside the skin). At static equilibrium its
    /// nominal reading, `end` over the section against `gauge`, and the strains
    /// are the static solve's, to the beams' nonlinearity (of the order of the
    /// strain).
    pub fn explicit_loading(&self, ramp: f64) -> Result<crate::Loading, UniaxialError> {
        use crate::{Condition, ConditionKind, Probe, ProbeKind, Selector};
        let r = dem_integrate::Ramp::new(vec![[0.0, 0.0], [ramp, 1.0]])
            .map_err(|e| ParameterError::new("ramp", ramp, e.allowed))?;
        let a = self.test.axis;
        let axis = |k: usize| std::array::from_fn(|c| c == k);
        let mut conditions = Vec::new();
        for (layer, sign) in self.layers.iter().zip([-0.5, 0.5]) {
            let mut d = Vector3::zeros();
            d[a] = sign * self.stretch;
            let mut c =
                Condition::new(Selector::Ids(layer.clone()), ConditionKind::Displacement(d));
            c.axes = axis(a);
            c.ramp = Some(r.clone());
            conditions.push(c);
        }
        for (e, k) in self.supports {
            let mut c = Condition::new(
                Selector::Ids(vec![e]),
                ConditionKind::Velocity(Vector3::zeros()),
            );
            c.axes = axis(k);
            conditions.push(c);
        }
        let probe = |name: &str, ids: &[u32], kind| Probe {
            name: name.into(),
            elements: Selector::Ids(ids.to_vec()),
            kind,
        };
        Ok(crate::Loading {
            conditions,
            probes: vec![
                probe("end", &self.layers[1], ProbeKind::Reaction),
                probe("gauge", &self.gauge, ProbeKind::Strain),
                probe("core", &self.core, ProbeKind::Strain),
            ],
            ..Default::default()
        })
    }

    /// `E_M` and `nu_M` as a test machine reads them from the probes of
    /// [`explicit_loading`](Self::explicit_loading) (`Observation::probes`): the
    /// `end` reaction over the section against the `gauge` strain; and `nu_M` of
    /// the `core` strain.
    pub fn explicit_reading(&self, probes: &[f64]) -> [f64; 3] {
        let a = self.test.axis;
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        // The columns: end x y z, gauge xx yy zz yz xz xy misfit, core the same.
        let normal = |at: usize, k: usize| probes[at + k];
        let force = probes[a];
        let stress = force / self.test.area(0.0);
        let (g, k) = (3, 10);
        [
            stress / normal(g, a),
            -0.5 * (normal(g, b) + normal(g, c)) / normal(g, a),
            -0.5 * (normal(k, b) + normal(k, c)) / normal(k, a),
        ]
    }

    /// The test run in time on `sample` with `material`'s beams: local damping 0.7,
    /// [`explicit_loading`](Self::explicit_loading) over 2 us, stopped at an
    /// unbalanced force of `stop` (or after `max_steps`). Returns
    /// [`explicit_reading`](Self::explicit_reading) of the last row and where the
    /// run ended (`equilibrium` false if it never got there).
    pub fn run_explicit(
        &self,
        sample: &Sample,
        material: Material,
        stop: f64,
        max_steps: u64,
    ) -> Result<([f64; 3], crate::RunEnd), UniaxialError> {
        use crate::{Cadences, Damping, Equilibrium, Setup, Simulation};
        let mut setup = Setup::new(material);
        setup.solver.damping = Damping::LocalNonViscous { coefficient: 0.7 };
        setup.loading = self.explicit_loading(2e-6)?;
        setup.stop = Some(Equilibrium {
            unbalanced_force: stop,
        });
        let explicit = |e: String| UniaxialError::Explicit(e);
        let mut sim =
            Simulation::new(sample.clone(), setup).map_err(|e| explicit(e.to_string()))?;
        let cadences = Cadences {
            frame: u64::MAX,
            series: 200,
            checkpoint: u64::MAX,
        };
        let end = crate::run(&mut sim, max_steps, cadences, &mut crate::Discard, |_| true)
            .map_err(|e| explicit(e.to_string()))?;
        let row = end
            .last
            .as_ref()
            .ok_or_else(|| explicit("no series row".into()))?;
        Ok((self.explicit_reading(&row.probes), end))
    }

    /// The underlying static problem (its size, its factor); `None` for a test set
    /// up with [`explicit`](Self::explicit).
    pub fn statics(&self) -> Option<&Statics> {
        self.statics.as_ref()
    }

    /// Runs the test with the sample's beams of `material`.
    pub fn run(
        &self,
        sample: &Sample,
        material: &Material,
    ) -> Result<UniaxialResult, UniaxialError> {
        material.validate()?;
        if sample.positions() != self.positions.as_slice()
            || sample.pairs() != self.pairs.as_slice()
        {
            return Err(UniaxialError::Sample(
                "the sample is not the one the test was set up on".into(),
            ));
        }
        self.run_with(&stiffnesses(sample, material))
    }

    /// [`run`](Self::run) for each material, in parallel over the thread pool (each
    /// solve on one thread, so the answers are those of `run`, bit for bit). The
    /// sweep of `r_tilde` a calibration makes.
    pub fn sweep(
        &self,
        sample: &Sample,
        materials: &[Material],
    ) -> Result<Vec<UniaxialResult>, UniaxialError> {
        use rayon::prelude::*;
        materials.par_iter().map(|m| self.run(sample, m)).collect()
    }

    /// Runs the test with these beam stiffnesses (one per bond).
    pub fn run_with(&self, stiffness: &[BeamStiffness]) -> Result<UniaxialResult, UniaxialError> {
        let n = self.positions.len();
        let Some(statics) = &self.statics else {
            return Err(UniaxialError::Sample(
                "the test was set up for explicit runs only (`Uniaxial::explicit`): no static solve".into(),
            ));
        };
        let s = statics.solve(stiffness, &self.values, &vec![0.0; DOFS * n])?;
        let a = self.test.axis;
        let force: f64 = self.far_end.iter().map(|&k| s.reaction[k]).sum();
        let support = self
            .lateral
            .clone()
            .map(|k| s.reaction[k].abs())
            .fold(0.0, f64::max);
        // The axial force through the mid-plane: what the lower side's beams hold the
        // upper side with, K d on the upper end of each crossing bond.
        let (mut through, mut through_core) = (0.0, 0.0);
        for &(b, [lo, up], inside) in &self.crossing {
            let [i, j] = self.pairs[b];
            let x = (self.positions[j as usize] - self.positions[i as usize]).normalize();
            let k = linear_stiffness(&stiffness[b], &x);
            let mut d = SVector::<f64, 12>::zeros();
            for (end, e) in [i, j].iter().enumerate() {
                d.fixed_rows_mut::<3>(6 * end)
                    .copy_from(&s.displacement[*e as usize]);
                d.fixed_rows_mut::<3>(6 * end + 3)
                    .copy_from(&s.rotation[*e as usize]);
            }
            let y = k * d;
            let upper = if up == j { 6 } else { 0 };
            debug_assert!(lo != up);
            let f = y[upper + a];
            through += f;
            if inside {
                through_core += f;
            }
        }
        let nominal = self.reading(&s.displacement, &self.gauge, force / self.test.area(0.0))?;
        let bulk = self.reading(
            &s.displacement,
            &self.core,
            through_core / self.test.area(self.skin),
        )?;
        Ok(UniaxialResult {
            bulk,
            nominal,
            end_elements: self.ends,
            skin: self.skin,
            section_balance: through / force - 1.0,
            solve_residual: s.residual,
            support_reaction: support / force.abs().max(f64::MIN_POSITIVE),
        })
    }

    /// Moduli from an axial stress and the affine fit over `set`.
    fn reading(
        &self,
        u: &[Vector3<f64>],
        set: &[u32],
        stress: f64,
    ) -> Result<Reading, UniaxialError> {
        let (strain, fit_residual) = crate::loading::fit_strain(&self.positions, |i| u[i], set)
            .ok_or_else(|| {
                UniaxialError::Sample("the fitted elements lie in a plane: no affine fit".into())
            })?;
        let a = self.test.axis;
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        Ok(Reading {
            young: stress / strain[(a, a)],
            poisson: -0.5 * (strain[(b, b)] + strain[(c, c)]) / strain[(a, a)],
            stress,
            strain,
            elements: set.len(),
            fit_residual,
        })
    }
}

/// The beams of `sample` in `material`, as stiffnesses.
fn stiffnesses(sample: &Sample, material: &Material) -> Vec<BeamStiffness> {
    sample
        .sections(material)
        .iter()
        .map(BeamStiffness::of)
        .collect()
}
