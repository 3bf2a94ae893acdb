//! Calibration data shipped with the code (data/calibration/), compiled in so that
//! the binary carries what it was calibrated with.

use serde::Deserialize;

/// The shape correction study (`bench/shape_study.sh`, docs/virial.md).
pub const SHAPE_CORRECTION_FILE: &str = "data/calibration/shape_correction.toml";
const SHAPE_CORRECTION_TOML: &str = include_str!("../../../data/calibration/shape_correction.toml");

#[derive(Deserialize)]
struct ShapeFile {
    shape_correction: ShapeTable,
}

#[derive(Deserialize)]
struct ShapeTable {
    /// `[elements, c]`, ascending in elements: the mean over seeds.
    table: Vec<[f64; 2]>,
}

/// The `(elements, c)` rows of the shipped shape correction study.
pub fn shape_correction_table() -> Vec<[f64; 2]> {
    let f: ShapeFile = toml::from_str(SHAPE_CORRECTION_TOML)
        .expect("data/calibration/shape_correction.toml is valid (tested)");
    f.shape_correction.table
}

/// `c` of Eq. 17 for a sample of `n` elements: interpolated linearly in `log n`
/// between the study's rows, held beyond its ends. Returns `c` and a description of
/// where it came from.
pub fn shape_correction_for(n: usize) -> (f64, String) {
    let t = shape_correction_table();
    let x = (n.max(1) as f64).ln();
    let c = if x <= t[0][0].ln() {
        t[0][1]
    } else if x >= t[t.len() - 1][0].ln() {
        t[t.len() - 1][1]
    } else {
        let k = t
            .windows(2)
            .position(|w| x <= w[1][0].ln())
            .expect("inside");
        let ([n0, c0], [n1, c1]) = (t[k], t[k + 1]);
        c0 + (c1 - c0) * (x - n0.ln()) / (n1.ln() - n0.ln())
    };
    (
        c,
        format!(
            "{SHAPE_CORRECTION_FILE} at {n} elements (study over {} to {} elements)",
            t[0][0],
            t[t.len() - 1][0]
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_table_is_valid_and_interpolates_between_its_rows() {
        let t = shape_correction_table();
        assert!(!t.is_empty());
        assert!(
            t.windows(2).all(|w| w[0][0] < w[1][0]),
            "ascending element counts"
        );
        assert!(t.iter().all(|r| r[1] > 0.0 && r[1].is_finite()));
        for r in &t {
            let (c, _) = shape_correction_for(r[0] as usize);
            assert!((c - r[1]).abs() < 1e-12);
        }
        let (lo, _) = shape_correction_for(1);
        assert_eq!(lo, t[0][1]);
        let (hi, _) = shape_correction_for(100_000_000);
        assert_eq!(hi, t[t.len() - 1][1]);
    }
}
