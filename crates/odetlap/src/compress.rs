//! `compress`: the method a configuration asks for, run on the grid, its file decoded and
//! checked before it is returned.

use crate::config::{CompressConfig, Method};
use crate::decompress::verified;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::RasterMeta;
use crate::metrics::ErrorStats;

/// A compressed grid and what it cost: what [`compress_with`](crate::compress_with)
/// returns.
///
/// ```
/// use odetlap::{compress_with, CompressConfig, Grid, RasterMeta, SampleType};
///
/// let grid = Grid::from_fn(64, 64, |r, c| (200.0 + 30.0 * (r as f64 / 10.0).sin() + c as f64).round());
/// let out = compress_with(&grid, &RasterMeta::new(SampleType::I16), &CompressConfig::lattice().with_max_error(1.0)?)?;
/// assert!(out.stats.max_abs <= 1.0 && out.stats.cells == 64 * 64);
/// assert!(out.points > 0 && out.bytes.len() < 64 * 64 * 2);
/// # Ok::<(), odetlap::Error>(())
/// ```
#[non_exhaustive]
#[derive(Debug, Clone)]
pub struct Compressed {
    /// The `.odtl` file.
    pub bytes: Vec<u8>,
    /// Lattice nodes stored, over all tiles.
    pub points: usize,
    /// Error of the decoded file (decoded from `bytes` and written as the original's
    /// sample type) against the original, over valid cells.
    pub stats: ErrorStats,
}

/// Compresses `grid` (NaN = void) whose original raster is described by `meta`.
///
/// The returned file is decoded once before it is returned, and [`Compressed::stats`]
/// are measured on that decoding, so they are exactly what `decompress` will give; under
/// an error bound a file past it is an error, never returned.
///
/// ```
/// use odetlap::{compress_with, CompressConfig, Grid, RasterMeta, SampleType};
///
/// let grid = Grid::from_fn(50, 60, |r, c| (80.0 + 20.0 * (r as f64 / 8.0).cos() * (c as f64 / 5.0).sin()).round());
/// let config = CompressConfig::default().with_max_error(0.5)?;
/// let out = compress_with(&grid, &RasterMeta::new(SampleType::I16), &config)?;
/// assert!(out.stats.max_abs <= 0.5);
/// # Ok::<(), odetlap::Error>(())
/// ```
///
/// # Errors
/// [`Error::InvalidInput`] for a grid without valid cells or with infinite values, or a
/// nodata value its sample type cannot hold; [`Error::InvalidConfig`] for settings the
/// method does not take.
pub fn compress(grid: &Grid, meta: &RasterMeta, config: &CompressConfig) -> Result<Compressed> {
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
    let void = grid.void_mask();
    let mask = void.iter().any(|&v| v).then_some(&void[..]);
    match config.method {
        Method::Lattice(params) => compress_lattice(grid, meta, config, &params, mask),
        #[cfg(feature = "research")]
        _ => Err(Error::config(
            "the paper's and the fitted method write research containers: run them \
             through odetlap::research::compress",
        )),
    }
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
    use crate::lattice::job::{Job, Output};
    use crate::lattice::search::{Goal, Search};
    use crate::lattice::tiled::{plan, Tiled};
    // The lattice method's rules on its settings: `CompressConfig::validate`.
    config.validate()?;
    let stop = config.stop;
    // The effort level is recorded when the search chose anything (not with the spacing
    // and the value step both given and no budget or RMS target: every level writes that
    // file alike).
    let fixed = params.spacing.is_some()
        && params.value_step.is_some()
        && config.bytes.is_none()
        && stop.max_rms.is_none();
    // The caller's tags and the effort go into the metadata after the search: under a
    // byte budget their bytes (and the up to 4 bytes the section's and the file's lengths
    // may grow by) are kept out of the budget the search aims at.
    let tags = crate::codec::Metadata {
        tags: config.tags.clone(),
        effort: (!fixed).then_some(config.effort),
        ..Default::default()
    };
    let reserve = if tags.is_empty() {
        0
    } else {
        tags.encode().len() + 4
    };
    let budget = match config.bytes {
        Some(n) if n <= reserve => {
            return Err(Error::config(format!(
            "the metadata (the effort level and the tags) takes {reserve} of the {n}-byte budget"
        )))
        }
        n => n.map(|n| n - reserve),
    };
    let goal = Goal {
        bound: config.max_error,
        budget,
        reserved: reserve,
        rms: stop.max_rms,
        breadth: crate::lattice::effort::Breadth::of(config.effort),
    };
    // Under a byte budget the file of the smallest error is asked for: corrected cells
    // then move no farther than they must (no pits and bumps of twice the bound, at the
    // same RMS); within a bound or an RMS target, the smallest layer.
    let rule = if goal.budget.is_some() {
        crate::correction::Rule::Least
    } else {
        crate::correction::Rule::Nearest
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
                tiled.each_its_own(&params, &goal)?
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
                ..tags
            },
        )?
    } else if tags.is_empty() {
        best.bytes
    } else {
        let bytes = crate::codec::with_metadata(&best.bytes, &tags)?;
        if config.bytes.is_some_and(|n| bytes.len() > n) {
            return Err(Error::Solver(format!(
                "the file with its tags takes {} bytes, over the budget: not written",
                bytes.len()
            )));
        }
        bytes
    };
    Ok(Compressed {
        bytes,
        points: best.nodes,
        stats,
    })
}
