//! The refinement loop (paper 3.2): solve, add the worst cells, solve again, until a
//! stopping rule holds.

use crate::config::research::LoopSolves;
use crate::config::{CompressConfig, StopRules};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::SampleType;
use crate::metrics::{compare_values, ErrorStats};
use crate::research::points::PointSet;
use crate::research::select;
use crate::solver::{IncrementalSolver, WindowedSolver};

/// Error figures after one solve of the loop.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationStats {
    /// Refinement iteration (0 = the first approximation, from the initial points).
    pub iteration: usize,
    /// Points stored at this solve.
    pub points: usize,
    /// Error of this approximation, as the decoder would write it (rounded to the
    /// raster's sample type), over valid cells.
    pub stats: ErrorStats,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum StopReason {
    /// The RMS fell to the absolute target.
    MaxRms,
    /// The RMS fell to the target relative to the first approximation.
    RelRms,
    /// The point budget was reached.
    Points,
    /// The iteration count was reached.
    Iterations,
    /// Every valid cell is stored, or the approximation is exact.
    Exhausted,
    /// The fitted method placed the points its settings ask for.
    Settings,
}

/// The outcome of the loop.
#[non_exhaustive]
#[derive(Debug, Clone)]
pub struct Refinement {
    /// The chosen points with their quantised values.
    pub points: PointSet,
    /// The same cells in the order they were chosen: the initial set first (ascending),
    /// then each iteration's cells from worst to least bad.
    pub order: Vec<usize>,
    /// The last approximation (row-major, every cell, voids included).
    pub approx: Vec<f64>,
    /// One entry per solve, the first approximation first.
    pub history: Vec<IterationStats>,
    /// The rule that ended the loop.
    pub stop: StopReason,
}

/// Checks that `grid` can be compressed with `config`; returns the effective rules and
/// the number of initial points (capped at the point budget).
pub(crate) fn check_input(grid: &Grid, config: &CompressConfig) -> Result<(StopRules, usize)> {
    config.validate()?;
    grid.check_compressible()?;
    let valid = grid.valid_count();
    let stop = config.stop.effective();
    if let Some(n) = stop.points {
        if n > valid {
            return Err(Error::config(format!(
                "points ({n}) exceeds the {valid} valid cells of the grid"
            )));
        }
    }
    let initial = config
        .initial_points()
        .min(stop.points.unwrap_or(usize::MAX));
    if initial > valid {
        return Err(Error::config(format!(
            "initial_points ({initial}) exceeds the {valid} valid cells of the grid"
        )));
    }
    Ok((stop, initial))
}

/// Runs the loop on `grid`, whose cells are of type `sample_type`, storing elevations in
/// steps of `z_step`. `progress` is called after every solve.
pub fn refine(
    grid: &Grid,
    sample_type: SampleType,
    config: &CompressConfig,
    z_step: f64,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<Refinement> {
    refine_with_fixed(grid, sample_type, config, z_step, &[], progress)
}

/// [`refine`] with `fixed` points (cell, value) that take part in every solve but are not
/// chosen or stored: the points of already compressed neighbouring tiles. Their cells must
/// be void in `grid`.
pub(crate) fn refine_with_fixed(
    grid: &Grid,
    sample_type: SampleType,
    config: &CompressConfig,
    z_step: f64,
    fixed: &[(usize, f64)],
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<Refinement> {
    let (stop, initial) = check_input(grid, config)?;
    let valid = grid.valid_count();
    let mut cells = select::initial(grid, config.initial(), initial, config.seed());
    let mut order = cells.clone();
    let mut taken = vec![false; grid.len()];
    for &i in &cells {
        taken[i] = true;
    }
    let mut solver = LoopSolver::new(grid.rows(), grid.cols(), config)?;
    let mut history: Vec<IterationStats> = Vec::new();
    let mut represented = vec![0.0; grid.len()];
    let mut new = cells.clone();
    for iteration in 0.. {
        let quantised = PointSet::quantise(grid, new, z_step)?;
        let mut pins = quantised.solver_input();
        if iteration == 0 {
            pins.extend_from_slice(fixed);
        }
        let mut exact = solver.add(iteration, &pins)?;
        let (approx, reason) = loop {
            let approx = solver.surface().to_vec();
            for (d, &a) in represented.iter_mut().zip(&approx) {
                *d = sample_type.represent(a);
            }
            let stats = compare_values(grid.values(), &represented);
            let first_rms = history.first().map_or(stats.rms, |h| h.stats.rms);
            let reason = if stop.max_rms.is_some_and(|m| stats.rms <= m) {
                Some(StopReason::MaxRms)
            } else if stop.rel_rms.is_some_and(|r| stats.rms <= r * first_rms) {
                Some(StopReason::RelRms)
            } else if stop.points.is_some_and(|n| cells.len() >= n) {
                Some(StopReason::Points)
            } else if stop.iterations.is_some_and(|n| iteration >= n) {
                Some(StopReason::Iterations)
            } else if cells.len() == valid || stats.max_abs == 0.0 {
                Some(StopReason::Exhausted)
            } else {
                None
            };
            // The loop ends on an exact surface: an approximate one may have met an
            // error target it does not meet, and the last approximation is returned.
            if reason.is_some() && !exact {
                solver.exact()?;
                exact = true;
                continue;
            }
            let entry = IterationStats {
                iteration,
                points: cells.len(),
                stats,
            };
            history.push(entry);
            progress(&entry);
            break (approx, reason);
        };
        let k = match stop.points {
            Some(n) => config.per_iteration().min(n - cells.len().min(n)),
            None => config.per_iteration(),
        };
        new = match reason {
            Some(_) => Vec::new(),
            None => select::worst_cells(grid, &approx, &taken, k, config.forbidden_zone()),
        };
        if new.is_empty() {
            return Ok(Refinement {
                points: PointSet::quantise(grid, cells, z_step)?,
                order,
                approx,
                history,
                stop: reason.unwrap_or(StopReason::Exhausted),
            });
        }
        for &i in &new {
            taken[i] = true;
        }
        cells.extend_from_slice(&new);
        order.extend_from_slice(&new);
        cells.sort_unstable();
        new.sort_unstable();
    }
    unreachable!("the loop returns")
}

/// The loop's solver: exact every iteration, or windowed between exact solves.
enum LoopSolver {
    Exact(Box<IncrementalSolver>, Vec<f64>),
    Windowed(Box<WindowedSolver>, usize),
}

impl LoopSolver {
    fn new(rows: usize, cols: usize, config: &CompressConfig) -> Result<Self> {
        Ok(match config.solves() {
            LoopSolves::Exact => LoopSolver::Exact(
                Box::new(IncrementalSolver::new(rows, cols, config.r)?),
                Vec::new(),
            ),
            LoopSolves::Windowed {
                window,
                exact_every,
            } => LoopSolver::Windowed(
                Box::new(WindowedSolver::new(rows, cols, config.r, window)?),
                exact_every,
            ),
        })
    }

    /// Adds the points of `iteration`; true when the surface is now exact.
    fn add(&mut self, iteration: usize, new: &[(usize, f64)]) -> Result<bool> {
        match self {
            LoopSolver::Exact(s, z) => {
                *z = s.add(new)?;
                Ok(true)
            }
            LoopSolver::Windowed(s, every) => {
                if iteration % *every == 0 {
                    s.add_exact(new)?;
                    Ok(true)
                } else {
                    s.add_local(new)?;
                    Ok(false)
                }
            }
        }
    }

    fn exact(&mut self) -> Result<()> {
        if let LoopSolver::Windowed(s, _) = self {
            s.exact()?;
        }
        Ok(())
    }

    fn surface(&self) -> &[f64] {
        match self {
            LoopSolver::Exact(_, z) => z,
            LoopSolver::Windowed(s, _) => s.surface(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hills(rows: usize, cols: usize) -> Grid {
        Grid::from_fn(rows, cols, |r, c| {
            let (x, y) = (c as f64 / cols as f64, r as f64 / rows as f64);
            (300.0 * (6.0 * x).sin() * (4.0 * y).cos() + 200.0 * (x * y * 9.0).sin() + 500.0)
                .round()
        })
    }

    fn run(grid: &Grid, config: &CompressConfig) -> Refinement {
        refine(grid, SampleType::I16, config, 1.0, &mut |_| {}).unwrap()
    }

    #[test]
    fn default_budget_is_1000_points_in_91_solves() {
        let g = hills(60, 70);
        let r = run(&g, &CompressConfig::paper());
        assert_eq!(r.points.len(), 1000);
        assert_eq!(r.history.len(), 91);
        assert_eq!(r.stop, StopReason::Points);
        assert_eq!(r.history[0].points, 100);
    }

    #[test]
    fn error_falls_as_points_are_added() {
        let g = hills(50, 50);
        let r = run(&g, &CompressConfig::paper().with_points(400).unwrap());
        let first = r.history.first().unwrap().stats;
        let last = r.history.last().unwrap().stats;
        assert!(last.rms < 0.5 * first.rms, "{first:?} -> {last:?}");
        assert!(last.max_abs < first.max_abs);
    }

    fn windowed(window: usize, exact_every: usize) -> CompressConfig {
        CompressConfig::paper()
            .with_solves(LoopSolves::Windowed {
                window,
                exact_every,
            })
            .unwrap()
    }

    #[test]
    fn a_windowed_loop_ends_on_the_exact_surface_of_its_points() {
        let g = hills(60, 64);
        let r = run(&g, &windowed(15, 7).with_points(500).unwrap());
        assert_eq!(r.points.len(), 500);
        let exact = crate::solver::Solver::new(60, 64, 0.01)
            .unwrap()
            .solve(&r.points.solver_input())
            .unwrap();
        assert_eq!(r.approx, exact, "the last surface is a fresh exact solve");
        // And it refines about as well as the exact loop.
        let e = run(&g, &CompressConfig::paper().with_points(500).unwrap());
        let (w_rms, e_rms) = (
            r.history.last().unwrap().stats.rms,
            e.history.last().unwrap().stats.rms,
        );
        assert!(w_rms < 1.25 * e_rms, "windowed {w_rms} vs exact {e_rms}");
    }

    #[test]
    fn a_windowed_loop_trusts_an_error_target_only_on_an_exact_surface() {
        let g = hills(60, 64);
        // Find an RMS the loop reaches partway, then ask for it.
        let full = run(&g, &windowed(15, 1000).with_points(600).unwrap());
        let target = full.history[30].stats.rms;
        let r = run(&g, &windowed(15, 1000).with_max_rms(target).unwrap());
        assert_eq!(r.stop, StopReason::MaxRms);
        let exact = crate::solver::Solver::new(60, 64, 0.01)
            .unwrap()
            .solve(&r.points.solver_input())
            .unwrap();
        let represented: Vec<f64> = exact
            .iter()
            .map(|&v| SampleType::I16.represent(v))
            .collect();
        let stats = compare_values(g.values(), &represented);
        assert!(stats.rms <= target, "{} > {target}", stats.rms);
        assert_eq!(r.history.last().unwrap().stats, stats);
    }

    #[test]
    fn windowed_settings_are_checked() {
        let g = hills(20, 20);
        for (window, exact_every) in [(4, 10), (15, 0)] {
            let solves = LoopSolves::Windowed {
                window,
                exact_every,
            };
            // Refused by the setter, and by the loop when the field is set behind the
            // setters' back (only the crate can).
            assert!(matches!(
                CompressConfig::paper().with_solves(solves),
                Err(Error::InvalidConfig(_))
            ));
            let mut c = CompressConfig::paper();
            c.research.solves = solves;
            assert!(matches!(
                refine(&g, SampleType::I16, &c, 1.0, &mut |_| {}),
                Err(Error::InvalidConfig(_))
            ));
        }
    }

    #[test]
    fn order_lists_the_cells_as_they_were_chosen() {
        let g = hills(30, 30);
        let r = run(&g, &CompressConfig::paper().with_points(140).unwrap());
        assert_eq!(r.order.len(), 140);
        assert!(
            r.order[..100].windows(2).all(|w| w[0] < w[1]),
            "initial set ascending"
        );
        let mut sorted = r.order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, r.points.cells());
        let raw = crate::research::raw_matrix_bytes(&r.points, &r.order, 30);
        let coded = crate::research::point_stream_bytes(&r.points, 30, Default::default());
        assert!(raw > 0 && coded > 0);
    }

    #[test]
    fn iterations_zero_keeps_the_initial_set() {
        let g = hills(30, 30);
        let r = run(&g, &CompressConfig::paper().with_iterations(0));
        assert_eq!(r.points.len(), 100);
        assert_eq!(r.history.len(), 1);
        assert_eq!(r.stop, StopReason::Iterations);
    }

    #[test]
    fn stops_at_rms_targets() {
        let g = hills(40, 40);
        let target = 5.0;
        let r = run(&g, &CompressConfig::paper().with_max_rms(target).unwrap());
        assert_eq!(r.stop, StopReason::MaxRms);
        assert!(r.history.last().unwrap().stats.rms <= target);
        assert!(r.history[r.history.len() - 2].stats.rms > target);

        let mut c = CompressConfig::paper();
        c.stop.rel_rms = Some(0.25);
        let r = run(&g, &c);
        assert_eq!(r.stop, StopReason::RelRms);
        let first = r.history[0].stats.rms;
        assert!(r.history.last().unwrap().stats.rms <= 0.25 * first);
    }

    #[test]
    fn last_iteration_fills_the_budget_exactly() {
        let g = hills(30, 30);
        let r = run(&g, &CompressConfig::paper().with_points(125).unwrap());
        assert_eq!(r.points.len(), 125);
        assert_eq!(r.history.len(), 4);
    }

    #[test]
    fn same_seed_same_points_other_seed_other_points() {
        let g = hills(30, 30);
        let c = CompressConfig::paper().with_points(200).unwrap();
        assert_eq!(run(&g, &c).points, run(&g, &c).points);
        assert_ne!(run(&g, &c).points, run(&g, &c.clone().with_seed(99)).points);
    }

    #[test]
    fn voids_are_never_selected_and_not_measured() {
        let mut g = hills(30, 30);
        for r in 10..20 {
            for c in 5..25 {
                g.values_mut()[r * 30 + c] = f64::NAN;
            }
        }
        let r = run(&g, &CompressConfig::paper().with_points(300).unwrap());
        assert!(r.points.cells().iter().all(|&i| g.is_valid(i)));
        assert_eq!(r.history[0].stats.cells, 900 - 200);
    }

    #[test]
    fn forbidden_zone_spreads_each_round() {
        let g = hills(40, 40);
        let c = CompressConfig::paper()
            .with_initial_points(20)
            .unwrap()
            .with_per_iteration(8)
            .unwrap()
            .with_forbidden_zone(4)
            .with_iterations(1);
        let r = run(&g, &c);
        let initial = crate::research::select::random_cells(&g, 20, c.seed());
        let added: Vec<usize> = r
            .points
            .cells()
            .iter()
            .copied()
            .filter(|i| !initial.contains(i))
            .collect();
        assert_eq!(added.len(), 8);
        for (a, &i) in added.iter().enumerate() {
            for &j in &added[a + 1..] {
                let d = (i / 40).abs_diff(j / 40).max((i % 40).abs_diff(j % 40));
                assert!(d > 4, "cells {i} and {j} added together are {d} apart");
            }
        }
    }

    #[test]
    fn rejects_impossible_requests() {
        let g = hills(10, 10);
        let err =
            |c: CompressConfig| refine(&g, SampleType::I16, &c, 1.0, &mut |_| {}).unwrap_err();
        assert!(matches!(
            err(CompressConfig::paper().with_points(101).unwrap()),
            Error::InvalidConfig(_)
        ));
        // Out of range: refused by the setters, and by the loop for a configuration
        // built behind their back (only the crate can).
        for r in [-1.0, 0.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                CompressConfig::paper().with_r(r),
                Err(Error::InvalidConfig(_))
            ));
            assert!(matches!(
                err(CompressConfig {
                    r,
                    ..CompressConfig::paper()
                }),
                Error::InvalidConfig(_)
            ));
        }
        for m in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                CompressConfig::paper().with_max_rms(m),
                Err(Error::InvalidConfig(_))
            ));
        }
        let mut c = CompressConfig::paper();
        c.stop.max_rms = Some(f64::NAN);
        assert!(matches!(err(c), Error::InvalidConfig(_)));
        let tiny = Grid::from_fn(1, 5, |_, c| c as f64);
        assert!(matches!(
            refine(
                &tiny,
                SampleType::I16,
                &CompressConfig::paper(),
                1.0,
                &mut |_| {}
            ),
            Err(Error::InvalidInput(_))
        ));
        let void = Grid::from_fn(3, 3, |_, _| f64::NAN);
        assert!(matches!(
            refine(
                &void,
                SampleType::I16,
                &CompressConfig::paper(),
                1.0,
                &mut |_| {}
            ),
            Err(Error::InvalidInput(_))
        ));
    }
}
