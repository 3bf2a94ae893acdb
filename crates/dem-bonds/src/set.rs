//! All the beams of a sample, laid out for the force loop: one contiguous array per
//! quantity (structure of arrays), bonds in the order they were given.

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::BondError;
use crate::beam::{BeamLoads, BeamSection, BeamStiffness, EndFrames, RotationMeasure};
use crate::lanes::{self, Isa};

/// Bonds processed per parallel task; fixed so that results never depend on the
/// thread count.
pub const CHUNK: usize = 4096;

/// Bonds per segment of the fused load pass (about: a segment starts at the first
/// element after them that is a multiple of [`SEGMENT_ALIGN`]). Fixed, so
/// that the sums do not depend on the thread count; large, because a bond whose
/// end 2 falls in its own segment is summed there while its loads are in L1, and
/// only the others go through memory to the far-end pass: 16.5 % of them at 20 000
/// elements with 8192 (23 % with 4096, 11 % with 16384, which measured the same).
pub const SEGMENT: usize = 8192;

/// The elements a segment of the fused load pass starts at are multiples of this:
/// the tile of `dem-integrate`'s sweep (128 elements), whose sums (the damping's
/// energy) are folded tile by tile, so that a decomposition cut at a segment
/// start also cuts no tile and every sum keeps its serial order (`dem-decomp`).
pub const SEGMENT_ALIGN: u32 = 128;

/// A set of beams. Every per-bond quantity may be changed between steps: pairs and
/// frames directly, sections through [`set_section`](Self::set_section), which keeps
/// each bond's [`BeamStiffness`] (what the kernels read) in step with its section.
#[derive(Clone, Debug, Default)]
pub struct BeamBonds {
    /// Element indices of each bond, `[i, j]` with `i` the bond's end 1.
    pub pairs: Vec<[u32; 2]>,
    sections: Vec<BeamSection>,
    stiffness: Vec<BeamStiffness>,
    /// Each bond's end frames, from the state at creation.
    pub frames: Vec<EndFrames>,
    /// How end rotations are read off the quaternions.
    pub measure: RotationMeasure,
}

/// What the far end of a bond receives, kept by [`BeamBonds::element_loads`] for the
/// far-end pass: the force on end 1 (end 2 gets its opposite) and the torque on end 2.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct EndLoads {
    /// Force on end 1 (end 2 gets its opposite) (N).
    pub f1: Vector3<f64>,
    /// Torque on end 2 (N m).
    pub t2: Vector3<f64>,
}

/// Per-element list of the bonds that touch it, with the end it is (CSR), and the
/// plan of the fused load pass.
#[derive(Clone, Debug, Default)]
pub struct Incidence {
    start: Vec<u32>,
    /// `bond index << 1 | end` (end 0 = element is end 1 of the bond).
    entries: Vec<u32>,
    /// The elements that receive deferred far ends (end 2 of a bond of another
    /// segment), ascending, and theirs in bond order (CSR of positions in
    /// [`LoadBuffers::deferred`]): the far-end pass visits only them.
    far_elements: Vec<u32>,
    far_start: Vec<u32>,
    far_entries: Vec<u32>,
    /// The bond of each deferred far end, in bond order.
    deferred: Vec<u32>,
    /// Segments of the fused pass: `(first bond, first element, first deferred far
    /// end)`, then the totals. Each segment owns the elements up to the next one's
    /// first: all its bonds have their end 1 there, and no other segment's do.
    segments: Vec<(u32, u32, u32)>,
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

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The bonds whose far end the fused pass defers to its far-end pass (their end
    /// 2 lies outside their segment), in bond order: what
    /// [`LoadBuffers::deferred`] holds, entry by entry.
    pub fn deferred(&self) -> &[u32] {
        &self.deferred
    }
}

/// The working buffers of [`BeamBonds::element_loads`], kept between calls.
#[derive(Clone, Debug, Default)]
pub struct LoadBuffers {
    /// The deferred far ends of the last pass ([`Incidence::deferred`] gives their
    /// bonds).
    pub deferred: Vec<EndLoads>,
    /// When `Some`, the pass also writes every bond's force on end 1 here, in bond
    /// order (24 bytes a bond; what the virial stress needs). `None` costs nothing.
    pub bond_forces: Option<Vec<Vector3<f64>>>,
    /// When `Some` on entry, the pass also sums the beams' elastic energy of the
    /// state (J, [`BeamStiffness::energy`]) here, from the strain the loads come
    /// from: what an output step needs, for about the cost of ten products a bond
    /// instead of a pass of its own ([`BeamBonds::elastic_energy`]). The loads are
    /// the same bits either way.
    pub energy: Option<f64>,
    /// With `energy`, each segment's share of it, in segment order: `energy` is
    /// their sum from 0 in that order. A decomposed run folds its ranks' owned
    /// segments in this order to the serial sum, bit for bit (`dem-decomp`).
    pub segment_energy: Vec<f64>,
}

impl LoadBuffers {
    /// Buffers that also keep every bond's force on end 1.
    pub fn with_bond_forces() -> Self {
        LoadBuffers {
            deferred: Vec::new(),
            bond_forces: Some(Vec::new()),
            energy: None,
            segment_energy: Vec::new(),
        }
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
            stiffness: sections.iter().map(BeamStiffness::of).collect(),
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

    /// The bonds `bonds` of this set (each with its section, stiffness and frames)
    /// between the elements `pairs` of another numbering: a rank's share of a
    /// decomposed sample, in its local numbering.
    pub fn select(&self, bonds: &[u32], pairs: &[[u32; 2]]) -> Result<BeamBonds, BondError> {
        if bonds.len() != pairs.len() {
            return Err(BondError::Layout {
                detail: format!("{} bonds selected with {} pairs", bonds.len(), pairs.len()),
            });
        }
        if let Some(&b) = bonds.iter().find(|&&b| b as usize >= self.len()) {
            return Err(BondError::Layout {
                detail: format!("bond {b} selected, of {}", self.len()),
            });
        }
        let take = |b: &u32| *b as usize;
        Ok(BeamBonds {
            pairs: pairs.to_vec(),
            sections: bonds.iter().map(|b| self.sections[take(b)]).collect(),
            stiffness: bonds.iter().map(|b| self.stiffness[take(b)]).collect(),
            frames: bonds.iter().map(|b| self.frames[take(b)]).collect(),
            measure: self.measure,
        })
    }

    /// Each bond's section.
    pub fn sections(&self) -> &[BeamSection] {
        &self.sections
    }

    /// Each bond's stiffnesses, formed from its section.
    pub fn stiffness(&self) -> &[BeamStiffness] {
        &self.stiffness
    }

    /// Changes bond `b`'s section (densification: its modulus, radius or rest length)
    /// and the stiffnesses the kernels read.
    pub fn set_section(&mut self, b: usize, section: BeamSection) {
        self.sections[b] = section;
        self.stiffness[b] = BeamStiffness::of(&section);
    }

    /// Changes the sections `f` returns `Some` for (`f(b, current)`), in parallel,
    /// with their stiffnesses; returns how many changed. What a stage that
    /// densifies or softens bonds every step calls.
    pub fn update_sections(
        &mut self,
        f: impl Fn(usize, &BeamSection) -> Option<BeamSection> + Sync,
    ) -> usize {
        self.sections
            .par_chunks_mut(CHUNK)
            .zip(self.stiffness.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (sections, stiffness))| {
                let mut changed = 0;
                for (k, (s, k_s)) in sections.iter_mut().zip(stiffness).enumerate() {
                    if let Some(new) = f(c * CHUNK + k, s) {
                        *s = new;
                        *k_s = BeamStiffness::of(&new);
                        changed += 1;
                    }
                }
                changed
            })
            .sum()
    }

    /// Changes the sections of the listed bonds to what `f(b, current)` gives, and
    /// returns the change of their elastic energy at the state `positions`,
    /// `orientations` (J), summed in list order: what a stage that changes few
    /// bonds at a step calls (the others are not visited). New sections are formed
    /// in parallel and written after, so the result does not depend on the thread
    /// count.
    pub fn update_listed_at(
        &mut self,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        bonds: &[u32],
        f: impl Fn(usize, &BeamSection) -> BeamSection + Sync,
    ) -> f64 {
        let mut work = 0.0;
        for w in self.update_listed_each(positions, orientations, bonds, f) {
            work += w;
        }
        work
    }

    /// [`update_listed_at`](Self::update_listed_at), the change of each listed
    /// bond's energy returned in list order (not summed): for a decomposed run,
    /// whose ranks each sum the bonds they own and fold the sums in order.
    pub fn update_listed_each(
        &mut self,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        bonds: &[u32],
        f: impl Fn(usize, &BeamSection) -> BeamSection + Sync,
    ) -> Vec<f64> {
        let (pairs, frames, measure) = (&self.pairs, &self.frames, self.measure);
        let (sections, stiffness) = (&self.sections, &self.stiffness);
        let new: Vec<(BeamSection, BeamStiffness, f64)> = bonds
            .par_chunks(CHUNK)
            .flat_map_iter(|chunk| {
                chunk.iter().map(|&b| {
                    let b = b as usize;
                    let old = &sections[b];
                    let section = f(b, old);
                    let k = BeamStiffness::of(&section);
                    let work = section_work(
                        measure,
                        pairs[b],
                        &frames[b],
                        positions,
                        orientations,
                        (old, &stiffness[b]),
                        (&section, &k),
                    );
                    (section, k, work)
                })
            })
            .collect();
        bonds
            .iter()
            .zip(new)
            .map(|(&b, (section, k, w))| {
                self.sections[b as usize] = section;
                self.stiffness[b as usize] = k;
                w
            })
            .collect()
    }

    /// [`update_sections`](Self::update_sections), and the change of the changed
    /// beams' elastic energy at the state `positions`, `orientations` that the
    /// change made (J): the work a stage did on the beams.
    pub fn update_sections_at(
        &mut self,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        f: impl Fn(usize, &BeamSection) -> Option<BeamSection> + Sync,
    ) -> (usize, f64) {
        let (pairs, frames, measure) = (&self.pairs, &self.frames, self.measure);
        let work_of = |b: usize,
                       old: &BeamSection,
                       k_old: &BeamStiffness,
                       new: &BeamSection,
                       k_new: &BeamStiffness| {
            section_work(
                measure,
                pairs[b],
                &frames[b],
                positions,
                orientations,
                (old, k_old),
                (new, k_new),
            )
        };
        let parts: Vec<(usize, f64)> = self
            .sections
            .par_chunks_mut(CHUNK)
            .zip(self.stiffness.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (sections, stiffness))| {
                let (mut changed, mut work) = (0, 0.0);
                for (k, (s, k_s)) in sections.iter_mut().zip(stiffness).enumerate() {
                    let b = c * CHUNK + k;
                    if let Some(new) = f(b, s) {
                        let k_new = BeamStiffness::of(&new);
                        work += work_of(b, s, k_s, &new, &k_new);
                        (*s, *k_s) = (new, k_new);
                        changed += 1;
                    }
                }
                (changed, work)
            })
            .collect();
        parts.iter().fold((0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1))
    }

    /// Bond `b`'s elastic energy at the given state (J): the scalar kernel's strain,
    /// then [`BeamStiffness::energy`].
    pub fn bond_energy(
        &self,
        b: usize,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
    ) -> Result<f64, BondError> {
        one_energy(
            self.measure,
            self.pairs[b],
            &self.sections[b],
            &self.stiffness[b],
            &self.frames[b],
            positions,
            orientations,
        )
        .map_err(|e| locate(e, b, self.pairs[b][0], self.pairs[b][1]))
    }

    /// The elastic energy of all the beams (J, [`BeamStiffness::energy`]), by the
    /// block kernel (the scalar one for irregular bonds), summed in fixed chunks so
    /// that it does not depend on the thread count.
    pub fn elastic_energy(
        &self,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
    ) -> Result<f64, BondError> {
        self.elastic_energy_on(Isa::best(), positions, orientations)
    }

    /// [`elastic_energy`](Self::elastic_energy) with the block kernel for `isa`.
    pub fn elastic_energy_on(
        &self,
        isa: Isa,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
    ) -> Result<f64, BondError> {
        let isa = if isa.available() { isa } else { Isa::Portable };
        let parts: Vec<Result<f64, BondError>> = (0..self.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let first = c * CHUNK;
                let count = CHUNK.min(self.len() - first);
                lanes::energy(isa, self, positions, orientations, first, count)
            })
            .collect();
        parts.into_iter().sum()
    }

    /// Bond count.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether there are no bonds.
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
            .map(|(c, chunk)| lanes::loads(isa, self, positions, orientations, c * CHUNK, chunk))
            .collect();
        first_error(errors)
    }

    /// The loads of every bond summed on the elements, `forces[e]` and `torques[e]`
    /// overwritten: what [`compute`](Self::compute) then
    /// [`accumulate`](Self::accumulate) give, up to the order of the sums, in one pass
    /// over the bonds. `incidence` is this set's ([`incidence`](Self::incidence));
    /// `buffers` are kept between calls, and give every bond's force on end 1 when
    /// asked ([`LoadBuffers::bond_forces`]).
    ///
    /// Why: the loads of a block of bonds are summed on their elements while in L1,
    /// so the 72 bytes per bond of [`BeamLoads`] are neither written to memory nor
    /// read back. The bonds run in segments of about [`SEGMENT`] (bonds sorted by
    /// end 1, as `dem-geometry` makes them, cut at elements that are multiples of
    /// [`SEGMENT_ALIGN`]), each owning
    /// the elements its bonds have as end 1. A bond's end-1 loads go to its element
    /// at once, and so do its end-2 loads when end 2 is in the segment; the other
    /// far ends (16.5 % at 20 000 elements) are kept, 48 bytes each, and gathered
    /// afterwards. Each element's sum has a fixed order (the end-2 loads from its
    /// own segment and its end-1 loads in bond order, then the deferred end-2 loads
    /// in bond order), so results do not depend on the thread count. Unsorted bonds
    /// run as one segment.
    pub fn element_loads(
        &self,
        incidence: &Incidence,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        buffers: &mut LoadBuffers,
        forces: &mut [Vector3<f64>],
        torques: &mut [Vector3<f64>],
    ) -> Result<(), BondError> {
        self.element_loads_on(
            Isa::best(),
            incidence,
            positions,
            orientations,
            buffers,
            forces,
            torques,
        )
    }

    /// [`element_loads`](Self::element_loads) with the block kernel for `isa` (see
    /// [`compute_on`](Self::compute_on)).
    #[allow(clippy::too_many_arguments)]
    pub fn element_loads_on(
        &self,
        isa: Isa,
        incidence: &Incidence,
        positions: &[Vector3<f64>],
        orientations: &[UnitQuaternion<f64>],
        buffers: &mut LoadBuffers,
        forces: &mut [Vector3<f64>],
        torques: &mut [Vector3<f64>],
    ) -> Result<(), BondError> {
        let isa = if isa.available() { isa } else { Isa::Portable };
        let n = incidence.len();
        assert!(
            incidence.entries.len() == 2 * self.len() && forces.len() == n && torques.len() == n,
            "element_loads: incidence, forces and torques must be this set's and of one length"
        );
        let far = &mut buffers.deferred;
        far.resize(incidence.deferred.len(), EndLoads::default());
        let mut no_bond_forces: [Vector3<f64>; 0] = [];
        let bond_forces: &mut [Vector3<f64>] = match &mut buffers.bond_forces {
            Some(v) => {
                v.resize(self.len(), Vector3::zeros());
                v
            }
            None => &mut no_bond_forces,
        };
        // Disjoint pieces of the outputs, one per segment.
        let mut tasks = Vec::with_capacity(incidence.segments.len());
        let (mut f, mut t, mut l) = (&mut forces[..], &mut torques[..], &mut far[..]);
        let mut bf = bond_forces;
        for w in incidence.segments.windows(2) {
            let ((b0, e0, d0), (b1, e1, d1)) = (w[0], w[1]);
            let (fs, fr) = f.split_at_mut((e1 - e0) as usize);
            let (ts, tr) = t.split_at_mut((e1 - e0) as usize);
            let (ls, lr) = l.split_at_mut((d1 - d0) as usize);
            let (bs, br) = if bf.is_empty() {
                (&mut [][..], &mut [][..])
            } else {
                std::mem::take(&mut bf).split_at_mut((b1 - b0) as usize)
            };
            (f, t, l, bf) = (fr, tr, lr, br);
            tasks.push((b0 as usize, (b1 - b0) as usize, e0 as usize, fs, ts, ls, bs));
        }
        let want_energy = buffers.energy.is_some();
        let results: Vec<(Option<BondError>, f64)> = tasks
            .into_par_iter()
            .map(|(b0, nb, e0, f, t, l, bf)| {
                let out = lanes::Segment {
                    first_bond: b0,
                    bonds: nb,
                    first_element: e0,
                    forces: f,
                    torques: t,
                    deferred: l,
                    bond_forces: bf,
                    energy: want_energy,
                };
                lanes::fused(isa, self, positions, orientations, out)
            })
            .collect();
        if want_energy {
            // Segment by segment, in order: the same sum on any thread count.
            buffers.segment_energy.clear();
            buffers.segment_energy.extend(results.iter().map(|r| r.1));
            buffers.energy = Some(buffers.segment_energy.iter().sum());
        }
        first_error(results.into_iter().map(|r| r.0).collect())?;
        let far = &far[..];
        let receivers = &incidence.far_elements;
        forces
            .par_chunks_mut(CHUNK)
            .zip(torques.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, (f, t))| {
                // This chunk's receivers, a run of the ascending list.
                let (e0, e1) = ((c * CHUNK) as u32, (c * CHUNK + f.len()) as u32);
                let r0 = receivers.partition_point(|&e| e < e0);
                let r1 = receivers.partition_point(|&e| e < e1);
                for (r, &e) in (r0..r1).zip(&receivers[r0..r1]) {
                    let k = (e - e0) as usize;
                    let range =
                        incidence.far_start[r] as usize..incidence.far_start[r + 1] as usize;
                    let (mut fs, mut ts) = (Vector3::zeros(), Vector3::zeros());
                    for &d in &incidence.far_entries[range] {
                        let l = &far[d as usize];
                        fs -= l.f1;
                        ts += l.t2;
                    }
                    f[k] += fs;
                    t[k] += ts;
                }
            });
        Ok(())
    }

    /// Which bonds touch each of `n` elements, and the plan of the fused load pass
    /// over [`segment_bounds`](Self::segment_bounds).
    pub fn incidence(&self, n: usize) -> Incidence {
        self.incidence_planned(n, &self.segment_bounds(n))
            .expect("the set's own segments are a plan of it")
    }

    /// [`incidence`](Self::incidence) with the fused pass cut into the given
    /// segments: `(first bond, first element)` each, from `(0, 0)` to the totals
    /// `(bonds, n)`, both rising, every bond's end 1 among its segment's elements.
    /// What a rank of a decomposed run gives its bonds (`dem-decomp`): the serial
    /// segments of its own elements and one each side for its neighbours' bonds, so
    /// that its elements' sums are the serial ones.
    pub fn incidence_planned(
        &self,
        n: usize,
        bounds: &[(u32, u32)],
    ) -> Result<Incidence, BondError> {
        let bad = |detail: String| Err(BondError::Layout { detail });
        let (nb, n32) = (self.len() as u32, n as u32);
        if bounds.first() != Some(&(0, 0)) || bounds.last() != Some(&(nb, n32)) {
            return bad(format!(
                "a load-pass plan runs from (0, 0) to the totals ({nb}, {n32}); given {:?} to {:?}",
                bounds.first(),
                bounds.last()
            ));
        }
        if let Some(p) = self.pairs.iter().flatten().find(|&&e| e >= n32) {
            return bad(format!("a bond names element {p}, of {n}"));
        }
        for w in bounds.windows(2) {
            let ((b0, e0), (b1, e1)) = (w[0], w[1]);
            if b1 < b0 || e1 < e0 {
                return bad(format!(
                    "segment bounds must rise: ({b1}, {e1}) follows ({b0}, {e0})"
                ));
            }
            if let Some(b) = (b0..b1).find(|&b| !(e0..e1).contains(&self.pairs[b as usize][0])) {
                return bad(format!(
                    "bond {b} has end 1 {} outside its segment's elements {e0}..{e1}",
                    self.pairs[b as usize][0]
                ));
            }
        }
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
        // The deferred far ends: end 2 outside the segment of the bond.
        let mut segments = Vec::with_capacity(bounds.len());
        let mut deferred = Vec::new();
        for w in bounds.windows(2) {
            let ((b0, e0), (b1, e1)) = (w[0], w[1]);
            segments.push((b0, e0, deferred.len() as u32));
            deferred.extend((b0..b1).filter(|&b| {
                let j = self.pairs[b as usize][1];
                !(e0..e1).contains(&j)
            }));
        }
        let last = *bounds.last().expect("segments end with the totals");
        segments.push((last.0, last.1, deferred.len() as u32));
        let mut count = vec![0u32; n];
        for &b in &deferred {
            count[self.pairs[b as usize][1] as usize] += 1;
        }
        let far_elements: Vec<u32> = (0..n as u32).filter(|&e| count[e as usize] > 0).collect();
        let mut far_start = vec![0u32; far_elements.len() + 1];
        // Where each receiver's entries go, by element.
        let mut fill = vec![0u32; n];
        for (r, &e) in far_elements.iter().enumerate() {
            far_start[r + 1] = far_start[r] + count[e as usize];
            fill[e as usize] = far_start[r];
        }
        let mut far_entries = vec![0u32; deferred.len()];
        for (d, &b) in deferred.iter().enumerate() {
            let j = self.pairs[b as usize][1] as usize;
            far_entries[fill[j] as usize] = d as u32;
            fill[j] += 1;
        }
        Ok(Incidence {
            start,
            entries,
            far_elements,
            far_start,
            far_entries,
            deferred,
            segments,
        })
    }

    /// The segments of the fused pass (see [`Incidence`]) as `(first bond, first
    /// element)`, then the totals `(bonds, n)`: about [`SEGMENT`] bonds each,
    /// each starting at an element that is a multiple of [`SEGMENT_ALIGN`] and
    /// holding every bond whose end 1 is among its elements; one segment when the
    /// bonds are not sorted by end 1. Each element's load sum has its order fixed
    /// by them, so a decomposition that cuts only at their first elements keeps the
    /// serial sums, and its cuts fall on the integrator's tiles.
    pub fn segment_bounds(&self, n: usize) -> Vec<(u32, u32)> {
        let (nb, n32) = (self.len() as u32, n as u32);
        let sorted = self.pairs.windows(2).all(|w| w[0][0] <= w[1][0]);
        let mut segments = vec![(0, 0)];
        if sorted {
            let mut b = SEGMENT;
            while b < self.len() {
                // The first aligned element after bond b - 1's end 1, and the
                // first bond whose end 1 reaches it.
                let e = (self.pairs[b - 1][0] + 1).next_multiple_of(SEGMENT_ALIGN);
                let cut = self.pairs.partition_point(|p| p[0] < e);
                if cut >= self.len() {
                    break;
                }
                segments.push((cut as u32, e));
                b = cut + SEGMENT;
            }
        }
        segments.push((nb, n32));
        segments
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

/// One beam's elastic energy at the given state.
fn one_energy(
    measure: RotationMeasure,
    [i, j]: [u32; 2],
    section: &BeamSection,
    stiffness: &BeamStiffness,
    frames: &EndFrames,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
) -> Result<f64, BondError> {
    let (i, j) = (i as usize, j as usize);
    crate::beam::strain_with(
        measure,
        section,
        frames,
        &positions[i],
        &orientations[i],
        &positions[j],
        &orientations[j],
    )
    .map(|st| stiffness.energy(&st))
}

/// The change of a beam's elastic energy when its section goes from `old` to `new`
/// at the given state (J; 0 for coincident ends). One strain serves both energies:
/// a section changes only the rest length the strain reads (`dl`), and the
/// stiffnesses.
fn section_work(
    measure: RotationMeasure,
    [i, j]: [u32; 2],
    frames: &EndFrames,
    positions: &[Vector3<f64>],
    orientations: &[UnitQuaternion<f64>],
    (old, k_old): (&BeamSection, &BeamStiffness),
    (new, k_new): (&BeamSection, &BeamStiffness),
) -> f64 {
    let (i, j) = (i as usize, j as usize);
    crate::beam::strain_with(
        measure,
        old,
        frames,
        &positions[i],
        &orientations[i],
        &positions[j],
        &orientations[j],
    )
    .map_or(0.0, |mut st| {
        let before = k_old.energy(&st);
        st.dl = st.length - new.rest_length;
        k_new.energy(&st) - before
    })
}

/// The error of the first chunk that failed, if any.
fn first_error(errors: Vec<Option<BondError>>) -> Result<(), BondError> {
    match errors.into_iter().flatten().next() {
        Some(e) => Err(e),
        None => Ok(()),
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
