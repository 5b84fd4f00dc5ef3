//! The correction layer's encoder: the step and the multiple of every cell that bring a
//! surface within an error bound (nearest or least multiples, or offsets predicted from
//! the decoded neighbours), and the searches over the layer's size.

use crate::error::Result;
use crate::grid::Grid;
use crate::meta::SampleType;
use crate::metrics::StatsAccumulator;

/// How a correction layer picks the multiple of a cell that its surface leaves farther
/// than the bound. The decoder adds `multiple · step` either way: the rule and the step
/// are the encoder's choice.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) enum Rule {
    /// The nearest multiple of a step twice the bound: the fewest and smallest multiples,
    /// the smallest layer (what a file within a bound is asked for). A corrected cell
    /// lands anywhere within the bound, often past the grid's value, and stands out of
    /// its neighbours by up to twice the bound: a pit or a bump.
    #[default]
    Nearest,
    /// The smallest multiple of a quarter of [`Rule::Nearest`]'s step ([`LEAST_STEP`])
    /// that brings the cell within the bound: the cell moves
    /// no farther than it must, plus less than that smaller step, and stays on its side
    /// of the grid's value. On the six 400x400 tiles under byte budgets of 1,500 to
    /// 20,000 bytes (30 files, the search otherwise the same) the cells whose discrete
    /// Laplacian exceeds the original's largest ([`crate::terrain::spikes`]) went from
    /// 4,762 in all to 85, the geometric means of the RMS over the best peer's within 1%
    /// of the nearest multiples'. Within a bound the layer takes 3-11% more bytes
    /// (`N44W072.hgt` within 20 m 35,061 -> 36,313, within 5 m 141,933 -> 157,817), so
    /// that goal keeps [`Rule::Nearest`]. A corrected cell beside uncorrected ones still
    /// moves its Laplacian by up to the step: the file's curvature limit
    /// ([`crate::terrain::limit_curvature`]) takes the spikes left down. (Before it, a
    /// step of at most 0.75 of the grid's largest curvature took the 12 spike cells of
    /// the six tiles at 1,500 bytes to none; with the limit the steps need no cap, and
    /// without one the RMS over the best peer's at 1,500 bytes is 0.988 against 0.991.)
    Least,
}

/// [`Rule::Least`]'s step as a fraction of [`Rule::Nearest`]'s (on integer rasters
/// rounded to a whole step, at least 1). On the six tiles' 30 files, spikes
/// at 1/2, 1/4 and 1/10: 1,199, 90 and 39 (a draft whose search still estimated the
/// nearest multiples' errors); with the search's estimates of the rule's own, 1/10
/// against 1/4: 41 against 57 spikes (those left mostly at 1,500 bytes), one more file
/// past the targets.
const LEAST_STEP: f64 = 0.25;

/// The step of the correction layer for error bound `e` on a raster of `sample_type`
/// whose largest magnitude is `max_abs`, under `rule`. For [`Rule::Nearest`]: odd whole
/// steps for integers (rounding then keeps the bound), for floats `2e` less the rounding
/// of the written type (and, for `f64`, less the decoders' [`PORTABLE_MARGIN`], which
/// `f32` rounding dwarfs); [`Rule::Least`]: [`LEAST_STEP`] of it (on integer rasters a
/// whole step, at least 1). A float step is cut to 12 significant bits.
pub(crate) fn correction_step(
    e: f64,
    sample_type: SampleType,
    max_abs: f64,
    rule: Rule,
) -> Result<f64> {
    let nearest = match sample_type {
        SampleType::F32 => 2.0 * (e - 2.0 * max_abs * f32::EPSILON as f64),
        SampleType::F64 => {
            2.0 * (e - 2.0 * max_abs * f64::EPSILON - PORTABLE_MARGIN * (1.0 + max_abs))
        }
        _ => 2.0 * e.floor() + 1.0,
    };
    // On floats, 12 significant bits, rounded down (the bound holds at any smaller step):
    // 3 bytes in a version-12 tile instead of 8 (`codec::bytes::short`).
    let step = match (rule, sample_type.is_integer()) {
        (Rule::Nearest, true) => nearest,
        (Rule::Nearest, false) => crate::codec::bytes::short(nearest, true),
        (Rule::Least, true) => (nearest * LEAST_STEP).round().max(1.0),
        (Rule::Least, false) => crate::codec::bytes::short(nearest * LEAST_STEP, true),
    };
    if step > 0.0 && step.is_finite() {
        Ok(step)
    } else {
        Err(crate::error::Error::config(format!(
            "max_error {e} is below what a {} raster with values up to {max_abs} can hold",
            sample_type.name()
        )))
    }
}

/// How far, relative to `1 +` the raster's largest magnitude, a decoder may compute a
/// lattice surface's value differently from this build and still write every valid cell
/// within the bound: `2^-40`, about `9e-13` (6 nm on a DEM whose largest elevation is
/// 7,000 m). The FFT code paths a CPU may take (AVX with FMA, SSE4.1, NEON, scalar), and
/// other platforms' `cos`, sum in other orders: on the shared DEM corpus the surfaces of
/// the AVX, SSE4.1 and scalar paths differ by at most `9e-16` of that scale (6.4e-12 m on
/// GEBCO, `tests/cli/portable.rs`, which checks the bound on each path), so the margin is
/// a thousand times what was seen. The correction layer takes a multiple for a cell only
/// when every value within the margin of the surface's is written within the bound: only
/// a cell within the margin of a rounding tie (about one in 10^8 on a 7,000 m integer
/// DEM) and at the edge of the window can need another multiple.
pub const PORTABLE_MARGIN: f64 = 1.0 / (1u64 << 40) as f64;

/// The multiples of `step` (picked by `rule`) that bring every valid cell of `surface`
/// within `e` of `grid` once written as `sample_type`, also when the surface is decoded up to
/// [`PORTABLE_MARGIN`] off (the raster's largest magnitude is `largest`), with the error
/// of the corrected surface (gathered as the multiples are found, so the cells are
/// written once), or an error naming a cell that cannot be brought within `e`.
pub(crate) fn corrections(
    grid: &Grid,
    surface: &[f64],
    sample_type: SampleType,
    e: f64,
    step: f64,
    largest: f64,
    rule: Rule,
) -> Result<(Vec<i64>, crate::metrics::StatsAccumulator)> {
    let bound = Bound::of(e, sample_type, largest);
    // The type's rounding chosen once, not per cell.
    match sample_type {
        SampleType::F64 => corrections_with(grid, surface, step, bound, rule, |v| v),
        SampleType::F32 => corrections_with(grid, surface, step, bound, rule, |v| {
            SampleType::F32.represent(v)
        }),
        integer => {
            let (lo, hi) = integer.bounds();
            corrections_with(grid, surface, step, bound, rule, move |v| {
                crate::meta::round(v).clamp(lo, hi)
            })
        }
    }
}

/// The bound `e`, the decoders' [`PORTABLE_MARGIN`] in units of the raster, and the
/// most a value moved by the margin can move as written beyond the margin.
#[derive(Clone, Copy)]
struct Bound {
    e: f64,
    margin: f64,
    slack: f64,
}

impl Bound {
    /// The bound `e` on a raster of `sample_type` whose largest magnitude is `largest`.
    fn of(e: f64, sample_type: SampleType, largest: f64) -> Self {
        // `slack`: how far a value moved by at most the margin can move as written,
        // beyond the margin itself.
        let slack = match sample_type {
            SampleType::F64 => 0.0,
            SampleType::F32 => 4.0 * (largest + e) * f32::EPSILON as f64,
            _ => 1.0,
        };
        Bound {
            e,
            margin: PORTABLE_MARGIN * (1.0 + largest),
            slack,
        }
    }

    /// The multiple for a cell of value `t` (cell `i`, for the error): `base` nearly
    /// always, else the ones either side, in that order; the first whose value
    /// (`value(m)`: something the caller keeps, and the value before writing) is written
    /// within `e` with every value within the margin of it (the rounding `written` never
    /// decreases, so the margin's two ends tell). Returns the multiple, what the caller
    /// kept and the value as written.
    #[inline]
    fn pick<X>(
        &self,
        i: usize,
        t: f64,
        base: i64,
        written: &impl Fn(f64) -> f64,
        value: impl Fn(i64) -> (X, f64),
    ) -> Result<(i64, X, f64)> {
        let Bound { e, margin, slack } = *self;
        let sure = e - margin - slack;
        let within = |m: i64| {
            let (x, v) = value(m);
            let w = written(v);
            ((w - t).abs() <= sure
                || ((written(v - margin) - t).abs() <= e && (written(v + margin) - t).abs() <= e))
                .then_some((m, x, w))
        };
        within(base)
            .or_else(|| within(base.saturating_sub(1)))
            .or_else(|| within(base.saturating_add(1)))
            .ok_or_else(|| {
                crate::error::Error::input(format!(
                    "cell {i} cannot be brought within {e} (value {t})"
                ))
            })
    }
}

/// [`corrections`] with `written(v)`, the value a cell holding `v` gets as written (a
/// rounding: never decreasing).
#[inline]
fn corrections_with(
    grid: &Grid,
    surface: &[f64],
    step: f64,
    bound: Bound,
    rule: Rule,
    written: impl Fn(f64) -> f64,
) -> Result<(Vec<i64>, crate::metrics::StatsAccumulator)> {
    let mut k = vec![0i64; surface.len()];
    let mut acc = crate::metrics::StatsAccumulator::default();
    for (i, ((&t, &z), k)) in grid.values().iter().zip(surface).zip(&mut k).enumerate() {
        if t.is_nan() {
            continue;
        }
        let base = match rule {
            Rule::Nearest => crate::meta::round((t - z) / step) as i64,
            Rule::Least => least_multiple(t - written(z), bound.e, step),
        };
        let (m, (), v) = bound.pick(i, t, base, &written, |m| ((), z + m as f64 * step))?;
        *k = m;
        acc.add(t, v);
    }
    Ok((k, acc))
}

/// A correction layer within `e` whose multiples count steps from a prediction
/// ([`crate::codec::corrections::predict`], on the offsets of the cells before, in
/// row-major order): each valid cell is written as `surface + offset` with `offset =
/// prediction + step·k`, `k` the nearest multiple that writes it within `e` (with the
/// margin of [`corrections`]). Returns the layer, the offsets and the error as written;
/// the step is [`Rule::Nearest`]'s, halved where a cell cannot be brought within `e`.
pub(crate) fn predicted_layer(
    grid: &Grid,
    surface: &[f64],
    sample_type: SampleType,
    e: f64,
    prediction: crate::codec::corrections::Prediction,
) -> Result<(Layer, Vec<f64>, StatsAccumulator)> {
    let largest = largest_magnitude(grid);
    let step = correction_step(e, sample_type, largest, Rule::Nearest)?;
    let bound = Bound::of(e, sample_type, largest);
    let run = |step: f64| match sample_type {
        SampleType::F64 => predicted_with(grid, surface, step, bound, prediction, |v| v),
        SampleType::F32 => predicted_with(grid, surface, step, bound, prediction, |v| {
            SampleType::F32.represent(v)
        }),
        integer => {
            let (lo, hi) = integer.bounds();
            predicted_with(grid, surface, step, bound, prediction, move |v| {
                crate::meta::round(v).clamp(lo, hi)
            })
        }
    };
    match run(step) {
        Ok((k, offsets, acc)) => Ok(((step, k), offsets, acc)),
        Err(crate::error::Error::InvalidInput(_)) => {
            let (k, offsets, acc) = run(step / 2.0)?;
            Ok(((step / 2.0, k), offsets, acc))
        }
        Err(err) => Err(err),
    }
}

/// The taps of [`Prediction::Linear`](crate::codec::corrections::Prediction::Linear) for
/// the residual `grid − surface`: the least-squares coefficients of its
/// [`TAPS`](crate::codec::corrections::TAPS) neighbours over the valid cells whose taps
/// are all valid and inside the grid, rounded to the taps' unit (`None` when too few
/// cells or a singular system). The decoder predicts
/// from decoded values, off by up to half the layer's `step` each: the fit counts that
/// noise (variance `step²/12` on each tap: ridge regression), else it leans on taps the
/// noise makes worse.
// Index loops over the small normal equations read as the algebra does.
#[allow(clippy::needless_range_loop)]
pub(crate) fn fitted_taps(
    grid: &Grid,
    surface: &[f64],
    step: f64,
) -> Option<[f64; crate::codec::corrections::TAPS]> {
    use crate::codec::corrections::{TAPS, TAP_UNIT};
    let (rows, cols) = (grid.rows(), grid.cols());
    let v = grid.values();
    let y: Vec<f64> = v.iter().zip(surface).map(|(&t, &z)| t - z).collect();
    let r = &y;
    let mut t = [0.0; TAPS];
    // A least-squares pass, then one weighted by the inverse of each cell's error under
    // it (an L1 step: what the layer pays grows with the error's logarithm, not its
    // square; on a rugged 512x512 GEBCO window within 50 m 0.3% smaller, more passes
    // no better).
    for pass in 0..2 {
        let mut a = [[0.0f64; TAPS]; TAPS];
        let mut b = [0.0f64; TAPS];
        let (mut n, mut wsum) = (0usize, 0.0f64);
        for row in 2..rows {
            for c in 2..cols.saturating_sub(2) {
                let i = row * cols + c;
                let x = [
                    r[i - 1],
                    r[i - cols],
                    r[i - cols - 1],
                    r[i - cols + 1],
                    r[i - 2],
                    r[i - 2 * cols],
                    r[i - cols - 2],
                    r[i - 2 * cols + 1],
                    r[i - cols + 2],
                ];
                if y[i].is_nan() || x.iter().any(|x| x.is_nan()) {
                    continue;
                }
                let w = if pass == 0 {
                    1.0
                } else {
                    let p: f64 = x.iter().zip(&t).map(|(x, c)| x * c).sum();
                    1.0 / (y[i] - p).abs().max(step / 2.0)
                };
                for j in 0..TAPS {
                    let wx = w * x[j];
                    b[j] += wx * y[i];
                    for k in j..TAPS {
                        a[j][k] += wx * x[k];
                    }
                }
                n += 1;
                wsum += w;
            }
        }
        if n < 16 * TAPS {
            return None;
        }
        let noise = wsum * step * step / 12.0;
        for j in 0..TAPS {
            a[j][j] += noise;
            for k in 0..j {
                a[j][k] = a[k][j];
            }
        }
        t = solve_small(a, b)?;
    }
    let limit = f64::from(i16::MAX) / TAP_UNIT;
    t.iter()
        .all(|c| c.is_finite())
        .then(|| t.map(|c| (c.clamp(-limit, limit) * TAP_UNIT).round() / TAP_UNIT))
}

/// The solution of `a·x = b` by Gaussian elimination with partial pivoting (`None` for a
/// singular `a`).
#[allow(clippy::needless_range_loop)]
fn solve_small<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    for col in 0..N {
        let pivot = (col..N).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        if a[pivot][col] == 0.0 || !a[pivot][col].is_finite() {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..N {
            let f = a[row][col] / a[col][col];
            for k in col..N {
                a[row][k] -= f * a[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; N];
    for row in (0..N).rev() {
        let s: f64 = (row + 1..N).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    Some(x)
}

/// [`predicted_layer`] at `step` with `written(v)`, the value a cell holding `v` gets as
/// written.
#[inline]
fn predicted_with(
    grid: &Grid,
    surface: &[f64],
    step: f64,
    bound: Bound,
    prediction: crate::codec::corrections::Prediction,
    written: impl Fn(f64) -> f64,
) -> Result<(Vec<i64>, Vec<f64>, StatsAccumulator)> {
    let cols = grid.cols();
    let mut k = vec![0i64; surface.len()];
    let mut offsets = vec![0.0; surface.len()];
    let mut acc = StatsAccumulator::default();
    for (i, (&t, &z)) in grid.values().iter().zip(surface).enumerate() {
        if t.is_nan() {
            continue;
        }
        let p = crate::codec::corrections::predict(prediction, &offsets, cols, i);
        let base = crate::meta::round((t - z - p) / step) as i64;
        // As the decoder adds it: the offset, then the surface.
        let (m, x, v) = bound.pick(i, t, base, &written, |m| {
            let x = p + step * m as f64;
            (x, z + x)
        })?;
        k[i] = m;
        offsets[i] = x;
        acc.add(t, v);
    }
    Ok((k, offsets, acc))
}

/// [`Rule::Least`]'s multiple of `step` for a cell written `d` below the grid's value
/// (above when negative): none within `e`, else the fewest steps towards the value that
/// leave it within `e`, on the side it was (for a whole `step` on an integer raster,
/// exactly; the caller checks).
fn least_multiple(d: f64, e: f64, step: f64) -> i64 {
    if d.abs() <= e {
        0
    } else {
        // The cast saturates (a NaN, a void, is never asked).
        let k = ((d.abs() - e) / step).ceil() as i64;
        if d < 0.0 {
            -k
        } else {
            k
        }
    }
}

/// The correction layer of `surface` within `e` under `rule`: the multiples of `step`, or of
/// `step / 2` when some cell cannot be reached with `step`. (On integer rasters a surface
/// value exactly halfway between two integers, at the edge of a window `step` wide,
/// rounds out of it whichever multiple is added: with `e < 1` the step is 1 and any
/// `x.5` is such a value; half the step always leaves a multiple strictly inside.)
pub(crate) fn layer(
    grid: &Grid,
    surface: &[f64],
    sample_type: SampleType,
    e: f64,
    step: f64,
    largest: f64,
    rule: Rule,
) -> Result<(Layer, crate::metrics::StatsAccumulator)> {
    match corrections(grid, surface, sample_type, e, step, largest, rule) {
        Ok((k, acc)) => Ok(((step, k), acc)),
        Err(crate::error::Error::InvalidInput(_)) => {
            let half = step / 2.0;
            let (k, acc) = corrections(grid, surface, sample_type, e, half, largest, rule)?;
            Ok(((half, k), acc))
        }
        Err(err) => Err(err),
    }
}

/// The largest |value| of the valid cells (0 when there is none).
pub(crate) fn largest_magnitude(grid: &Grid) -> f64 {
    grid.values()
        .iter()
        .filter(|v| !v.is_nan())
        .fold(0.0f64, |m, v| m.max(v.abs()))
}

/// The smallest of `eval(x)` (by `size`) along a walk from `start`, and its `x`: by
/// `factor` while the results shrink, else by `1/factor` while they shrink, at most
/// `steps` moves each way and never below `floor`.
pub(crate) fn walk_smallest<T>(
    start: f64,
    factor: f64,
    steps: usize,
    floor: f64,
    eval: impl FnMut(f64) -> Result<T>,
    size: impl Fn(&T) -> usize,
) -> Result<(f64, T)> {
    walk_smallest_from(start, factor, steps, 0, floor, eval, size)
}

/// [`walk_smallest`] over the same points `start · factor^k` (`|k| ≤ steps`, each made
/// by the same products), entered at `k = first`: up while the results shrink (to
/// `k = steps`), else down while they shrink (to `k = −steps`). Where the sizes along
/// the points fall to a single smallest and rise again, the same point as the walk from
/// `k = 0`, from fewer evaluations when `first` is near it.
pub(crate) fn walk_smallest_from<T>(
    start: f64,
    factor: f64,
    steps: usize,
    first: isize,
    floor: f64,
    mut eval: impl FnMut(f64) -> Result<T>,
    size: impl Fn(&T) -> usize,
) -> Result<(f64, T)> {
    let n = steps as isize;
    let first = first.clamp(-n, n);
    // The point `k` as `walk_smallest` makes it: repeated products from `start`.
    let point = |k: isize| {
        let f = if k >= 0 { factor } else { 1.0 / factor };
        (0..k.unsigned_abs()).fold(start, |x, _| x * f)
    };
    let x0 = point(first);
    let mut best = (x0, eval(x0)?);
    for dir in [1isize, -1] {
        let mut k = first;
        let mut moved = false;
        while (k + dir).abs() <= n {
            k += dir;
            let x = point(k);
            if x < floor {
                break;
            }
            let c = eval(x)?;
            if size(&c) >= size(&best.1) {
                break;
            }
            best = (x, c);
            moved = true;
        }
        if moved {
            break;
        }
    }
    Ok(best)
}

/// A correction layer: its step and one multiple per cell.
pub(crate) type Layer = (f64, Vec<i64>);

/// The correction layer bringing every valid cell of `surface` within `e` when `e` is
/// given (its multiples picked by `rule`), and the error of `surface` with it, as written
/// in `sample_type`.
pub(crate) fn bounded_surface(
    grid: &Grid,
    surface: &[f64],
    sample_type: SampleType,
    e: Option<f64>,
    rule: Rule,
) -> Result<(Option<Layer>, crate::metrics::StatsAccumulator)> {
    if let Some(e) = e {
        let largest = largest_magnitude(grid);
        let step = correction_step(e, sample_type, largest, rule)?;
        let (layer, acc) = layer(grid, surface, sample_type, e, step, largest, rule)?;
        return Ok((Some(layer), acc));
    }
    // The type's rounding chosen once, not per cell.
    fn gather(grid: &Grid, surface: &[f64], written: impl Fn(f64) -> f64) -> StatsAccumulator {
        let mut acc = StatsAccumulator::default();
        for (&t, &z) in grid.values().iter().zip(surface) {
            acc.add(t, if t.is_nan() { f64::NAN } else { written(z) });
        }
        acc
    }
    let acc = match sample_type {
        SampleType::F64 => gather(grid, surface, |v| v),
        SampleType::F32 => gather(grid, surface, |v| SampleType::F32.represent(v)),
        integer => {
            let (lo, hi) = integer.bounds();
            gather(grid, surface, move |v| crate::meta::round(v).clamp(lo, hi))
        }
    };
    Ok((None, acc))
}

/// What the searches need to estimate the correction layer of one surface under many
/// bounds without coding it: the residual of every valid cell as written.
pub(crate) struct LayerRate {
    /// `t − z` written as the raster's type (NaN on voids).
    residual: Vec<f64>,
    rows: usize,
    cols: usize,
    sample_type: SampleType,
    largest: f64,
    rule: Rule,
}

impl LayerRate {
    /// The residuals of `surface` against `grid` as `sample_type` writes it, for layers
    /// under `rule`.
    pub(crate) fn new(grid: &Grid, surface: &[f64], sample_type: SampleType, rule: Rule) -> Self {
        let residual = grid
            .values()
            .iter()
            .zip(surface)
            .map(|(&t, &z)| t - sample_type.represent(z))
            .collect();
        Self {
            residual,
            rows: grid.rows(),
            cols: grid.cols(),
            sample_type,
            largest: largest_magnitude(grid),
            rule,
        }
    }

    /// The estimated bits of the layer within `e`
    /// ([`estimate_bits_of`](crate::codec::rate::estimate_bits_of) of the multiples its
    /// rule picks), `None` for a bound the raster's type cannot hold.
    pub(crate) fn bits(&self, e: f64, void: Option<&[bool]>) -> Option<f64> {
        let step = correction_step(e, self.sample_type, self.largest, self.rule).ok()?;
        let width = self.cols + 4;
        let mut plane = vec![0i32; (self.rows + 2) * width];
        let mut nonzero = Vec::new();
        let inv = 1.0 / step;
        for (r, line) in self.residual.chunks_exact(self.cols).enumerate() {
            let start = (r + 2) * width + 2;
            for (c, (k, &d)) in plane[start..start + self.cols]
                .iter_mut()
                .zip(line)
                .enumerate()
            {
                // Nearest, ties away from zero; a NaN (a void) casts to 0, and the cast
                // saturates.
                *k = match self.rule {
                    Rule::Nearest => {
                        let x = d * inv;
                        (x + 0.5f64.copysign(x)) as i32
                    }
                    Rule::Least if d.is_nan() => 0,
                    Rule::Least => least_multiple(d, e, step) as i32,
                };
                if *k != 0 {
                    nonzero.push(start + c);
                }
            }
        }
        Some(crate::codec::rate::estimate_bits_of(
            &plane, &nonzero, self.rows, self.cols, void,
        ))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A smooth integer terrain of hills (for the tests of this and other modules).
    pub(crate) fn hills(rows: usize, cols: usize) -> Grid {
        Grid::from_fn(rows, cols, |r, c| {
            let (x, y) = (c as f64 / 6.0, r as f64 / 5.0);
            (200.0 + 60.0 * x.sin() * y.cos() + 25.0 * (0.5 * x + 0.3 * y).cos()).round()
        })
    }

    /// A rough grid: `hills` plus deterministic noise of about `amp` (a linear
    /// congruential sequence), voids at every 37th cell.
    fn rough(rows: usize, cols: usize, amp: f64) -> Grid {
        let mut x = 12345u64;
        let base = hills(rows, cols);
        let mut g = Grid::from_fn(rows, cols, |r, c| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            let h = base.get(r, c);
            (h + 4.0 * c as f64 + amp * u).round()
        });
        for i in (5..g.len()).step_by(37) {
            g.values_mut()[i] = f64::NAN;
        }
        g
    }

    #[test]
    fn a_predicted_layer_holds_the_bound_and_the_decoder_adds_what_the_encoder_wrote() {
        use crate::codec::corrections::{offsets, Prediction};
        let grid = rough(37, 41, 60.0);
        let surface = vec![300.0; grid.len()];
        let taps = fitted_taps(&grid, &surface, 11.0).expect("enough cells to fit");
        for t in SampleType::ALL {
            if !grid.values().iter().all(|&v| v.is_nan() || t.holds(v)) {
                continue;
            }
            for e in [0.0, 2.0, 5.0, 20.0] {
                for p in [
                    Prediction::Weighted,
                    Prediction::Median,
                    Prediction::Linear(taps),
                ] {
                    let ((step, k), written_offsets, acc) =
                        match predicted_layer(&grid, &surface, t, e, p) {
                            Ok(l) => l,
                            // A float raster cannot hold a bound of 0.
                            Err(crate::error::Error::InvalidConfig(_)) if !t.is_integer() => {
                                continue
                            }
                            Err(err) => panic!("{t:?} within {e}: {err}"),
                        };
                    // The decoder's offsets from the multiples alone, bit for bit.
                    let void: Vec<bool> = grid.values().iter().map(|v| v.is_nan()).collect();
                    let decoded = offsets(Some(p), step, &k, grid.cols(), Some(&void));
                    assert_eq!(decoded, written_offsets, "{t:?} within {e}, {p:?}");
                    let mut worst = 0.0f64;
                    for (i, (&g, &z)) in grid.values().iter().zip(&surface).enumerate() {
                        if g.is_nan() {
                            assert_eq!(k[i], 0);
                            continue;
                        }
                        worst = worst.max((t.represent(z + decoded[i]) - g).abs());
                    }
                    assert!(worst <= e, "{t:?} within {e}, {p:?}: {worst}");
                    assert_eq!(acc.finish().max_abs, worst);
                }
            }
        }
    }

    #[test]
    fn fitted_taps_predict_a_rough_grid_better_than_the_fixed_predictors() {
        use crate::codec::corrections::{predict, Prediction};
        // An inclined noisy plane: the residual from a flat surface is the plane.
        let grid = rough(60, 64, 30.0);
        let surface = vec![0.0; grid.len()];
        let taps = fitted_taps(&grid, &surface, 3.0).unwrap();
        // The fitted coefficients sum to about one (the plane's level carries over).
        let sum: f64 = taps.iter().sum();
        assert!((sum - 1.0).abs() < 0.1, "{taps:?}");
        let r: Vec<f64> = grid
            .values()
            .iter()
            .map(|v| if v.is_nan() { 0.0 } else { *v })
            .collect();
        let err = |p: Prediction| -> f64 {
            let mut s = 0.0;
            for i in 0..r.len() {
                if !grid.values()[i].is_nan() && i / grid.cols() >= 2 {
                    s += (predict(p, &r, grid.cols(), i) - r[i]).powi(2);
                }
            }
            s
        };
        let linear = err(Prediction::Linear(taps));
        assert!(linear < err(Prediction::Weighted), "{linear}");
        assert!(linear < err(Prediction::Median), "{linear}");
        // Each a multiple of the unit.
        for c in taps {
            assert_eq!((c * crate::codec::corrections::TAP_UNIT).fract(), 0.0);
        }
        // Too few cells: none.
        assert!(fitted_taps(&rough(6, 6, 30.0), &[0.0; 36], 3.0).is_none());
    }

    #[test]
    fn a_walk_entered_anywhere_finds_the_walk_from_the_start() {
        // Sizes along `k` falling to one smallest and rising again (and flat runs, where
        // a tie stops a walk), with the smallest at every place from below the walk to
        // past it.
        for low in -10isize..=10 {
            for flat in [0isize, 2] {
                let size_at = |x: f64| {
                    let k = (x / 3.0).ln() / 1.25f64.ln();
                    let d = (k - low as f64).abs();
                    (1000.0 + 40.0 * (d - flat as f64).max(0.0)).round() as usize
                };
                let walk = walk_smallest(3.0, 1.25, 8, 0.0, |x| Ok(size_at(x)), |&n| n).unwrap();
                // The walk entered at `first`, and the sizes it evaluated.
                let from = |first: isize| {
                    let mut calls = 0;
                    let found = walk_smallest_from(
                        3.0,
                        1.25,
                        8,
                        first,
                        0.0,
                        |x| {
                            calls += 1;
                            Ok(size_at(x))
                        },
                        |&n| n,
                    )
                    .unwrap();
                    (found, calls)
                };
                for first in -8isize..=8 {
                    let ((x, n), _) = from(first);
                    assert_eq!(n, walk.1, "smallest at {low}, flat {flat}, from {first}");
                    if flat == 0 {
                        assert_eq!(x.to_bits(), walk.0.to_bits(), "{low} from {first}");
                    }
                }
                // Entered at the smallest: itself and one look either way.
                if flat == 0 && low.abs() < 8 {
                    assert_eq!(from(low).1, 3);
                }
            }
        }
    }

    #[test]
    fn the_least_rule_moves_a_cell_no_farther_than_it_must() {
        // Residuals from far below to far above the bound, on an integer and a float
        // raster: every cell within the bound, the ones within it untouched, the others
        // left on their side of the grid's value, less than a step inside the bound.
        let n = 401;
        let t: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64).collect();
        for (sample_type, shift) in [(SampleType::I16, 0.3), (SampleType::F32, 0.0)] {
            let z: Vec<f64> = (0..n)
                .map(|i| t[i] + (i as f64 - 200.0) * 0.35 + shift)
                .map(|v| {
                    if sample_type.is_integer() {
                        v
                    } else {
                        sample_type.represent(v)
                    }
                })
                .collect();
            let g = Grid::new(1, n, t.clone()).unwrap();
            let e = 7.0;
            let ((step, k), acc) = bounded_surface(&g, &z, sample_type, Some(e), Rule::Least)
                .map(|(l, a)| (l.unwrap(), a))
                .unwrap();
            let nearest = correction_step(e, sample_type, 10.0, Rule::Nearest).unwrap();
            assert!(step < 0.3 * nearest, "{step} against {nearest}");
            let mut moved = 0;
            for i in 0..n {
                let before = sample_type.represent(z[i]) - t[i];
                let after = sample_type.represent(z[i] + step * k[i] as f64) - t[i];
                assert!(after.abs() <= e, "cell {i}: {after}");
                if before.abs() <= e {
                    assert_eq!(k[i], 0, "cell {i} within the bound");
                } else {
                    moved += 1;
                    assert!(after * before >= 0.0, "cell {i}: {before} -> {after}");
                    assert!(
                        after.abs() > e - step - 1e-9,
                        "cell {i}: {before} -> {after}"
                    );
                }
            }
            assert!(moved > 100, "{moved} cells corrected");
            assert_eq!(acc.finish().cells, n);
            // The nearest multiples of the usual step put most corrected cells past the
            // grid's value.
            let ((_, kn), _) = bounded_surface(&g, &z, sample_type, Some(e), Rule::Nearest)
                .map(|(l, a)| (l.unwrap(), a))
                .unwrap();
            let crossed = (0..n)
                .filter(|&i| {
                    let before = sample_type.represent(z[i]) - t[i];
                    let after = sample_type.represent(z[i] + nearest * kn[i] as f64) - t[i];
                    before.abs() > e && after * before < 0.0
                })
                .count();
            assert!(crossed > moved / 2, "{crossed} of {moved}");
        }
    }

    #[test]
    fn the_curvature_limit_takes_down_the_corrections_standing_on_a_ridge() {
        // A plane surface under a ridge 7.5 m high (within the 8 m bound), but for a few
        // cells 8.5 m high: those alone are corrected, each among uncorrected
        // neighbours. The grid curves by at most 2.25 m (those cells); a quarter step of
        // the usual (4 m) raises each by 4 m, past that: a spike, which the curvature
        // limit at the grid's 2.25 m lowers to the limit, still within the bound.
        let (rows, cols) = (21, 40);
        let plane = |r: usize| 0.5 * r as f64;
        let bump = |r: usize, c: usize| -> f64 {
            match (c as i64 - 20).abs() {
                0 if r % 5 == 2 => 8.5,
                0 => 7.5,
                1 => 5.0,
                2 => 2.0,
                _ => 0.0,
            }
        };
        let t: Vec<f64> = (0..rows * cols)
            .map(|i| plane(i / cols) + bump(i / cols, i % cols))
            .collect();
        let z: Vec<f64> = (0..rows * cols).map(|i| plane(i / cols)).collect();
        let g = Grid::new(rows, cols, t.clone()).unwrap();
        let e = 8.0;
        let ((step, k), acc) = bounded_surface(&g, &z, SampleType::F32, Some(e), Rule::Least)
            .map(|(l, a)| (l.unwrap(), a))
            .unwrap();
        let mut corrected: Vec<f64> = z
            .iter()
            .zip(&k)
            .map(|(z, k)| z + step * *k as f64)
            .collect();
        assert!((step - 4.0).abs() < 1e-3, "{step}");
        assert_eq!(
            k.iter().filter(|&&k| k != 0).count(),
            4,
            "the 8.5 m cells of rows 2, 7, 12, 17"
        );
        assert!(acc.finish().max_abs <= e);
        let spikes = |v: &[f64]| {
            crate::terrain::spikes(&g, &Grid::new(rows, cols, v.to_vec()).unwrap()).cells
        };
        assert_eq!(spikes(&corrected), 4, "each corrected cell");
        let limit = crate::terrain::largest_curvature(&g);
        assert!((limit - 2.25).abs() < 1e-12);
        let moved = crate::terrain::limit_curvature(&mut corrected, cols, SampleType::F32, limit);
        assert_eq!((moved, spikes(&corrected)), (4, 0));
        let max = t
            .iter()
            .zip(&corrected)
            .fold(0.0f64, |m, (t, v)| m.max((t - v).abs()));
        assert!(max <= e, "{max}");
    }

    #[test]
    fn the_rate_estimate_counts_the_multiples_the_rule_picks() {
        // Estimated bits follow the layer each rule codes: the least rule's smaller steps
        // take larger multiples.
        let n = 300;
        let t: Vec<f64> = (0..n).map(|i| ((i * 13) % 17) as f64).collect();
        let z: Vec<f64> = (0..n)
            .map(|i| t[i] + ((i * 7) % 41) as f64 - 20.0)
            .collect();
        let g = Grid::new(10, 30, t).unwrap();
        let near = LayerRate::new(&g, &z, SampleType::I16, Rule::Nearest)
            .bits(3.0, None)
            .unwrap();
        let least = LayerRate::new(&g, &z, SampleType::I16, Rule::Least)
            .bits(3.0, None)
            .unwrap();
        assert!(least > near, "{least} bits against {near}");
    }

    #[test]
    fn surfaces_halfway_between_integers_are_still_corrected() {
        // Exact ties at the edge of the window: 0.5 (step 1, e = 0.5) and 1.5 (step 3,
        // e = 1) round out of it with every multiple of the step.
        let g = Grid::new(1, 4, vec![0.0, 0.0, 3.0, -2.0]).unwrap();
        for (e, z) in [(0.5, [0.5, -0.5, 3.5, -1.5]), (1.0, [1.5, -1.5, 4.5, -3.5])] {
            let step = correction_step(e, SampleType::I16, 3.0, Rule::Nearest).unwrap();
            assert!(corrections(&g, &z, SampleType::I16, e, step, 3.0, Rule::Nearest).is_err());
            let ((s, k), acc) =
                layer(&g, &z, SampleType::I16, e, step, 3.0, Rule::Nearest).unwrap();
            assert_eq!(s, step / 2.0);
            let mut max = 0.0f64;
            for ((&t, &z), &k) in g.values().iter().zip(&z).zip(&k) {
                let v = SampleType::I16.represent(z + s * k as f64);
                assert!((v - t).abs() <= e, "{t}: {v} with bound {e}");
                max = max.max((v - t).abs());
            }
            // The error gathered with the multiples is the corrected surface's.
            let stats = acc.finish();
            assert_eq!((stats.max_abs, stats.cells), (max, 4));
        }
    }

    #[test]
    fn cells_near_a_tie_hold_the_bound_for_surfaces_decoded_within_the_margin() {
        // t = 0, e = 1, step 3 on an integer raster: a surface value just past -1.5 (by
        // a tenth of the margin) is written -1 with its nearest multiple, but a decoder
        // a margin lower writes -2. That multiple is refused, no other reaches, so the
        // layer takes half the step; every cell then holds within the margin either way.
        let largest = 3.0;
        let margin = PORTABLE_MARGIN * (1.0 + largest);
        let g = Grid::new(1, 3, vec![0.0, 0.0, 1.0]).unwrap();
        let z = [1.5 + margin / 10.0, -1.5 - margin / 10.0, 1.2];
        let e = 1.0;
        let step = correction_step(e, SampleType::I16, largest, Rule::Nearest).unwrap();
        assert_eq!(step, 3.0);
        // Nominally the nearest multiple holds: -1.5 + margin/10 writes -1.
        assert_eq!(
            SampleType::I16.represent(z[0] - step),
            -1.0,
            "the case is a nominal pass"
        );
        assert!(corrections(&g, &z, SampleType::I16, e, step, largest, Rule::Nearest).is_err());
        let ((s, k), _) = layer(&g, &z, SampleType::I16, e, step, largest, Rule::Nearest).unwrap();
        assert_eq!(s, step / 2.0);
        for ((&t, &z), &k) in g.values().iter().zip(&z).zip(&k) {
            for off in [-margin, 0.0, margin] {
                let v = SampleType::I16.represent(z + off + s * k as f64);
                assert!((v - t).abs() <= e, "{t}: {v} decoded {off} off");
            }
        }
        // Floats: the step leaves the margin inside the window, so the nearest multiple
        // always holds, the window's edges included.
        let e = 0.25;
        let step = correction_step(e, SampleType::F64, 1.0, Rule::Nearest).unwrap();
        let margin = PORTABLE_MARGIN * 2.0;
        let z: Vec<f64> = (-40..=40)
            .map(|i| i as f64 * step / 40.0)
            .chain([step / 2.0, -step / 2.0, step / 2.0 + 1e-17])
            .collect();
        let g = Grid::new(1, z.len(), vec![0.0; z.len()]).unwrap();
        let (k, _) = corrections(&g, &z, SampleType::F64, e, step, 1.0, Rule::Nearest).unwrap();
        for (&z, &k) in z.iter().zip(&k) {
            for off in [-margin, 0.0, margin] {
                let v = z + off + step * k as f64;
                assert!(v.abs() <= e, "{z}: {v} decoded {off} off");
            }
        }
    }
}
