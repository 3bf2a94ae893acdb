//! The exponential-map rotation of the orientations in a step.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Rotations per step (rad) up to which [`rotate`] uses the series.
const SERIES_LIMIT: f64 = 1e-2;

/// Whether a rotation of squared angle `a2` is served by the series (not NaN).
#[inline(always)]
fn in_series(a2: f64) -> bool {
    a2 < SERIES_LIMIT * SERIES_LIMIT
}

/// `q <- exp(w dt) q`, the exponential map of each element's rotation in a step:
/// `(cos(a/2), sin(a/2) h/a)` for `h = w dt`, `a = |h|`. Below [`SERIES_LIMIT`] the
/// two functions are their Taylor series to `a^6` (the first term left out is
/// below `1e-23`, under the rounding of the result), so the loop vectorises; the
/// rare larger rotation is then redone with `sin_cos`.
///
/// Runs inside the sweep, which is compiled for AVX-512 too (eight lanes instead
/// of SSE2's two).
#[inline(always)]
pub(crate) fn rotate_with(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
    // Blocks of eight elements, copied into one array per component, because the
    // loop vectoriser does not take the 3- and 4-component records as they are.
    const L: usize = 8;
    let mut large = false;
    for (q, w) in q.chunks_mut(L).zip(w.chunks(L)) {
        let n = q.len();
        let (mut h, mut p) = ([[0.0; L]; 3], [[0.0; L]; 4]);
        for k in 0..n {
            let (wk, qk) = (w[k] * dt, &q[k].coords);
            (h[0][k], h[1][k], h[2][k]) = (wk.x, wk.y, wk.z);
            (p[0][k], p[1][k], p[2][k], p[3][k]) = (qk.w, qk.x, qk.y, qk.z);
        }
        let mut small = [false; L];
        for k in 0..L {
            let (hx, hy, hz) = (h[0][k], h[1][k], h[2][k]);
            let a2 = hx * hx + hy * hy + hz * hz;
            let c = 1.0 + a2 * (-1.0 / 8.0 + a2 * (1.0 / 384.0 + a2 * (-1.0 / 46080.0)));
            let s = 0.5 + a2 * (-1.0 / 48.0 + a2 * (1.0 / 3840.0 + a2 * (-1.0 / 645120.0)));
            let (ex, ey, ez) = (hx * s, hy * s, hz * s);
            let (pw, px, py, pz) = (p[0][k], p[1][k], p[2][k], p[3][k]);
            // (c, e) (pw, p), Hamilton product.
            p[0][k] = c * pw - (ex * px + ey * py + ez * pz);
            p[1][k] = pw * ex + c * px + (ey * pz - ez * py);
            p[2][k] = pw * ey + c * py + (ez * px - ex * pz);
            p[3][k] = pw * ez + c * pz + (ex * py - ey * px);
            small[k] = in_series(a2);
        }
        for k in 0..n {
            if small[k] {
                q[k] = UnitQuaternion::new_unchecked(Quaternion::new(
                    p[0][k], p[1][k], p[2][k], p[3][k],
                ));
            } else {
                large = true;
            }
        }
    }
    if large {
        for (q, w) in q.iter_mut().zip(w) {
            let h = w * dt;
            if !in_series(h.norm_squared()) {
                *q = UnitQuaternion::from_scaled_axis(h) * *q;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`rotate_with`] as the sweep runs it on this processor.
    fn rotate(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
        // Compiled for AVX-512 too, chosen at run time: eight lanes instead of SSE2's
        // two. Plain products and sums only, so both give the same bits.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            #[target_feature(enable = "avx512f")]
            fn wide(q: &mut [UnitQuaternion<f64>], w: &[Vector3<f64>], dt: f64) {
                rotate_with(q, w, dt)
            }
            // SAFETY: the processor has AVX-512F (checked above).
            return unsafe { wide(q, w, dt) };
        }
        rotate_with(q, w, dt)
    }

    /// The series agrees with `sin_cos` to the rounding of the result below the
    /// limit, and above it the rotation is `sin_cos`'s, bit for bit.
    #[test]
    fn rotation_series_matches_sin_cos() {
        let q0 = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        let mut worst: f64 = 0.0;
        for k in 0..400 {
            let a = 10f64.powf(-12.0 + 10.0 * k as f64 / 399.0) * 0.999;
            let axis = Vector3::new((k as f64).sin(), (k as f64 * 1.7).cos(), 0.3).normalize();
            let w = axis * (a / 1e-7);
            let mut q = [q0];
            rotate(&mut q, &[w], 1e-7);
            let exact = UnitQuaternion::from_scaled_axis(w * 1e-7) * q0;
            let err = (q[0].coords - exact.coords).amax();
            worst = worst.max(err);
            if a >= SERIES_LIMIT {
                assert_eq!(q[0], exact, "above the limit, a = {a}");
            }
        }
        // Unit quaternions: a few units in the last place of 1.
        assert!(worst < 4.0 * f64::EPSILON, "worst difference {worst:e}");
    }

    /// A slice is rotated element by element: blocks of eight, a partial last
    /// block, and large rotations among small ones give each element the bits it
    /// gets alone, on the wide build and the portable one.
    #[test]
    fn rotation_pass_is_elementwise() {
        let n = 8 * 5 + 3;
        let w: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                let t = k as f64;
                let a = if k % 7 == 3 { 0.3 } else { 1e-6 * (1.0 + t) };
                Vector3::new(t.sin(), (1.3 * t).cos(), 0.5).normalize() * (a / 1e-7)
            })
            .collect();
        let q0: Vec<UnitQuaternion<f64>> = (0..n)
            .map(|k| UnitQuaternion::from_euler_angles(0.1 * k as f64, -0.2, 0.05 * k as f64))
            .collect();
        let mut all = q0.clone();
        rotate(&mut all, &w, 1e-7);
        // The portable build of the same pass (the dispatched one is AVX-512 here).
        let mut portable = q0.clone();
        rotate_with(&mut portable, &w, 1e-7);
        assert_eq!(all, portable);
        for k in 0..n {
            let mut one = [q0[k]];
            rotate(&mut one, &w[k..k + 1], 1e-7);
            assert_eq!(all[k], one[0], "element {k}");
            assert_ne!(all[k], q0[k], "element {k} did not turn");
        }
    }
}
