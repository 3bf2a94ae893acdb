//! One rank's part of the sample: its elements and ghosts in local numbering, its
//! bonds, the plan of its load pass and its halo.

use std::ops::Range;

use crate::{DecompError, Partition, Transport, TransportError};

/// What rank `rank` holds. Local element `k` is global element `elements()[k]`:
/// the ghosts below the owned range, the owned range, the ghosts above, each
/// ascending, so that local numbering keeps the global order (and with it the bonds'
/// order by end 1 and the serial summation order).
#[derive(Clone, Debug, PartialEq)]
pub struct Subdomain {
    rank: usize,
    owned: Range<u32>,
    elements: Vec<u32>,
    below: usize,
    bonds: Vec<u32>,
    pairs: Vec<[u32; 2]>,
    /// Local bonds with end 1 below, in, and above the owned range.
    bonds_below: usize,
    bonds_owned: usize,
    halo: Halo,
}

/// The forward halo of a rank: which owned elements go to which neighbour, and
/// where each neighbour's arrive (a contiguous run of the ghosts, since a rank's
/// ghosts from one neighbour are consecutive in global order).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Halo {
    /// `(rank, local indices of the owned elements it needs)`, ranks ascending.
    sends: Vec<(usize, Vec<u32>)>,
    /// `(rank, local slots its elements fill)`, ranks ascending.
    recvs: Vec<(usize, Range<u32>)>,
}

impl Subdomain {
    /// Rank `rank`'s part of a sample whose bonds are `pairs` (sorted by end 1, as
    /// `dem-geometry` makes them): every bond with an owned end, and as ghosts the
    /// far ends of the cut ones.
    pub fn build(
        partition: &Partition,
        pairs: &[[u32; 2]],
        rank: usize,
    ) -> Result<Self, DecompError> {
        if rank >= partition.ranks() {
            return Err(DecompError::NoSuchRank {
                rank,
                ranks: partition.ranks(),
            });
        }
        let n = partition.len();
        for (b, p) in pairs.iter().enumerate() {
            if let Some(&e) = p.iter().find(|&&e| e as usize >= n) {
                return Err(DecompError::BondOutOfRange {
                    bond: b,
                    element: e,
                    elements: n,
                });
            }
            if b > 0 && p[0] < pairs[b - 1][0] {
                return Err(DecompError::Unsorted {
                    bond: b,
                    previous: b - 1,
                });
            }
        }
        let owned = partition.owned(rank);
        let mine = |e: u32| owned.contains(&e);
        let bonds: Vec<u32> = (0..pairs.len() as u32)
            .filter(|&b| pairs[b as usize].iter().any(|&e| mine(e)))
            .collect();
        let mut ghosts: Vec<u32> = bonds
            .iter()
            .flat_map(|&b| pairs[b as usize])
            .filter(|&e| !mine(e))
            .collect();
        ghosts.sort_unstable();
        ghosts.dedup();
        let below = ghosts.partition_point(|&e| e < owned.start);
        let elements: Vec<u32> = ghosts[..below]
            .iter()
            .copied()
            .chain(owned.clone())
            .chain(ghosts[below..].iter().copied())
            .collect();
        let local = |e: u32| -> u32 {
            if mine(e) {
                (below as u32) + (e - owned.start)
            } else {
                let g = ghosts.binary_search(&e).expect("a ghost");
                if g < below {
                    g as u32
                } else {
                    (g + (owned.end - owned.start) as usize) as u32
                }
            }
        };
        let local_pairs: Vec<[u32; 2]> = bonds
            .iter()
            .map(|&b| pairs[b as usize].map(local))
            .collect();
        let bonds_below = bonds
            .iter()
            .take_while(|&&b| pairs[b as usize][0] < owned.start)
            .count();
        let bonds_owned = bonds[bonds_below..]
            .iter()
            .take_while(|&&b| mine(pairs[b as usize][0]))
            .count();

        // Ghosts come from their owners in runs; owned elements go to every rank
        // owning a far end of one of their bonds.
        let mut recvs: Vec<(usize, Range<u32>)> = Vec::new();
        for (k, &e) in elements.iter().enumerate() {
            if mine(e) {
                continue;
            }
            let r = partition.owner(e);
            match recvs.last_mut() {
                Some((s, range)) if *s == r && range.end == k as u32 => range.end += 1,
                _ => recvs.push((r, k as u32..k as u32 + 1)),
            }
        }
        let mut wanted: Vec<Vec<u32>> = vec![Vec::new(); partition.ranks()];
        for &b in &bonds {
            let [i, j] = pairs[b as usize];
            for (e, far) in [(i, j), (j, i)] {
                if mine(e) && !mine(far) {
                    wanted[partition.owner(far)].push(local(e));
                }
            }
        }
        let sends = wanted
            .into_iter()
            .enumerate()
            .filter(|(_, v)| !v.is_empty())
            .map(|(r, mut v)| {
                v.sort_unstable();
                v.dedup();
                (r, v)
            })
            .collect();
        Ok(Subdomain {
            rank,
            owned,
            elements,
            below,
            bonds,
            pairs: local_pairs,
            bonds_below,
            bonds_owned,
            halo: Halo { sends, recvs },
        })
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// The global elements this rank owns.
    pub fn owned(&self) -> Range<u32> {
        self.owned.clone()
    }

    /// The owned elements' local indices.
    pub fn owned_local(&self) -> Range<usize> {
        self.below..self.below + (self.owned.end - self.owned.start) as usize
    }

    /// The global index of each local element.
    pub fn elements(&self) -> &[u32] {
        &self.elements
    }

    /// Elements held: owned and ghosts.
    pub fn len(&self) -> usize {
        self.elements.len()
    }

    /// No elements (never: a rank owns at least one).
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// Elements held for neighbours' bonds.
    pub fn ghosts(&self) -> usize {
        self.elements.len() - self.owned_local().len()
    }

    /// The global index of each local bond, ascending.
    pub fn bonds(&self) -> &[u32] {
        &self.bonds
    }

    /// The local bonds in local element numbering (sorted by end 1, as the global
    /// ones).
    pub fn pairs(&self) -> &[[u32; 2]] {
        &self.pairs
    }

    /// Bonds with an end on another rank (evaluated here and there).
    pub fn cut_bonds(&self) -> usize {
        let own = self.owned_local();
        self.pairs
            .iter()
            .filter(|p| !p.iter().all(|&e| own.contains(&(e as usize))))
            .count()
    }

    /// The local index of global element `e`, if this rank holds it.
    pub fn local(&self, e: u32) -> Option<u32> {
        if self.owned.contains(&e) {
            return Some(self.below as u32 + (e - self.owned.start));
        }
        let (part, off) = if e < self.owned.start {
            (&self.elements[..self.below], 0)
        } else {
            let s = self.owned_local().end;
            (&self.elements[s..], s)
        };
        part.binary_search(&e).ok().map(|k| (k + off) as u32)
    }

    /// The halo: what this rank sends and receives each step.
    pub fn halo(&self) -> &Halo {
        &self.halo
    }

    /// The segments of this rank's load pass, as `(first bond, first element)` in
    /// local numbering then the totals (what `dem_bonds::BeamBonds::incidence_planned`
    /// takes), from the serial pass's `serial` (the same form, global:
    /// `dem_bonds::BeamBonds::segment_bounds`). One segment for the bonds whose end
    /// 1 is a ghost below, the serial segments of the owned elements, one for the
    /// bonds whose end 1 is a ghost above: every owned element then sums the same
    /// terms in the same order as in the serial pass.
    pub fn segment_plan(&self, serial: &[(u32, u32)]) -> Result<Vec<(u32, u32)>, DecompError> {
        let not_on = DecompError::NotOnSegment {
            rank: self.rank,
            element: self.owned.start,
        };
        let first = serial
            .iter()
            .position(|&(_, e)| e == self.owned.start)
            .ok_or(not_on)?;
        if !serial.iter().any(|&(_, e)| e == self.owned.end) {
            return Err(DecompError::NotOnSegment {
                rank: self.rank + 1,
                element: self.owned.end,
            });
        }
        let b_first = serial[first].0;
        let below = self.below as u32;
        let mut plan = vec![(0, 0)];
        for &(b, e) in serial[first..]
            .iter()
            .take_while(|&&(_, e)| e < self.owned.end)
        {
            plan.push((
                self.bonds_below as u32 + (b - b_first),
                below + (e - self.owned.start),
            ));
        }
        let own_end = self.owned_local().end as u32;
        plan.push(((self.bonds_below + self.bonds_owned) as u32, own_end));
        plan.push((self.pairs.len() as u32, self.elements.len() as u32));
        Ok(plan)
    }
}

impl Subdomain {
    /// Which segments of a plan from [`segment_plan`](Self::segment_plan) are this
    /// rank's own (all but the first and the last, which hold the bonds it
    /// evaluates for its neighbours): the per-segment sums to keep for an ordered
    /// fold over ranks.
    pub fn owned_segments(plan: &[(u32, u32)]) -> Range<usize> {
        1..plan.len().saturating_sub(2).max(1)
    }
}

impl Halo {
    /// The neighbours this rank sends to, with the local indices of what it sends.
    pub fn sends(&self) -> &[(usize, Vec<u32>)] {
        &self.sends
    }

    /// The neighbours this rank receives from, with the local slots they fill.
    pub fn recvs(&self) -> &[(usize, Range<u32>)] {
        &self.recvs
    }

    /// Elements sent per step, over all neighbours.
    pub fn sent(&self) -> usize {
        self.sends.iter().map(|(_, v)| v.len()).sum()
    }

    /// Fills the ghosts of each field from their owners: `fields` are per-element
    /// arrays over the local elements, each `(values, width)` with `width` values
    /// per element (3 for a position, 4 for a quaternion). One message per
    /// neighbour carries every field.
    pub fn forward(
        &self,
        transport: &mut dyn Transport,
        fields: &mut [(&mut [f64], usize)],
    ) -> Result<(), TransportError> {
        let width: usize = fields.iter().map(|f| f.1).sum();
        let packed: Vec<(usize, Vec<f64>)> = self
            .sends
            .iter()
            .map(|(r, list)| {
                let mut buf = Vec::with_capacity(list.len() * width);
                for &k in list {
                    for (values, w) in fields.iter() {
                        let k = k as usize * w;
                        buf.extend_from_slice(&values[k..k + w]);
                    }
                }
                (*r, buf)
            })
            .collect();
        let sends: Vec<(usize, &[f64])> = packed.iter().map(|(r, b)| (*r, &b[..])).collect();
        let mut bufs: Vec<Vec<f64>> = self
            .recvs
            .iter()
            .map(|(_, slots)| vec![0.0; slots.len() * width])
            .collect();
        {
            let mut recvs: Vec<(usize, &mut [f64])> = self
                .recvs
                .iter()
                .zip(bufs.iter_mut())
                .map(|((r, _), b)| (*r, &mut b[..]))
                .collect();
            transport.exchange(&sends, &mut recvs)?;
        }
        for ((_, slots), buf) in self.recvs.iter().zip(&bufs) {
            let mut at = 0;
            for k in slots.clone() {
                for (values, w) in fields.iter_mut() {
                    let k = k as usize * *w;
                    values[k..k + *w].copy_from_slice(&buf[at..at + *w]);
                    at += *w;
                }
            }
        }
        Ok(())
    }
}
