//! Linear static equilibrium of the beam network: `K u = f`, solved directly.
//!
//! Each element has six degrees of freedom (three translations, three small
//! rotations, world axes); each beam adds its 12 x 12 stiffness at rest
//! ([`dem_bonds::linear_stiffness`]: Eq. 1-4 linearised) to the global `K`. Some
//! degrees of freedom are *prescribed* (supports, imposed displacements), the others
//! carry applied forces; the free block `K_ff` is factorised by faer's sparse
//! Cholesky (`L L^T` after a fill-reducing AMD ordering).
//!
//! Why a direct solve: for the linear elastic tests of calibration it gives the
//! static answer exactly, where an explicit run approaches it by damped relaxation
//! over many thousands of steps. The symbolic factorisation depends only on which
//! elements are bonded and which degrees of freedom are prescribed, so it is done once
//! in [`Statics::new`]; [`Statics::solve`] then takes new beam sections (a sweep of
//! `r_tilde`, say), new prescribed values and new forces, and refactorises values only
//! (several such solves may run in parallel).
//!
//! What the prescribed degrees of freedom must do: every connected part of the beam
//! network moves rigidly in six ways at no cost, and `K_ff` is singular unless the
//! prescribed degrees of freedom of each part hold all six. [`Statics::new`] checks
//! this before factorising, and names the part and the motion left free, rather than
//! let a round-off pivot give a huge, meaningless answer.
//!
//! The factorisation runs on one thread (`Par::Seq`), so that an answer does not
//! depend on the thread count.

use dem_bonds::{BeamStiffness, linear_stiffness};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use nalgebra::{Matrix6, SMatrix, Vector3, Vector6};

/// Degrees of freedom per element: translations x, y, z, then rotations x, y, z.
pub const DOFS: usize = 6;

/// One degree of freedom of one element.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Dof {
    /// The element.
    pub element: u32,
    /// 0, 1, 2: translation along x, y, z; 3, 4, 5: rotation about x, y, z.
    pub axis: u8,
}

impl Dof {
    /// Translation of `element` along axis `k` (0, 1, 2).
    pub fn translation(element: u32, k: usize) -> Dof {
        debug_assert!(k < 3);
        Dof {
            element,
            axis: k as u8,
        }
    }

    /// Rotation of `element` about axis `k` (0, 1, 2).
    pub fn rotation(element: u32, k: usize) -> Dof {
        debug_assert!(k < 3);
        Dof {
            element,
            axis: 3 + k as u8,
        }
    }

    fn global(self) -> usize {
        DOFS * self.element as usize + self.axis as usize
    }
}

/// Six translations that hold a sample's rigid motions and nothing more
/// (statically determinate): all three of the element farthest from the origin,
/// the two across the line to the element farthest from it, and the one across the
/// plane of a third. Under a self-equilibrated load (a pressure, a uniform
/// expansion) they react nothing, so the answer is the free body's.
pub fn determinate_supports(x: &[Vector3<f64>]) -> Vec<Dof> {
    let far = |from: Vector3<f64>| {
        (0..x.len())
            .max_by(|&a, &b| (x[a] - from).norm().total_cmp(&(x[b] - from).norm()))
            .unwrap()
    };
    let a = far(Vector3::zeros());
    let b = far(x[a]);
    let mid = (x[a] + x[b]) / 2.0;
    let c = far(mid);
    let mut dofs: Vec<Dof> = (0..3).map(|k| Dof::translation(a as u32, k)).collect();
    // b holds the two directions across the line a-b (any two axes not along it);
    // c the remaining rotation about that line.
    let d = (x[b] - x[a]).normalize();
    let along = (0..3)
        .max_by(|&p, &q| d[p].abs().total_cmp(&d[q].abs()))
        .unwrap();
    dofs.extend(
        (0..3)
            .filter(|&k| k != along)
            .map(|k| Dof::translation(b as u32, k)),
    );
    let e = (x[c] - mid).cross(&d);
    let across = (0..3)
        .max_by(|&p, &q| e[p].abs().total_cmp(&e[q].abs()))
        .unwrap();
    dofs.push(Dof::translation(c as u32, across));
    dofs
}

/// What a static problem can refuse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StaticError {
    /// A prescribed degree of freedom names an element the sample does not have, or an
    /// axis outside 0..6, or appears twice.
    #[error("prescribed degree of freedom {dof:?}: {why}")]
    BadDof {
        /// The offending entry.
        dof: Dof,
        /// What is wrong with it.
        why: String,
    },
    /// A part of the beam network is free to move rigidly.
    #[error(
        "the part of the beam network holding element {element} ({size} elements) is free to move: {motion} is not held by any prescribed degree of freedom (hold at least three translations of one element, two of a second and one of a third, not in line)"
    )]
    RigidMode {
        /// The smallest element of the part.
        element: u32,
        /// Elements in the part.
        size: usize,
        /// The motion left free, in words.
        motion: String,
    },
    /// Inputs of the wrong length or not finite.
    #[error("{what}: {why}")]
    Input {
        /// Which input.
        what: &'static str,
        /// What is wrong.
        why: String,
    },
    /// A bond whose ends coincide (no direction) or whose stiffness is not positive.
    #[error("bond {bond} (elements {i}, {j}): {why}")]
    Bond {
        /// Which bond.
        bond: usize,
        /// Its ends.
        i: u32,
        /// Its ends.
        j: u32,
        /// What is wrong.
        why: String,
    },
    /// The factorisation failed (the network is held, so only ill-conditioning can
    /// cause this: stiffnesses over many orders of magnitude).
    #[error("the stiffness matrix could not be factorised: {0}")]
    Factorisation(String),
}

/// The static answer.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticSolution {
    /// Displacement of each element (m).
    pub displacement: Vec<Vector3<f64>>,
    /// Small rotation of each element (rad, rotation vector).
    pub rotation: Vec<Vector3<f64>>,
    /// The reaction at each prescribed degree of freedom, in the order given to
    /// [`Statics::new`]: the load (N or N m) the support exerts on the element.
    pub reaction: Vec<f64>,
    /// `|K u - f|` over the free degrees of freedom, relative to `|f|` plus the
    /// loads the prescribed displacements cause: the solve's own check.
    pub residual: f64,
}

/// A factorisable static problem: the sample's bonds, which degrees of freedom are
/// prescribed, and the symbolic Cholesky factorisation of the free block.
pub struct Statics {
    n: usize,
    pairs: Vec<[u32; 2]>,
    directions: Vec<Vector3<f64>>,
    prescribed: Vec<Dof>,
    /// Per global degree of freedom: its index among the free ones, or `NONE`.
    free: Vec<u32>,
    /// Per global degree of freedom: its index among the prescribed ones, or `NONE`.
    held: Vec<u32>,
    /// Lower triangle of `K_ff`, compressed by columns.
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    /// Per element `e`: the elements `f > e` bonded to it, sorted (CSR).
    neighbour_ptr: Vec<u32>,
    neighbours: Vec<u32>,
    /// Parallel to `neighbours`: free degrees of freedom of the neighbours before it.
    neighbour_offset: Vec<u32>,
    symbolic: SymbolicCholesky<u32>,
}

const NONE: u32 = u32::MAX;

impl Statics {
    /// The problem of elements at `positions` joined by beams `pairs` (the rest
    /// state), with the degrees of freedom `prescribed` held. Checks the inputs and
    /// that every part of the network is held against its six rigid motions, then
    /// analyses the sparsity of `K_ff` (ordering and symbolic factorisation).
    // Long: one numerical pass: the free/prescribed split, the pattern of K_ff and its symbolic factorisation, sharing the index maps.
    pub fn new(
        positions: &[Vector3<f64>],
        pairs: &[[u32; 2]],
        prescribed: &[Dof],
    ) -> Result<Statics, StaticError> {
        let n = positions.len();
        if n == 0 || n.saturating_mul(DOFS) >= NONE as usize {
            return Err(StaticError::Input {
                what: "elements",
                why: format!(
                    "{n}: a static problem needs 1 to {} elements",
                    NONE as usize / DOFS - 1
                ),
            });
        }
        if let Some(i) = positions
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(StaticError::Input {
                what: "positions",
                why: format!("element {i} is not at a finite position"),
            });
        }
        let mut directions = Vec::with_capacity(pairs.len());
        for (b, &[i, j]) in pairs.iter().enumerate() {
            let bad = |why: String| StaticError::Bond { bond: b, i, j, why };
            if i as usize >= n || j as usize >= n || i == j {
                return Err(bad(format!(
                    "ends must be two different elements of 0..{n}"
                )));
            }
            let d = positions[j as usize] - positions[i as usize];
            let len = d.norm();
            if len.is_nan() || len <= 0.0 {
                return Err(bad("the ends coincide: the beam has no direction".into()));
            }
            directions.push(d / len);
        }
        let mut held = vec![NONE; DOFS * n];
        for (k, &dof) in prescribed.iter().enumerate() {
            let why = if dof.element as usize >= n {
                Some(format!("the sample has elements 0..{n}"))
            } else if dof.axis as usize >= DOFS {
                Some("axes are 0..6 (translations x, y, z, then rotations)".to_string())
            } else if held[dof.global()] != NONE {
                Some("it is prescribed twice".to_string())
            } else {
                None
            };
            if let Some(why) = why {
                return Err(StaticError::BadDof { dof, why });
            }
            held[dof.global()] = k as u32;
        }
        check_rigid_modes(positions, pairs, &held)?;
        let mut free = vec![NONE; DOFS * n];
        let mut nf = 0u32;
        for g in 0..DOFS * n {
            if held[g] == NONE {
                free[g] = nf;
                nf += 1;
            }
        }
        // Neighbours above each element (the lower triangle by element blocks).
        let mut count = vec![0u32; n + 1];
        for &[i, j] in pairs {
            count[i.min(j) as usize + 1] += 1;
        }
        for e in 0..n {
            count[e + 1] += count[e];
        }
        let mut neighbours = vec![0u32; pairs.len()];
        let mut fill = count.clone();
        for &[i, j] in pairs {
            let lo = i.min(j) as usize;
            neighbours[fill[lo] as usize] = i.max(j);
            fill[lo] += 1;
        }
        let mut neighbour_ptr = vec![0u32; n + 1];
        let mut kept = 0usize;
        for e in 0..n {
            let (a, b) = (count[e] as usize, count[e + 1] as usize);
            let mut list: Vec<u32> = neighbours[a..b].to_vec();
            list.sort_unstable();
            list.dedup();
            for f in list {
                neighbours[kept] = f;
                kept += 1;
            }
            neighbour_ptr[e + 1] = kept as u32;
        }
        neighbours.truncate(kept);
        let free_of = |f: u32| {
            free[DOFS * f as usize..DOFS * f as usize + DOFS]
                .iter()
                .filter(|&&r| r != NONE)
                .count() as u32
        };
        let mut neighbour_offset = vec![0u32; kept];
        for e in 0..n {
            let mut sum = 0;
            for k in neighbour_ptr[e] as usize..neighbour_ptr[e + 1] as usize {
                neighbour_offset[k] = sum;
                sum += free_of(neighbours[k]);
            }
        }
        // The pattern: column (e, a) holds rows (e, b >= a), then each (f, b) with f a
        // neighbour above e, free rows only, ascending (free indices follow global ones).
        let mut col_ptr = Vec::with_capacity(nf as usize + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0u32);
        for e in 0..n {
            for a in 0..DOFS {
                if free[DOFS * e + a] == NONE {
                    continue;
                }
                for b in a..DOFS {
                    let r = free[DOFS * e + b];
                    if r != NONE {
                        row_idx.push(r);
                    }
                }
                for &f in &neighbours[neighbour_ptr[e] as usize..neighbour_ptr[e + 1] as usize] {
                    for b in 0..DOFS {
                        let r = free[DOFS * f as usize + b];
                        if r != NONE {
                            row_idx.push(r);
                        }
                    }
                }
                if row_idx.len() >= NONE as usize {
                    return Err(StaticError::Input {
                        what: "bonds",
                        why: "the stiffness matrix has more than 2^32 entries".into(),
                    });
                }
                col_ptr.push(row_idx.len() as u32);
            }
        }
        let nf = nf as usize;
        let pattern = SymbolicSparseColMatRef::new_checked(nf, nf, &col_ptr, None, &row_idx);
        let symbolic = factorize_symbolic_cholesky(
            pattern,
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| StaticError::Factorisation(format!("{e:?}")))?;
        Ok(Statics {
            n,
            pairs: pairs.to_vec(),
            directions,
            prescribed: prescribed.to_vec(),
            free,
            held,
            col_ptr,
            row_idx,
            neighbour_ptr,
            neighbours,
            neighbour_offset,
            symbolic,
        })
    }

    /// Element count.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no elements (never: [`new`](Self::new) refuses it).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Free degrees of freedom (the size of the factorised system).
    pub fn free_dofs(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// Entries of the factor `L`: what each solve stores (8 bytes each) and costs.
    pub fn factor_entries(&self) -> usize {
        self.symbolic.len_val()
    }

    /// The prescribed degrees of freedom, in order.
    pub fn prescribed(&self) -> &[Dof] {
        &self.prescribed
    }

    /// Free degrees of freedom of element `e` below axis `k`.
    fn rank(&self, e: usize, k: usize) -> usize {
        self.free[DOFS * e..DOFS * e + k]
            .iter()
            .filter(|&&f| f != NONE)
            .count()
    }

    /// Where the entries of rows of element `f` in the column of `(e, a)`, `f >= e`,
    /// begin in `row_idx` (for `f = e`, the row of axis `a` itself).
    fn block_start(&self, e: usize, a: usize, f: usize) -> usize {
        let start = self.col_ptr[self.free[DOFS * e + a] as usize] as usize;
        if f == e {
            return start;
        }
        let diagonal = self.rank(e, DOFS) - self.rank(e, a);
        let (lo, hi) = (
            self.neighbour_ptr[e] as usize,
            self.neighbour_ptr[e + 1] as usize,
        );
        let k = self.neighbours[lo..hi]
            .binary_search(&(f as u32))
            .expect("f is bonded to e");
        start + diagonal + self.neighbour_offset[lo + k] as usize
    }

    /// Solves `K u = f` with beams of stiffness `stiffness` (one per bond, in the
    /// order of `pairs`), the prescribed degrees of freedom at `values` (m or rad,
    /// in the order of `prescribed`) and the forces and torques `forces` (N, N m:
    /// `DOFS` per element, those on prescribed degrees of freedom ignored).
    ///
    /// Takes `&self`: solves of one problem with other values can run on several
    /// threads at once, each with its own factor.
    // Long: one numerical pass: the numeric factorisation, the solve, the reactions and their balance checks, sharing the factor's buffers.
    pub fn solve(
        &self,
        stiffness: &[BeamStiffness],
        values: &[f64],
        forces: &[f64],
    ) -> Result<StaticSolution, StaticError> {
        let input = |what, why: String| Err(StaticError::Input { what, why });
        if stiffness.len() != self.pairs.len() {
            return input(
                "stiffness",
                format!("{} given for {} bonds", stiffness.len(), self.pairs.len()),
            );
        }
        if values.len() != self.prescribed.len() {
            return input(
                "values",
                format!(
                    "{} given for {} prescribed degrees of freedom",
                    values.len(),
                    self.prescribed.len()
                ),
            );
        }
        if forces.len() != DOFS * self.n {
            return input(
                "forces",
                format!(
                    "{} given for {} degrees of freedom",
                    forces.len(),
                    DOFS * self.n
                ),
            );
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return input("values", format!("entry {k} is not finite"));
        }
        if let Some(k) = forces.iter().position(|v| !v.is_finite()) {
            return input("forces", format!("entry {k} is not finite"));
        }
        for (b, s) in stiffness.iter().enumerate() {
            let ok = [s.rest_length, s.axial, s.bending, s.torsion]
                .iter()
                .all(|v| v.is_finite() && *v > 0.0);
            if !ok {
                let [i, j] = self.pairs[b];
                return Err(StaticError::Bond {
                    bond: b,
                    i,
                    j,
                    why: format!("stiffnesses must be finite and positive, got {s:?}"),
                });
            }
        }
        let nf = self.free_dofs();
        let mut kff = vec![0.0; self.row_idx.len()];
        let mut rhs: Vec<f64> = vec![0.0; nf];
        for g in 0..DOFS * self.n {
            if self.free[g] != NONE {
                rhs[self.free[g] as usize] = forces[g];
            }
        }
        let mut load_scale = norm(&rhs);
        let mut held_load = vec![0.0; nf];
        for (b, &[i, j]) in self.pairs.iter().enumerate() {
            let km = linear_stiffness(&stiffness[b], &self.directions[b]);
            let ends = [i as usize, j as usize];
            for c in 0..12 {
                let (ec, ac) = (ends[c / 6], c % 6);
                let gc = DOFS * ec + ac;
                if self.held[gc] != NONE {
                    // A prescribed displacement loads the free rows: f_f -= K_fp u_p.
                    let value = values[self.held[gc] as usize];
                    for r in 0..12 {
                        let fr = self.free[DOFS * ends[r / 6] + r % 6];
                        if fr != NONE {
                            held_load[fr as usize] -= km[(r, c)] * value;
                        }
                    }
                    continue;
                }
                // The rows of this column at or below the diagonal: element ec's own
                // from axis ac on, and the other end's when it is above ec.
                for &er in &ends {
                    if er < ec {
                        continue;
                    }
                    let first = if er == ec { ac } else { 0 };
                    let start = self.block_start(ec, ac, er);
                    let mut at = start;
                    for ar in first..DOFS {
                        if self.free[DOFS * er + ar] == NONE {
                            continue;
                        }
                        let r = if er == ends[0] { ar } else { 6 + ar };
                        kff[at] += km[(r, c)];
                        at += 1;
                    }
                }
            }
        }
        load_scale += norm(&held_load);
        for (r, h) in rhs.iter_mut().zip(&held_load) {
            *r += h;
        }
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(nf, nf, &self.col_ptr, None, &self.row_idx),
            &kff,
        );
        let par = Par::Seq;
        let mut mem = MemBuffer::new(
            self.symbolic
                .factorize_numeric_llt_scratch::<f64>(par, Default::default())
                .or(self.symbolic.solve_in_place_scratch::<f64>(1, par)),
        );
        let mut factor = vec![0.0; self.symbolic.len_val()];
        let llt = self
            .symbolic
            .factorize_numeric_llt(
                &mut factor,
                a,
                Side::Lower,
                LltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| StaticError::Factorisation(format!("{e:?}")))?;
        let mut u_free = rhs.clone();
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut u_free, nf, 1),
            par,
            MemStack::new(&mut mem),
        );
        let mut u = vec![0.0; DOFS * self.n];
        for g in 0..DOFS * self.n {
            u[g] = if self.free[g] != NONE {
                u_free[self.free[g] as usize]
            } else {
                values[self.held[g] as usize]
            };
        }
        // K u, bond by bond: reactions on the held degrees of freedom, the residual
        // on the free ones.
        let mut ku = vec![0.0; DOFS * self.n];
        for (b, &[i, j]) in self.pairs.iter().enumerate() {
            let km: SMatrix<f64, 12, 12> = linear_stiffness(&stiffness[b], &self.directions[b]);
            let (i, j) = (i as usize, j as usize);
            let mut d = SMatrix::<f64, 12, 1>::zeros();
            d.fixed_rows_mut::<6>(0)
                .copy_from_slice(&u[DOFS * i..DOFS * i + 6]);
            d.fixed_rows_mut::<6>(6)
                .copy_from_slice(&u[DOFS * j..DOFS * j + 6]);
            let y = km * d;
            for k in 0..6 {
                ku[DOFS * i + k] += y[k];
                ku[DOFS * j + k] += y[6 + k];
            }
        }
        let mut residual = 0.0;
        for g in 0..DOFS * self.n {
            if self.free[g] != NONE {
                residual += (ku[g] - forces[g]).powi(2);
            }
        }
        let residual = residual.sqrt() / load_scale.max(f64::MIN_POSITIVE);
        let reaction = self
            .prescribed
            .iter()
            .map(|d| ku[d.global()] - forces[d.global()])
            .collect();
        let pick = |off: usize| {
            (0..self.n)
                .map(|e| Vector3::from_column_slice(&u[DOFS * e + off..DOFS * e + off + 3]))
                .collect()
        };
        Ok(StaticSolution {
            displacement: pick(0),
            rotation: pick(3),
            reaction,
            residual,
        })
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Every connected part of the network must have its six rigid motions held: the
/// prescribed degrees of freedom of the part, applied to the rigid motions
/// `u = v + omega x (p - c)`, `w = omega`, must have rank six.
// Long: one numerical check: the rigid modes of each connected part against the prescribed dofs.
fn check_rigid_modes(
    positions: &[Vector3<f64>],
    pairs: &[[u32; 2]],
    held: &[u32],
) -> Result<(), StaticError> {
    let n = positions.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    for &[i, j] in pairs {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        if a != b {
            parent[a.max(b) as usize] = a.min(b);
        }
    }
    // Per part: its smallest element, size, centre and extent, then the Gram matrix
    // of the rigid motions restricted to the held degrees of freedom.
    let roots: Vec<u32> = (0..n as u32).map(|i| root(&mut parent, i)).collect();
    let mut size = vec![0usize; n];
    let mut centre = vec![Vector3::zeros(); n];
    for i in 0..n {
        size[roots[i] as usize] += 1;
        centre[roots[i] as usize] += positions[i];
    }
    let mut extent = vec![0.0f64; n];
    for i in 0..n {
        let r = roots[i] as usize;
        let c = centre[r] / size[r] as f64;
        extent[r] = extent[r].max((positions[i] - c).norm());
    }
    let mut gram: Vec<Matrix6<f64>> = Vec::new();
    let mut slot = vec![NONE; n];
    let mut parts = Vec::new();
    for i in 0..n {
        if roots[i] as usize == i {
            slot[i] = gram.len() as u32;
            gram.push(Matrix6::zeros());
            parts.push(i);
        }
    }
    for i in 0..n {
        let r = roots[i] as usize;
        let c = centre[r] / size[r] as f64;
        // Rotations scaled by the part's extent, so that both kinds weigh alike.
        let scale = if extent[r] > 0.0 { extent[r] } else { 1.0 };
        let x = (positions[i] - c) / scale;
        for a in 0..DOFS {
            if held[DOFS * i + a] == NONE {
                continue;
            }
            // The held component of the rigid motion, as a row over (v, omega scale).
            let mut row = Vector6::zeros();
            if a < 3 {
                row[a] = 1.0;
                // (omega x x)_a = sum_b omega_b (e_b x x)_a.
                for b in 0..3 {
                    let mut e = Vector3::zeros();
                    e[b] = 1.0;
                    row[3 + b] = e.cross(&x)[a];
                }
            } else {
                row[a] = 1.0;
            }
            gram[slot[r] as usize] += row * row.transpose();
        }
    }
    for (k, &r) in parts.iter().enumerate() {
        let eig = gram[k].symmetric_eigen();
        let (mut lo, mut at) = (f64::INFINITY, 0);
        for (m, &v) in eig.eigenvalues.iter().enumerate() {
            if v < lo {
                lo = v;
                at = m;
            }
        }
        // Well held parts have eigenvalues of order one (rows are unit-scaled); a
        // free motion gives zero up to round-off.
        if lo < 1e-9 {
            let mode = eig.eigenvectors.column(at);
            let (v, w) = (mode.fixed_rows::<3>(0), mode.fixed_rows::<3>(3));
            let motion = if w.norm() >= v.norm() {
                let axis = w.normalize();
                format!(
                    "a rotation about ({:.2}, {:.2}, {:.2})",
                    axis[0], axis[1], axis[2]
                )
            } else {
                let axis = v.normalize();
                format!(
                    "a translation along ({:.2}, {:.2}, {:.2})",
                    axis[0], axis[1], axis[2]
                )
            };
            return Err(StaticError::RigidMode {
                element: r as u32,
                size: size[r],
                motion,
            });
        }
    }
    Ok(())
}
