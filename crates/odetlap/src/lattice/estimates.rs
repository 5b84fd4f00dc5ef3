//! What the lattice method's searches know before they write a candidate: the bracket
//! of an error bound's bisection, size predictions from the correction layer's estimated
//! bits, the sizes written per value step, the detail layers of one surface kept for
//! the walks that probe it again.

use super::job::{stored, Candidates};
use crate::error::Result;

/// The bracket of a bisection of an error bound: `hi` fits (or is the top, untried), `lo`
/// does not (or is 0, untried); whole bounds on integer rasters, else until the bracket
/// is under a thousandth of `hi`.
#[derive(Clone, Copy)]
pub(super) struct Bracket {
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) lo_tried: bool,
    pub(super) integer: bool,
}

impl Bracket {
    pub(super) fn new(hi: f64, integer: bool) -> Self {
        Self {
            lo: 0.0,
            hi,
            lo_tried: false,
            integer,
        }
    }

    /// The next bound to try, `None` once the bracket is closed.
    pub(super) fn mid(&self) -> Option<f64> {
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
    pub(super) fn narrow(&mut self, mid: f64, fits: bool) {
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
pub(super) const PRIOR: f64 = 0.75;

/// A surface with what the guided searches ask of it: its size without a correction
/// layer and its layer's rate.
pub(crate) struct Probed<S, R> {
    pub(super) surface: S,
    pub(super) plain: usize,
    pub(super) rate: R,
}

/// A probed surface of `C`, shared.
pub(super) type Shared<C> =
    std::sync::Arc<Probed<<C as Candidates>::Surface, <C as Candidates>::Rate>>;

/// Bytes of detailed surfaces (and their rates) that one [`Detailing`] keeps.
pub(super) const DETAILING_KEEPS: usize = 16 << 20;

/// The detail layers of one surface at the base steps asked, each made once while the
/// ones made fit in [`DETAILING_KEEPS`], the least recently used given up first (the
/// walks of [`Search::detail_candidates`] probe many of the same steps, the first step of
/// each walk most: `tiles400/hill2.tif` under 2,750 bytes makes 18 over its two detail
/// spacings, 22 when the oldest was given up first).
pub(crate) struct Detailing<'a, C: Candidates> {
    pub(super) job: &'a C,
    pub(super) base: &'a C::Surface,
    /// (step's bits, the probed surface), the most recently used last.
    pub(super) kept: std::sync::Mutex<Vec<(u64, Shared<C>)>>,
    /// How many of them fit in [`DETAILING_KEEPS`].
    pub(super) room: usize,
}

impl<'a, C: Candidates> Detailing<'a, C> {
    pub(super) fn new(job: &'a C, base: &'a C::Surface) -> Self {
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
    pub(super) fn at(&self, d: f64) -> Result<Shared<C>> {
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
    pub(super) fn is_empty(&self) -> bool {
        self.coded.is_empty()
    }

    /// Records the candidate at `x` of `bytes`, `plain` without its layer, the layer
    /// estimated at `bits`.
    pub(super) fn add(&mut self, x: f64, bytes: usize, plain: usize, bits: f64) {
        self.coded.push((x, bytes, plain, bits));
    }

    /// The predicted bytes of the candidate at `x` of `plain` bytes without its layer,
    /// the layer estimated at `bits`.
    pub(super) fn predict(&self, x: f64, plain: usize, bits: f64) -> f64 {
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
pub(super) struct Sizes {
    /// (step, bytes).
    pub(super) seen: Vec<(f64, usize)>,
}

impl Sizes {
    /// Whether step `d` misses `budget`: from the sizes seen where they settle it, else
    /// `size(d)` written (and kept).
    pub(super) fn misses(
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
    pub(super) fn settled(&self, d: f64, budget: usize) -> Option<bool> {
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
    pub(super) fn predicted(&self, d: f64, budget: usize) -> bool {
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
    pub(super) fn settle(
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
    pub(super) fn aim(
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
pub(super) fn bisect_log(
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
pub(super) fn step_floor<C: Candidates>(c: &C) -> f64 {
    if c.sample_type().is_integer() {
        0.5
    } else {
        1e-4
    }
}

/// The longer side of the grid.
pub(super) fn side<C: Candidates>(c: &C) -> usize {
    let (r, k) = c.shape();
    r.max(k)
}
