//! The reference law of a densifying glass under hydrostatic pressure
//! (docs/densification.md; silica: `data/materials/silica.toml`, after Jebahi et al.
//! 2017 section 4, Ji 2007, Keryvin 2008, Rouxel et al. 2010).
//!
//! Strains are volumetric, compaction positive: `eps = -(Omega - Omega_0) / Omega_0`.
//! An element's state is its permanent strain `eps_p`. The law:
//!
//! - the yield pressure `Y(eps_p)` is the hardening branch, piecewise linear through
//!   `[eps_p, Y]` points from `(0, onset)` to `(eps_p,max, saturation)`;
//! - the moduli evolve with the densified fraction `s = eps_p / eps_p,max`:
//!   `E = E_0 (1 + g_E s)`, `nu = nu_0 (1 + g_nu s)`, so `K(eps_p) = E / (3 (1 - 2 nu))`;
//! - the pressure is elastic about the permanent strain, `P = K(eps_p) (eps - eps_p)`,
//!   while it is at most `Y(eps_p)`; beyond, `eps_p` grows until `P = Y(eps_p)` (the
//!   return mapping), and never decreases (unloading and reloading are elastic);
//! - past saturation `eps_p` stays at `eps_p,max` and the response is elastic.
//!
//! Written by hand: a few lines of piecewise-linear algebra and one bracketed root,
//! nothing a library would do better.

/// The law as given (a material file's contents), before it is checked.
#[derive(Clone, Debug, PartialEq)]
pub struct LawSpec {
    /// Young's modulus of the pristine glass, `E_0` (Pa).
    pub young: f64,
    /// Poisson's ratio of the pristine glass, `nu_0`.
    pub poisson: f64,
    /// Density of the pristine glass (kg/m^3).
    pub density: f64,
    /// First yield pressure (Pa).
    pub onset_pressure: f64,
    /// End of densification (Pa).
    pub saturation_pressure: f64,
    /// The hardening branch, `[permanent strain, yield pressure (Pa)]`, from
    /// `[0, onset]` to `[eps_p,max, saturation]`, both increasing.
    pub hardening: Vec<[f64; 2]>,
    /// `g_E`: `E = E_0 (1 + g_E s)`.
    pub young_gain: f64,
    /// `g_nu`: `nu = nu_0 (1 + g_nu s)`.
    pub poisson_gain: f64,
}

/// A law refused: the key at fault, its value and what is allowed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{key}` = {value} is not allowed: expected {allowed}")]
pub struct LawError {
    /// The key, as in the material file (`densification.hardening[2]`).
    pub key: String,
    /// The value given.
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

fn refuse<T>(
    key: impl Into<String>,
    value: impl ToString,
    allowed: impl Into<String>,
) -> Result<T, LawError> {
    Err(LawError {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    })
}

/// An element's history under the law.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LawState {
    /// The permanent volumetric strain `eps_p` (compaction positive).
    pub permanent_strain: f64,
}

/// A checked reference law.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceLaw {
    spec: LawSpec,
}

impl ReferenceLaw {
    /// Checks `spec`: moduli and density in range, `0 < onset < saturation`, a
    /// hardening branch of at least two points from `[0, onset]` to `[eps_p,max,
    /// saturation]` with strains and pressures strictly increasing, `0 < eps_p,max <
    /// 1`, and gains that keep `E > 0` and `0 < nu < 0.5` over the range.
    pub fn new(spec: LawSpec) -> Result<ReferenceLaw, LawError> {
        let finite = |x: f64| x.is_finite();
        // Subnormal numbers are below any physical modulus, density or pressure,
        // and lose their precision in the law's products.
        let positive = |x: f64| x.is_normal() && x > 0.0;
        if !positive(spec.young) {
            return refuse(
                "elastic.young_modulus",
                format!("{:e}", spec.young),
                "a modulus > 0 (Pa), a normal number",
            );
        }
        if !(spec.poisson > 0.0 && spec.poisson < 0.5) {
            return refuse("elastic.poisson_ratio", spec.poisson, "0 < nu < 0.5");
        }
        if !positive(spec.density) {
            return refuse(
                "elastic.density",
                spec.density,
                "a density > 0 (kg/m^3), a normal number",
            );
        }
        if !positive(spec.onset_pressure) {
            return refuse(
                "densification.onset_pressure",
                format!("{:e}", spec.onset_pressure),
                "a pressure > 0 (Pa), a normal number",
            );
        }
        if !(finite(spec.saturation_pressure) && spec.saturation_pressure > spec.onset_pressure) {
            return refuse(
                "densification.saturation_pressure",
                format!("{:e}", spec.saturation_pressure),
                format!("a pressure above the onset, {:e} Pa", spec.onset_pressure),
            );
        }
        let h = &spec.hardening;
        if h.len() < 2 {
            return refuse(
                "densification.hardening",
                format!("{} point(s)", h.len()),
                "at least two [permanent strain, yield pressure (Pa)] points",
            );
        }
        for (k, &[e, p]) in h.iter().enumerate() {
            let key = format!("densification.hardening[{k}]");
            let shown = format!("[{e}, {p:e}]");
            if !(finite(e) && finite(p)) {
                return refuse(key, shown, "finite values");
            }
            if k == 0 && (e != 0.0 || p != spec.onset_pressure) {
                return refuse(
                    key,
                    shown,
                    format!(
                        "a branch that starts at [0.0, onset = {:e}]",
                        spec.onset_pressure
                    ),
                );
            }
            if k > 0 && !(e > h[k - 1][0] && p > h[k - 1][1]) {
                return refuse(
                    key,
                    shown,
                    "strains and pressures strictly increasing along the branch (a hardening law)",
                );
            }
        }
        let [e_max, p_last] = h[h.len() - 1];
        if p_last != spec.saturation_pressure {
            return refuse(
                format!("densification.hardening[{}]", h.len() - 1),
                format!("[{e_max}, {p_last:e}]"),
                format!(
                    "a branch that ends at the saturation pressure, {:e} Pa",
                    spec.saturation_pressure
                ),
            );
        }
        if e_max >= 1.0 {
            return refuse(
                format!("densification.hardening[{}]", h.len() - 1),
                format!("[{e_max}, {p_last:e}]"),
                "a permanent volumetric strain below 1",
            );
        }
        if !(finite(spec.young_gain) && spec.young_gain > -1.0) {
            return refuse(
                "densification.properties.young_modulus_gain",
                spec.young_gain,
                "a gain > -1 (E stays positive)",
            );
        }
        let nu_end = spec.poisson * (1.0 + spec.poisson_gain);
        if !(finite(spec.poisson_gain) && nu_end > 0.0 && nu_end < 0.5) {
            return refuse(
                "densification.properties.poisson_ratio_gain",
                spec.poisson_gain,
                format!("a gain that keeps 0 < nu < 0.5 at saturation (it gives {nu_end})"),
            );
        }
        Ok(ReferenceLaw { spec })
    }

    /// The law as given.
    pub fn spec(&self) -> &LawSpec {
        &self.spec
    }

    /// `eps_p,max`, the permanent strain at saturation.
    pub fn max_permanent_strain(&self) -> f64 {
        self.spec.hardening[self.spec.hardening.len() - 1][0]
    }

    /// The yield pressure `Y(eps_p)` (Pa), held at saturation beyond the branch.
    pub fn yield_pressure(&self, permanent_strain: f64) -> f64 {
        interpolate(&self.spec.hardening, permanent_strain, 0, 1)
    }

    /// The permanent strain whose yield pressure is `pressure`: 0 below the onset,
    /// `eps_p,max` above saturation (the branch inverted).
    pub fn permanent_strain_at_yield(&self, pressure: f64) -> f64 {
        interpolate(&self.spec.hardening, pressure, 1, 0)
    }

    /// The densified fraction `s = eps_p / eps_p,max`, in `[0, 1]`.
    pub fn fraction(&self, permanent_strain: f64) -> f64 {
        (permanent_strain / self.max_permanent_strain()).clamp(0.0, 1.0)
    }

    /// `E` (Pa) and `nu` of a glass of permanent strain `eps_p`.
    pub fn moduli(&self, permanent_strain: f64) -> (f64, f64) {
        let s = self.fraction(permanent_strain);
        (
            self.spec.young * (1.0 + self.spec.young_gain * s),
            self.spec.poisson * (1.0 + self.spec.poisson_gain * s),
        )
    }

    /// The bulk modulus `K = E / (3 (1 - 2 nu))` (Pa) at permanent strain `eps_p`.
    pub fn bulk_modulus(&self, permanent_strain: f64) -> f64 {
        let (e, nu) = self.moduli(permanent_strain);
        e / (3.0 * (1.0 - 2.0 * nu))
    }

    /// The pressure (Pa) of an element at volumetric strain `strain`, given its
    /// history `state`, which it updates (the return mapping): elastic about the
    /// permanent strain while that is at most the yield pressure; otherwise the
    /// permanent strain grows to the smallest value at which the two meet, or to
    /// saturation.
    pub fn respond(&self, strain: f64, state: &mut LawState) -> f64 {
        let e0 = state.permanent_strain;
        let elastic = |e: f64| self.bulk_modulus(e) * (strain - e);
        let max = self.max_permanent_strain();
        let excess = |e: f64| elastic(e) - self.yield_pressure(e);
        if e0 >= max || excess(e0) <= 0.0 {
            return elastic(e0);
        }
        let e = if excess(max) >= 0.0 {
            max
        } else {
            // The first crossing after e0: scan, then bisect, so the permanent strain
            // grows continuously with the strain even where K(e) (e - eps) is not
            // monotonic.
            const SCAN: usize = 64;
            let mut lo = e0;
            let mut hi = max;
            for k in 1..=SCAN {
                let e = e0 + (max - e0) * k as f64 / SCAN as f64;
                if excess(e) <= 0.0 {
                    hi = e;
                    break;
                }
                lo = e;
            }
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if excess(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            hi
        };
        state.permanent_strain = e;
        elastic(e)
    }

    /// The return mapping driven by a pressure: `pressure` is a trial pressure,
    /// elastic about the permanent strain `reference` (what the element's bonds
    /// hold; at most `state`'s). Where the trial relieved to the state's permanent
    /// strain still exceeds the yield pressure, the permanent strain grows to the
    /// `e` at which `pressure - K(reference) (e - reference) = Y(e)` (the left side
    /// decreases, the right side increases: one root, solved exactly on the branch's
    /// linear pieces), or to saturation. Returns the pressure after the return. What
    /// the rest-length reading uses: its beams give the trial, the law the yield.
    pub fn return_pressure(&self, pressure: f64, reference: f64, state: &mut LawState) -> f64 {
        let e0 = state.permanent_strain;
        let max = self.max_permanent_strain();
        let k = self.bulk_modulus(reference);
        let relieved = |e: f64| pressure - k * (e - reference);
        if e0 >= max || relieved(e0) <= self.yield_pressure(e0) {
            return relieved(e0);
        }
        let e = if relieved(max) >= self.yield_pressure(max) {
            max
        } else {
            let h = &self.spec.hardening;
            let mut seg = h.partition_point(|p| p[0] <= e0).clamp(1, h.len() - 1) - 1;
            loop {
                let ([a, ya], [b, yb]) = (h[seg], h[seg + 1]);
                let slope = (yb - ya) / (b - a);
                let e = (pressure + k * reference - ya + slope * a) / (k + slope);
                if e <= b || seg + 2 == h.len() {
                    break e.clamp(e0, max);
                }
                seg += 1;
            }
        };
        state.permanent_strain = e;
        relieved(e)
    }

    /// The strain (compaction positive) at `pressure` on a first, monotonic loading:
    /// `P / K_0` below the onset, else `eps_p + P / K(eps_p)` with `eps_p` the
    /// branch's at `P` (held at saturation beyond it). What a specimen's loading
    /// curve is compared with.
    pub fn loading_strain(&self, pressure: f64) -> f64 {
        let e = self.permanent_strain_at_yield(pressure.max(0.0));
        if pressure <= self.spec.onset_pressure {
            pressure / self.bulk_modulus(0.0)
        } else {
            e + pressure / self.bulk_modulus(e)
        }
    }

    /// The permanent strain left by a hydrostatic cycle to `max_pressure` and back to
    /// zero: the branch inverted at the largest pressure reached.
    pub fn permanent_strain_after_cycle(&self, max_pressure: f64) -> f64 {
        self.permanent_strain_at_yield(max_pressure)
    }
}

/// Linear interpolation of column `to` against column `from` (increasing) of
/// `points`, held beyond its ends.
fn interpolate(points: &[[f64; 2]], x: f64, from: usize, to: usize) -> f64 {
    let (first, last) = (points[0], points[points.len() - 1]);
    if x <= first[from] {
        return first[to];
    }
    if x >= last[from] {
        return last[to];
    }
    let k = points.partition_point(|p| p[from] <= x).max(1) - 1;
    let (a, b) = (points[k], points[k + 1]);
    a[to] + (b[to] - a[to]) * (x - a[from]) / (b[from] - a[from])
}
