//! One candidate file of the lattice method: a spacing and a value step fitted,
//! quantised and written (one piece or one tile), its detail and correction layers, its
//! error measured as decompression will write it. The searches ([`super::search`]) run
//! on any [`Candidates`]: one piece ([`Job`]) or a tiled grid whose tiles share the
//! spacing and the step ([`Tiled`](super::tiled::Tiled)).

use super::{fit_robust, fit_with, quantise, refilled, surface, Fitted, FILL_ROUNDS};
use crate::codec::corrections::{Model, Prediction};
use crate::codec::detail::Transform;
use crate::codec::directory::{self, TilePayload};
use crate::codec::lattice::LatticeValues;
use crate::codec::{self, Content};
use crate::correction::{bounded_surface, predicted_layer, LayerRate, Rule};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::{ErrorStats, StatsAccumulator};
use std::sync::OnceLock;

/// Rounds of the Huber fit under an error bound: within 20 m the GEBCO DEM takes
/// 774,321 bytes with the plain fit, 768,633 with 4 rounds, 767,757 with 8 (clipping at
/// `E/4` or `E`: 769,145 and 770,553 with 8); `N44W072.hgt` within 5 m 1.7% smaller, a
/// 400x400 tile within 5 m 0.9%, the LIDAR DEM within 0.1 m 0.6% larger.
pub(crate) const HUBER_ROUNDS: usize = 4;

/// A layer predicted over one node is coded only when its order-0 entropy is at most this
/// many times the smallest file found: its coded size came to 0.70 to 0.95 of that
/// entropy on the shared DEMs' tiles, so one past 1.6 times is larger than the file
/// found (`N44W072.hgt` within 20 m: none of its four coded, 0.5 s less).
pub(super) const PURE_SKIP: f64 = 1.6;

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
pub(super) fn integer_errors(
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
pub(super) fn default_step<C: Candidates>(job: &C, fit: &C::Fit) -> f64 {
    let floor = crate::meta::finest_step(job.sample_type(), job.largest());
    (2.0 * job.fit_error(fit).finish().rms).max(floor)
}

/// [`default_step`] under a detail layer, as the file stores it ([`stored`]).
pub(super) fn detail_base_step<C: Candidates>(job: &C, fit: &C::Fit) -> f64 {
    stored(default_step(job, fit))
}

/// A step the searches try under a detail layer (the lattice's value step, the detail
/// layer's base step), as the file stores it: to 12 significant bits (0.025%), 3 bytes
/// as a step code instead of 8 ([`crate::codec::bytes::short`]; a step given in
/// the parameters is kept as given).
pub(super) fn stored(step: f64) -> f64 {
    crate::codec::bytes::short(step, false)
}
