//! Radius distributions: uniform on `[r_mean (1 - chi), r_mean (1 + chi)]`.

use rand::Rng;

use crate::GeometryError;

/// Checks the polydispersity `chi`: `0 <= chi < 1` (a radius must stay positive).
pub fn validate_chi(chi: f64) -> Result<(), GeometryError> {
    if chi.is_finite() && (0.0..1.0).contains(&chi) {
        Ok(())
    } else {
        Err(GeometryError::invalid(
            "chi",
            chi,
            "0 <= chi < 1 (dimensionless)",
        ))
    }
}

/// `E[(r / r_mean)^3]` for the uniform distribution of half-width `chi`: `1 + chi^2`.
pub fn mean_cube_factor(chi: f64) -> f64 {
    1.0 + chi * chi
}

/// `n` radii with mean parameter 1, drawn by jittered stratified sampling: one draw in
/// each of `n` equal-probability strata. The sample is uniform on `[1 - chi, 1 + chi]`
/// (each value is an honest uniform draw within its stratum) but its empirical
/// distribution is within `1/n` of the requested one, so a volume fraction built from
/// it does not drift with the seed. The order is shuffled.
pub fn stratified_uniform(n: usize, chi: f64, rng: &mut impl Rng) -> Vec<f64> {
    let mut r: Vec<f64> = (0..n)
        .map(|k| {
            let u = (k as f64 + rng.random::<f64>()) / n as f64;
            1.0 + chi * (2.0 * u - 1.0)
        })
        .collect();
    // Fisher-Yates, so the strata are not ordered in space.
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        r.swap(i, j);
    }
    r
}
