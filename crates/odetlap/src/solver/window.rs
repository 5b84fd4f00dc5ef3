//! Approximate solves for a growing point set: local re-solves in windows around the new
//! points, between exact global solves.
//!
//! A stored point changes the ODETLAP surface mostly within a few point spacings of
//! itself: the other points hold the surface in place. So after points are added, the
//! surface is corrected window by window: for a `W` x `W` window around each new point,
//! with every cell outside the window held at its current value, solve
//!
//! ```text
//!   A_ww · δ_w = (b − A·z)_w,     z_w += δ_w
//! ```
//!
//! where `A = R²·LᵀL + PᵀP` is the global normal matrix and `b = Pᵀh`: the exact
//! minimiser over the window's cells (a block Gauss-Seidel step). Windows are moved inside
//! the grid at its borders, so all share one shape and one symbolic analysis; the numeric
//! factorization of a 41x41 window takes about a millisecond. [`WindowedSolver::exact`]
//! does a global direct solve, which the refinement loop calls every few iterations and
//! before it trusts a stopping rule; the decoder always solves globally.

use super::shape::check_points;
use super::sparse::Solver;
use crate::error::{Error, Result};

/// Offsets `(dr, dc)` of the 13-point stencil of `LᵀL`.
const STENCIL: [(isize, isize); 13] = [
    (-2, 0),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -2),
    (0, -1),
    (0, 0),
    (0, 1),
    (0, 2),
    (1, -1),
    (1, 0),
    (1, 1),
    (2, 0),
];

/// A solver that updates its surface locally as points are added.
pub struct WindowedSolver {
    rows: usize,
    cols: usize,
    r2: f64,
    global: Solver,
    window: Solver,
    /// Window shape.
    wr: usize,
    wc: usize,
    /// Every point so far, and which cells are points, with their values.
    points: Vec<(usize, f64)>,
    pinned: Vec<bool>,
    h: Vec<f64>,
    /// The current surface.
    z: Vec<f64>,
    /// For each entry of the window pattern (lower triangle, column order): the window
    /// cells of its column and row.
    entries: Vec<(u32, u32)>,
    values: Vec<f64>,
    rhs: Vec<f64>,
    has_surface: bool,
}

impl WindowedSolver {
    /// A solver for a `rows` x `cols` grid with smoothness `r` and windows of
    /// `window` x `window` cells (smaller when the grid is).
    ///
    /// # Errors
    /// As [`Solver::new`]; [`Error::InvalidConfig`] when `window` is below 5.
    pub fn new(rows: usize, cols: usize, r: f64, window: usize) -> Result<Self> {
        if window < 5 {
            return Err(Error::config(format!(
                "the solve window must be at least 5 cells (was {window})"
            )));
        }
        let global = Solver::new(rows, cols, r)?;
        let (wr, wc) = (window.min(rows), window.min(cols));
        let mut win = Solver::new(wr, wc, r)?;
        let sp = win.sparse()?;
        let mut entries = Vec::with_capacity(sp.shape.base.len());
        let (col_ptr, row_idx) = (sp.shape.pattern.col_ptr(), sp.shape.pattern.row_idx());
        for j in 0..wr * wc {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                entries.push((j as u32, i as u32));
            }
        }
        let n = rows * cols;
        Ok(Self {
            rows,
            cols,
            r2: r * r,
            global,
            values: vec![0.0; entries.len()],
            rhs: vec![0.0; wr * wc],
            window: win,
            wr,
            wc,
            points: Vec::new(),
            pinned: vec![false; n],
            h: vec![0.0; n],
            z: vec![0.0; n],
            entries,
            has_surface: false,
        })
    }

    /// The current surface (row-major, every cell).
    pub fn surface(&self) -> &[f64] {
        &self.z
    }

    /// Every point added so far.
    pub fn points(&self) -> &[(usize, f64)] {
        &self.points
    }

    fn push(&mut self, new: &[(usize, f64)]) -> Result<()> {
        let n = self.rows * self.cols;
        for &(i, v) in new {
            if i >= n || self.pinned[i] {
                return Err(Error::input(format!(
                    "point index {i} is outside the grid or already stored"
                )));
            }
            if !v.is_finite() {
                return Err(Error::input(format!("point {i} has value {v}")));
            }
        }
        check_points(n, new)?;
        for &(i, v) in new {
            self.pinned[i] = true;
            self.h[i] = v;
            self.points.push((i, v));
        }
        Ok(())
    }

    /// Adds `new` points and solves the whole grid exactly.
    pub fn add_exact(&mut self, new: &[(usize, f64)]) -> Result<&[f64]> {
        self.push(new)?;
        self.exact()
    }

    /// Solves the whole grid exactly for the points so far.
    pub fn exact(&mut self) -> Result<&[f64]> {
        let mut pts = self.points.clone();
        pts.sort_unstable_by_key(|p| p.0);
        self.z = self.global.solve(&pts)?;
        self.has_surface = true;
        Ok(&self.z)
    }

    /// Adds `new` points and corrects the surface in a window around each, in the order
    /// given. Without a surface yet, solves exactly instead.
    pub fn add_local(&mut self, new: &[(usize, f64)]) -> Result<&[f64]> {
        if !self.has_surface {
            return self.add_exact(new);
        }
        self.push(new)?;
        for &(cell, _) in new {
            self.window_update(cell)?;
        }
        Ok(&self.z)
    }

    fn deg(&self, r: usize, c: usize) -> f64 {
        ((r > 0) as u8 + (c > 0) as u8 + (c + 1 < self.cols) as u8 + (r + 1 < self.rows) as u8)
            as f64
    }

    /// Entry `(a, b)` of the global normal matrix for cells `a` and `b` at most two
    /// apart (the closed form of `system.rs`).
    fn entry(&self, (ra, ca): (usize, usize), (rb, cb): (usize, usize)) -> f64 {
        let (dr, dc) = (ra.abs_diff(rb), ca.abs_diff(cb));
        let v = match (dr, dc) {
            (0, 0) => {
                let d = self.deg(ra, ca);
                d * d + d
            }
            (1, 0) | (0, 1) => -(self.deg(ra, ca) + self.deg(rb, cb)),
            (1, 1) => 2.0,
            _ => 1.0,
        };
        let pin = (dr, dc) == (0, 0) && self.pinned[ra * self.cols + ca];
        self.r2 * v + if pin { 1.0 } else { 0.0 }
    }

    /// `(b − A·z)` at cell `(r, c)`.
    fn residual(&self, r: usize, c: usize) -> f64 {
        let i = r * self.cols + c;
        let mut s = if self.pinned[i] { self.h[i] } else { 0.0 };
        for (dr, dc) in STENCIL {
            let (rr, cc) = (r as isize + dr, c as isize + dc);
            if rr < 0 || cc < 0 || rr >= self.rows as isize || cc >= self.cols as isize {
                continue;
            }
            let (rr, cc) = (rr as usize, cc as usize);
            s -= self.entry((r, c), (rr, cc)) * self.z[rr * self.cols + cc];
        }
        s
    }

    fn window_update(&mut self, cell: usize) -> Result<()> {
        let (r, c) = (cell / self.cols, cell % self.cols);
        let r0 = r.saturating_sub(self.wr / 2).min(self.rows - self.wr);
        let c0 = c.saturating_sub(self.wc / 2).min(self.cols - self.wc);
        let wc = self.wc;
        let at = |k: u32| (r0 + k as usize / wc, c0 + k as usize % wc);
        for e in 0..self.entries.len() {
            let (j, i) = self.entries[e];
            self.values[e] = self.entry(at(j), at(i));
        }
        for k in 0..self.wr * self.wc {
            let (rr, cc) = at(k as u32);
            self.rhs[k] = self.residual(rr, cc);
        }
        let values = std::mem::take(&mut self.values);
        let res = self.window.factor_values(&values);
        self.values = values;
        res?;
        let mut rhs = std::mem::take(&mut self.rhs);
        self.window.solve_factored(&mut rhs, 1)?;
        for (k, d) in rhs.iter().enumerate() {
            let (rr, cc) = at(k as u32);
            self.z[rr * self.cols + cc] += d;
        }
        self.rhs = rhs;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(rows: usize, cols: usize, count: usize, salt: usize) -> Vec<(usize, f64)> {
        let mut v: Vec<(usize, f64)> = (0..count)
            .map(|i| {
                let cell = (i * 7919 + salt * 104_729 + 13) % (rows * cols);
                (
                    cell,
                    ((cell % 97) as f64 * 0.7).sin() * 50.0 + (cell / cols) as f64,
                )
            })
            .collect();
        v.sort_unstable_by_key(|p| p.0);
        v.dedup_by_key(|p| p.0);
        v
    }

    #[test]
    fn a_window_covering_the_grid_is_the_exact_solve() {
        let (rows, cols) = (20, 23);
        let first = pts(rows, cols, 30, 0);
        let more: Vec<_> = pts(rows, cols, 8, 1)
            .into_iter()
            .filter(|p| !first.iter().any(|q| q.0 == p.0))
            .collect();
        let mut w = WindowedSolver::new(rows, cols, 0.05, 64).unwrap();
        w.add_exact(&first).unwrap();
        let local = w.add_local(&more[..1]).unwrap().to_vec();
        let mut all = first.clone();
        all.push(more[0]);
        all.sort_unstable_by_key(|p| p.0);
        let exact = Solver::new(rows, cols, 0.05).unwrap().solve(&all).unwrap();
        for (a, b) in local.iter().zip(&exact) {
            assert!((a - b).abs() < 1e-8 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }

    #[test]
    fn small_windows_take_most_of_the_change_and_larger_ones_more() {
        let (rows, cols) = (80, 90);
        let first = pts(rows, cols, 400, 0);
        let cell = 40 * cols + 45;
        assert!(!first.iter().any(|p| p.0 == cell));
        let rms = |a: &[f64], b: &[f64]| {
            (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
        };
        let max = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        };
        let mut misses = Vec::new();
        for window in [21, 41] {
            let mut w = WindowedSolver::new(rows, cols, 0.01, window).unwrap();
            let before = w.add_exact(&first).unwrap().to_vec();
            let new = [(cell, before[cell] + 100.0)];
            let local = w.add_local(&new).unwrap().to_vec();
            let exact = w.exact().unwrap().to_vec();
            // The new point moves the surface by up to 100.
            let moved = max(&before, &exact);
            assert!(moved > 50.0, "{moved}");
            assert!(max(&local, &exact) < 0.2 * moved, "window {window}");
            assert!(
                rms(&local, &exact) < 0.3 * rms(&before, &exact),
                "window {window}"
            );
            misses.push(max(&local, &exact));
        }
        assert!(misses[1] < 0.5 * misses[0], "{misses:?}");
        let mut w = WindowedSolver::new(rows, cols, 0.01, 21).unwrap();
        w.add_exact(&first).unwrap();
        // Windows at the border are moved inside the grid.
        let corner = [(1, 0.0), ((rows - 1) * cols + cols - 2, 0.0)];
        w.add_local(&corner).unwrap();
        assert!(w.add_local(&corner[..1]).is_err(), "points are stored once");
    }
}
