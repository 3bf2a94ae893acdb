//! The reference law: its branches, its history and its refusals.

use dem_densify::{LawSpec, LawState, ReferenceLaw};
use proptest::prelude::*;

/// Silica as `data/materials/silica.toml` gives it.
fn silica() -> LawSpec {
    LawSpec {
        young: 72e9,
        poisson: 0.17,
        density: 2200.0,
        onset_pressure: 8e9,
        saturation_pressure: 20e9,
        hardening: vec![[0.0, 8e9], [0.174, 20e9]],
        young_gain: 0.46,
        poisson_gain: 0.56,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn the_moduli_are_table_i_and_evolve_to_the_saturated_glass() {
    let law = ReferenceLaw::new(silica()).unwrap();
    assert!(rel(law.bulk_modulus(0.0), 72e9 / (3.0 * (1.0 - 0.34))) < 1e-15);
    let (e, nu) = law.moduli(0.174);
    assert!(rel(e, 72e9 * 1.46) < 1e-15 && rel(nu, 0.17 * 1.56) < 1e-15);
    // Half-way, half the gains; beyond saturation, held.
    let (e, nu) = law.moduli(0.087);
    assert!(rel(e, 72e9 * 1.23) < 1e-15 && rel(nu, 0.17 * 1.28) < 1e-15);
    assert_eq!(law.moduli(0.5), law.moduli(0.174));
}

#[test]
fn below_the_onset_nothing_densifies() {
    let law = ReferenceLaw::new(silica()).unwrap();
    let k0 = law.bulk_modulus(0.0);
    let mut s = LawState::default();
    for k in 0..=100 {
        let eps = 8e9 / k0 * k as f64 / 100.0;
        let p = law.respond(eps, &mut s);
        assert!(rel(p, k0 * eps) < 1e-15 || eps == 0.0);
        assert_eq!(s.permanent_strain, 0.0);
    }
    // Unloaded, no permanent strain.
    assert_eq!(law.respond(0.0, &mut s), 0.0);
}

/// Loads by small strain steps until the pressure reaches `p_max`; returns the
/// strain reached.
fn load_to(law: &ReferenceLaw, s: &mut LawState, p_max: f64) -> (f64, f64) {
    let mut eps = 0.0;
    let mut p = 0.0;
    while p < p_max {
        eps += 1e-5;
        p = law.respond(eps, s);
    }
    (eps, p)
}

#[test]
fn a_cycle_leaves_the_permanent_strain_of_the_branch_at_its_peak() {
    let law = ReferenceLaw::new(silica()).unwrap();
    for p_max in [10e9, 14e9, 18e9] {
        let mut s = LawState::default();
        let (eps, p) = load_to(&law, &mut s, p_max);
        // On the branch: the pressure is the yield pressure of the permanent strain.
        assert!(
            rel(p, law.yield_pressure(s.permanent_strain)) < 1e-12,
            "{p_max:e}"
        );
        let e_p = s.permanent_strain;
        assert!(rel(e_p, law.permanent_strain_after_cycle(p)) < 1e-12);
        // Unloading is elastic with the densified glass's modulus and keeps e_p: the
        // pressure is zero exactly at the permanent strain.
        let k = law.bulk_modulus(e_p);
        for f in [0.9, 0.5, 0.1] {
            let q = law.respond(e_p + f * (eps - e_p), &mut s);
            assert!(rel(q, k * f * (eps - e_p)) < 1e-12);
        }
        assert_eq!(law.respond(e_p, &mut s), 0.0);
        assert_eq!(s.permanent_strain, e_p);
        // Reloading below the previous peak is elastic too.
        let q = law.respond(e_p + 0.99 * (eps - e_p), &mut s);
        assert!(rel(q, 0.99 * k * (eps - e_p)) < 1e-12);
        assert_eq!(s.permanent_strain, e_p);
        // And 14 GPa leaves half the densification (linear branch): 8.7 %.
        if p_max == 14e9 {
            assert!((e_p - 0.087).abs() < 0.174 * 2e-4, "{e_p}");
        }
    }
}

#[test]
fn past_saturation_the_glass_is_elastic_again() {
    let law = ReferenceLaw::new(silica()).unwrap();
    let mut s = LawState::default();
    let (eps, _) = load_to(&law, &mut s, 25e9);
    assert_eq!(s.permanent_strain, 0.174);
    let k = law.bulk_modulus(0.174);
    assert!(rel(k, 72e9 * 1.46 / (3.0 * (1.0 - 2.0 * 0.17 * 1.56))) < 1e-15);
    let p = law.respond(eps + 1e-3, &mut s);
    assert!(rel(p, k * (eps + 1e-3 - 0.174)) < 1e-12);
    // The 25 GPa cycle's permanent change is the law's 17.4 %.
    assert_eq!(law.permanent_strain_after_cycle(25e9), 0.174);
    assert_eq!(law.respond(0.174, &mut s), 0.0);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]
    /// Any path of strain steps: the permanent strain never decreases, the pressure
    /// never exceeds the yield pressure before saturation, and a step that densifies
    /// ends on the branch.
    #[test]
    fn any_strain_path_keeps_the_history(steps in prop::collection::vec(-0.02f64..0.03, 1..60)) {
        let law = ReferenceLaw::new(silica()).unwrap();
        let mut s = LawState::default();
        let mut eps = 0.0f64;
        for d in steps {
            eps = (eps + d).max(-0.05);
            let before = s.permanent_strain;
            let p = law.respond(eps, &mut s);
            prop_assert!(s.permanent_strain >= before);
            prop_assert!(s.permanent_strain <= law.max_permanent_strain());
            let y = law.yield_pressure(s.permanent_strain);
            if s.permanent_strain < law.max_permanent_strain() {
                prop_assert!(p <= y * (1.0 + 1e-12), "{p:e} above {y:e}");
                if s.permanent_strain > before {
                    prop_assert!((p - y).abs() <= 1e-9 * y, "{p:e} off the branch {y:e}");
                }
            }
        }
    }
}

#[test]
fn a_tabulated_branch_is_followed_point_by_point() {
    // Another material is another table: a convex branch of three segments.
    let mut spec = silica();
    spec.hardening = vec![[0.0, 8e9], [0.05, 9e9], [0.12, 13e9], [0.174, 20e9]];
    let law = ReferenceLaw::new(spec).unwrap();
    assert_eq!(law.yield_pressure(0.05), 9e9);
    assert!(rel(law.yield_pressure(0.085), 11e9) < 1e-12);
    assert!(rel(law.permanent_strain_after_cycle(11e9), 0.085) < 1e-12);
    let mut s = LawState::default();
    let (_, p) = load_to(&law, &mut s, 11e9);
    assert!(rel(p, law.yield_pressure(s.permanent_strain)) < 1e-12);
}

#[test]
fn bad_laws_are_refused_with_the_key_at_fault() {
    type Change = Box<dyn Fn(&mut LawSpec)>;
    let cases: Vec<(Change, &str)> = vec![
        (Box::new(|s| s.poisson = 0.5), "elastic.poisson_ratio"),
        (Box::new(|s| s.young = -1.0), "elastic.young_modulus"),
        (Box::new(|s| s.density = 0.0), "elastic.density"),
        (
            Box::new(|s| s.saturation_pressure = 7e9),
            "densification.saturation_pressure",
        ),
        (
            Box::new(|s| s.hardening = vec![[0.0, 8e9]]),
            "densification.hardening",
        ),
        (
            Box::new(|s| s.hardening = vec![[0.01, 8e9], [0.174, 20e9]]),
            "densification.hardening[0]",
        ),
        (
            Box::new(|s| s.hardening = vec![[0.0, 8e9], [0.1, 7e9], [0.174, 20e9]]),
            "densification.hardening[1]",
        ),
        (
            Box::new(|s| s.hardening = vec![[0.0, 8e9], [0.174, 19e9]]),
            "densification.hardening[1]",
        ),
        (
            Box::new(|s| s.poisson_gain = 2.0),
            "densification.properties.poisson_ratio_gain",
        ),
        (
            Box::new(|s| s.young_gain = -1.0),
            "densification.properties.young_modulus_gain",
        ),
    ];
    for (change, key) in cases {
        let mut spec = silica();
        change(&mut spec);
        let e = ReferenceLaw::new(spec).unwrap_err();
        assert_eq!(e.key, key, "{e}");
    }
}

#[test]
fn the_pressure_driven_return_lands_on_the_branch_and_never_goes_back() {
    // A tabulated branch of three pieces: the root is exact on whichever piece.
    let mut spec = silica();
    spec.hardening = vec![[0.0, 8e9], [0.05, 11e9], [0.12, 17e9], [0.174, 20e9]];
    let law = ReferenceLaw::new(spec).unwrap();
    for &(held, trial) in &[
        (0.0, 12e9),
        (0.0, 30e9),
        (0.04, 14e9),
        (0.1, 19e9),
        (0.0, 60e9),
    ] {
        let mut s = LawState {
            permanent_strain: held,
        };
        let p = law.return_pressure(trial, held, &mut s);
        let e = s.permanent_strain;
        let k = law.bulk_modulus(held);
        // Elastic relief from the trial, about the strain the bonds held.
        assert!(rel(p, trial - k * (e - held)) < 1e-12, "{held} {trial}");
        if e < law.max_permanent_strain() {
            assert!(
                rel(p, law.yield_pressure(e)) < 1e-12,
                "{held} {trial}: {p} vs Y"
            );
        } else {
            assert!(p >= law.yield_pressure(e) * (1.0 - 1e-12));
        }
        assert!(e >= held);
    }
    // Below the yield: nothing changes, the trial is the pressure.
    let mut s = LawState {
        permanent_strain: 0.05,
    };
    assert_eq!(law.return_pressure(10e9, 0.05, &mut s), 10e9);
    assert_eq!(s.permanent_strain, 0.05);
}

#[test]
fn the_pressure_ratio_inverts_exactly_and_refuses_what_cannot_be_inverted() {
    use dem_densify::PressureRatio;
    let r = PressureRatio::new(vec![
        [0.0, 0.948],
        [5e9, 0.939],
        [10e9, 0.918],
        [20e9, 0.866],
        [25e9, 0.826],
    ])
    .unwrap();
    for k in 0..=400 {
        let p = 40e9 * k as f64 / 400.0;
        let q = r.law_pressure(r.at(p) * p);
        assert!((q - p).abs() <= 1e-12 * p.max(1.0), "{p}: {q}");
    }
    assert_eq!(r.law_pressure(-1e9), -1e9 / 0.948);
    assert_eq!(PressureRatio::none().law_pressure(3e9), 3e9);
    // rho P must increase, so that each reading has one pressure.
    assert_eq!(
        PressureRatio::new(vec![[0.0, 0.9], [1e10, 0.9], [2e10, 0.4]])
            .unwrap_err()
            .point,
        2
    );
    assert_eq!(PressureRatio::new(vec![[1e9, 0.9]]).unwrap_err().point, 0);
    assert!(PressureRatio::new(vec![[0.0, 0.0]]).is_err());
}
