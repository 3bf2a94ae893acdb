//! Morton (Z-order) keys: elements that are close in space end up close in memory,
//! which keeps neighbour loops and, later, bond loops cache friendly.

use nalgebra::Vector3;

/// Spreads the low 21 bits of `x` so that there are two zero bits between each.
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f00000000ffff;
    x = (x | (x << 16)) & 0x1f0000ff0000ff;
    x = (x | (x << 8)) & 0x100f00f00f00f00f;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3;
    x = (x | (x << 2)) & 0x1249249249249249;
    x
}

/// 63-bit Morton key of `p` inside the box `[lo, lo + size]`.
pub fn key(p: &Vector3<f64>, lo: &Vector3<f64>, size: f64) -> u64 {
    let scale = ((1u64 << 21) - 1) as f64 / size;
    let q = |a: usize| (((p[a] - lo[a]) * scale).clamp(0.0, ((1u64 << 21) - 1) as f64)) as u64;
    spread(q(0)) | (spread(q(1)) << 1) | (spread(q(2)) << 2)
}

/// The permutation that sorts `points` along the Z-order curve (stable, so ties keep
/// their index order and the result is deterministic).
pub fn order(points: &[Vector3<f64>], lo: &Vector3<f64>, size: f64) -> Vec<u32> {
    let mut idx: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (key(p, lo, size), i as u32))
        .collect();
    idx.sort_unstable();
    idx.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interleaves_bits() {
        assert_eq!(spread(0b111), 0b1001001);
        let lo = Vector3::zeros();
        let k = key(&Vector3::new(1.0, 0.0, 0.0), &lo, 1.0);
        assert_eq!(k, spread((1 << 21) - 1));
    }
}
