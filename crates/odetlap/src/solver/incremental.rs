//! Exact solves for a growing point set: a Woodbury update against a factorization that
//! is refreshed every few rounds.
//!
//! Adding points `u_1..u_m` to a factorized set adds `U·Uᵀ` (unit columns) to the normal
//! matrix `A₀` and `Σ h_j·e_{u_j}` to the right-hand side. With `W = A₀⁻¹·U` and
//! `y = A₀⁻¹·b`,
//!
//! ```text
//!   z = (A₀ + U·Uᵀ)⁻¹·b = y − W·(I + Uᵀ·W)⁻¹·Uᵀ·y
//! ```
//!
//! Each round costs one triangular solve with k right-hand sides (measured on 400x400:
//! 0.15 s for k = 10 against 0.54 s for a numeric refactorization) plus O(n·m) dense work.
//! `W` holds up to [`IncrementalSolver::max_columns`] columns (64 MiB at most); past that
//! the whole set is refactorized and `W` emptied. The result equals a fresh direct solve to
//! rounding (tested to 1e-9 relative); the decoder always does the fresh direct solve.
//!
//! While the set has at most [`IncrementalSolver::spectral_limit`] points, none of this is
//! needed: the point-space solve grows its factor by one row per point (see
//! `spectral.rs`), which costs `O(m²)` per point and two transforms per round, against a
//! k-column sparse solve per round here. So the limit is higher than a single solve's
//! ([`Solver::spectral_limit`]): `26·√n`, at most 4096 points (a factor of at most
//! 128 MiB) or `8·√n` on grids over 512x512 (8,192 on 1024x1024, 512 MiB, as much as
//! the sparse factor of so large a grid). Measured on the tiles of the 2014x2199 GEBCO DEM (160x160 domains, up to
//! 4,150 points with their neighbours' pins), one thread: the tile loops take 355 s with
//! the limit at `8·√n`, 170 s at `16·√n` and 146 s at `26·√n`; 368 s with no point-space
//! solves at all.

use super::shape::check_points;
use super::sparse::Solver;
use super::spectral::Growing;
use crate::error::{Error, Result};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// Most memory `W` may take, in `f64` values.
const W_BUDGET_VALUES: usize = 8 << 20;
/// Most columns `W` may hold, whatever the budget.
const W_MAX_COLUMNS: usize = 128;

/// A [`Solver`] for point sets that grow between solves.
pub struct IncrementalSolver {
    solver: Solver,
    n: usize,
    max_columns: usize,
    /// Every point so far.
    points: Vec<(usize, f64)>,
    in_set: Vec<bool>,
    /// `A₀⁻¹·b` for the current right-hand side.
    y: Vec<f64>,
    /// `A₀⁻¹·e_u` for each point added since the last factorization, column-major.
    w: Vec<f64>,
    /// The cells of those points.
    added: Vec<usize>,
    factored: bool,
    /// Up to this many points, the set is solved in point space by `growing`.
    spectral_limit: usize,
    growing: Growing,
}

impl IncrementalSolver {
    /// Analyses a `rows` x `cols` grid with smoothness `r` (see [`Solver::new`]).
    pub fn new(rows: usize, cols: usize, r: f64) -> Result<Self> {
        let solver = Solver::new(rows, cols, r)?;
        let n = rows * cols;
        // 8·m² bytes of factor: at most 128 MiB, or 512 bytes a cell on large grids,
        // where the sparse factor it replaces takes as much.
        let root = (n as f64).sqrt();
        let spectral_limit = ((26.0 * root) as usize).min(((8.0 * root) as usize).max(4096));
        Ok(Self {
            solver,
            n,
            max_columns: (W_BUDGET_VALUES / n).min(W_MAX_COLUMNS),
            points: Vec::new(),
            in_set: vec![false; n],
            y: Vec::new(),
            w: Vec::new(),
            added: Vec::new(),
            factored: false,
            spectral_limit,
            growing: Growing::with_capacity_limit(spectral_limit),
        })
    }

    /// Up to how many points the set is solved in point space.
    pub fn spectral_limit(&self) -> usize {
        self.spectral_limit
    }

    /// How many added points are absorbed by Woodbury updates before a refactorization.
    pub fn max_columns(&self) -> usize {
        self.max_columns
    }

    /// Adds `new` points (not yet in the set) and returns the solution for all points.
    ///
    /// # Errors
    /// As [`Solver::solve`], when a point repeats one already added or is invalid.
    pub fn add(&mut self, new: &[(usize, f64)]) -> Result<Vec<f64>> {
        if !new.is_empty() {
            check_points(self.n, new)?;
        }
        if let Some(&(i, _)) = new.iter().find(|p| self.in_set[p.0]) {
            return Err(Error::input(format!("point {i} is already in the set")));
        }
        for &(i, _) in new {
            self.in_set[i] = true;
        }
        self.points.extend_from_slice(new);
        if self.points.is_empty() {
            return Err(Error::input("at least one point is needed to reconstruct"));
        }
        if self.points.len() <= self.spectral_limit {
            let spec = self.solver.spectral()?;
            return self.growing.add(spec, new);
        }
        if !self.factored || self.added.len() + new.len() > self.max_columns {
            return self.refactor();
        }
        // W_new = A₀⁻¹·U_new, and the right-hand side gains Σ h·e_u.
        let k = new.len();
        let mut w_new = vec![0.0; self.n * k];
        for (j, &(i, _)) in new.iter().enumerate() {
            w_new[j * self.n + i] = 1.0;
        }
        self.solver.solve_factored(&mut w_new, k)?;
        for (j, &(_, h)) in new.iter().enumerate() {
            let col = &w_new[j * self.n..(j + 1) * self.n];
            self.y.iter_mut().zip(col).for_each(|(y, &w)| *y += h * w);
        }
        self.w.extend_from_slice(&w_new);
        self.added.extend(new.iter().map(|p| p.0));
        let m = self.added.len();
        let col = |j: usize| &self.w[j * self.n..(j + 1) * self.n];
        let c = Mat::<f64>::from_fn(m, m, |a, b| {
            col(b)[self.added[a]] + if a == b { 1.0 } else { 0.0 }
        });
        let uy = Mat::<f64>::from_fn(m, 1, |a, _| self.y[self.added[a]]);
        let s = c
            .llt(Side::Lower)
            .map_err(|e| Error::Solver(format!("capacitance matrix: {e:?}")))?
            .solve(&uy);
        let mut z = self.y.clone();
        for j in 0..m {
            let sj = s[(j, 0)];
            z.iter_mut().zip(col(j)).for_each(|(z, &w)| *z -= sj * w);
        }
        Ok(z)
    }

    fn refactor(&mut self) -> Result<Vec<f64>> {
        self.solver.factor(self.points.iter().map(|p| p.0))?;
        let mut y = vec![0.0; self.n];
        for &(i, h) in &self.points {
            y[i] = h;
        }
        self.solver.solve_factored(&mut y, 1)?;
        self.y = y.clone();
        self.w.clear();
        self.added.clear();
        self.factored = true;
        Ok(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_fresh_direct_solves() {
        let (rows, cols) = (37, 41);
        let n = rows * cols;
        let mut inc = IncrementalSolver::new(rows, cols, 0.01).unwrap();
        inc.max_columns = 25;
        // Point space up to 50 points, then Woodbury updates and refactorizations.
        inc.spectral_limit = 50;
        let mut all: Vec<(usize, f64)> = Vec::new();
        let mut next = 0usize;
        for round in 0..12 {
            let k = if round == 0 { 30 } else { 7 };
            let new: Vec<(usize, f64)> = (0..k)
                .map(|_| {
                    next += 1;
                    ((next * 7919) % n, ((next * 31) % 200) as f64 - 50.0)
                })
                .collect();
            let z = inc.add(&new).unwrap();
            all.extend_from_slice(&new);
            let fresh = Solver::new(rows, cols, 0.01).unwrap().solve(&all).unwrap();
            let diff: f64 = z.iter().zip(&fresh).map(|(a, b)| (a - b).powi(2)).sum();
            let norm: f64 = fresh.iter().map(|v| v * v).sum();
            assert!(
                (diff / norm).sqrt() < 1e-9,
                "round {round}: {:e}",
                (diff / norm).sqrt()
            );
        }
        assert!(
            inc.add(&[(all[0].0, 1.0)]).is_err(),
            "a repeated point is refused"
        );
    }
}
