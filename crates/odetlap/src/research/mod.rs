//! Research (the `research` feature): the paper's method and the fitted method, their
//! point selection, refinement loop and tiling, and the research container their points
//! are written in (magic `\x89ODTR\r\n\x1a`, not the `.odtl` format: no other decoder
//! reads it). The reproduction of the paper and the experiments of `docs/results.md`
//! run on these; a build without the feature writes and reads format 1 alone.

pub(crate) mod codec;
pub(crate) mod container;
pub(crate) mod decode;
pub mod fit;
pub(crate) mod fitted;
pub mod points;
pub mod refine;
pub(crate) mod select;
pub mod tiles;

pub use crate::config::research::PointScheme;
pub use crate::config::research::{FitParams, InitialSelection, LoopSolves};
pub use container::is_research;
pub use container::{
    decode_points, point_stream_bytes, raw_matrix_bytes, ResearchHeader, ResearchInfo,
};
pub use decode::{decompress, decompress_with_progress};
pub use refine::{refine, IterationStats, Refinement, StopReason};

use crate::config::{CompressConfig, Method};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::layout::Layout;
use crate::meta::RasterMeta;
use crate::metrics::ErrorStats;
use container::Content;

/// A compressed grid, what it cost and how the loop went.
#[non_exhaustive]
#[derive(Debug, Clone)]
pub struct Compressed {
    /// The file: a research container, or an `.odtl` file for [`Method::Lattice`].
    pub bytes: Vec<u8>,
    /// Points stored (lattice nodes for [`Method::Lattice`]).
    pub points: usize,
    /// One entry per solve of the refinement loop (empty for the lattice method).
    pub history: Vec<IterationStats>,
    /// Why the loop stopped.
    pub stop: StopReason,
    /// Error of the decoded file (decoded from `bytes` and written as the original's
    /// sample type) against the original, over valid cells.
    pub stats: ErrorStats,
}

impl From<Compressed> for crate::Compressed {
    fn from(c: Compressed) -> Self {
        crate::Compressed {
            bytes: c.bytes,
            points: c.points,
            stats: c.stats,
        }
    }
}

/// Compresses `grid` with any method, the research ones included: [`crate::compress_with`]
/// with the progress of the refinement loop (`progress` is called after every solve; the
/// lattice method calls it never).
///
/// # Errors
/// As [`crate::compress_with`]; [`Error::InvalidConfig`] for the fitted method on a grid
/// that would be tiled.
pub fn compress(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<Compressed> {
    if let Method::Lattice(_) = config.method {
        let c = crate::compress::compress(grid, meta, config)?;
        return Ok(Compressed {
            bytes: c.bytes,
            points: c.points,
            history: Vec::new(),
            stop: StopReason::Settings,
            stats: c.stats,
        });
    }
    meta.validate()?;
    grid.check_compressible()?;
    config.validate()?;
    let z_step = config.z_step_for(meta.sample_type);
    let void = grid.void_mask();
    let mask = void.iter().any(|&v| v).then_some(&void[..]);
    let tiling = config.tiling(grid.rows(), grid.cols());
    if let Method::Fitted(params) = config.method {
        if tiling.is_some() {
            // Refused rather than the fitted settings dropped for the paper's tiled points.
            return Err(Error::config(
                "the fitted method does not tile: a grid over 512 cells a side takes the \
                 lattice method (which tiles) or no tiles",
            ));
        }
        let f = fitted::compress_fitted(grid, meta, config, &params, mask, progress)?;
        return Ok(Compressed {
            bytes: f.bytes,
            points: f.points,
            history: f.history,
            stop: StopReason::Settings,
            stats: f.stats,
        });
    }
    let dims = (grid.rows(), grid.cols());
    let scheme = config.scheme();
    let (bytes, points, history, stop) = match tiling {
        None => {
            let refinement = refine(grid, meta.sample_type, config, z_step, progress)?;
            let content = Content::Whole(&refinement.points);
            let bytes = container::write(dims, config.r, meta, mask, content, scheme, z_step)?;
            let n = refinement.points.len();
            (bytes, n, refinement.history, refinement.stop)
        }
        Some(tiling) => {
            let layout = Layout::new(grid.rows(), grid.cols(), tiling)?;
            let tiled =
                tiles::refine_tiles(grid, meta.sample_type, config, z_step, &layout, progress)?;
            let content = Content::Tiled(&layout, &tiled.points);
            let bytes = container::write(dims, config.r, meta, mask, content, scheme, z_step)?;
            let n = tiled.points.iter().map(|p| p.len()).sum();
            (bytes, n, tiled.history, tiled.stop)
        }
    };
    let stats = decode::stats(&bytes, grid, meta.sample_type)?;
    Ok(Compressed {
        bytes,
        points,
        history,
        stop,
        stats,
    })
}

/// The initial point set of a strategy alone (paper 4.1): `count` distinct valid cells of
/// `grid` (row-major indices, sorted), as the refinement loop would start from with the
/// same `seed`. For timing and inspecting the strategies.
pub fn initial_points(grid: &Grid, how: InitialSelection, count: usize, seed: u64) -> Vec<usize> {
    let mut cells = select::initial(grid, how, count.min(grid.valid_count()), seed);
    cells.sort_unstable();
    cells
}
