//! The stable time step of velocity Verlet on a bonded sample.
//!
//! Velocity Verlet is stable while `dt < 2 / w_max`, `w_max^2` the largest eigenvalue
//! of the mass-normalised stiffness `M^-1/2 K M^-1/2` (translations and rotations of
//! all elements). We bound that eigenvalue by block Gershgorin (Feingold and Varga
//! 1962) over 6x6 element blocks: `lambda_max <= max_i sum_{bonds of i}
//! (|D_b,i| + |O_b|)`, with `D_b,i` the bond's own block at element i and `O_b` its
//! coupling block, spectral norms taken in the bond frame (they do not change under
//! rotation). The bound is rigorous for the linearised beams, so `dt = 2 / sqrt(bound)`
//! is never above the true limit; the safety factor covers large-rotation
//! nonlinearity.

/// One bond's stiffnesses (Euler-Bernoulli beam, model.md section 2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondStiffness {
    /// End 1.
    pub i: u32,
    /// End 2.
    pub j: u32,
    /// `E S / l` (N/m).
    pub axial: f64,
    /// `2 E I / l` (N m), as `dem_bonds::BeamStiffness::bending`.
    pub bending: f64,
    /// `G I_o / l` (N m).
    pub torsion: f64,
    /// Rest length `l` (m).
    pub length: f64,
}

/// The bound and where it is reached.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StableTimeStep {
    /// `2 / sqrt(bound on w_max^2)` (s): Verlet is stable below it.
    pub critical: f64,
    /// The element whose row gives the bound.
    pub element: usize,
}

/// Largest eigenvalue of the symmetric 2x2 `[[a, b], [b, c]]`.
fn sym2_max(a: f64, b: f64, c: f64) -> f64 {
    0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt()
}

/// Largest singular value of `[[a, b], [c, d]]`.
fn sv2_max(a: f64, b: f64, c: f64, d: f64) -> f64 {
    // Eigenvalues of M^T M = [[a^2 + c^2, ab + cd], [ab + cd, b^2 + d^2]].
    sym2_max(a * a + c * c, a * b + c * d, b * b + d * d).sqrt()
}

/// The stable time step bound for elements of the given masses and moments of
/// inertia joined by `bonds`. `None` when there are no bonds.
pub fn stable_time_step(
    mass: &[f64],
    inertia: &[f64],
    bonds: &[BondStiffness],
) -> Option<StableTimeStep> {
    let mut row = vec![0.0f64; mass.len()];
    for b in bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        let (m1, m2, i1, i2) = (mass[i], mass[j], inertia[i], inertia[j]);
        // `E I / l`: the bound below is written with it.
        let (ka, kb, kt, l) = (b.axial, 0.5 * b.bending, b.torsion, b.length);
        let diag = |m: f64, r: f64| {
            (ka / m).max(kt / r).max(sym2_max(
                12.0 * kb / (l * l * m),
                6.0 * kb / (l * (m * r).sqrt()),
                4.0 * kb / r,
            ))
        };
        let off = (ka / (m1 * m2).sqrt())
            .max(kt / (i1 * i2).sqrt())
            .max(sv2_max(
                12.0 * kb / (l * l * (m1 * m2).sqrt()),
                6.0 * kb / (l * (m1 * i2).sqrt()),
                6.0 * kb / (l * (i1 * m2).sqrt()),
                2.0 * kb / (i1 * i2).sqrt(),
            ));
        row[i] += diag(m1, i1) + off;
        row[j] += diag(m2, i2) + off;
    }
    let (element, bound) = row
        .iter()
        .enumerate()
        .fold((0, 0.0f64), |a, (k, &v)| if v > a.1 { (k, v) } else { a });
    (bound > 0.0).then(|| StableTimeStep {
        critical: 2.0 / bound.sqrt(),
        element,
    })
}
