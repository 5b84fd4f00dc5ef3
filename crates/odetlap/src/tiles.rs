//! Tiled compression of large grids.
//!
//! The grid is cut into a `tr` x `tc` array of *cores* of about `size` x `size` cells
//! (cut evenly: core `i` of an axis of length `n` split in `k` spans cells
//! `⌊i·n/k⌋ .. ⌊(i+1)·n/k⌋`). Each tile owns the points inside its core. A tile's
//! *domain* is its core grown by `margin` cells on every side (clipped to the grid).
//!
//! - Compression: each tile runs the refinement loop on its domain, with the cells outside
//!   its core treated as void (not measured, never chosen), so tiles are independent and
//!   run in parallel.
//! - Reconstruction: each tile solves its domain with every stored point inside it (its
//!   own and its neighbours'), and the domains are blended: cell values are weighted means
//!   of the tiles whose domains cover them, with weight 1 inside a tile's core falling
//!   linearly to 0 across its margin, so neighbouring solutions, which see the same points
//!   near their shared border, merge without a seam.
//!
//! A tile's solve depends only on the points in its domain, so any window of the grid is
//! decoded from the tiles whose domains meet it, with the values a full decode gives.
//! Sums run in tile order whatever the thread count: results are bit-for-bit the same.

use crate::config::CompressConfig;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::SampleType;
use crate::points::PointSet;
use crate::refine::{refine_with_fixed, IterationStats, Refinement, StopReason};
use crate::solver::Solver;
use rayon::prelude::*;
use std::cell::RefCell;

/// How a grid is cut into tiles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tiling {
    /// Side of a tile's core, in cells (at least 16).
    pub size: usize,
    /// Cells each tile's solve reaches beyond its core (at most `size / 2`).
    pub margin: usize,
}

impl Tiling {
    /// The default tiling of large grids: 256-cell cores, 32-cell margins.
    pub const DEFAULT: Tiling = Tiling {
        size: 256,
        margin: 32,
    };

    /// Checks the sizes.
    pub fn validate(&self) -> Result<()> {
        if self.size < 16 || self.margin > self.size / 2 {
            return Err(Error::config(format!(
                "tiles need size >= 16 and margin <= size / 2 (were {} and {})",
                self.size, self.margin
            )));
        }
        Ok(())
    }
}

/// A half-open rectangle of cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// First row.
    pub r0: usize,
    /// One past the last row.
    pub r1: usize,
    /// First column.
    pub c0: usize,
    /// One past the last column.
    pub c1: usize,
}

impl Rect {
    /// Rows.
    pub fn rows(&self) -> usize {
        self.r1 - self.r0
    }
    /// Columns.
    pub fn cols(&self) -> usize {
        self.c1 - self.c0
    }
    /// Whether the two rectangles share a cell.
    pub fn meets(&self, o: &Rect) -> bool {
        self.r0 < o.r1 && o.r0 < self.r1 && self.c0 < o.c1 && o.c0 < self.c1
    }
    /// Whether the cell is inside.
    pub fn holds(&self, r: usize, c: usize) -> bool {
        (self.r0..self.r1).contains(&r) && (self.c0..self.c1).contains(&c)
    }
}

/// The tiles of one grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    rows: usize,
    cols: usize,
    margin: usize,
    size: usize,
    tr: usize,
    tc: usize,
}

fn split(len: usize, n: usize, i: usize) -> (usize, usize) {
    (i * len / n, (i + 1) * len / n)
}

/// Weight along one axis of a cell at `x` for a core `[a, b)` with `margin`.
fn ramp(x: usize, a: usize, b: usize, margin: usize) -> f64 {
    let d = if x < a {
        a - x
    } else if x >= b {
        x + 1 - b
    } else {
        0
    };
    if d > margin {
        0.0
    } else {
        1.0 - d as f64 / (margin + 1) as f64
    }
}

impl Layout {
    /// The layout of `tiling` on a `rows` x `cols` grid.
    pub fn new(rows: usize, cols: usize, tiling: Tiling) -> Layout {
        Layout {
            rows,
            cols,
            margin: tiling.margin,
            size: tiling.size,
            tr: rows.div_ceil(tiling.size).max(1),
            tc: cols.div_ceil(tiling.size).max(1),
        }
    }

    /// The tiling this layout was made from.
    pub fn tiling(&self) -> Tiling {
        Tiling {
            size: self.size,
            margin: self.margin,
        }
    }

    /// Number of tiles.
    pub fn count(&self) -> usize {
        self.tr * self.tc
    }

    /// Core of tile `t` (row-major tile order).
    pub fn core(&self, t: usize) -> Rect {
        let (r0, r1) = split(self.rows, self.tr, t / self.tc);
        let (c0, c1) = split(self.cols, self.tc, t % self.tc);
        Rect { r0, r1, c0, c1 }
    }

    /// Domain of tile `t`: its core grown by the margin, clipped to the grid.
    pub fn domain(&self, t: usize) -> Rect {
        let c = self.core(t);
        Rect {
            r0: c.r0.saturating_sub(self.margin),
            r1: (c.r1 + self.margin).min(self.rows),
            c0: c.c0.saturating_sub(self.margin),
            c1: (c.c1 + self.margin).min(self.cols),
        }
    }

    /// Blending weight of tile `t` at cell `(r, c)` (0 outside its domain).
    pub fn weight(&self, t: usize, r: usize, c: usize) -> f64 {
        let k = self.core(t);
        ramp(r, k.r0, k.r1, self.margin) * ramp(c, k.c0, k.c1, self.margin)
    }

    /// The tile whose core holds cell `(r, c)`.
    fn tile_of(&self, r: usize, c: usize) -> usize {
        let find = |x: usize, len: usize, n: usize| {
            let mut i = (x * n / len).min(n - 1);
            while split(len, n, i).0 > x {
                i -= 1;
            }
            while split(len, n, i).1 <= x {
                i += 1;
            }
            i
        };
        find(r, self.rows, self.tr) * self.tc + find(c, self.cols, self.tc)
    }

    /// Tiles whose cores meet domain of `t` (itself and its neighbours), in tile order.
    fn neighbours(&self, t: usize) -> impl Iterator<Item = usize> + '_ {
        let (i, j) = (t / self.tc, t % self.tc);
        let rows = i.saturating_sub(1)..(i + 2).min(self.tr);
        rows.flat_map(move |a| {
            (j.saturating_sub(1)..(j + 2).min(self.tc)).map(move |b| a * self.tc + b)
        })
    }
}

/// Shares `total` among tiles in proportion to `weights` (largest remainders, ties to
/// the lower tile), at least one for every tile of positive weight when `total` allows.
fn shares(total: usize, weights: &[usize]) -> Vec<usize> {
    let sum: usize = weights.iter().sum();
    if sum == 0 {
        return vec![0; weights.len()];
    }
    let mut out: Vec<usize> = weights
        .iter()
        .map(|&w| (total as u128 * w as u128 / sum as u128) as usize)
        .collect();
    let mut rest: Vec<(u128, usize)> = weights
        .iter()
        .enumerate()
        .map(|(i, &w)| ((total as u128 * w as u128) % sum as u128, i))
        .collect();
    rest.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut left = total - out.iter().sum::<usize>();
    for &(_, i) in &rest {
        if left == 0 {
            break;
        }
        out[i] += 1;
        left -= 1;
    }
    // Every tile with cells gets a point, taken from the largest shares.
    for i in 0..out.len() {
        if weights[i] > 0 && out[i] == 0 {
            if let Some(j) = (0..out.len())
                .filter(|&j| out[j] > 1)
                .max_by_key(|&j| (out[j], std::cmp::Reverse(j)))
            {
                out[j] -= 1;
                out[i] = 1;
            }
        }
        out[i] = out[i].min(weights[i]);
    }
    // What the caps took goes to the tiles with room, in tile order.
    let mut left = total.min(sum).saturating_sub(out.iter().sum::<usize>());
    for i in 0..out.len() {
        let add = (weights[i] - out[i]).min(left);
        out[i] += add;
        left -= add;
    }
    out
}

/// The result of compressing every tile.
pub(crate) struct TiledRefinement {
    /// Points of each tile, in global cells.
    pub points: Vec<PointSet>,
    /// Every tile's history, concatenated in tile order.
    pub history: Vec<IterationStats>,
    /// The rule that ended the last tile's loop.
    pub stop: StopReason,
}

/// Runs the loop on every tile. `progress` is called as tiles finish, in tile order, with
/// `iteration` = tiles done and `points` = points chosen so far.
pub(crate) fn refine_tiles(
    grid: &Grid,
    sample_type: SampleType,
    config: &CompressConfig,
    z_step: f64,
    layout: &Layout,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<TiledRefinement> {
    let n = layout.count();
    let valid: Vec<usize> = (0..n)
        .map(|t| {
            let k = layout.core(t);
            (k.r0..k.r1)
                .map(|r| (k.c0..k.c1).filter(|&c| !grid.get(r, c).is_nan()).count())
                .sum()
        })
        .collect();
    let (stop, initial) = crate::refine::check_input(grid, config)?;
    let point_shares = stop.points.map(|p| shares(p, &valid));
    if let Some(s) = &point_shares {
        if (0..n).any(|t| valid[t] > 0 && s[t] == 0) {
            return Err(Error::config(format!(
                "{} points cannot cover {} tiles with valid cells",
                stop.points.unwrap_or(0),
                valid.iter().filter(|&&v| v > 0).count()
            )));
        }
    }
    let initial_shares = shares(initial, &valid);
    // Tiles run in four phases by the parity of their row and column; a tile sees, as
    // fixed points of its solves, the points of the neighbours of earlier phases, so it
    // need not spend points of its own on the border it shares with them.
    let mut done: Vec<Option<PointSet>> = vec![None; n];
    let run_tile = |t: usize, done: &[Option<PointSet>]| -> Result<Option<Refinement>> {
        if valid[t] == 0 {
            return Ok(None);
        }
        let (core, dom) = (layout.core(t), layout.domain(t));
        let sub = Grid::from_fn(dom.rows(), dom.cols(), |r, c| {
            let (gr, gc) = (dom.r0 + r, dom.c0 + c);
            if core.holds(gr, gc) {
                grid.get(gr, gc)
            } else {
                f64::NAN
            }
        });
        let mut c = config.clone();
        c.stop = stop;
        c.stop.points = point_shares.as_ref().map(|s| s[t]);
        let cap = c.stop.points.unwrap_or(usize::MAX);
        c.initial_points = initial_shares[t].clamp(1, cap);
        let mut fixed = Vec::new();
        for u in layout.neighbours(t) {
            let Some(set) = &done[u] else { continue };
            for (&cell, &q) in set.cells().iter().zip(set.quantised()) {
                let (gr, gc) = (cell / layout.cols, cell % layout.cols);
                if dom.holds(gr, gc) && !core.holds(gr, gc) {
                    let i = (gr - dom.r0) * dom.cols() + gc - dom.c0;
                    fixed.push((i, q as f64 * set.z_step()));
                }
            }
        }
        fixed.sort_unstable_by_key(|p| p.0);
        refine_with_fixed(&sub, sample_type, &c, z_step, &fixed, &mut |_| {}).map(Some)
    };
    let batch = rayon::current_num_threads().max(1);
    let mut history = Vec::new();
    let mut stop_reason = StopReason::Exhausted;
    let mut chosen = 0;
    let phases: Vec<Vec<usize>> = [(0, 0), (0, 1), (1, 0), (1, 1)]
        .iter()
        .map(|&(a, b)| {
            (0..n)
                .filter(|&t| (t / layout.tc) % 2 == a && (t % layout.tc) % 2 == b)
                .collect()
        })
        .collect();
    let mut finished = 0;
    for chunk in phases.iter().flat_map(|p| p.chunks(batch)) {
        let results: Vec<Result<Option<Refinement>>> =
            chunk.par_iter().map(|&t| run_tile(t, &done)).collect();
        for (&t, res) in chunk.iter().zip(results) {
            let dom = layout.domain(t);
            let set = match res? {
                None => PointSet::new(Vec::new(), Vec::new(), z_step)?,
                Some(r) => {
                    stop_reason = r.stop;
                    let cells = r
                        .points
                        .cells()
                        .iter()
                        .map(|&i| (dom.r0 + i / dom.cols()) * layout.cols + dom.c0 + i % dom.cols())
                        .collect();
                    history.extend_from_slice(&r.history);
                    let last = r.history.last().copied();
                    let set = PointSet::new(cells, r.points.quantised().to_vec(), z_step)?;
                    chosen += set.len();
                    if let Some(h) = last {
                        progress(&IterationStats {
                            iteration: finished + 1,
                            points: chosen,
                            stats: h.stats,
                        });
                    }
                    set
                }
            };
            finished += 1;
            done[t] = Some(set);
        }
    }
    let points = done
        .into_iter()
        .map(|s| s.expect("every tile ran"))
        .collect();
    Ok(TiledRefinement {
        points,
        history,
        stop: stop_reason,
    })
}

thread_local! {
    /// The last solver this thread used: tiles of one shape share its analysis.
    static SOLVER: RefCell<Option<Solver>> = const { RefCell::new(None) };
}

/// Solves the domain of tile `t` with every point inside it.
fn solve_tile(layout: &Layout, r: f64, points: &[PointSet], t: usize) -> Result<Option<Vec<f64>>> {
    let dom = layout.domain(t);
    let mut local: Vec<(usize, f64)> = Vec::new();
    for u in layout.neighbours(t) {
        for (&cell, &q) in points[u].cells().iter().zip(points[u].quantised()) {
            let (gr, gc) = (cell / layout.cols, cell % layout.cols);
            if dom.holds(gr, gc) {
                let i = (gr - dom.r0) * dom.cols() + gc - dom.c0;
                local.push((i, q as f64 * points[u].z_step()));
            }
        }
    }
    if local.is_empty() {
        return Ok(None);
    }
    local.sort_unstable_by_key(|p| p.0);
    SOLVER.with(|cell| {
        let mut slot = cell.borrow_mut();
        let fits = slot
            .as_ref()
            .is_some_and(|s| s.rows() == dom.rows() && s.cols() == dom.cols() && s.r() == r);
        if !fits {
            *slot = None;
            *slot = Some(Solver::new(dom.rows(), dom.cols(), r)?);
        }
        slot.as_mut().expect("set above").solve(&local).map(Some)
    })
}

/// Reconstructs `window` of a tiled grid from each tile's points (global cells).
pub(crate) fn solve_tiles(
    layout: &Layout,
    r: f64,
    points: &[PointSet],
    window: Rect,
) -> Result<Vec<f64>> {
    let needed: Vec<usize> = (0..layout.count())
        .filter(|&t| layout.domain(t).meets(&window))
        .collect();
    let mut acc = vec![0.0; window.rows() * window.cols()];
    let mut solved = vec![false; layout.count()];
    let batch = rayon::current_num_threads().max(1);
    for chunk in needed.chunks(batch) {
        let results: Vec<Result<Option<Vec<f64>>>> = chunk
            .par_iter()
            .map(|&t| solve_tile(layout, r, points, t))
            .collect();
        for (&t, res) in chunk.iter().zip(results) {
            let Some(z) = res? else { continue };
            solved[t] = true;
            let dom = layout.domain(t);
            for gr in dom.r0.max(window.r0)..dom.r1.min(window.r1) {
                for gc in dom.c0.max(window.c0)..dom.c1.min(window.c1) {
                    let w = layout.weight(t, gr, gc);
                    if w > 0.0 {
                        let v = z[(gr - dom.r0) * dom.cols() + gc - dom.c0];
                        acc[(gr - window.r0) * window.cols() + gc - window.c0] += w * v;
                    }
                }
            }
        }
    }
    // Divide by the weights of the solved tiles over each cell, summed in tile order.
    for gr in window.r0..window.r1 {
        for gc in window.c0..window.c1 {
            // Only the cell's own tile and its neighbours reach it.
            let mut wsum = 0.0;
            for t in layout.neighbours(layout.tile_of(gr, gc)) {
                if solved[t] && layout.domain(t).holds(gr, gc) {
                    wsum += layout.weight(t, gr, gc);
                }
            }
            let a = &mut acc[(gr - window.r0) * window.cols() + gc - window.c0];
            *a = if wsum > 0.0 { *a / wsum } else { f64::NAN };
        }
    }
    Ok(acc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cores_partition_the_grid_and_domains_add_the_margin() {
        let l = Layout::new(
            1000,
            530,
            Tiling {
                size: 256,
                margin: 32,
            },
        );
        assert_eq!((l.tr, l.tc, l.count()), (4, 3, 12));
        let mut seen = vec![0u8; 1000 * 530];
        for t in 0..l.count() {
            let k = l.core(t);
            assert!(k.rows() <= 256 && k.cols() <= 256 && k.rows() >= 128);
            for r in k.r0..k.r1 {
                for c in k.c0..k.c1 {
                    seen[r * 530 + c] += 1;
                }
            }
            let d = l.domain(t);
            assert_eq!(d.r0, k.r0.saturating_sub(32));
            assert!(d.r1 <= 1000 && d.c1 <= 530);
        }
        assert!(seen.iter().all(|&s| s == 1));
        for r in 0..1000 {
            for c in (0..530).step_by(7) {
                assert!(l.core(l.tile_of(r, c)).holds(r, c), "{r},{c}");
            }
        }
    }

    #[test]
    fn weights_are_one_in_the_core_and_fall_across_the_margin() {
        let l = Layout::new(
            100,
            100,
            Tiling {
                size: 50,
                margin: 4,
            },
        );
        // Tile 0's core is rows and columns 0..50.
        assert_eq!(l.weight(0, 10, 10), 1.0);
        assert_eq!(l.weight(0, 10, 50), 0.8);
        assert!((l.weight(0, 10, 53) - 0.2).abs() < 1e-12);
        assert_eq!(l.weight(0, 10, 54), 0.0);
        // Every cell has total weight at least 1.
        for r in 0..100 {
            for c in 0..100 {
                let w: f64 = (0..4).map(|t| l.weight(t, r, c)).sum();
                assert!(w >= 1.0, "{r},{c}: {w}");
            }
        }
    }

    #[test]
    fn shares_follow_the_weights_and_cover_every_tile() {
        assert_eq!(shares(10, &[100, 100, 200]), vec![3, 2, 5]);
        // Never more points than a tile has cells.
        assert_eq!(shares(10, &[1, 1, 2]), vec![1, 1, 2]);
        assert_eq!(shares(1000, &[1000, 0, 3000]), vec![250, 0, 750]);
        assert_eq!(shares(10, &[1, 1, 20]), vec![1, 1, 8]);
        // A budget over a tile's cells moves to the others.
        assert_eq!(shares(30, &[25, 5, 1]), vec![24, 5, 1]);
        assert_eq!(shares(3, &[1000, 1, 1]), vec![1, 1, 1]);
        let s = shares(1000, &[65536, 65536, 30000, 1]);
        assert_eq!(s.iter().sum::<usize>(), 1000);
        assert_eq!(s[3], 1);
    }

    #[test]
    fn one_tile_decodes_as_the_plain_solver() {
        let l = Layout::new(
            40,
            30,
            Tiling {
                size: 64,
                margin: 8,
            },
        );
        assert_eq!(l.count(), 1);
        let cells: Vec<usize> = (0..40 * 30).step_by(37).collect();
        let values: Vec<i64> = cells.iter().map(|&c| (c % 53) as i64).collect();
        let set = PointSet::new(cells, values, 1.0).unwrap();
        let whole = Rect {
            r0: 0,
            r1: 40,
            c0: 0,
            c1: 30,
        };
        let got = solve_tiles(&l, 0.01, std::slice::from_ref(&set), whole).unwrap();
        let want = Solver::new(40, 30, 0.01)
            .unwrap()
            .solve(&set.solver_input())
            .unwrap();
        assert_eq!(got, want);
    }
}
