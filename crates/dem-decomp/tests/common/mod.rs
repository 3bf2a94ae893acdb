//! The sample and the per-rank load evaluation that the emulated-rank tests and
//! the MPI example (`examples/mpi_loads.rs`) share.
#![allow(dead_code)]

use dem_bonds::{BeamBonds, LoadBuffers};
use dem_decomp::{Partition, Subdomain, Transport};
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
    Partition::balanced(n, &cuts, &weights(bonds, n), ranks).unwrap()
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
