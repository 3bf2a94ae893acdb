//! Uniform cell grid and neighbour lists, built in parallel but in a fixed order so
//! that the result does not depend on the thread count.

use nalgebra::Vector3;
use rayon::prelude::*;

/// Elements processed per parallel task. Fixed, so that every reduction made chunk
/// by chunk sums in the same order on 1 or 64 threads.
pub const CHUNK: usize = 2048;

/// Points binned into cubic cells of side `cell` (counting sort, CSR layout).
pub struct CellGrid {
    lo: Vector3<f64>,
    inv_cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl CellGrid {
    /// Bins `points` (all inside `[lo, hi]`, up to round-off) into cells of side `cell`.
    pub fn build(points: &[Vector3<f64>], lo: Vector3<f64>, hi: Vector3<f64>, cell: f64) -> Self {
        let span = hi - lo;
        // At most a few cells per point: a far outlier (a corrupt coordinate) widens
        // the cells instead of allocating the empty space between (cells wider than
        // `cell` keep every query a superset).
        let mut wanted = [0, 1, 2].map(|a| {
            let w = (span[a] / cell).floor();
            if w >= 1.0 { w.min(1e9) } else { 1.0 }
        });
        let cap = 4.0 * points.len() as f64 + 64.0;
        while wanted.iter().product::<f64>() > cap {
            let a = (0..3).fold(0, |m, a| if wanted[a] > wanted[m] { a } else { m });
            wanted[a] = (wanted[a] / 2.0).floor().max(1.0);
        }
        let dims = wanted.map(|w| w as usize);
        // Cells at least `cell` wide: stretch them to fill the box exactly.
        let inv_cell = (0..3)
            .map(|a| dims[a] as f64 / span[a])
            .fold(f64::INFINITY, f64::min);
        let mut grid = CellGrid {
            lo,
            inv_cell,
            dims,
            start: Vec::new(),
            items: Vec::new(),
        };
        let ncell = dims[0] * dims[1] * dims[2];
        let cells: Vec<u32> = points
            .par_iter()
            .map(|p| grid.cell_index(p) as u32)
            .collect();
        let mut start = vec![0u32; ncell + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; points.len()];
        for (i, &c) in cells.iter().enumerate() {
            items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        grid.start = start;
        grid.items = items;
        grid
    }

    #[inline]
    fn coords(&self, p: &Vector3<f64>) -> [usize; 3] {
        [0, 1, 2].map(|a| {
            let c = ((p[a] - self.lo[a]) * self.inv_cell).floor();
            (c.max(0.0) as usize).min(self.dims[a] - 1)
        })
    }

    #[inline]
    fn cell_index(&self, p: &Vector3<f64>) -> usize {
        let c = self.coords(p);
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Calls `f(j)` for every point in the 27 cells around `p`.
    #[inline]
    pub fn for_each_near(&self, p: &Vector3<f64>, mut f: impl FnMut(usize)) {
        let c = self.coords(p);
        let range = |a: usize| c[a].saturating_sub(1)..=(c[a] + 1).min(self.dims[a] - 1);
        for z in range(2) {
            for y in range(1) {
                let row = (z * self.dims[1] + y) * self.dims[0];
                let xs = range(0);
                let s = self.start[row + xs.start()] as usize;
                let e = self.start[row + xs.end() + 1] as usize;
                for &j in &self.items[s..e] {
                    f(j as usize);
                }
            }
        }
    }
}

/// For every element, the others whose surface is closer than `skin` (CSR).
pub struct NeighborList {
    pub start: Vec<u32>,
    pub list: Vec<u32>,
}

impl NeighborList {
    /// Full (both directions) list of pairs with `|p_i - p_j| < r_i + r_j + skin`.
    /// Each row is in cell order, then index order: fixed for given positions.
    pub fn build(
        points: &[Vector3<f64>],
        radii: &[f64],
        skin: f64,
        lo: Vector3<f64>,
        hi: Vector3<f64>,
    ) -> Self {
        let r_max = radii.iter().cloned().fold(0.0, f64::max);
        let grid = CellGrid::build(points, lo, hi, 2.0 * r_max + skin);
        let n = points.len();
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let ids = c * CHUNK..((c + 1) * CHUNK).min(n);
                let mut counts = Vec::with_capacity(ids.len());
                let mut list = Vec::with_capacity(ids.len() * 24);
                for i in ids {
                    let before = list.len();
                    let (p, r) = (points[i], radii[i]);
                    grid.for_each_near(&p, |j| {
                        if j != i {
                            let cut = r + radii[j] + skin;
                            if (points[j] - p).norm_squared() < cut * cut {
                                list.push(j as u32);
                            }
                        }
                    });
                    counts.push((list.len() - before) as u32);
                }
                (counts, list)
            })
            .collect();
        let total: usize = chunks.iter().map(|c| c.1.len()).sum();
        let mut start = Vec::with_capacity(points.len() + 1);
        let mut list = Vec::with_capacity(total);
        start.push(0u32);
        for (counts, l) in chunks {
            let mut acc = *start.last().unwrap();
            for c in counts {
                acc += c;
                start.push(acc);
            }
            list.extend_from_slice(&l);
        }
        NeighborList { start, list }
    }

    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.list[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

impl CellGrid {
    /// Calls `f(j)` for every point in the cells that overlap the cube of half-side
    /// `reach` around `p` (a superset of the points within `reach`).
    pub fn for_each_within(&self, p: &Vector3<f64>, reach: f64, mut f: impl FnMut(usize)) {
        let lo = self.coords(&(p - Vector3::repeat(reach)));
        let hi = self.coords(&(p + Vector3::repeat(reach)));
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let row = (z * self.dims[1] + y) * self.dims[0];
                let s = self.start[row + lo[0]] as usize;
                let e = self.start[row + hi[0] + 1] as usize;
                for &j in &self.items[s..e] {
                    f(j as usize);
                }
            }
        }
    }
}
