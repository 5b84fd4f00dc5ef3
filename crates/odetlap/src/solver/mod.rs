//! The ODETLAP reconstruction: least-squares solution of the over-determined system
//!
//! ```text
//!   R · (deg(c)·z_c − Σ_{n ∈ N(c)} z_n) = 0      for every cell c (N = existing 4-neighbours)
//!                                   z_p = h_p    for every stored point p
//! ```
//!
//! through its normal equations `(R²·LᵀL + PᵀP) z = Pᵀh`, which are sparse and SPD once at
//! least one point is stored. The sparsity pattern of the normal matrix depends only on the
//! grid shape (PᵀP is diagonal and LᵀL has a full diagonal), so [`Solver::new`](crate::solver::Solver::new) does the
//! symbolic analysis once and every [`Solver::solve`](crate::solver::Solver::solve) redoes only the numeric factorization.
//!
//! Everything runs sequentially (`Par::Seq`): the result is bit-for-bit the same on every
//! machine with the same build, whatever the thread count.

mod incremental;
mod system;
mod window;

pub use incremental::IncrementalSolver;
pub use window::WindowedSolver;

use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};

#[cfg(test)]
use system::neighbours;

/// Reconstructs grids of one shape and smoothness from point sets.
///
/// Holds the symbolic Cholesky analysis of the normal matrix, so build one per grid shape
/// and reuse it for every solve of a refinement loop.
pub struct Solver {
    rows: usize,
    cols: usize,
    r: f64,
    pattern: SymbolicSparseColMat<usize>,
    /// Values of `R²·LᵀL`, lower triangle, in `pattern` order.
    base: Vec<f64>,
    /// Position in `base` of each diagonal entry.
    diag: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    scratch: MemBuffer,
}

impl Solver {
    /// Analyses the normal matrix of a `rows` x `cols` grid with smoothness weight `r`.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when `r` is not finite and positive or the grid is smaller
    /// than 1x2; [`Error::Solver`] when memory runs out.
    pub fn new(rows: usize, cols: usize, r: f64) -> Result<Self> {
        if !(r.is_finite() && r > 0.0) {
            return Err(Error::config(format!("r must be finite and > 0 (was {r})")));
        }
        if rows * cols < 2 {
            return Err(Error::config(format!(
                "the grid must have at least 2 cells (was {rows}x{cols})"
            )));
        }
        let (pattern, mut base, diag) = system::laplacian_normal_lower(rows, cols);
        let r2 = r * r;
        base.iter_mut().for_each(|v| *v *= r2);
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            Default::default(),
            Default::default(),
        )
        .map_err(|e| Error::Solver(format!("symbolic analysis: {e:?}")))?;
        let factor_req =
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
        let solve_req = symbolic.solve_in_place_scratch::<f64>(1, Par::Seq);
        let scratch = MemBuffer::try_new(factor_req.or(solve_req))
            .map_err(|_| Error::Solver("out of memory for the factorization".into()))?;
        let factor = vec![0.0; symbolic.len_val()];
        Ok(Self {
            rows,
            cols,
            r,
            pattern,
            base,
            diag,
            symbolic,
            factor,
            scratch,
        })
    }

    /// Grid rows.
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Grid columns.
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// Smoothness weight R.
    pub fn r(&self) -> f64 {
        self.r
    }

    /// Solves for the grid given stored points `(row-major index, value)`.
    ///
    /// Returns one value for every cell, row-major. Each index must appear at most once.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] when no point is given or an index is outside the grid or
    /// repeated; [`Error::Solver`] when the factorization fails.
    pub fn solve(&mut self, points: &[(usize, f64)]) -> Result<Vec<f64>> {
        let n = self.rows * self.cols;
        check_points(n, points)?;
        self.factor(points.iter().map(|p| p.0))?;
        let mut rhs = vec![0.0; n];
        for &(i, h) in points {
            rhs[i] = h;
        }
        self.solve_factored(&mut rhs, 1)?;
        Ok(rhs)
    }

    /// Factorizes the normal matrix for points at `cells` (distinct, in the grid).
    pub(crate) fn factor(&mut self, cells: impl Iterator<Item = usize>) -> Result<()> {
        let mut values = self.base.clone();
        for i in cells {
            values[self.diag[i]] += 1.0;
        }
        self.factor_values(&values)
    }

    /// Factorizes the matrix with this solver's pattern and the given lower-triangle
    /// values (in pattern order).
    pub(crate) fn factor_values(&mut self, values: &[f64]) -> Result<()> {
        let a = SparseColMatRef::new(self.pattern.as_ref(), values);
        let stack = MemStack::new(&mut self.scratch);
        self.symbolic
            .factorize_numeric_llt(
                &mut self.factor,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                stack,
                Default::default(),
            )
            .map_err(|e| Error::Solver(format!("numeric factorization: {e:?}")))?;
        Ok(())
    }

    /// Solves with the last factorization for `ncols` right-hand sides stored
    /// column-major in `rhs`, in place.
    pub(crate) fn solve_factored(&mut self, rhs: &mut [f64], ncols: usize) -> Result<()> {
        let n = self.rows * self.cols;
        debug_assert_eq!(rhs.len(), n * ncols);
        let req = self.symbolic.solve_in_place_scratch::<f64>(ncols, Par::Seq);
        if ncols > 1 {
            let mut buf = MemBuffer::try_new(req)
                .map_err(|_| Error::Solver("out of memory for the solve".into()))?;
            self.solve_with(rhs, ncols, &mut buf);
        } else {
            let mut buf = std::mem::replace(&mut self.scratch, MemBuffer::new(StackReq::EMPTY));
            self.solve_with(rhs, ncols, &mut buf);
            self.scratch = buf;
        }
        Ok(())
    }

    fn solve_with(&self, rhs: &mut [f64], ncols: usize, buf: &mut MemBuffer) {
        let n = self.rows * self.cols;
        let llt = LltRef::new(&self.symbolic, &self.factor);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, ncols),
            Par::Seq,
            MemStack::new(buf),
        );
    }
}

/// Checks that `points` are in a grid of `n` cells, distinct and finite.
pub(crate) fn check_points(n: usize, points: &[(usize, f64)]) -> Result<()> {
    if points.is_empty() {
        return Err(Error::input("at least one point is needed to reconstruct"));
    }
    let mut seen = vec![false; n];
    for &(i, h) in points {
        if i >= n || seen[i] {
            return Err(Error::input(format!(
                "point index {i} is outside the grid or repeated"
            )));
        }
        if !h.is_finite() {
            return Err(Error::input(format!("point {i} has value {h}")));
        }
        seen[i] = true;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
