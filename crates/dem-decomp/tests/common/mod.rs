//! The sample and the per-rank load evaluation that the emulated-rank tests and
//! the MPI example (`examples/mpi_loads.rs`) share.
#![allow(dead_code)]

use dem_bonds::{BeamBonds, Incidence, LoadBuffers};
use dem_decomp::{Partition, Subdomain, Transport};
use dem_integrate::{
    Damping, Elements, ForceField, Integrator, LoadError, RotationScheme, TileFold, fold_tiles,
};
use dem_sim::Material;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// A 10 mm sphere of `n` elements with its beams, deformed (shifts up to 0.5 um,
/// turns up to 5 mrad) so that every bond carries every load.
pub fn sample(n: usize) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>, BeamBonds) {
    let s = dem_fixtures::sphere(n, 0.01, 3);
    let bonds = s.beams(&Material::TABLE_I).unwrap();
    let mut x = s.positions().to_vec();
    let mut q = vec![UnitQuaternion::identity(); n];
    dem_fixtures::deform(&mut x, &mut q, 1e-6, 0.01);
    (x, q, bonds)
}

/// Each element's bond count as end 1: the work the partition balances.
pub fn weights(bonds: &BeamBonds, n: usize) -> Vec<u32> {
    let mut w = vec![0u32; n];
    for p in &bonds.pairs {
        w[p[0] as usize] += 1;
    }
    w
}

/// The loads rank `sub.rank()` finds for its owned elements, from the owned
/// positions and orientations alone (the ghosts start as NaN).
pub fn rank_loads(
    sub: &Subdomain,
    bonds: &BeamBonds,
    serial_plan: &[(u32, u32)],
    x: &[Vector3<f64>],
    q: &[UnitQuaternion<f64>],
    transport: &mut dyn Transport,
) -> Vec<f64> {
    let local = bonds.select(sub.bonds(), sub.pairs()).unwrap();
    let plan = sub.segment_plan(serial_plan).unwrap();
    let inc = local.incidence_planned(sub.len(), &plan).unwrap();
    let nan = f64::NAN;
    let mut xl = vec![Vector3::repeat(nan); sub.len()];
    let mut ql =
        vec![UnitQuaternion::new_unchecked(Quaternion::new(nan, nan, nan, nan)); sub.len()];
    for k in sub.owned_local() {
        let g = sub.elements()[k] as usize;
        (xl[k], ql[k]) = (x[g], q[g]);
    }
    forward(sub, &mut xl, &mut ql, transport);
    // Every element a local bond touches is now known.
    for p in sub.pairs() {
        for &e in p {
            assert!(xl[e as usize].x.is_finite() && ql[e as usize].w.is_finite());
        }
    }
    let (mut f, mut t) = (
        vec![Vector3::zeros(); sub.len()],
        vec![Vector3::zeros(); sub.len()],
    );
    local
        .element_loads(&inc, &xl, &ql, &mut LoadBuffers::default(), &mut f, &mut t)
        .unwrap();
    sub.owned_local()
        .flat_map(|k| f[k].iter().chain(t[k].iter()).copied().collect::<Vec<_>>())
        .collect()
}

/// Fills the ghosts' positions and orientations from their owners: one message
/// per neighbour carrying both.
pub fn forward(
    sub: &Subdomain,
    x: &mut [Vector3<f64>],
    q: &mut [UnitQuaternion<f64>],
    transport: &mut dyn Transport,
) {
    sub.halo()
        .forward(
            transport,
            &mut [
                (bytemuck::cast_slice_mut(x), 3),
                (bytemuck::cast_slice_mut(q), 4),
            ],
        )
        .unwrap();
}

/// The serial pass's loads on every element, force then torque, as bits.
pub fn serial_loads(x: &[Vector3<f64>], q: &[UnitQuaternion<f64>], bonds: &BeamBonds) -> Vec<u64> {
    let n = x.len();
    let inc = bonds.incidence(n);
    let (mut f, mut t) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
    bonds
        .element_loads(&inc, x, q, &mut LoadBuffers::default(), &mut f, &mut t)
        .unwrap();
    (0..n)
        .flat_map(|e| {
            f[e].iter()
                .chain(t[e].iter())
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The partition of `bonds`' sample over `ranks`, cut on the serial segments and
/// balanced on the bonds by end 1.
pub fn partition(bonds: &BeamBonds, n: usize, ranks: usize) -> Partition {
    let cuts: Vec<u32> = bonds.segment_bounds(n).iter().map(|s| s.1).collect();
    Partition::for_bonds(n, &bonds.pairs, &cuts, ranks).unwrap()
}

/// Seconds one forward halo of positions and orientations takes on this rank: the
/// fastest and the median of `reps` exchanges.
pub fn halo_seconds(
    sub: &Subdomain,
    x: &[Vector3<f64>],
    q: &[UnitQuaternion<f64>],
    transport: &mut dyn Transport,
    reps: usize,
) -> (f64, f64) {
    let mut xl: Vec<Vector3<f64>> = sub.elements().iter().map(|&g| x[g as usize]).collect();
    let mut ql: Vec<UnitQuaternion<f64>> = sub.elements().iter().map(|&g| q[g as usize]).collect();
    let mut times: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = std::time::Instant::now();
            forward(sub, &mut xl, &mut ql, transport);
            t0.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    (times[0], times[reps / 2])
}

/// The serial loads: the fused pass over all bonds.
pub struct Serial<'a> {
    pub bonds: &'a BeamBonds,
    pub inc: Incidence,
    pub buffers: LoadBuffers,
}

impl ForceField for Serial<'_> {
    fn loads(
        &mut self,
        _: u64,
        _: f64,
        el: &Elements,
        f: &mut [Vector3<f64>],
        t: &mut [Vector3<f64>],
    ) -> Result<(), LoadError> {
        let (x, q) = (&el.position, &el.orientation);
        Ok(self
            .bonds
            .element_loads(&self.inc, x, q, &mut self.buffers, f, t)?)
    }
}

/// One rank's loads: its elements' state into the local arrays, the ghosts by the
/// halo, its bonds on the plan of its segments, its elements' sums back.
pub struct Rank<'a, T: Transport> {
    pub sub: &'a Subdomain,
    pub bonds: BeamBonds,
    pub inc: Incidence,
    pub buffers: LoadBuffers,
    pub x: Vec<Vector3<f64>>,
    pub q: Vec<UnitQuaternion<f64>>,
    pub f: Vec<Vector3<f64>>,
    pub t: Vec<Vector3<f64>>,
    pub transport: T,
    /// Seconds spent in the halo.
    pub halo_seconds: f64,
}

impl<'a, T: Transport> Rank<'a, T> {
    /// Rank `sub.rank()`'s field: its share of `bonds` on the plan of its segments
    /// (`serial` the serial pass's bounds), talking through `transport`.
    pub fn new(sub: &'a Subdomain, bonds: &BeamBonds, serial: &[(u32, u32)], transport: T) -> Self {
        let local = bonds.select(sub.bonds(), sub.pairs()).unwrap();
        let plan = sub.segment_plan(serial).unwrap();
        let inc = local.incidence_planned(sub.len(), &plan).unwrap();
        let held = sub.len();
        Rank {
            sub,
            bonds: local,
            inc,
            buffers: LoadBuffers::default(),
            x: vec![Vector3::zeros(); held],
            q: vec![UnitQuaternion::identity(); held],
            f: vec![Vector3::zeros(); held],
            t: vec![Vector3::zeros(); held],
            transport,
            halo_seconds: 0.0,
        }
    }
}

impl<T: Transport> ForceField for Rank<'_, T> {
    fn loads(
        &mut self,
        _: u64,
        _: f64,
        el: &Elements,
        f: &mut [Vector3<f64>],
        t: &mut [Vector3<f64>],
    ) -> Result<(), LoadError> {
        let own = self.sub.owned_local();
        self.x[own.clone()].copy_from_slice(&el.position);
        self.q[own.clone()].copy_from_slice(&el.orientation);
        let t0 = std::time::Instant::now();
        forward(self.sub, &mut self.x, &mut self.q, &mut self.transport);
        self.halo_seconds += t0.elapsed().as_secs_f64();
        let (x, q) = (&self.x, &self.q);
        self.bonds
            .element_loads(&self.inc, x, q, &mut self.buffers, &mut self.f, &mut self.t)?;
        f.copy_from_slice(&self.f[own.clone()]);
        t.copy_from_slice(&self.t[own]);
        Ok(())
    }
}

/// The elements `range` of the sample, set vibrating: a velocity of up to 0.5 mm/s
/// and a spin of up to 0.5 rad/s per component, the same function of the global
/// index on every rank.
pub fn elements(x: &[Vector3<f64>], r: &[f64], range: std::ops::Range<usize>) -> Elements {
    let density = Material::TABLE_I.density;
    let mut el = Elements::spheres(&x[range.clone()], &r[range.clone()], density);
    for (k, g) in range.enumerate() {
        let w = dem_fixtures::wobble(g);
        el.velocity[k] = w * 1e-3;
        el.angular_velocity[k] = Vector3::new(w.z, w.x, w.y);
    }
    el
}

pub fn integrator(dt: f64) -> Integrator {
    let mut it = Integrator::new(dt, RotationScheme::ExponentialMap);
    it.damping = Damping::LocalNonViscous { coefficient: 0.7 };
    it
}

/// A quarter of `sqrt(m / k)` for the lightest element and the stiffest bond: a
/// step well inside the beams' stability limit.
pub fn safe_dt(radii: &[f64], bonds: &BeamBonds) -> f64 {
    let r_min = radii.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    let m_min = Material::TABLE_I.density * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
    let k_max = bonds.stiffness().iter().fold(0.0f64, |a, s| a.max(s.axial));
    0.25 * (m_min / k_max).sqrt()
}

/// Every element's position, velocity, spin and orientation (x, y, z, w), in
/// element order.
pub fn state(el: &Elements) -> Vec<f64> {
    (0..el.len())
        .flat_map(|k| {
            let (p, v, w) = (el.position[k], el.velocity[k], el.angular_velocity[k]);
            let q = el.orientation[k].coords;
            [
                p.x, p.y, p.z, v.x, v.y, v.z, w.x, w.y, w.z, q.x, q.y, q.z, q.w,
            ]
        })
        .collect()
}

/// A rank's share of the integrator's sums over the elements (the damping's
/// energy, the kick gap) folded with every rank's: the tiles of all ranks gathered
/// in rank order, which is element order, and folded as one process folds them.
pub struct RankFold<T: Transport> {
    pub transport: T,
}

impl<T: Transport> TileFold for RankFold<T> {
    fn fold(&mut self, tiles: &[[f64; 4]]) -> Result<[f64; 4], LoadError> {
        let all = self.transport.all_gather(bytemuck::cast_slice(tiles))?;
        let tiles: Vec<[f64; 4]> = all
            .iter()
            .flat_map(|v| v.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]))
            .collect();
        Ok(fold_tiles(&tiles))
    }
}

/// Asserts that the ranks' states, in rank order, are `serial`'s to the bit:
/// positions, velocities, spins and orientations.
pub fn assert_gathered<'a>(
    ranks: impl Iterator<Item = &'a Elements> + Clone,
    serial: &Elements,
    what: &str,
) {
    let bits3 = |v: &[Vector3<f64>]| -> Vec<u64> {
        v.iter()
            .flat_map(|a| a.iter().map(|c| c.to_bits()))
            .collect()
    };
    let cat3 = |get: fn(&Elements) -> &Vec<Vector3<f64>>| -> Vec<u64> {
        ranks.clone().flat_map(|e| bits3(get(e))).collect()
    };
    assert_eq!(
        cat3(|e| &e.position),
        bits3(&serial.position),
        "{what}: positions"
    );
    assert_eq!(
        cat3(|e| &e.velocity),
        bits3(&serial.velocity),
        "{what}: velocities"
    );
    assert_eq!(
        cat3(|e| &e.angular_velocity),
        bits3(&serial.angular_velocity),
        "{what}: spins"
    );
    let q = |v: &[UnitQuaternion<f64>]| -> Vec<u64> {
        v.iter()
            .flat_map(|a| a.coords.iter().map(|c| c.to_bits()))
            .collect()
    };
    let gathered: Vec<u64> = ranks.flat_map(|e| q(&e.orientation)).collect();
    assert_eq!(gathered, q(&serial.orientation), "{what}: orientations");
}
