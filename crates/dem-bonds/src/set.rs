//! All the beams of a sample, laid out for the force loop: one contiguous array per
//! quantity (structure of arrays), bonds in the order they were given.

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::BondError;
use crate::beam::{BeamLoads, BeamSection, EndFrames, RotationMeasure};
use crate::lanes::{self, Isa};

/// Bonds processed per parallel task; fixed so that results never depend on the
/// thread count.
pub const CHUNK: usize = 4096;

/// A set of beams. Every per-bond quantity may be changed between steps.
#[derive(Clone, Debug, Default)]
pub struct BeamBonds {
    /// Element indices of each bond, `[i, j]` with `i` the bond's end 1.
    pub pairs: Vec<[u32; 2]>,
    pub sections: Vec<BeamSection>,
    pub frames: Vec<EndFrames>,
    /// How end rotations are read off the quaternions.
    pub measure: RotationMeasure,
}

/// Per-element list of the bonds that touch it, with the end it is (CSR).
#[derive(Clone, Debug, Default)]
pub struct Incidence {
    start: Vec<u32>,
    /// `bond index << 1 | end` (end 0 = element is end 1 of the bond).
    entries: Vec<u32>,
}

impl Incidence {
    /// The bonds of element `e`, in bond order, each with `true` when `e` is the
    /// bond's end 1 (`pairs[b][0]`).
    pub fn of(&self, e: usize) -> impl Iterator<Item = (usize, bool)> + '_ {
        let range = self.start[e] as usize..self.start[e + 1] as usize;
        self.entries[range]
            .iter()
            .map(|&entry| ((entry >> 1) as usize, entry & 1 == 0))
    }

    /// Number of bonds of element `e`.
    pub fn count(&self, e: usize) -> usize {
        (self.start[e + 1] - self.start[e]) as usize
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl BeamBonds {
    /// Bonds between the given pairs, each with its section, frames taken from the
    /// current positions and orientations (the state at creation).
    pub fn create(
        pairs: &[[u32; 2]],
        sections: Vec<BeamSection>,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
    ) -> Result<Self, BondError> {
        let frames = pairs
            .iter()
            .enumerate()
            .map(|(k, &[i, j])| {
                let (i_, j_) = (i as usize, j as usize);
                EndFrames::at_creation(
                    &positions[i_],
                    &orientations[i_],
                    &positions[j_],
                    &orientations[j_],
                )
                .map_err(|e| locate(e, k, i, j))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(BeamBonds {
            pairs: pairs.to_vec(),
            sections,
            frames,
            measure: RotationMeasure::default(),
        })
    }

    /// Bonds of one material between elements of the given radii: each section is
    /// `BeamSection::new(rest_length, r_i, r_j, r_tilde, young, poisson)`.
    #[allow(clippy::too_many_arguments)]
    pub fn with_material(
        pairs: &[[u32; 2]],
        rest_length: &[f64],
        radii: &[f64],
        r_tilde: f64,
        young: f64,
        poisson: f64,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
    ) -> Result<Self, BondError> {
        let sections = pairs
            .iter()
            .zip(rest_length)
            .map(|(&[i, j], &l)| {
                BeamSection::new(
                    l,
                    radii[i as usize],
                    radii[j as usize],
                    r_tilde,
                    young,
                    poisson,
                )
            })
            .collect();
        Self::create(pairs, sections, positions, orientations)
    }

    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The loads of every bond, in parallel. On a coincident pair, the error names
    /// the first such bond (by index, whatever the thread count).
    pub fn compute(
        &self,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        out: &mut Vec<BeamLoads>,
    ) -> Result<(), BondError> {
        self.compute_on(Isa::best(), positions, orientations, out)
    }

    /// [`compute`](Self::compute) with the block kernel compiled for `isa` (for
    /// benchmarks and tests: every `isa` gives bitwise the same loads). An `isa` this
    /// processor lacks falls back to [`Isa::Portable`].
    pub fn compute_on(
        &self,
        isa: Isa,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        out: &mut Vec<BeamLoads>,
    ) -> Result<(), BondError> {
        let isa = if isa.available() { isa } else { Isa::Portable };
        out.resize(self.len(), BeamLoads::default());
        let errors: Vec<Option<BondError>> = out
            .par_chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, chunk)| match self.measure {
                RotationMeasure::HalfAngleSine => {
                    lanes::half_angle_sine(isa, self, positions, orientations, c * CHUNK, chunk)
                }
                RotationMeasure::Exact => chunk.iter_mut().enumerate().find_map(|(k, slot)| {
                    lanes::scalar(self, positions, orientations, c * CHUNK + k, slot)
                }),
            })
            .collect();
        match errors.into_iter().flatten().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Which bonds touch each of `n` elements.
    pub fn incidence(&self, n: usize) -> Incidence {
        let mut start = vec![0u32; n + 1];
        for &[i, j] in &self.pairs {
            start[i as usize + 1] += 1;
            start[j as usize + 1] += 1;
        }
        for e in 0..n {
            start[e + 1] += start[e];
        }
        let mut fill = start.clone();
        let mut entries = vec![0u32; 2 * self.len()];
        for (b, &[i, j]) in self.pairs.iter().enumerate() {
            for (end, e) in [(0u32, i), (1, j)] {
                entries[fill[e as usize] as usize] = (b as u32) << 1 | end;
                fill[e as usize] += 1;
            }
        }
        Incidence { start, entries }
    }

    /// Sums the bond loads on each element: `forces[e]`, `torques[e]` are overwritten.
    /// A gather in bond order per element, so the sums are the same on any thread
    /// count.
    pub fn accumulate(
        &self,
        incidence: &Incidence,
        bond_loads: &[BeamLoads],
        forces: &mut [Vector3<f64>],
        torques: &mut [Vector3<f64>],
    ) {
        forces
            .par_iter_mut()
            .zip(torques.par_iter_mut())
            .enumerate()
            .for_each(|(e, (f, t))| {
                let (mut fs, mut ts) = (Vector3::zeros(), Vector3::zeros());
                let range = incidence.start[e] as usize..incidence.start[e + 1] as usize;
                for &entry in &incidence.entries[range] {
                    let l = &bond_loads[(entry >> 1) as usize];
                    if entry & 1 == 0 {
                        fs += l.f1;
                        ts += l.t1;
                    } else {
                        fs -= l.f1;
                        ts += l.t2;
                    }
                }
                *f = fs;
                *t = ts;
            });
    }
}

pub(crate) fn locate(e: BondError, bond: usize, i: u32, j: u32) -> BondError {
    match e {
        BondError::Coincident { distance } => BondError::CoincidentBond {
            bond,
            i,
            j,
            distance,
        },
        other => other,
    }
}
