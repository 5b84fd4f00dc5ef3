//! Least-squares point values (beyond the paper).
//!
//! The reconstruction is linear in the stored values: `z = G·h` with
//! `G = (R²·LᵀL + PᵀP)⁻¹·Pᵀ`. Storing the original elevations at the points is one choice
//! of `h`; the values that minimise `Σ_valid (z − t)²` over every valid cell are another,
//! and a better one: they spread each point's influence so that the whole surface, not the
//! point itself, matches the terrain. They solve `Gᵀ·W·G·h = Gᵀ·W·t` (W: 1 on valid
//! cells, 0 on voids), which conjugate gradients solves with two solves of the ODETLAP
//! system per iteration, reusing one factorization.

use crate::config::research::FitParams;
use crate::error::Result;
use crate::grid::Grid;
use crate::research::codec::fitted::Lattice;
use crate::research::refine::IterationStats;
use crate::solver::Solver;

/// What [`fit_values`] found.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// One value per point, in the order of the cells given.
    pub values: Vec<f64>,
    /// The surface `G·values`, one value per cell.
    pub surface: Vec<f64>,
    /// Conjugate-gradient iterations run.
    pub iterations: usize,
}

/// Fits values at `cells` (distinct, in the grid) so that the reconstruction is closest to
/// `target` in the least-squares sense over its valid cells, starting from `start` (one
/// value per cell of `cells`; the original elevations are a good start).
///
/// Stops after `max_iterations` or when the gradient has fallen below `rel_tol` times its
/// first norm. Deterministic: the same inputs give the same bits.
///
/// # Errors
/// Those of the solver.
pub fn fit_values(
    solver: &mut Solver,
    target: &Grid,
    cells: &[usize],
    start: &[f64],
    max_iterations: usize,
    rel_tol: f64,
) -> Result<Fitted> {
    let n = solver.rows() * solver.cols();
    debug_assert_eq!(target.len(), n);
    debug_assert_eq!(cells.len(), start.len());
    solver.factor(cells.iter().copied())?;
    // G·h: scatter onto the cells, solve.
    let mut field = vec![0.0; n];
    let apply_g = |solver: &mut Solver, h: &[f64], out: &mut Vec<f64>| -> Result<()> {
        out.iter_mut().for_each(|v| *v = 0.0);
        for (&c, &v) in cells.iter().zip(h) {
            out[c] = v;
        }
        solver.solve_factored(out, 1)
    };
    // Gᵀ·f = P·A⁻¹·f (A is symmetric), with f zeroed on voids.
    let apply_gt = |solver: &mut Solver, f: &mut Vec<f64>| -> Result<Vec<f64>> {
        for (v, t) in f.iter_mut().zip(target.values()) {
            if t.is_nan() {
                *v = 0.0;
            }
        }
        solver.solve_factored(f, 1)?;
        Ok(cells.iter().map(|&c| f[c]).collect())
    };
    let mut x = start.to_vec();
    let mut z = vec![0.0; n];
    apply_g(solver, &x, &mut z)?;
    // Gradient side: r = Gᵀ·W·(t − G·x).
    for ((f, &zi), &t) in field.iter_mut().zip(&z).zip(target.values()) {
        *f = if t.is_nan() { 0.0 } else { t - zi };
    }
    let mut r = apply_gt(solver, &mut field)?;
    let mut p = r.clone();
    let mut rr: f64 = r.iter().map(|v| v * v).sum();
    let stop = rr.sqrt() * rel_tol;
    let mut zp = vec![0.0; n];
    let mut iterations = 0;
    while iterations < max_iterations && rr.sqrt() > stop && rr > 0.0 {
        apply_g(solver, &p, &mut zp)?;
        field.copy_from_slice(&zp);
        let ap = apply_gt(solver, &mut field)?;
        let pap: f64 = p.iter().zip(&ap).map(|(a, b)| a * b).sum();
        if pap <= 0.0 {
            break;
        }
        let alpha = rr / pap;
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        for (zi, &d) in z.iter_mut().zip(&zp) {
            *zi += alpha * d;
        }
        let rr_new: f64 = r.iter().map(|v| v * v).sum();
        let beta = rr_new / rr;
        rr = rr_new;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        iterations += 1;
    }
    Ok(Fitted {
        values: x,
        surface: z,
        iterations,
    })
}

/// The point set of [`crate::config::Method::Fitted`] before quantisation: a lattice with
/// a node on every valid lattice cell, extra points, and every value fitted.
pub(crate) struct FittedSet {
    pub lattice: Lattice,
    /// Ascending cells.
    pub cells: Vec<usize>,
    /// Fitted values, one per cell.
    pub values: Vec<f64>,
}

/// Lattice nodes for `spacing` cells between lines on a `rows` x `cols` grid.
pub(crate) fn lattice_for(rows: usize, cols: usize, spacing: f64) -> Result<Lattice> {
    let lines = |n: usize| (((n - 1) as f64 / spacing).round() as usize + 1).clamp(2, n);
    Lattice::new(lines(rows), lines(cols), rows, cols)
}

/// Chooses points and fits their values: the valid lattice nodes, then `params.extras`
/// cells of largest error over `params.rounds` rounds (a zone apart within a round), all
/// values refitted after each round. `progress` is called after each fit with the error
/// of the fitted (not yet quantised) surface.
pub(crate) fn choose(
    grid: &Grid,
    solver: &mut Solver,
    params: &FitParams,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<FittedSet> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let spacing = params.spacing.unwrap_or(FitParams::DEFAULT_SPACING);
    let lattice = lattice_for(rows, cols, spacing)?;
    let mut taken = vec![false; rows * cols];
    let mut cells: Vec<usize> = Vec::new();
    for i in 0..lattice.mr {
        for j in 0..lattice.mc {
            let c = lattice.cell(i, j);
            if grid.is_valid(c) {
                cells.push(c);
                taken[c] = true;
            }
        }
    }
    if cells.is_empty() {
        // A lattice entirely on voids: start from one valid cell so there is a surface.
        let c = (0..rows * cols)
            .find(|&i| grid.is_valid(i))
            .ok_or_else(|| crate::error::Error::input("the grid has no valid cell"))?;
        cells.push(c);
        taken[c] = true;
    }
    let tol = 1e-4;
    let start: Vec<f64> = cells.iter().map(|&c| grid.values()[c]).collect();
    let mut fit = fit_values(solver, grid, &cells, &start, params.fit_iterations, tol)?;
    let report = |iteration: usize, n: usize, surface: &[f64]| IterationStats {
        iteration,
        points: n,
        stats: crate::metrics::compare_values(grid.values(), surface),
    };
    progress(&report(0, cells.len(), &fit.surface));
    let rounds = if params.extras == 0 { 0 } else { params.rounds };
    let mut added = 0;
    for round in 0..rounds {
        let want = (params.extras * (round + 1)) / rounds - added;
        let new =
            crate::research::select::worst_cells(grid, &fit.surface, &taken, want, params.zone);
        if new.is_empty() {
            break;
        }
        added += new.len();
        let mut values = fit.values.clone();
        for &c in &new {
            taken[c] = true;
            cells.push(c);
            values.push(grid.values()[c]);
        }
        fit = fit_values(solver, grid, &cells, &values, params.fit_iterations, tol)?;
        progress(&report(round + 1, cells.len(), &fit.surface));
    }
    let mut pairs: Vec<(usize, f64)> = cells.into_iter().zip(fit.values).collect();
    pairs.sort_unstable_by_key(|p| p.0);
    let (cells, values) = pairs.into_iter().unzip();
    Ok(FittedSet {
        lattice,
        cells,
        values,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::correction::tests::hills;
    use crate::metrics::compare_values;

    #[test]
    fn fitted_values_beat_the_original_elevations() {
        let g = hills(30, 40);
        let cells: Vec<usize> = (0..g.len())
            .filter(|i| (i % 40) % 6 == 0 && (i / 40) % 6 == 0)
            .collect();
        let start: Vec<f64> = cells.iter().map(|&c| g.values()[c]).collect();
        let mut solver = Solver::new(30, 40, 0.01).unwrap();
        let plain = solver
            .solve(
                &cells
                    .iter()
                    .copied()
                    .zip(start.iter().copied())
                    .collect::<Vec<_>>(),
            )
            .unwrap();
        let fit = fit_values(&mut solver, &g, &cells, &start, 200, 1e-10).unwrap();
        let before = compare_values(g.values(), &plain).rms;
        let after = compare_values(g.values(), &fit.surface).rms;
        assert!(after < 0.8 * before, "RMS {before} -> {after}");
        // The tracked surface is the reconstruction of the fitted values.
        let direct = solver
            .solve(
                &cells
                    .iter()
                    .copied()
                    .zip(fit.values.iter().copied())
                    .collect::<Vec<_>>(),
            )
            .unwrap();
        let d = direct
            .iter()
            .zip(&fit.surface)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-6, "surface differs by {d}");
        // Optimality: the gradient Gᵀ(t − z) vanishes, so no small change helps.
        for probe in [0usize, 7, cells.len() - 1] {
            let mut h = fit.values.clone();
            h[probe] += 0.5;
            let moved = solver
                .solve(
                    &cells
                        .iter()
                        .copied()
                        .zip(h.iter().copied())
                        .collect::<Vec<_>>(),
                )
                .unwrap();
            assert!(compare_values(g.values(), &moved).rms >= after);
        }
    }

    #[test]
    fn voids_are_left_out_of_the_objective() {
        let full = hills(24, 24);
        let cells: Vec<usize> = (0..full.len())
            .filter(|i| (i % 24) % 4 == 1 && (i / 24) % 4 == 1)
            .collect();
        let start: Vec<f64> = cells.iter().map(|&c| full.values()[c]).collect();
        let mut solver = Solver::new(24, 24, 0.01).unwrap();
        let clean = fit_values(&mut solver, &full, &cells, &start, 300, 1e-12).unwrap();
        // A corner of cliffs that then becomes void: fitted with it, the values bend
        // towards it; fitted without it, they serve the valid cells better.
        let mut cliff = full.clone();
        let mut voids = full.clone();
        for r in 0..6 {
            for c in 0..6 {
                cliff.values_mut()[r * 24 + c] += 300.0;
                voids.values_mut()[r * 24 + c] = f64::NAN;
            }
        }
        let with_cliff = fit_values(&mut solver, &cliff, &cells, &start, 300, 1e-12).unwrap();
        let without = fit_values(&mut solver, &voids, &cells, &start, 300, 1e-12).unwrap();
        assert!(without.values.iter().all(|v| v.is_finite()));
        let on_valid = |z: &[f64]| compare_values(voids.values(), z).rms;
        assert!(
            on_valid(&without.surface) < 0.5 * on_valid(&with_cliff.surface),
            "{} vs {}",
            on_valid(&without.surface),
            on_valid(&with_cliff.surface)
        );
        assert!(on_valid(&without.surface) <= on_valid(&clean.surface) + 1e-9);
    }
}
