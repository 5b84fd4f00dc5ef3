//! The lattice method's encoder: one file (or one tile) for a spacing and a value step,
//! and the searches over both for the smallest file within an error bound or the smallest
//! error within a byte budget.
//!
//! Every candidate is complete and its error is measured as decompression will write it
//! (the surface the decoder solves, corrections added, rounded to the raster's type), so
//! the search compares what users get. The searches run on any [`Candidates`]: one
//! piece ([`Job`]) or a tiled grid whose tiles share the spacing and the step
//! ([`Tiled`](super::tiled::Tiled)).

use super::{fit_robust, fit_with, quantise, refilled, surface, Fitted, FILL_ROUNDS};
use crate::codec::corrections::{Model, Prediction};
use crate::codec::detail::Transform;
use crate::codec::directory::{self, TilePayload};
use crate::codec::lattice::LatticeValues;
use crate::codec::{self, Content};
use crate::config::LatticeParams;
use crate::correction::{bounded_surface, predicted_layer, LayerRate, Rule};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::{ErrorStats, StatsAccumulator};
use rayon::prelude::*;
use std::sync::OnceLock;

/// One encoding: the file (or the tile's payload), its nodes and its error as decoded.
#[derive(Clone)]
pub(crate) struct Encoded {
    pub bytes: Vec<u8>,
    /// For a tile: its payload kind.
    pub kind: u8,
    pub nodes: usize,
    /// Its error, gathered cell by cell (merged over the tiles of a tiled grid).
    pub acc: StatsAccumulator,
}

impl Encoded {
    /// Its error figures.
    pub(crate) fn stats(&self) -> ErrorStats {
        self.acc.finish()
    }

    /// The tile payload it holds.
    pub(crate) fn payload(self) -> TilePayload {
        TilePayload {
            kind: self.kind,
            bytes: self.bytes,
            nodes: self.nodes,
        }
    }
}

/// What a candidate is written as.
#[derive(Clone, Copy)]
pub(crate) enum Output<'a> {
    /// A whole file of one tile.
    File {
        meta: &'a RasterMeta,
        mask: Option<&'a [bool]>,
    },
    /// A tile's payload; `void` is the tile's mask.
    Tile { void: Option<&'a [bool]> },
}

/// A lattice quantised at one step and its surface on the piece's cells, with the
/// payload of a detail layer when it has one (then `z` includes what that adds).
pub(crate) struct Quantised {
    pub lattice: LatticeValues,
    pub z: Vec<f64>,
    pub detail: Option<Vec<u8>>,
    /// The wavelet transform of what `z` leaves, once a detail layer asks for it.
    transform: OnceLock<Transform>,
}

impl Quantised {
    /// The surface `z` of `lattice`, with the `detail` layer it includes.
    pub(crate) fn new(lattice: LatticeValues, z: Vec<f64>, detail: Option<Vec<u8>>) -> Self {
        Self {
            lattice,
            z,
            detail,
            transform: OnceLock::new(),
        }
    }
}

/// What every candidate of one piece (a grid or a tile) shares.
pub(crate) struct Job<'a> {
    pub grid: &'a Grid,
    pub sample_type: SampleType,
    pub r: f64,
    pub out: Output<'a>,
    /// How its correction layers pick their multiples.
    pub rule: Rule,
    /// The curvature limit its file holds and the decoder applies
    /// ([`crate::terrain::limit_curvature`]), if any.
    pub curvature: Option<f64>,
}

/// What a search needs of the grid it encodes: fits per spacing, and complete candidates
/// from a fit, a value step and an optional error bound.
pub(crate) trait Candidates: Sync {
    /// The lattice fitted at one spacing.
    type Fit: Send + Sync;
    /// A fit quantised at one step, and its surface.
    type Surface: Send + Sync;
    /// The fit at `spacing` for files within `e` (Huber-robust under a bound).
    fn fit(&self, spacing: usize, e: Option<f64>) -> Result<Self::Fit>;
    /// A quicker, plain fit at `spacing` for ranking spacings: the voids and the overhang
    /// filled once, not refitted.
    fn quick_fit(&self, spacing: usize) -> Result<Self::Fit>;

    /// Whether [`Self::fit`] without a bound would give `quick`, a [`Self::quick_fit`],
    /// again (no voids and no overhang to re-fill).
    fn quick_is_full(&self, quick: &Self::Fit) -> bool;

    /// Whether [`Self::full_from_quick`] goes on from a quick fit, so that the quick fits
    /// of the spacings ranked best are worth keeping (a tiled grid's fits are the whole
    /// grid's, too large to keep for nothing).
    fn goes_on_from_quick(&self) -> bool {
        false
    }

    /// [`Self::fit`] without a bound, from `quick`, the [`Self::quick_fit`] of the same
    /// spacing, when it can go on from it (`Err(quick)` back when not).
    fn full_from_quick(
        &self,
        quick: Self::Fit,
    ) -> std::result::Result<Result<Self::Fit>, Self::Fit> {
        Err(quick)
    }

    /// The quantised lattice of `fit` at value step `step` and its decoded surface: what
    /// every candidate of that step shares, whatever its correction layer.
    fn surface(&self, fit: &Self::Fit, step: f64) -> Result<Self::Surface>;
    /// `surface` (one without a detail layer) with a detail layer at base step `delta`
    /// coding what it leaves.
    fn detailed(&self, surface: &Self::Surface, delta: f64) -> Result<Self::Surface>;
    /// The size of the candidate of [`Self::detailed`] without a correction layer,
    /// written without decoding its surface.
    fn detailed_size(&self, surface: &Self::Surface, delta: f64) -> Result<usize>;
    /// The candidate of `surface`, with a correction layer bringing every valid cell
    /// within `e` when given.
    fn encode_surface(&self, surface: &Self::Surface, e: Option<f64>) -> Result<Encoded>;
    /// The errors of the candidates of `surface` with each of `bounds` (`None`: no
    /// correction layer), as [`Self::encode_surface`] would give them but without writing
    /// any; `None` for a bound the raster's type cannot hold.
    fn measure_surface(
        &self,
        surface: &Self::Surface,
        bounds: &[Option<f64>],
    ) -> Result<Vec<Option<StatsAccumulator>>>;
    /// What estimating the correction layers of one surface needs.
    type Rate: Send + Sync;
    /// The residuals of `surface`, for [`Self::layer_bits`].
    fn rate(&self, surface: &Self::Surface) -> Result<Self::Rate>;
    /// The estimated bits of the correction layer within `e` of the surface of `rate`
    /// ([`LayerRate::bits`]), `None` for a bound the raster's type cannot hold: a figure
    /// that moves with the layer's size, for guiding the searches between candidates they
    /// code.
    fn layer_bits(&self, rate: &Self::Rate, e: f64) -> Result<Option<f64>>;
    /// The size of the candidate of `surface` without a correction layer, written without
    /// measuring its error.
    fn plain_size_of(&self, surface: &Self::Surface) -> Result<usize>;
    /// The size of the candidate of `fit` at step `step` without a correction layer,
    /// written without decoding its surface.
    fn plain_size(&self, fit: &Self::Fit, step: f64) -> Result<usize>;
    /// The candidate of `fit` at value step `step`, with a correction layer bringing every
    /// valid cell within `e` when given.
    fn encode(&self, fit: &Self::Fit, step: f64, e: Option<f64>) -> Result<Encoded> {
        self.encode_surface(&self.surface(fit, step)?, e)
    }
    /// [`Self::measure_surface`] of the surface at step `step`.
    fn measure(
        &self,
        fit: &Self::Fit,
        step: f64,
        bounds: &[Option<f64>],
    ) -> Result<Vec<Option<StatsAccumulator>>> {
        self.measure_surface(&self.surface(fit, step)?, bounds)
    }
    /// The error of the unquantised fit over the valid cells.
    fn fit_error(&self, fit: &Self::Fit) -> StatsAccumulator;
    /// The raster's sample type.
    fn sample_type(&self) -> SampleType;
    /// The largest magnitude of a valid cell (0 without one).
    fn largest(&self) -> f64;
    /// Rows and columns of the grid.
    fn shape(&self) -> (usize, usize);
    /// Valid cells.
    fn valid_count(&self) -> usize;
    /// Whether independent walks of the search may run at once on the pool (each holds
    /// surfaces of the whole piece): not where the pieces already do (the tiles of a
    /// tiled grid), nor on a grid large enough for the copies to matter.
    fn spare_cores(&self) -> bool {
        false
    }

    /// Files within `e` whose correction layer predicts each cell's offset from its
    /// decoded neighbours' over the coarsest lattice (one node): what a rough piece,
    /// where the neighbours tell more than any lattice, is smallest as; none whose
    /// layer's order-0 entropy exceeds [`PURE_SKIP`] times `beat` bytes (not coded).
    /// None by default (a search over tiles sharing their parameters).
    fn predicted_files(&self, _e: f64, _beat: Option<usize>) -> Result<Vec<Encoded>> {
        Ok(Vec::new())
    }

    /// `surface` within `e` under a correction layer that predicts its offsets with
    /// taps fitted to what the surface leaves ([`Self::predicted_files`]' layer), if
    /// the piece has one: none by default.
    fn predicted_on(&self, _surface: &Self::Surface, _e: f64) -> Result<Option<Encoded>> {
        Ok(None)
    }
}

/// The lowest score of a walk so far and how many in a row have not beaten it.
#[derive(Default)]
struct Walk {
    best: Option<f64>,
    worse: usize,
}

impl Walk {
    /// Counts `score`; true when it beats the best so far.
    fn beats(&mut self, score: f64) -> bool {
        let better = self.best.is_none_or(|b| score < b);
        if better {
            (self.best, self.worse) = (Some(score), 0);
        } else {
            self.worse += 1;
        }
        better
    }

    /// True once two scores in a row have not beaten the best (the searches then stop
    /// walking).
    fn done(&self) -> bool {
        self.worse >= 2
    }
}

/// The best candidate so far (lowest score) and the walk that found it.
#[derive(Default)]
struct Best {
    best: Option<Encoded>,
    walk: Walk,
}

impl Best {
    /// Keeps `c` when it beats the best; true once two in a row have not.
    fn offer(&mut self, score: f64, c: Encoded) -> bool {
        if self.walk.beats(score) {
            self.best = Some(c);
        }
        self.walk.done()
    }
}

/// Of the candidates under a byte budget, at low rates ([`rms_slack`]), how far above the lowest RMS the chosen file's
/// RMS may be: among those within this fraction of it, the smallest `RMS² · max` wins.
/// Measured on the shared DEMs (candidates logged, rules compared offline), with the
/// correction layers of [`Rule::Least`] and the bounds of [`DETAIL_BOUNDS`]: on the six
/// 400x400 tiles at 1,500 to 20,000 bytes (30 files) the geometric means of RMS over the
/// best peer's were 1.013, 0.978, 0.967, 0.963, 0.951 with 3% and `RMS · max`, against
/// 1.075, 1.030, 1.022, 1.008, 0.971 with 15% (the value before), and the largest max
/// over the best peer's max 0.96 against 0.85; with 5% 1.020, 0.985, 0.972, 0.972, 0.961;
/// with 2% one more tile's max past 0.9 of the best peer's. Other rules tried on the
/// same candidates (the lowest RMS of those whose max is within 20% of the lowest max;
/// the smallest `RMS · max^a`, a from 0.1 to 2) left as many files or more above the
/// best peer's RMS or past 0.9 of its max. With the detail layer's weighing and the
/// georeferencing's sets, `RMS² · max` (the walk's score) within 3% left 4 of those 60
/// targets missed where `RMS · max` left 5 (`hill1` at 1,500 bytes: RMS 7.52, max 37
/// against 7.65 and 36), the large DEMs' files the same.
const RMS_SLACK: f64 = 0.03;

/// [`RMS_SLACK`] at high rates: from [`SLACK_RATES`]`.0` bits a valid cell the slack
/// grows linearly to this at `.1` and stays there. At low rates the best peer's RMS is
/// within 1-2% of the lowest candidate's and the choice must hold on to RMS; at high
/// rates the lowest is 4-7% below it, while the largest error (in whole units on an
/// integer raster: 3, 4 or 5 at 20,000 bytes on a 400x400 tile) moves by a quarter at a
/// step, and the candidate one unit lower is 5% above the lowest RMS. On the six tiles'
/// logged candidates (format 8, rules compared offline) the 90 targets (RMS at most the
/// best peer's, max at most 0.9 of its max, slope RMS at most its) were missed 5 times
/// with 3% everywhere (the max on `hill2` at 5,000 bytes, `hill3` at 10,000, `hill1` and
/// `mtn3` at 20,000; the slope on `hill1` at 1,500), 5 with 5% everywhere (the RMS at
/// 1,500 bytes on `hill1` and `mtn3` instead), 8 with 5.5%, and once (the slope) with
/// this ramp, for ends of 5.5% to 7% and starts of 0.1 to 0.2 bits alike; the large
/// DEMs' files under their budgets are the same as with 3%.
const RMS_SLACK_HIGH: f64 = 0.06;

/// Where [`RMS_SLACK`] starts growing and where it reaches [`RMS_SLACK_HIGH`], in bits
/// of the budget a valid cell.
const SLACK_RATES: (f64, f64) = (0.15, 1.0);

/// The slack of [`Frontier::pick`] for a budget of `budget` bytes over `valid` cells.
fn rms_slack(budget: usize, valid: usize) -> f64 {
    let bits = budget as f64 * 8.0 / valid.max(1) as f64;
    let x = ((bits - SLACK_RATES.0) / (SLACK_RATES.1 - SLACK_RATES.0)).clamp(0.0, 1.0);
    RMS_SLACK + (RMS_SLACK_HIGH - RMS_SLACK) * x
}

/// The candidates no other beats on both RMS and max error, in the order offered (a tie
/// keeps the first): the files a byte budget chooses from.
#[derive(Default)]
struct Frontier {
    kept: Vec<Encoded>,
}

impl Frontier {
    /// Keeps `c` unless a kept candidate is as good on both errors; drops those `c` is as
    /// good as on both.
    fn offer(&mut self, c: Encoded) {
        let (r, m) = (c.stats().rms, c.stats().max_abs);
        if self
            .kept
            .iter()
            .any(|k| k.stats().rms <= r && k.stats().max_abs <= m)
        {
            return;
        }
        self.kept
            .retain(|k| !(r <= k.stats().rms && m <= k.stats().max_abs));
        self.kept.push(c);
    }

    /// Of the candidates whose RMS is within `slack` of the lowest, the one of the
    /// smallest `RMS² · max` (the first offered of equal ones); with `slack` 0, the lowest
    /// RMS.
    fn pick(self, slack: f64) -> Option<Encoded> {
        let lowest = self
            .kept
            .iter()
            .map(|k| k.stats().rms)
            .min_by(f64::total_cmp)?;
        let mut out: Option<(f64, Encoded)> = None;
        for k in self.kept {
            let (r, m) = (k.stats().rms, k.stats().max_abs);
            if r > lowest * (1.0 + slack) {
                continue;
            }
            let score = if slack == 0.0 { r } else { r * r * m };
            if out.as_ref().is_none_or(|o| score < o.0) {
                out = Some((score, k));
            }
        }
        out.map(|o| o.1)
    }
}

/// Rounds of the Huber fit under an error bound: within 20 m the GEBCO DEM takes
/// 774,321 bytes with the plain fit, 768,633 with 4 rounds, 767,757 with 8 (clipping at
/// `E/4` or `E`: 769,145 and 770,553 with 8); `N44W072.hgt` within 5 m 1.7% smaller, a
/// 400x400 tile within 5 m 0.9%, the LIDAR DEM within 0.1 m 0.6% larger.
pub(crate) const HUBER_ROUNDS: usize = 4;

/// Value steps tried with a correction layer for each spacing under an RMS target, as
/// multiples of the default step ([`default_step`]) when no step reaches the target
/// without a layer ...
const RMS_STEPS: [f64; 3] = [1.0, 2.0, 4.0];
/// ... and of the coarsest step that does when one does.
const PLAIN_STEPS: [f64; 2] = [1.5, 2.0];

/// What a file is asked to meet: an error bound, a byte budget, an RMS error (a budget
/// and an RMS target are not given together).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Goal {
    /// Every valid cell within this error.
    pub bound: Option<f64>,
    /// At most this many bytes, of the smallest error.
    pub budget: Option<usize>,
    /// An RMS error of at most this, in the smallest file.
    pub rms: Option<f64>,
}

/// Spacings of the lattices under a detail layer tried under a byte budget.
const DETAIL_SPACINGS: [usize; 2] = [15, 27];
/// Correction bounds tried under a detail layer, as fractions of the largest error of the
/// finest detail layer that fits without one (the base step then bisected again). 0.85
/// and 0.75 (a light layer on the cells farthest off) give the files between the plain
/// detail layers of lowest RMS and the tightly bounded ones: on the six 400x400 tiles at
/// 1,500 to 20,000 bytes, with [`RMS_SLACK`], 12 of the 60 targets (RMS at most the best
/// peer's, max at most 0.9 of the best peer's max) were missed without them and 9 with
/// them, the largest max 1.36 and 0.96 of the best peer's; 0.9, 0.8, 0.7, 0.6, 0.5 and
/// 0.85, 0.75, 0.65, 0.55, 0.45 missed as many.
const DETAIL_BOUNDS: [f64; 5] = [0.85, 0.75, 0.6, 0.5, 0.45];

/// Value steps tried with a correction layer under a byte budget, as multiples of the
/// finest step that fits the best plain lattice. Steps of 1, 2 and 3 times, and the
/// second best plain lattice's steps, were tried too and dropped: no file came from them
/// (the six 400x400 tiles at 1,500 to 20,000 bytes and 7 other DEM budgets, candidates
/// logged); at 1 times a layer rarely fits at all.
const LAYER_STEPS: [f64; 2] = [1.25, 1.5];

/// Where the walk over detail steps within a bound `e` enters its points `e · 1.25^k`:
/// at `k = 4`. The sizes along them fall to one smallest and rise again, at `k = 4` to 8
/// on the shared DEMs (N44W072.hgt within 20 m: 6 in each of its tiles; the LIDAR DEM
/// within 0.5 m: 8), so the walk from here finds the one from `k = 0` in 2 to 6 fewer
/// codings.
const DETAIL_ENTRY: isize = 4;

/// A layer predicted over one node is coded only when its order-0 entropy is at most this
/// many times the smallest file found: its coded size came to 0.70 to 0.95 of that
/// entropy on the shared DEMs' tiles, so one past 1.6 times is larger than the file
/// found (`N44W072.hgt` within 20 m: none of its four coded, 0.5 s less).
const PURE_SKIP: f64 = 1.6;

/// Spacings tried by the searches, finest first.
const SPACINGS: [usize; 12] = [3, 5, 7, 9, 11, 13, 15, 19, 23, 27, 33, 41];

impl Job<'_> {
    /// The wavelet transform of what `q` (a surface without a detail layer) leaves of the
    /// grid, made on first use.
    fn transform<'q>(&self, q: &'q Quantised) -> &'q Transform {
        debug_assert!(q.detail.is_none(), "a detail layer on a detail layer");
        q.transform.get_or_init(|| {
            // Voids leave nothing to code.
            let residual: Vec<f64> = self
                .grid
                .values()
                .iter()
                .zip(&q.z)
                .map(|(&t, &z)| if t.is_nan() { 0.0 } else { t - z })
                .collect();
            Transform::new(&residual, self.grid.rows(), self.grid.cols())
        })
    }

    /// The file (or the tile's payload) of `q` with a detail layer at base step `delta`
    /// and no correction layer, written without decoding its surface.
    pub(crate) fn detailed_plain(&self, q: &Quantised, delta: f64) -> Result<TilePayload> {
        let (bytes, _) = self.transform(q).encode(delta)?;
        self.write(&q.lattice, Some(&bytes), None)
    }

    /// The file (or the tile's payload) of `fitted` at step `step` without a layer.
    pub(crate) fn write_plain(&self, fitted: &Fitted, step: f64) -> Result<TilePayload> {
        self.write(&quantise(fitted, step)?, None, None)
    }

    /// `q` within `e` under a correction layer that predicts each cell's offset with
    /// `prediction` ([`predicted_layer`]), `None` for a bound the raster's type cannot
    /// hold.
    fn predicted_file(
        &self,
        q: &Quantised,
        e: f64,
        prediction: Prediction,
        beat: Option<usize>,
    ) -> Result<Option<Encoded>> {
        let ((step, k), offsets, mut acc) =
            match predicted_layer(self.grid, &q.z, self.sample_type, e, prediction) {
                Ok(layer) => layer,
                Err(Error::InvalidConfig(_)) => return Ok(None),
                Err(err) => return Err(err),
            };
        if let Some(b) = beat {
            let est = order0_bytes(&k, self.grid.values());
            // The mixed coder's layers come to 0.70 to 0.95 of this on the shared DEMs.
            if est > PURE_SKIP * b as f64 {
                return Ok(None);
            }
        }
        if let Some(limit) = self.curvature {
            let z: Vec<f64> = q.z.iter().zip(&offsets).map(|(z, x)| z + x).collect();
            if let Some(limited) = self.limited_error(&z, None, limit) {
                acc = limited;
            }
        }
        let layer = Some((step, &k[..], Model::Predicted(prediction)));
        let p = self.write(&q.lattice, q.detail.as_deref(), layer)?;
        Ok(Some(Encoded {
            bytes: p.bytes,
            kind: p.kind,
            nodes: p.nodes,
            acc,
        }))
    }

    /// The linear prediction fitted to what `q` leaves within `e` (`None` for a bound
    /// the raster's type cannot hold, or too few cells).
    fn fitted_prediction(&self, q: &Quantised, e: f64) -> Option<Prediction> {
        let largest = crate::correction::largest_magnitude(self.grid);
        let step = crate::correction::correction_step(e, self.sample_type, largest, Rule::Nearest);
        crate::correction::fitted_taps(self.grid, &q.z, step.ok()?).map(Prediction::Linear)
    }

    /// The error of `surface` with `layer` as the decoder writes it under the curvature
    /// limit `limit` (the same values as [`crate::decompress`] gives, so the same
    /// figures), or `None` when the limit moves no cell (the error is then the one
    /// measured without it).
    fn limited_error(
        &self,
        surface: &[f64],
        layer: Option<&crate::correction::Layer>,
        limit: f64,
    ) -> Option<StatsAccumulator> {
        let mut z: Vec<f64> = self
            .grid
            .values()
            .iter()
            .zip(surface)
            .enumerate()
            .map(|(i, (&t, &z))| match (t.is_nan(), layer) {
                (true, _) => f64::NAN,
                (false, Some((step, k))) => z + step * k[i] as f64,
                (false, None) => z,
            })
            .collect();
        if crate::terrain::limit_curvature(&mut z, self.grid.cols(), self.sample_type, limit) == 0 {
            return None;
        }
        let mut acc = StatsAccumulator::default();
        for (&t, &v) in self.grid.values().iter().zip(&z) {
            acc.add(t, v);
        }
        Some(acc)
    }

    /// The file (or the tile's payload) of `lattice` with `detail` and `layer`.
    pub(crate) fn write(
        &self,
        lattice: &LatticeValues,
        detail: Option<&[u8]>,
        layer: Option<(f64, &[i64], Model)>,
    ) -> Result<TilePayload> {
        let (rows, cols) = (self.grid.rows(), self.grid.cols());
        Ok(match self.out {
            Output::File { meta, mask } => TilePayload {
                kind: directory::PAYLOAD_LATTICE,
                bytes: codec::write(
                    (rows, cols),
                    self.r,
                    meta,
                    mask,
                    Content::Lattice(lattice, detail, layer, self.curvature),
                )?,
                nodes: lattice.values.len(),
            },
            Output::Tile { void } => directory::tile_payload(lattice, detail, layer, cols, void),
        })
    }
}

impl Candidates for Job<'_> {
    type Fit = Fitted;
    type Surface = Quantised;
    type Rate = LayerRate;

    /// Huber-robust at `e/2` ([`HUBER_ROUNDS`] rounds) under a bound, else the plain fit.
    fn fit(&self, spacing: usize, e: Option<f64>) -> Result<Fitted> {
        let robust = e.filter(|&e| e > 0.0).map(|e| (e / 2.0, HUBER_ROUNDS));
        fit_robust(self.grid, (spacing, spacing), self.r, robust)
    }

    fn quick_fit(&self, spacing: usize) -> Result<Fitted> {
        fit_with(self.grid, (spacing, spacing), self.r, 0, None)
    }

    fn quick_is_full(&self, quick: &Fitted) -> bool {
        quick.complete
    }

    /// One piece's fits are small enough to keep a few while the spacings are ranked.
    fn goes_on_from_quick(&self) -> bool {
        true
    }

    /// The full fit goes on from the quick one (its first fit).
    fn full_from_quick(&self, quick: Fitted) -> std::result::Result<Result<Fitted>, Fitted> {
        Ok(refilled(self.grid, quick, FILL_ROUNDS))
    }

    fn surface(&self, fitted: &Fitted, step: f64) -> Result<Quantised> {
        let lattice = quantise(fitted, step)?;
        let z = surface(&fitted.solver, &lattice, self.grid.rows(), self.grid.cols());
        Ok(Quantised::new(lattice, z, None))
    }

    fn detailed(&self, q: &Quantised, delta: f64) -> Result<Quantised> {
        let t = self.transform(q);
        let (bytes, coefs) = t.encode(delta)?;
        let x = t.rebuild(&coefs, delta);
        Ok(Quantised::new(
            q.lattice.clone(),
            q.z.iter().zip(x).map(|(z, x)| z + x).collect(),
            Some(bytes),
        ))
    }

    fn detailed_size(&self, q: &Quantised, delta: f64) -> Result<usize> {
        Ok(self.detailed_plain(q, delta)?.bytes.len())
    }

    fn encode_surface(&self, q: &Quantised, e: Option<f64>) -> Result<Encoded> {
        let (layer, mut acc) = bounded_surface(self.grid, &q.z, self.sample_type, e, self.rule)?;
        if let Some(limit) = self.curvature {
            if let Some(limited) = self.limited_error(&q.z, layer.as_ref(), limit) {
                acc = limited;
            }
        }
        // The layer's contexts mixed (model 2, smaller than either of the single
        // context sets on every DEM measured: on the GEBCO DEM within 20 m, 755,114 bytes
        // against 771,042 with the near and far contexts; a 400x400 tile within 5 m,
        // 12,884 against 12,992 with the near ones), with block flags (model 3: as small
        // or smaller again, and clean blocks are skipped).
        let layer = layer.as_ref().map(|(s, k)| (*s, &k[..], Model::Blocks));
        let p = self.write(&q.lattice, q.detail.as_deref(), layer)?;
        Ok(Encoded {
            bytes: p.bytes,
            kind: p.kind,
            nodes: p.nodes,
            acc,
        })
    }

    fn predicted_on(&self, q: &Quantised, e: f64) -> Result<Option<Encoded>> {
        match self.fitted_prediction(q, e) {
            Some(p) => self.predicted_file(q, e, p, None),
            None => Ok(None),
        }
    }

    fn measure_surface(
        &self,
        q: &Quantised,
        bounds: &[Option<f64>],
    ) -> Result<Vec<Option<StatsAccumulator>>> {
        if self.sample_type.is_integer() {
            return Ok(integer_errors(
                self.grid,
                &q.z,
                self.sample_type,
                bounds,
                self.rule,
            ));
        }
        bounds
            .iter()
            .map(
                |&e| match bounded_surface(self.grid, &q.z, self.sample_type, e, self.rule) {
                    Ok((_, acc)) => Ok(Some(acc)),
                    Err(Error::InvalidConfig(_)) => Ok(None),
                    Err(err) => Err(err),
                },
            )
            .collect()
    }

    fn rate(&self, q: &Quantised) -> Result<LayerRate> {
        Ok(LayerRate::new(self.grid, &q.z, self.sample_type, self.rule))
    }

    fn layer_bits(&self, rate: &LayerRate, e: f64) -> Result<Option<f64>> {
        let void = match self.out {
            Output::File { mask, .. } => mask,
            Output::Tile { void } => void,
        };
        Ok(rate.bits(e, void))
    }

    fn plain_size(&self, fitted: &Fitted, step: f64) -> Result<usize> {
        Ok(self.write_plain(fitted, step)?.bytes.len())
    }

    fn plain_size_of(&self, q: &Quantised) -> Result<usize> {
        Ok(self
            .write(&q.lattice, q.detail.as_deref(), None)?
            .bytes
            .len())
    }

    fn fit_error(&self, fitted: &Fitted) -> StatsAccumulator {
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
        acc
    }

    fn sample_type(&self) -> SampleType {
        self.sample_type
    }

    fn largest(&self) -> f64 {
        crate::correction::largest_magnitude(self.grid)
    }

    fn shape(&self) -> (usize, usize) {
        (self.grid.rows(), self.grid.cols())
    }

    fn valid_count(&self) -> usize {
        self.grid.valid_count()
    }

    fn predicted_files(&self, e: f64, beat: Option<usize>) -> Result<Vec<Encoded>> {
        let (rows, cols) = (self.grid.rows(), self.grid.cols());
        // The smallest odd spacing past both sides (one node, the valid cells' mean), at
        // most the format's largest.
        let spacing = (rows.max(cols) | 1).min(crate::codec::lattice::MAX_SPACING);
        let fitted = fit_with(self.grid, (spacing, spacing), self.r, 0, None)?;
        let q = self.surface(&fitted, default_step(self, &fitted))?;
        // The fitted taps where there are enough cells to fit them (on every DEM measured
        // they gave the smallest file of the three), else the two fixed predictors.
        let predictions = match self.fitted_prediction(&q, e) {
            Some(p) => vec![p],
            None => vec![Prediction::Weighted, Prediction::Median],
        };
        let mut out = Vec::new();
        for prediction in predictions {
            out.extend(self.predicted_file(&q, e, prediction, beat)?);
        }
        Ok(out)
    }

    /// A grid in one piece (its own file, not a tile) of at most 2^20 cells.
    fn spare_cores(&self) -> bool {
        matches!(self.out, Output::File { .. }) && self.grid.len() <= 1 << 20
    }
}

/// The order-0 entropy in bytes of the multiples `k` of the valid cells (`values` not
/// NaN): what a layer of them costs at least without contexts, a quick bound to skip
/// coding layers far larger than a file already found.
fn order0_bytes(k: &[i64], values: &[f64]) -> f64 {
    let mut counts: std::collections::HashMap<i64, usize> = Default::default();
    let mut n = 0usize;
    for (&k, v) in k.iter().zip(values) {
        if !v.is_nan() {
            *counts.entry(k).or_default() += 1;
            n += 1;
        }
    }
    let n = n as f64;
    counts
        .values()
        .map(|&c| {
            let c = c as f64;
            -c * (c / n).log2()
        })
        .sum::<f64>()
        / 8.0
}

/// The errors [`bounded_surface`] would give `surface` on an integer raster with each of
/// `bounds` under `rule`, from one histogram of the rounded residuals: with a bound `b`
/// [`Rule::Nearest`]'s step is `2b + 1` and a residual `d` becomes the one of
/// `d + k(2b + 1)` within `±b`; [`Rule::Least`]'s is a whole step `s` and a residual
/// beyond `±b` loses the fewest steps that bring it within. (Rounding ties and values
/// clamped at the type's limits may differ from the layer's own figures: the searches
/// measure with this and check what they keep.)
fn integer_errors(
    grid: &Grid,
    surface: &[f64],
    sample_type: SampleType,
    bounds: &[Option<f64>],
    rule: Rule,
) -> Vec<Option<StatsAccumulator>> {
    let mut residuals: std::collections::BTreeMap<i64, usize> = Default::default();
    for (&t, &z) in grid.values().iter().zip(surface) {
        if !t.is_nan() {
            *residuals
                .entry((sample_type.represent(z) - t) as i64)
                .or_default() += 1;
        }
    }
    bounds
        .iter()
        .map(|&b| {
            let b = match b {
                None => None,
                Some(b) if b >= 0.0 && b.is_finite() => Some(b.floor() as i64),
                Some(_) => return None,
            };
            // The whole step of `rule` (`largest` plays no part on an integer raster).
            let step = b.map(|b| {
                crate::correction::correction_step(b as f64, sample_type, 0.0, rule)
                    .map_or(2 * b + 1, |s| s as i64)
            });
            let mut acc = StatsAccumulator::default();
            for (&d, &n) in &residuals {
                let e = match (b, step, rule) {
                    (Some(b), Some(s), Rule::Nearest) => (d + b).rem_euclid(s) - b,
                    (Some(b), Some(s), Rule::Least) if d.abs() > b => {
                        d.abs() - (d.abs() - b + s - 1) / s * s
                    }
                    _ => d,
                };
                acc.add_cells(e.unsigned_abs() as f64, n);
            }
            Some(acc)
        })
        .collect()
}

/// A value step for `fit` when none is given and nothing is searched: twice the fit's
/// RMS error (so quantisation adds little error), at least
/// [`finest_step`](crate::meta::finest_step).
fn default_step<C: Candidates>(job: &C, fit: &C::Fit) -> f64 {
    let floor = crate::meta::finest_step(job.sample_type(), job.largest());
    (2.0 * job.fit_error(fit).finish().rms).max(floor)
}

/// [`default_step`] under a detail layer, as the file stores it ([`stored`]).
fn detail_base_step<C: Candidates>(job: &C, fit: &C::Fit) -> f64 {
    stored(default_step(job, fit))
}

/// A step the searches try under a detail layer (the lattice's value step, the detail
/// layer's base step), as the file stores it: to 12 significant bits (0.025%), 3 bytes
/// in version 12's payload instead of 8 ([`crate::codec::bytes::short`]; a step given in
/// the parameters is kept as given).
fn stored(step: f64) -> f64 {
    crate::codec::bytes::short(step, false)
}

/// A spacing the byte search tried: its fit, the file of the finest value step that fits
/// the budget (and that step), and the smallest size tried.
type Tried<F> = (F, Option<(Encoded, f64)>, usize);

/// The searches, on one piece or a tiled grid.
pub(crate) trait Search: Candidates + Sized {
    /// The file `params` and `goal` ask for.
    fn run(&self, params: &LatticeParams, goal: &Goal) -> Result<Encoded> {
        let e = goal.bound;
        if let Some(budget) = goal.budget {
            return self.within_bytes(params, e, budget);
        }
        if let Some(m) = goal.rms {
            return self.within_rms(params, e, m);
        }
        if let Some(d) = params.detail_step {
            // Everything given or defaulted: one file.
            let s = params.spacing.unwrap_or(LatticeParams::DEFAULT_SPACING);
            let fitted = self.fit(s, e)?;
            let q = params
                .value_step
                .unwrap_or_else(|| detail_base_step(self, &fitted));
            return self.encode_surface(&self.detailed(&self.surface(&fitted, q)?, d)?, e);
        }
        match (params.spacing, e) {
            (Some(_), _) | (None, None) => {
                let s = params.spacing.unwrap_or(LatticeParams::DEFAULT_SPACING);
                let fitted = self.fit(s, e)?;
                match (params.value_step, e) {
                    (Some(q), _) => self.encode(&fitted, q, e),
                    (None, Some(e)) => self.best_step_within(&fitted, e),
                    (None, None) => self.encode(&fitted, default_step(self, &fitted), None),
                }
            }
            (None, Some(e)) => {
                // The spacings are ranked with quick fits (no refills of the overhang and
                // the voids, no Huber rounds: on `N44W072.hgt` within 20 m 5.6 s instead
                // of 10.2 on one thread) on the sizes [`Self::predicted_step`] predicts
                // (none coded: the same files on the shared DEMs, 10-20% faster than
                // ranking on coded ones); the full fits are made for the two best (the
                // best alone: the LIDAR DEM within 0.5 m 1,093 bytes instead of 1,073)
                // and the best quick fit coded too, and the smallest file is kept.
                // The file of `fitted` within `e` walking the step from `start`, and
                // that step.
                let within = |fitted: &Self::Fit, start: f64| match params.value_step {
                    Some(q) => Ok((q, self.encode(fitted, q, Some(e))?)),
                    None => self.ranked_step_from(fitted, e, start),
                };
                // The size of the quick fit at `s` within `e`, and its step.
                // (Its walk entered at the step where the best spacing so far found its
                // smallest: the steps that suit neighbouring spacings are near; on
                // `N44W072.hgt` within 20 m 4.4 surfaces a spacing against 3.2.)
                type Ranked<F> = (f64, usize, f64, isize, F);
                let rank = |s: usize, entry: isize| -> Result<Ranked<Self::Fit>> {
                    let fitted = self.quick_fit(s)?;
                    let (n, q, k) = match params.value_step {
                        Some(q) => (self.encode(&fitted, q, Some(e))?.bytes.len() as f64, q, 0),
                        None => self.predicted_step(&fitted, e, entry)?,
                    };
                    Ok((n, s, q, k, fitted))
                };
                // (size, spacing, step, its k, quick fit) of the two smallest quick files.
                let mut ranked: Vec<Ranked<Self::Fit>> = Vec::new();
                let mut walk = Walk::default();
                // Two spacings at a time on the pool, taken in order (the walk may stop
                // at the first of a pair: the second is then dropped unseen), so the file
                // is the one walking them one by one would give.
                let spacings: Vec<usize> = SPACINGS
                    .into_iter()
                    .filter(|&s| s <= 2 * side(self))
                    .collect();
                'walk: for pair in spacings.chunks(2) {
                    let entry = ranked.first().map_or(0, |r| r.3);
                    let sizes: Vec<Result<Ranked<Self::Fit>>> =
                        pair.par_iter().map(|&s| rank(s, entry)).collect();
                    for size in sizes {
                        let r = size?;
                        let n = r.0;
                        ranked.push(r);
                        ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                        ranked.truncate(2);
                        walk.beats(n);
                        if walk.done() {
                            break 'walk;
                        }
                    }
                }
                // The best quick fit's file, then the full fits' (their walks start at
                // the quick fits' steps; on the pool, offered in this order).
                let jobs: Vec<(usize, f64, Option<&Self::Fit>)> = ranked
                    .first()
                    .map(|r| (r.1, r.2, Some(&r.4)))
                    .into_iter()
                    .chain(ranked.iter().map(|r| (r.1, r.2, None)))
                    .collect();
                let files: Vec<Result<(f64, Encoded)>> = jobs
                    .par_iter()
                    .map(|&(s, q, quick)| match quick {
                        Some(fitted) => within(fitted, q),
                        None => within(&self.fit(s, Some(e))?, q),
                    })
                    .collect();
                let mut best = Best::default();
                for c in files {
                    let (_, c) = c?;
                    best.offer(c.bytes.len() as f64, c);
                }
                // Coarse lattices under a detail layer (when no step is given): for each
                // of [`DETAIL_SPACINGS`], the smallest file over base steps walked from
                // `e` by factors of 1.25 (a bound of 0 leaves nothing to a detail layer).
                if params.value_step.is_none() && e > 0.0 {
                    // The spacings' walks are independent: on the pool, offered in order.
                    let spacings: Vec<usize> = DETAIL_SPACINGS
                        .into_iter()
                        .filter(|&s| s <= side(self))
                        .collect();
                    let found: Vec<Result<(Encoded, f64, Self::Surface)>> = spacings
                        .par_iter()
                        .map(|&s| {
                            let fitted = self.fit(s, Some(e))?;
                            let surface = self.surface(&fitted, detail_base_step(self, &fitted))?;
                            let (d, c) = crate::correction::walk_smallest_from(
                                e,
                                1.25,
                                8,
                                DETAIL_ENTRY,
                                0.0,
                                |d| {
                                    self.encode_surface(
                                        &self.detailed(&surface, stored(d))?,
                                        Some(e),
                                    )
                                },
                                |c| c.bytes.len(),
                            )?;
                            Ok((c, d, surface))
                        })
                        .collect();
                    // The smallest walk's surface (the walk's step) under a predicted layer
                    // instead: smaller wherever the layer is dense (GEBCO within 50 m:
                    // 376,357 bytes without, 373,951 with; on every surface of the walks
                    // 372,441, in 1.5 times the time; on the smaller walk's alone, the
                    // same as on both walks' on the shared DEMs).
                    let mut smallest: Option<(usize, f64, Self::Surface)> = None;
                    for f in found {
                        let (c, d, surface) = f?;
                        let n = c.bytes.len();
                        if smallest.as_ref().is_none_or(|w| n < w.0) {
                            smallest = Some((n, d, surface));
                        }
                        best.offer(n as f64, c);
                    }
                    if let Some((_, d, surface)) = smallest {
                        if let Some(p) =
                            self.predicted_on(&self.detailed(&surface, stored(d))?, e)?
                        {
                            best.offer(p.bytes.len() as f64, p);
                        }
                    }
                }
                // The neighbours' prediction over the coarsest lattice (when no step is
                // given): smaller where the piece is rough at the bound's scale.
                if params.value_step.is_none() {
                    let beat = best.best.as_ref().map(|b| b.bytes.len());
                    for c in self.predicted_files(e, beat)? {
                        best.offer(c.bytes.len() as f64, c);
                    }
                }
                best.best
                    .ok_or_else(|| Error::config("no lattice fits the grid"))
            }
        }
    }

    /// The smallest file whose RMS error is at most `m` (and every valid cell within `e`
    /// when given): for each spacing, fine to coarse, a few value steps, each with the
    /// loosest error bound whose correction layer brings the RMS down to `m`; the walk
    /// stops once two spacings in a row give no smaller file.
    fn within_rms(&self, params: &LatticeParams, e: Option<f64>, m: f64) -> Result<Encoded> {
        let spacings: Vec<usize> = match params.spacing {
            Some(s) => vec![s],
            None => SPACINGS
                .iter()
                .copied()
                .filter(|&s| s <= 2 * side(self))
                .collect(),
        };
        let mut best = Best::default();
        for s in spacings {
            let fitted = self.fit(s, e)?;
            let plain = match params.value_step {
                Some(q) => {
                    let c = self.encode(&fitted, q, e)?;
                    (c.stats().rms <= m).then_some((c, q))
                }
                None => self.coarsest_step_within_rms(&fitted, e, m)?,
            };
            let steps: Vec<f64> = match (params.value_step, &plain) {
                (Some(q), _) => vec![q],
                // With a layer, a step coarser than the plain file's.
                (None, Some((_, q0))) => PLAIN_STEPS.iter().map(|f| f * q0).collect(),
                (None, None) => {
                    let d = default_step(self, &fitted);
                    RMS_STEPS.iter().map(|f| f * d).collect()
                }
            };
            let mut here = plain.map(|p| p.0);
            for q in steps {
                if let Some(c) = self.loosest_bound_within_rms(&fitted, q, e, m)? {
                    if here.as_ref().is_none_or(|h| c.bytes.len() < h.bytes.len()) {
                        here = Some(c);
                    }
                }
            }
            if let Some(c) = here {
                if best.offer(c.bytes.len() as f64, c) {
                    break;
                }
            }
        }
        if params.spacing.is_none() && params.value_step.is_none() {
            let sides = side(self);
            for s in DETAIL_SPACINGS.iter().copied().filter(|&s| s <= sides) {
                let fitted = self.fit(s, e)?;
                let surface = self.surface(&fitted, detail_base_step(self, &fitted))?;
                if let Some(c) = self.coarsest_detail_within_rms(&surface, e, m)? {
                    best.offer(c.bytes.len() as f64, c);
                }
            }
        }
        best.best.ok_or_else(|| {
            Error::config(format!(
                "no lattice file reaches RMS {m}{}",
                e.map_or(String::new(), |e| format!(" within error {e}"))
            ))
        })
    }

    /// The file of `surface` with a detail layer of the coarsest base step whose RMS
    /// error is at most `m` (within `e` when given; steps bisected on a log scale), or
    /// `None` when even the finest tried misses it.
    fn coarsest_detail_within_rms(
        &self,
        surface: &Self::Surface,
        e: Option<f64>,
        m: f64,
    ) -> Result<Option<Encoded>> {
        let Some(top) = self.measure_surface(surface, &[e])?[0] else {
            return Ok(None);
        };
        let top = top.finish().rms.max(1e-6);
        let rms = |d: f64| -> Result<Option<f64>> {
            let s = self.detailed(surface, stored(d))?;
            Ok(self.measure_surface(&s, &[e])?[0].map(|a| a.finish().rms))
        };
        // `lo` reaches `m`, `hi` does not (or is the coarsest tried).
        let (lo, hi) = (top / 256.0, top * 16.0);
        if rms(lo)?.is_none_or(|r| r > m) {
            return Ok(None);
        }
        let (lo, _) = bisect_log((lo, hi), 14, 1.02, |mid| {
            Ok(rms(mid)?.is_some_and(|r| r <= m))
        })?;
        let c = self.encode_surface(&self.detailed(surface, stored(lo))?, e)?;
        Ok((c.stats().rms <= m).then_some(c))
    }

    /// The file of `fitted` (within `e` when given) with the coarsest value step whose RMS
    /// error is at most `m` (steps bisected on a log scale, measured without writing), or
    /// `None` when even the finest tried misses it.
    fn coarsest_step_within_rms(
        &self,
        fitted: &Self::Fit,
        e: Option<f64>,
        m: f64,
    ) -> Result<Option<(Encoded, f64)>> {
        let rms = |q: f64| -> Result<Option<f64>> {
            Ok(self.measure(fitted, q, &[e])?[0].map(|a| a.finish().rms))
        };
        let base = default_step(self, fitted) / 2.0;
        // `lo` reaches `m`, `hi` does not (or is the coarsest tried).
        let (lo, hi) = (base / 64.0, base * 64.0);
        if rms(lo)?.is_none_or(|r| r > m) {
            return Ok(None);
        }
        let (lo, _) = bisect_log((lo, hi), 12, 1.03, |mid| {
            Ok(rms(mid)?.is_some_and(|r| r <= m))
        })?;
        let c = self.encode(fitted, lo, e)?;
        Ok((c.stats().rms <= m).then_some((c, lo)))
    }

    /// The file of `fitted` at step `q` with the loosest error bound (at most `e`) that
    /// brings its RMS error to at most `m`, found in two rounds of measurements (halvings
    /// from the top, then an even sweep of the bracket they leave); `None` when the file
    /// without a layer (or within `e`) already reaches `m`, or when no bound tried does.
    fn loosest_bound_within_rms(
        &self,
        fitted: &Self::Fit,
        q: f64,
        e: Option<f64>,
        m: f64,
    ) -> Result<Option<Encoded>> {
        let integer = self.sample_type().is_integer();
        let surface = self.surface(fitted, q)?;
        let Some(top) = self.measure_surface(&surface, &[e])?[0] else {
            return Ok(None);
        };
        let top = top.finish();
        if top.rms <= m {
            // No layer needed: the candidates without one are the searches' own.
            return Ok(None);
        }
        let round = |b: f64| if integer { b.floor() } else { b };
        // The largest bound in `bounds` that reaches `m`, and the smallest above it.
        let sweep = |bounds: Vec<f64>, above: f64| -> Result<(Option<f64>, f64)> {
            let asked: Vec<Option<f64>> = bounds.iter().map(|&b| Some(b)).collect();
            let got = self.measure_surface(&surface, &asked)?;
            let best = bounds
                .iter()
                .zip(got)
                .filter(|(_, a)| a.is_some_and(|a| a.finish().rms <= m))
                .map(|(&b, _)| b)
                .max_by(f64::total_cmp);
            let mut above = above;
            for &b in &bounds {
                if best.is_some_and(|x| b > x) && b < above {
                    above = b;
                }
            }
            Ok((best, above))
        };
        let hi = e.unwrap_or(top.max_abs);
        let mut halvings: Vec<f64> = (1..=12).map(|k| round(hi / f64::from(1 << k))).collect();
        halvings.dedup();
        let (Some(lo), hi) = sweep(halvings, hi)? else {
            return Ok(None);
        };
        let between: Vec<f64> = if integer {
            ((lo as i64 + 1)..(hi as i64)).map(|b| b as f64).collect()
        } else {
            (1..16)
                .map(|k| lo + (hi - lo) * f64::from(k) / 16.0)
                .collect()
        };
        let b = match between.len() {
            0 => lo,
            n if n > 16 => {
                let picks: Vec<f64> = (0..16).map(|k| between[k * n / 16]).collect();
                sweep(picks, hi)?.0.unwrap_or(lo).max(lo)
            }
            _ => sweep(between, hi)?.0.unwrap_or(lo).max(lo),
        };
        let c = self.encode_surface(&surface, Some(b))?;
        Ok((c.stats().rms <= m).then_some(c))
    }

    /// The smallest file of `fitted` within `e` over value steps: a walk by factors of
    /// 1.25 from `e` up and down while the file shrinks.
    fn best_step_within(&self, fitted: &Self::Fit, e: f64) -> Result<Encoded> {
        self.best_step_from(fitted, e, e).map(|b| b.1)
    }

    /// `surface` with its size without a correction layer and its layer's rate.
    fn probed(&self, surface: Self::Surface) -> Result<Probed<Self::Surface, Self::Rate>> {
        Ok(Probed {
            plain: self.plain_size_of(&surface)?,
            rate: self.rate(&surface)?,
            surface,
        })
    }

    /// The candidate of `p` within `e`, coded, and recorded in `guide` at `x`.
    fn coded(
        &self,
        guide: &mut Guide,
        x: f64,
        p: &Probed<Self::Surface, Self::Rate>,
        e: f64,
    ) -> Result<Encoded> {
        let c = self.encode_surface(&p.surface, Some(e))?;
        if let Some(bits) = self.layer_bits(&p.rate, e)? {
            guide.add(x, c.bytes.len(), p.plain, bits);
        }
        Ok(c)
    }

    /// The bytes `guide` predicts for the candidate of `p` within `e` at `x` (`None` for
    /// a bound the raster's type cannot hold).
    fn predicted(
        &self,
        guide: &Guide,
        x: f64,
        p: &Probed<Self::Surface, Self::Rate>,
        e: f64,
    ) -> Result<Option<f64>> {
        Ok(self
            .layer_bits(&p.rate, e)?
            .map(|bits| guide.predict(x, p.plain, bits)))
    }

    /// The smallest predicted size of a file of `fitted` within `e` (as [`Guide`]
    /// predicts it before any is coded) along the walk over value steps `e · 1.25^k`
    /// entered at `k = entry` ([`crate::correction::walk_smallest_from`]), its step and its `k`:
    /// for ranking spacings, nothing coded.
    fn predicted_step(
        &self,
        fitted: &Self::Fit,
        e: f64,
        entry: isize,
    ) -> Result<(f64, f64, isize)> {
        let guide = Guide::default();
        let start = e.max(step_floor(self));
        let (q, n) = crate::correction::walk_smallest_from(
            start,
            1.25,
            8,
            entry,
            0.0,
            |q| {
                Ok(self
                    .predicted(&guide, q, &self.probed(self.surface(fitted, q)?)?, e)?
                    .unwrap_or(f64::INFINITY))
            },
            |&n| n.ceil().min(usize::MAX as f64) as usize,
        )?;
        Ok((n, q, ((q / start).ln() / 1.25f64.ln()).round() as isize))
    }

    /// [`Self::best_step_from`] walking from `start` on predicted sizes:
    /// [`Self::guided_smallest`] over the value step.
    fn ranked_step_from(&self, fitted: &Self::Fit, e: f64, start: f64) -> Result<(f64, Encoded)> {
        self.guided_smallest(e, start.max(step_floor(self)), |q| self.surface(fitted, q))
    }

    /// The smallest candidate within `e` along a walk from `start` by factors of 1.25
    /// (as [`crate::correction::walk_smallest`]) over the surfaces `surface(x)`, the walk taken
    /// on sizes [`Guide`] predicts from the first candidate, coded, and only the one it
    /// settles on coded: the smaller of the two, and its `x`.
    fn guided_smallest(
        &self,
        e: f64,
        start: f64,
        surface: impl Fn(f64) -> Result<Self::Surface>,
    ) -> Result<(f64, Encoded)> {
        let mut guide = Guide::default();
        let first = self.coded(&mut guide, start, &self.probed(surface(start)?)?, e)?;
        // The walk keeps the smallest's surface (to code it without making it again).
        let (x, (_, kept)) = crate::correction::walk_smallest(
            start,
            1.25,
            8,
            0.0,
            |x| {
                if x == start {
                    return Ok((first.bytes.len() as f64, None));
                }
                let p = self.probed(surface(x)?)?;
                let n = self.predicted(&guide, x, &p, e)?.unwrap_or(f64::INFINITY);
                Ok((n, Some(p.surface)))
            },
            |&(n, _)| n.ceil().min(usize::MAX as f64) as usize,
        )?;
        let Some(kept) = kept else {
            return Ok((start, first));
        };
        let c = self.encode_surface(&kept, Some(e))?;
        Ok(if c.bytes.len() < first.bytes.len() {
            (x, c)
        } else {
            (start, first)
        })
    }

    /// [`Self::best_step_within`] walking from step `start`; the step and the file.
    fn best_step_from(&self, fitted: &Self::Fit, e: f64, start: f64) -> Result<(f64, Encoded)> {
        crate::correction::walk_smallest(
            start.max(step_floor(self)),
            1.25,
            8,
            0.0,
            |q| self.encode(fitted, q, Some(e)),
            |c| c.bytes.len(),
        )
    }

    /// The file within `budget` bytes of the best balance of errors ([`Frontier::pick`]
    /// with [`rms_slack`]; within `e` when given, the smallest RMS): for each spacing,
    /// coarse to fine, the finest value step that fits (the two best fitted again in
    /// full); then, for the best, [`LAYER_STEPS`] with the tightest error bound whose
    /// correction layer still fits (a lattice alone stops gaining once its fit is as
    /// close as its spacing allows, and a layer spends the rest); then lattices under
    /// detail layers.
    fn within_bytes(
        &self,
        params: &LatticeParams,
        e: Option<f64>,
        budget: usize,
    ) -> Result<Encoded> {
        let side = side(self);
        // At about two bytes a node (values and their share of the layer) the budget buys
        // a spacing near `s0`; far coarser lattices leave most of it unspent, so the walk
        // starts at three times that (on `N44W072.hgt`: 2 spacings instead of 12 for
        // 148 KB, the same file).
        let s0 = (self.valid_count().max(1) as f64 / (budget as f64 / 2.0)).sqrt();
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
        // The walk over spacings stops once two in a row score no better.
        let score = |c: &Encoded| match e {
            Some(_) => c.stats().rms,
            None => c.stats().rms * c.stats().rms * c.stats().max_abs,
        };
        // The plain lattices and their correction layers: the candidates in their order,
        // and the smallest size tried.
        let plain_part = || -> Result<(Frontier, usize)> {
            let mut walk = Walk::default();
            let mut front = Frontier::default();
            let mut smallest = usize::MAX;
            // (score, step, fit) of the best plain candidate (of the two fitted in full).
            let mut plain: Option<(f64, f64, Self::Fit)> = None;
            // Coarse to fine, two spacings at a time on the pool, taken in order (the walk
            // may stop at the first of a pair: the second is then dropped unseen), so the
            // file is the one walking them one by one would give.
            let spacings: Vec<usize> = spacings.into_iter().rev().collect();
            // The walk ranks spacings with quick fits (no refills of the overhang and the
            // voids); the two best are fitted in full and their candidates found again.
            let stepped = |fitted: Self::Fit| -> Result<Tried<Self::Fit>> {
                let mut least = usize::MAX;
                let c = match params.value_step {
                    Some(q) => {
                        Some((self.encode(&fitted, q, e)?, q)).filter(|c| c.0.bytes.len() <= budget)
                    }
                    None => self.finest_step_within(&fitted, e, budget, &mut least)?,
                };
                Ok((fitted, c, least))
            };
            let tried = |s: usize, full: bool| -> Result<Tried<Self::Fit>> {
                stepped(if full {
                    self.fit(s, None)?
                } else {
                    self.quick_fit(s)?
                })
            };
            let mut pairs = spacings.chunks(2);
            let mut pending: Vec<(usize, Result<Tried<Self::Fit>>)> = Vec::new();
            // The walk's candidates in its order, and the scores and spacings of the two best.
            let mut walked: Vec<(usize, Encoded)> = Vec::new();
            let mut ranked: Vec<(f64, usize)> = Vec::new();
            // The quick tries of the ranked spacings.
            let mut same: Vec<(usize, Tried<Self::Fit>)> = Vec::new();
            loop {
                if pending.is_empty() {
                    let Some(pair) = pairs.next() else { break };
                    pending = pair.par_iter().map(|&s| (s, tried(s, false))).collect();
                    pending.reverse();
                }
                let Some((s, next)) = pending.pop() else {
                    break;
                };
                let (fitted, c, least) = next?;
                smallest = smallest.min(least);
                let Some((c, q)) = c else {
                    if walk.best.is_some() {
                        break;
                    }
                    continue;
                };
                let sc = score(&c);
                ranked.push((sc, s));
                ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
                ranked.truncate(2);
                // A ranked spacing's quick try is kept while ranked where the full fit
                // repeats it (then so does its try) or goes on from it.
                if self.quick_is_full(&fitted) || self.goes_on_from_quick() {
                    same.push((s, (fitted, Some((c.clone(), q)), least)));
                }
                same.retain(|k| ranked.iter().any(|r| r.1 == k.0));
                walked.push((s, c));
                walk.beats(sc);
                if walk.done() {
                    break;
                }
            }
            let kept: Vec<(usize, Option<Tried<Self::Fit>>)> = ranked
                .iter()
                .map(|&(_, s)| {
                    let i = same.iter().position(|k| k.0 == s);
                    (s, i.map(|i| same.swap_remove(i).1))
                })
                .collect();
            drop(same);
            let full: Vec<(usize, Result<Tried<Self::Fit>>)> = kept
                .into_par_iter()
                .map(|(s, kept)| {
                    let t = match kept {
                        None => tried(s, true),
                        Some(t) if self.quick_is_full(&t.0) => Ok(t),
                        Some((quick, _, _)) => match self.full_from_quick(quick) {
                            Ok(full) => full.and_then(stepped),
                            Err(_) => tried(s, true),
                        },
                    };
                    (s, t)
                })
                .collect();
            let mut full_files = Vec::new();
            for (s, t) in full {
                let (fitted, c, _) = t?;
                if let Some((c, q)) = c {
                    let sc = score(&c);
                    if plain.as_ref().is_none_or(|p| sc < p.0) {
                        plain = Some((sc, q, fitted));
                    }
                    full_files.push((s, c));
                }
            }
            for (s, c) in walked {
                match full_files.iter().position(|f| f.0 == s) {
                    Some(i) => front.offer(full_files.swap_remove(i).1),
                    None => front.offer(c),
                }
            }
            if e.is_none() {
                // The candidates are independent: they run on the pool and are offered in
                // their order, so the file does not depend on the number of threads.
                let jobs: Vec<(&Self::Fit, f64)> = plain
                    .iter()
                    .flat_map(|(_, q, fitted)| {
                        let steps: Vec<f64> = match params.value_step {
                            Some(q) => vec![q],
                            None => LAYER_STEPS.iter().map(|f| f * q).collect(),
                        };
                        steps.into_iter().map(move |q| (fitted, q))
                    })
                    .collect();
                let layered: Vec<Result<Option<Encoded>>> = jobs
                    .into_par_iter()
                    .map(|(fitted, q)| self.tightest_bound(fitted, q, budget))
                    .collect();
                for c in layered {
                    if let Some(c) = c? {
                        front.offer(c);
                    }
                }
            }
            Ok((front, smallest))
        };
        // Lattices under detail layers (each spacing holds several surfaces of the whole
        // grid: one at a time unless there are cores and memory to spare, the tiles of a
        // tiled grid running in parallel within it).
        let detail_part = || -> Result<Vec<Vec<Encoded>>> {
            if params.spacing.is_none() && params.value_step.is_none() {
                let spacings: Vec<usize> = DETAIL_SPACINGS
                    .iter()
                    .copied()
                    .filter(|&s| s <= side)
                    .collect();
                let run = |s: usize| -> Result<Vec<Encoded>> {
                    let fitted = self.fit(s, None)?;
                    let q = detail_base_step(self, &fitted);
                    self.detail_candidates(&fitted, q, e, budget)
                };
                let found: Vec<Result<Vec<Encoded>>> = if self.spare_cores() {
                    spacings.par_iter().map(|&s| run(s)).collect()
                } else {
                    spacings.iter().map(|&s| run(s)).collect()
                };
                found.into_iter().collect::<Result<Vec<Vec<Encoded>>>>()
            } else {
                Ok(Vec::new())
            }
        };
        // Under a budget alone, the detail layers first, and the plain lattices only when
        // no detail layer fits: of the 37 budgets measured (the six 400x400 tiles at
        // 1,500 to 20,000 bytes and the large DEMs' budgets of the README), a plain
        // lattice was the file, or the candidate of lowest RMS, only where no detail
        // layer fitted (the void DEM in 1,312 bytes); the files are the same and the
        // tiles' compression takes 0.44-0.87 of the time (median 0.62). Within a bound
        // as well, both: independent, at once when there are cores to spare (the plain
        // fits then live beside the detail layers' surfaces), else the plain ones first
        // and done with before the detail layers'; offered in this order either way.
        let (plain, details) = if e.is_none() {
            let details = detail_part()?;
            if details.iter().all(Vec::is_empty) {
                (plain_part(), Ok(details))
            } else {
                (Ok((Frontier::default(), usize::MAX)), Ok(details))
            }
        } else if self.spare_cores() {
            rayon::join(plain_part, detail_part)
        } else {
            let p = plain_part()?;
            (Ok(p), detail_part())
        };
        let (mut front, smallest) = plain?;
        for cs in details? {
            for c in cs {
                front.offer(c);
            }
        }
        let slack = if e.is_some() {
            0.0
        } else {
            rms_slack(budget, self.valid_count())
        };
        front.pick(slack).ok_or_else(|| {
            Error::config(format!(
                "no file fits in {budget} bytes{}: the smallest tried takes {smallest}",
                e.map_or(String::new(), |e| format!(" within error {e}"))
            ))
        })
    }

    /// The files of `fitted` at step `q` with a detail layer within `budget`: the finest
    /// base step that fits without a correction layer ([`Self::finest_detail_within`]);
    /// within `e`, the finest that fits with the layer ([`Self::scan_detail`]); without
    /// a bound, the finest steps that fit with a few bounds under the largest error (the
    /// layer then takes the cells the detail layer leaves farthest off). (A step 1.15
    /// times coarser with the tightest correction bound that fits was tried too, until
    /// 2026-12-23: of the 37 budgets measured it was never the file nor the candidate of
    /// lowest RMS, and it took 10-18% of a spacing's search on `hill1` under 2,750 bytes.)
    fn detail_candidates(
        &self,
        fitted: &Self::Fit,
        q: f64,
        e: Option<f64>,
        budget: usize,
    ) -> Result<Vec<Encoded>> {
        let surface = self.surface(fitted, q)?;
        let detailed = Detailing::new(self, &surface);
        let Some((delta, c)) = self.finest_detail_within(&detailed, budget)? else {
            return Ok(Vec::new());
        };
        if let Some(e) = e {
            return Ok(self
                .scan_detail(&detailed, e, budget, delta)?
                .into_iter()
                .collect());
        }
        let m0 = c.stats().max_abs;
        let integer = self.sample_type().is_integer();
        // The finest steps that fit with bounds under the largest error: independent, on
        // the pool when there are cores to spare, offered in this order.
        let walks: Vec<f64> = DETAIL_BOUNDS
            .iter()
            .map(|f| if integer { (m0 * f).floor() } else { m0 * f })
            .filter(|&b| !(b < 1.0 && integer || b <= 0.0))
            .collect();
        let walk = |&b: &f64| self.scan_detail(&detailed, b, budget, delta);
        let found: Vec<Result<Option<Encoded>>> = if self.spare_cores() {
            walks.par_iter().map(walk).collect()
        } else {
            walks.iter().map(walk).collect()
        };
        let mut out = vec![c];
        for c in found {
            out.extend(c?);
        }
        Ok(out)
    }

    /// The file of `surface` with a detail layer and a correction layer within `e` of the
    /// finest base step that fits in `budget`, from `start` (the finest that fits without
    /// the correction layer) coarser by factors of 1.25 until one fits, then bisected;
    /// `None` when the size stops falling first (coarser detail layers then leave the
    /// correction layer more than they save). After the first, the steps are walked on
    /// sizes that [`Guide`] predicts from the ones coded, and the step they settle on is
    /// coded: while it misses the budget, the walk goes on from it.
    fn scan_detail(
        &self,
        detailed: &Detailing<'_, Self>,
        e: f64,
        budget: usize,
        start: f64,
    ) -> Result<Option<Encoded>> {
        let mut guide = Guide::default();
        // The candidate at `d` coded, or only predicted once the guide has a coding.
        enum Probe {
            Coded(Encoded),
            Predicted(f64),
        }
        let probe = |guide: &mut Guide, d: f64, code: bool| -> Result<Option<Probe>> {
            let s = detailed.at(d)?;
            if code || guide.is_empty() {
                return match self.coded(guide, d, &s, e) {
                    Ok(c) => Ok(Some(Probe::Coded(c))),
                    // A bound the raster's type cannot hold.
                    Err(Error::InvalidConfig(_)) => Ok(None),
                    Err(err) => Err(err),
                };
            }
            Ok(self.predicted(guide, d, &s, e)?.map(Probe::Predicted))
        };
        let size = |p: &Probe| match p {
            Probe::Coded(c) => c.bytes.len() as f64,
            Probe::Predicted(n) => *n,
        };
        let fits = |p: &Probe| size(p) <= budget as f64;
        let (mut miss, mut d) = (start, start);
        let (mut prev, mut grew) = (f64::INFINITY, 0);
        for _ in 0..24 {
            let Some(p) = probe(&mut guide, d, false)? else {
                return Ok(None);
            };
            if fits(&p) {
                let p = match p {
                    Probe::Coded(c) if d == start => return Ok(Some(c)),
                    p => p,
                };
                // Bisected on the predictions; the step kept is coded, and while it
                // misses, the bracket moves up to it and is bisected again.
                let mut hi = (d, p);
                // At most a few rounds: each codes a step coarser than the last that
                // missed.
                for _ in 0..8 {
                    let mut lo = miss;
                    let mut keep = None;
                    bisect_log((lo, hi.0), 6, 1.02, |mid| {
                        match probe(&mut guide, mid, false)? {
                            Some(p) if fits(&p) => {
                                keep = Some((mid, p));
                                Ok(false)
                            }
                            _ => {
                                lo = mid;
                                Ok(true)
                            }
                        }
                    })?;
                    let (x, p) = keep.unwrap_or(hi);
                    let c = match p {
                        Probe::Coded(c) => c,
                        Probe::Predicted(_) => match probe(&mut guide, x, true)? {
                            Some(Probe::Coded(c)) => c,
                            _ => return Ok(None),
                        },
                    };
                    if c.bytes.len() <= budget {
                        return Ok(Some(c));
                    }
                    // Coded, it misses: coarser steps from it, predicted afresh.
                    miss = x;
                    let mut up = x;
                    let mut next = None;
                    for _ in 0..24 {
                        up *= 1.25;
                        match probe(&mut guide, up, false)? {
                            Some(p) if fits(&p) => {
                                next = Some((up, p));
                                break;
                            }
                            Some(_) => miss = up,
                            None => return Ok(None),
                        }
                    }
                    let Some(n) = next else { return Ok(None) };
                    hi = n;
                }
                return Ok(None);
            }
            let n = size(&p);
            grew = if n >= prev { grew + 1 } else { 0 };
            if grew >= 2 {
                return Ok(None);
            }
            (prev, miss) = (n, d);
            d *= 1.25;
        }
        Ok(None)
    }

    /// The file of the surface of `detailed` with a detail layer of the finest base step
    /// that fits in `budget` (steps bisected on a log scale), and that step; `None` when
    /// even the lattice alone does not fit.
    ///
    /// Sizes fall as the step grows, so a step coarser than one that fits fits too, and
    /// one finer than one that misses misses: a few steps aimed at the budget first (by
    /// the secant of the log sizes) answer most of the bisection's questions without
    /// writing, and it settles on the same step from about half the sizes.
    fn finest_detail_within(
        &self,
        detailed: &Detailing<'_, Self>,
        budget: usize,
    ) -> Result<Option<(f64, Encoded)>> {
        let top = self.encode_surface(detailed.base, None)?;
        if top.bytes.len() > budget {
            return Ok(None);
        }
        let rms = top.stats().rms.max(1e-6);
        let (lo, hi) = (rms / 256.0, rms * 16.0);
        let mut sizes = Sizes::default();
        let mut size = |d: f64| self.detailed_size(detailed.base, stored(d));
        sizes.aim((lo * hi).sqrt(), (lo, hi), budget, &mut size)?;
        sizes.settle((lo, hi), (14, 1.02), budget, &mut size)?;
        let mut found = None;
        bisect_log((lo, hi), 14, 1.02, |mid| {
            let misses = sizes.misses(mid, budget, &mut size)?;
            if !misses {
                found = Some(mid);
            }
            Ok(misses)
        })?;
        found
            .map(|d| Ok((d, self.encode_surface(&detailed.at(d)?.surface, None)?)))
            .transpose()
    }

    /// The file of `fitted` at step `q` with the tightest error bound whose correction
    /// layer fits in `budget`, if any bound below the plain file's error does.
    fn tightest_bound(&self, fitted: &Self::Fit, q: f64, budget: usize) -> Result<Option<Encoded>> {
        self.tightest_bound_of(&self.surface(fitted, q)?, budget)
    }

    /// [`Self::tightest_bound`] of a surface: the bound bisected between 0 and the plain
    /// file's error (whole units on integer rasters), each step taken on the layer's size
    /// as [`Guide`] predicts it from the bounds coded so far, and the bound the
    /// prediction settles on coded to check it (of the bounds between two coded ones, the
    /// prediction picks which to code next). With sizes that fall as the bound grows, the
    /// same bound as bisecting on coded sizes alone, from about a third of the codings.
    fn tightest_bound_of(&self, surface: &Self::Surface, budget: usize) -> Result<Option<Encoded>> {
        let integer = self.sample_type().is_integer();
        let top = self.encode_surface(surface, None)?;
        if top.bytes.len() > budget {
            return Ok(None);
        }
        let rate = self.rate(surface)?;
        let mut guide = Guide::default();
        let plain = top.bytes.len();
        // Coded: `hi` fits or is the plain file's error; `lo` does not fit (or is 0 untried).
        let mut coded = Bracket::new(top.stats().max_abs, integer);
        let mut found = None;
        // The estimates made (bounds recur between rounds).
        let mut estimates: Vec<(f64, Option<f64>)> = Vec::new();
        let mut estimate = |b: f64| -> Result<Option<f64>> {
            if let Some(&(_, bits)) = estimates.iter().find(|e| e.0 == b) {
                return Ok(bits);
            }
            let bits = self.layer_bits(&rate, b)?;
            estimates.push((b, bits));
            Ok(bits)
        };
        for _ in 0..14 {
            if coded.mid().is_none() {
                break;
            }
            let mut p = coded;
            for _ in 0..14 {
                let Some(m) = p.mid() else { break };
                let fits =
                    estimate(m)?.is_some_and(|bits| guide.predict(m, plain, bits) <= budget as f64);
                p.narrow(m, fits);
            }
            // The nearer side of the predicted threshold that is not coded yet.
            let pick = if p.hi < coded.hi { p.hi } else { p.lo };
            let fits = match self.encode_surface(surface, Some(pick)) {
                Ok(c) => {
                    if let Some(bits) = estimate(pick)? {
                        guide.add(pick, c.bytes.len(), plain, bits);
                    }
                    let fits = c.bytes.len() <= budget;
                    if fits {
                        found = Some(c);
                    }
                    fits
                }
                // A bound the raster's type cannot hold: tighter ones cannot either.
                Err(Error::InvalidConfig(_)) => false,
                Err(err) => return Err(err),
            };
            coded.narrow(pick, fits);
        }
        Ok(found)
    }

    /// The file of `fitted` with the smallest value step that fits in `budget` (steps
    /// bisected on a log scale), or `None` when even the coarsest tried does not.
    fn finest_step_within(
        &self,
        fitted: &Self::Fit,
        e: Option<f64>,
        budget: usize,
        smallest: &mut usize,
    ) -> Result<Option<(Encoded, f64)>> {
        // Without a layer the size needs no surface: the bisection writes the lattice
        // alone and the step it keeps is encoded (and measured) once.
        let size = |q: f64| -> Result<usize> {
            let bytes = match e {
                None => self.plain_size(fitted, q),
                Some(_) => self.encode(fitted, q, e).map(|c| c.bytes.len()),
            };
            match bytes {
                // A step too fine for the values' magnitude (or a bound the raster's
                // type cannot hold): no file of any size.
                Err(Error::InvalidConfig(_)) => Ok(usize::MAX),
                b => b,
            }
        };
        let base = default_step(self, fitted) / 2.0;
        // `hi` fits (when `found`), `lo` does not.
        let (lo, hi) = (base / 64.0, base * 64.0);
        let top = size(hi)?;
        *smallest = (*smallest).min(top);
        if top > budget {
            return Ok(None);
        }
        // Steps aimed at the budget first answer most of the bisection's questions (as
        // in [`Self::finest_detail_within`]): the same step from fewer sizes.
        let mut sizes = Sizes::default();
        sizes.seen.push((hi, top));
        let mut size = size;
        sizes.aim(base, (lo, hi), budget, &mut size)?;
        sizes.settle((lo, hi), (12, 1.03), budget, &mut size)?;
        let (_, hi) = bisect_log((lo, hi), 12, 1.03, |mid| {
            sizes.misses(mid, budget, &mut size)
        })?;
        Ok(Some((self.encode(fitted, hi, e)?, hi)))
    }
}

impl<C: Candidates> Search for C {}

/// The bracket of a bisection of an error bound: `hi` fits (or is the top, untried), `lo`
/// does not (or is 0, untried); whole bounds on integer rasters, else until the bracket
/// is under a thousandth of `hi`.
#[derive(Clone, Copy)]
struct Bracket {
    lo: f64,
    hi: f64,
    lo_tried: bool,
    integer: bool,
}

impl Bracket {
    fn new(hi: f64, integer: bool) -> Self {
        Self {
            lo: 0.0,
            hi,
            lo_tried: false,
            integer,
        }
    }

    /// The next bound to try, `None` once the bracket is closed.
    fn mid(&self) -> Option<f64> {
        let (lo, hi) = (self.lo, self.hi);
        if !self.integer && hi - lo < 1e-3 * hi {
            return None;
        }
        let mid = if self.integer {
            ((lo + hi) / 2.0).floor()
        } else {
            (lo + hi) / 2.0
        };
        let closed = mid >= hi || (self.lo_tried && mid <= lo) || (self.integer && hi - lo < 1.0);
        (!closed).then_some(mid)
    }

    /// Narrows the bracket with `mid`, which fits or does not.
    fn narrow(&mut self, mid: f64, fits: bool) {
        if fits {
            self.hi = mid;
        } else {
            (self.lo, self.lo_tried) = (mid, true);
        }
    }
}

/// The coded bytes of a correction layer for each byte of its estimate, before any is
/// coded: 0.65 to 0.86 on the candidates of a 400x400 tile under `--bytes 2750` and of the
/// LIDAR DEM within 0.5 m.
const PRIOR: f64 = 0.75;

/// A surface with what the guided searches ask of it: its size without a correction
/// layer and its layer's rate.
pub(crate) struct Probed<S, R> {
    surface: S,
    plain: usize,
    rate: R,
}

/// A probed surface of `C`, shared.
type Shared<C> = std::sync::Arc<Probed<<C as Candidates>::Surface, <C as Candidates>::Rate>>;

/// Bytes of detailed surfaces (and their rates) that one [`Detailing`] keeps.
const DETAILING_KEEPS: usize = 16 << 20;

/// The detail layers of one surface at the base steps asked, each made once while the
/// ones made fit in [`DETAILING_KEEPS`], the least recently used given up first (the
/// walks of [`Search::detail_candidates`] probe many of the same steps, the first step of
/// each walk most: `tiles400/hill2.tif` under 2,750 bytes makes 18 over its two detail
/// spacings, 22 when the oldest was given up first).
pub(crate) struct Detailing<'a, C: Candidates> {
    job: &'a C,
    base: &'a C::Surface,
    /// (step's bits, the probed surface), the most recently used last.
    kept: std::sync::Mutex<Vec<(u64, Shared<C>)>>,
    /// How many of them fit in [`DETAILING_KEEPS`].
    room: usize,
}

impl<'a, C: Candidates> Detailing<'a, C> {
    fn new(job: &'a C, base: &'a C::Surface) -> Self {
        let (rows, cols) = job.shape();
        // A surface and its residuals: two `f64` a cell.
        let room = DETAILING_KEEPS / (16 * (rows * cols).max(1));
        Self {
            job,
            base,
            kept: std::sync::Mutex::new(Vec::new()),
            room,
        }
    }

    /// The base surface with a detail layer of step `d`, probed.
    fn at(&self, d: f64) -> Result<Shared<C>> {
        let d = stored(d);
        let key = d.to_bits();
        let lock = || {
            self.kept
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
        };
        {
            // Least recently used out first: a hit goes to the back.
            let mut kept = lock();
            if let Some(i) = kept.iter().position(|k| k.0 == key) {
                let hit = kept.remove(i);
                let p = hit.1.clone();
                kept.push(hit);
                return Ok(p);
            }
        }
        let s = self.job.detailed(self.base, d)?;
        let p = std::sync::Arc::new(Probed {
            plain: self.job.plain_size_of(&s)?,
            rate: self.job.rate(&s)?,
            surface: s,
        });
        if self.room > 0 {
            let mut kept = lock();
            if kept.len() >= self.room {
                kept.remove(0);
            }
            kept.push((key, p.clone()));
        }
        Ok(p)
    }
}

/// A candidate's size predicted from the estimated bits of its correction layer: of the
/// coded candidates of one search, the nearest in the searched parameter (on a log scale)
/// scales the bytes its layer added to its file without one by the ratio of the
/// estimates, and that is added to the candidate's own file without a layer.
#[derive(Default)]
pub(crate) struct Guide {
    /// (parameter, bytes, bytes without the layer, estimated bits of the layer).
    coded: Vec<(f64, usize, usize, f64)>,
}

impl Guide {
    fn is_empty(&self) -> bool {
        self.coded.is_empty()
    }

    /// Records the candidate at `x` of `bytes`, `plain` without its layer, the layer
    /// estimated at `bits`.
    fn add(&mut self, x: f64, bytes: usize, plain: usize, bits: f64) {
        self.coded.push((x, bytes, plain, bits));
    }

    /// The predicted bytes of the candidate at `x` of `plain` bytes without its layer,
    /// the layer estimated at `bits`.
    fn predict(&self, x: f64, plain: usize, bits: f64) -> f64 {
        let far = |p: &(f64, usize, usize, f64)| (p.0.max(1e-300) / x.max(1e-300)).ln().abs();
        let Some(&(_, bytes, base, b)) = self.coded.iter().min_by(|p, q| far(p).total_cmp(&far(q)))
        else {
            return plain as f64 + PRIOR * bits / 8.0;
        };
        let added = bytes.saturating_sub(base) as f64;
        if b > 0.0 {
            plain as f64 + added * bits / b
        } else {
            (plain + bytes.saturating_sub(base)) as f64
        }
    }
}

/// Sizes of candidates at the steps written so far, for bisections of the finest step
/// within a budget. Sizes fall as the step grows, so a step coarser than one that fits
/// fits too, and one finer than one that misses misses: a few steps aimed at the budget
/// first ([`Sizes::aim`]) answer most of a bisection's questions without writing, and it
/// settles on the same step from about half the sizes.
#[derive(Default)]
struct Sizes {
    /// (step, bytes).
    seen: Vec<(f64, usize)>,
}

impl Sizes {
    /// Whether step `d` misses `budget`: from the sizes seen where they settle it, else
    /// `size(d)` written (and kept).
    fn misses(
        &mut self,
        d: f64,
        budget: usize,
        size: &mut impl FnMut(f64) -> Result<usize>,
    ) -> Result<bool> {
        if let Some(known) = self.settled(d, budget) {
            return Ok(known);
        }
        let n = size(d)?;
        self.seen.push((d, n));
        Ok(n > budget)
    }

    /// Whether step `d` misses `budget`, when the sizes seen settle it.
    fn settled(&self, d: f64, budget: usize) -> Option<bool> {
        if self.seen.iter().any(|&(x, n)| n <= budget && x <= d) {
            return Some(false);
        }
        if self.seen.iter().any(|&(x, n)| n > budget && x >= d) {
            return Some(true);
        }
        None
    }

    /// Whether step `d` misses `budget` as the sizes seen predict it: their log sizes
    /// interpolated over the log steps (the nearest two extrapolated past them).
    fn predicted(&self, d: f64, budget: usize) -> bool {
        let mut pts: Vec<(f64, f64)> = self
            .seen
            .iter()
            .map(|&(x, n)| (x.ln(), (n as f64).max(1.0).ln()))
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts.dedup_by(|a, b| a.0 == b.0);
        let x = d.ln();
        let y = match pts.len() {
            0 => return false,
            1 => pts[0].1 - (x - pts[0].0),
            n => {
                let i = pts.partition_point(|p| p.0 < x).clamp(1, n - 1);
                let ((x0, y0), (x1, y1)) = (pts[i - 1], pts[i]);
                y0 + (y1 - y0) * (x - x0) / (x1 - x0)
            }
        };
        y > (budget as f64).ln()
    }

    /// Sizes the bisection [`bisect_log`] of `(lo, hi)` (`rounds`, `ratio`) would ask
    /// for, written ahead: the bisection is followed on the sizes [`Self::predicted`]
    /// where those seen do not settle a step, and the last step so followed is written,
    /// until the sizes seen settle the whole way (at most six rounds). Each step written
    /// is nearer the threshold than those before it on its side, so the last few settle
    /// every question the bisection asks. The bisection itself answers as before (this
    /// only chooses which sizes are written first): it settles on the same step.
    fn settle(
        &mut self,
        (lo, hi): (f64, f64),
        (rounds, ratio): (usize, f64),
        budget: usize,
        size: &mut impl FnMut(f64) -> Result<usize>,
    ) -> Result<()> {
        for _ in 0..6 {
            let mut open = None;
            bisect_log((lo, hi), rounds, ratio, |mid| {
                Ok(match self.settled(mid, budget) {
                    Some(misses) => misses,
                    None => {
                        open = Some(mid);
                        self.predicted(mid, budget)
                    }
                })
            })?;
            let Some(d) = open else { break };
            let n = size(d)?;
            self.seen.push((d, n));
        }
        Ok(())
    }

    /// Up to three steps aimed at `budget` within `(lo, hi)`, from `x`, then by the secant
    /// of the log sizes over the log steps, each written.
    fn aim(
        &mut self,
        mut x: f64,
        (lo, hi): (f64, f64),
        budget: usize,
        size: &mut impl FnMut(f64) -> Result<usize>,
    ) -> Result<()> {
        let target = (budget as f64).ln();
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..3 {
            let n = size(x)?;
            self.seen.push((x, n));
            let y = (n as f64).max(1.0).ln();
            let slope = match prev {
                Some((px, py)) if (x - px).abs() > 0.0 && (py - y).abs() > 1e-9 => {
                    (y - py) / (x.ln() - px.ln())
                }
                _ => -1.0,
            };
            prev = Some((x, y));
            let next = (x.ln() + (target - y) / slope.min(-0.05))
                .exp()
                .clamp(lo, hi);
            if (next / x).ln().abs() < 0.005 {
                break;
            }
            x = next;
        }
        Ok(())
    }
}

/// Bisects `(lo, hi)` on a log scale for at most `rounds` rounds or until `hi/lo` falls
/// under `ratio`: each round `above(mid)` says whether the answer lies above the
/// geometric mean `mid` (then `lo` moves up to it, else `hi` down).
fn bisect_log(
    (mut lo, mut hi): (f64, f64),
    rounds: usize,
    ratio: f64,
    mut above: impl FnMut(f64) -> Result<bool>,
) -> Result<(f64, f64)> {
    for _ in 0..rounds {
        let mid = (lo * hi).sqrt();
        if above(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi / lo < ratio {
            break;
        }
    }
    Ok((lo, hi))
}

/// The finest value step the step walks go to: half a unit on integer rasters.
fn step_floor<C: Candidates>(c: &C) -> f64 {
    if c.sample_type().is_integer() {
        0.5
    } else {
        1e-4
    }
}

/// The longer side of the grid.
fn side<C: Candidates>(c: &C) -> usize {
    let (r, k) = c.shape();
    r.max(k)
}

#[cfg(test)]
mod tests {
    use super::{
        bisect_log, rms_slack, Bracket, Candidates, Encoded, Frontier, Job, Output, Rule, Search,
        Sizes, RMS_SLACK, RMS_SLACK_HIGH,
    };
    use crate::error::Error;
    use crate::grid::Grid;
    use crate::meta::{RasterMeta, SampleType};
    use crate::metrics::StatsAccumulator;

    /// The tightest bound that fits, bisected on coded sizes alone (the search before
    /// its guide): the reference the guided search must meet.
    fn bisected<C: Candidates>(job: &C, surface: &C::Surface, budget: usize) -> Option<Encoded> {
        let top = job.encode_surface(surface, None).unwrap();
        if top.bytes.len() > budget {
            return None;
        }
        let mut b = Bracket::new(top.stats().max_abs, job.sample_type().is_integer());
        let mut found = None;
        for _ in 0..14 {
            let Some(mid) = b.mid() else { break };
            let fits = match job.encode_surface(surface, Some(mid)) {
                Ok(c) if c.bytes.len() <= budget => {
                    found = Some(c);
                    true
                }
                Ok(_) | Err(Error::InvalidConfig(_)) => false,
                Err(e) => panic!("{e}"),
            };
            b.narrow(mid, fits);
        }
        found
    }

    #[test]
    fn the_slack_grows_with_the_rate_between_its_ends() {
        // A 400x400 tile: 1,500 bytes is 0.075 bits a cell, 20,000 bytes 1 bit.
        let cells = 160_000;
        assert_eq!(rms_slack(1_500, cells), RMS_SLACK);
        assert_eq!(rms_slack(3_000, cells), RMS_SLACK);
        assert!((rms_slack(20_000, cells) - RMS_SLACK_HIGH).abs() < 1e-12);
        assert_eq!(rms_slack(200_000, cells), RMS_SLACK_HIGH);
        let mut last = 0.0;
        for budget in (1_000..30_000).step_by(500) {
            let s = rms_slack(budget, cells);
            assert!(
                s >= last && (RMS_SLACK..=RMS_SLACK_HIGH).contains(&s),
                "{budget}: {s}"
            );
            last = s;
        }
        let mid = rms_slack(11_500, cells);
        assert!(
            mid > RMS_SLACK + 0.01 && mid < RMS_SLACK_HIGH - 0.01,
            "{mid}"
        );
        // No valid cell: the high end, not a division by zero.
        assert_eq!(rms_slack(100, 0), RMS_SLACK_HIGH);
    }

    #[test]
    fn integer_errors_are_the_layers_own_under_either_rule() {
        // The histogram shortcut gives each bound's error as the layer itself does (away
        // from rounding ties, which the offsets' irrational-looking step avoids).
        let g = crate::synthetic::fractal_terrain(40, 50, 300.0, 5);
        let t = Grid::new(40, 50, g.values().iter().map(|v| v.round()).collect()).unwrap();
        let z: Vec<f64> = g
            .values()
            .iter()
            .enumerate()
            .map(|(i, v)| v + ((i * 7919) % 61) as f64 * 0.3719 - 11.0)
            .collect();
        let bounds = [None, Some(0.0), Some(1.0), Some(3.0), Some(7.5), Some(20.0)];
        for rule in [Rule::Nearest, Rule::Least] {
            let quick = super::integer_errors(&t, &z, SampleType::I16, &bounds, rule);
            for (b, q) in bounds.iter().zip(quick) {
                let (_, acc) =
                    crate::correction::bounded_surface(&t, &z, SampleType::I16, *b, rule).unwrap();
                let (a, q) = (acc.finish(), q.unwrap().finish());
                assert_eq!(a.max_abs, q.max_abs, "{rule:?} within {b:?}: {a:?} {q:?}");
                assert!(
                    (a.rms - q.rms).abs() <= 1e-12 * a.rms.max(1.0),
                    "{rule:?} within {b:?}: {a:?} {q:?}"
                );
            }
        }
    }
    #[test]
    fn the_guided_bound_is_the_bisected_one() {
        for (sample_type, seed) in [(SampleType::I16, 3), (SampleType::F32, 5)] {
            let g = crate::synthetic::fractal_terrain(120, 110, 400.0, seed);
            let g = Grid::new(
                120,
                110,
                g.values()
                    .iter()
                    .map(|&v| sample_type.represent(v))
                    .collect(),
            )
            .unwrap();
            let meta = RasterMeta::new(sample_type);
            let job = Job {
                grid: &g,
                sample_type,
                r: 0.01,
                out: Output::File {
                    meta: &meta,
                    mask: None,
                },
                rule: Rule::Nearest,
                curvature: None,
            };
            let fitted = job.fit(7, None).unwrap();
            let surface = job.surface(&fitted, 2.0).unwrap();
            let plain = job.encode_surface(&surface, None).unwrap().bytes.len();
            let mut tried = 0;
            for extra in [40, 150, 400, 900, 2000, 5000] {
                let budget = plain + extra;
                let want = bisected(&job, &surface, budget);
                let got = job.tightest_bound_of(&surface, budget).unwrap();
                let fig =
                    |c: &Option<Encoded>| c.as_ref().map(|c| (c.bytes.len(), c.stats().max_abs));
                match (sample_type.is_integer(), fig(&want), fig(&got)) {
                    (true, w, g) => assert_eq!(w, g, "{sample_type:?} within {budget} bytes"),
                    // On floats each settles within a thousandth of a threshold, and sizes
                    // a few bytes apart need not fall with every step of the bound: the
                    // guided error no more than 1% above the bisected one.
                    (false, Some((wb, wm)), Some((gb, gm))) => {
                        assert!(gb <= budget && wb <= budget);
                        assert!(
                            gm <= 1.01 * wm,
                            "{sample_type:?} within {budget}: max {gm} against {wm}"
                        );
                    }
                    (false, w, g) => {
                        assert_eq!(w.is_some(), g.is_some(), "{sample_type:?} within {budget}")
                    }
                }
                tried += usize::from(want.is_some());
            }
            assert!(
                tried >= 3,
                "{sample_type:?}: only {tried} budgets reach a layer"
            );
        }
    }

    /// A candidate of `n` bytes whose errors are `errs` (one cell each).
    fn cand(n: usize, errs: &[f64]) -> Encoded {
        let mut acc = StatsAccumulator::default();
        for &e in errs {
            acc.add(0.0, e);
        }
        Encoded {
            bytes: vec![0; n],
            kind: 0,
            nodes: 0,
            acc,
        }
    }

    #[test]
    fn sizes_written_ahead_settle_the_same_bisection_from_fewer() {
        // Sizes falling with the step, as coded sizes do: smooth, stepped (whole bytes
        // and plateaus) and with a kink; budgets across the range and at its ends.
        let shapes: [&dyn Fn(f64) -> usize; 3] = [
            &|d: f64| (40_000.0 / d.powf(0.9)) as usize,
            &|d: f64| ((9_000.0 / d.sqrt()) as usize / 7) * 7,
            &|d: f64| {
                if d < 30.0 {
                    (60_000.0 / d) as usize
                } else {
                    (2_500.0 - 10.0 * d).max(1.0) as usize
                }
            },
        ];
        for (si, shape) in shapes.iter().enumerate() {
            for budget in [120, 900, 1_500, 2_750, 5_000, 20_000, 60_000] {
                let (lo, hi) = (0.05f64, 800.0f64);
                // The bisection alone, every question written.
                let mut plain_calls = 0;
                let plain = bisect_log((lo, hi), 14, 1.02, |mid| {
                    plain_calls += 1;
                    Ok(shape(mid) > budget)
                })
                .unwrap();
                // Aimed and written ahead, then the same bisection on what was written.
                let calls = std::cell::Cell::new(0);
                let mut size = |d: f64| -> crate::error::Result<usize> {
                    calls.set(calls.get() + 1);
                    Ok(shape(d))
                };
                let mut sizes = Sizes::default();
                sizes
                    .aim((lo * hi).sqrt(), (lo, hi), budget, &mut size)
                    .unwrap();
                sizes
                    .settle((lo, hi), (14, 1.02), budget, &mut size)
                    .unwrap();
                let ahead = calls.get();
                let guided = bisect_log((lo, hi), 14, 1.02, |mid| {
                    sizes.misses(mid, budget, &mut size)
                })
                .unwrap();
                assert_eq!(guided, plain, "shape {si}, budget {budget}");
                let calls = calls.get();
                assert!(
                    calls <= plain_calls,
                    "shape {si}, budget {budget}: {calls} sizes, {plain_calls} bisecting"
                );
                if si == 0 && budget < 60_000 {
                    // On a smooth curve, written ahead saves sizes.
                    assert!(
                        calls < plain_calls,
                        "budget {budget}: {calls} / {plain_calls}"
                    );
                }
                // What was written ahead settled the bisection, or nearly.
                assert!(
                    calls - ahead <= 1,
                    "shape {si}, budget {budget}: {calls} after {ahead}"
                );
            }
        }
    }

    #[test]
    fn frontier_keeps_only_undominated_candidates() {
        let mut f = Frontier::default();
        f.offer(cand(1, &[3.0, 3.0])); // RMS 3, max 3
        f.offer(cand(2, &[1.0, 5.0])); // RMS 3.6, max 5: dominated
        f.offer(cand(3, &[2.0, 4.0])); // RMS 3.16, max 4: dominated
        f.offer(cand(4, &[1.0, 2.0])); // RMS 1.58, max 2: dominates the first
        f.offer(cand(5, &[1.0, 2.0])); // equal to the kept one: the first stays
        let sizes: Vec<usize> = f.kept.iter().map(|k| k.bytes.len()).collect();
        assert_eq!(sizes, vec![4]);
    }

    #[test]
    fn pick_balances_rms_and_max_within_the_slack() {
        let with_max = |base: f64, last: f64| {
            let mut v = vec![base; 9];
            v.push(last);
            v
        };
        let offer = |f: &mut Frontier| {
            f.offer(cand(1, &with_max(1.0, 20.0))); // RMS 6.40, max 20: RMS·max 128
            f.offer(cand(2, &with_max(7.0, 9.0))); // RMS 7.22, max 9: 65
            f.offer(cand(3, &[7.6; 10])); // RMS 7.6, max 7.6: 58, but 19% above 6.40
            f.offer(cand(4, &with_max(2.0, 21.0))); // RMS 6.90, max 21: dominated by 1
        };
        let mut f = Frontier::default();
        offer(&mut f);
        assert_eq!(f.kept.len(), 3);
        assert_eq!(f.pick(0.15).map(|c| c.bytes.len()), Some(2));
        let mut f = Frontier::default();
        offer(&mut f);
        assert_eq!(f.pick(0.0).map(|c| c.bytes.len()), Some(1));
        let mut f = Frontier::default();
        offer(&mut f);
        assert_eq!(f.pick(0.5).map(|c| c.bytes.len()), Some(3));
        assert!(Frontier::default().pick(0.15).is_none());
    }
}
