//! A whole bonded sample: the set's loads obey Newton's third law in total, the
//! force loop gives the same bits on 1 and 2 threads, the block kernel gives the
//! same bits on every instruction set and the scalar kernel's loads, and the fused
//! pass (`element_loads`) gives what loads then accumulation give.

use dem_bonds::{
    BeamBonds, BeamLoads, BeamSection, EndLoads, Isa, LoadBuffers, RotationMeasure, beam_loads_with,
};
use dem_sim::Material;
use nalgebra::{UnitQuaternion, Vector3};

/// A 10 mm silica sphere of `n` elements, unrotated, with its beams.
fn sample(n: usize) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>, BeamBonds) {
    let s = dem_fixtures::sphere(n, 0.01, 1);
    let bonds = s.beams(&Material::TABLE_I).unwrap();
    (
        s.positions().to_vec(),
        vec![UnitQuaternion::identity(); n],
        bonds,
    )
}

/// A deterministic deformation: shifts up to `scale / 2`, turns up to 5 mrad.
fn deform(x: &mut [Vector3<f64>], q: &mut [UnitQuaternion<f64>], scale: f64) {
    dem_fixtures::deform(x, q, scale, 0.01);
}

#[test]
fn a_deformed_sample_is_in_global_balance() {
    let (mut x, mut q, bonds) = sample(3000);
    deform(&mut x, &mut q, 1e-6);
    let mut loads: Vec<BeamLoads> = Vec::new();
    bonds.compute(&x, &q, &mut loads).unwrap();
    let inc = bonds.incidence(x.len());
    let (mut f, mut t) = (
        vec![Vector3::zeros(); x.len()],
        vec![Vector3::zeros(); x.len()],
    );
    bonds.accumulate(&inc, &loads, &mut f, &mut t);
    let total_f: Vector3<f64> = f.iter().sum();
    let total_t: Vector3<f64> = t
        .iter()
        .zip(&x)
        .zip(&f)
        .map(|((t, p), f)| t + p.cross(f))
        .sum();
    let scale_f: f64 = f.iter().map(|v| v.norm()).sum();
    let scale_t: f64 = t.iter().map(|v| v.norm()).sum::<f64>()
        + x.iter()
            .zip(&f)
            .map(|(p, f)| p.norm() * f.norm())
            .sum::<f64>();
    assert!(scale_f > 0.0);
    assert!(total_f.norm() < 1e-12 * scale_f, "net force {total_f}");
    assert!(total_t.norm() < 1e-12 * scale_t, "net torque {total_t}");
    // Undeformed: nothing but round-off (quaternion rotations of the end frames),
    // against the force of a unit strain E S and the torque E S l.
    let (x0, q0, _) = sample(3000);
    bonds.compute(&x0, &q0, &mut loads).unwrap();
    for (l, s) in loads.iter().zip(bonds.sections()) {
        let fs = s.young * s.area();
        assert!(l.f1.norm() < 1e-13 * fs && l.t1.norm() < 1e-13 * fs * s.rest_length);
    }
}

#[test]
fn force_loop_is_bitwise_identical_on_one_and_two_threads() {
    let (mut x, mut q, bonds) = sample(12_000);
    deform(&mut x, &mut q, 1e-6);
    let inc = bonds.incidence(x.len());
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut loads = Vec::new();
            bonds.compute(&x, &q, &mut loads).unwrap();
            let (mut f, mut t) = (
                vec![Vector3::zeros(); x.len()],
                vec![Vector3::zeros(); x.len()],
            );
            bonds.accumulate(&inc, &loads, &mut f, &mut t);
            (f, t)
        })
    };
    let (f1, t1) = run(1);
    let (f2, t2) = run(2);
    assert!(f1.iter().zip(&f2).all(|(a, b)| {
        a.iter()
            .zip(b.iter())
            .all(|(u, v)| u.to_bits() == v.to_bits())
    }));
    assert!(t1.iter().zip(&t2).all(|(a, b)| {
        a.iter()
            .zip(b.iter())
            .all(|(u, v)| u.to_bits() == v.to_bits())
    }));
}

/// Loads then accumulation, the reference for the fused pass.
fn two_pass(
    bonds: &BeamBonds,
    x: &[Vector3<f64>],
    q: &[UnitQuaternion<f64>],
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Vec<BeamLoads>) {
    let mut loads = Vec::new();
    bonds.compute(x, q, &mut loads).unwrap();
    let (mut f, mut t) = (
        vec![Vector3::zeros(); x.len()],
        vec![Vector3::zeros(); x.len()],
    );
    bonds.accumulate(&bonds.incidence(x.len()), &loads, &mut f, &mut t);
    (f, t, loads)
}

fn fused(
    bonds: &BeamBonds,
    x: &[Vector3<f64>],
    q: &[UnitQuaternion<f64>],
    threads: usize,
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>, LoadBuffers) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let inc = bonds.incidence(x.len());
    // Stale values in every buffer: the pass must overwrite them all.
    let (mut f, mut t) = (
        vec![Vector3::repeat(7.0); x.len()],
        vec![Vector3::repeat(-3.0); x.len()],
    );
    let mut buffers = LoadBuffers {
        deferred: vec![EndLoads::default(); 5],
        bond_forces: Some(vec![Vector3::repeat(1.0); 3]),
        energy: None,
        segment_energy: vec![1.0; 2],
    };
    pool.install(|| bonds.element_loads(&inc, x, q, &mut buffers, &mut f, &mut t))
        .unwrap();
    (f, t, buffers)
}

fn bits(v: &[Vector3<f64>]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|v| [v.x, v.y, v.z].map(f64::to_bits))
        .collect()
}

/// The fused pass sums the same loads in another order (its own segment's in bond
/// order, then the deferred far ends, against the incidence order of the two-pass
/// path): each element's sum of about 13 loads may differ by a few ulps of its
/// largest term. Bound: 1e-13 of the largest bond load at the element (measured:
/// 2e-16). The kept loads are the kernel's, bit for bit: every bond's force on end
/// 1, and the deferred far ends of exactly the bonds whose end 2 is outside their
/// segment.
fn assert_same_sums(
    bonds: &BeamBonds,
    x: &[Vector3<f64>],
    q: &[UnitQuaternion<f64>],
    (f, t, buffers): &(Vec<Vector3<f64>>, Vec<Vector3<f64>>, LoadBuffers),
) {
    let (f0, t0, loads) = two_pass(bonds, x, q);
    let inc = bonds.incidence(x.len());
    for e in 0..x.len() {
        let (fs, ts) = inc.of(e).fold((0.0f64, 0.0f64), |(a, b), (k, _)| {
            let l = &loads[k];
            (a.max(l.f1.norm()), b.max(l.t1.norm()).max(l.t2.norm()))
        });
        assert!((f[e] - f0[e]).norm() <= 1e-13 * fs, "element {e} force");
        assert!((t[e] - t0[e]).norm() <= 1e-13 * ts, "element {e} torque");
    }
    let forces = buffers.bond_forces.as_deref().unwrap();
    assert_eq!(forces.len(), bonds.len());
    for (b, (l, f1)) in loads.iter().zip(forces).enumerate() {
        assert_eq!((bits(&[l.f1]), b), (bits(&[*f1]), b));
    }
    let deferred = inc.deferred();
    assert_eq!(deferred.len(), buffers.deferred.len());
    for (&b, e) in deferred.iter().zip(&buffers.deferred) {
        let l = &loads[b as usize];
        assert_eq!((bits(&[l.f1, l.t2]), b), (bits(&[e.f1, e.t2]), b));
    }
}

#[test]
fn the_fused_pass_sums_what_loads_then_accumulation_give() {
    let (mut x, mut q, bonds) = sample(12_000);
    deform(&mut x, &mut q, 1e-6);
    let one = fused(&bonds, &x, &q, 1);
    assert_same_sums(&bonds, &x, &q, &one);
    // In Z order most far ends are in their bond's own segment (about 10 segments
    // here): some, not most, go through the far-end pass.
    let deferred = bonds.incidence(x.len()).deferred().len();
    assert!(deferred > 0 && deferred < bonds.len() / 4, "{deferred}");
    // Bitwise the same on two threads.
    let two = fused(&bonds, &x, &q, 2);
    assert_eq!(bits(&one.0), bits(&two.0));
    assert_eq!(bits(&one.1), bits(&two.1));
    // Under Exact too (scalar kernel in the same pass).
    let mut exact = bonds.clone();
    exact.measure = RotationMeasure::Exact;
    assert_same_sums(&exact, &x, &q, &fused(&exact, &x, &q, 2));
}

#[test]
fn a_changed_section_gives_the_loads_of_a_set_built_with_it() {
    // What densification does mid-run: change some sections in place. The loads are
    // then those of a set created with the new sections (the stiffnesses the kernels
    // read follow), and Eq. 1-4 are linear in E: twice the modulus, exactly twice
    // the loads (a factor of two rounds exactly), bond by bond.
    let (mut x, mut q, mut bonds) = sample(3000);
    let (x0, q0) = (x.clone(), q.clone());
    deform(&mut x, &mut q, 1e-6);
    let mut before = Vec::new();
    bonds.compute(&x, &q, &mut before).unwrap();
    let stiffer: Vec<usize> = (0..bonds.len()).step_by(3).collect();
    let shorter: Vec<usize> = (1..bonds.len()).step_by(3).collect();
    for &b in &stiffer {
        let s = bonds.sections()[b];
        bonds.set_section(
            b,
            BeamSection {
                young: 2.0 * s.young,
                ..s
            },
        );
    }
    for &b in &shorter {
        let s = bonds.sections()[b];
        bonds.set_section(
            b,
            BeamSection {
                rest_length: 0.99 * s.rest_length,
                ..s
            },
        );
    }
    let rebuilt = BeamBonds::create(&bonds.pairs, bonds.sections().to_vec(), &x0, &q0).unwrap();
    assert_eq!(rebuilt.stiffness(), bonds.stiffness());
    let mut after = Vec::new();
    bonds.compute(&x, &q, &mut after).unwrap();
    let mut again = Vec::new();
    rebuilt.compute(&x, &q, &mut again).unwrap();
    assert_eq!(after, again);
    assert_same_sums(&bonds, &x, &q, &fused(&bonds, &x, &q, 2));
    for &b in &stiffer {
        let (l, l0) = (&after[b], &before[b]);
        assert_eq!(
            (l.f1, l.t1, l.t2),
            (l0.f1 * 2.0, l0.t1 * 2.0, l0.t2 * 2.0),
            "bond {b}"
        );
    }
    // A shorter rest length: the bond now pulls, with Eq. 1's axial force
    // `E S (L - l) / l` at the new `l` (the shear force is across the chord), to
    // rounding: at 1 % strain `L - l` loses two digits, and the projection on the
    // chord adds the shear force's rounding, so 1e-12.
    for &b in &shorter {
        let [i, j] = bonds.pairs[b];
        let d = x[j as usize] - x[i as usize];
        let s = &bonds.sections()[b];
        let axial = s.young * s.area() * (d.norm() - s.rest_length) / s.rest_length;
        assert!(axial > 0.0);
        let measured = after[b].f1.dot(&d.normalize());
        assert!(
            (measured - axial).abs() < 1e-12 * axial,
            "bond {b}: {measured} {axial}"
        );
    }
}

#[test]
fn the_fused_pass_takes_bonds_in_any_order() {
    // Reversed pairs (end 1 now the larger index, the bond order reversed): no longer
    // sorted by end 1, so the end-1 sums run as one segment.
    let (mut x, mut q, bonds) = sample(3000);
    deform(&mut x, &mut q, 1e-6);
    let mut pairs: Vec<[u32; 2]> = bonds.pairs.iter().map(|&[i, j]| [j, i]).collect();
    pairs.reverse();
    let sections: Vec<_> = bonds.sections().iter().rev().copied().collect();
    let (x0, q0, _) = sample(3000);
    let reversed = BeamBonds::create(&pairs, sections, &x0, &q0).unwrap();
    let one = fused(&reversed, &x, &q, 1);
    assert_same_sums(&reversed, &x, &q, &one);
    assert_eq!(bits(&one.0), bits(&fused(&reversed, &x, &q, 2).0));
}

#[test]
fn the_fused_pass_takes_far_ends_from_later_segments() {
    // Ends swapped, then sorted by the new end 1: sorted, so many segments, but every
    // far end now comes from a later segment than its element's (summed last).
    let (mut x, mut q, bonds) = sample(12_000);
    deform(&mut x, &mut q, 1e-6);
    let mut order: Vec<usize> = (0..bonds.len()).collect();
    order.sort_by_key(|&b| (bonds.pairs[b][1], bonds.pairs[b][0]));
    let pairs: Vec<[u32; 2]> = order
        .iter()
        .map(|&b| [bonds.pairs[b][1], bonds.pairs[b][0]])
        .collect();
    let sections = order.iter().map(|&b| bonds.sections()[b]).collect();
    let (x0, q0, _) = sample(12_000);
    let swapped = BeamBonds::create(&pairs, sections, &x0, &q0).unwrap();
    let one = fused(&swapped, &x, &q, 1);
    assert_same_sums(&swapped, &x, &q, &one);
    assert_eq!(bits(&one.0), bits(&fused(&swapped, &x, &q, 2).0));
}

#[test]
fn the_fused_pass_names_the_first_coincident_bond() {
    let (mut x, q, bonds) = sample(12_000);
    // Two bad bonds in different segments: the lower index is reported on any
    // thread count.
    let (early, late) = (100, bonds.len() - 100);
    for b in [late, early] {
        let [i, j] = bonds.pairs[b];
        x[j as usize] = x[i as usize];
    }
    let [i, j] = bonds.pairs[early];
    let inc = bonds.incidence(x.len());
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (mut f, mut t) = (
            vec![Vector3::zeros(); x.len()],
            vec![Vector3::zeros(); x.len()],
        );
        let err = pool
            .install(|| {
                bonds.element_loads(&inc, &x, &q, &mut LoadBuffers::default(), &mut f, &mut t)
            })
            .unwrap_err()
            .to_string();
        assert!(err.contains(&format!("elements {i}, {j}")), "{err}");
    }
}

#[test]
fn a_coincident_bond_is_located() {
    let (mut x, q, bonds) = sample(600);
    let [i, j] = bonds.pairs[17];
    x[j as usize] = x[i as usize];
    let mut loads = Vec::new();
    let err = bonds.compute(&x, &q, &mut loads).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&format!("elements {i}, {j}")), "{msg}");
}

/// Every element rotated by up to `max_angle` (rad) about a pseudo-random axis.
fn rotate(q: &mut [UnitQuaternion<f64>], max_angle: f64) {
    for (k, o) in q.iter_mut().enumerate() {
        let s = (k as f64 * 0.618_033_988_75).fract();
        let t = (k as f64 * 0.414_213_562_37).fract() - 0.5;
        let axis = Vector3::new(t, 1.0 - s, s - 0.5).normalize();
        *o = UnitQuaternion::from_scaled_axis(axis * (max_angle * s)) * *o;
    }
}

#[test]
fn block_kernel_matches_the_scalar_kernel_bitwise_across_instruction_sets() {
    let (mut x, mut q, bonds) = sample(3000);
    deform(&mut x, &mut q, 1e-6);
    // Up to 150 degrees: many swings and twists pass a quarter turn, so the block
    // kernel's fall-back to the scalar kernel is exercised along with its fast path.
    rotate(&mut q, 150f64.to_radians());
    assert_eq!(bonds.measure, RotationMeasure::HalfAngleSine);
    let mut reference: Vec<BeamLoads> = Vec::new();
    bonds
        .compute_on(Isa::Portable, &x, &q, &mut reference)
        .unwrap();
    let mut tested = 0;
    for isa in [Isa::Avx2, Isa::Avx512] {
        if !isa.available() {
            continue;
        }
        tested += 1;
        let mut loads = Vec::new();
        bonds.compute_on(isa, &x, &q, &mut loads).unwrap();
        let bits = |l: &BeamLoads| [l.f1, l.t1, l.t2].map(|v| v.map(f64::to_bits));
        assert!(
            loads
                .iter()
                .zip(&reference)
                .all(|(a, b)| bits(a) == bits(b)),
            "{isa:?} differs from Portable"
        );
    }
    eprintln!("instruction sets compared with Portable: {tested}");
    // Against the scalar kernel, bond by bond: the block kernel's formulas are exact
    // rewrites of the scalar ones with the branches resolved (docs/bonds.md), so only
    // round-off separates them (a few hundred operations, measured worst 7.6e-16;
    // 1e-14 leaves a margin of 13). Scale:
    // the force of a unit strain E S and its moment E S l.
    let mut past_quarter_turn = 0;
    let mut worst = 0f64;
    for (b, l) in reference.iter().enumerate() {
        let [i, j] = bonds.pairs[b].map(|e| e as usize);
        let s = &bonds.sections()[b];
        let scalar = beam_loads_with(
            RotationMeasure::HalfAngleSine,
            s,
            &bonds.frames[b],
            &x[i],
            &q[i],
            &x[j],
            &q[j],
        )
        .unwrap();
        let fs = s.young * s.area();
        let ts = fs * s.rest_length;
        worst = worst
            .max((l.f1 - scalar.f1).norm() / fs)
            .max((l.t1 - scalar.t1).norm() / ts)
            .max((l.t2 - scalar.t2).norm() / ts);
        assert!((l.f1 - scalar.f1).norm() <= 1e-14 * fs, "bond {b} force");
        assert!((l.t1 - scalar.t1).norm() <= 1e-14 * ts, "bond {b} torque 1");
        assert!((l.t2 - scalar.t2).norm() <= 1e-14 * ts, "bond {b} torque 2");
        let strain = dem_bonds::strain(s, &bonds.frames[b], &x[i], &q[i], &x[j], &q[j]).unwrap();
        let quarter = std::f64::consts::FRAC_PI_2;
        if strain.twist().abs() > quarter
            || strain.theta1.yz().norm() > quarter
            || strain.theta2.yz().norm() > quarter
        {
            past_quarter_turn += 1;
        }
    }
    eprintln!(
        "{past_quarter_turn} of {} bonds past a quarter turn; worst difference {worst:e}",
        bonds.len()
    );
    assert!(
        past_quarter_turn > bonds.len() / 20,
        "only {past_quarter_turn} bonds past a quarter turn: the fall-back is not exercised"
    );
}

/// The block kernel's elastic energy is the scalar kernel's (`strain_with` then
/// `BeamStiffness::energy`) to rounding, the same bits on every instruction set
/// and thread count, and the loads are its gradient: a small displacement of one
/// element changes it by minus the work of that element's force.
#[test]
fn elastic_energy_is_the_scalar_kernels_and_the_loads_are_its_gradient() {
    let (mut x, mut q, bonds) = sample(3000);
    deform(&mut x, &mut q, 1e-6);
    let scalar: f64 = (0..bonds.len())
        .map(|b| {
            let [i, j] = bonds.pairs[b];
            let (i, j) = (i as usize, j as usize);
            let s = dem_bonds::strain_with(
                bonds.measure,
                &bonds.sections()[b],
                &bonds.frames[b],
                &x[i],
                &q[i],
                &x[j],
                &q[j],
            )
            .unwrap();
            bonds.stiffness()[b].energy(&s)
        })
        .sum();
    let e = bonds.elastic_energy(&x, &q).unwrap();
    assert!(((e - scalar) / scalar).abs() < 1e-12, "{e} vs {scalar}");
    for isa in [Isa::Portable, Isa::Avx2, Isa::Avx512] {
        assert_eq!(
            bonds.elastic_energy_on(isa, &x, &q).unwrap().to_bits(),
            e.to_bits()
        );
    }
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    assert_eq!(
        one.install(|| bonds.elastic_energy(&x, &q).unwrap())
            .to_bits(),
        e.to_bits()
    );
    // Gradient: dE = -F . dx for a displacement dx of element 7 (central difference).
    let incidence = bonds.incidence(x.len());
    let (mut f, mut t) = (
        vec![Vector3::zeros(); x.len()],
        vec![Vector3::zeros(); x.len()],
    );
    let mut buffers = LoadBuffers::default();
    bonds
        .element_loads(&incidence, &x, &q, &mut buffers, &mut f, &mut t)
        .unwrap();
    let h = Vector3::new(1.0, -0.5, 0.25) * 1e-9;
    let (mut xp, mut xm) = (x.clone(), x.clone());
    xp[7] += h;
    xm[7] -= h;
    let de = bonds.elastic_energy(&xp, &q).unwrap() - bonds.elastic_energy(&xm, &q).unwrap();
    let work = -2.0 * f[7].dot(&h);
    assert!(
        ((de - work) / work).abs() < 1e-3,
        "dE {de:e}, -F.dx {work:e}"
    );
    // The fused pass sums the same energy when asked, and gives the same loads.
    let (mut f2, mut t2) = (
        vec![Vector3::zeros(); x.len()],
        vec![Vector3::zeros(); x.len()],
    );
    let mut with_energy = LoadBuffers {
        energy: Some(0.0),
        ..LoadBuffers::default()
    };
    bonds
        .element_loads(&incidence, &x, &q, &mut with_energy, &mut f2, &mut t2)
        .unwrap();
    assert_eq!((f2, t2), (f, t));
    let fused = with_energy.energy.unwrap();
    assert!(((fused - e) / e).abs() < 1e-12, "{fused} vs {e}");
}

#[test]
fn a_planned_load_pass_takes_only_plans_of_its_bonds() {
    let (mut x, mut q, bonds) = sample(3000);
    deform(&mut x, &mut q, 1e-6);
    let n = x.len();
    let plan = bonds.segment_bounds(n);
    assert_eq!(plan.first(), Some(&(0, 0)));
    assert_eq!(plan.last(), Some(&(bonds.len() as u32, n as u32)));
    // The set's own plan, given, gives the default incidence's loads.
    let loads = |inc: &dem_bonds::Incidence| {
        let (mut f, mut t) = (vec![Vector3::zeros(); n], vec![Vector3::zeros(); n]);
        bonds
            .element_loads(inc, &x, &q, &mut LoadBuffers::default(), &mut f, &mut t)
            .unwrap();
        (f, t)
    };
    let own = loads(&bonds.incidence_planned(n, &plan).unwrap());
    assert_eq!(own, loads(&bonds.incidence(n)));
    // A plan that puts a bond's end 1 outside its segment, or does not end at the
    // totals, is refused with the reason.
    let mut wrong = plan.clone();
    wrong.insert(1, (1, 0));
    let e = bonds.incidence_planned(n, &wrong).unwrap_err().to_string();
    assert!(
        e.contains("outside its segment") || e.contains("must rise"),
        "{e}"
    );
    let e = bonds
        .incidence_planned(n + 1, &plan)
        .unwrap_err()
        .to_string();
    assert!(e.contains("to the totals"), "{e}");
    // A selection keeps each bond's section and frames under new numbers.
    let picked = bonds.select(&[0, 2], &[[0, 1], [1, 2]]).unwrap();
    assert_eq!(picked.sections()[1], bonds.sections()[2]);
    assert_eq!(picked.frames[1], bonds.frames[2]);
    assert!(bonds.select(&[0], &[]).is_err());
    assert!(bonds.select(&[bonds.len() as u32], &[[0, 1]]).is_err());
}
