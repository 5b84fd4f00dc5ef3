//! The general solver: the point-space solve for few points, else a sparse Cholesky
//! factorization whose symbolic analysis is shared by every solver of a shape.

use super::shape::{check_points, check_shape, ShapeCache};
use super::spectral::Spectral;
use super::system;
use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};
use std::sync::Arc;

/// Reconstructs grids of one shape and smoothness from point sets.
///
/// ```
/// use odetlap::solver::Solver;
///
/// // A 10 x 12 grid from three known cells (row-major index, elevation).
/// let mut solver = Solver::new(10, 12, 0.01)?;
/// let z = solver.solve(&[(0, 100.0), (65, 130.0), (119, 110.0)])?;
/// assert_eq!(z.len(), 120);
/// assert!((z[65] - 130.0).abs() < 1.0); // a point keeps (nearly) its elevation
/// assert_eq!((solver.rows(), solver.cols(), solver.r()), (10, 12, 0.01));
/// // Both exact methods give the same surface.
/// let sparse = solver.solve_sparse(&[(0, 100.0), (65, 130.0), (119, 110.0)])?;
/// let dense = solver.solve_point_space(&[(0, 100.0), (65, 130.0), (119, 110.0)])?;
/// assert!(sparse.iter().zip(&dense).all(|(a, b)| (a - b).abs() < 1e-6));
/// assert_eq!(Solver::spectral_limit(400, 400), 2800);
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// Two exact methods, chosen by the number of points `m` against the grid's `n` cells (a
/// rule of the shape and `m` alone, so the encoder and every decoder take the same one):
/// up to [`Solver::spectral_limit`] points the point-space solve of `Spectral` (cost
/// `m³/3` plus two transforms), beyond it the sparse Cholesky factorization of the normal
/// matrix, whose symbolic analysis is done on first use and shared by every solver of the
/// same shape and `R` (a process-wide cache of the last dozen shapes).
pub struct Solver {
    rows: usize,
    cols: usize,
    r: f64,
    sparse: Option<Sparse>,
    spectral: Option<Spectral>,
}

/// What the sparse direct solver knows of a grid shape and `R` before any point: the
/// pattern and values of `R²·LᵀL` and the symbolic analysis. It depends on nothing else,
/// so solvers of one shape share it (see [`analysis`]).
pub(super) struct Analysis {
    pub(super) pattern: SymbolicSparseColMat<usize>,
    /// Values of `R²·LᵀL`, lower triangle, in `pattern` order.
    pub(super) base: Vec<f64>,
    /// Position in `base` of each diagonal entry.
    diag: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
}

static ANALYSES: ShapeCache<Analysis> = ShapeCache::new();

/// The analysis of a `rows` x `cols` grid with weight `r`, made once and shared.
fn analysis(rows: usize, cols: usize, r: f64) -> Result<Arc<Analysis>> {
    ANALYSES.get((rows, cols, r), || {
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
        Ok(Analysis {
            pattern,
            base,
            diag,
            symbolic,
        })
    })
}

/// The sparse direct solver's state: the shared analysis, and this solver's factor.
pub(super) struct Sparse {
    pub(super) shape: Arc<Analysis>,
    factor: Vec<f64>,
    scratch: MemBuffer,
}

impl Sparse {
    fn new(rows: usize, cols: usize, r: f64) -> Result<Self> {
        let shape = analysis(rows, cols, r)?;
        let symbolic = &shape.symbolic;
        let factor_req =
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default());
        let solve_req = symbolic.solve_in_place_scratch::<f64>(1, Par::Seq);
        let scratch = MemBuffer::try_new(factor_req.or(solve_req))
            .map_err(|_| Error::Solver("out of memory for the factorization".into()))?;
        let factor = vec![0.0; symbolic.len_val()];
        Ok(Self {
            shape,
            factor,
            scratch,
        })
    }
}

impl Solver {
    /// Most points solved in point space: `7·√n`, at most 4096 (on 400x400, 2,800).
    ///
    /// Measured on 400x400 (release, one thread): the sparse solve takes 0.9 s whatever
    /// the points; the point-space solve 0.07 s for 1,000 points, 0.26 s for 2,000 and
    /// 1.56 s for 4,000. The cap keeps the dense point matrix within 128 MiB.
    pub fn spectral_limit(rows: usize, cols: usize) -> usize {
        ((7.0 * ((rows * cols) as f64).sqrt()) as usize).min(4096)
    }

    /// A solver for a `rows` x `cols` grid with smoothness weight `r`. Cheap: the work of
    /// each method is done when it is first needed.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when `r` is not finite and positive or the grid is smaller
    /// than 1x2.
    pub fn new(rows: usize, cols: usize, r: f64) -> Result<Self> {
        check_shape(rows, cols, r)?;
        Ok(Self {
            rows,
            cols,
            r,
            sparse: None,
            spectral: None,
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
        if points.len() <= Self::spectral_limit(self.rows, self.cols) {
            return self.spectral()?.solve(points);
        }
        self.solve_sparse_checked(points)
    }

    /// As [`Solver::solve`], always in point space (for comparisons; its dense matrix
    /// takes 8·m² bytes).
    ///
    /// # Errors
    /// As [`Solver::solve`].
    pub fn solve_point_space(&mut self, points: &[(usize, f64)]) -> Result<Vec<f64>> {
        check_points(self.rows * self.cols, points)?;
        self.spectral()?.solve(points)
    }

    /// As [`Solver::solve`], always by the sparse factorization (for comparisons).
    ///
    /// # Errors
    /// As [`Solver::solve`].
    pub fn solve_sparse(&mut self, points: &[(usize, f64)]) -> Result<Vec<f64>> {
        check_points(self.rows * self.cols, points)?;
        self.solve_sparse_checked(points)
    }

    fn solve_sparse_checked(&mut self, points: &[(usize, f64)]) -> Result<Vec<f64>> {
        let n = self.rows * self.cols;
        self.factor(points.iter().map(|p| p.0))?;
        let mut rhs = vec![0.0; n];
        for &(i, h) in points {
            rhs[i] = h;
        }
        self.solve_factored(&mut rhs, 1)?;
        Ok(rhs)
    }

    /// The point-space solver of this shape, made on first use.
    pub(crate) fn spectral(&mut self) -> Result<&mut Spectral> {
        if self.spectral.is_none() {
            self.spectral = Some(Spectral::new(self.rows, self.cols, self.r)?);
        }
        Ok(self.spectral.as_mut().expect("set above"))
    }

    pub(super) fn sparse(&mut self) -> Result<&mut Sparse> {
        if self.sparse.is_none() {
            self.sparse = Some(Sparse::new(self.rows, self.cols, self.r)?);
        }
        Ok(self.sparse.as_mut().expect("set above"))
    }

    /// Factorizes the normal matrix for points at `cells` (distinct, in the grid).
    pub(crate) fn factor(&mut self, cells: impl Iterator<Item = usize>) -> Result<()> {
        let sp = self.sparse()?;
        let mut values = sp.shape.base.clone();
        for i in cells {
            values[sp.shape.diag[i]] += 1.0;
        }
        self.factor_values(&values)
    }

    /// Factorizes the matrix with this solver's pattern and the given lower-triangle
    /// values (in pattern order).
    pub(crate) fn factor_values(&mut self, values: &[f64]) -> Result<()> {
        let sp = self.sparse()?;
        let a = SparseColMatRef::new(sp.shape.pattern.as_ref(), values);
        let stack = MemStack::new(&mut sp.scratch);
        sp.shape
            .symbolic
            .factorize_numeric_llt(
                &mut sp.factor,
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

    /// Solves with the last factorization (of [`Solver::factor`] or
    /// [`Solver::factor_values`]) for `ncols` right-hand sides stored column-major in
    /// `rhs`, in place.
    pub(crate) fn solve_factored(&mut self, rhs: &mut [f64], ncols: usize) -> Result<()> {
        let n = self.rows * self.cols;
        debug_assert_eq!(rhs.len(), n * ncols);
        let sp = self.sparse()?;
        let req = sp
            .shape
            .symbolic
            .solve_in_place_scratch::<f64>(ncols, Par::Seq);
        if ncols > 1 {
            let mut buf = MemBuffer::try_new(req)
                .map_err(|_| Error::Solver("out of memory for the solve".into()))?;
            sp.solve_with(rhs, n, ncols, &mut buf);
        } else {
            let mut buf = std::mem::replace(&mut sp.scratch, MemBuffer::new(StackReq::EMPTY));
            sp.solve_with(rhs, n, ncols, &mut buf);
            sp.scratch = buf;
        }
        Ok(())
    }
}

impl Sparse {
    fn solve_with(&self, rhs: &mut [f64], n: usize, ncols: usize, buf: &mut MemBuffer) {
        let llt = LltRef::new(&self.shape.symbolic, &self.factor);
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, ncols),
            Par::Seq,
            MemStack::new(buf),
        );
    }
}
