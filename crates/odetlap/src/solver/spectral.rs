//! Solves through the discrete cosine transform: the cost grows with the number of points,
//! not with the grid's bandwidth.
//!
//! The grid Laplacian `L` (one row per cell: `deg(c)·z_c − Σ z_n`) is the graph Laplacian of
//! the grid with free borders, which the two-dimensional DCT-II diagonalizes exactly: with
//! `φ_kl(x) = cos(πk(r + ½)/R)·cos(πl(c + ½)/C)` and `λ_kl = 4 − 2cos(πk/R) − 2cos(πl/C)`,
//! `L·φ_kl = λ_kl·φ_kl`. So `M = LᵀL = L²` has the eigenvalues `λ²` and the pseudo-inverse
//! `G = M⁺ = Σ_{kl≠00} φ_kl·φ_klᵀ / (‖φ_kl‖²·λ_kl²)`; its null space is the constants.
//!
//! The normal equations `(R²·M + PᵀP)·z = b` then reduce to the points: with `v = P·z` (the
//! surface at the `m` points) and `K = I + PGPᵀ/R²` (SPD, `m` x `m`),
//!
//! ```text
//!   z = G·(b − Pᵀv)/R² + c·1,     K·v − c·1 = P·G·b/R²,     1ᵀv = 1ᵀb,
//! ```
//!
//! and for `b = Pᵀh` the simpler `K·w + c·1 = h`, `1ᵀw = 0`, `z = G·Pᵀw/R² + c·1` (`w` is
//! `h − v`, the residual at the points). `G`'s entries come from one table of size
//! `(R + 1) x (C + 1)` (the product of cosines folds into four lookups), and `G·Pᵀw` is one
//! forward and one inverse transform. A solve costs `m³/3` for the Cholesky factor of `K`
//! plus two transforms of the grid; a loop that adds points extends the factor by rows.
//!
//! The answer is the same least-squares solution as the sparse direct solver's, to
//! rounding (tests compare the two, and on a real 400x400 tile they agree to 2e-8 m).

use std::sync::Arc;

use crate::error::{Error, Result};
use faer::linalg::solvers::Solve;
#[cfg(feature = "research")]
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
#[cfg(feature = "research")]
use faer::Par;
use faer::{Mat, MatRef, Side};
use rustdct::{DctPlanner, TransformType2And3};

/// The point-space solver of one grid shape and `R`: the transforms and tables shared by
/// every solver of its shape, and this solver's buffers.
pub struct Spectral {
    rows: usize,
    cols: usize,
    shape: Arc<Shape>,
    scratch: Vec<f64>,
    /// The coefficients between the row and the column passes, `cols` x `rows`.
    transposed: Vec<f64>,
}

/// The transforms, the spectral weights and the kernel table of one grid shape and `R`,
/// made once and shared by every solver of that shape (see [`super::shape::ShapeCache`]).
struct Shape {
    along_rows: Arc<dyn TransformType2And3<f64>>,
    along_cols: Arc<dyn TransformType2And3<f64>>,
    /// Per coefficient, transposed layout (`l·rows + k`): the factor that turns the DCT-II
    /// of a right-hand side into the DCT-III input of `G·b/R²`.
    weight: Vec<f64>,
    /// `T(u, v)/R²` for `u` in `0..=rows`, `v` in `0..=cols`, row-major.
    table: Vec<f64>,
}

static SHAPES: super::shape::ShapeCache<Shape> = super::shape::ShapeCache::new();

impl Spectral {
    /// Prepares a `rows` x `cols` grid with smoothness `r` (the transforms and tables are
    /// made once a shape and shared).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when `r` is not finite and positive or the grid has fewer
    /// than 2 cells.
    pub fn new(rows: usize, cols: usize, r: f64) -> Result<Self> {
        super::shape::check_shape(rows, cols, r)?;
        let shape = SHAPES.get((rows, cols, r), || Ok(Shape::new(rows, cols, r)))?;
        let scratch_len = shape
            .along_rows
            .get_scratch_len()
            .max(shape.along_cols.get_scratch_len());
        Ok(Self {
            rows,
            cols,
            shape,
            scratch: vec![0.0; scratch_len],
            transposed: vec![0.0; rows * cols],
        })
    }
}

impl Shape {
    /// Plans the transforms and makes the weights and the kernel table.
    fn new(rows: usize, cols: usize, r: f64) -> Shape {
        let r2 = r * r;
        let mut planner = DctPlanner::new();
        let along_rows = planner.plan_dct2(cols);
        let along_cols = planner.plan_dct2(rows);
        let mu =
            |k: usize, n: usize| 2.0 - 2.0 * (std::f64::consts::PI * k as f64 / n as f64).cos();
        let mu_r: Vec<f64> = (0..rows).map(|k| mu(k, rows)).collect();
        let mu_c: Vec<f64> = (0..cols).map(|l| mu(l, cols)).collect();
        // ‖φ_k‖² along one axis: n for k = 0, n/2 otherwise.
        let norm = |k: usize, n: usize| if k == 0 { n as f64 } else { n as f64 / 2.0 };
        // 1/(‖φ_kl‖²·λ²), zero for the constant.
        let inv = |k: usize, l: usize| {
            let lam = mu_r[k] + mu_c[l];
            if k == 0 && l == 0 {
                0.0
            } else {
                1.0 / (norm(k, rows) * norm(l, cols) * lam * lam)
            }
        };
        // rustdct's DCT-III halves the k = 0 term; double it back.
        let mut weight = vec![0.0; rows * cols];
        for l in 0..cols {
            for k in 0..rows {
                let half = (if k == 0 { 2.0 } else { 1.0 }) * (if l == 0 { 2.0 } else { 1.0 });
                weight[l * rows + k] = inv(k, l) * half / r2;
            }
        }
        let table = kernel_table(rows, cols, |k, l| inv(k, l) / r2, &mut planner);
        Shape {
            along_rows,
            along_cols,
            weight,
            table,
        }
    }
}

impl Spectral {
    /// `G(a, b)/R²` for row-major cells `a` and `b`.
    pub(crate) fn kernel(&self, a: usize, b: usize) -> f64 {
        let (ra, ca) = (a / self.cols, a % self.cols);
        let (rb, cb) = (b / self.cols, b % self.cols);
        let fold = |u: usize, n: usize| if u > n { 2 * n - u } else { u };
        let u1 = ra.abs_diff(rb);
        let u2 = fold(ra + rb + 1, self.rows);
        let v1 = ca.abs_diff(cb);
        let v2 = fold(ca + cb + 1, self.cols);
        let w = self.cols + 1;
        let t = &self.shape.table;
        0.25 * (t[u1 * w + v1] + t[u1 * w + v2] + t[u2 * w + v1] + t[u2 * w + v2])
    }

    /// `G·b/R²` for a full right-hand side `b` (row-major), in place.
    pub(crate) fn apply_g(&mut self, b: &mut [f64]) {
        let (rows, cols) = (self.rows, self.cols);
        debug_assert_eq!(b.len(), rows * cols);
        let shape = &*self.shape;
        for row in b.chunks_exact_mut(cols) {
            shape
                .along_rows
                .process_dct2_with_scratch(row, &mut self.scratch);
        }
        let t = &mut self.transposed;
        transpose(b, t, rows, cols);
        for col in t.chunks_exact_mut(rows) {
            shape
                .along_cols
                .process_dct2_with_scratch(col, &mut self.scratch);
        }
        t.iter_mut().zip(&shape.weight).for_each(|(x, w)| *x *= w);
        for col in t.chunks_exact_mut(rows) {
            shape
                .along_cols
                .process_dct3_with_scratch(col, &mut self.scratch);
        }
        transpose(t, b, cols, rows);
        for row in b.chunks_exact_mut(cols) {
            shape
                .along_rows
                .process_dct3_with_scratch(row, &mut self.scratch);
        }
    }

    /// The surface from `x = K⁻¹·[h − shift, 1]` (`m` x 2) at `cells`: `c` from
    /// `1ᵀw = 0`, `w = x₀ − c·x₁`, and `z = G·Pᵀw/R² + c + shift`.
    fn surface(&mut self, cells: &[usize], x: MatRef<'_, f64>, shift: f64) -> Vec<f64> {
        let c = x.col(0).iter().sum::<f64>() / x.col(1).iter().sum::<f64>();
        let mut z = vec![0.0; self.rows * self.cols];
        for (j, &i) in cells.iter().enumerate() {
            z[i] += x[(j, 0)] - c * x[(j, 1)];
        }
        self.apply_g(&mut z);
        z.iter_mut().for_each(|v| *v += c + shift);
        z
    }

    /// The least-squares surface of `points` (distinct cells, checked by the caller).
    ///
    /// The values are taken relative to their mean (the solution shifts with them, as
    /// constants cost nothing), which keeps rounding relative to the relief, not to the
    /// height above sea level.
    pub fn solve(&mut self, points: &[(usize, f64)]) -> Result<Vec<f64>> {
        let m = points.len();
        let shift = mean(points);
        // The factorization reads the lower triangle only.
        let k = Mat::<f64>::from_fn(m, m, |a, b| match a.cmp(&b) {
            std::cmp::Ordering::Less => 0.0,
            std::cmp::Ordering::Equal => self.kernel(points[a].0, points[b].0) + 1.0,
            std::cmp::Ordering::Greater => self.kernel(points[a].0, points[b].0),
        });
        let llt = k
            .llt(Side::Lower)
            .map_err(|e| Error::Solver(format!("point system: {e:?}")))?;
        let rhs = Mat::<f64>::from_fn(m, 2, |a, j| if j == 0 { points[a].1 - shift } else { 1.0 });
        let x = llt.solve(&rhs);
        let cells: Vec<usize> = points.iter().map(|p| p.0).collect();
        Ok(self.surface(&cells, x.as_ref(), shift))
    }
}

/// `T(u, v) = Σ_kl cos(πku/R)·cos(πlv/C)·a(k, l)` for `u` in `0..=R`, `v` in `0..=C`
/// (row-major), by DCT-Is along both axes: `O(n log n)` time and `O(n)` memory whatever
/// the shape (dense products would take `R²` and `C²`, hopeless for a 10⁶ x 20 grid).
///
/// rustdct's DCT-I of length `N + 1` gives `½x₀ + ½(−1)ᵘx_N + Σ_{1..N−1} x_k cos(πku/N)`,
/// so `x₀` goes in doubled and `x_N` as zero.
fn kernel_table(
    rows: usize,
    cols: usize,
    a: impl Fn(usize, usize) -> f64,
    planner: &mut DctPlanner<f64>,
) -> Vec<f64> {
    let w = cols + 1;
    let mut t = vec![0.0; (rows + 1) * w];
    for k in 0..rows {
        for l in 0..cols {
            let edge = if l == 0 { 2.0 } else { 1.0 };
            t[k * w + l] = a(k, l) * edge;
        }
    }
    let along_v = planner.plan_dct1(w);
    let mut scratch = vec![0.0; along_v.get_scratch_len()];
    for row in t.chunks_exact_mut(w).take(rows) {
        along_v.process_dct1_with_scratch(row, &mut scratch);
    }
    let along_u = planner.plan_dct1(rows + 1);
    let mut scratch = vec![0.0; along_u.get_scratch_len()];
    let mut col = vec![0.0; rows + 1];
    for v in 0..w {
        for u in 0..=rows {
            col[u] = t[u * w + v];
        }
        col[0] *= 2.0;
        col[rows] = 0.0;
        along_u.process_dct1_with_scratch(&mut col, &mut scratch);
        for u in 0..=rows {
            t[u * w + v] = col[u];
        }
    }
    t
}

fn mean(points: &[(usize, f64)]) -> f64 {
    points.iter().map(|p| p.1).sum::<f64>() / points.len().max(1) as f64
}

/// The point-space solve for a point set that grows: the Cholesky factor `L` of `K` is
/// extended by the new points' block rows (one triangular solve with `k` right-hand
/// sides, `O(m²k)`, and a `k` x `k` factorization), and `L⁻¹h`, `L⁻¹1` with it. The factor
/// lives in a square matrix whose side grows by half as the set outgrows it, never past
/// the limit it was made with.
#[cfg(feature = "research")]
pub(crate) struct Growing {
    cells: Vec<usize>,
    /// Lower factor of `K` in the leading `m` x `m` block.
    l: Mat<f64>,
    /// `L⁻¹(h − shift)` and `L⁻¹1` in columns 0 and 1 of the leading `m` rows.
    y: Mat<f64>,
    /// Subtracted from every value: the mean of the first points added.
    shift: Option<f64>,
    /// The factor's side never grows past this (unless the set itself does).
    most: usize,
}

#[cfg(feature = "research")]
impl Growing {
    /// An empty set whose factor is never allocated larger than `most` x `most` unless
    /// more points than that are added.
    pub(crate) fn with_capacity_limit(most: usize) -> Self {
        Self {
            cells: Vec::new(),
            l: Mat::zeros(0, 0),
            y: Mat::zeros(0, 2),
            shift: None,
            most,
        }
    }
}

#[cfg(feature = "research")]
impl Growing {
    /// Points in the set.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.cells.len()
    }

    /// Adds `new` points (distinct, not yet in the set; checked by the caller) and returns
    /// the surface of all points so far.
    pub(crate) fn add(&mut self, spec: &mut Spectral, new: &[(usize, f64)]) -> Result<Vec<f64>> {
        let shift = *self.shift.get_or_insert_with(|| mean(new));
        let (m, k) = (self.cells.len(), new.len());
        if m + k > self.l.nrows() {
            let cap = (self.l.nrows() * 3 / 2).max(64).min(self.most).max(m + k);
            let mut l = Mat::<f64>::zeros(cap, cap);
            l.as_mut()
                .submatrix_mut(0, 0, m, m)
                .copy_from(self.l.as_ref().submatrix(0, 0, m, m));
            let mut y = Mat::<f64>::zeros(cap, 2);
            y.as_mut()
                .submatrix_mut(0, 0, m, 2)
                .copy_from(self.y.as_ref().submatrix(0, 0, m, 2));
            self.l = l;
            self.y = y;
        }
        // B = L⁻¹·K(old, new), then the Schur complement K(new, new) − BᵀB.
        let mut b = Mat::<f64>::from_fn(m, k, |i, j| spec.kernel(self.cells[i], new[j].0));
        let l11 = self.l.as_ref().submatrix(0, 0, m, m);
        solve_lower_triangular_in_place(l11, b.as_mut(), Par::Seq);
        let mut schur = Mat::<f64>::from_fn(k, k, |i, j| {
            spec.kernel(new[i].0, new[j].0) + if i == j { 1.0 } else { 0.0 }
        });
        if m > 0 {
            schur -= b.transpose() * &b;
        }
        let l22 = schur
            .llt(Side::Lower)
            .map_err(|e| Error::Solver(format!("point system at point {m}: {e:?}")))?
            .L()
            .to_owned();
        // New rows of L⁻¹h and L⁻¹1: L22⁻¹·(rhs − Bᵀ·y_old).
        let mut yn = Mat::<f64>::from_fn(k, 2, |i, j| if j == 0 { new[i].1 - shift } else { 1.0 });
        if m > 0 {
            yn -= b.transpose() * self.y.as_ref().submatrix(0, 0, m, 2);
        }
        solve_lower_triangular_in_place(l22.as_ref(), yn.as_mut(), Par::Seq);
        self.l
            .as_mut()
            .submatrix_mut(m, 0, k, m)
            .copy_from(b.transpose());
        self.l.as_mut().submatrix_mut(m, m, k, k).copy_from(&l22);
        self.y.as_mut().submatrix_mut(m, 0, k, 2).copy_from(&yn);
        self.cells.extend(new.iter().map(|p| p.0));
        let m = m + k;
        // a = L⁻ᵀ·L⁻¹h, b = L⁻ᵀ·L⁻¹1.
        let mut x = self.y.as_ref().submatrix(0, 0, m, 2).to_owned();
        let l = self.l.as_ref().submatrix(0, 0, m, m);
        solve_upper_triangular_in_place(l.transpose(), x.as_mut(), Par::Seq);
        Ok(spec.surface(&self.cells, x.as_ref(), shift))
    }
}

/// `dst[c·rows + r] = src[r·cols + c]`, a tile of [`T`] x [`T`] at a time.
pub(super) fn transpose(src: &[f64], dst: &mut [f64], rows: usize, cols: usize) {
    let (src, dst) = (&src[..rows * cols], &mut dst[..rows * cols]);
    let (rf, cf) = (rows / T * T, cols / T * T);
    for r0 in (0..rf).step_by(T) {
        for c0 in (0..cf).step_by(T) {
            let t = tile_at(src, cols, r0, c0);
            put_transposed(&t, dst, rows, c0, r0);
        }
    }
    // The edges past the last whole tiles.
    for r in 0..rows {
        let from = if r < rf { cf } else { 0 };
        for c in from..cols {
            dst[c * rows + r] = src[r * cols + c];
        }
    }
}

/// Side of the tiles the transposes move at once: 8 x 8 `f64` (eight cache lines in,
/// eight out; the strided writes of a cell-by-cell transpose fault a line a value).
/// On a 1026 x 756 grid 1.2 ms instead of 4.1 with 32 x 32 blocks walked a cell at a
/// time (this machine, one thread).
const T: usize = 8;

/// The `T` x `T` values of `a` (rows `n` long) from `(r0, c0)`.
#[inline]
fn tile_at(a: &[f64], n: usize, r0: usize, c0: usize) -> [[f64; T]; T] {
    let mut t = [[0.0; T]; T];
    for (i, row) in t.iter_mut().enumerate() {
        row.copy_from_slice(&a[(r0 + i) * n + c0..(r0 + i) * n + c0 + T]);
    }
    t
}

/// Tile `t` transposed into `a` (rows `n` long) from `(r0, c0)`.
#[inline]
fn put_transposed(t: &[[f64; T]; T], a: &mut [f64], n: usize, r0: usize, c0: usize) {
    for j in 0..T {
        let d = &mut a[(r0 + j) * n + c0..(r0 + j) * n + c0 + T];
        for (i, v) in d.iter_mut().enumerate() {
            *v = t[i][j];
        }
    }
}

/// `a[c·n + r] ↔ a[r·n + c]`: the `n` x `n` square `a` transposed in place, a pair of
/// tiles at a time.
pub(super) fn transpose_square(a: &mut [f64], n: usize) {
    assert_eq!(a.len(), n * n, "a square of n x n values");
    let nf = n / T * T;
    for r0 in (0..nf).step_by(T) {
        for c0 in (r0..nf).step_by(T) {
            let upper = tile_at(a, n, r0, c0);
            if c0 == r0 {
                put_transposed(&upper, a, n, r0, c0);
            } else {
                let lower = tile_at(a, n, c0, r0);
                put_transposed(&upper, a, n, c0, r0);
                put_transposed(&lower, a, n, r0, c0);
            }
        }
    }
    // The edges past the last whole tiles (above the diagonal: each pair once).
    for r in 0..n {
        for c in nf.max(r + 1)..n {
            a.swap(r * n + c, c * n + r);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Solver;

    #[test]
    fn transposing_moves_every_value_to_its_place() {
        for (rows, cols) in [
            (1, 1),
            (1, 9),
            (9, 1),
            (8, 8),
            (7, 17),
            (16, 24),
            (33, 70),
            (405, 203),
        ] {
            let a: Vec<f64> = (0..rows * cols).map(|i| i as f64 * 0.5 - 3.0).collect();
            let mut out = vec![f64::NAN; rows * cols];
            transpose(&a, &mut out, rows, cols);
            for r in 0..rows {
                for c in 0..cols {
                    assert_eq!(
                        out[c * rows + r],
                        a[r * cols + c],
                        "({r}, {c}) of {rows} x {cols}"
                    );
                }
            }
        }
    }

    #[test]
    fn transposing_a_square_in_place_is_transposing_it() {
        for n in [1, 2, 31, 32, 33, 70, 405] {
            let a: Vec<f64> = (0..n * n).map(|i| (i * 7919 % 1013) as f64 - 0.5).collect();
            let mut out = vec![0.0; n * n];
            transpose(&a, &mut out, n, n);
            let mut b = a.clone();
            transpose_square(&mut b, n);
            assert_eq!(b, out, "{n} x {n}");
            transpose_square(&mut b, n);
            assert_eq!(b, a, "twice is the identity ({n} x {n})");
        }
    }

    fn points(n: usize, m: usize, seed: usize) -> Vec<(usize, f64)> {
        let mut seen = vec![false; n];
        let mut out = Vec::new();
        let mut x = seed;
        while out.len() < m {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let i = (x >> 20) % n;
            if !seen[i] {
                seen[i] = true;
                out.push((i, ((x >> 7) % 2000) as f64 * 0.5 - 300.0));
            }
        }
        out
    }

    /// The sparse direct solve, whatever the number of points.
    fn sparse(rows: usize, cols: usize, pts: &[(usize, f64)]) -> Vec<f64> {
        let mut direct = Solver::new(rows, cols, 0.01).unwrap();
        direct.factor(pts.iter().map(|p| p.0)).unwrap();
        let mut want = vec![0.0; rows * cols];
        for &(i, h) in pts {
            want[i] = h;
        }
        direct.solve_factored(&mut want, 1).unwrap();
        want
    }

    #[test]
    fn kernel_table_matches_the_dense_products() {
        for (rows, cols) in [(1, 7), (2, 2), (9, 13), (40, 31)] {
            let a = |k: usize, l: usize| 1.0 / (1.0 + (k * 3 + l) as f64);
            let t = kernel_table(rows, cols, a, &mut DctPlanner::new());
            for u in 0..=rows {
                for v in 0..=cols {
                    let mut want = 0.0;
                    for k in 0..rows {
                        for l in 0..cols {
                            let pi = std::f64::consts::PI;
                            want += (pi * (k * u) as f64 / rows as f64).cos()
                                * (pi * (l * v) as f64 / cols as f64).cos()
                                * a(k, l);
                        }
                    }
                    let got = t[u * (cols + 1) + v];
                    assert!(
                        (got - want).abs() < 1e-12,
                        "{rows}x{cols} ({u}, {v}): {got} {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_long_thin_grid_is_prepared_in_linear_memory() {
        // Dense cosine products would need 8·10¹² bytes here.
        let mut spec = Spectral::new(1_000_000, 2, 0.01).unwrap();
        let z = spec.solve(&[(0, 1.0), (1_999_999, 3.0)]).unwrap();
        assert_eq!(z.len(), 2_000_000);
        assert!(z.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn matches_the_sparse_direct_solve() {
        for (rows, cols, m) in [
            (1, 7, 2),
            (5, 1, 3),
            (2, 2, 1),
            (9, 13, 5),
            (37, 41, 60),
            (64, 50, 200),
        ] {
            let pts = points(rows * cols, m, rows * 31 + cols);
            let direct = sparse(rows, cols, &pts);
            let spectral = Spectral::new(rows, cols, 0.01)
                .unwrap()
                .solve(&pts)
                .unwrap();
            let worst = direct
                .iter()
                .zip(&spectral)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-7, "{rows}x{cols}, {m} points: {worst:e}");
        }
    }

    #[cfg(feature = "research")]
    #[test]
    fn a_growing_set_matches_fresh_solves() {
        let (rows, cols) = (37, 41);
        let pts = points(rows * cols, 150, 7);
        let mut spec = Spectral::new(rows, cols, 0.01).unwrap();
        let mut growing = Growing::with_capacity_limit(100);
        let mut done = 0;
        for k in [40, 1, 9, 30, 70] {
            let z = growing.add(&mut spec, &pts[done..done + k]).unwrap();
            done += k;
            assert_eq!(growing.len(), done);
            let want = sparse(rows, cols, &pts[..done]);
            let worst = want
                .iter()
                .zip(&z)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-7, "{done} points: {worst:e}");
        }
    }
}
