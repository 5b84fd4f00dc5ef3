//! `compress` and `decompress`: the refinement loop, the container and the final solve
//! glued together.

use crate::codec::{self, Content, DecodeLimits, Header};
use crate::config::{CompressConfig, FitParams, Method};
use crate::error::{Error, Result};
use crate::fit;
use crate::grid::Grid;
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::{compare, ErrorStats, StatsAccumulator};
use crate::points::PointSet;
use crate::refine::{refine, IterationStats, StopReason};
use crate::solver::Solver;
use crate::tiles::{self, Layout, Rect};

/// A compressed grid and what it cost.
#[derive(Debug, Clone)]
pub struct Compressed {
    /// The `.odtl` file.
    pub bytes: Vec<u8>,
    /// Points stored.
    pub points: usize,
    /// One entry per solve of the refinement loop.
    pub history: Vec<IterationStats>,
    /// Why the loop stopped.
    pub stop: StopReason,
    /// Error of the decoded file (decoded from `bytes` and written as the original's
    /// sample type) against the original, over valid cells.
    pub stats: ErrorStats,
}

/// A decompressed grid with the metadata of its original.
#[derive(Debug, Clone)]
pub struct Decompressed {
    /// The reconstruction as solved, in `f64`; void cells are NaN.
    pub grid: Grid,
    /// Sample type, nodata and georeferencing of the original.
    pub meta: RasterMeta,
    /// The file header.
    pub header: Header,
}

/// `grid` with every value as a raster of `sample_type` holds it (see
/// [`SampleType::represent`]).
pub fn represent(grid: &Grid, sample_type: SampleType) -> Grid {
    Grid::from_fn(grid.rows(), grid.cols(), |r, c| {
        sample_type.represent(grid.get(r, c))
    })
}

/// Compresses `grid` (NaN = void) whose original raster is described by `meta`.
///
/// `progress` is called after every solve of the refinement loop. The returned file is
/// decoded once before it is returned, and [`Compressed::stats`] are measured on that
/// decoding, so they are exactly what `decompress` will give.
pub fn compress(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<Compressed> {
    meta.validate()?;
    if let Some(i) = grid.values().iter().position(|v| v.is_infinite()) {
        return Err(Error::input(format!("cell {i} is infinite")));
    }
    let z_step = config.z_step_for(meta.sample_type);
    let void = grid.void_mask();
    let mask = void.iter().any(|&v| v).then_some(&void[..]);
    if let Method::Lattice(params) = config.method {
        return compress_lattice(grid, meta, config, &params, mask);
    }
    let tiling = config.tiling(grid.rows(), grid.cols());
    if let (Method::Fitted(params), None) = (config.method, tiling) {
        return compress_fitted(grid, meta, config, &params, mask, progress);
    }
    if let (Some(e), Some(tiling)) = (config.max_error, tiling) {
        return compress_tiled_bounded(grid, meta, config, e, tiling, mask, progress);
    }
    if config.bytes.is_some() {
        return Err(Error::config(
            "the fitted method does not tile: a byte budget on a grid over 512 cells a \
             side needs --method lattice (or --tiles off)",
        ));
    }
    let (bytes, points, history, stop) = match tiling {
        None => {
            let refinement = refine(grid, meta.sample_type, config, z_step, progress)?;
            let bytes = codec::write(
                (grid.rows(), grid.cols()),
                config.r,
                meta,
                mask,
                Content::Whole(&refinement.points),
                config.scheme,
                z_step,
            );
            let n = refinement.points.len();
            (bytes, n, refinement.history, refinement.stop)
        }
        Some(tiling) => {
            let layout = Layout::new(grid.rows(), grid.cols(), tiling)?;
            let tiled =
                tiles::refine_tiles(grid, meta.sample_type, config, z_step, &layout, progress)?;
            let bytes = codec::write(
                (grid.rows(), grid.cols()),
                config.r,
                meta,
                mask,
                Content::Tiled(&layout, &tiled.points),
                config.scheme,
                z_step,
            );
            let n = tiled.points.iter().map(|p| p.len()).sum();
            (bytes, n, tiled.history, tiled.stop)
        }
    };
    let stats = decoded_stats(&bytes, grid, meta.sample_type)?;
    Ok(Compressed {
        bytes,
        points,
        history,
        stop,
        stats,
    })
}

/// [`compress`] of a tiled grid within error `e`: the paper's tiled points (by default a
/// lattice at the fitted method's spacing, no refinement: the correction layer does the
/// rest) and a correction layer over the blended surface (format version 4).
fn compress_tiled_bounded(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
    e: f64,
    tiling: tiles::Tiling,
    mask: Option<&[bool]>,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<Compressed> {
    config.validate()?;
    tiling.validate()?;
    let spacing = match config.method {
        Method::Fitted(p) => p.spacing,
        Method::Paper | Method::Lattice(_) => None,
    }
    .unwrap_or(FitParams::DEFAULT_SPACING);
    let mut c = config.clone();
    if c.stop == crate::config::StopRules::default() {
        let nodes = fit::lattice_for(grid.rows(), grid.cols(), spacing)?;
        c.initial = crate::config::InitialSelection::Lattice;
        c.initial_points = (nodes.mr * nodes.mc).min(grid.valid_count()).max(1);
        c.stop.iterations = Some(0);
    }
    let z_step = c.z_step_for(meta.sample_type);
    let layout = Layout::new(grid.rows(), grid.cols(), tiling)?;
    let tiled = tiles::refine_tiles(grid, meta.sample_type, &c, z_step, &layout, progress)?;
    let full = Rect::whole(grid.rows(), grid.cols());
    let surface = tiles::solve_tiles_progress(&layout, c.r, &tiled.points, full, &mut |_, _| {})?;
    let max_abs = fit::largest_magnitude(grid);
    let step = fit::correction_step(e, meta.sample_type, max_abs)?;
    let k = fit::corrections(grid, &surface, meta.sample_type, e, step)?;
    drop(surface);
    let bytes = codec::write(
        (grid.rows(), grid.cols()),
        c.r,
        meta,
        mask,
        Content::TiledCorrected(&layout, &tiled.points, (step, &k)),
        c.scheme,
        z_step,
    );
    drop(k);
    let stats = decoded_stats(&bytes, grid, meta.sample_type)?;
    if stats.max_abs > e {
        return Err(Error::Solver(format!(
            "the decoded file is {} from the original, over the bound {e}: not written",
            stats.max_abs
        )));
    }
    Ok(Compressed {
        bytes,
        points: tiled.points.iter().map(PointSet::len).sum(),
        history: tiled.history,
        stop: tiled.stop,
        stats,
    })
}

/// [`compress`] with [`Method::Lattice`]: one piece, whatever the grid's size.
fn compress_lattice(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
    params: &crate::config::LatticeParams,
    mask: Option<&[bool]>,
) -> Result<Compressed> {
    config.validate()?;
    if let crate::config::Tiles::Always(_) = config.tiles {
        return Err(Error::config(
            "the lattice method solves any grid in one piece: tiles are for the paper's method",
        ));
    }
    if config.stop != crate::config::StopRules::default() {
        return Err(Error::config(
            "the lattice method stops on an error bound or a byte budget, not on points, RMS or iterations",
        ));
    }
    let job = crate::lattice::search::Job {
        grid,
        meta,
        mask,
        r: config.r,
    };
    let best = job.run(params, config.max_error, config.bytes)?;
    let stats = verified(
        &best.bytes,
        grid,
        meta.sample_type,
        &best.stats,
        config.max_error,
    )?;
    Ok(Compressed {
        bytes: best.bytes,
        points: best.nodes,
        history: Vec::new(),
        stop: StopReason::Settings,
        stats,
    })
}

/// The error of `bytes` as decoded, checked to be the encoder's own figure `expected`
/// and, when `bound` is given, within it: a file that fails is not returned.
fn verified(
    bytes: &[u8],
    grid: &Grid,
    sample_type: SampleType,
    expected: &ErrorStats,
    bound: Option<f64>,
) -> Result<ErrorStats> {
    let stats = decoded_stats(bytes, grid, sample_type)?;
    if stats != *expected {
        return Err(Error::Solver(format!(
            "the decoded file differs from the encoder's surface (max error {} against {}): not written",
            stats.max_abs, expected.max_abs
        )));
    }
    if let Some(e) = bound {
        if stats.max_abs > e {
            return Err(Error::Solver(format!(
                "the decoded file is {} from the original, over the bound {e}: not written",
                stats.max_abs
            )));
        }
    }
    Ok(stats)
}

/// One encoding of the fitted method: its file and its error, as decoded and written.
struct Candidate {
    bytes: Vec<u8>,
    points: usize,
    stats: ErrorStats,
}

/// A fitted point set, quantised, with the surface the decoder will solve from it.
struct Base {
    lattice: crate::codec::Lattice,
    points: PointSet,
    surface: Vec<f64>,
}

/// [`compress`] with [`Method::Fitted`] on a grid that is not tiled.
fn compress_fitted(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
    params: &FitParams,
    mask: Option<&[bool]>,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<Compressed> {
    config.validate()?;
    let mut solver = Solver::new(grid.rows(), grid.cols(), config.r)?;
    let mut history = Vec::new();
    let st = meta.sample_type;
    let mut base_for = |spacing: f64, history: &mut Vec<IterationStats>| -> Result<Base> {
        let mut p = *params;
        if p.spacing.is_none() && (config.bytes.is_some() || config.max_error.is_some()) {
            // Searches scale the extra points with the lattice.
            let lat = fit::lattice_for(grid.rows(), grid.cols(), spacing)?;
            p.extras = lat.mr * lat.mc / 10;
        }
        p.spacing = Some(spacing);
        let set = fit::choose(grid, &mut solver, &p, &mut |s| {
            history.push(*s);
            progress(s);
        })?;
        let fitted_rms = history.last().map_or(0.0, |h| h.stats.rms);
        let q = p
            .value_step
            .unwrap_or_else(|| (2.0 * fitted_rms).max(if st.is_integer() { 1.0 } else { 1e-3 }));
        let points = PointSet::from_values(set.cells, &set.values, q, "fitted value")?;
        let surface = solver.solve(&points.solver_input())?;
        Ok(Base {
            lattice: set.lattice,
            points,
            surface,
        })
    };
    let file = |base: &Base, corrections: Option<(f64, &[i64])>| {
        codec::write(
            (grid.rows(), grid.cols()),
            config.r,
            meta,
            mask,
            Content::Fitted(&base.lattice, &base.points, corrections),
            config.scheme,
            base.points.z_step(),
        )
    };
    // The file of `base` with every cell brought within `e`, and its error.
    let bounded = |base: &Base, e: Option<f64>| -> Result<Candidate> {
        let (layer, stats) = fit::bounded_surface(grid, &base.surface, st, e)?;
        let bytes = file(base, layer.as_ref().map(|(s, k)| (*s, &k[..])));
        Ok(Candidate {
            bytes,
            points: base.points.len(),
            stats,
        })
    };
    let best = match (config.bytes, config.max_error) {
        (None, None) => {
            let s = params.spacing.unwrap_or(FitParams::DEFAULT_SPACING);
            bounded(&base_for(s, &mut history)?, None)?
        }
        (None, Some(e)) => match params.spacing {
            Some(s) => bounded(&base_for(s, &mut history)?, Some(e))?,
            None => smallest_within(
                e,
                FitParams::DEFAULT_SPACING,
                &mut base_for,
                &bounded,
                &mut history,
            )?,
        },
        (Some(budget), e) => search_bytes(
            grid,
            budget,
            e,
            params.spacing,
            st,
            &mut base_for,
            &bounded,
            &mut history,
        )?,
    };
    let stats = verified(&best.bytes, grid, st, &best.stats, config.max_error)?;
    Ok(Compressed {
        bytes: best.bytes,
        points: best.points,
        history,
        stop: StopReason::Settings,
        stats,
    })
}

/// The best file within `budget` bytes: lattices from coarse to fine (the spacing first
/// guessed from the budget, or only `fixed`), each with the smallest error bound whose correction layer
/// still fits (or the bound `e` when given); the best is the smallest RMS² · max (the
/// smallest RMS under a given bound): RMS counts twice, the max once.
#[allow(clippy::too_many_arguments)] // the search's inputs and the closures it shares
fn search_bytes(
    grid: &Grid,
    budget: usize,
    e: Option<f64>,
    fixed: Option<f64>,
    st: SampleType,
    base_for: &mut dyn FnMut(f64, &mut Vec<IterationStats>) -> Result<Base>,
    bounded: &dyn Fn(&Base, Option<f64>) -> Result<Candidate>,
    history: &mut Vec<IterationStats>,
) -> Result<Candidate> {
    let side = grid.rows().max(grid.cols()) as f64;
    // About 6 bits a lattice node (with its share of extra points) fill the budget.
    let nodes = (budget as f64 * 8.0 / 6.0).max(4.0);
    let mut spacing = fixed.unwrap_or(((grid.len() as f64 / nodes).sqrt() * 1.2).clamp(1.0, side));
    let mut smallest = usize::MAX;
    // The file at one spacing: `None` when even its plain file is over the budget.
    let mut at = |spacing: f64, smallest: &mut usize| -> Result<Option<(f64, Candidate)>> {
        let base = base_for(spacing, history)?;
        let plain = bounded(&base, None)?;
        *smallest = (*smallest).min(plain.bytes.len());
        if plain.bytes.len() > budget {
            return Ok(None);
        }
        let candidate = match e {
            Some(e) => Some(bounded(&base, Some(e))?).filter(|c| c.bytes.len() <= budget),
            None => Some(tightest(&base, budget, st, bounded, plain)?),
        };
        Ok(candidate.map(|c| {
            let score = match e {
                Some(_) => c.stats.rms,
                None => c.stats.rms * c.stats.rms * c.stats.max_abs,
            };
            (score, c)
        }))
    };
    let mut best: Option<(f64, f64, Candidate)> = None;
    let mut went_coarser = false;
    for _ in 0..8 {
        let Some((score, c)) = at(spacing, &mut smallest)? else {
            if best.is_none() && spacing < side && fixed.is_none() {
                spacing = (spacing * 1.5).min(side);
                went_coarser = true;
                continue;
            }
            break;
        };
        let worse = best.as_ref().is_some_and(|b| score >= b.0);
        if !worse {
            best = Some((score, spacing, c));
        }
        // Finer lattices leave less room for the correction layer; past the best, stop.
        if went_coarser || worse || spacing <= 1.0 || fixed.is_some() {
            break;
        }
        spacing = (spacing / 1.15).max(1.0);
    }
    // Between the best spacing and the next finer one tried, two more steps.
    if let (Some((_, s, _)), None) = (&best, fixed) {
        let s = *s;
        for f in [1.05, 1.1] {
            if s / f < 1.0 {
                break;
            }
            if let Some((score, c)) = at(s / f, &mut smallest)? {
                if best.as_ref().is_some_and(|b| score < b.0) {
                    best = Some((score, s / f, c));
                }
            }
        }
    }
    best.map(|b| b.2).ok_or_else(|| {
        Error::config(format!(
            "no file fits in {budget} bytes{}: the smallest tried takes {smallest}",
            e.map_or(String::new(), |e| format!(" within error {e}"))
        ))
    })
}

/// The smallest file within error `e`: the lattice spacing is walked from `start`, coarser
/// while files shrink, else finer while they shrink.
fn smallest_within(
    e: f64,
    start: f64,
    base_for: &mut dyn FnMut(f64, &mut Vec<IterationStats>) -> Result<Base>,
    bounded: &dyn Fn(&Base, Option<f64>) -> Result<Candidate>,
    history: &mut Vec<IterationStats>,
) -> Result<Candidate> {
    fit::walk_smallest(
        start,
        1.35,
        4,
        1.0,
        |spacing| bounded(&base_for(spacing, history)?, Some(e)),
        |c| c.bytes.len(),
    )
    .map(|b| b.1)
}

/// The file of `base` with the smallest error bound that fits in `budget` bytes
/// (`plain`, the file without corrections, already fits).
fn tightest(
    base: &Base,
    budget: usize,
    st: SampleType,
    bounded: &dyn Fn(&Base, Option<f64>) -> Result<Candidate>,
    plain: Candidate,
) -> Result<Candidate> {
    let top = plain.stats.max_abs;
    // `hi` fits (or is the plain file's max); `lo` does not, once `lo_tried`.
    let (mut lo, mut hi) = (0.0f64, top);
    let mut lo_tried = false;
    let mut best: Option<Candidate> = None;
    for _ in 0..14 {
        let mid = if st.is_integer() {
            ((lo + hi) / 2.0).floor()
        } else {
            (lo + hi) / 2.0
        };
        // An integer bound already tried is not tried again.
        if mid >= hi || (st.is_integer() && hi - lo < 1.0) || (lo_tried && mid <= lo) {
            break;
        }
        let c = match bounded(base, Some(mid)) {
            Ok(c) => c,
            // A bound the written type cannot hold: tighter ones cannot either.
            Err(Error::InvalidConfig(_)) => {
                lo = mid;
                lo_tried = true;
                continue;
            }
            Err(err) => return Err(err),
        };
        if c.bytes.len() <= budget {
            hi = mid;
            best = Some(c);
        } else {
            lo = mid;
            lo_tried = true;
        }
    }
    Ok(match best {
        Some(c) if c.stats.max_abs < top => c,
        _ => plain,
    })
}

/// The error figures of the file's decoding against `grid`, as written in `sample_type`:
/// tiled files are decoded band by band, so no second full-size grid is held.
fn decoded_stats(bytes: &[u8], grid: &Grid, sample_type: SampleType) -> Result<ErrorStats> {
    // The encoder's own output, of a grid it has just solved in whatever size it had.
    let limits = DecodeLimits::NONE;
    let parts = codec::read(bytes, &limits)?;
    let Some((layout, tiles)) = &parts.tiles else {
        let decoded = decompress(bytes, &limits)?;
        return Ok(compare(grid, &represent(&decoded.grid, sample_type)));
    };
    let h = &parts.header;
    let full = Rect::whole(h.rows, h.cols);
    let mut acc = StatsAccumulator::default();
    tiles::solve_tile_rows(
        layout,
        h.r,
        tiles,
        full,
        &mut |gr, row| {
            for (c, &v) in row.iter().enumerate() {
                let i = gr * h.cols + c;
                let void = parts.mask.as_ref().is_some_and(|m| m[i]);
                let v = match &parts.corrections {
                    Some((step, k)) => v + step * k[i] as f64,
                    None => v,
                };
                let v = if void {
                    f64::NAN
                } else {
                    sample_type.represent(v)
                };
                acc.add(grid.values()[i], v);
            }
            Ok(())
        },
        &mut |_, _| {},
    )?;
    Ok(acc.finish())
}

/// Decodes a `.odtl` file: reads the points and solves once (tile by tile for tiled
/// files, tiles in parallel on the current rayon pool; the result does not depend on the
/// number of threads).
pub fn decompress(bytes: &[u8], limits: &DecodeLimits) -> Result<Decompressed> {
    decode(bytes, limits, None, &mut |_, _| {})
}

/// [`decompress`] of the whole grid (`window` `None`) or of a window, calling
/// `progress(tiles solved, tiles to solve)` as tile rows finish (tiled files only).
pub fn decompress_with_progress(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Option<Rect>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Decompressed> {
    decode(bytes, limits, window, progress)
}

/// Decodes the cells of `window` only: the same values as the same cells of
/// [`decompress`], computed from the tiles that reach the window (for files that are not
/// tiled, the whole grid is solved and cut). The returned metadata is the file's; shift
/// its georeferencing to the window's origin before writing it.
///
/// # Errors
/// As [`decompress`]; [`Error::InvalidInput`] when the window is empty or leaves the grid.
pub fn decompress_window(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Rect,
) -> Result<Decompressed> {
    decode(bytes, limits, Some(window), &mut |_, _| {})
}

/// The cells of `win` of a grid `cols` wide (`all`, row-major; itself when `win` is
/// `full`).
fn cut(all: Vec<f64>, cols: usize, win: Rect, full: Rect) -> Vec<f64> {
    if win == full {
        return all;
    }
    (win.r0..win.r1)
        .flat_map(|r| all[r * cols + win.c0..r * cols + win.c1].to_vec())
        .collect()
}

fn decode(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Option<Rect>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Decompressed> {
    let parts = codec::read(bytes, limits)?;
    let h = &parts.header;
    let full = Rect::whole(h.rows, h.cols);
    let win = window.unwrap_or(full);
    if win.r0 >= win.r1 || win.c0 >= win.c1 || win.r1 > h.rows || win.c1 > h.cols {
        return Err(Error::input(format!(
            "window rows {}..{}, columns {}..{} is empty or leaves the {}x{} grid",
            win.r0, win.r1, win.c0, win.c1, h.rows, h.cols
        )));
    }
    let mut values = match (&parts.tiles, &parts.lattice) {
        (_, Some(lattice)) => {
            let solver = crate::solver::LatticeSolver::new(lattice.shape, h.r)?;
            let all = crate::lattice::surface(&solver, lattice, h.rows, h.cols);
            cut(all, h.cols, win, full)
        }
        (Some((layout, tiles)), None) => {
            tiles::solve_tiles_progress(layout, h.r, tiles, win, progress)?
        }
        (None, None) => {
            let cells = h.rows as u64 * h.cols as u64;
            if cells > limits.max_solve_cells {
                return Err(Error::LimitExceeded(format!(
                    "the {}x{} grid is not tiled and would be solved in one piece of {cells} \
                     cells; the limit for one piece is {}",
                    h.rows, h.cols, limits.max_solve_cells
                )));
            }
            let mut solver = Solver::new(h.rows, h.cols, h.r)?;
            let all = solver.solve(&parts.points.solver_input())?;
            cut(all, h.cols, win, full)
        }
    };
    if let Some((step, k)) = &parts.corrections {
        for (i, v) in values.iter_mut().enumerate() {
            let (r, c) = (win.r0 + i / win.cols(), win.c0 + i % win.cols());
            *v += step * k[r * h.cols + c] as f64;
        }
    }
    if let Some(mask) = &parts.mask {
        for (k, v) in values.iter_mut().enumerate() {
            let (r, c) = (win.r0 + k / win.cols(), win.c0 + k % win.cols());
            if mask[r * h.cols + c] {
                *v = f64::NAN;
            }
        }
    }
    let grid = Grid::new(win.rows(), win.cols(), values)?;
    Ok(Decompressed {
        grid,
        meta: RasterMeta {
            sample_type: h.sample_type,
            nodata: h.nodata,
            georef: parts.georef,
        },
        header: parts.header,
    })
}
