//! Exact solves and least-squares fits for a regular lattice at the block centres, in the
//! discrete cosine transform domain: cost `O(cells · log cells)`, whatever the number of
//! points.
//!
//! The grid is `mr·sr` x `mc·sc` cells (`sr`, `sc` odd), cut into blocks of `sr` x `sc`;
//! the stored point of block `(i, j)` is its centre, cell `(i·sr + (sr−1)/2, j·sc +
//! (sc−1)/2)`. A grid cosine `cos(πk(x + ½)/n)` sampled at those centres is
//! `cos(πk·s(i + ½)/(m·s)) = cos(πk(i + ½)/m)`: the lattice cosine of frequency `k`,
//! which folds with a sign (`k + 2m` gives its negative, `2m − k` too, and at `m` it
//! vanishes; see [`signed_fold`]). With `G = (LᵀL)⁺` (see [`super::spectral`]), `P·G·Pᵀ` and `P·G²·Pᵀ` are
//! therefore diagonal in the lattice's own DCT-II basis, with eigenvalues `κ'` and `ν`
//! that sum `1/λ²` and `1/λ⁴` (over the norms) across the grid frequencies folding onto
//! each lattice frequency. So, with `K = I + P·G·Pᵀ/R²` (eigenvalues `κ = 1 + κ'/R²`):
//!
//! ```text
//!   decode:  c = mean(h),  w = K⁻¹·(h − c),  z = G·Pᵀ·w/R² + c
//!   fit:     the h minimising ‖z(h) − g‖² over every cell:
//!            ĥ = R²·κ·(P·G·(g − ḡ))^/ν  (lattice DCT coefficients, constant term 0),
//!            h = ĥ + ḡ
//! ```
//!
//! each one transform of the grid and one of the lattice: the grid DCT of the
//! zero-stuffed `Pᵀ·w` is the lattice DCT of `w` unfolded (with the signs), and the
//! samples at the nodes of a grid DCT-III are the lattice DCT-III of the coefficients
//! folded, so neither needs a second grid transform. `decode` is the exact
//! least-squares solution of the ODETLAP system `(R²·LᵀL + PᵀP)·z = Pᵀh` (tests compare it
//! with the sparse direct solve), and `fit` is the exact minimiser over all cells (tests
//! check that no step improves it). A lattice at offset 0 (nodes on the block corners) is
//! not diagonal in any such basis, which is why the nodes sit at the centres.

use super::dct::{Lines, Planner, Transforms};
use super::spectral::{transpose, transpose_square};
use crate::error::{Error, Result};
use std::sync::OnceLock;

/// A lattice of `mr` x `mc` nodes with odd spacings `sr` x `sc` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LatticeShape {
    /// Lattice rows.
    pub mr: usize,
    /// Lattice columns.
    pub mc: usize,
    /// Cells between lattice rows (odd).
    pub sr: usize,
    /// Cells between lattice columns (odd).
    pub sc: usize,
}

impl LatticeShape {
    /// The smallest lattice of spacings `sr` x `sc` whose grid covers `rows` x `cols`
    /// cells (the grid is then padded at the bottom and the right).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when a spacing is even or zero, or the grid is empty.
    pub fn covering(rows: usize, cols: usize, sr: usize, sc: usize) -> Result<Self> {
        if sr % 2 == 0 || sc % 2 == 0 {
            return Err(Error::config(format!(
                "lattice spacings must be odd (were {sr} and {sc})"
            )));
        }
        if rows == 0 || cols == 0 {
            return Err(Error::config("the grid is empty"));
        }
        Ok(Self {
            mr: rows.div_ceil(sr),
            mc: cols.div_ceil(sc),
            sr,
            sc,
        })
    }
    /// Rows of the lattice's grid.
    pub fn rows(&self) -> usize {
        self.mr * self.sr
    }
    /// Columns of the lattice's grid.
    pub fn cols(&self) -> usize {
        self.mc * self.sc
    }
    /// Nodes.
    pub fn nodes(&self) -> usize {
        self.mr * self.mc
    }
    /// The grid cell `(row, col)` of node `(i, j)`.
    pub fn node_cell(&self, i: usize, j: usize) -> (usize, usize) {
        (
            i * self.sr + (self.sr - 1) / 2,
            j * self.sc + (self.sc - 1) / 2,
        )
    }
}

/// A separable 2-D DCT-II / DCT-III pair of one shape (rustdct's unnormalised
/// transforms, two lines to an FFT: see [`super::dct`]).
struct Dct2d {
    rows: usize,
    cols: usize,
    along_rows: Lines,
    along_cols: Lines,
}

impl Dct2d {
    fn new(rows: usize, cols: usize, planner: &mut Planner) -> Self {
        Self {
            rows,
            cols,
            along_rows: Lines::new(cols, planner),
            along_cols: Lines::new(rows, planner),
        }
    }

    /// DCT-II of `data` (row-major, destroyed) into `coef` (transposed: `l·rows + k`).
    fn forward(&self, data: &mut [f64], coef: &mut [f64]) {
        self.along_rows.run(data, false);
        transpose(data, coef, self.rows, self.cols);
        self.along_cols.run(coef, false);
    }

    /// DCT-III of `coef` (transposed, destroyed) into `data` (row-major).
    fn inverse(&self, coef: &mut [f64], data: &mut [f64]) {
        self.along_cols.run(coef, true);
        transpose(coef, data, self.cols, self.rows);
        self.along_rows.run(data, true);
    }

    /// [`Self::inverse`] into `coef`'s own memory when the shape is square (the same
    /// values: a transpose only moves them).
    fn inverse_owned(&self, mut coef: Vec<f64>) -> Vec<f64> {
        if self.rows != self.cols {
            let mut data = vec![0.0; self.rows * self.cols];
            self.inverse(&mut coef, &mut data);
            return data;
        }
        self.along_cols.run(&mut coef, true);
        transpose_square(&mut coef, self.rows);
        self.along_rows.run(&mut coef, true);
        coef
    }
}

/// `2 − 2·cos(πk/n)` for every frequency `k` of `n` samples: the free-border Laplacian's
/// eigenvalues along one axis.
fn mu_table(n: usize) -> Vec<f64> {
    let pi = std::f64::consts::PI;
    (0..n)
        .map(|k| 2.0 - 2.0 * (pi * k as f64 / n as f64).cos())
        .collect()
}

/// `‖cos‖²` along one axis of `n` samples: `n` for frequency 0, `n/2` otherwise.
fn norm(k: usize, n: usize) -> f64 {
    if k == 0 {
        n as f64
    } else {
        n as f64 / 2.0
    }
}

/// Per grid frequency along one axis: the lattice frequency it folds onto and the sign.
type Folds<'a> = &'a [(usize, f64)];

/// Visits every frequency `(k, l)` of an `nr` x `nc` grid but `(0, 0)`, column frequency
/// outermost: `visit((k, l), t, λ, folded)` with `λ` the Laplacian's eigenvalue,
/// `t = 1/(‖φ‖²λ²)` and `folded` the index `p·mr + q` of the lattice frequency it folds
/// onto (`None` where it vanishes there).
fn each_grid_frequency(
    (nr, nc): (usize, usize),
    (fold_r, fold_c): (Folds<'_>, Folds<'_>),
    mr: usize,
    mut visit: impl FnMut((usize, usize), f64, f64, Option<usize>),
) {
    let (mu_r, mu_c) = (mu_table(nr), mu_table(nc));
    for (l, &ml) in mu_c.iter().enumerate() {
        for (k, &mk) in mu_r.iter().enumerate() {
            if k == 0 && l == 0 {
                continue;
            }
            let lam = mk + ml;
            let t = 1.0 / (norm(k, nr) * norm(l, nc) * lam * lam);
            let ((q, a), (p, b)) = (fold_r[k], fold_c[l]);
            visit((k, l), t, lam, (a != 0.0 && b != 0.0).then_some(p * mr + q));
        }
    }
}

/// Visits every frequency of an `mr` x `mc` lattice but `(0, 0)`: `visit(p·mr + q, ψ)`
/// with `ψ = ‖φ_q‖²‖φ_p‖²`.
fn each_lattice_frequency(mr: usize, mc: usize, mut visit: impl FnMut(usize, f64)) {
    for p in 0..mc {
        for q in 0..mr {
            if p == 0 && q == 0 {
                continue;
            }
            visit(p * mr + q, norm(q, mr) * norm(p, mc));
        }
    }
}

/// The solver of one [`LatticeShape`] and `R`: transforms and spectral tables.
pub struct LatticeSolver {
    shape: LatticeShape,
    r: f64,
    grid: Dct2d,
    lattice: Dct2d,
    /// Per grid row frequency: the Laplacian's eigenvalue along the rows ([`mu_table`]).
    mu_r: Vec<f64>,
    /// Per grid column frequency: the same along the columns.
    mu_c: Vec<f64>,
    /// Per grid coefficient (transposed layout): the DCT-III input factor of `G·b`
    /// ([`Self::weights`]), tabled on the first fit: a decoder makes each line as it
    /// needs it (a grid of `f64` fewer to fault in, the same values).
    g_weight: OnceLock<Vec<f64>>,
    /// Per grid row frequency: the lattice row frequency it folds onto and the sign.
    fold_r: Vec<(usize, f64)>,
    /// Per grid column frequency: the lattice column frequency and the sign.
    fold_c: Vec<(usize, f64)>,
    /// Per lattice coefficient (transposed layout): `1/(κ·R²)`, the factor from the
    /// lattice DCT-II of `h − c` to the grid coefficients of `Pᵀ·w/R²` (0 for the
    /// constant).
    decode: Vec<f64>,
    /// Per lattice coefficient (transposed layout): `κ` (0 for the constant).
    kappa: Vec<f64>,
    /// Per lattice coefficient (transposed layout): the DCT-III input factor of the fit
    /// from the folded grid coefficients, `R²·κ/ν` scaled (0 for the constant), made on
    /// the first fit.
    fit: OnceLock<Vec<f64>>,
}

impl std::fmt::Debug for LatticeSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LatticeSolver")
            .field("shape", &self.shape)
            .field("r", &self.r)
            .finish()
    }
}

impl LatticeSolver {
    /// Prepares the transforms and tables of `shape` with smoothness `r`: `O(cells)`.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when `r` is not finite and positive, a spacing is even or
    /// the lattice has fewer than 1 x 1 nodes.
    pub fn new(shape: LatticeShape, r: f64) -> Result<Self> {
        Self::with_transforms(shape, r, Transforms::Fastest)
    }

    /// [`Self::new`] whose transforms run the FFT code path `transforms` names.
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn with_transforms(shape: LatticeShape, r: f64, transforms: Transforms) -> Result<Self> {
        if !(r.is_finite() && r > 0.0) {
            return Err(Error::config(format!("r must be finite and > 0 (was {r})")));
        }
        let LatticeShape { mr, mc, sr, sc } = shape;
        if mr == 0 || mc == 0 || sr % 2 == 0 || sc % 2 == 0 {
            return Err(Error::config(format!(
                "a lattice needs at least one node and odd spacings (was {mr}x{mc}, spacing {sr}x{sc})"
            )));
        }
        let (nr, nc) = (shape.rows(), shape.cols());
        if nr * nc < 2 {
            return Err(Error::config("the lattice's grid has fewer than 2 cells"));
        }
        let r2 = r * r;
        let fold_r: Vec<(usize, f64)> = (0..nr).map(|k| signed_fold(k, mr)).collect();
        let fold_c: Vec<(usize, f64)> = (0..nc).map(|l| signed_fold(l, mc)).collect();
        // Σ 1/(‖φ‖²λ²) over the frequencies folding onto (q, p).
        let mut f1 = vec![0.0; mr * mc];
        each_grid_frequency((nr, nc), (&fold_r, &fold_c), mr, |_, t, _, folded| {
            if let Some(i) = folded {
                f1[i] += t;
            }
        });
        let mut decode = vec![0.0; mr * mc];
        let mut kappa = vec![0.0; mr * mc];
        each_lattice_frequency(mr, mc, |i, psi| {
            let k = 1.0 + f1[i] * psi / r2;
            kappa[i] = k;
            decode[i] = 1.0 / (k * r2);
        });
        let mut planner = Planner::new(transforms);
        Ok(Self {
            shape,
            r,
            grid: Dct2d::new(nr, nc, &mut planner),
            lattice: Dct2d::new(mr, mc, &mut planner),
            mu_r: mu_table(nr),
            mu_c: mu_table(nc),
            g_weight: OnceLock::new(),
            fold_r,
            fold_c,
            decode,
            kappa,
            fit: OnceLock::new(),
        })
    }

    /// Column `l` of `G·b`'s DCT-III input factors (grid row frequencies `k`, `out` one
    /// per row): `t·half`, `t = 1/(‖φ‖²λ²)` as [`each_grid_frequency`] gives it (0 for
    /// the constant) and `half` doubling back the frequency-0 terms rustdct's DCT-III
    /// halves.
    fn weights(&self, l: usize, out: &mut [f64]) {
        let (nr, nc) = (self.shape.rows(), self.shape.cols());
        let (ml, nl) = (self.mu_c[l], norm(l, nc));
        let hl = if l == 0 { 2.0 } else { 1.0 };
        for (k, (o, &mk)) in out.iter_mut().zip(&self.mu_r).enumerate().skip(1) {
            let lam = mk + ml;
            let t = 1.0 / (norm(k, nr) * nl * lam * lam);
            *o = t * hl;
        }
        out[0] = if l == 0 {
            0.0
        } else {
            let lam = self.mu_r[0] + ml;
            (1.0 / (norm(0, nr) * nl * lam * lam)) * (2.0 * hl)
        };
    }

    /// [`Self::weights`] of every column (transposed layout), made on first use.
    fn g_weight(&self) -> &[f64] {
        self.g_weight.get_or_init(|| {
            let nr = self.shape.rows();
            let mut g = vec![0.0; nr * self.shape.cols()];
            for (l, line) in g.chunks_exact_mut(nr).enumerate() {
                self.weights(l, line);
            }
            g
        })
    }

    /// The fit's table ([`Self::fit`]'s field), made on first use: decoders never need it.
    fn fit_table(&self) -> &[f64] {
        self.fit.get_or_init(|| {
            let s = self.shape;
            let (nr, nc, mr, mc) = (s.rows(), s.cols(), s.mr, s.mc);
            let r2 = self.r * self.r;
            // Σ 1/(‖φ‖²λ⁴) over the frequencies folding onto (q, p).
            let mut f2 = vec![0.0; mr * mc];
            each_grid_frequency(
                (nr, nc),
                (&self.fold_r, &self.fold_c),
                mr,
                |_, t, lam, folded| {
                    if let Some(i) = folded {
                        f2[i] += t / (lam * lam);
                    }
                },
            );
            // The fit's diagonal operator acts on the lattice DCT-II of the samples, which
            // is the folded coefficients times ‖φ_q‖²‖φ_p‖² = psi; the DCT-III then
            // inverts with (2/mr)·(2/mc) (its halved frequency-0 terms included).
            let scale = 4.0 / (mr * mc) as f64;
            let mut fit = vec![0.0; mr * mc];
            each_lattice_frequency(mr, mc, |i, psi| {
                let nu = f2[i] * psi;
                fit[i] = if nu > 0.0 {
                    scale * psi * r2 * self.kappa[i] / nu
                } else {
                    0.0
                };
            });
            fit
        })
    }

    /// The lattice.
    pub fn shape(&self) -> LatticeShape {
        self.shape
    }
    /// The mean `c` of node values `h` and the lattice DCT-II of `K⁻¹·(h − c)/R²`
    /// (transposed layout): what [`Self::decode`] unfolds onto the grid's frequencies.
    #[track_caller]
    fn node_coefficients(&self, h: &[f64]) -> (f64, Vec<f64>) {
        assert_eq!(h.len(), self.shape.nodes(), "one value per lattice node");
        let c = h.iter().sum::<f64>() / h.len() as f64;
        let mut w: Vec<f64> = h.iter().map(|v| v - c).collect();
        let mut wc = vec![0.0; w.len()];
        self.lattice.forward(&mut w, &mut wc);
        drop(w);
        wc.iter_mut().zip(&self.decode).for_each(|(x, d)| *x *= d);
        (c, wc)
    }

    /// Column frequency `l` of the grid DCT-II of the zero-stuffed `Pᵀ·w` (its first
    /// `line.len()` row frequencies) into `line` (zeros): the lattice's coefficients `wc`
    /// ([`Self::node_coefficients`]) unfolded with their signs, times `G`'s weights (from
    /// the table when a fit made it, else made in place: the same values). A frequency
    /// that folds onto none leaves `line` zero.
    fn unfold(&self, l: usize, wc: &[f64], line: &mut [f64]) {
        let (p, b) = self.fold_c[l];
        if b == 0.0 {
            return;
        }
        let (nr, mr) = (self.shape.rows(), self.shape.mr);
        match self.g_weight.get() {
            Some(g) => line.copy_from_slice(&g[l * nr..l * nr + line.len()]),
            None => self.weights(l, line),
        }
        let lattice = &wc[p * mr..(p + 1) * mr];
        for (x, &(q, a)) in line.iter_mut().zip(&self.fold_r) {
            *x *= a * b;
            *x *= lattice[q];
        }
    }

    /// The surface the ODETLAP system gives node values `h` (row-major, `mr·mc`): one value
    /// per cell of the lattice's grid, row-major.
    ///
    /// # Panics
    /// When `h` does not hold one value per node.
    #[track_caller]
    pub fn decode(&self, h: &[f64]) -> Vec<f64> {
        let s = self.shape;
        let (c, wc) = self.node_coefficients(h);
        // The grid DCT-II of the zero-stuffed Pᵀ·w: the lattice's coefficients unfolded.
        let (nr, nc) = (s.rows(), s.cols());
        let mut coef = vec![0.0; nr * nc];
        for (l, line) in coef.chunks_exact_mut(nr).enumerate() {
            self.unfold(l, &wc, line);
        }
        let mut z = self.grid.inverse_owned(coef);
        z.iter_mut().for_each(|v| *v += c);
        z
    }

    /// The surface [`Self::decode`] gives node values `h`, low-passed to its first
    /// `k_max` x `l_max` frequencies (row and column; the grid's, capped) and evaluated at
    /// rows `xs` and columns `ys` (cell positions, fractional allowed; the values at
    /// `xs[i]`, `ys[j]` row-major): what an overview of the grid takes, at a cost of
    /// `O(nodes·log nodes + k_max·l_max + (xs + ys)·k_max·l_max)` instead of a
    /// transform of every cell. With every frequency kept, at whole cells, the values
    /// are [`Self::decode`]'s (to rounding).
    ///
    /// # Panics
    /// When `h` does not hold one value per node.
    #[track_caller]
    pub(crate) fn decode_low_at(
        &self,
        h: &[f64],
        (k_max, l_max): (usize, usize),
        xs: &[f64],
        ys: &[f64],
    ) -> Vec<f64> {
        let s = self.shape;
        let (nr, nc) = (s.rows(), s.cols());
        let (kk, ll) = (k_max.clamp(1, nr), l_max.clamp(1, nc));
        let (c, wc) = self.node_coefficients(h);
        // The kept coefficients (transposed: `l·kk + k`), as `decode` makes them, with
        // the frequency-0 terms halved as the DCT-III halves them.
        let mut coef = vec![0.0; kk * ll];
        for (l, line) in coef.chunks_exact_mut(kk).enumerate() {
            self.unfold(l, &wc, line);
            line[0] *= 0.5;
            if l == 0 {
                line.iter_mut().for_each(|x| *x *= 0.5);
            }
        }
        let cosines = |at: &[f64], n: usize, m: usize| -> Vec<f64> {
            let pi = std::f64::consts::PI;
            at.iter()
                .flat_map(|&x| (0..m).map(move |k| (pi * k as f64 * (x + 0.5) / n as f64).cos()))
                .collect()
        };
        let (a, b) = (cosines(xs, nr, kk), cosines(ys, nc, ll));
        // t[i][l] = Σ_k a[i][k]·coef[l][k]; z[i][j] = c + Σ_l t[i][l]·b[j][l].
        let mut z = Vec::with_capacity(xs.len() * ys.len());
        let mut t = vec![0.0; ll];
        for ai in a.chunks_exact(kk) {
            for (tl, line) in t.iter_mut().zip(coef.chunks_exact(kk)) {
                *tl = ai.iter().zip(line).map(|(x, y)| x * y).sum::<f64>();
            }
            for bj in b.chunks_exact(ll) {
                z.push(c + t.iter().zip(bj).map(|(x, y)| x * y).sum::<f64>());
            }
        }
        z
    }

    /// The node values whose surface ([`Self::decode`]) is closest to `target` (one value
    /// per cell of the lattice's grid, row-major, all finite) in the least-squares sense
    /// over every cell.
    ///
    /// # Panics
    /// When `target` does not hold one value per cell.
    #[track_caller]
    pub fn fit(&self, target: &[f64]) -> Vec<f64> {
        let s = self.shape;
        let (nr, nc, mr) = (s.rows(), s.cols(), s.mr);
        assert_eq!(target.len(), nr * nc, "one target value per cell");
        let mean = target.iter().sum::<f64>() / target.len() as f64;
        let mut y: Vec<f64> = target.iter().map(|v| v - mean).collect();
        let mut coef = vec![0.0; nr * nc];
        self.grid.forward(&mut y, &mut coef);
        drop(y);
        // G·y sampled at the nodes is a lattice DCT-III: fold G's coefficients (without
        // the DCT-III's halved frequency-0 terms, which g_weight doubles back).
        let mut folded = vec![0.0; s.nodes()];
        for (l, (line, weights)) in coef
            .chunks_exact(nr)
            .zip(self.g_weight().chunks_exact(nr))
            .enumerate()
        {
            let (p, b) = self.fold_c[l];
            if b == 0.0 {
                continue;
            }
            let b = if l == 0 { b / 2.0 } else { b };
            let lattice = &mut folded[p * mr..(p + 1) * mr];
            for (k, ((&x, &g), &(q, a))) in line.iter().zip(weights).zip(&self.fold_r).enumerate() {
                let a = if k == 0 { a / 2.0 } else { a };
                lattice[q] += a * b * g * x;
            }
        }
        drop(coef);
        folded
            .iter_mut()
            .zip(self.fit_table())
            .for_each(|(x, f)| *x *= f);
        let mut v = vec![0.0; s.nodes()];
        self.lattice.inverse(&mut folded, &mut v);
        v.iter_mut().for_each(|x| *x += mean);
        v
    }
}

/// The lattice frequency that grid frequency `k` folds onto when sampled at the centres of
/// `m` blocks, and the sign: `cos(πk(i + ½)/m) = sign·cos(πq(i + ½)/m)` for every node
/// `i` (sign 0: it vanishes there). Shifting `k` by `2m` negates it (`2π(i + ½)` is an
/// odd multiple of π), and so does reflecting it to `2m − k`.
fn signed_fold(k: usize, m: usize) -> (usize, f64) {
    let k = k % (4 * m);
    let (k, sign) = if k < 2 * m {
        (k, 1.0)
    } else {
        (k - 2 * m, -1.0)
    };
    match k.cmp(&m) {
        std::cmp::Ordering::Less => (k, sign),
        std::cmp::Ordering::Equal => (0, 0.0),
        std::cmp::Ordering::Greater => (2 * m - k, -sign),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Solver;

    fn terrain(rows: usize, cols: usize) -> Vec<f64> {
        (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as f64, (i % cols) as f64);
                300.0 + 40.0 * (r / 4.0).sin() * (c / 5.0).cos() + 0.3 * r * c / 10.0
                    - 7.0 * ((r + 2.0 * c) / 3.0).sin()
            })
            .collect()
    }

    fn points(s: &LatticeShape, h: &[f64]) -> Vec<(usize, f64)> {
        let mut pts = Vec::new();
        for i in 0..s.mr {
            for j in 0..s.mc {
                let (r, c) = s.node_cell(i, j);
                pts.push((r * s.cols() + c, h[i * s.mc + j]));
            }
        }
        pts
    }

    #[test]
    fn decode_low_at_every_frequency_is_decode() {
        let shape = LatticeShape::covering(40, 33, 5, 3).unwrap();
        let solver = LatticeSolver::new(shape, 0.7).unwrap();
        let h: Vec<f64> = (0..shape.nodes())
            .map(|i| 100.0 + 30.0 * ((i as f64) / 7.0).sin() + (i % 5) as f64)
            .collect();
        let full = solver.decode(&h);
        let (nr, nc) = (shape.rows(), shape.cols());
        let xs: Vec<f64> = (0..nr).map(|i| i as f64).collect();
        let ys: Vec<f64> = (0..nc).map(|j| j as f64).collect();
        let at = solver.decode_low_at(&h, (nr, nc), &xs, &ys);
        let worst = full
            .iter()
            .zip(&at)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst}");
        // Low-passed to a quarter of the frequencies, at every fourth cell: close to the
        // surface there (it is smooth between nodes 5 and 3 cells apart).
        let xs: Vec<f64> = (0..nr / 4).map(|i| (4 * i + 2) as f64).collect();
        let ys: Vec<f64> = (0..nc / 4).map(|j| (4 * j + 2) as f64).collect();
        let low = solver.decode_low_at(&h, (nr / 4, nc / 4), &xs, &ys);
        let mut rms = 0.0;
        for (i, &x) in xs.iter().enumerate() {
            for (j, &y) in ys.iter().enumerate() {
                let d = low[i * ys.len() + j] - full[x as usize * nc + y as usize];
                rms += d * d;
            }
        }
        let rms = (rms / low.len() as f64).sqrt();
        assert!(rms > 0.0 && rms < 3.0, "{rms}");
    }

    #[test]
    fn decode_is_the_sparse_least_squares_solution() {
        for (shape, r) in [
            (
                LatticeShape {
                    mr: 4,
                    mc: 5,
                    sr: 3,
                    sc: 5,
                },
                0.01,
            ),
            (
                LatticeShape {
                    mr: 6,
                    mc: 3,
                    sr: 5,
                    sc: 7,
                },
                0.3,
            ),
            (
                LatticeShape {
                    mr: 1,
                    mc: 7,
                    sr: 3,
                    sc: 1,
                },
                1.0,
            ),
        ] {
            let solver = LatticeSolver::new(shape, r).unwrap();
            let h: Vec<f64> = (0..shape.nodes())
                .map(|i| 100.0 + ((i * 37) % 23) as f64 * 3.5 - (i % 4) as f64)
                .collect();
            let z = solver.decode(&h);
            let mut sparse = Solver::new(shape.rows(), shape.cols(), r).unwrap();
            let want = sparse.solve_sparse(&points(&shape, &h)).unwrap();
            let d = z
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-7, "{shape:?}: differs by {d}");
        }
    }

    #[test]
    fn fit_is_the_least_squares_minimum() {
        let shape = LatticeShape {
            mr: 5,
            mc: 6,
            sr: 5,
            sc: 3,
        };
        let solver = LatticeSolver::new(shape, 0.01).unwrap();
        let g = terrain(shape.rows(), shape.cols());
        let h = solver.fit(&g);
        let err = |h: &[f64]| {
            solver
                .decode(h)
                .iter()
                .zip(&g)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
        };
        let best = err(&h);
        // The original elevations at the nodes are a worse choice.
        let plain: Vec<f64> = points(&shape, &h)
            .iter()
            .map(|&(cell, _)| g[cell])
            .collect();
        assert!(best < 0.9 * err(&plain), "{best} vs {}", err(&plain));
        // No step along a node (or a random direction) improves it: the gradient is zero.
        for probe in 0..shape.nodes() {
            for step in [0.25, -0.25] {
                let mut moved = h.clone();
                moved[probe] += step;
                assert!(err(&moved) >= best - 1e-9 * best.max(1.0), "node {probe}");
            }
        }
        // Quadratic: moving by ±t changes the error equally.
        let dir: Vec<f64> = (0..h.len()).map(|i| ((i * 7) % 5) as f64 - 2.0).collect();
        let at = |t: f64| {
            err(&h
                .iter()
                .zip(&dir)
                .map(|(a, d)| a + t * d)
                .collect::<Vec<_>>())
        };
        let (up, down) = (at(0.1) - best, at(-0.1) - best);
        assert!(up > 0.0 && (up - down).abs() < 1e-6 * up, "{up} vs {down}");
    }

    #[test]
    fn a_decode_is_the_same_with_or_without_the_fits_table() {
        // A decoder makes each column's weights as it goes; after a fit they come from
        // the table. Square and oblong grids (the square one transposed in place).
        for (rows, cols, sr, sc) in [(45, 45, 5, 5), (40, 33, 3, 5), (21, 35, 7, 1)] {
            let shape = LatticeShape::covering(rows, cols, sr, sc).unwrap();
            let fresh = LatticeSolver::new(shape, 0.1).unwrap();
            let fitted = LatticeSolver::new(shape, 0.1).unwrap();
            let h = fitted.fit(&terrain(shape.rows(), shape.cols()));
            assert!(fitted.g_weight.get().is_some() && fresh.g_weight.get().is_none());
            let (a, b) = (fresh.decode(&h), fitted.decode(&h));
            assert_eq!(a.len(), shape.rows() * shape.cols());
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{rows}x{cols} at {sr}x{sc}"
            );
        }
    }

    #[test]
    fn spacings_must_be_odd() {
        assert!(LatticeShape::covering(10, 10, 4, 3).is_err());
        let s = LatticeShape::covering(10, 11, 3, 5).unwrap();
        assert_eq!((s.mr, s.mc, s.rows(), s.cols()), (4, 3, 12, 15));
        assert!(LatticeSolver::new(s, 0.0).is_err());
        assert!(LatticeSolver::new(s, f64::NAN).is_err());
    }

    #[test]
    fn a_grid_cosine_at_the_centres_is_a_signed_lattice_cosine() {
        let pi = std::f64::consts::PI;
        for (m, sp) in [(1, 3), (2, 5), (5, 3), (7, 1)] {
            let n = m * sp;
            for k in 0..n {
                let (q, sign) = signed_fold(k, m);
                for i in 0..m {
                    let x = (i * sp + (sp - 1) / 2) as f64;
                    let grid = (pi * k as f64 * (x + 0.5) / n as f64).cos();
                    let lattice = sign * (pi * q as f64 * (i as f64 + 0.5) / m as f64).cos();
                    assert!((grid - lattice).abs() < 1e-12, "m {m} s {sp} k {k} i {i}");
                }
            }
        }
    }
}
