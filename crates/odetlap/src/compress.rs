//! `compress`: the method a configuration asks for, run on the grid, its file decoded and
//! checked before it is returned.

use crate::codec::{self, Content};
use crate::config::{CompressConfig, Method};
use crate::decompress::verified;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::layout::Layout;
use crate::meta::RasterMeta;
use crate::metrics::ErrorStats;
use crate::refine::{refine, IterationStats, StopReason};
use crate::tiles;

/// A compressed grid and what it cost.
#[non_exhaustive]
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
    grid.check_compressible()?;
    // The default target: within a fraction of the grid's elevation range.
    let resolved;
    let config = match config.range_fraction {
        Some(f) => {
            let (lo, hi) = grid
                .range()
                .ok_or_else(|| Error::input("every cell is void (nodata)"))?;
            resolved = config.clone().with_max_error(f * (hi - lo))?;
            &resolved
        }
        None => config,
    };
    let z_step = config.z_step_for(meta.sample_type);
    let void = grid.void_mask();
    let mask = void.iter().any(|&v| v).then_some(&void[..]);
    if let Method::Lattice(params) = config.method {
        return compress_lattice(grid, meta, config, &params, mask);
    }
    let tiling = config.tiling(grid.rows(), grid.cols());
    if let (Method::Fitted(params), None) = (config.method, tiling) {
        let f = crate::fitted_search::compress_fitted(grid, meta, config, &params, mask, progress)?;
        return Ok(Compressed {
            bytes: f.bytes,
            points: f.points,
            history: f.history,
            stop: StopReason::Settings,
            stats: f.stats,
        });
    }
    if let (Method::Fitted(_), Some(_)) = (config.method, tiling) {
        // Refused rather than the fitted settings dropped for the paper's tiled points.
        return Err(Error::config(
            "the fitted method does not tile: a grid over 512 cells a side takes the \
             lattice method (which tiles) or no tiles",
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
            )?;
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
            )?;
            let n = tiled.points.iter().map(|p| p.len()).sum();
            (bytes, n, tiled.history, tiled.stop)
        }
    };
    let stats = crate::decompress::decoded_stats(&bytes, grid, meta.sample_type)?;
    Ok(Compressed {
        bytes,
        points,
        history,
        stop,
        stats,
    })
}

/// [`compress`] with [`Method::Lattice`]: one piece, or tiles (see
/// [`tiled`](crate::lattice::tiled)) when the grid is larger than the tiles asked for.
fn compress_lattice(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
    params: &crate::config::LatticeParams,
    mask: Option<&[bool]>,
) -> Result<Compressed> {
    use crate::lattice::search::{Goal, Job, Output, Search};
    use crate::lattice::tiled::{plan, Tiled};
    // The lattice method's rules on its settings: `CompressConfig::validate`.
    config.validate()?;
    let stop = config.stop;
    let goal = Goal {
        bound: config.max_error,
        budget: config.bytes,
        rms: stop.max_rms,
    };
    // Under a byte budget the file of the smallest error is asked for: corrected cells
    // then move no farther than they must (no pits and bumps of twice the bound, at the
    // same RMS); within a bound or an RMS target, the smallest layer.
    let rule = if goal.budget.is_some() {
        crate::fit::Rule::Least
    } else {
        crate::fit::Rule::Nearest
    };
    // No decoded cell curved more sharply than the grid's own most curved cell: the
    // decoder moves such a cell towards its neighbours (a pit or a bump of the layers,
    // which hillshades show), which never grows the largest error.
    // Exactly the original's (a version-12 file holds it in 1 to 3 bytes when it has 12
    // significant bits, as an integer raster's quarters mostly do, else in 9 at any
    // magnitude): a lower limit would move cells of the original's own curvature, and
    // the bound with them; a higher one would let cells curve past it.
    let curvature = Some(crate::terrain::largest_curvature(grid));
    let layout = plan(grid.rows(), grid.cols(), config.tiles)?;
    let mut params = *params;
    if let Some(n) = stop.points {
        params.spacing = Some(crate::lattice::spacing_for_points(
            grid.rows(),
            grid.cols(),
            layout.as_ref(),
            n,
        )?);
    }
    let best = match layout {
        None => Job {
            grid,
            sample_type: meta.sample_type,
            r: config.r,
            out: Output::File { meta, mask },
            rule,
            curvature,
        }
        .run(&params, &goal)?,
        Some(layout) => {
            let tiled = Tiled {
                grid,
                meta,
                mask,
                r: config.r,
                layout,
                rule,
                curvature,
            };
            // Within a bound alone each tile is its own search; a budget or an RMS
            // target is the whole file's.
            if goal.budget.is_none() && goal.rms.is_none() {
                tiled.each_its_own(&params, goal.bound)?
            } else {
                tiled.run(&params, &goal)?
            }
        }
    };
    let e = goal.bound;
    let stats = verified(&best.bytes, grid, meta.sample_type, &best.stats(), e)?;
    // Under a bound or an RMS target the file says what it was asked and what it holds
    // (under a byte budget its size is what was asked: nothing is added to it).
    let bytes = if goal.budget.is_none() {
        crate::codec::with_metadata(
            &best.bytes,
            &crate::codec::Metadata {
                max_error_asked: goal.bound,
                max_rms_asked: goal.rms,
                max_error: Some(stats.max_abs),
                rms: Some(stats.rms),
                ..Default::default()
            },
        )?
    } else {
        best.bytes
    };
    Ok(Compressed {
        bytes,
        points: best.nodes,
        history: Vec::new(),
        stop: StopReason::Settings,
        stats,
    })
}
