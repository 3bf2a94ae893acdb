//! Contiguous element ranges, one per rank.

use std::ops::Range;

use crate::DecompError;

/// The elements `0..n` cut into contiguous ranges, rank `r` owning
/// `starts[r]..starts[r + 1]`. Elements in Morton order make each range a compact
/// piece of the specimen.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Partition {
    /// First element of each rank, then the element count.
    starts: Vec<u32>,
}

impl Partition {
    /// Ranges with the given first elements (`starts[0] == 0`, strictly rising,
    /// each below `n`).
    pub fn from_starts(n: usize, starts: &[u32]) -> Result<Self, DecompError> {
        let bad = |detail: String| DecompError::BadStarts {
            elements: n,
            detail,
        };
        if starts.is_empty() {
            return Err(DecompError::NoRanks);
        }
        if starts[0] != 0 {
            return Err(bad(format!("the first is {}", starts[0])));
        }
        if let Some(w) = starts.windows(2).find(|w| w[1] <= w[0]) {
            return Err(bad(format!("{} follows {}", w[1], w[0])));
        }
        let last = *starts.last().expect("not empty");
        if last as usize >= n.max(1) {
            return Err(bad(format!("the last is {last}")));
        }
        let mut s = starts.to_vec();
        s.push(u32::try_from(n).map_err(|_| bad("more than 2^32 elements".into()))?);
        Ok(Partition { starts: s })
    }

    /// `ranks` ranges, each starting at one of `cuts` (the first elements of the
    /// serial load pass's segments, ascending from 0:
    /// `dem_bonds::BeamBonds::segment_bounds`), with the heaviest as light as such
    /// cuts allow. `weight[e]` is element `e`'s share of the work (its bonds as end
    /// 1, say; each element also counts 1 for its integration). The pieces between
    /// cuts are dealt out in order (the linear partition problem): the smallest
    /// heaviest-range weight is found by bisection, a greedy fill deciding each
    /// guess, so that no rank waits on a neighbour given one piece too many.
    pub fn balanced(
        n: usize,
        cuts: &[u32],
        weight: &[u32],
        ranks: usize,
    ) -> Result<Self, DecompError> {
        if ranks == 0 {
            return Err(DecompError::NoRanks);
        }
        assert_eq!(
            weight.len(),
            n,
            "Partition::balanced: one weight per element"
        );
        // Element 0 starts rank 0 whatever the list says.
        let mut cuts: Vec<u32> = std::iter::once(0)
            .chain(cuts.iter().copied().filter(|&c| c > 0 && (c as usize) < n))
            .collect();
        cuts.sort_unstable();
        cuts.dedup();
        if cuts.len() < ranks {
            return Err(DecompError::TooManyRanks {
                ranks,
                segments: cuts.len(),
            });
        }
        // The weight of each piece between consecutive cuts.
        let bounds: Vec<usize> = cuts.iter().map(|&c| c as usize).chain([n]).collect();
        let pieces: Vec<u64> = bounds
            .windows(2)
            .map(|w| weight[w[0]..w[1]].iter().map(|&x| u64::from(x) + 1).sum())
            .collect();
        // Ranges the greedy fill needs under a cap: each as full as the cap lets.
        let fill = |cap: u64| -> Option<Vec<usize>> {
            let mut firsts = vec![0];
            let mut load = 0;
            for (k, &p) in pieces.iter().enumerate() {
                if p > cap {
                    return None;
                }
                if load + p > cap {
                    firsts.push(k);
                    load = 0;
                }
                load += p;
            }
            Some(firsts)
        };
        let (mut lo, mut hi) = (
            pieces.iter().copied().max().unwrap_or(0),
            pieces.iter().sum::<u64>(),
        );
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            match fill(mid) {
                Some(f) if f.len() <= ranks => hi = mid,
                _ => lo = mid + 1,
            }
        }
        let mut firsts = fill(lo).expect("the total weight is a feasible cap");
        // Fewer ranges than ranks: split the ones with the most pieces (any split
        // keeps every range under the cap).
        while firsts.len() < ranks {
            let ends: Vec<usize> = firsts[1..].iter().copied().chain([pieces.len()]).collect();
            let (k, _) = firsts
                .iter()
                .zip(&ends)
                .enumerate()
                .max_by_key(|(_, (a, b))| *b - *a)
                .expect("one range at least");
            let (a, b) = (firsts[k], ends[k]);
            firsts.insert(k + 1, a + (b - a) / 2);
        }
        let starts: Vec<u32> = firsts.iter().map(|&k| cuts[k]).collect();
        Self::from_starts(n, &starts)
    }

    /// [`balanced`](Self::balanced) for the bonds `pairs` between `n` elements
    /// (each element weighted by its bonds as end 1, the work of its segment),
    /// cut at `cuts`.
    pub fn for_bonds(
        n: usize,
        pairs: &[[u32; 2]],
        cuts: &[u32],
        ranks: usize,
    ) -> Result<Self, DecompError> {
        let mut weight = vec![0u32; n];
        for (b, &[i, j]) in pairs.iter().enumerate() {
            if let Some(e) = [i, j].into_iter().find(|&e| e as usize >= n) {
                return Err(DecompError::BondOutOfRange {
                    bond: b,
                    element: e,
                    elements: n,
                });
            }
            weight[i as usize] += 1;
        }
        Self::balanced(n, cuts, &weight, ranks)
    }

    /// How many ranks.
    pub fn ranks(&self) -> usize {
        self.starts.len() - 1
    }

    /// How many elements.
    pub fn len(&self) -> usize {
        *self.starts.last().expect("the element count") as usize
    }

    /// No elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The elements rank `r` owns.
    pub fn owned(&self, r: usize) -> Range<u32> {
        self.starts[r]..self.starts[r + 1]
    }

    /// The rank that owns element `e`.
    pub fn owner(&self, e: u32) -> usize {
        self.starts.partition_point(|&s| s <= e) - 1
    }

    /// The first element of each rank, then the element count.
    pub fn starts(&self) -> &[u32] {
        &self.starts
    }
}
