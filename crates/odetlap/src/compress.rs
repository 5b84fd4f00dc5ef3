//! `compress` and `decompress`: the refinement loop, the container and the final solve
//! glued together.

use crate::codec::{self, Content, DecodeLimits, Header};
use crate::config::CompressConfig;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::{compare, ErrorStats, StatsAccumulator};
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
    let (bytes, points, history, stop) = match config.tiles.for_grid(grid.rows(), grid.cols()) {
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
            tiling.validate()?;
            let layout = Layout::new(grid.rows(), grid.cols(), tiling);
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

/// The error figures of the file's decoding against `grid`, as written in `sample_type`:
/// tiled files are decoded band by band, so no second full-size grid is held.
fn decoded_stats(bytes: &[u8], grid: &Grid, sample_type: SampleType) -> Result<ErrorStats> {
    let parts = codec::read(bytes, &DecodeLimits::default())?;
    let Some((layout, tiles)) = &parts.tiles else {
        let decoded = decompress(bytes, &DecodeLimits::default())?;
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
    let mut values = match &parts.tiles {
        Some((layout, tiles)) => tiles::solve_tiles_progress(layout, h.r, tiles, win, progress)?,
        None => {
            let mut solver = Solver::new(h.rows, h.cols, h.r)?;
            let all = solver.solve(&parts.points.solver_input())?;
            if win == full {
                all
            } else {
                (win.r0..win.r1)
                    .flat_map(|r| all[r * h.cols + win.c0..r * h.cols + win.c1].to_vec())
                    .collect()
            }
        }
    };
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
