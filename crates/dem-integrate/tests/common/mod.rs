//! A bonded silica sample and its beam force field, for the integration tests.
#![allow(dead_code)]

use dem_bonds::{BeamBonds, LoadBuffers, strain_with};
use dem_geometry::{BondParams, Domain, PackingParams, create_bonds, pack};
use dem_integrate::{BondStiffness, Elements, ForceField};
use nalgebra::Vector3;

pub struct BeamField {
    pub bonds: BeamBonds,
    incidence: dem_bonds::set::Incidence,
    loads: LoadBuffers,
}

impl ForceField for BeamField {
    fn loads(
        &mut self,
        _step: u64,
        _time: f64,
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
            .map_err(|e| e.to_string())
    }
}

impl BeamField {
    pub fn from_bonds(bonds: BeamBonds, n: usize) -> Self {
        let incidence = bonds.incidence(n);
        BeamField {
            bonds,
            incidence,
            loads: LoadBuffers::default(),
        }
    }

    /// Elastic energy of every beam: `1/2 k_a dl^2 + 1/2 k_t phi^2 +
    /// 2 k_b (t1^2 + t1 t2 + t2^2)` per bending plane (the potential of Eq. 1-4).
    pub fn energy(&self, el: &Elements) -> f64 {
        let b = &self.bonds;
        (0..b.len())
            .map(|k| {
                let [i, j] = b.pairs[k];
                let (i, j) = (i as usize, j as usize);
                let s = &b.sections()[k];
                let st = strain_with(
                    b.measure,
                    s,
                    &b.frames[k],
                    &el.position[i],
                    &el.orientation[i],
                    &el.position[j],
                    &el.orientation[j],
                )
                .unwrap();
                let l = s.rest_length;
                let (ka, kb) = (s.young * s.area() / l, s.young * s.inertia() / l);
                let kt = s.shear_modulus() * s.polar_inertia() / l;
                let (a, c) = (st.theta1, st.theta2);
                0.5 * ka * st.dl * st.dl
                    + 0.5 * kt * st.twist() * st.twist()
                    + 2.0
                        * kb
                        * (a.y * a.y + a.y * c.y + c.y * c.y + a.z * a.z + a.z * c.z + c.z * c.z)
            })
            .sum()
    }

    pub fn stiffness(&self) -> Vec<BondStiffness> {
        self.bonds
            .pairs
            .iter()
            .zip(self.bonds.sections())
            .map(|(&[i, j], s)| {
                let l = s.rest_length;
                BondStiffness {
                    i,
                    j,
                    axial: s.young * s.area() / l,
                    bending: 2.0 * s.young * s.inertia() / l,
                    torsion: s.shear_modulus() * s.polar_inertia() / l,
                    length: l,
                }
            })
            .collect()
    }
}

/// A silica sphere of `n` elements (Table I: E_mu 129 GPa, r_tilde 0.6, nu 0.3,
/// element density 2200 / 0.68), at rest, with its beams.
pub fn silica_sample(n: usize, diameter: f64) -> (Elements, BeamField) {
    silica_sample_chi(n, diameter, 0.25)
}

/// The same with polydispersity `chi`.
pub fn silica_sample_chi(n: usize, diameter: f64, chi: f64) -> (Elements, BeamField) {
    let mut params = PackingParams::new(Domain::Sphere { diameter }, n);
    params.chi = chi;
    params.force_tolerance = 1e-3;
    let p = pack(&params).unwrap();
    let b = create_bonds(&p.positions, &p.radii, &BondParams::default()).unwrap();
    let el = Elements::spheres(&p.positions, &p.radii, 2200.0 / 0.68);
    let bonds = BeamBonds::with_material(
        &b.pairs,
        &b.rest_length,
        &p.radii,
        0.6,
        129e9,
        0.3,
        &el.position,
        &el.orientation,
    )
    .unwrap();
    let incidence = bonds.incidence(el.len());
    (
        el,
        BeamField {
            bonds,
            incidence,
            loads: LoadBuffers::default(),
        },
    )
}

/// Deterministic small random velocities and spins (a vibrating sample).
pub fn shake(el: &mut Elements, speed: f64, spin: f64) {
    for k in 0..el.len() {
        let a = (k as f64 * 0.618_033_988_75).fract() - 0.5;
        let b = (k as f64 * 0.414_213_562_37).fract() - 0.5;
        let c = (k as f64 * 0.732_050_807_57).fract() - 0.5;
        el.velocity[k] = Vector3::new(a, b, c) * speed;
        el.angular_velocity[k] = Vector3::new(c, a, b) * spin;
    }
}
