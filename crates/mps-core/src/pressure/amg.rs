//! Smoothed-aggregation algebraic multigrid (Vaněk, Mandel & Brezina 1996) as the conjugate
//! gradient's preconditioner: one symmetric V-cycle per iteration.
//!
//! The hierarchy is rebuilt at every step (the matrix changes with the positions, and so
//! do the unknowns at the free surface):
//! 1. *Strength*: `j` is a strong neighbour of `i` when `-a_ij >= THETA sqrt(m_i m_j)`,
//!    `m_i = max_k -a_ik`. On the square lattice with `re = 3.1 l0` the nearest and diagonal
//!    neighbours are strong.
//! 2. *Aggregation*, greedy in three passes in row order (rows follow the particles' fill
//!    order, so aggregates are compact blobs, about nine particles on the fine level): a row
//!    whose strong neighbours are all free seeds an aggregate of itself and them; a row left
//!    over joins the aggregate of its strongest aggregated neighbour; what remains seeds
//!    aggregates of itself and its free strong neighbours. A row with no strong neighbour
//!    (an isolated drop) is an aggregate of its own.
//! 3. *Prolongation*: the aggregates' indicator vectors `P0`, smoothed by one damped Jacobi
//!    step, `P = (I - omega D^-1 A) P0`, `omega = 4 / (3 rho)`, `rho` the spectral radius of
//!    `D^-1 A` estimated by [`POWER_ITERATIONS`] power iterations.
//! 4. *Coarse matrix* `A_c = P^T A P` (Galerkin), by rows. Levels stop at [`COARSEST`]
//!    unknowns, or when an aggregation no longer halves them; the last level is solved by
//!    faer's sparse Cholesky.
//!
//! The smoother is a Chebyshev polynomial of degree [`CHEBYSHEV_DEGREE`] in `D^-1 A` on
//! `[rho / CHEBYSHEV_RATIO, 1.1 rho]`: matrix products only, so it runs in parallel with no
//! triangular sweep, and the same polynomial before and after the coarse correction keeps the
//! V-cycle symmetric (CG needs that). Aggregation is sequential and every product sums each
//! row in a fixed order, so the preconditioner does not depend on the number of threads.
//!
//! *Reuse* ([`Precondition::reuse`], when `model.amg_hierarchy_steps` > 1): the next step's
//! matrix differs little from the last, so the hierarchy may serve it: the finest level takes
//! the new matrix (its products and its diagonal), the prolongation keeps each particle's
//! row of the last setup (a particle that was no unknown then, one that has just left the
//! free surface, takes the row of its most strongly coupled neighbour that has one, or an
//! empty row, which leaves it to the smoother, if none has), and the coarse matrices,
//! the smoother's interval and the coarsest factor stay as they were. Everything is still
//! symmetric positive definite, so CG stays valid; only its iterations can grow, and the
//! caller sets up anew when they grow too far or when many unknowns are new.

use super::krylov::{block_sum, each, each2, ColumnIndex, Csr};
use super::{Precondition, PressureError};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseRowMat, SymbolicSparseRowMat};
use rayon::prelude::*;

/// Strength threshold (see the module's step 1).
pub const THETA: f64 = 0.5;
/// Largest system solved directly.
pub const COARSEST: usize = 400;
/// Most levels, the finest included.
pub const MAX_LEVELS: usize = 12;
/// Power iterations for the spectral radius of `D^-1 A` per level.
pub const POWER_ITERATIONS: usize = 6;
/// Degree of the Chebyshev smoother (matrix products per smoothing).
pub const CHEBYSHEV_DEGREE: usize = 2;
/// The smoother damps the eigenvalues of `D^-1 A` in `[rho / CHEBYSHEV_RATIO, 1.1 rho]`.
pub const CHEBYSHEV_RATIO: f64 = 4.0;

/// A reuse gives up (a new setup follows) when more than one unknown in this many has an
/// empty row in the adapted prolongation.
pub const REUSE_NEW_UNKNOWNS: usize = 10;

/// Systems below `PARALLEL_ROWS` rows are built on one thread (waking a second costs more
/// there); above, in about 16 tasks of between `MIN_CHUNK` and `MAX_CHUNK` rows (see
/// [`chunk_rows`]). Each row is built alone, so none of them changes a bit of the result.
const PARALLEL_ROWS: usize = 256;
const MIN_CHUNK: usize = 64;
const MAX_CHUNK: usize = 512;

/// Rows per parallel task for a system of `n` rows: coarse products have few rows but many
/// entries per row (in the 6000-particle run-up the Galerkin products `P^T (A P)` are half
/// of a setup, and `P^T` has about 600 rows), so they are cut finer than the fine level's.
fn chunk_rows(n: usize) -> usize {
    (n / 16).clamp(MIN_CHUNK, MAX_CHUNK)
}

/// A compressed-row matrix owned by a level.
#[derive(Debug, Default, Clone)]
struct Sparse {
    ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
}

impl Sparse {
    fn view(&self) -> Csr<'_> {
        Csr {
            row_ptr: &self.ptr,
            col: &self.col,
            val: &self.val,
        }
    }
}

/// One coarsening step: the matrix of the level above it is the caller's.
#[derive(Debug, Default)]
struct Level {
    /// `1 / a_ii` of this level's matrix.
    inv_diag: Vec<f64>,
    /// Upper end of the smoother's interval.
    lambda_max: f64,
    /// Prolongation to this level from the next coarser one (`n x n_coarse`).
    p: Sparse,
    /// Its transpose, the restriction.
    r: Sparse,
    /// Scratch: the smoother's residual and direction, the residual, the coarse
    /// right-hand side and correction.
    res: Vec<f64>,
    dir: Vec<f64>,
    tmp: Vec<f64>,
    coarse_b: Vec<f64>,
    coarse_x: Vec<f64>,
}

/// The hierarchy of one matrix.
#[derive(Default)]
pub(super) struct Amg {
    levels: Vec<Level>,
    /// `coarse[k]`: the matrix `P^T A P` of the level below `levels[k]`.
    coarse: Vec<Sparse>,
    /// Cholesky factor of the coarsest matrix (the fine one when it is small).
    coarsest: Option<Llt<usize, f64>>,
    coarsest_n: usize,
    /// Scratch of [`Precondition::reuse`]: each particle's row in the last unknowns, and
    /// the arrays the adapted prolongation and restriction are built in.
    row_of: Vec<u32>,
    spare_p: Sparse,
    spare_r: Sparse,
}

impl std::fmt::Debug for Amg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Amg")
            .field("levels", &self.sizes())
            .finish()
    }
}

impl Amg {
    /// Unknowns per level, finest first.
    pub(super) fn sizes(&self) -> Vec<usize> {
        let mut s: Vec<usize> = self.levels.iter().map(|l| l.inv_diag.len()).collect();
        s.push(self.coarsest_n);
        s
    }
}

impl Precondition for Amg {
    fn setup(&mut self, a: Csr) -> Result<(), PressureError> {
        let mut used = 0;
        loop {
            let m = if used == 0 {
                a
            } else {
                self.coarse[used - 1].view()
            };
            let n = m.n();
            if n <= COARSEST || used + 1 >= MAX_LEVELS {
                break;
            }
            let is_strong = strength(m);
            let aggregate = aggregates(m, &is_strong);
            let n_coarse = aggregate.iter().max().map_or(0, |&k| k as usize + 1);
            if 2 * n_coarse > n {
                break;
            }
            let mut level = self
                .levels
                .get_mut(used)
                .map(std::mem::take)
                .unwrap_or_default();
            if !inverse_diagonal(m, &mut level.inv_diag) {
                return Err(PressureError::NotPositiveDefinite);
            }
            let rho = spectral_radius(m, &level.inv_diag);
            level.lambda_max = 1.1 * rho;
            level.p = smoothed_prolongation(m, &is_strong, &aggregate, n_coarse, rho);
            level.r = transpose(&level.p, n_coarse);
            let coarse = product(
                level.r.view(),
                product(m, level.p.view(), n_coarse).view(),
                n_coarse,
            );
            for v in [&mut level.res, &mut level.dir, &mut level.tmp] {
                v.resize(n, 0.0);
            }
            for v in [&mut level.coarse_b, &mut level.coarse_x] {
                v.resize(n_coarse, 0.0);
            }
            if used < self.levels.len() {
                (self.levels[used], self.coarse[used]) = (level, coarse);
            } else {
                self.levels.push(level);
                self.coarse.push(coarse);
            }
            used += 1;
        }
        self.levels.truncate(used);
        self.coarse.truncate(used);
        let m = if used == 0 {
            a
        } else {
            self.coarse[used - 1].view()
        };
        self.coarsest_n = m.n();
        self.coarsest = None;
        if m.n() > 0 {
            let symbolic = SymbolicSparseRowMat::new_checked(
                m.n(),
                m.n(),
                m.row_ptr.to_vec(),
                None,
                m.col.to_vec(),
            );
            let mat = SparseRowMat::new(symbolic, m.val.to_vec());
            // Symmetric up to rounding; the factor reads the lower triangle of the
            // transpose (a column-major view), i.e. the upper one of the rows.
            let llt = mat
                .as_ref()
                .transpose()
                .sp_cholesky(faer::Side::Lower)
                .map_err(|_| PressureError::NotPositiveDefinite)?;
            self.coarsest = Some(llt);
        }
        Ok(())
    }

    fn reuse(&mut self, a: Csr, unknowns: &[u32], last: &[u32]) -> bool {
        const NONE: u32 = u32::MAX;
        let n = a.n();
        assert_eq!(unknowns.len(), n, "one particle per row");
        // A one-level hierarchy is the factor of the last matrix: nothing to adapt.
        let Some(level) = self.levels.first_mut() else {
            return false;
        };
        if level.p.ptr.len() != last.len() + 1 {
            return false;
        }
        let particles = unknowns
            .iter()
            .chain(last)
            .max()
            .map_or(0, |&i| i as usize + 1);
        self.row_of.clear();
        self.row_of.resize(particles, NONE);
        for (r, &i) in last.iter().enumerate() {
            self.row_of[i as usize] = r as u32;
        }
        let p = &mut self.spare_p;
        p.ptr.clear();
        p.col.clear();
        p.val.clear();
        p.ptr.push(0);
        let mut empty = 0;
        for (row, &i) in unknowns.iter().enumerate() {
            let mut r = self.row_of[i as usize];
            if r == NONE {
                // A new unknown (just below the free surface) takes the row of its most
                // strongly coupled neighbour that has one: the coarse space reaches it as
                // it reaches that neighbour.
                let mut best = 0.0;
                for q in a.row_ptr[row]..a.row_ptr[row + 1] {
                    let c = a.col[q];
                    let w = -a.val[q];
                    let src = self.row_of[unknowns[c] as usize];
                    if c != row && src != NONE && w > best {
                        (best, r) = (w, src);
                    }
                }
            }
            if r != NONE {
                let range = level.p.ptr[r as usize]..level.p.ptr[r as usize + 1];
                p.col.extend_from_slice(&level.p.col[range.clone()]);
                p.val.extend_from_slice(&level.p.val[range]);
            }
            if p.col.len() == *p.ptr.last().expect("starts with 0") {
                empty += 1;
            }
            p.ptr.push(p.col.len());
        }
        if empty * REUSE_NEW_UNKNOWNS > n {
            return false;
        }
        // (A failed reuse is followed by a setup, which rewrites the diagonal.)
        if !inverse_diagonal(a, &mut level.inv_diag) {
            return false;
        }
        std::mem::swap(&mut level.p, &mut self.spare_p);
        transpose_into(&level.p, level.coarse_b.len(), &mut self.spare_r);
        std::mem::swap(&mut level.r, &mut self.spare_r);
        for v in [&mut level.res, &mut level.dir, &mut level.tmp] {
            v.resize(n, 0.0);
        }
        true
    }

    fn apply(&mut self, a: Csr<u32>, r: &[f64], z: &mut [f64]) {
        cycle(
            &mut self.levels,
            &self.coarse,
            self.coarsest.as_ref(),
            a,
            r,
            z,
        );
    }
}

/// `x = V(b)`: one V-cycle from the first of `levels`, whose matrix is `m`.
fn cycle<I: ColumnIndex>(
    levels: &mut [Level],
    coarse: &[Sparse],
    coarsest: Option<&Llt<usize, f64>>,
    m: Csr<I>,
    b: &[f64],
    x: &mut [f64],
) {
    let Some((level, below)) = levels.split_first_mut() else {
        if let Some(llt) = coarsest {
            let mut rhs = faer::Mat::<f64>::from_fn(b.len(), 1, |i, _| b[i]);
            llt.solve_in_place(rhs.as_mut());
            for (i, v) in x.iter_mut().enumerate() {
                *v = rhs[(i, 0)];
            }
        }
        return;
    };
    each(x, |_, v| *v = 0.0);
    chebyshev(m, level, b, x, true);
    // The residual, restricted, solved for on the level below, and prolonged back.
    m.mul(x, &mut level.tmp);
    each(&mut level.tmp, |i, t| *t = b[i] - *t);
    level.r.view().mul(&level.tmp, &mut level.coarse_b);
    cycle(
        below,
        &coarse[1..],
        coarsest,
        coarse[0].view(),
        &level.coarse_b,
        &mut level.coarse_x,
    );
    level.p.view().mul(&level.coarse_x, &mut level.tmp);
    let tmp = &level.tmp;
    each(x, |i, x| *x += tmp[i]);
    chebyshev(m, level, b, x, false);
}

/// `CHEBYSHEV_DEGREE` steps of the Chebyshev iteration for `m x = b` preconditioned by the
/// diagonal, from `x` (Saad, *Iterative Methods for Sparse Linear Systems*, alg. 12.1).
fn chebyshev<I: ColumnIndex>(
    m: Csr<I>,
    level: &mut Level,
    b: &[f64],
    x: &mut [f64],
    x_is_zero: bool,
) {
    let upper = level.lambda_max;
    let lower = upper / (1.1 * CHEBYSHEV_RATIO);
    let theta = 0.5 * (upper + lower);
    let delta = 0.5 * (upper - lower);
    let sigma = theta / delta;
    let mut rho = 1.0 / sigma;
    let (res, dir, tmp) = (&mut level.res, &mut level.dir, &mut level.tmp);
    let inv_diag = &level.inv_diag;
    if x_is_zero {
        each2(res, dir, |i, res, dir| {
            *res = inv_diag[i] * b[i];
            *dir = *res / theta;
        });
    } else {
        m.mul(x, tmp);
        let tmp = &*tmp;
        each2(res, dir, |i, res, dir| {
            *res = inv_diag[i] * (b[i] - tmp[i]);
            *dir = *res / theta;
        });
    }
    for step in 1..=CHEBYSHEV_DEGREE {
        let d = &*dir;
        each(x, |i, x| *x += d[i]);
        if step == CHEBYSHEV_DEGREE {
            break;
        }
        m.mul(dir, tmp);
        let rho_new = 1.0 / (2.0 * sigma - rho);
        let (c_dir, c_res) = (rho_new * rho, 2.0 * rho_new / delta);
        let tmp = &*tmp;
        each2(res, dir, |i, res, dir| {
            *res -= inv_diag[i] * tmp[i];
            *dir = c_dir * *dir + c_res * *res;
        });
        rho = rho_new;
    }
}

/// `1 / m_ii` into `out`; `false` where a diagonal entry is not positive and finite.
fn inverse_diagonal(m: Csr, out: &mut Vec<f64>) -> bool {
    out.clear();
    out.extend((0..m.n()).map(|i| 1.0 / m.diagonal(i)));
    out.iter().all(|d| d.is_finite() && *d > 0.0)
}

/// Which entries of `m` are strong connections (module step 1; the diagonal is not).
fn strength(m: Csr) -> Vec<bool> {
    let n = m.n();
    let strongest_of = |i: usize| {
        (m.row_ptr[i]..m.row_ptr[i + 1])
            .filter(|&p| m.col[p] != i)
            .map(|p| -m.val[p])
            .fold(0.0, f64::max)
    };
    let strongest: Vec<f64> = if n < PARALLEL_ROWS {
        (0..n).map(strongest_of).collect()
    } else {
        let chunk = chunk_rows(n);
        (0..n)
            .into_par_iter()
            .with_min_len(chunk)
            .map(strongest_of)
            .collect()
    };
    let mut strong = vec![false; m.col.len()];
    // Rows in chunks, each with its own piece of `strong`.
    let rows = |rows: std::ops::Range<usize>, out: &mut [bool]| {
        let base = m.row_ptr[rows.start];
        for i in rows {
            for p in m.row_ptr[i]..m.row_ptr[i + 1] {
                let j = m.col[p];
                let w = -m.val[p];
                out[p - base] =
                    j != i && w > 0.0 && w >= THETA * (strongest[i] * strongest[j]).sqrt();
            }
        }
    };
    if n < PARALLEL_ROWS {
        rows(0..n, &mut strong);
    } else {
        let chunk = chunk_rows(n);
        crate::pieces(&mut strong, m.row_ptr, chunk)
            .into_par_iter()
            .for_each(|(first, out)| rows(first..(first + chunk).min(n), out));
    }
    strong
}

/// The three-pass aggregation (module step 2) over the strong connections: the aggregate
/// of each row, numbered from zero in order of creation.
fn aggregates(m: Csr, is_strong: &[bool]) -> Vec<u32> {
    const FREE: u32 = u32::MAX;
    let n = m.n();
    let strong = |i: usize| {
        (m.row_ptr[i]..m.row_ptr[i + 1])
            .filter(|&p| is_strong[p])
            .map(move |p| (m.col[p], -m.val[p]))
    };
    let mut agg = vec![FREE; n];
    let mut count = 0u32;
    // Pass 1: seeds whose strong neighbourhood is free.
    for i in 0..n {
        if agg[i] == FREE && strong(i).all(|(j, _)| agg[j] == FREE) && strong(i).next().is_some() {
            agg[i] = count;
            for (j, _) in strong(i) {
                agg[j] = count;
            }
            count += 1;
        }
    }
    // Pass 2: the rest join their strongest neighbour's aggregate of pass 1.
    let first = agg.clone();
    for i in 0..n {
        if agg[i] == FREE {
            let best = strong(i).filter(|&(j, _)| first[j] != FREE).fold(
                None,
                |best: Option<(usize, f64)>, (j, w)| match best {
                    Some((_, bw)) if bw >= w => best,
                    _ => Some((j, w)),
                },
            );
            if let Some((j, _)) = best {
                agg[i] = first[j];
            }
        }
    }
    // Pass 3: what remains seeds aggregates with its free strong neighbours.
    for i in 0..n {
        if agg[i] == FREE {
            agg[i] = count;
            for (j, _) in strong(i) {
                if agg[j] == FREE {
                    agg[j] = count;
                }
            }
            count += 1;
        }
    }
    agg
}

/// Spectral radius of `D^-1 A` by power iteration from a fixed start (an estimate from
/// below; the callers widen it by 10%).
fn spectral_radius(m: Csr, inv_diag: &[f64]) -> f64 {
    let n = m.n();
    // A fixed, rough start vector: all modes present, nothing random.
    let mut v: Vec<f64> = (0..n)
        .map(|i| 1.0 + ((i.wrapping_mul(2_654_435_761) >> 7) % 1000) as f64 / 1000.0)
        .collect();
    let mut w = vec![0.0; n];
    let mut rho = 0.0;
    for _ in 0..POWER_ITERATIONS {
        let norm = block_sum(n, |k| v[k].iter().map(|x| x * x).sum::<f64>()).sqrt();
        if norm == 0.0 {
            break;
        }
        v.iter_mut().for_each(|x| *x /= norm);
        m.mul(&v, &mut w);
        w.iter_mut().zip(inv_diag).for_each(|(w, d)| *w *= d);
        rho = block_sum(n, |k| w[k].iter().map(|x| x * x).sum::<f64>()).sqrt();
        std::mem::swap(&mut v, &mut w);
    }
    rho
}

/// `P = (I - omega D^-1 A) P0` with `P0` the aggregates' indicator vectors: row `i` has
/// `delta_{c agg(i)} - omega a_ij / a_ii` summed over the aggregates `c` of its columns.
fn smoothed_prolongation(
    m: Csr,
    is_strong: &[bool],
    aggregate: &[u32],
    n_coarse: usize,
    rho: f64,
) -> Sparse {
    let omega = 4.0 / (3.0 * rho);
    by_rows(m.n(), n_coarse, |i, acc| {
        let range = m.row_ptr[i]..m.row_ptr[i + 1];
        // The filtered matrix: weak entries lumped into the diagonal.
        let diag: f64 = range
            .clone()
            .filter(|&p| !is_strong[p])
            .map(|p| m.val[p])
            .sum();
        let s = -omega / diag;
        acc.add(aggregate[i] as usize, 1.0 + s * diag);
        for p in range.filter(|&p| is_strong[p]) {
            acc.add(aggregate[m.col[p]] as usize, s * m.val[p]);
        }
    })
}

/// `a b` (`b` with `ncols` columns), by rows in Gustavson's order.
fn product(a: Csr, b: Csr, ncols: usize) -> Sparse {
    by_rows(a.n(), ncols, |i, acc| {
        for p in a.row_ptr[i]..a.row_ptr[i + 1] {
            let (k, v) = (a.col[p], a.val[p]);
            for q in b.row_ptr[k]..b.row_ptr[k + 1] {
                acc.add(b.col[q], v * b.val[q]);
            }
        }
    })
}

/// The transpose of `m` (`ncols` columns), rows with sorted columns.
fn transpose(m: &Sparse, ncols: usize) -> Sparse {
    let mut out = Sparse::default();
    transpose_into(m, ncols, &mut out);
    out
}

/// [`transpose`] into the arrays of `out`.
fn transpose_into(m: &Sparse, ncols: usize, out: &mut Sparse) {
    let Sparse { ptr, col, val } = out;
    ptr.clear();
    ptr.resize(ncols + 1, 0);
    for &c in &m.col {
        ptr[c + 1] += 1;
    }
    for c in 0..ncols {
        ptr[c + 1] += ptr[c];
    }
    let mut fill = ptr.clone();
    col.clear();
    col.resize(m.col.len(), 0);
    val.clear();
    val.resize(m.col.len(), 0.0);
    for r in 0..m.ptr.len() - 1 {
        for p in m.ptr[r]..m.ptr[r + 1] {
            let c = m.col[p];
            col[fill[c]] = r;
            val[fill[c]] = m.val[p];
            fill[c] += 1;
        }
    }
}

/// A dense accumulator for one sparse row: values by column, the columns touched in order
/// of first touch, and per column the (row + 1) that last touched it.
struct Accumulator {
    value: Vec<f64>,
    stamp: Vec<usize>,
    row: usize,
    touched: Vec<usize>,
}

impl Accumulator {
    #[inline]
    fn add(&mut self, c: usize, v: f64) {
        if self.stamp[c] != self.row {
            self.stamp[c] = self.row;
            self.value[c] = 0.0;
            self.touched.push(c);
        }
        self.value[c] += v;
    }
}

/// Builds a matrix of `n` rows and `ncols` columns row by row: `row(i, acc)` adds the
/// entries of row `i`, which are then sorted by column (an entry that cancels to zero is
/// kept). Rows are built in parallel chunks and joined in order: each row's sums run in
/// the order `row` adds them, whatever the threads.
fn by_rows(n: usize, ncols: usize, row: impl Fn(usize, &mut Accumulator) + Sync + Send) -> Sparse {
    let accumulator = || Accumulator {
        value: vec![0.0; ncols],
        stamp: vec![0; ncols],
        row: 0,
        touched: Vec::new(),
    };
    // One accumulator serves many chunks: its stamps are rows + 1, which no two rows share.
    let build = |acc: &mut Accumulator, range: std::ops::Range<usize>| {
        let (mut len, mut col, mut val) = (Vec::with_capacity(range.len()), Vec::new(), Vec::new());
        for i in range {
            acc.row = i + 1;
            row(i, acc);
            acc.touched.sort_unstable();
            len.push(acc.touched.len());
            for &c in &acc.touched {
                col.push(c);
                val.push(acc.value[c]);
            }
            acc.touched.clear();
        }
        (len, col, val)
    };
    // One thread (a small system, or a pool of one): one piece, moved, not copied.
    let parts: Vec<_> = if n < PARALLEL_ROWS || rayon::current_num_threads() == 1 {
        vec![build(&mut accumulator(), 0..n)]
    } else {
        let chunk = chunk_rows(n);
        let chunks: Vec<_> = (0..n.div_ceil(chunk))
            .map(|c| c * chunk..((c + 1) * chunk).min(n))
            .collect();
        chunks
            .into_par_iter()
            .map_init(accumulator, |acc, c| build(acc, c))
            .collect()
    };
    let mut ptr = Vec::with_capacity(n + 1);
    ptr.push(0);
    for l in parts.iter().flat_map(|p| &p.0) {
        ptr.push(ptr[ptr.len() - 1] + l);
    }
    let (col, val) = if parts.len() == 1 {
        let (_, col, val) = parts.into_iter().next().expect("one part");
        (col, val)
    } else {
        let nnz = ptr[n];
        let (mut col, mut val) = (Vec::with_capacity(nnz), Vec::with_capacity(nnz));
        for (_, c, v) in parts {
            col.extend(c);
            val.extend(v);
        }
        (col, val)
    };
    Sparse { ptr, col, val }
}
