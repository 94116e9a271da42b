//! The pressure Poisson equation (the paper's eq. 8) and its solution.
//!
//! The Laplacian (eq. 6) over fluid and wall neighbours within `re_lap` is negated into a
//! symmetric positive-definite matrix,
//!
//! $$ A_{ii} = c \sum_{j} w_{ij}, \qquad A_{ij} = -c\, w_{ij}, \qquad c = \frac{2d}{\lambda n^0}, $$
//!
//! with one row per unknown (a fluid or wall particle that is not on the free surface).
//! Free-surface particles are Dirichlet rows, `p = 0`: they add to the diagonal of their
//! neighbours and vanish from the system. Dummies take no part. The matrix is a faer
//! compressed-row matrix (built row by row; equal to faer's triplet assembly, which a test
//! checks) and solved by faer's preconditioned conjugate
//! gradient over a row-parallel matrix-vector product; faer's sparse Cholesky is the exact
//! reference ([`solve_direct`]).

use crate::ichol::sparse_dot;
use crate::kernel::weight_sq;
use crate::operators::Neighbourhood;
use crate::params::{CgImplementation, Preconditioner, PressureSolver, SingularClusterPolicy};
use crate::particles::ParticleKind;
use crate::{Vec2, DIM};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::matrix_free::conjugate_gradient::{
    conjugate_gradient, conjugate_gradient_scratch, CgError, CgParams,
};
use faer::matrix_free::{InitialGuessStatus, LinOp, Precond};
use faer::sparse::{SparseRowMat, SymbolicSparseRowMat};
use faer::{MatMut, MatRef, Par};
use rayon::prelude::*;

/// Marks a particle that is not an unknown of the system.
pub const NOT_UNKNOWN: u32 = u32::MAX;

/// Why the pressure could not be solved.
#[derive(Clone, Debug, PartialEq)]
pub enum PressureError {
    /// A connected cluster of unknowns touches no free surface, so its pressure is only
    /// defined up to a constant and the matrix is singular.
    SingularCluster {
        /// Number of particles in the cluster.
        particles: usize,
        /// Lowest particle index in the cluster.
        first_particle: usize,
        /// That particle's position.
        position: Vec2,
    },
    /// The conjugate gradient did not reach the tolerance.
    NoConvergence {
        /// Iterations run.
        iterations: usize,
        /// Relative residual reached.
        relative_residual: f64,
    },
    /// The matrix or the preconditioner was found not to be positive definite.
    NotPositiveDefinite,
    /// The right-hand side holds a NaN or an infinity.
    NonFiniteSource {
        /// The particle whose source term is not finite.
        particle: usize,
    },
}

impl std::fmt::Display for PressureError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PressureError::SingularCluster {
                particles,
                first_particle,
                position,
            } => write!(
                f,
                "singular pressure equation: a cluster of {particles} particles (first: particle \
                 {first_particle} at ({:.4}, {:.4}) m) touches no free surface",
                position.x, position.y
            ),
            PressureError::NoConvergence {
                iterations,
                relative_residual,
            } => write!(
                f,
                "conjugate gradient did not converge: relative residual {relative_residual:.3e} \
                 after {iterations} iterations"
            ),
            PressureError::NotPositiveDefinite => {
                write!(
                    f,
                    "pressure matrix or preconditioner is not positive definite"
                )
            }
            PressureError::NonFiniteSource { particle } => {
                write!(f, "pressure source of particle {particle} is not finite")
            }
        }
    }
}

impl std::error::Error for PressureError {}

/// The assembled system `A p = b` and the map between particles and unknowns.
#[derive(Clone, Debug)]
pub struct PressureSystem {
    /// Row of each particle, or [`NOT_UNKNOWN`].
    pub row_of: Vec<u32>,
    /// Particle of each row.
    pub particle_of: Vec<u32>,
    /// The matrix, symmetric positive definite, rows with sorted columns.
    pub matrix: SparseRowMat<usize, f64>,
    /// Right-hand side (the negated source).
    pub rhs: Vec<f64>,
    /// Number of particles pinned to zero by [`SingularClusterPolicy::PinFirstParticle`].
    pub pinned: usize,
    /// Number of particles of small stranded clusters set to `p = 0` as free surface by
    /// [`SingularClusterPolicy::FreeSurface`].
    pub released: usize,
    /// Largest `|a_ij - a_ji|` before symmetrisation, over the largest diagonal entry
    /// (zero without ghosts, and for ghosts of walls meeting at right angles).
    pub asymmetry: f64,
}

/// How ghost particles (indices `first..`) map to the fluid particles they mirror.
#[derive(Clone, Copy, Debug, Default)]
pub struct GhostMap<'a> {
    /// Index of the first ghost in the particle arrays.
    pub first: usize,
    /// Source particle of each ghost.
    pub source: &'a [u32],
    /// `p_ghost - p_source` of each ghost.
    pub offset: &'a [f64],
}

/// Statistics of one solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Number of unknowns.
    pub unknowns: usize,
    /// Conjugate-gradient iterations.
    pub iterations: usize,
    /// Final relative residual.
    pub relative_residual: f64,
    /// Particles of small stranded clusters solved as free surface
    /// ([`SingularClusterPolicy::FreeSurface`]).
    pub released: usize,
}

/// Buffers that the assembly and the solve keep from one step to the next: the matrix's
/// arrays (given back by [`Workspace::recycle`]), the IC(0) factor, the conjugate
/// gradient's vectors. Reusing them spares the page faults of fresh allocations, which
/// on this machine cost about as much as the arithmetic they hold (docs/performance.md).
/// A default workspace is empty; results never depend on what it held.
#[derive(Debug, Default)]
pub struct Workspace {
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    ic: Option<crate::ichol::IncompleteCholesky>,
    col32: Vec<u32>,
    vectors: [Vec<f64>; 6],
    /// The second set of matrix arrays that mirror-wall systems alternate with (the
    /// assembled rows and their symmetrised copy).
    symmetric: (Vec<usize>, Vec<usize>, Vec<f64>),
}

/// A clone starts empty: the buffers are a cache, not state.
impl Clone for Workspace {
    fn clone(&self) -> Workspace {
        Workspace::default()
    }
}

impl Workspace {
    /// Takes back a system's matrix arrays for the next assembly.
    pub fn recycle(&mut self, system: PressureSystem) {
        let (symbolic, val) = system.matrix.into_parts();
        let (_, _, row_ptr, _, col) = symbolic.into_parts();
        (self.row_ptr, self.col, self.val) = (row_ptr, col, val);
    }
}

/// Assembles the pressure equation at the current positions. `dirichlet[i]` marks the
/// free-surface particles; `source[i]` is the right-hand side of eq. 8 (the Laplacian of
/// the pressure), so `b = -source`. A ghost is no unknown: its coupling
/// `c w (p_i - p_source - offset)` adds to the coefficient of its source particle, and its
/// offset to the right-hand side.
/// The arrays come from `workspace` (a default one is empty; the results do not depend
/// on it).
#[allow(clippy::too_many_arguments)]
pub fn assemble(
    hood: Neighbourhood,
    ghosts: GhostMap,
    dirichlet: &[bool],
    source: &[f64],
    re: f64,
    n0: f64,
    lambda: f64,
    policy: SingularClusterPolicy,
    workspace: &mut Workspace,
) -> Result<PressureSystem, PressureError> {
    let n = hood.position.len();
    let mut is_unknown: Vec<bool> = (0..n).map(|i| hood.is_target(i) && !dirichlet[i]).collect();
    let (mut pinned, mut released) = (0, 0);
    loop {
        let (system, anchored) = assemble_unknowns(
            hood,
            ghosts,
            &is_unknown,
            source,
            (re, n0, lambda),
            workspace,
        )?;
        // Clusters of unknowns that reach no Dirichlet particle make the matrix singular.
        let stranded = stranded_clusters(&system, &anchored);
        if stranded.is_empty() {
            return Ok(PressureSystem {
                pinned,
                released,
                ..system
            });
        }
        workspace.recycle(system);
        let error = |cluster: &[usize]| PressureError::SingularCluster {
            particles: cluster.len(),
            first_particle: cluster[0],
            position: hood.position[cluster[0]],
        };
        match policy {
            SingularClusterPolicy::Error => return Err(error(&stranded[0])),
            SingularClusterPolicy::PinFirstParticle => {
                for cluster in &stranded {
                    is_unknown[cluster[0]] = false;
                    pinned += 1;
                }
            }
            SingularClusterPolicy::FreeSurface { max_particles } => {
                if let Some(big) = stranded.iter().find(|c| c.len() > max_particles) {
                    return Err(error(big));
                }
                for cluster in &stranded {
                    for &i in cluster {
                        is_unknown[i] = false;
                        released += 1;
                    }
                }
            }
        }
    }
}

/// Rows per block of the assembly.
const ROW_BLOCK: usize = 1024;

/// Consecutive assembled rows: their lengths, sorted columns and values, whether each
/// couples to a Dirichlet particle, and each row's ghost offset term.
#[derive(Default)]
struct RowBlock {
    len: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
    anchored: Vec<bool>,
    extra: Vec<f64>,
    /// Whether the row has a ghost coupling (only such rows can be asymmetric).
    ghosted: Vec<bool>,
}

/// Assembles the rows of the given unknowns; also returns, per row, whether the row
/// couples to a Dirichlet particle (its diagonal exceeds its off-diagonal sum).
///
/// Rows are built in parallel, each sorted by column, and handed to faer as a compressed
/// row matrix: the same matrix that faer's triplet assembly gives (a test checks this),
/// without its global sort, which cost a fifth of a 40k-particle step.
fn assemble_unknowns(
    hood: Neighbourhood,
    ghosts: GhostMap,
    is_unknown: &[bool],
    source: &[f64],
    (re, n0, lambda): (f64, f64, f64),
    workspace: &mut Workspace,
) -> Result<(PressureSystem, Vec<bool>), PressureError> {
    let n = hood.position.len();
    let re2 = re * re;
    let coef = 2.0 * DIM as f64 / (lambda * n0);
    let mut row_of = vec![NOT_UNKNOWN; n];
    let mut particle_of = Vec::new();
    for i in 0..n {
        if is_unknown[i] {
            row_of[i] = particle_of.len() as u32;
            particle_of.push(i as u32);
        }
    }
    let m = particle_of.len();
    // Rows are built in fixed blocks, in parallel, and joined in block order.
    let blocks: Vec<RowBlock> = (0..m.div_ceil(ROW_BLOCK))
        .into_par_iter()
        .map(|b| {
            let range = b * ROW_BLOCK..((b + 1) * ROW_BLOCK).min(m);
            let mut block = RowBlock::default();
            let mut entries: Vec<(usize, f64)> = Vec::with_capacity(64);
            for row in range {
                let i = particle_of[row] as usize;
                let p = hood.position[i];
                entries.clear();
                let (mut diag, mut anchored, mut extra) = (0.0, false, 0.0);
                let mut ghosted = false;
                for &j in hood.lists.of(i) {
                    let j = j as usize;
                    if hood.kind[j] == ParticleKind::Dummy {
                        continue;
                    }
                    let r2 = (hood.position[j] - p).norm_squared();
                    if r2 >= re2 {
                        continue;
                    }
                    let w = coef * weight_sq(r2, re2);
                    let target = if hood.kind[j] == ParticleKind::Ghost {
                        let g = j - ghosts.first;
                        extra += w * ghosts.offset[g];
                        ghosted = true;
                        ghosts.source[g] as usize
                    } else {
                        j
                    };
                    if target == i {
                        // A particle's own ghost: p_i cancels, only the offset remains.
                        continue;
                    }
                    diag += w;
                    if row_of[target] != NOT_UNKNOWN {
                        entries.push((row_of[target] as usize, -w));
                    } else {
                        anchored = true;
                    }
                }
                entries.push((row, diag));
                entries.sort_unstable_by_key(|e| e.0);
                // A particle and its ghost share a column: sum them.
                entries.dedup_by(|later, kept| {
                    if later.0 == kept.0 {
                        kept.1 += later.1;
                        true
                    } else {
                        false
                    }
                });
                block.len.push(entries.len());
                block.col.extend(entries.iter().map(|e| e.0 as u32));
                block.val.extend(entries.iter().map(|e| e.1));
                block.anchored.push(anchored);
                block.extra.push(extra);
                block.ghosted.push(ghosted);
            }
            block
        })
        .collect();
    let nnz = blocks.iter().map(|b| b.col.len()).sum();
    let mut row_ptr = std::mem::take(&mut workspace.row_ptr);
    row_ptr.clear();
    let mut anchored = Vec::with_capacity(m);
    let mut extras = Vec::with_capacity(m);
    let mut ghosted = Vec::with_capacity(m);
    row_ptr.push(0);
    for block in &blocks {
        for &len in &block.len {
            let last = *row_ptr.last().unwrap();
            row_ptr.push(last + len);
        }
        anchored.extend_from_slice(&block.anchored);
        extras.extend_from_slice(&block.extra);
        ghosted.extend_from_slice(&block.ghosted);
    }
    // The entries (most of the data) are copied block by block in parallel.
    let mut col_idx = std::mem::take(&mut workspace.col);
    col_idx.clear();
    col_idx.resize(nnz, 0);
    let mut values = std::mem::take(&mut workspace.val);
    values.clear();
    values.resize(nnz, 0.0);
    {
        let mut targets = Vec::with_capacity(blocks.len());
        let (mut c_rest, mut v_rest) = (&mut col_idx[..], &mut values[..]);
        for block in &blocks {
            let (c, c_tail) = c_rest.split_at_mut(block.col.len());
            let (v, v_tail) = v_rest.split_at_mut(block.val.len());
            targets.push((block, c, v));
            (c_rest, v_rest) = (c_tail, v_tail);
        }
        targets.into_par_iter().for_each(|(block, c, v)| {
            c.iter_mut()
                .zip(&block.col)
                .for_each(|(c, &b)| *c = b as usize);
            v.copy_from_slice(&block.val);
        });
    }
    let mut asymmetry = 0.0;
    if !ghosts.source.is_empty() {
        // Reflections are isometries, so a pair's ghost couplings match from both sides
        // wherever both ghosts exist; near a corner that is not a right angle one of the
        // two may be cut by its feature region. Averaging with the transpose restores
        // exact symmetry there and changes nothing where the couplings already match.
        // Rows without a ghost coupling are symmetric with each other already: only the
        // pairs that touch a ghosted row are averaged, in place, unless an entry of
        // `A^T` is missing from `A` (a coupling cut on one side), which needs the full
        // merge. Both give every entry as `0.5 (a_ij + a_ji)`.
        match symmetrize_ghosted_in_place(&row_ptr, &col_idx, &mut values, &ghosted) {
            Some(a) => asymmetry = a,
            None => {
                let mut out = std::mem::take(&mut workspace.symmetric);
                asymmetry = symmetrize_into(
                    &row_ptr,
                    &col_idx,
                    &values,
                    (&mut out.0, &mut out.1, &mut out.2),
                );
                workspace.symmetric = (row_ptr, col_idx, values);
                (row_ptr, col_idx, values) = out;
            }
        }
    }
    let symbolic = SymbolicSparseRowMat::new_checked(m, m, row_ptr, None, col_idx);
    let matrix = SparseRowMat::new(symbolic, values);
    let mut rhs = Vec::with_capacity(m);
    for (r, &i) in particle_of.iter().enumerate() {
        let s = source[i as usize];
        if !s.is_finite() {
            return Err(PressureError::NonFiniteSource {
                particle: i as usize,
            });
        }
        rhs.push(-s + extras[r]);
    }
    Ok((
        PressureSystem {
            row_of,
            particle_of,
            matrix,
            rhs,
            pinned: 0,
            released: 0,
            asymmetry,
        },
        anchored,
    ))
}

/// `(A + A^T) / 2` in place where only the `ghosted` rows can be asymmetric (a pair of
/// rows neither of which has a ghost coupling holds the same `-w_ij` both ways), and the
/// largest `|a_ij - a_ji|` relative to the largest diagonal entry; `None`, leaving
/// `val` untouched, when an entry of a ghosted row has no transposed partner (then
/// [`symmetrize_into`] inserts it). Each averaged entry is `0.5 (a_ij + a_ji)`, as in
/// [`symmetrize_into`], and every other entry is left as it is, which is what
/// `0.5 (a + a)` gives, so both produce the same bits.
fn symmetrize_ghosted_in_place(
    row_ptr: &[usize],
    col: &[usize],
    val: &mut [f64],
    ghosted: &[bool],
) -> Option<f64> {
    let m = row_ptr.len() - 1;
    let position = |r: usize, c: usize| {
        let range = row_ptr[r]..row_ptr[r + 1];
        col[range.clone()]
            .binary_search(&c)
            .ok()
            .map(|k| range.start + k)
    };
    // Every pair (p, q) = (a_rc, a_cr) once: from the ghosted row of the two with the
    // lower index, or from the only ghosted one.
    let mut updates = Vec::new();
    let mut worst = 0.0f64;
    for r in (0..m).filter(|&r| ghosted[r]) {
        for p in row_ptr[r]..row_ptr[r + 1] {
            let c = col[p];
            if c == r || (ghosted[c] && c < r) {
                continue;
            }
            let q = position(c, r)?;
            let (x, y) = (val[p], val[q]);
            worst = worst.max((x - y).abs());
            updates.push((p, q, 0.5 * (x + y)));
        }
    }
    // A ghosted row's partner that lacks the transposed entry of an unghosted row's
    // entry cannot exist (unghosted couplings are symmetric), so nothing is missing.
    for (p, q, v) in updates {
        val[p] = v;
        val[q] = v;
    }
    let diag_max = (0..m)
        .into_par_iter()
        .with_min_len(ROW_BLOCK)
        .map(|r| position(r, r).map_or(0.0, |p| val[p].abs()))
        .reduce(|| 0.0, f64::max);
    Some(if diag_max > 0.0 {
        worst / diag_max
    } else {
        0.0
    })
}

/// `(A + A^T) / 2` of a compressed-row matrix with sorted columns, written into `out`
/// (row pointers, columns, values; their capacity is reused), and the largest
/// `|a_ij - a_ji|` relative to the largest diagonal entry.
///
/// Rows are independent once the entries of `A^T` that `A` lacks are known (rare: only
/// where a ghost coupling is cut on one side), so both passes run in parallel row blocks;
/// every output entry is `0.5 (a_ij + a_ji)` with a missing entry read as zero, whatever
/// the threads.
fn symmetrize_into(
    row_ptr: &[usize],
    col: &[usize],
    val: &[f64],
    out: (&mut Vec<usize>, &mut Vec<usize>, &mut Vec<f64>),
) -> f64 {
    let m = row_ptr.len() - 1;
    let block_rows = |b: usize| b * ROW_BLOCK..((b + 1) * ROW_BLOCK).min(m);
    let blocks = m.div_ceil(ROW_BLOCK);
    let entries = |r: usize| row_ptr[r]..row_ptr[r + 1];
    let find = |r: usize, c: usize| {
        let range = entries(r);
        col[range.clone()]
            .binary_search(&c)
            .ok()
            .map(|k| val[range.start + k])
    };
    // Entries (row, column, value) of A^T that A lacks: a_cr present, a_rc absent.
    let per_block: Vec<Vec<(usize, usize, f64)>> = (0..blocks)
        .into_par_iter()
        .map(|b| {
            let mut found = Vec::new();
            for r in block_rows(b) {
                for p in entries(r) {
                    let c = col[p];
                    if c != r && find(c, r).is_none() {
                        found.push((c, r, val[p]));
                    }
                }
            }
            found
        })
        .collect();
    let mut orphans: Vec<(usize, usize, f64)> = per_block.into_iter().flatten().collect();
    orphans.sort_unstable_by_key(|o| (o.0, o.1));
    let mut orphan_ptr = vec![0usize; m + 1];
    for o in &orphans {
        orphan_ptr[o.0 + 1] += 1;
    }
    let (out_ptr, out_col, out_val) = out;
    out_ptr.clear();
    out_ptr.push(0);
    for r in 0..m {
        orphan_ptr[r + 1] += orphan_ptr[r];
        let len = row_ptr[r + 1] - row_ptr[r] + orphan_ptr[r + 1] - orphan_ptr[r];
        out_ptr.push(out_ptr[r] + len);
    }
    let nnz = out_ptr[m];
    out_col.clear();
    out_col.resize(nnz, 0);
    out_val.clear();
    out_val.resize(nnz, 0.0);
    let mut targets = Vec::with_capacity(blocks);
    let (mut c_rest, mut v_rest) = (&mut out_col[..], &mut out_val[..]);
    for b in 0..blocks {
        let rows = block_rows(b);
        let len = out_ptr[rows.end] - out_ptr[rows.start];
        let (c, c_tail) = c_rest.split_at_mut(len);
        let (v, v_tail) = v_rest.split_at_mut(len);
        targets.push((rows, c, v));
        (c_rest, v_rest) = (c_tail, v_tail);
    }
    let out_ptr = &*out_ptr;
    let (worst, diag_max) = targets
        .into_par_iter()
        .map(|(rows, c_out, v_out)| {
            let base = out_ptr[rows.start];
            let (mut worst, mut diag_max) = (0.0f64, 0.0f64);
            for r in rows {
                let mut k = out_ptr[r] - base;
                let mut push = |c: usize, x: f64, y: f64| {
                    if c == r {
                        diag_max = diag_max.max(x.abs());
                    }
                    worst = worst.max((x - y).abs());
                    c_out[k] = c;
                    v_out[k] = 0.5 * (x + y);
                    k += 1;
                };
                let mut extra = orphans[orphan_ptr[r]..orphan_ptr[r + 1]].iter().peekable();
                for p in entries(r) {
                    let c = col[p];
                    while let Some(&&(_, oc, t)) = extra.peek() {
                        if oc > c {
                            break;
                        }
                        push(oc, 0.0, t);
                        extra.next();
                    }
                    push(c, val[p], find(c, r).unwrap_or(0.0));
                }
                for &(_, oc, t) in extra {
                    push(oc, 0.0, t);
                }
            }
            (worst, diag_max)
        })
        .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    if diag_max > 0.0 {
        worst / diag_max
    } else {
        0.0
    }
}

/// Connected clusters of rows (through the matrix graph) that contain no anchored row:
/// the particle indices of each, lowest first, clusters in particle order. A
/// breadth-first search from the anchored rows marks everything else.
fn stranded_clusters(system: &PressureSystem, anchored: &[bool]) -> Vec<Vec<usize>> {
    let a = Csr::of(&system.matrix);
    let m = a.n();
    let mut seen = anchored.to_vec();
    let mut queue: Vec<usize> = (0..m).filter(|&r| anchored[r]).collect();
    let flood = |queue: &mut Vec<usize>, seen: &mut Vec<bool>, members: &mut Vec<usize>| {
        while let Some(r) = queue.pop() {
            members.push(r);
            for p in a.row_ptr[r]..a.row_ptr[r + 1] {
                let c = a.col[p];
                if !seen[c] {
                    seen[c] = true;
                    queue.push(c);
                }
            }
        }
    };
    flood(&mut queue, &mut seen, &mut Vec::new());
    let mut stranded = Vec::new();
    // Rows are in particle order, so the first unseen row of a cluster is its lowest
    // particle index.
    for r in 0..m {
        if !seen[r] {
            seen[r] = true;
            queue.push(r);
            let mut members = Vec::new();
            flood(&mut queue, &mut seen, &mut members);
            let mut members: Vec<usize> = members
                .into_iter()
                .map(|row| system.particle_of[row] as usize)
                .collect();
            members.sort_unstable();
            stranded.push(members);
        }
    }
    stranded
}

/// Borrowed compressed-row view with a row-parallel product.
#[derive(Debug, Clone, Copy)]
struct Csr<'a> {
    row_ptr: &'a [usize],
    col: &'a [usize],
    val: &'a [f64],
}

impl<'a> Csr<'a> {
    fn of(m: &'a SparseRowMat<usize, f64>) -> Csr<'a> {
        let r = m.as_ref();
        Csr {
            row_ptr: r.symbolic().row_ptr(),
            col: r.symbolic().col_idx(),
            val: r.val(),
        }
    }

    fn n(&self) -> usize {
        self.row_ptr.len() - 1
    }

    /// `out = A x`, each row summed in column order, so the result does not depend on
    /// how rows are split between threads. Small systems run on one thread: there the
    /// cost of waking a second one exceeds the product.
    fn mul(&self, x: &[f64], out: &mut [f64]) {
        const CHUNK: usize = 2048;
        let rows = |c: usize, chunk: &mut [f64]| {
            for (k, o) in chunk.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
                *o = sparse_dot(&self.val[a..b], &self.col[a..b], x, 0);
            }
        };
        if out.len() < 4 * CHUNK {
            out.chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, chunk)| rows(c, chunk));
        } else {
            out.par_chunks_mut(CHUNK)
                .enumerate()
                .for_each(|(c, chunk)| rows(c, chunk));
        }
    }
}

fn columns<'a>(
    out: MatMut<'a, f64>,
    rhs: MatRef<'a, f64>,
) -> impl Iterator<Item = (&'a mut [f64], &'a [f64])> {
    let k = rhs.ncols();
    let mut out = Some(out);
    (0..k).map(move |c| {
        // Each column is visited once; the split keeps the borrows disjoint.
        let o = out.take().unwrap();
        let (head, tail) = o.split_at_col_mut(1);
        out = Some(tail);
        let o = head
            .col_mut(0)
            .try_as_col_major_mut()
            .expect("contiguous column")
            .as_slice_mut();
        let x = rhs
            .col(c)
            .try_as_col_major()
            .expect("contiguous column")
            .as_slice();
        (o, x)
    })
}

impl LinOp<f64> for Csr<'_> {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.n()
    }
    fn ncols(&self) -> usize {
        self.n()
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _stack: &mut MemStack) {
        for (o, x) in columns(out, rhs) {
            self.mul(x, o);
        }
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack);
    }
}

/// Jacobi preconditioner: the inverse diagonal.
#[derive(Debug)]
struct Jacobi {
    inv_diag: Vec<f64>,
}

impl Jacobi {
    fn new(a: Csr) -> Jacobi {
        let inv_diag = (0..a.n())
            .map(|i| {
                let d = (a.row_ptr[i]..a.row_ptr[i + 1])
                    .find(|&p| a.col[p] == i)
                    .map_or(0.0, |p| a.val[p]);
                1.0 / d
            })
            .collect();
        Jacobi { inv_diag }
    }
}

impl LinOp<f64> for Jacobi {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.inv_diag.len()
    }
    fn ncols(&self) -> usize {
        self.inv_diag.len()
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, _stack: &mut MemStack) {
        for (o, x) in columns(out, rhs) {
            o.iter_mut()
                .zip(x)
                .zip(&self.inv_diag)
                .for_each(|((o, x), d)| *o = x * d);
        }
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack);
    }
}

impl Precond<f64> for Jacobi {}

/// The IC(0) preconditioner ([`crate::ichol`]) as a faer operator.
#[derive(Debug)]
struct IncompleteCholesky(crate::ichol::IncompleteCholesky);

impl IncompleteCholesky {
    fn new(a: Csr) -> Option<IncompleteCholesky> {
        crate::ichol::IncompleteCholesky::new(a.row_ptr, a.col, a.val).map(IncompleteCholesky)
    }
}

impl LinOp<f64> for IncompleteCholesky {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::new::<f64>(self.0.len())
    }
    fn nrows(&self) -> usize {
        self.0.len()
    }
    fn ncols(&self) -> usize {
        self.nrows()
    }
    fn apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _par: Par, stack: &mut MemStack) {
        let (mut scratch, _) = stack.make_with(self.0.len(), |_| 0.0f64);
        for (o, x) in columns(out, rhs) {
            self.0.apply(x, o, &mut scratch);
        }
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack);
    }
}

impl Precond<f64> for IncompleteCholesky {}

/// Solves the system by preconditioned conjugate gradient, starting from (and writing
/// back into) `pressure`, indexed by particle: a warm start from the previous step.
/// Non-unknown particles get `p = 0`.
pub fn solve(
    system: &PressureSystem,
    params: &PressureSolver,
    pressure: &mut [f64],
) -> Result<SolveStats, PressureError> {
    solve_in(system, params, pressure, &mut Workspace::default())
}

/// [`solve`] with the buffers of a [`Workspace`].
pub fn solve_in(
    system: &PressureSystem,
    params: &PressureSolver,
    pressure: &mut [f64],
    workspace: &mut Workspace,
) -> Result<SolveStats, PressureError> {
    let m = system.particle_of.len();
    let [mut x, v1, v2, v3, v4, mut scratch] = std::mem::take(&mut workspace.vectors);
    let mut col32 = std::mem::take(&mut workspace.col32);
    x.clear();
    x.extend(system.particle_of.iter().map(|&i| pressure[i as usize]));
    scratch.clear();
    scratch.resize(m, 0.0);
    let mut cg = [v1, v2, v3, v4];
    let a = Csr::of(&system.matrix);
    let outcome = match (params.implementation, params.preconditioner) {
        (CgImplementation::Fused, Preconditioner::IncompleteCholesky) => {
            let ic = match workspace.ic.as_mut() {
                Some(ic) => ic.refactor(a.row_ptr, a.col, a.val).map(|()| &*ic),
                None => crate::ichol::IncompleteCholesky::new(a.row_ptr, a.col, a.val)
                    .map(|ic| &*workspace.ic.insert(ic)),
            };
            match ic {
                Some(ic) => fused_pcg(
                    a,
                    &system.rhs,
                    &mut x,
                    params,
                    (&mut cg, &mut col32),
                    |r, z| ic.apply(r, z, &mut scratch),
                ),
                None => {
                    workspace.ic = None;
                    Err(PressureError::NotPositiveDefinite)
                }
            }
        }
        (CgImplementation::Fused, Preconditioner::Jacobi) => {
            let jacobi = Jacobi::new(a);
            fused_pcg(
                a,
                &system.rhs,
                &mut x,
                params,
                (&mut cg, &mut col32),
                |r, z| {
                    z.iter_mut()
                        .zip(r)
                        .zip(&jacobi.inv_diag)
                        .for_each(|((z, r), d)| *z = r * d)
                },
            )
        }
        (CgImplementation::Faer, preconditioner) => {
            faer_pcg(a, &system.rhs, &mut x, params, preconditioner)
        }
    };
    if outcome.is_ok() {
        scatter(system, &x, pressure);
    }
    let [v1, v2, v3, v4] = cg;
    workspace.vectors = [x, v1, v2, v3, v4, scratch];
    workspace.col32 = col32;
    let (iterations, relative_residual) = outcome?;
    Ok(SolveStats {
        unknowns: m,
        iterations,
        relative_residual,
        released: system.released,
    })
}

/// Rows per block of the vector loops: partial sums are taken per block and added in
/// block order, so reductions do not depend on the number of threads.
const BLOCK: usize = 4096;

/// `sum_k f(k)` over `0..n` in fixed blocks, blocks in parallel, partial sums added in
/// block order.
fn block_sum(n: usize, f: impl Fn(std::ops::Range<usize>) -> f64 + Sync + Send) -> f64 {
    let blocks: Vec<_> = (0..n.div_ceil(BLOCK))
        .map(|b| b * BLOCK..((b + 1) * BLOCK).min(n))
        .collect();
    ordered_sum(blocks, f)
}

/// `sum f(item)`, the items in parallel (one thread for two blocks or fewer: waking a
/// second costs more), the partial sums added in item order whatever the threads.
fn ordered_sum<T: Send>(items: Vec<T>, f: impl Fn(T) -> f64 + Sync + Send) -> f64 {
    let partial: Vec<f64> = if items.len() <= 2 {
        items.into_iter().map(f).collect()
    } else {
        items.into_par_iter().map(f).collect()
    };
    partial.iter().sum()
}

/// Preconditioned conjugate gradient with the vector updates fused into the passes that
/// need them (the product with its `p . Ap`; the two updates with `||r||^2`). faer's
/// `conjugate_gradient` is a block method: with one right-hand side its small dense
/// products and factorisations cost about 0.9 ms per iteration at 40k unknowns, as much
/// as the matrix product and the IC(0) sweeps together (docs/performance.md). Same
/// stopping rule as faer's: `||r|| <= relative_tolerance ||b||`, with the recursively
/// updated residual. Returns `(iterations, relative residual)`.
fn fused_pcg(
    a: Csr,
    b: &[f64],
    x: &mut [f64],
    params: &PressureSolver,
    (vectors, col32): (&mut [Vec<f64>; 4], &mut Vec<u32>),
    mut precondition: impl FnMut(&[f64], &mut [f64]),
) -> Result<(usize, f64), PressureError> {
    let n = b.len();
    assert!(
        n < u32::MAX as usize,
        "more unknowns than u32 indices reach"
    );
    let b_norm = block_sum(n, |k| b[k].iter().map(|v| v * v).sum::<f64>()).sqrt();
    if n == 0 || b_norm == 0.0 {
        x.iter_mut().for_each(|v| *v = 0.0);
        return Ok((0, 0.0));
    }
    let threshold = params.relative_tolerance * b_norm;
    let [r, z, p, q] = vectors;
    for v in [&mut *r, &mut *z, &mut *p, &mut *q] {
        v.clear();
        v.resize(n, 0.0);
    }
    a.mul(x, r);
    r.iter_mut().zip(b).for_each(|(r, b)| *r = b - *r);
    let mut r_norm = block_sum(n, |k| r[k].iter().map(|v| v * v).sum::<f64>()).sqrt();
    if r_norm <= threshold {
        return Ok((0, r_norm / b_norm));
    }
    precondition(r, z);
    p.copy_from_slice(z);
    let mut rz = block_sum(n, |k| dot(&r[k.clone()], &z[k]));
    // The product streams the matrix once per iteration: u32 columns make that a quarter
    // less memory traffic (the system has far fewer than 2^32 unknowns).
    col32.clear();
    col32.extend(a.col.iter().map(|&c| c as u32));
    for iter in 1..=params.max_iterations {
        // q = A p and p . q in one pass.
        let pq = {
            let (p_ref, a_ref, col32) = (&*p, a, &*col32);
            let qs: Vec<(usize, &mut [f64])> = q.chunks_mut(BLOCK).enumerate().collect();
            let part = |(c, chunk): (usize, &mut [f64])| {
                let mut s = 0.0;
                for (k, o) in chunk.iter_mut().enumerate() {
                    let i = c * BLOCK + k;
                    let (lo, hi) = (a_ref.row_ptr[i], a_ref.row_ptr[i + 1]);
                    *o = sparse_dot(&a_ref.val[lo..hi], &col32[lo..hi], p_ref, 0);
                    s += *o * p_ref[i];
                }
                s
            };
            ordered_sum(qs, part)
        };
        if pq.is_nan() || pq <= 0.0 {
            return Err(PressureError::NotPositiveDefinite);
        }
        let alpha = rz / pq;
        // x += alpha p, r -= alpha q, and ||r||^2, in one pass.
        let rr = {
            let parts: Vec<_> = x
                .chunks_mut(BLOCK)
                .zip(r.chunks_mut(BLOCK))
                .zip(p.chunks(BLOCK).zip(q.chunks(BLOCK)))
                .collect();
            let update = |((x, r), (p, q)): UpdateBlock| {
                let mut s = 0.0;
                for k in 0..x.len() {
                    x[k] += alpha * p[k];
                    r[k] -= alpha * q[k];
                    s += r[k] * r[k];
                }
                s
            };
            ordered_sum(parts, update)
        };
        r_norm = rr.sqrt();
        if !r_norm.is_finite() {
            return Err(PressureError::NotPositiveDefinite);
        }
        if r_norm <= threshold {
            return Ok((iter, r_norm / b_norm));
        }
        precondition(r, z);
        let rz_new = block_sum(n, |k| dot(&r[k.clone()], &z[k]));
        let beta = rz_new / rz;
        rz = rz_new;
        p.iter_mut()
            .zip(z.iter())
            .for_each(|(p, z)| *p = z + beta * *p);
    }
    Err(PressureError::NoConvergence {
        iterations: params.max_iterations,
        relative_residual: r_norm / b_norm,
    })
}

/// One block of the `x` and `r` update: `((x, r), (p, q))`.
type UpdateBlock<'a> = ((&'a mut [f64], &'a mut [f64]), (&'a [f64], &'a [f64]));

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// The same solve by faer's `conjugate_gradient` (the cross-check of [`fused_pcg`]).
fn faer_pcg(
    a: Csr,
    rhs: &[f64],
    x: &mut [f64],
    params: &PressureSolver,
    preconditioner: Preconditioner,
) -> Result<(usize, f64), PressureError> {
    let m = rhs.len();
    let mut xm = faer::Mat::<f64>::from_fn(m, 1, |r, _| x[r]);
    let b = faer::Mat::<f64>::from_fn(m, 1, |r, _| rhs[r]);
    let cg = CgParams::<f64> {
        initial_guess: InitialGuessStatus::MaybeNonZero,
        rel_tolerance: params.relative_tolerance,
        abs_tolerance: 0.0,
        max_iters: params.max_iterations,
        ..Default::default()
    };
    let result = match preconditioner {
        Preconditioner::IncompleteCholesky => {
            let ic = IncompleteCholesky::new(a).ok_or(PressureError::NotPositiveDefinite)?;
            cg_with(&ic, a, b.as_ref(), xm.as_mut(), cg)
        }
        Preconditioner::Jacobi => cg_with(&Jacobi::new(a), a, b.as_ref(), xm.as_mut(), cg),
    };
    let info = match result {
        Ok(info) => info,
        Err(CgError::NoConvergence { rel_residual, .. }) => {
            return Err(PressureError::NoConvergence {
                iterations: params.max_iterations,
                relative_residual: rel_residual,
            })
        }
        Err(_) => return Err(PressureError::NotPositiveDefinite),
    };
    x.copy_from_slice(xm.col(0).try_as_col_major().unwrap().as_slice());
    Ok((info.iter_count, info.rel_residual))
}

fn cg_with<P: Precond<f64>>(
    precond: &P,
    a: Csr,
    b: MatRef<'_, f64>,
    x: MatMut<'_, f64>,
    cg: CgParams<f64>,
) -> Result<faer::matrix_free::conjugate_gradient::CgInfo<f64>, CgError<f64>> {
    let mut buf = MemBuffer::new(conjugate_gradient_scratch(precond, a, 1, Par::Seq));
    conjugate_gradient(
        x,
        precond,
        a,
        b,
        cg,
        |_| {},
        Par::Seq,
        MemStack::new(&mut buf),
    )
}

fn scatter(system: &PressureSystem, x: &[f64], pressure: &mut [f64]) {
    pressure.iter_mut().for_each(|p| *p = 0.0);
    for (r, &i) in system.particle_of.iter().enumerate() {
        pressure[i as usize] = x[r];
    }
}

/// Solves the system exactly by faer's sparse Cholesky factorisation (the reference the
/// tests hold the conjugate gradient to). Writes the pressure by particle.
pub fn solve_direct(system: &PressureSystem, pressure: &mut [f64]) -> Result<(), PressureError> {
    use faer::linalg::solvers::Solve;
    // The matrix is symmetric, so its transpose (a column-major view) is itself.
    let llt = system
        .matrix
        .as_ref()
        .transpose()
        .sp_cholesky(faer::Side::Lower)
        .map_err(|_| PressureError::NotPositiveDefinite)?;
    let mut x = faer::Mat::<f64>::from_fn(system.rhs.len(), 1, |r, _| system.rhs[r]);
    llt.solve_in_place(x.as_mut());
    scatter(
        system,
        x.col(0).try_as_col_major().unwrap().as_slice(),
        pressure,
    );
    Ok(())
}

#[cfg(test)]
mod tests {

    /// The sequential transpose-and-merge that `symmetrize_into` replaced (session 4):
    /// `(A + A^T) / 2` and the relative asymmetry, the reference its output must equal
    /// bit for bit.
    fn symmetrize_reference(
        row_ptr: &[usize],
        col: &[usize],
        val: &[f64],
    ) -> (Vec<usize>, Vec<usize>, Vec<f64>, f64) {
        let m = row_ptr.len() - 1;
        // The transpose, by counting sort on columns (rows come out sorted).
        let mut t_ptr = vec![0usize; m + 1];
        for &c in col {
            t_ptr[c + 1] += 1;
        }
        for r in 0..m {
            t_ptr[r + 1] += t_ptr[r];
        }
        let mut fill = t_ptr.clone();
        let mut t_col = vec![0usize; col.len()];
        let mut t_val = vec![0.0; col.len()];
        for r in 0..m {
            for p in row_ptr[r]..row_ptr[r + 1] {
                let c = col[p];
                t_col[fill[c]] = r;
                t_val[fill[c]] = val[p];
                fill[c] += 1;
            }
        }
        let mut out_ptr = Vec::with_capacity(m + 1);
        let mut out_col = Vec::with_capacity(col.len());
        let mut out_val = Vec::with_capacity(col.len());
        let (mut worst, mut diag_max) = (0.0f64, 0.0f64);
        out_ptr.push(0);
        for r in 0..m {
            let (mut a, mut b) = (row_ptr[r], t_ptr[r]);
            let (ae, be) = (row_ptr[r + 1], t_ptr[r + 1]);
            while a < ae || b < be {
                let (ca, cb) = (
                    if a < ae { col[a] } else { usize::MAX },
                    if b < be { t_col[b] } else { usize::MAX },
                );
                let (c, x, y) = match ca.cmp(&cb) {
                    std::cmp::Ordering::Equal => {
                        a += 1;
                        b += 1;
                        (ca, val[a - 1], t_val[b - 1])
                    }
                    std::cmp::Ordering::Less => {
                        a += 1;
                        (ca, val[a - 1], 0.0)
                    }
                    std::cmp::Ordering::Greater => {
                        b += 1;
                        (cb, 0.0, t_val[b - 1])
                    }
                };
                if c == r {
                    diag_max = diag_max.max(x.abs());
                }
                worst = worst.max((x - y).abs());
                out_col.push(c);
                out_val.push(0.5 * (x + y));
            }
            out_ptr.push(out_col.len());
        }
        (
            out_ptr,
            out_col,
            out_val,
            if diag_max > 0.0 {
                worst / diag_max
            } else {
                0.0
            },
        )
    }

    use super::*;
    use crate::geometry::{fill_rectangle, fixed_particle_wall};
    use crate::kernel::LatticeConstants;
    use crate::neighbours::NeighbourLists;
    use crate::particles::Particles;

    const L0: f64 = 0.01;

    fn tank(width: f64, depth: f64) -> Particles {
        let mut p = Particles::new();
        p.extend(
            ParticleKind::Fluid,
            fill_rectangle(Vec2::zeros(), Vec2::new(width, depth), L0),
        );
        let wall = fixed_particle_wall(
            &[
                Vec2::new(0.0, depth + 0.05),
                Vec2::zeros(),
                Vec2::new(width, 0.0),
                Vec2::new(width, depth + 0.05),
            ],
            L0,
            4,
        );
        p.extend(ParticleKind::Wall, wall.wall);
        p.extend(ParticleKind::Dummy, wall.dummy);
        p
    }

    fn system(
        p: &Particles,
        dirichlet: &[bool],
        source: &[f64],
        policy: SingularClusterPolicy,
    ) -> Result<PressureSystem, PressureError> {
        let mut l = NeighbourLists::new();
        l.build(&p.position, 3.1 * L0, |i| p.kind[i] != ParticleKind::Dummy)
            .unwrap();
        let k = LatticeConstants::new(3.1, L0);
        let hood = Neighbourhood {
            position: &p.position,
            kind: &p.kind,
            lists: &l,
        };
        assemble(
            hood,
            GhostMap::default(),
            dirichlet,
            source,
            k.radius,
            k.number_density,
            k.lambda,
            policy,
            &mut Workspace::default(),
        )
    }

    fn surface_flags(p: &Particles, depth: f64) -> Vec<bool> {
        p.position
            .iter()
            .zip(&p.kind)
            .map(|(x, k)| *k != ParticleKind::Dummy && x.y > depth - L0)
            .collect()
    }

    fn dense(m: &SparseRowMat<usize, f64>) -> faer::Mat<f64> {
        m.to_dense()
    }

    #[test]
    fn matrix_is_symmetric_with_positive_diagonal() {
        let p = tank(0.1, 0.1);
        let src: Vec<f64> = (0..p.len()).map(|i| (i % 13) as f64 - 6.0).collect();
        let s = system(
            &p,
            &surface_flags(&p, 0.1),
            &src,
            SingularClusterPolicy::Error,
        )
        .unwrap();
        let a = dense(&s.matrix);
        for i in 0..a.nrows() {
            assert!(a[(i, i)] > 0.0);
            for j in 0..a.ncols() {
                assert_eq!(a[(i, j)], a[(j, i)]);
            }
        }
    }

    /// Fluid in a mirror-walled tank (optionally with a sloped right side), its ghosts
    /// appended, and the pressure system with the top row as the free surface.
    fn ghost_system(slope: bool) -> PressureSystem {
        use crate::walls::{make_ghosts, Ghosts, MirrorWall};
        let (w, h) = (0.12, 0.08);
        let line = if slope {
            vec![
                Vec2::new(0.0, 0.1),
                Vec2::zeros(),
                Vec2::new(0.06, 0.0),
                Vec2::new(0.16, 0.1),
            ]
        } else {
            vec![
                Vec2::new(0.0, 0.1),
                Vec2::zeros(),
                Vec2::new(w, 0.0),
                Vec2::new(w, 0.1),
            ]
        };
        let mut p = Particles::new();
        let fluid: Vec<Vec2> = fill_rectangle(Vec2::zeros(), Vec2::new(0.16, h), L0)
            .into_iter()
            .filter(|x| matches!(crate::geometry::signed_distance(&line, *x), Some(d) if d >= 0.5 * L0 - 1e-12))
            .collect();
        p.extend(ParticleKind::Fluid, fluid);
        let idx: Vec<u32> = (0..p.len() as u32).collect();
        let mut g = Ghosts::default();
        make_ghosts(
            &[MirrorWall::fixed(line)],
            &idx,
            &p.position,
            &p.velocity,
            3.1 * L0,
            Vec2::new(0.0, -9.81),
            1000.0,
            true,
            crate::params::NoSlipScope::Viscous,
            &mut g,
        );
        let first = p.len();
        p.extend(ParticleKind::Ghost, g.position.iter().copied());
        let mut l = NeighbourLists::new();
        l.build(&p.position, 3.1 * L0, |i| p.kind[i].is_target())
            .unwrap();
        let k = LatticeConstants::new(3.1, L0);
        let hood = Neighbourhood {
            position: &p.position,
            kind: &p.kind,
            lists: &l,
        };
        let dirichlet: Vec<bool> = p
            .position
            .iter()
            .zip(&p.kind)
            .map(|(x, k)| *k == ParticleKind::Fluid && x.y > h - L0)
            .collect();
        let src = vec![0.0; p.len()];
        let map = GhostMap {
            first,
            source: &g.source,
            offset: &g.pressure_offset,
        };
        assemble(
            hood,
            map,
            &dirichlet,
            &src,
            k.radius,
            k.number_density,
            k.lambda,
            SingularClusterPolicy::Error,
            &mut Workspace::default(),
        )
        .unwrap()
    }

    /// A xorshift generator (deterministic test data).
    fn xorshift(mut state: u64) -> impl FnMut() -> u64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        }
    }

    #[test]
    fn in_place_symmetrisation_of_ghosted_rows_equals_the_merge_bit_for_bit() {
        // A symmetric matrix in which a few rows (ghosted) carry asymmetric entries; then
        // one ghosted entry without its transpose, which the in-place pass must refuse.
        let m = 2 * ROW_BLOCK + 31;
        let mut next = xorshift(0x2545_f491_4f6c_dd1du64);
        let mut rows: Vec<std::collections::BTreeMap<usize, f64>> = vec![Default::default(); m];
        let ghosted: Vec<bool> = (0..m).map(|r| r % 17 == 3 || r % 29 == 5).collect();
        for r in 0..m {
            rows[r].insert(r, 10.0 + (next() % 100) as f64 * 0.01);
            for _ in 0..5 {
                let c = (r + 1 + (next() % 40) as usize) % m;
                let x = -((next() % 1000) as f64) * 1e-3;
                rows[r].insert(c, x);
                let y = if ghosted[r] || ghosted[c] {
                    x * (1.0 + 1e-3)
                } else {
                    x
                };
                rows[c].insert(r, y);
            }
        }
        let csr = |rows: &[std::collections::BTreeMap<usize, f64>]| {
            let (mut ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
            for row in rows {
                col.extend(row.keys());
                val.extend(row.values());
                ptr.push(col.len());
            }
            (ptr, col, val)
        };
        let (ptr, col, val) = csr(&rows);
        let mut out = (Vec::new(), Vec::new(), Vec::new());
        let merged = symmetrize_into(&ptr, &col, &val, (&mut out.0, &mut out.1, &mut out.2));
        assert!(merged > 0.0);
        let mut in_place = val.clone();
        let a = symmetrize_ghosted_in_place(&ptr, &col, &mut in_place, &ghosted).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!((&out.0, &out.1), (&ptr, &col));
        assert_eq!(bits(&in_place), bits(&out.2));
        assert_eq!(a.to_bits(), merged.to_bits());
        // A ghost coupling cut on one side: refused, values untouched.
        let r = 3;
        let c = (r + 45) % m;
        rows[r].insert(c, -0.5);
        let (ptr, col, val) = csr(&rows);
        let mut v = val.clone();
        assert!(symmetrize_ghosted_in_place(&ptr, &col, &mut v, &ghosted).is_none());
        assert_eq!(bits(&v), bits(&val));
    }

    #[test]
    fn parallel_symmetrisation_equals_the_sequential_merge_bit_for_bit() {
        // Rows with the diagonal and random off-diagonal columns: some pairs match, some
        // differ, some lack their transpose; over several row blocks.
        let m = 3 * ROW_BLOCK + 77;
        let mut next = xorshift(0x9e37_79b9_7f4a_7c15u64);
        let mut rows: Vec<std::collections::BTreeMap<usize, f64>> = vec![Default::default(); m];
        for r in 0..m {
            rows[r].insert(r, 10.0 + (next() % 100) as f64 * 0.01);
            for _ in 0..6 {
                let c = (r + 1 + (next() % 40) as usize) % m;
                let x = -((next() % 1000) as f64) * 1e-3;
                rows[r].insert(c, x);
                match next() % 4 {
                    0 => {}
                    1 => {
                        rows[c].insert(r, x * (1.0 + 1e-3));
                    }
                    _ => {
                        rows[c].insert(r, x);
                    }
                }
            }
        }
        let (mut ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for row in &rows {
            col.extend(row.keys());
            val.extend(row.values());
            ptr.push(col.len());
        }
        let reference = symmetrize_reference(&ptr, &col, &val);
        assert!(reference.3 > 0.0);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut out = (vec![7], vec![1, 2], vec![3.0]);
            let a = pool.install(|| {
                symmetrize_into(&ptr, &col, &val, (&mut out.0, &mut out.1, &mut out.2))
            });
            assert_eq!(out.0, reference.0);
            assert_eq!(out.1, reference.1);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out.2), bits(&reference.2));
            assert_eq!(a.to_bits(), reference.3.to_bits());
        }
    }

    #[test]
    fn ghost_couplings_fold_into_a_symmetric_matrix() {
        // Right-angle corners: the reflections pair up exactly, nothing to average.
        let s = ghost_system(false);
        assert!(s.asymmetry < 1e-12, "asymmetry {}", s.asymmetry);
        // A 45 degree toe: a few couplings are cut on one side and averaged.
        let sloped = ghost_system(true);
        assert!(sloped.asymmetry < 0.1, "asymmetry {}", sloped.asymmetry);
        for sys in [&s, &sloped] {
            let a = sys.matrix.to_dense();
            for i in 0..a.nrows() {
                for j in 0..a.ncols() {
                    assert_eq!(a[(i, j)], a[(j, i)]);
                }
            }
            // With hydrostatic ghost offsets and no source, the solution is the
            // hydrostatic field's discrete counterpart: positive and finite.
            let mut exact = vec![0.0; sys.row_of.len()];
            solve_direct(sys, &mut exact).unwrap();
            let params = PressureSolver {
                relative_tolerance: 1e-10,
                max_iterations: 2000,
                preconditioner: Preconditioner::IncompleteCholesky,
                singular_clusters: SingularClusterPolicy::Error,
                implementation: CgImplementation::Fused,
            };
            let mut cg = vec![0.0; sys.row_of.len()];
            solve(sys, &params, &mut cg).unwrap();
            let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(scale > 0.0);
            let err = exact
                .iter()
                .zip(&cg)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(err < 1e-6 * scale, "CG error {err} of {scale}");
        }
    }

    #[test]
    fn row_assembly_equals_faer_triplet_assembly() {
        use faer::sparse::Triplet;
        let p = tank(0.1, 0.1);
        let src = vec![0.0; p.len()];
        let s = system(
            &p,
            &surface_flags(&p, 0.1),
            &src,
            SingularClusterPolicy::Error,
        )
        .unwrap();
        // Rebuild the same sums pair by pair as triplets (duplicates summed by faer).
        let mut l = NeighbourLists::new();
        l.build(&p.position, 3.1 * L0, |i| p.kind[i] != ParticleKind::Dummy)
            .unwrap();
        let k = LatticeConstants::new(3.1, L0);
        let coef = 4.0 / (k.lambda * k.number_density);
        let mut t = Vec::new();
        for (row, &i) in s.particle_of.iter().enumerate() {
            let i = i as usize;
            for &j in l.of(i) {
                let j = j as usize;
                let r2 = (p.position[j] - p.position[i]).norm_squared();
                if p.kind[j] == ParticleKind::Dummy || r2 >= k.radius * k.radius {
                    continue;
                }
                let w = coef * weight_sq(r2, k.radius * k.radius);
                t.push(Triplet::new(row, row, w));
                if s.row_of[j] != NOT_UNKNOWN {
                    t.push(Triplet::new(row, s.row_of[j] as usize, -w));
                }
            }
        }
        let m = s.particle_of.len();
        let reference = SparseRowMat::try_new_from_triplets(m, m, &t)
            .unwrap()
            .to_dense();
        let ours = s.matrix.to_dense();
        let err = (0..m)
            .flat_map(|i| (0..m).map(move |j| (i, j)))
            .fold(0.0f64, |e, (i, j)| {
                e.max((ours[(i, j)] - reference[(i, j)]).abs())
            });
        assert!(err < 1e-9 * ours[(0, 0)], "max difference {err}");
    }

    #[test]
    fn conjugate_gradient_matches_sparse_cholesky() {
        let p = tank(0.2, 0.15);
        let src: Vec<f64> = p
            .position
            .iter()
            .map(|x| 1e4 * (x.x * 31.0).sin() + 5e3 * x.y)
            .collect();
        let s = system(
            &p,
            &surface_flags(&p, 0.15),
            &src,
            SingularClusterPolicy::Error,
        )
        .unwrap();
        let mut exact = vec![0.0; p.len()];
        solve_direct(&s, &mut exact).unwrap();
        let scale = exact.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for preconditioner in [Preconditioner::Jacobi, Preconditioner::IncompleteCholesky] {
            let mut iterations = Vec::new();
            for implementation in [CgImplementation::Fused, CgImplementation::Faer] {
                let params = PressureSolver {
                    relative_tolerance: 1e-10,
                    max_iterations: 2000,
                    preconditioner,
                    singular_clusters: SingularClusterPolicy::Error,
                    implementation,
                };
                let mut cg = vec![0.0; p.len()];
                let stats = solve(&s, &params, &mut cg).unwrap();
                assert!(stats.iterations > 0);
                assert!(stats.relative_residual <= 1e-10);
                iterations.push(stats.iterations);
                let err = exact
                    .iter()
                    .zip(&cg)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                assert!(
                    err < 1e-7 * scale,
                    "{preconditioner:?}, {implementation:?}: max error {err} of {scale}"
                );
            }
            // The same method: the loops differ only in rounding.
            assert!(
                iterations[0].abs_diff(iterations[1]) <= 1,
                "{preconditioner:?}: iterations {iterations:?}"
            );
        }
    }

    #[test]
    fn cluster_without_free_surface_is_an_error_or_pinned() {
        let p = tank(0.1, 0.1);
        let src = vec![1.0; p.len()];
        let none = vec![false; p.len()];
        let err = system(&p, &none, &src, SingularClusterPolicy::Error).unwrap_err();
        match err {
            PressureError::SingularCluster {
                particles,
                first_particle,
                ..
            } => {
                assert_eq!(first_particle, 0);
                assert_eq!(particles, p.len() - p.count(ParticleKind::Dummy));
                assert!(err.to_string().contains("touches no free surface"));
            }
            other => panic!("unexpected {other:?}"),
        }
        let s = system(&p, &none, &src, SingularClusterPolicy::PinFirstParticle).unwrap();
        assert_eq!(s.pinned, 1);
        let mut x = vec![0.0; p.len()];
        solve_direct(&s, &mut x).unwrap();
        assert!(x.iter().all(|v| v.is_finite()));
        // As free surface only when small: this tank is water sealed in by walls.
        let unknowns = p.len() - p.count(ParticleKind::Dummy);
        let small = SingularClusterPolicy::FreeSurface {
            max_particles: unknowns - 1,
        };
        assert!(matches!(
            system(&p, &none, &src, small),
            Err(PressureError::SingularCluster { .. })
        ));
        let whole = SingularClusterPolicy::FreeSurface {
            max_particles: unknowns,
        };
        let s = system(&p, &none, &src, whole).unwrap();
        assert_eq!((s.released, s.pinned, s.matrix.nrows()), (unknowns, 0, 0));
    }

    #[test]
    fn cg_that_cannot_converge_is_an_error() {
        let p = tank(0.2, 0.2);
        let src: Vec<f64> = p
            .position
            .iter()
            .map(|x| 1e4 * (x.x * 50.0).sin())
            .collect();
        let s = system(
            &p,
            &surface_flags(&p, 0.2),
            &src,
            SingularClusterPolicy::Error,
        )
        .unwrap();
        let params = PressureSolver {
            relative_tolerance: 1e-12,
            max_iterations: 3,
            preconditioner: Preconditioner::Jacobi,
            singular_clusters: SingularClusterPolicy::Error,
            implementation: CgImplementation::Fused,
        };
        for implementation in [CgImplementation::Fused, CgImplementation::Faer] {
            let params = PressureSolver {
                implementation,
                ..params
            };
            let err = solve(&s, &params, &mut vec![0.0; p.len()]).unwrap_err();
            assert!(
                matches!(err, PressureError::NoConvergence { iterations: 3, .. }),
                "{err:?}"
            );
        }
    }

    #[test]
    fn non_finite_source_names_the_particle() {
        let p = tank(0.1, 0.1);
        let mut src = vec![0.0; p.len()];
        src[5] = f64::NAN;
        let err = system(
            &p,
            &surface_flags(&p, 0.1),
            &src,
            SingularClusterPolicy::Error,
        )
        .unwrap_err();
        assert_eq!(err, PressureError::NonFiniteSource { particle: 5 });
    }
}
