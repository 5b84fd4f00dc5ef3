//! Decoding a research container: the paper's points solved in one piece or tile by
//! tile (blended), the fitted method's corrections added, voids restored.

use super::container;
use super::tiles;
use crate::codec::DecodeLimits;
use crate::decompress::{
    checked, checked_window, decompressed, represent, restore_voids, Decompressed,
};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::layout::Rect;
use crate::meta::SampleType;
use crate::metrics::{compare, ErrorStats, StatsAccumulator};
use crate::solver::Solver;

/// The error figures of a research container's decoding against `grid`, as written in
/// `sample_type`: tiled files are decoded band by band, so no second full-size grid is
/// held.
pub(crate) fn stats(bytes: &[u8], grid: &Grid, sample_type: SampleType) -> Result<ErrorStats> {
    // The encoder's own output, of a grid it has just solved in whatever size it had.
    let limits = DecodeLimits::NONE;
    let parts = container::read(bytes, &limits)?;
    let Some((layout, tiles)) = &parts.tiles else {
        let decoded = decode(bytes, &limits, None, &mut |_, _| {})?;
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

/// The error of a research container as decoded, checked to be the encoder's own
/// figure `expected` and, when `bound` is given, within it.
pub(crate) fn verified(
    bytes: &[u8],
    grid: &Grid,
    sample_type: SampleType,
    expected: &ErrorStats,
    bound: Option<f64>,
) -> Result<ErrorStats> {
    let s = stats(bytes, grid, sample_type)?;
    checked(s, s, expected, bound)
}

/// Decodes any file this build reads: a research container, or an `.odtl` file through
/// [`crate::decompress_with`].
///
/// # Errors
/// As [`crate::decompress_with`].
pub fn decompress(bytes: &[u8], limits: &DecodeLimits) -> Result<Decompressed> {
    decompress_with_progress(bytes, limits, None, &mut |_, _| {})
}

/// [`decompress`] of the whole grid (`window` `None`) or of a window, calling
/// `progress(tiles solved, tiles to solve)` as tile rows finish (tiled files only).
///
/// # Errors
/// As [`crate::decompress_with`]; [`Error::InvalidInput`] when the window is empty or
/// leaves the grid.
pub fn decompress_with_progress(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Option<Rect>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Decompressed> {
    if container::is_research(bytes) {
        decode(bytes, limits, window, progress)
    } else {
        crate::decompress_with_progress(bytes, limits, window, progress)
    }
}

/// Decodes the cells of `window` (or all) of a research container.
pub(crate) fn decode(
    bytes: &[u8],
    limits: &DecodeLimits,
    window: Option<Rect>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Decompressed> {
    let parts = container::read(bytes, limits)?;
    let h = &parts.header;
    let full = Rect::whole(h.rows, h.cols);
    let win = checked_window(window, h)?;
    let mut values = match &parts.tiles {
        Some((layout, tiles)) => tiles::solve_tiles_progress(layout, h.r, tiles, win, progress)?,
        None => {
            let cells = h.rows as u64 * h.cols as u64;
            if cells > limits.max_solve_cells {
                return Err(Error::limit(
                    crate::error::Limit::SolveCells,
                    format!(
                        "the {}x{} grid is not tiled and would be solved in one piece of \
                         {cells} cells; the limit for one piece is {}",
                        h.rows, h.cols, limits.max_solve_cells
                    ),
                ));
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
    restore_voids(&mut values, parts.mask.as_deref(), win, h.cols);
    decompressed(values, win, parts.header, parts.georef)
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
