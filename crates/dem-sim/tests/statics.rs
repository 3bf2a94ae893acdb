//! The static solver: textbook answers, equilibrium of the nonlinear beams at the
//! solved state, reactions that balance, refused rigid modes.

use dem_bonds::{BeamSection, BeamStiffness, EndFrames, RotationMeasure, beam_loads_with};
use dem_sim::Material;
use dem_sim::statics::{DOFS, Dof, StaticError, Statics};
use nalgebra::{UnitQuaternion, Vector3};

/// A straight chain of `n` elements along x, spacing `l`: a beam of `n - 1` segments.
fn chain(n: usize, l: f64) -> (Vec<Vector3<f64>>, Vec<[u32; 2]>) {
    let x = (0..n)
        .map(|k| Vector3::new(k as f64 * l, 0.0, 0.0))
        .collect();
    let pairs = (0..n as u32 - 1).map(|k| [k, k + 1]).collect();
    (x, pairs)
}

fn clamp(e: u32) -> Vec<Dof> {
    (0..DOFS as u8)
        .map(|axis| Dof { element: e, axis })
        .collect()
}

#[test]
fn a_clamped_chain_is_the_textbook_cantilever() {
    // Euler-Bernoulli beam elements are exact at the nodes under end loads, so a
    // chain of ten is the cantilever of length 9 l to round-off.
    let (n, l) = (10, 1e-3);
    let (x, pairs) = chain(n, l);
    let section = BeamSection::new(l, 0.5e-3, 0.5e-3, 0.6, 129e9, 0.3);
    let k = vec![BeamStiffness::of(&section); pairs.len()];
    let statics = Statics::new(&x, &pairs, &clamp(0)).unwrap();
    assert_eq!(statics.free_dofs(), DOFS * (n - 1));
    let length = (n - 1) as f64 * l;
    let (e, i) = (section.young, section.inertia());
    let f = 1.0;
    let mut forces = vec![0.0; DOFS * n];
    forces[DOFS * (n - 1) + 1] = f;
    let s = statics.solve(&k, &[0.0; 6], &forces).unwrap();
    let tip = s.displacement[n - 1].y;
    let want = f * length.powi(3) / (3.0 * e * i);
    assert!(
        (tip - want).abs() < 1e-9 * want,
        "tip {tip:e}, textbook {want:e}"
    );
    // Every node on the cubic w(s) = F s^2 (3 L - s) / (6 E I).
    for (m, u) in s.displacement.iter().enumerate() {
        let sm = m as f64 * l;
        let w = f * sm * sm * (3.0 * length - sm) / (6.0 * e * i);
        assert!(
            (u.y - w).abs() < 1e-9 * want,
            "node {m}: {:e} against {w:e}",
            u.y
        );
    }
    // The clamp holds -F and the moment F L.
    assert!((s.reaction[1] + f).abs() < 1e-9 * f);
    assert!((s.reaction[5] + f * length).abs() < 1e-9 * f * length);
    // Forces and torques in one norm: round-off grows with the conditioning (n^4).
    assert!(s.residual < 1e-10, "residual {:e}", s.residual);
    // Values only change: stiffer beams, the same pattern and symbolic analysis.
    let stiffer: Vec<_> = k
        .iter()
        .map(|s| BeamStiffness {
            axial: 2.0 * s.axial,
            bending: 2.0 * s.bending,
            torsion: 2.0 * s.torsion,
            ..*s
        })
        .collect();
    let t = statics.solve(&stiffer, &[0.0; 6], &forces).unwrap();
    assert!((t.displacement[n - 1].y - tip / 2.0).abs() < 1e-12 * tip);
}

#[test]
fn the_nonlinear_beams_balance_the_loads_at_the_static_answer() {
    // A packed sphere under self-equilibrated forces: the supports react nothing,
    // and the real (nonlinear, exact-angle) beam kernel at the solved displacement
    // balances the applied loads to the linearisation's order, strain ~ 1e-7.
    let sample = dem_fixtures::sphere(400, 0.01, 3);
    let m = Material::TABLE_I;
    let bonds = sample.beams(&m).unwrap();
    let x = sample.positions();
    let n = x.len();
    let supports = dem_sim::statics::determinate_supports(x);
    let statics = Statics::new(x, sample.pairs(), &supports).unwrap();
    // Forces f_i = g (x_i - c): a uniform expansion load, zero net force and moment.
    let c = x.iter().sum::<Vector3<f64>>() / n as f64;
    let g = 1e-6 * m.young * 1e-5;
    let mut forces = vec![0.0; DOFS * n];
    for i in 0..n {
        let f = (x[i] - c) * g;
        forces[DOFS * i..DOFS * i + 3].copy_from_slice(f.as_slice());
    }
    let s = statics
        .solve(bonds.stiffness(), &vec![0.0; supports.len()], &forces)
        .unwrap();
    let scale = forces.iter().map(|f| f * f).sum::<f64>().sqrt();
    let reaction = s.reaction.iter().map(|r| r * r).sum::<f64>().sqrt();
    assert!(
        reaction < 1e-9 * scale,
        "supports of a balanced load react {reaction:e} of {scale:e}"
    );
    let strain = s.displacement.iter().map(|u| u.norm()).fold(0.0, f64::max) / 0.005;
    assert!(strain > 1e-9 && strain < 1e-5, "a small strain: {strain:e}");
    let q0 = UnitQuaternion::identity();
    let mut net = vec![Vector3::<f64>::zeros(); 2 * n];
    for (b, &[i, j]) in sample.pairs().iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let frames = EndFrames::at_creation(&x[i], &q0, &x[j], &q0).unwrap();
        let (qi, qj) = (
            UnitQuaternion::from_scaled_axis(s.rotation[i]),
            UnitQuaternion::from_scaled_axis(s.rotation[j]),
        );
        let (pi, pj) = (x[i] + s.displacement[i], x[j] + s.displacement[j]);
        let l = beam_loads_with(
            RotationMeasure::Exact,
            &bonds.sections()[b],
            &frames,
            &pi,
            &qi,
            &pj,
            &qj,
        )
        .unwrap();
        net[i] += l.f1;
        net[j] += l.f2();
        net[n + i] += l.t1;
        net[n + j] += l.t2;
    }
    let mut imbalance = 0.0;
    for i in 0..n {
        let f = Vector3::from_column_slice(&forces[DOFS * i..DOFS * i + 3]);
        imbalance += (net[i] + f).norm_squared() + net[n + i].norm_squared() / 0.005f64.powi(2);
    }
    let imbalance = imbalance.sqrt();
    assert!(
        imbalance < 1e-5 * scale,
        "nonlinear imbalance {imbalance:e} of {scale:e}"
    );
}

#[test]
fn imposed_displacements_give_reactions_in_equilibrium() {
    // Stretch a sphere between two polar caps: the reactions of the caps and the
    // supports sum to zero force and zero moment (no external load).
    let sample = dem_fixtures::sphere(300, 0.01, 5);
    let m = Material::TABLE_I;
    let bonds = sample.beams(&m).unwrap();
    let x = sample.positions();
    let mut dofs = Vec::new();
    let mut values = Vec::new();
    for (i, p) in x.iter().enumerate() {
        if p.z.abs() > 0.004 {
            for k in 0..3 {
                dofs.push(Dof::translation(i as u32, k));
                values.push(if k == 2 { 1e-9 * p.z.signum() } else { 0.0 });
            }
        }
    }
    let statics = Statics::new(x, sample.pairs(), &dofs).unwrap();
    let s = statics
        .solve(bonds.stiffness(), &values, &vec![0.0; DOFS * x.len()])
        .unwrap();
    let (mut force, mut moment, mut size) = (Vector3::zeros(), Vector3::zeros(), 0.0f64);
    for (d, r) in dofs.iter().zip(&s.reaction) {
        let mut f = Vector3::zeros();
        f[d.axis as usize] = *r;
        force += f;
        moment += x[d.element as usize].cross(&f);
        size = size.max(r.abs());
    }
    assert!(size > 0.0);
    assert!(
        force.norm() < 1e-9 * size,
        "net reaction {:e} of {size:e}",
        force.norm()
    );
    assert!(
        moment.norm() < 1e-9 * size * 0.005,
        "net moment {:e}",
        moment.norm()
    );
    // The caps are pulled apart: what holds the top cap up pulls it (positive z).
    let top: f64 = dofs
        .iter()
        .zip(&s.reaction)
        .filter(|(d, _)| d.axis == 2 && x[d.element as usize].z > 0.0)
        .map(|(_, r)| r)
        .sum();
    assert!(top > 0.0, "top cap holds the stretch: {top:e}");
}

#[test]
fn free_rigid_motions_and_loose_elements_are_refused() {
    let (x, pairs) = chain(4, 1e-3);
    // Translations of two elements on the chain's own line leave the spin about it.
    let dofs: Vec<Dof> = [0u32, 3]
        .iter()
        .flat_map(|&e| (0..3).map(move |k| Dof::translation(e, k)))
        .collect();
    match Statics::new(&x, &pairs, &dofs) {
        Err(StaticError::RigidMode {
            motion, size: 4, ..
        }) => {
            assert!(
                motion.contains("rotation about (1.00, 0.00, 0.00)")
                    || motion.contains("rotation about (-1.00, 0.00, 0.00)"),
                "{motion}"
            );
        }
        other => panic!("{:?}", other.err()),
    }
    // An element with no bond and nothing held.
    let mut x5 = x.clone();
    x5.push(Vector3::new(0.0, 1.0, 0.0));
    match Statics::new(&x5, &pairs, &clamp(0)) {
        Err(StaticError::RigidMode {
            element: 4,
            size: 1,
            ..
        }) => {}
        other => panic!("{:?}", other.err()),
    }
    // Bad entries.
    assert!(matches!(
        Statics::new(
            &x,
            &pairs,
            &[Dof {
                element: 9,
                axis: 0
            }]
        ),
        Err(StaticError::BadDof { .. })
    ));
    assert!(matches!(
        Statics::new(
            &x,
            &pairs,
            &[Dof {
                element: 0,
                axis: 6
            }]
        ),
        Err(StaticError::BadDof { .. })
    ));
    let twice = [clamp(0), clamp(0)].concat();
    assert!(matches!(
        Statics::new(&x, &pairs, &twice),
        Err(StaticError::BadDof { .. })
    ));
    assert!(matches!(
        Statics::new(&x, &[[0, 0]], &clamp(0)),
        Err(StaticError::Bond { .. })
    ));
}
