//! The fitted method's encoder (format version 3, grids in one piece): a lattice plus
//! extra points, values fitted by conjugate gradients, and the searches over spacings and
//! error bounds under a byte budget or an error bound.

use super::container::Content;
use super::decode::verified;
use super::fit;
use crate::config::research::FitParams;
use crate::config::CompressConfig;
use crate::correction;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::ErrorStats;
use crate::research::points::PointSet;
use crate::research::refine::IterationStats;
use crate::solver::Solver;

/// One encoding of the fitted method: its file and its error, as decoded and written.
struct Candidate {
    bytes: Vec<u8>,
    points: usize,
    stats: ErrorStats,
}

/// A fitted point set, quantised, with the surface the decoder will solve from it.
struct Base {
    lattice: crate::research::codec::fitted::Lattice,
    points: PointSet,
    surface: Vec<f64>,
}

/// [`compress`] with [`Method::Fitted`] on a grid that is not tiled.
pub(crate) fn compress_fitted(
    grid: &Grid,
    meta: &RasterMeta,
    config: &CompressConfig,
    params: &FitParams,
    mask: Option<&[bool]>,
    progress: &mut dyn FnMut(&IterationStats),
) -> Result<FittedFile> {
    config.validate()?;
    let mut solver = Solver::new(grid.rows(), grid.cols(), config.r)?;
    let mut history = Vec::new();
    let st = meta.sample_type;
    let largest = correction::largest_magnitude(grid);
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
            .unwrap_or_else(|| (2.0 * fitted_rms).max(crate::meta::finest_step(st, largest)));
        let points = PointSet::from_values(set.cells, &set.values, q, "fitted value")?;
        let surface = solver.solve(&points.solver_input())?;
        Ok(Base {
            lattice: set.lattice,
            points,
            surface,
        })
    };
    let file = |base: &Base, corrections: Option<(f64, &[i64])>| {
        super::container::write(
            (grid.rows(), grid.cols()),
            config.r,
            meta,
            mask,
            Content::Fitted(&base.lattice, &base.points, corrections),
            config.scheme(),
            base.points.z_step(),
        )
    };
    // The file of `base` with every cell brought within `e`, and its error.
    let bounded = |base: &Base, e: Option<f64>| -> Result<Candidate> {
        let (layer, stats) =
            correction::bounded_surface(grid, &base.surface, st, e, correction::Rule::Nearest)?;
        let stats = stats.finish();
        let bytes = file(base, layer.as_ref().map(|(s, k)| (*s, &k[..])))?;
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
    Ok(FittedFile {
        bytes: best.bytes,
        points: best.points,
        history,
        stats,
    })
}

/// The fitted method's file: bytes, points, the fits' history and the checked error.
pub(crate) struct FittedFile {
    pub bytes: Vec<u8>,
    pub points: usize,
    pub history: Vec<IterationStats>,
    pub stats: ErrorStats,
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
    correction::walk_smallest(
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
