//! `compress` and `decompress`: the refinement loop, the container and the final solve
//! glued together.

use crate::codec::{self, DecodeLimits, Header};
use crate::config::CompressConfig;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::{compare, ErrorStats};
use crate::refine::{refine, IterationStats, StopReason};
use crate::solver::Solver;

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
    let refinement = refine(grid, meta.sample_type, config, z_step, progress)?;
    let void = grid.void_mask();
    let mask = void.iter().any(|&v| v).then_some(&void[..]);
    let bytes = codec::write(
        grid.rows(),
        grid.cols(),
        config.r,
        meta,
        mask,
        &refinement.points,
        config.scheme,
    );
    let decoded = decompress(&bytes, &DecodeLimits::default())?;
    let stats = compare(grid, &represent(&decoded.grid, meta.sample_type));
    Ok(Compressed {
        bytes,
        points: refinement.points.len(),
        history: refinement.history,
        stop: refinement.stop,
        stats,
    })
}

/// Decodes a `.odtl` file: reads the points and solves once.
pub fn decompress(bytes: &[u8], limits: &DecodeLimits) -> Result<Decompressed> {
    let parts = codec::read(bytes, limits)?;
    let h = &parts.header;
    let mut solver = Solver::new(h.rows, h.cols, h.r)?;
    let mut values = solver.solve(&parts.points.solver_input())?;
    if let Some(mask) = &parts.mask {
        for (v, &void) in values.iter_mut().zip(mask) {
            if void {
                *v = f64::NAN;
            }
        }
    }
    let grid = Grid::new(h.rows, h.cols, values)?;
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
