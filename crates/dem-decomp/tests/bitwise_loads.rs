//! The decomposition on a packed sphere: ranks run as threads over the emulated
//! transport, each starting from its owned elements only, fill their ghosts by the
//! halo and evaluate their bonds with the serial segments; the loads of every
//! element are the serial pass's to the bit, for every rank count.

mod common;

use common::{forward, partition, rank_loads, sample, serial_loads, weights};
use dem_bonds::LoadBuffers;
use dem_decomp::{DecompError, Emulated, Partition, Subdomain, Transport};
use nalgebra::{UnitQuaternion, Vector3};

#[test]
fn distributed_loads_are_the_serial_loads_bit_for_bit() {
    let n = 12_000;
    let (x, q, bonds) = sample(n);
    let serial = serial_loads(&x, &q, &bonds);
    // The comparison has teeth: the same loads summed in another order (each
    // element's bonds gathered in bond order, no segments) differ in the last bits
    // on most elements.
    let mut loads = Vec::new();
    bonds.compute(&x, &q, &mut loads).unwrap();
    let (mut f, mut t) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
    bonds.accumulate(&bonds.incidence(n), &loads, &mut f, &mut t);
    let other = (0..n)
        .filter(|&e| {
            let bits: Vec<u64> = f[e]
                .iter()
                .chain(t[e].iter())
                .map(|v| v.to_bits())
                .collect();
            bits[..] != serial[6 * e..6 * e + 6]
        })
        .count();
    assert!(other > n / 2, "only {other} of {n} elements differ");
    let plan = bonds.segment_bounds(n);
    for ranks in [1, 2, 3, 4, 7] {
        let part = partition(&bonds, n, ranks);
        let subs: Vec<Subdomain> = (0..ranks)
            .map(|r| Subdomain::build(&part, &bonds.pairs, r).unwrap())
            .collect();
        let gathered = std::thread::scope(|s| {
            let handles: Vec<_> = subs
                .iter()
                .zip(Emulated::world(ranks))
                .map(|(sub, mut tr)| {
                    let (bonds, plan, x, q) = (&bonds, &plan, &x, &q);
                    s.spawn(move || {
                        let mine = rank_loads(sub, bonds, plan, x, q, &mut tr);
                        tr.all_gather(&mine).unwrap()
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap())
                .collect::<Vec<_>>()
        });
        // Every rank holds the same gather; in rank order it is the serial array.
        for g in &gathered[1..] {
            assert_eq!(g, &gathered[0]);
        }
        let got: Vec<u64> = gathered[0].concat().iter().map(|v| v.to_bits()).collect();
        assert_eq!(got.len(), serial.len());
        let differ = got.iter().zip(&serial).filter(|(a, b)| a != b).count();
        assert_eq!(
            differ, 0,
            "{ranks} ranks: {differ} load components differ from the serial pass"
        );
        // Morton ranges keep the halo small: fewer ghosts than owned elements
        // even for the smallest range, and at two ranks a few per cent of the
        // bonds cut (2.8 % on the main job's 20 000 elements, `dem check --ranks 2`).
        for sub in &subs {
            let owned = sub.owned_local().len();
            assert!(
                sub.ghosts() < owned,
                "{ranks} ranks: rank {} holds {} ghosts for {owned} owned",
                sub.rank(),
                sub.ghosts()
            );
            if ranks == 2 {
                assert!(
                    sub.cut_bonds() < bonds.len() / 20,
                    "{} cut bonds",
                    sub.cut_bonds()
                );
            }
            assert_eq!(sub.halo().sent() == 0, ranks == 1);
        }
    }
}

#[test]
fn the_halo_is_symmetric_and_the_partition_balances_the_bonds() {
    let n = 6000;
    let (_, _, bonds) = sample(n);
    let plan = bonds.segment_bounds(n);
    let cuts: Vec<u32> = plan.iter().map(|s| s.1).collect();
    let w = weights(&bonds, n);
    let part = Partition::balanced(n, &cuts, &w, 3).unwrap();
    let subs: Vec<Subdomain> = (0..3)
        .map(|r| Subdomain::build(&part, &bonds.pairs, r).unwrap())
        .collect();
    for a in &subs {
        for (b, list) in a.halo().sends() {
            // What a sends b is, in order, what b receives from a.
            let (_, slots) = subs[*b]
                .halo()
                .recvs()
                .iter()
                .find(|(r, _)| *r == a.rank())
                .unwrap();
            let sent: Vec<u32> = list.iter().map(|&k| a.elements()[k as usize]).collect();
            let got: Vec<u32> = slots
                .clone()
                .map(|k| subs[*b].elements()[k as usize])
                .collect();
            assert_eq!(sent, got);
        }
        for (k, &g) in a.elements().iter().enumerate() {
            assert_eq!(a.local(g), Some(k as u32));
        }
    }
    // Each bond is held by the ranks of its ends: the cut ones twice.
    let held: usize = subs.iter().map(|s| s.bonds().len()).sum();
    let cut: usize = subs.iter().map(|s| s.cut_bonds()).sum();
    assert_eq!(held - cut / 2, bonds.len());
    // The ranges fall on segment starts; the heaviest is within one segment of
    // the mean (the linear partition's bound), each element counting its bonds as
    // end 1 and 1 for itself.
    let load = |r: std::ops::Range<u32>| -> u64 { r.map(|e| u64::from(w[e as usize]) + 1).sum() };
    let per_rank: Vec<u64> = subs.iter().map(|s| load(s.owned())).collect();
    let bounds = bonds.segment_bounds(n);
    let piece = bounds
        .windows(2)
        .map(|p| load(p[0].1..p[1].1))
        .max()
        .unwrap();
    let mean = per_rank.iter().sum::<u64>() as f64 / 3.0;
    assert!(
        *per_rank.iter().max().unwrap() as f64 <= mean + piece as f64,
        "{per_rank:?}, pieces up to {piece}"
    );
}

#[test]
fn bad_decompositions_are_refused_with_the_reason() {
    let n = 4000;
    let (_, _, bonds) = sample(n);
    let plan = bonds.segment_bounds(n);
    let cuts: Vec<u32> = plan.iter().map(|s| s.1).collect();
    let segments = plan.len() - 1;
    let w = weights(&bonds, n);
    let e = Partition::balanced(n, &cuts, &w, segments + 1).unwrap_err();
    assert_eq!(
        e,
        DecompError::TooManyRanks {
            ranks: segments + 1,
            segments
        }
    );
    assert!(e.to_string().contains(&format!("at most {segments} ranks")));
    assert_eq!(
        Partition::balanced(n, &cuts, &w, 0).unwrap_err(),
        DecompError::NoRanks
    );
    // A cut off the serial segments builds, but its plan is refused.
    let off = cuts[1] + 1;
    let part = Partition::from_starts(n, &[0, off]).unwrap();
    let sub = Subdomain::build(&part, &bonds.pairs, 1).unwrap();
    assert_eq!(
        sub.segment_plan(&plan).unwrap_err(),
        DecompError::NotOnSegment {
            rank: 1,
            element: off
        }
    );
    assert!(matches!(
        Partition::from_starts(n, &[0, 10, 10]).unwrap_err(),
        DecompError::BadStarts { .. }
    ));
    let mut unsorted = bonds.pairs.clone();
    let last = unsorted.len() - 1;
    unsorted.swap(0, last);
    assert!(matches!(
        Subdomain::build(&part, &unsorted, 0).unwrap_err(),
        DecompError::Unsorted { .. }
    ));
    assert_eq!(
        Subdomain::build(&part, &[[0, n as u32]], 0).unwrap_err(),
        DecompError::BondOutOfRange {
            bond: 0,
            element: n as u32,
            elements: n
        }
    );
}

#[test]
fn a_rank_waiting_for_one_that_left_gets_an_error() {
    let mut world = Emulated::world(2);
    let gone = world.pop().unwrap();
    drop(gone);
    let mut r0 = world.pop().unwrap();
    let mut buf = [0.0; 3];
    let e = r0.exchange(&[], &mut [(1, &mut buf[..])]).unwrap_err();
    assert!(e.to_string().contains("rank 1 is gone"), "{e}");
}

/// The buffers of a load pass that also summed the elastic energy.
fn energy_of(
    b: &dem_bonds::BeamBonds,
    x: &[Vector3<f64>],
    q: &[UnitQuaternion<f64>],
    inc: &dem_bonds::Incidence,
) -> LoadBuffers {
    let (mut f, mut t) = (
        vec![Vector3::zeros(); x.len()],
        vec![Vector3::zeros(); x.len()],
    );
    let mut buffers = LoadBuffers {
        energy: Some(0.0),
        ..LoadBuffers::default()
    };
    b.element_loads(inc, x, q, &mut buffers, &mut f, &mut t)
        .unwrap();
    buffers
}

#[test]
fn the_elastic_energy_folds_over_ranks_to_the_serial_sum_bit_for_bit() {
    let n = 12_000;
    let (x, q, bonds) = sample(n);
    let serial = energy_of(&bonds, &x, &q, &bonds.incidence(n))
        .energy
        .unwrap();
    assert!(serial > 0.0);
    let plan = bonds.segment_bounds(n);
    for ranks in [2, 3, 4] {
        let part = partition(&bonds, n, ranks);
        let folded = std::thread::scope(|s| {
            let handles: Vec<_> = Emulated::world(ranks)
                .into_iter()
                .enumerate()
                .map(|(r, mut tr)| {
                    let (part, bonds, plan, x, q) = (&part, &bonds, &plan, &x, &q);
                    s.spawn(move || {
                        let sub = Subdomain::build(part, &bonds.pairs, r).unwrap();
                        let local = bonds.select(sub.bonds(), sub.pairs()).unwrap();
                        let mine = sub.segment_plan(plan).unwrap();
                        let inc = local.incidence_planned(sub.len(), &mine).unwrap();
                        let mut xl: Vec<Vector3<f64>> =
                            sub.elements().iter().map(|&g| x[g as usize]).collect();
                        let mut ql: Vec<UnitQuaternion<f64>> =
                            sub.elements().iter().map(|&g| q[g as usize]).collect();
                        forward(&sub, &mut xl, &mut ql, &mut tr);
                        let b = energy_of(&local, &xl, &ql, &inc);
                        let own = b.segment_energy[Subdomain::owned_segments(&mine)].to_vec();
                        // Every rank folds the same partials in the same order.
                        tr.all_gather(&own).unwrap().concat().iter().sum::<f64>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap())
                .collect::<Vec<f64>>()
        });
        for e in folded {
            assert_eq!(
                e.to_bits(),
                serial.to_bits(),
                "{ranks} ranks: {e:e} J against {serial:e} J"
            );
        }
    }
}
