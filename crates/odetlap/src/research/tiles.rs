//! Tiled compression of large grids with the paper's points: the tile loops and the
//! blended decode. The geometry (cores, domains, weights) is [`crate::layout`]'s; each
//! tile owns the points inside its core.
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

use crate::config::{CompressConfig, StopRules};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::layout::ramp;
pub use crate::layout::{Layout, Rect, Tiling};
use crate::meta::SampleType;
use crate::pipeline::{drive, phases, Order, TileEncoder};
use crate::research::points::PointSet;
use crate::research::refine::{refine_with_fixed, IterationStats, StopReason};
use crate::solver::Solver;
use rayon::prelude::*;
use std::cell::RefCell;

/// Shares `total` among tiles in proportion to `weights` (largest remainders, ties to
/// the lower tile), at least one for every tile of positive weight when `total` allows.
fn shares(total: usize, weights: &[usize]) -> Vec<usize> {
    let w: Vec<u64> = weights.iter().map(|&v| v as u64).collect();
    shares_capped(total, &w, weights)
}

/// [`shares`] with weights apart from the caps (a tile's valid cells).
fn shares_capped(total: usize, weights: &[u64], caps: &[usize]) -> Vec<usize> {
    let sum: u128 = weights.iter().map(|&w| w as u128).sum();
    let room: usize = caps.iter().sum();
    if sum == 0 {
        return vec![0; weights.len()];
    }
    let mut out: Vec<usize> = weights
        .iter()
        .map(|&w| (total as u128 * w as u128 / sum) as usize)
        .collect();
    let mut rest: Vec<(u128, usize)> = weights
        .iter()
        .enumerate()
        .map(|(i, &w)| ((total as u128 * w as u128) % sum, i))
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
        if caps[i] > 0 && out[i] == 0 {
            if let Some(j) = (0..out.len())
                .filter(|&j| out[j] > 1)
                .max_by_key(|&j| (out[j], std::cmp::Reverse(j)))
            {
                out[j] -= 1;
                out[i] = 1;
            }
        }
        out[i] = out[i].min(caps[i]);
    }
    // What the caps took goes to the tiles with room, in tile order.
    let mut left = total.min(room).saturating_sub(out.iter().sum::<usize>());
    for i in 0..out.len() {
        let add = (caps[i] - out[i]).min(left);
        out[i] += add;
        left -= add;
    }
    out
}

/// The tile's core alone as a grid of its domain (cells outside the core void).
fn core_grid(grid: &Grid, layout: &Layout, t: usize) -> Grid {
    let (core, dom) = (layout.core(t), layout.domain(t));
    Grid::from_fn(dom.rows(), dom.cols(), |r, c| {
        let (gr, gc) = (dom.r0 + r, dom.c0 + c);
        if core.holds(gr, gc) {
            grid.get(gr, gc)
        } else {
            f64::NAN
        }
    })
}

/// Exponent of the pilot error in [`adaptive_shares`]. 1 is what an `n^(-1/2)` fall of
/// each tile's RMS would call for. Measured with 128-cell tiles (RMS of hill1 and mtn2 at
/// 1000 points, of a 1024x1024 GEBCO window at 6000): exponent 0 (shares by area) 18.84,
/// 30.28, 257.2; 0.5: 18.74, 27.51, 199.0; 0.75: 18.97, 27.77, 190.2; 1: 20.59, –, 192.8;
/// 1.5: 19.91, 28.36, 214.0.
const SHARE_EXPONENT: f64 = 0.75;

/// Shares a point budget among tiles by how hard they are: a pilot solve of each tile from
/// a lattice of its area share gives its error `e_t`, and tile `t` gets a share in
/// proportion to `valid_t · e_t^0.75` (see [`SHARE_EXPONENT`]).
fn adaptive_shares(
    grid: &Grid,
    sample_type: SampleType,
    config: &CompressConfig,
    z_step: f64,
    layout: &Layout,
    valid: &[usize],
    total: usize,
) -> Result<Vec<usize>> {
    let flat = shares(total, valid);
    let pilot: Vec<Result<f64>> = (0..layout.count())
        .into_par_iter()
        .map(|t| {
            if valid[t] == 0 {
                return Ok(0.0);
            }
            let mut c = config.clone();
            c.research.initial = crate::config::research::InitialSelection::Lattice;
            c.research.initial_points = flat[t].max(1);
            c.stop = Default::default();
            c.stop.iterations = Some(0);
            let r = refine_with_fixed(
                &core_grid(grid, layout, t),
                sample_type,
                &c,
                z_step,
                &[],
                &mut |_| {},
            )?;
            Ok(r.history[0].stats.rms)
        })
        .collect();
    let mut weights = Vec::with_capacity(valid.len());
    for (t, e) in pilot.into_iter().enumerate() {
        // A tile its lattice fits exactly still needs its share's worth of attention.
        let e = e?.max(z_step);
        weights.push((valid[t] as f64 * e.powf(SHARE_EXPONENT) * 1024.0).round() as u64);
    }
    Ok(shares_capped(total, &weights, valid))
}

/// The result of compressing every tile.
pub(crate) struct TiledRefinement {
    /// Points of each tile, in global cells.
    pub points: Vec<PointSet>,
    /// Every tile's history, concatenated in the order the tiles ran (phase by phase).
    pub history: Vec<IterationStats>,
    /// The rule that ended the last tile's loop.
    pub stop: StopReason,
}

/// One tile of the paper's loop: its points in global cells, its loop's history and
/// why it stopped (`None` for a tile of voids only).
pub(crate) struct PaperTile {
    points: PointSet,
    run: Option<(Vec<IterationStats>, StopReason)>,
}

/// The paper's loop as a per-tile encoder: each tile runs the loop on its domain with its
/// earlier neighbours' points pinned ([`Order::Checkerboard`]), so it need not spend points
/// of its own on the border it shares with them.
struct PaperTiles<'a> {
    grid: &'a Grid,
    sample_type: SampleType,
    config: &'a CompressConfig,
    z_step: f64,
    layout: &'a Layout,
    stop: StopRules,
    valid: Vec<usize>,
    point_shares: Option<Vec<usize>>,
    initial_shares: Vec<usize>,
}

impl TileEncoder for PaperTiles<'_> {
    type Out = PaperTile;
    type Report = Option<(usize, IterationStats)>;

    fn order(&self) -> Order {
        Order::Checkerboard
    }

    fn encode(&self, t: usize, done: &[Option<PaperTile>]) -> Result<PaperTile> {
        if self.valid[t] == 0 {
            return Ok(PaperTile {
                points: PointSet::new(Vec::new(), Vec::new(), self.z_step)?,
                run: None,
            });
        }
        let layout = self.layout;
        let sub = core_grid(self.grid, layout, t);
        let mut c = self.config.clone();
        c.stop = self.stop;
        c.stop.points = self.point_shares.as_ref().map(|s| s[t]);
        let cap = c.stop.points.unwrap_or(usize::MAX);
        c.research.initial_points = self.initial_shares[t].clamp(1, cap);
        // Tile t itself is not done yet: these are its earlier neighbours' points.
        let fixed = domain_points(layout, t, |u| done[u].as_ref().map(|d| &d.points));
        let r = refine_with_fixed(&sub, self.sample_type, &c, self.z_step, &fixed, &mut |_| {})?;
        let dom = layout.domain(t);
        let cells = r
            .points
            .cells()
            .iter()
            .map(|&i| (dom.r0 + i / dom.cols()) * layout.grid_cols() + dom.c0 + i % dom.cols())
            .collect();
        Ok(PaperTile {
            points: PointSet::new(cells, r.points.quantised().to_vec(), self.z_step)?,
            run: Some((r.history, r.stop)),
        })
    }

    fn report(&self, out: &PaperTile) -> Self::Report {
        let (history, _) = out.run.as_ref()?;
        history.last().map(|h| (out.points.len(), *h))
    }
}

/// Runs the loop on every tile. `progress` is called as tiles finish (in the order they
/// finish, which may vary; the results do not), with `iteration` = tiles done and
/// `points` = points chosen so far.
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
    let (stop, initial) = crate::research::refine::check_input(grid, config)?;
    let point_shares = match stop.points {
        None => None,
        Some(p) => Some(adaptive_shares(
            grid,
            sample_type,
            config,
            z_step,
            layout,
            &valid,
            p,
        )?),
    };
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
    let encoder = PaperTiles {
        grid,
        sample_type,
        config,
        z_step,
        layout,
        stop,
        valid,
        point_shares,
        initial_shares,
    };
    let mut chosen = 0;
    let mut tiles = drive(layout, &encoder, &mut |finished, report| {
        if let Some((points, h)) = report {
            chosen += points;
            progress(&IterationStats {
                iteration: finished,
                points: chosen,
                stats: h.stats,
            });
        }
    })?;
    let mut history = Vec::new();
    let mut stop_reason = StopReason::Exhausted;
    for t in phases(layout, Order::Checkerboard).into_iter().flatten() {
        if let Some((h, s)) = tiles[t].run.take() {
            history.extend_from_slice(&h);
            stop_reason = s;
        }
    }
    Ok(TiledRefinement {
        points: tiles.into_iter().map(|t| t.points).collect(),
        history,
        stop: stop_reason,
    })
}

thread_local! {
    /// The last solver this thread used: tiles of one shape share its analysis.
    static SOLVER: RefCell<Option<Solver>> = const { RefCell::new(None) };
}

/// The points (domain-local cell, value) inside the domain of tile `t` of the sets that
/// `set_of` gives for `t` and its neighbours, in cell order.
fn domain_points<'a>(
    layout: &Layout,
    t: usize,
    set_of: impl Fn(usize) -> Option<&'a PointSet>,
) -> Vec<(usize, f64)> {
    let dom = layout.domain(t);
    let mut local = Vec::new();
    for set in layout.neighbours(t).filter_map(set_of) {
        for (&cell, &q) in set.cells().iter().zip(set.quantised()) {
            let (gr, gc) = (cell / layout.grid_cols(), cell % layout.grid_cols());
            if dom.holds(gr, gc) {
                let i = (gr - dom.r0) * dom.cols() + gc - dom.c0;
                local.push((i, q as f64 * set.z_step()));
            }
        }
    }
    local.sort_unstable_by_key(|p| p.0);
    local
}

/// Solves the domain of tile `t` with every point inside it.
fn solve_tile(layout: &Layout, r: f64, points: &[PointSet], t: usize) -> Result<Option<Vec<f64>>> {
    let dom = layout.domain(t);
    let local = domain_points(layout, t, |u| Some(&points[u]));
    if local.is_empty() {
        return Ok(None);
    }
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
#[cfg(test)]
pub(crate) fn solve_tiles(
    layout: &Layout,
    r: f64,
    points: &[PointSet],
    window: Rect,
) -> Result<Vec<f64>> {
    solve_tiles_progress(layout, r, points, window, &mut |_, _| {})
}

/// [`solve_tiles`] calling `progress(tiles solved, tiles to solve)` after each tile row.
pub(crate) fn solve_tiles_progress(
    layout: &Layout,
    r: f64,
    points: &[PointSet],
    window: Rect,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<f64>> {
    let mut out = Vec::with_capacity(window.rows() * window.cols());
    solve_tile_rows(
        layout,
        r,
        points,
        window,
        &mut |_, row| {
            out.extend_from_slice(row);
            Ok(())
        },
        progress,
    )?;
    Ok(out)
}

/// Reconstructs `window` row by row, calling `emit(row, values)` for each grid row of the
/// window in order, as soon as no later tile can change it: memory is a band of tile rows,
/// not the window.
pub(crate) fn solve_tile_rows(
    layout: &Layout,
    r: f64,
    points: &[PointSet],
    window: Rect,
    emit: &mut dyn FnMut(usize, &[f64]) -> Result<()>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<()> {
    let wc = window.cols();
    let total = (0..layout.count())
        .filter(|&t| layout.domain(t).meets(&window))
        .count();
    let mut finished = 0;
    // Accumulated weighted values of rows buf_r0.. of the window, and their weights.
    let mut buf: Vec<f64> = Vec::new();
    let mut wbuf: Vec<f64> = Vec::new();
    let mut buf_r0 = window.r0;
    let rows: Vec<Vec<usize>> = (0..layout.tile_grid().0)
        .map(|i| {
            (i * layout.tile_grid().1..(i + 1) * layout.tile_grid().1)
                .filter(|&t| layout.domain(t).meets(&window))
                .collect()
        })
        .collect();
    type Solved = Option<Result<Option<Vec<f64>>>>;
    let solve = |t: usize| Some(solve_tile(layout, r, points, t));
    let mut current: Vec<Solved> = rows[0].par_iter().map(|&t| solve(t)).collect();
    for i in 0..layout.tile_grid().0 {
        let needed = &rows[i];
        // The next tile row is solved by the other threads while this one blends and
        // emits its rows (then helps); results are blended in tile order whatever the
        // order they come in, so nothing depends on the thread count.
        let mut next: Vec<Solved> = (0..rows.get(i + 1).map_or(0, Vec::len))
            .map(|_| None)
            .collect();
        rayon::in_place_scope(|scope| -> Result<()> {
            if let Some(ts) = rows.get(i + 1) {
                for (slot, &t) in next.iter_mut().zip(ts) {
                    scope.spawn(move |_| *slot = solve(t));
                }
            }
            for (&t, res) in needed.iter().zip(current.drain(..)) {
                let Some(z) = res.expect("every tile of the row was solved")? else {
                    continue;
                };
                let (dom, core) = (layout.domain(t), layout.core(t));
                let (r0, r1) = (dom.r0.max(window.r0), dom.r1.min(window.r1));
                let (c0, c1) = (dom.c0.max(window.c0), dom.c1.min(window.c1));
                let need = (r1.max(buf_r0) - buf_r0) * wc;
                if buf.len() < need {
                    buf.resize(need, 0.0);
                    wbuf.resize(need, 0.0);
                }
                // Layout::weight, a row ramp times a column ramp.
                let ramp_c: Vec<f64> = (c0..c1)
                    .map(|gc| ramp(gc, core.c0, core.c1, layout.margin()))
                    .collect();
                for gr in r0.max(buf_r0)..r1 {
                    let ramp_r = ramp(gr, core.r0, core.r1, layout.margin());
                    let at = (gr - buf_r0) * wc + c0 - window.c0;
                    let from = (gr - dom.r0) * dom.cols() + c0 - dom.c0;
                    let (acc, wacc) = (&mut buf[at..at + c1 - c0], &mut wbuf[at..at + c1 - c0]);
                    for (j, &rc) in ramp_c.iter().enumerate() {
                        let w = ramp_r * rc;
                        if w > 0.0 {
                            acc[j] += w * z[from + j];
                            wacc[j] += w;
                        }
                    }
                }
            }
            finished += needed.len();
            if !needed.is_empty() {
                progress(finished, total);
            }
            // Rows above the next tile row's domain are final.
            let done = if i + 1 < layout.tile_grid().0 {
                layout
                    .core((i + 1) * layout.tile_grid().1)
                    .r0
                    .saturating_sub(layout.margin())
            } else {
                window.r1
            }
            .clamp(buf_r0, window.r1);
            if buf.len() < (done - buf_r0) * wc {
                buf.resize((done - buf_r0) * wc, 0.0);
                wbuf.resize((done - buf_r0) * wc, 0.0);
            }
            for gr in buf_r0..done {
                let span = (gr - buf_r0) * wc..(gr - buf_r0 + 1) * wc;
                let row = &mut buf[span.clone()];
                // Weights were summed in tile order, as the values were.
                for (a, &wsum) in row.iter_mut().zip(&wbuf[span]) {
                    *a = if wsum > 0.0 { *a / wsum } else { f64::NAN };
                }
                emit(gr, row)?;
            }
            buf.drain(..(done - buf_r0) * wc);
            wbuf.drain(..(done - buf_r0) * wc);
            buf_r0 = done;
            Ok(())
        })?;
        current = next;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
        )
        .unwrap();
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
