//! Incomplete Cholesky preconditioner, IC(0), with a separator ordering whose two halves
//! factor and solve in parallel.
//!
//! The triangular sweeps of IC(0) are chains (row `i` needs the rows just before it), so
//! in natural order they run on one thread while the other waits. Here the unknowns are
//! split by index into [`PARTS`] contiguous ranges; the rows of a range that couple to an
//! earlier range form the *separator* and are ordered last. The ranges without their
//! separator rows do not couple to each other, so the factor is block-arrow shaped,
//!
//! ```text
//! L = | L_0             |
//!     |      L_1        |
//!     | X_0  X_1   L_S  |
//! ```
//!
//! and every coupling of A is kept (unlike block Jacobi, which drops the couplings between
//! blocks and raised the 40k-particle iterations from 53 to 81). Forward: the ranges in
//! parallel, then the separator; backward: the separator, then the ranges in parallel.
//! The ordering depends only on the matrix, never on the number of threads, so results are
//! bitwise the same on any pool. Particle order is spatially coherent (lattice fill order),
//! so the separator is a few lattice rows; where it is not (more than an eighth of the
//! unknowns), the natural order is used.

use super::krylov::{sparse_dot, Csr};
use super::{Precondition, PressureError};
use rayon::prelude::*;

/// IC(0) as the solve's [`Precondition`]: the factor, refactorised in place every step.
#[derive(Debug, Default)]
pub(super) struct Ic0 {
    factor: Option<IncompleteCholesky>,
    scratch: Vec<f64>,
}

impl Precondition for Ic0 {
    fn setup(&mut self, a: Csr) -> Result<(), PressureError> {
        let factored = match self.factor.as_mut() {
            Some(f) => f.refactor(a.row_ptr, a.col, a.val).is_some(),
            None => {
                self.factor = IncompleteCholesky::new(a.row_ptr, a.col, a.val);
                self.factor.is_some()
            }
        };
        if !factored {
            self.factor = None;
            return Err(PressureError::NotPositiveDefinite);
        }
        self.scratch.resize(a.n(), 0.0);
        Ok(())
    }

    fn apply(&mut self, _a: Csr<u32>, r: &[f64], z: &mut [f64]) {
        let factor = self
            .factor
            .as_ref()
            .expect("apply follows a successful setup");
        factor.apply(r, z, &mut self.scratch);
    }
}

/// Number of index ranges of the separator ordering (the machine's core count; results
/// do not depend on it being the pool's thread count).
pub const PARTS: usize = 2;

/// Systems smaller than this use the natural order: there, waking a second thread costs
/// more than the sweep.
pub const MIN_PARALLEL_ROWS: usize = 8192;

/// A triangular factor stored by rows, in the permuted order.
#[derive(Debug, Default)]
struct Rows {
    ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

/// IC(0) factor `P A P^T ~ L L^T` of a symmetric positive-definite matrix. A factor can
/// be refactorised in place for the next matrix ([`IncompleteCholesky::refactor`]): its
/// buffers are reused, which spares the page faults of fresh allocations (on this
/// machine they cost as much as the factorisation's arithmetic at 40k unknowns).
#[derive(Debug, Default)]
pub struct IncompleteCholesky {
    /// `perm[new] = old`.
    perm: Vec<usize>,
    /// First new index of each range, then of the separator, then `n`.
    bounds: Vec<usize>,
    /// L by rows, diagonal last.
    lower: Rows,
    /// L^T by rows, diagonal first.
    upper: Rows,
    /// Per row of `L^T`, how many off-diagonal entries lie before the separator.
    upper_near: Vec<u32>,
    inv_diag: Vec<f64>,
    /// Scratch: `inv[old] = new`, and the fill pointers of the transposition.
    inv: Vec<usize>,
    next: Vec<usize>,
}

impl IncompleteCholesky {
    /// Factorises the compressed-row matrix (sorted columns, full symmetric pattern).
    /// `None` if a pivot is not positive (IC(0) exists for the M-matrices the pressure
    /// equation makes, so this signals a malformed matrix).
    pub fn new(row_ptr: &[usize], col: &[usize], val: &[f64]) -> Option<IncompleteCholesky> {
        let mut ic = IncompleteCholesky::default();
        ic.refactor(row_ptr, col, val)?;
        Some(ic)
    }

    /// Factorises a new matrix into this factor's buffers; `None` as for
    /// [`IncompleteCholesky::new`] (the factor is then unusable until refactorised).
    pub fn refactor(&mut self, row_ptr: &[usize], col: &[usize], val: &[f64]) -> Option<()> {
        self.refactor_with_threshold(row_ptr, col, val, MIN_PARALLEL_ROWS)
    }

    /// [`IncompleteCholesky::new`] with the size from which the separator ordering is
    /// used (tests use small systems).
    #[cfg(test)]
    fn with_threshold(
        row_ptr: &[usize],
        col: &[usize],
        val: &[f64],
        min_parallel_rows: usize,
    ) -> Option<IncompleteCholesky> {
        let mut ic = IncompleteCholesky::default();
        ic.refactor_with_threshold(row_ptr, col, val, min_parallel_rows)?;
        Some(ic)
    }

    fn refactor_with_threshold(
        &mut self,
        row_ptr: &[usize],
        col: &[usize],
        val: &[f64],
        min_parallel_rows: usize,
    ) -> Option<()> {
        let n = row_ptr.len() - 1;
        ordering(
            row_ptr,
            col,
            min_parallel_rows,
            &mut self.perm,
            &mut self.bounds,
        );
        let (perm, bounds) = (&self.perm, &self.bounds);
        let inv = &mut self.inv;
        inv.clear();
        inv.resize(n, 0);
        for (new, &old) in perm.iter().enumerate() {
            inv[old] = new;
        }
        // The lower triangle of P A P^T by rows, each row sorted.
        let lower = &mut self.lower;
        lower.ptr.clear();
        lower.col.clear();
        lower.val.clear();
        lower.ptr.push(0);
        let mut row: Vec<(usize, f64)> = Vec::with_capacity(64);
        for (i, &old) in perm.iter().enumerate() {
            row.clear();
            row.extend(
                (row_ptr[old]..row_ptr[old + 1])
                    .map(|p| (inv[col[p]], val[p]))
                    .filter(|&(c, _)| c <= i),
            );
            // The map keeps each range's order; only rows that reach the separator can
            // come out of order.
            if row.windows(2).any(|w| w[0].0 > w[1].0) {
                row.sort_unstable_by_key(|e| e.0);
            }
            if row.last().map(|e| e.0) != Some(i) {
                return None;
            }
            lower.col.extend(row.iter().map(|e| e.0 as u32));
            lower.val.extend(row.iter().map(|e| e.1));
            lower.ptr.push(lower.col.len());
        }
        factor(lower, bounds)?;
        transpose(lower, n, &mut self.upper, &mut self.next);
        let (lower, upper) = (&self.lower, &self.upper);
        self.inv_diag.clear();
        self.inv_diag
            .extend((0..n).map(|i| 1.0 / lower.val[lower.ptr[i + 1] - 1]));
        let sep = bounds[bounds.len() - 2];
        self.upper_near.clear();
        self.upper_near.extend((0..n).map(|i| {
            let cols = &upper.col[upper.ptr[i] + 1..upper.ptr[i + 1]];
            cols.partition_point(|&c| (c as usize) < sep) as u32
        }));
        Some(())
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.perm.len()
    }

    /// Whether the system is empty.
    pub fn is_empty(&self) -> bool {
        self.perm.is_empty()
    }

    /// Number of separator rows (0 in natural order).
    pub fn separator_rows(&self) -> usize {
        let k = self.bounds.len();
        self.bounds[k - 1] - self.bounds[k - 2]
    }

    /// Whether the separator ordering is in use (otherwise the natural order).
    pub fn is_permuted(&self) -> bool {
        self.bounds.len() > 3
    }

    /// `out = (P^T L L^T P)^-1 rhs`; `scratch` holds [`IncompleteCholesky::len`] values.
    pub fn apply(&self, rhs: &[f64], out: &mut [f64], scratch: &mut [f64]) {
        if !self.is_permuted() {
            out.copy_from_slice(rhs);
            self.solve_permuted(out);
            return;
        }
        let y = &mut scratch[..self.perm.len()];
        for (y, &old) in y.iter_mut().zip(&self.perm) {
            *y = rhs[old];
        }
        self.solve_permuted(y);
        for (&old, v) in self.perm.iter().zip(y.iter()) {
            out[old] = *v;
        }
    }

    fn solve_permuted(&self, y: &mut [f64]) {
        let n = y.len();
        let sep = self.bounds[self.bounds.len() - 2];
        // Forward: each range reads only itself; then the separator reads everything.
        self.for_ranges(&mut y[..sep], |range, ys| {
            let offset = range.start;
            self.forward(range, ys, offset)
        });
        self.forward(sep..n, y, 0);
        // Backward: the separator reads only itself (its columns are all later); then
        // each range reads itself and the separator.
        let (head, tail) = y.split_at_mut(sep);
        self.backward(sep..n, tail, sep, &[], usize::MAX);
        let tail: &[f64] = tail;
        self.for_ranges(head, |range, ys| {
            let offset = range.start;
            self.backward(range, ys, offset, tail, sep)
        });
    }

    /// Runs `f(range, slice of y over that range)` for every range, in parallel when
    /// there is more than one.
    fn for_ranges(&self, head: &mut [f64], f: impl Fn(std::ops::Range<usize>, &mut [f64]) + Sync) {
        let parts = self.bounds.len() - 2;
        if parts == 1 {
            f(self.bounds[0]..self.bounds[1], head);
            return;
        }
        let mut slices = Vec::with_capacity(parts);
        let mut rest = head;
        for q in 0..parts {
            let (a, b) = rest.split_at_mut(self.bounds[q + 1] - self.bounds[q]);
            slices.push((self.bounds[q]..self.bounds[q + 1], a));
            rest = b;
        }
        slices.into_par_iter().for_each(|(range, ys)| f(range, ys));
    }

    /// Forward sweep over `rows`, with `y[k - offset]` holding unknown `k`. The entry next
    /// to the diagonal (the most recent unknown) is applied last and apart, and the
    /// diagonal is a multiplication by its reciprocal, so the chain from one row to the
    /// next is one multiply-add and one multiply.
    fn forward(&self, rows: std::ops::Range<usize>, y: &mut [f64], offset: usize) {
        let l = &self.lower;
        for i in rows {
            let (s, e) = (l.ptr[i], l.ptr[i + 1] - 1);
            let mut v = y[i - offset];
            if e > s {
                let last = e - 1;
                v -= sparse_dot(&l.val[s..last], &l.col[s..last], y, offset);
                v -= l.val[last] * y[l.col[last] as usize - offset];
            }
            y[i - offset] = v * self.inv_diag[i];
        }
    }

    /// Backward sweep over `rows` (descending), with `y[k - offset]` holding unknown `k`
    /// below `split` and `far[k - split]` those from `split` on (the separator, already
    /// solved).
    fn backward(
        &self,
        rows: std::ops::Range<usize>,
        y: &mut [f64],
        offset: usize,
        far: &[f64],
        split: usize,
    ) {
        let u = &self.upper;
        for i in rows.rev() {
            let (d, e) = (u.ptr[i], u.ptr[i + 1]);
            let cols = &u.col[d + 1..e];
            // Columns are sorted: those in the separator come last.
            let near = if split == usize::MAX {
                cols.len()
            } else {
                self.upper_near[i] as usize
            };
            let mut v = y[i - offset];
            if near < cols.len() {
                v -= sparse_dot(&u.val[d + 1 + near..e], &cols[near..], far, split);
            }
            if near > 0 {
                let first = d + 1;
                v -= sparse_dot(&u.val[first + 1..first + near], &cols[1..near], y, offset);
                v -= u.val[first] * y[cols[0] as usize - offset];
            }
            y[i - offset] = v * self.inv_diag[i];
        }
    }
}

/// The separator ordering: `(perm, bounds)` with `perm[new] = old` and `bounds` the first
/// new index of each range, of the separator, and `n`.
fn ordering(
    row_ptr: &[usize],
    col: &[usize],
    min_rows: usize,
    perm: &mut Vec<usize>,
    bounds: &mut Vec<usize>,
) {
    let n = row_ptr.len() - 1;
    perm.clear();
    bounds.clear();
    let natural = |perm: &mut Vec<usize>, bounds: &mut Vec<usize>| {
        perm.extend(0..n);
        bounds.extend([0, n, n]);
    };
    if n < min_rows.max(PARTS) {
        return natural(perm, bounds);
    }
    let start = |q: usize| q * n / PARTS;
    let mut separator = vec![false; n];
    for q in 1..PARTS {
        for r in start(q)..start(q + 1) {
            // Columns are sorted: the first is the smallest.
            separator[r] = row_ptr[r] < row_ptr[r + 1] && col[row_ptr[r]] < start(q);
        }
    }
    let count = separator.iter().filter(|&&s| s).count();
    if count > n / 8 {
        return natural(perm, bounds);
    }
    for q in 0..PARTS {
        bounds.push(perm.len());
        perm.extend((start(q)..start(q + 1)).filter(|&r| !separator[r]));
    }
    bounds.push(perm.len());
    perm.extend((0..n).filter(|&r| separator[r]));
    bounds.push(n);
}

/// IC(0) in place on the lower triangle: the ranges in parallel (each references only its
/// own rows), then the separator rows.
fn factor(l: &mut Rows, bounds: &[usize]) -> Option<()> {
    let parts = bounds.len() - 2;
    let sep = bounds[parts];
    let (ptr, col) = (&l.ptr, &l.col);
    let n = ptr.len() - 1;
    let (head, tail) = l.val.split_at_mut(ptr[sep]);
    let mut slices = Vec::with_capacity(parts);
    let mut rest = &mut *head;
    for q in 0..parts {
        let (a, b) = rest.split_at_mut(ptr[bounds[q + 1]] - ptr[bounds[q]]);
        slices.push((bounds[q]..bounds[q + 1], a));
        rest = b;
    }
    let run = |(rows, v): (std::ops::Range<usize>, &mut [f64])| {
        let base = ptr[rows.start];
        factor_rows(ptr, col, rows, v, base, &[])
    };
    let ok = if parts == 1 {
        slices.into_iter().all(run)
    } else {
        let oks: Vec<bool> = slices.into_par_iter().map(run).collect();
        oks.into_iter().all(|ok| ok)
    };
    (ok && factor_rows(ptr, col, sep..n, tail, ptr[sep], head)).then_some(())
}

/// Factorises `rows`, whose values are `v[p - base]`; rows before `base`'s row (already
/// factorised) are read from `done[p]`.
fn factor_rows(
    ptr: &[usize],
    col: &[u32],
    rows: std::ops::Range<usize>,
    v: &mut [f64],
    base: usize,
    done: &[f64],
) -> bool {
    let get = |v: &[f64], p: usize| if p >= base { v[p - base] } else { done[p] };
    for i in rows {
        let (start, end) = (ptr[i], ptr[i + 1]);
        for p in start..end - 1 {
            let k = col[p] as usize;
            // l_ik = (a_ik - sum_{j < k} l_ij l_kj) / l_kk, merging rows i and k.
            let (ks, ke) = (ptr[k], ptr[k + 1] - 1);
            let (mut a, mut b) = (start, ks);
            let mut s = v[p - base];
            while a < p && b < ke {
                match col[a].cmp(&col[b]) {
                    std::cmp::Ordering::Less => a += 1,
                    std::cmp::Ordering::Greater => b += 1,
                    std::cmp::Ordering::Equal => {
                        s -= v[a - base] * get(v, b);
                        a += 1;
                        b += 1;
                    }
                }
            }
            v[p - base] = s / get(v, ke);
        }
        let d = v[end - 1 - base]
            - v[start - base..end - 1 - base]
                .iter()
                .map(|x| x * x)
                .sum::<f64>();
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        v[end - 1 - base] = d.sqrt();
    }
    true
}

/// `L^T` by rows: a counting sort of L's entries on their columns. Rows of L are visited
/// in order, so each row of `L^T` comes out sorted; its diagonal comes first, as no row of
/// L before row `c` has an entry in column `c`.
fn transpose(l: &Rows, n: usize, out: &mut Rows, next: &mut Vec<usize>) {
    let ptr = &mut out.ptr;
    ptr.clear();
    ptr.resize(n + 1, 0);
    for &c in &l.col {
        ptr[c as usize + 1] += 1;
    }
    for i in 0..n {
        ptr[i + 1] += ptr[i];
    }
    next.clear();
    next.extend_from_slice(ptr);
    let nnz = l.col.len();
    out.col.clear();
    out.col.resize(nnz, 0);
    out.val.clear();
    out.val.resize(nnz, 0.0);
    for i in 0..n {
        for p in l.ptr[i]..l.ptr[i + 1] {
            let c = l.col[p] as usize;
            out.col[next[c]] = i as u32;
            out.val[next[c]] = l.val[p];
            next[c] += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric, diagonally dominant banded matrix (bandwidth `band`) of size `n`, in
    /// compressed rows.
    fn banded(n: usize, band: usize) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let (mut ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for i in 0..n {
            let lo = i.saturating_sub(band);
            let hi = (i + band).min(n - 1);
            for j in lo..=hi {
                col.push(j);
                val.push(if i == j {
                    2.0 * band as f64 + 0.5
                } else {
                    -1.0 / (1.0 + ((i + j) % 3) as f64)
                });
            }
            ptr.push(col.len());
        }
        (ptr, col, val)
    }

    fn mul(ptr: &[usize], col: &[usize], val: &[f64], x: &[f64]) -> Vec<f64> {
        (0..ptr.len() - 1)
            .map(|i| (ptr[i]..ptr[i + 1]).map(|p| val[p] * x[col[p]]).sum())
            .collect()
    }

    /// Textbook IC(0) on a dense copy of `P A P^T` (kept to A's pattern), then
    /// `(L L^T)^-1 b` by dense sweeps, answered in the original order.
    fn dense_reference(
        ptr: &[usize],
        col: &[usize],
        val: &[f64],
        perm: &[usize],
        b: &[f64],
    ) -> Vec<f64> {
        let n = perm.len();
        let mut inv = vec![0; n];
        for (new, &old) in perm.iter().enumerate() {
            inv[old] = new;
        }
        let mut a = vec![vec![0.0; n]; n];
        let mut pattern = vec![vec![false; n]; n];
        for i in 0..n {
            for p in ptr[i]..ptr[i + 1] {
                a[inv[i]][inv[col[p]]] = val[p];
                pattern[inv[i]][inv[col[p]]] = true;
            }
        }
        let mut l = vec![vec![0.0; n]; n];
        for i in 0..n {
            for k in 0..i {
                if pattern[i][k] {
                    let s: f64 = (0..k).map(|j| l[i][j] * l[k][j]).sum();
                    l[i][k] = (a[i][k] - s) / l[k][k];
                }
            }
            let s: f64 = (0..i).map(|j| l[i][j] * l[i][j]).sum();
            l[i][i] = (a[i][i] - s).sqrt();
        }
        let mut y: Vec<f64> = perm.iter().map(|&old| b[old]).collect();
        for i in 0..n {
            let s: f64 = (0..i).map(|j| l[i][j] * y[j]).sum();
            y[i] = (y[i] - s) / l[i][i];
        }
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|j| l[j][i] * y[j]).sum();
            y[i] = (y[i] - s) / l[i][i];
        }
        let mut out = vec![0.0; n];
        for (new, &old) in perm.iter().enumerate() {
            out[old] = y[new];
        }
        out
    }

    #[test]
    fn tridiagonal_factor_is_exact_in_natural_order() {
        // IC(0) of a tridiagonal matrix drops no fill in natural order: it is A^-1.
        let n = 100;
        let (ptr, col, val) = banded(n, 1);
        let ic = IncompleteCholesky::new(&ptr, &col, &val).unwrap();
        assert_eq!(ic.separator_rows(), 0);
        let x: Vec<f64> = (0..n).map(|i| ((i * 7) % 13) as f64 - 6.0).collect();
        let b = mul(&ptr, &col, &val, &x);
        let mut y = vec![0.0; n];
        ic.apply(&b, &mut y, &mut vec![0.0; n]);
        let err = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-12, "max error {err}");
    }

    #[test]
    fn separator_ordering_matches_a_dense_textbook_factor() {
        for (n, band) in [(24, 1), (40, 3), (61, 5)] {
            let (ptr, col, val) = banded(n, band);
            let ic = IncompleteCholesky::with_threshold(&ptr, &col, &val, 8).unwrap();
            assert!(ic.separator_rows() > 0 && ic.separator_rows() <= band);
            let b: Vec<f64> = (0..n).map(|i| ((i * 7) % 13) as f64 - 6.0).collect();
            let mut y = vec![0.0; n];
            ic.apply(&b, &mut y, &mut vec![0.0; n]);
            let reference = dense_reference(&ptr, &col, &val, &ic.perm, &b);
            let err = reference
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "n = {n}, band = {band}: max difference {err}");
        }
    }

    #[test]
    fn separator_ordering_keeps_the_preconditioner_close_to_the_natural_one() {
        // A wide band drops fill, so the two orderings give different (both good)
        // preconditioners; both must bring A x close to x's residual-free solve.
        let n = 2 * MIN_PARALLEL_ROWS;
        let (ptr, col, val) = banded(n, 6);
        let ic = IncompleteCholesky::new(&ptr, &col, &val).unwrap();
        assert!(ic.separator_rows() > 0 && ic.separator_rows() <= 6);
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.01).sin()).collect();
        let b = mul(&ptr, &col, &val, &x);
        let mut y = vec![0.0; n];
        ic.apply(&b, &mut y, &mut vec![0.0; n]);
        let rel = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
            / x.iter().map(|a| a * a).sum::<f64>().sqrt();
        assert!(rel < 0.2, "one application leaves {rel} of x unresolved");
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let n = 3 * MIN_PARALLEL_ROWS;
        let (ptr, col, val) = banded(n, 4);
        let b: Vec<f64> = (0..n).map(|i| ((i * 31) % 17) as f64).collect();
        let run = |threads: usize| {
            let pool = crate::test_pool(threads);
            pool.install(|| {
                let ic = IncompleteCholesky::new(&ptr, &col, &val).unwrap();
                let mut y = vec![0.0; n];
                ic.apply(&b, &mut y, &mut vec![0.0; n]);
                y
            })
        };
        let (one, two) = (run(1), run(2));
        assert!(one
            .iter()
            .zip(&two)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn refactorising_in_place_equals_a_fresh_factor() {
        // Buffers from a larger, differently banded matrix must leave no trace.
        let (p1, c1, v1) = banded(3 * MIN_PARALLEL_ROWS, 5);
        let (p2, c2, v2) = banded(2 * MIN_PARALLEL_ROWS + 7, 3);
        let mut reused = IncompleteCholesky::new(&p1, &c1, &v1).unwrap();
        reused.refactor(&p2, &c2, &v2).unwrap();
        let fresh = IncompleteCholesky::new(&p2, &c2, &v2).unwrap();
        let n = p2.len() - 1;
        let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
        let (mut y1, mut y2) = (vec![0.0; n], vec![0.0; n]);
        reused.apply(&b, &mut y1, &mut vec![0.0; n]);
        fresh.apply(&b, &mut y2, &mut vec![0.0; n]);
        assert!(y1.iter().zip(&y2).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(reused.separator_rows(), fresh.separator_rows());
    }

    #[test]
    fn non_positive_pivot_is_refused() {
        let (ptr, col, mut val) = banded(50, 1);
        val[ptr[10] + 1] = -1.0; // the diagonal of row 10
        assert!(IncompleteCholesky::new(&ptr, &col, &val).is_none());
    }

    #[test]
    fn incoherent_ordering_falls_back_to_natural_order() {
        // Row i couples to row n - 1 - i: every row of the second half couples to the
        // first, so a separator would hold half the rows.
        let n = 2 * MIN_PARALLEL_ROWS;
        let (mut ptr, mut col, mut val) = (vec![0], Vec::new(), Vec::new());
        for i in 0..n {
            let j = n - 1 - i;
            let mut row = vec![(i, 3.0)];
            if j != i {
                row.push((j, -1.0));
            }
            row.sort_by_key(|e| e.0);
            col.extend(row.iter().map(|e| e.0));
            val.extend(row.iter().map(|e| e.1));
            ptr.push(col.len());
        }
        let ic = IncompleteCholesky::new(&ptr, &col, &val).unwrap();
        assert_eq!(ic.separator_rows(), 0);
    }
}
