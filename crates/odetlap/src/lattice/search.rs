//! The lattice method's encoder: one file for a spacing and a value step, and the
//! searches over both for the smallest file within an error bound or the smallest error
//! within a byte budget.
//!
//! Every candidate is a complete file whose error is measured as decompression will
//! write it (the surface the decoder solves, corrections added, rounded to the raster's
//! type), so the search compares what users get.

use super::{fit_robust, quantise, surface, Fitted};
use crate::codec::corrections::Model;
use crate::codec::{self, Content, PointScheme};
use crate::config::LatticeParams;
use crate::error::{Error, Result};
use crate::fit::bounded_surface;
use crate::grid::Grid;
use crate::meta::RasterMeta;
use crate::metrics::{ErrorStats, StatsAccumulator};

/// One encoding: the file, its lattice and its error as decoded.
pub(crate) struct Encoded {
    pub bytes: Vec<u8>,
    pub nodes: usize,
    pub stats: ErrorStats,
}

/// What every candidate of one compression shares.
pub(crate) struct Job<'a> {
    pub grid: &'a Grid,
    pub meta: &'a RasterMeta,
    pub mask: Option<&'a [bool]>,
    pub r: f64,
}

/// The best candidate so far (lowest score) and how many in a row have not beaten it.
#[derive(Default)]
struct Best {
    best: Option<(f64, Encoded)>,
    worse: usize,
}

impl Best {
    /// Keeps `c` when it beats the best; true once two in a row have not (the searches
    /// then stop walking).
    fn offer(&mut self, score: f64, c: Encoded) -> bool {
        if self.best.as_ref().is_none_or(|b| score < b.0) {
            self.best = Some((score, c));
            self.worse = 0;
        } else {
            self.worse += 1;
        }
        self.worse >= 2
    }
}

/// Rounds of the Huber fit under an error bound: within 20 m the GEBCO DEM takes
/// 774,321 bytes with the plain fit, 768,633 with 4 rounds, 767,757 with 8 (clipping at
/// `E/4` or `E`: 769,145 and 770,553 with 8); `N44W072.hgt` within 5 m 1.7% smaller, a
/// 400x400 tile within 5 m 0.9%, the LIDAR DEM within 0.1 m 0.6% larger.
const HUBER_ROUNDS: usize = 4;

/// Spacings tried by the searches, finest first.
const SPACINGS: [usize; 12] = [3, 5, 7, 9, 11, 13, 15, 19, 23, 27, 33, 41];

impl Job<'_> {
    /// The fit for a file within error `e`: Huber-robust at `e/2` ([`HUBER_ROUNDS`]
    /// rounds), or the plain fit without a bound.
    fn fit_for(&self, spacing: usize, e: Option<f64>) -> Result<Fitted> {
        let robust = e.filter(|&e| e > 0.0).map(|e| (e / 2.0, HUBER_ROUNDS));
        fit_robust(self.grid, (spacing, spacing), self.r, robust)
    }

    /// The file of `fitted` at value step `step`, with a correction layer bringing every
    /// valid cell within `e` when given.
    pub(crate) fn encode(&self, fitted: &Fitted, step: f64, e: Option<f64>) -> Result<Encoded> {
        let (rows, cols) = (self.grid.rows(), self.grid.cols());
        let lattice = quantise(fitted, step)?;
        let z = surface(&fitted.solver, &lattice, rows, cols);
        let (layer, stats) = bounded_surface(self.grid, &z, self.meta.sample_type, e)?;
        let file = |model: Model| {
            codec::write(
                (rows, cols),
                self.r,
                self.meta,
                self.mask,
                Content::Lattice(&lattice, layer.as_ref().map(|(s, k)| (*s, &k[..], model))),
                PointScheme::default(),
                1.0,
            )
        };
        // The layer's contexts: whichever codes it smaller (the far ones pay on large
        // grids, the near ones learn faster on small ones).
        let bytes = match layer {
            None => file(Model::Near),
            Some(_) => {
                let (near, far) = (file(Model::Near), file(Model::NearFar));
                if far.len() < near.len() {
                    far
                } else {
                    near
                }
            }
        };
        Ok(Encoded {
            bytes,
            nodes: lattice.values.len(),
            stats,
        })
    }

    /// The RMS error of the unquantised fit over the valid cells.
    fn fitted_rms(&self, fitted: &Fitted) -> f64 {
        let z = fitted.solver.decode(&fitted.values);
        let nc = fitted.solver.shape().cols();
        let cols = self.grid.cols();
        let mut acc = StatsAccumulator::default();
        for (i, &t) in self.grid.values().iter().enumerate() {
            acc.add(
                t,
                if t.is_nan() {
                    f64::NAN
                } else {
                    z[(i / cols) * nc + i % cols]
                },
            );
        }
        acc.finish().rms
    }

    /// A value step for `fitted` when none is given and nothing is searched: twice the
    /// fit's RMS error (so quantisation adds little error), at least one unit for
    /// integer rasters.
    fn default_step(&self, fitted: &Fitted) -> f64 {
        let floor = if self.meta.sample_type.is_integer() {
            1.0
        } else {
            1e-3
        };
        (2.0 * self.fitted_rms(fitted)).max(floor)
    }

    /// The file `params` and the bound `e` (and the byte budget) ask for.
    pub(crate) fn run(
        &self,
        params: &LatticeParams,
        e: Option<f64>,
        budget: Option<usize>,
    ) -> Result<Encoded> {
        if let Some(budget) = budget {
            return self.within_bytes(params, e, budget);
        }
        match (params.spacing, e) {
            (Some(_), _) | (None, None) => {
                let s = params.spacing.unwrap_or(LatticeParams::DEFAULT_SPACING);
                let fitted = self.fit_for(s, e)?;
                match (params.value_step, e) {
                    (Some(q), _) => self.encode(&fitted, q, e),
                    (None, Some(e)) => self.best_step_within(&fitted, e),
                    (None, None) => self.encode(&fitted, self.default_step(&fitted), None),
                }
            }
            (None, Some(e)) => {
                let mut best = Best::default();
                for s in SPACINGS {
                    if s > 2 * self.grid.rows().max(self.grid.cols()) {
                        break;
                    }
                    let fitted = self.fit_for(s, Some(e))?;
                    let c = match params.value_step {
                        Some(q) => self.encode(&fitted, q, Some(e))?,
                        None => self.best_step_within(&fitted, e)?,
                    };
                    if best.offer(c.bytes.len() as f64, c) {
                        break;
                    }
                }
                best.best
                    .map(|b| b.1)
                    .ok_or_else(|| Error::config("no lattice fits the grid"))
            }
        }
    }

    /// The smallest file of `fitted` within `e` over value steps: a walk by factors of
    /// 1.25 from `e` up and down while the file shrinks.
    fn best_step_within(&self, fitted: &Fitted, e: f64) -> Result<Encoded> {
        let floor = if self.meta.sample_type.is_integer() {
            0.5
        } else {
            1e-4
        };
        crate::fit::walk_smallest(
            e.max(floor),
            1.25,
            8,
            0.0,
            |q| self.encode(fitted, q, Some(e)),
            |c| c.bytes.len(),
        )
        .map(|b| b.1)
    }

    /// The file within `budget` bytes of the smallest `RMS² · max` error (of the smallest
    /// RMS within `e` when given): for each spacing, coarse to fine, the finest value
    /// step that fits; then, for the two best spacings, coarser steps with the tightest
    /// error bound whose correction layer still fits (a lattice alone stops gaining once
    /// its fit is as close as its spacing allows, and a layer spends the rest).
    fn within_bytes(
        &self,
        params: &LatticeParams,
        e: Option<f64>,
        budget: usize,
    ) -> Result<Encoded> {
        let side = self.grid.rows().max(self.grid.cols());
        // At about two bytes a node (values and their share of the layer) the budget buys
        // a spacing near `s0`; far coarser lattices leave most of it unspent, so the walk
        // starts at three times that (on `N44W072.hgt`: 2 spacings instead of 12 for
        // 148 KB, the same file).
        let s0 = (self.grid.valid_count().max(1) as f64 / (budget as f64 / 2.0)).sqrt();
        let spacings: Vec<usize> = match params.spacing {
            Some(s) => vec![s],
            None => {
                let mut v: Vec<usize> = SPACINGS
                    .iter()
                    .copied()
                    .filter(|&s| s <= 2 * side && s as f64 <= 3.0 * s0)
                    .collect();
                if v.is_empty() {
                    v.push(SPACINGS[0]);
                }
                v
            }
        };
        let score = |c: &Encoded| match e {
            Some(_) => c.stats.rms,
            None => c.stats.rms * c.stats.rms * c.stats.max_abs,
        };
        let mut best = Best::default();
        let mut smallest = usize::MAX;
        // (score, spacing, step) of the plain candidates.
        let mut plain: Vec<(f64, usize, f64)> = Vec::new();
        for s in spacings.into_iter().rev() {
            let fitted = self.fit_for(s, None)?;
            let c = match params.value_step {
                Some(q) => {
                    Some((self.encode(&fitted, q, e)?, q)).filter(|c| c.0.bytes.len() <= budget)
                }
                None => self.finest_step_within(&fitted, e, budget, &mut smallest)?,
            };
            let Some((c, q)) = c else {
                if best.best.is_some() {
                    break;
                }
                continue;
            };
            plain.push((score(&c), s, q));
            if best.offer(score(&c), c) {
                break;
            }
        }
        if e.is_none() {
            plain.sort_by(|a, b| a.0.total_cmp(&b.0));
            for &(_, s, q) in plain.iter().take(2) {
                let fitted = self.fit_for(s, None)?;
                let steps: Vec<f64> = match params.value_step {
                    Some(q) => vec![q],
                    None => [1.0, 1.25, 1.5, 2.0, 3.0].iter().map(|f| f * q).collect(),
                };
                for q in steps {
                    if let Some(c) = self.tightest_bound(&fitted, q, budget)? {
                        best.offer(score(&c), c);
                    }
                }
            }
        }
        best.best.map(|b| b.1).ok_or_else(|| {
            Error::config(format!(
                "no file fits in {budget} bytes{}: the smallest tried takes {smallest}",
                e.map_or(String::new(), |e| format!(" within error {e}"))
            ))
        })
    }

    /// The file of `fitted` at step `q` with the tightest error bound whose correction
    /// layer fits in `budget`, if any bound below the plain file's error does.
    fn tightest_bound(&self, fitted: &Fitted, q: f64, budget: usize) -> Result<Option<Encoded>> {
        let integer = self.meta.sample_type.is_integer();
        let top = self.encode(fitted, q, None)?;
        if top.bytes.len() > budget {
            return Ok(None);
        }
        // `hi` fits or is the plain file's error; `lo` does not fit (or is 0 untried).
        let (mut lo, mut hi) = (0.0f64, top.stats.max_abs);
        let mut found = None;
        let mut lo_tried = false;
        for _ in 0..14 {
            let mid = if integer {
                ((lo + hi) / 2.0).floor()
            } else {
                (lo + hi) / 2.0
            };
            if mid >= hi || (lo_tried && mid <= lo) || (integer && hi - lo < 1.0) {
                break;
            }
            let c = match self.encode(fitted, q, Some(mid)) {
                Ok(c) => c,
                // A bound the raster's type cannot hold: tighter ones cannot either.
                Err(Error::InvalidConfig(_)) => {
                    (lo, lo_tried) = (mid, true);
                    continue;
                }
                Err(err) => return Err(err),
            };
            if c.bytes.len() <= budget {
                hi = mid;
                found = Some(c);
            } else {
                (lo, lo_tried) = (mid, true);
            }
            if !integer && hi - lo < 1e-3 * hi {
                break;
            }
        }
        Ok(found)
    }

    /// The file of `fitted` with the smallest value step that fits in `budget` (steps
    /// bisected on a log scale), or `None` when even the coarsest tried does not.
    fn finest_step_within(
        &self,
        fitted: &Fitted,
        e: Option<f64>,
        budget: usize,
        smallest: &mut usize,
    ) -> Result<Option<(Encoded, f64)>> {
        let base = self.default_step(fitted) / 2.0;
        // `hi` fits (when `found`), `lo` does not.
        let (mut lo, mut hi) = (base / 64.0, base * 64.0);
        let top = self.encode(fitted, hi, e)?;
        *smallest = (*smallest).min(top.bytes.len());
        if top.bytes.len() > budget {
            return Ok(None);
        }
        let mut found = (top, hi);
        for _ in 0..12 {
            let mid = (lo * hi).sqrt();
            let c = self.encode(fitted, mid, e)?;
            if c.bytes.len() <= budget {
                hi = mid;
                found = (c, mid);
            } else {
                lo = mid;
            }
            if hi / lo < 1.03 {
                break;
            }
        }
        Ok(Some(found))
    }
}
