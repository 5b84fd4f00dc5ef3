//! The lattice method's searches: over the spacing, the value step, the detail and
//! correction layers, for the smallest file within an error bound, the smallest error
//! within a byte budget or the smallest file within an RMS target.
//!
//! Every candidate is complete and its error is measured as decompression will write it
//! (the surface the decoder solves, corrections added, rounded to the raster's type), so
//! the search compares what users get. The searches run on any
//! [`Candidates`](super::job::Candidates).

use super::effort::Breadth;
use super::estimates::{bisect_log, side, step_floor, Bracket, Detailing, Guide, Probed, Sizes};
use super::job::{default_step, detail_base_step, stored, Candidates, Encoded};
use crate::config::LatticeParams;
use crate::error::{Error, Result};
use rayon::prelude::*;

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
pub(crate) struct Best {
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
    /// Bytes of the caller's budget kept for the metadata added after the search (not in
    /// `budget`; errors name the caller's).
    pub reserved: usize,
    /// An RMS error of at most this, in the smallest file.
    pub rms: Option<f64>,
    /// The searches within a bound alone (the effort level's).
    pub breadth: Breadth,
}

/// Spacings of the lattices under a detail layer tried under a byte budget and an RMS
/// target (within a bound alone, the effort level's: [`Breadth`]).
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

/// Spacings tried by the searches, finest first.
const SPACINGS: [usize; 12] = [3, 5, 7, 9, 11, 13, 15, 19, 23, 27, 33, 41];

/// A spacing the byte search tried: its fit, the file of the finest value step that fits
/// the budget (and that step), and the smallest size tried.
type Tried<F> = (F, Option<(Encoded, f64)>, usize);

/// The searches, on one piece or a tiled grid.
pub(crate) trait Search: Candidates + Sized {
    /// The file `params` and `goal` ask for.
    fn run(&self, params: &LatticeParams, goal: &Goal) -> Result<Encoded> {
        let e = goal.bound;
        if let Some(budget) = goal.budget {
            return self.within_bytes(params, e, budget, goal.reserved);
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
            (None, Some(e)) => self.within_bound(params, e, &goal.breadth),
        }
    }

    /// The smallest file within `e` over the candidates `breadth` asks for (the spacing
    /// and the value steps searched, [`LatticeParams::value_step`] when given).
    fn within_bound(&self, params: &LatticeParams, e: f64, breadth: &Breadth) -> Result<Encoded> {
        let mut best = Best::default();
        // Plain lattices first (the order of offers settles ties).
        let plain = breadth.plain || params.value_step.is_some();
        if plain {
            self.plain_within(params, e, &mut best)?;
        }
        // The detail surfaces the neighbours' prediction goes on.
        let mut predicted_on: Vec<(usize, f64, Self::Surface)> = Vec::new();
        // Coarse lattices under a detail layer (when no step is given): for each
        // of the breadth's spacings, the smallest file over base steps walked from
        // `e` by factors of 1.25 (a bound of 0 leaves nothing to a detail layer).
        if params.value_step.is_none() && e > 0.0 {
            // The spacings' walks are independent: on the pool, offered in order.
            let spacings: Vec<usize> = breadth
                .detail_spacings
                .iter()
                .copied()
                .filter(|&s| s <= side(self))
                .collect();
            let found: Vec<Result<(Encoded, f64, Self::Surface)>> = spacings
                .par_iter()
                .map(|&s| {
                    let fitted = if breadth.detail_full_fit {
                        self.fit(s, Some(e))?
                    } else {
                        self.quick_fit(s)?
                    };
                    let surface = self.surface(&fitted, detail_base_step(self, &fitted))?;
                    let (d, c) = if breadth.detail_coded {
                        crate::correction::walk_smallest_from(
                            e,
                            1.25,
                            breadth.detail_steps,
                            DETAIL_ENTRY,
                            0.0,
                            |d| self.encode_surface(&self.detailed(&surface, stored(d))?, Some(e)),
                            |c| c.bytes.len(),
                        )?
                    } else {
                        // The walk's entry made as the coded walk makes it.
                        let entry = (0..DETAIL_ENTRY).fold(e, |x, _| x * 1.25);
                        self.guided_smallest(e, entry, breadth.guided_factor, |d| {
                            self.detailed(&surface, stored(d))
                        })?
                    };
                    Ok((c, d, surface))
                })
                .collect();
            // The smallest walk's surface (the walk's step) under a predicted layer
            // instead: smaller wherever the layer is dense (GEBCO within 50 m:
            // 376,357 bytes without, 373,951 with; on every surface of the walks
            // 372,441, in 1.5 times the time; on the smaller walk's alone, the
            // same as on both walks' on the shared DEMs).
            // (With `predicted_each`, every walk's smallest surface.)
            // (Kept only when the breadth puts that layer on them.)
            for f in found {
                let (c, d, surface) = f?;
                let n = c.bytes.len();
                let kept = breadth.predicted_each || predicted_on.first().is_none_or(|w| n < w.0);
                if breadth.predicted_on && kept {
                    if !breadth.predicted_each {
                        predicted_on.clear();
                    }
                    predicted_on.push((n, d, surface));
                }
                best.offer(n as f64, c);
            }
        }
        // The neighbours' prediction over the coarsest lattice (when no step is
        // given): smaller where the piece is rough at the bound's scale. Its size is
        // weighed against the best file before the predicted layers on the detail
        // surfaces, so the two run at once (a pure layer is skipped only when its
        // order-0 bound is far past that file: `PURE_SKIP`).
        let beat = best.best.as_ref().map(|b| b.bytes.len());
        // (Where the best file so far spends fewer bits a valid cell than the breadth's
        // threshold, not tried: a layer that carries all the terrain is then larger.)
        let dense = beat
            .is_none_or(|b| b as f64 * 8.0 >= breadth.coarsest_bits * self.valid_count() as f64);
        let coarsest = params.value_step.is_none() && breadth.predicted_coarsest && dense;
        let (on, coarse) = rayon::join(
            || -> Result<Vec<Encoded>> {
                let mut out = Vec::new();
                for (_, d, surface) in &predicted_on {
                    out.extend(self.predicted_on(&self.detailed(surface, stored(*d))?, e)?);
                }
                Ok(out)
            },
            || match coarsest {
                true => self.predicted_files(e, beat),
                false => Ok(Vec::new()),
            },
        );
        for c in on?.into_iter().chain(coarse?) {
            best.offer(c.bytes.len() as f64, c);
        }
        // A piece too small for the detail layers' lattices, without plain lattices in
        // the breadth: the plain lattices after all.
        if best.best.is_none() && !plain {
            self.plain_within(params, e, &mut best)?;
        }
        best.best
            .ok_or_else(|| Error::config("no lattice fits the grid"))
    }

    /// Offers to `best` the plain lattices' files within `e`: the spacings ranked on
    /// quick fits, the two best fitted in full.
    fn plain_within(&self, params: &LatticeParams, e: f64, best: &mut Best) -> Result<()> {
        // The spacings are ranked with quick fits (no refills of the overhang and
        // the voids, no Huber rounds: on `N44W072.hgt` within 20 m 5.6 s instead
        // of 10.2 on one thread) on the sizes [`Self::predicted_step`] predicts
        // (none coded: the same files on the shared DEMs, 10-20% faster than
        // ranking on coded ones); the full fits are made for the two best (the
        // best alone: the LIDAR DEM within 0.5 m 1,093 bytes instead of 1,073)
        // and the best quick fit coded too, and the smallest file is kept.
        // The file of `fitted` within `e` walking the step from `start`, and that step.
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
        for c in files {
            let (_, c) = c?;
            best.offer(c.bytes.len() as f64, c);
        }
        Ok(())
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
        self.guided_smallest(e, start.max(step_floor(self)), 1.25, |q| {
            self.surface(fitted, q)
        })
    }

    /// The smallest candidate within `e` along a walk from `start` by factors of `factor`
    /// (as [`crate::correction::walk_smallest`]) over the surfaces `surface(x)`, the walk taken
    /// on sizes [`Guide`] predicts from the first candidate, coded, and only the one it
    /// settles on coded: the smaller of the two, and its `x`.
    fn guided_smallest(
        &self,
        e: f64,
        start: f64,
        factor: f64,
        surface: impl Fn(f64) -> Result<Self::Surface>,
    ) -> Result<(f64, Encoded)> {
        let mut guide = Guide::default();
        let first = self.coded(&mut guide, start, &self.probed(surface(start)?)?, e)?;
        // The walk keeps the smallest's surface (to code it without making it again).
        let (x, (_, kept)) = crate::correction::walk_smallest(
            start,
            factor,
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
        reserved: usize,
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
                "no file fits in {} bytes{}: the smallest tried takes {}",
                budget + reserved,
                e.map_or(String::new(), |e| format!(" within error {e}")),
                smallest + reserved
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

#[cfg(test)]
mod tests {
    use super::{
        bisect_log, rms_slack, Bracket, Candidates, Encoded, Frontier, Search, Sizes, RMS_SLACK,
        RMS_SLACK_HIGH,
    };
    use crate::correction::Rule;
    use crate::error::Error;
    use crate::grid::Grid;
    use crate::lattice::job::{Job, Output};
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
            let quick = crate::lattice::job::integer_errors(&t, &z, SampleType::I16, &bounds, rule);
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
