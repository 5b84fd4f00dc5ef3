//! The CDF 9/7 wavelet (the lifting steps of JPEG 2000's irreversible transform) on a
//! grid of any shape, with whole-sample symmetric extension at every border: the
//! transform of the detail layer (see [`codec::detail`](crate::codec::detail)).
//!
//! One level transforms each row of the current low band, then each column; the band
//! then splits into four (`LL` top left, `HL` top right, `LH` bottom left, `HH` bottom
//! right: the Mallat layout), the even samples (`⌈n/2⌉` of them) low, the odd high. Every
//! operation is a fixed sequence of IEEE additions and multiplications, so the transform
//! gives the same bits on every machine and for every thread count.

use rayon::prelude::*;

/// The lifting coefficients and the scaling of JPEG 2000 Part 1's 9/7 filter.
const ALPHA: f64 = -1.586_134_342_059_924;
const BETA: f64 = -0.052_980_118_572_961;
const GAMMA: f64 = 0.882_911_075_530_934;
const DELTA: f64 = 0.443_506_852_043_971;
const K: f64 = 1.230_174_104_914_001;

/// Most levels of a transform.
pub(crate) const MAX_LEVELS: usize = 8;

/// One lifting step over the samples of parity `first` (0 even, 1 odd) of `x` (at least
/// two long): each adds `c` times the sum of its two neighbours, mirrored at the ends.
fn lift(x: &mut [f64], first: usize, c: f64) {
    let n = x.len();
    let mut i = first;
    if i == 0 {
        x[0] += c * (x[1] + x[1]);
        i = 2;
    }
    while i + 1 < n {
        x[i] += c * (x[i - 1] + x[i + 1]);
        i += 2;
    }
    if i < n {
        x[i] += c * (x[i - 1] + x[i - 1]);
    }
}

/// [`lift`] across whole rows: row `i` of parity `first` (of `rows`, at least two, each
/// `cols` long and `stride` apart in `x`) adds `c` times the sum of the rows above and
/// below it, mirrored at the ends: every column lifted as [`lift`] lifts a line.
fn lift_rows(x: &mut [f64], stride: usize, (rows, cols): (usize, usize), first: usize, c: f64) {
    for i in (first..rows).step_by(2) {
        let (l, r) = (
            if i > 0 { i - 1 } else { 1 },
            if i + 1 < rows { i + 1 } else { i - 1 },
        );
        let (before, after) = x.split_at_mut(i * stride);
        let (row, after) = after.split_at_mut(cols);
        // Row `k` past `i` starts `(k − i)·stride − cols` into `after`.
        let at = |k: usize| -> &[f64] {
            if k < i {
                &before[k * stride..k * stride + cols]
            } else {
                let o = (k - i) * stride - cols;
                &after[o..o + cols]
            }
        };
        let (left, right) = (at(l), at(r));
        for ((v, &a), &b) in row.iter_mut().zip(left).zip(right) {
            *v += c * (a + b);
        }
    }
}

/// The forward transform of one line, in place: low samples first, then high; `tmp` as
/// long as `x`.
fn forward_line(x: &mut [f64], tmp: &mut [f64]) {
    let n = x.len();
    if n < 2 {
        return;
    }
    lift(x, 1, ALPHA);
    lift(x, 0, BETA);
    lift(x, 1, GAMMA);
    lift(x, 0, DELTA);
    let low = n.div_ceil(2);
    for (j, v) in x.iter().enumerate() {
        if j % 2 == 0 {
            tmp[j / 2] = v / K;
        } else {
            tmp[low + j / 2] = v * K;
        }
    }
    x.copy_from_slice(&tmp[..n]);
}

/// The inverse of [`forward_line`].
fn inverse_line(x: &mut [f64], tmp: &mut [f64]) {
    let n = x.len();
    if n < 2 {
        return;
    }
    let low = n.div_ceil(2);
    for (j, t) in tmp[..n].iter_mut().enumerate() {
        *t = if j % 2 == 0 {
            x[j / 2] * K
        } else {
            x[low + j / 2] / K
        };
    }
    x.copy_from_slice(&tmp[..n]);
    lift(x, 0, -DELTA);
    lift(x, 1, -GAMMA);
    lift(x, 0, -BETA);
    lift(x, 1, -ALPHA);
}

/// The sides of the low band after each level: `sides(n, l)[k]` is the side after `k`
/// levels (`sides[0] = n`).
pub(crate) fn sides(n: usize, levels: usize) -> Vec<usize> {
    let mut v = vec![n];
    for _ in 0..levels {
        let last = *v.last().expect("not empty");
        v.push(last.div_ceil(2));
    }
    v
}

/// Columns of a strip: the column transforms copy the columns out a strip at a time,
/// lift them there and copy them back (strips in parallel, on as many threads as the
/// pool lends). On a 400x400 grid against lifting whole rows of the grid in place (the
/// transform before 2026-12-23): on one thread the inverse 1.1x the time, the forward
/// 0.7x; on two, 0.65-0.7x and 0.45-0.5x. Strips of 64 columns (rows 512 bytes apart)
/// were slower than 48 or 100 on both threads.
const STRIP: usize = 100;
/// Rows of a task of the row transforms and of the copies back.
const ROWS_PER_TASK: usize = 16;

/// The first column and the width of strip `s` of a block `cols` wide.
fn strip_columns(s: usize, cols: usize) -> (usize, usize) {
    (s * STRIP, STRIP.min(cols - s * STRIP))
}

/// The columns `c0..c0 + w` of the `rows` x `cols` block at the top left of `x`
/// (`stride` cells a row) lifted by `steps` as [`lift`] lifts a line: row `j` of the
/// strip taken from row `r` of the block, `(r, scale) = from(j)`, multiplied by `K` when
/// `scale` is `Some(true)`, divided by it when `Some(false)`, as it stands when `None`;
/// then lifted and returned (`w` cells a row) for the caller to write back.
fn lifted_strip(
    x: &[f64],
    stride: usize,
    (rows, c0, w): (usize, usize, usize),
    from: impl Fn(usize) -> (usize, Option<bool>),
    steps: &[(usize, f64)],
) -> Vec<f64> {
    let mut strip = Vec::with_capacity(rows * w);
    for j in 0..rows {
        let (r, scale) = from(j);
        let src = &x[r * stride + c0..r * stride + c0 + w];
        match scale {
            None => strip.extend_from_slice(src),
            Some(true) => strip.extend(src.iter().map(|&v| v * K)),
            Some(false) => strip.extend(src.iter().map(|&v| v / K)),
        }
    }
    for &(first, c) in steps {
        lift_rows(&mut strip, w, (rows, w), first, c);
    }
    strip
}

/// Where the sample of row (or column) `j` of `n` sits after a level: the even samples
/// first (the low band), then the odd.
fn interleaved(j: usize, n: usize) -> usize {
    if j % 2 == 0 {
        j / 2
    } else {
        n.div_ceil(2) + j / 2
    }
}

/// The strips of the `rows` x `cols` block of `x` (`stride` cells a row) lifted by
/// [`lifted_strip`], in order.
fn strips(
    x: &[f64],
    stride: usize,
    (rows, cols): (usize, usize),
    from: impl Fn(usize) -> (usize, Option<bool>) + Sync,
    steps: &[(usize, f64)],
) -> Vec<Vec<f64>> {
    (0..cols.div_ceil(STRIP))
        .into_par_iter()
        .map(|s| {
            let (c0, w) = strip_columns(s, cols);
            lifted_strip(x, stride, (rows, c0, w), &from, steps)
        })
        .collect()
}

/// One forward level of the `rows` x `cols` block at the top left of `x` (`stride` cells
/// a row): each row by [`forward_line`], then each column the same way (lifted, its
/// even samples divided by `K` to the top, its odd multiplied by `K` below). Each row
/// and each column is transformed on its own, so the values do not depend on the
/// threads.
fn forward_level(x: &mut [f64], stride: usize, (rows, cols): (usize, usize)) {
    x.par_chunks_mut(stride)
        .take(rows)
        .with_min_len(ROWS_PER_TASK)
        .for_each_init(
            || vec![0.0; cols],
            |tmp, row| forward_line(&mut row[..cols], tmp),
        );
    if rows < 2 {
        return;
    }
    let steps = [(1, ALPHA), (0, BETA), (1, GAMMA), (0, DELTA)];
    let lifted = strips(x, stride, (rows, cols), |j| (j, None), &steps);
    // Row `r` of the result is row `j` of the strips, `r = interleaved(j)`.
    let low = rows.div_ceil(2);
    x.par_chunks_mut(stride)
        .take(rows)
        .enumerate()
        .with_min_len(ROWS_PER_TASK)
        .for_each(|(r, row)| {
            let j = if r < low { 2 * r } else { 2 * (r - low) + 1 };
            for (s, strip) in lifted.iter().enumerate() {
                let (c0, w) = strip_columns(s, cols);
                let src = &strip[j * w..(j + 1) * w];
                let dst = &mut row[c0..c0 + w];
                if j % 2 == 0 {
                    dst.iter_mut().zip(src).for_each(|(o, &v)| *o = v / K);
                } else {
                    dst.iter_mut().zip(src).for_each(|(o, &v)| *o = v * K);
                }
            }
        });
}

/// The inverse of [`forward_level`]: the columns (their samples back in place, the even
/// multiplied by `K`, the odd divided, then lifted back), then each row by
/// [`inverse_line`].
fn inverse_level(x: &mut [f64], stride: usize, (rows, cols): (usize, usize)) {
    let lifted = (rows >= 2).then(|| {
        let steps = [(0, -DELTA), (1, -GAMMA), (0, -BETA), (1, -ALPHA)];
        strips(
            x,
            stride,
            (rows, cols),
            |j| (interleaved(j, rows), Some(j % 2 == 0)),
            &steps,
        )
    });
    x.par_chunks_mut(stride)
        .take(rows)
        .enumerate()
        .with_min_len(ROWS_PER_TASK)
        .for_each_init(
            || vec![0.0; cols],
            |tmp, (j, row)| {
                for (s, strip) in lifted.iter().flatten().enumerate() {
                    let (c0, w) = strip_columns(s, cols);
                    row[c0..c0 + w].copy_from_slice(&strip[j * w..(j + 1) * w]);
                }
                inverse_line(&mut row[..cols], tmp);
            },
        );
}

/// The `levels`-level forward transform of the `rows` x `cols` grid `x`, in place.
pub(crate) fn forward(x: &mut [f64], rows: usize, cols: usize, levels: usize) {
    debug_assert_eq!(x.len(), rows * cols);
    let (rs, cs) = (sides(rows, levels), sides(cols, levels));
    for l in 0..levels {
        forward_level(x, cols, (rs[l], cs[l]));
    }
}

/// The inverse of [`forward`].
pub(crate) fn inverse(x: &mut [f64], rows: usize, cols: usize, levels: usize) {
    debug_assert_eq!(x.len(), rows * cols);
    let (rs, cs) = (sides(rows, levels), sides(cols, levels));
    for l in (0..levels).rev() {
        inverse_level(x, cols, (rs[l], cs[l]));
    }
}

/// [`inverse`] of the levels above `down_to` alone: the top-left
/// `sides(rows)[down_to]` x `sides(cols)[down_to]` cells of `x` are then the low band
/// after `down_to` levels (the grid low-passed and halved `down_to` times, each value
/// [`low_gain`]`^(2·down_to)` times the local mean). `x` need hold only the first
/// `sides(rows)[down_to]` rows of the grid.
pub(crate) fn inverse_above(
    x: &mut [f64],
    rows: usize,
    cols: usize,
    levels: usize,
    down_to: usize,
) {
    let (rs, cs) = (sides(rows, levels), sides(cols, levels));
    debug_assert!(x.len() >= rs[down_to.min(levels)] * cols);
    for l in (down_to.min(levels)..levels).rev() {
        inverse_level(x, cols, (rs[l], cs[l]));
    }
}

/// What one level of the forward transform multiplies a constant line's low samples by
/// (the low-pass filter's gain at zero frequency), away from the ends.
pub(crate) fn low_gain() -> f64 {
    let mut x = [1.0; 64];
    let mut tmp = [0.0; 64];
    forward_line(&mut x, &mut tmp);
    x[16]
}

/// The levels of the transform of a `rows` x `cols` grid: halvings while the low band
/// stays at least 8 cells on its shorter side, at most [`MAX_LEVELS`].
pub(crate) fn levels_for(rows: usize, cols: usize) -> usize {
    let mut n = rows.min(cols);
    let mut l = 0;
    while l < MAX_LEVELS && n.div_ceil(2) >= 8 {
        n = n.div_ceil(2);
        l += 1;
    }
    l
}

/// The 2-norm of the synthesis functions of one dimension, away from the borders:
/// `LOW[l]` of the low band after `l + 1` levels, `HIGH[l]` of the high band of level
/// `l + 1` (from unit impulses inverted through a long line; see `norms_are_the_tables`).
pub(crate) const LOW: [f64; MAX_LEVELS] = [
    1.4021081679297438,
    2.0303718560818007,
    2.901162556278577,
    4.1152851751758455,
    5.8245108637728915,
    8.238759934572657,
    11.651954647921327,
    16.47856064706485,
];
/// See [`LOW`].
pub(crate) const HIGH: [f64; MAX_LEVELS] = [
    0.7212613825080759,
    0.9834713041227894,
    1.4419624041394556,
    2.0737604196716712,
    2.9473248765339313,
    4.173589458929619,
    5.904302327552492,
    8.350639020782586,
];

#[cfg(test)]
mod tests {
    use super::*;

    /// The transform as first written: a branch at each end of every lift, each column
    /// copied out, transformed as a line and copied back.
    fn reference(x: &mut [f64], rows: usize, cols: usize, levels: usize, inverse: bool) {
        fn lift(x: &mut [f64], first: usize, c: f64) {
            let n = x.len();
            let mut i = first;
            while i < n {
                let left = if i > 0 { x[i - 1] } else { x[1] };
                let right = if i + 1 < n { x[i + 1] } else { x[i - 1] };
                x[i] += c * (left + right);
                i += 2;
            }
        }
        fn line(x: &mut [f64], inverse: bool) {
            let n = x.len();
            if n < 2 {
                return;
            }
            let low = n.div_ceil(2);
            let mut t = vec![0.0; n];
            if inverse {
                for (j, t) in t.iter_mut().enumerate() {
                    *t = if j % 2 == 0 {
                        x[j / 2] * K
                    } else {
                        x[low + j / 2] / K
                    };
                }
                x.copy_from_slice(&t);
                for (f, c) in [(0, -DELTA), (1, -GAMMA), (0, -BETA), (1, -ALPHA)] {
                    lift(x, f, c);
                }
            } else {
                for (f, c) in [(1, ALPHA), (0, BETA), (1, GAMMA), (0, DELTA)] {
                    lift(x, f, c);
                }
                for (j, v) in x.iter().enumerate() {
                    t[if j % 2 == 0 { j / 2 } else { low + j / 2 }] =
                        if j % 2 == 0 { v / K } else { v * K };
                }
                x.copy_from_slice(&t);
            }
        }
        let (rs, cs) = (sides(rows, levels), sides(cols, levels));
        let order: Vec<usize> = if inverse {
            (0..levels).rev().collect()
        } else {
            (0..levels).collect()
        };
        for l in order {
            let (r, c) = (rs[l], cs[l]);
            let rows_pass = |x: &mut [f64]| {
                for i in 0..r {
                    line(&mut x[i * cols..i * cols + c], inverse);
                }
            };
            let cols_pass = |x: &mut [f64]| {
                for j in 0..c {
                    let mut b: Vec<f64> = (0..r).map(|i| x[i * cols + j]).collect();
                    line(&mut b, inverse);
                    for (i, v) in b.into_iter().enumerate() {
                        x[i * cols + j] = v;
                    }
                }
            };
            if inverse {
                cols_pass(x);
                rows_pass(x);
            } else {
                rows_pass(x);
                cols_pass(x);
            }
        }
    }

    #[test]
    fn the_transform_is_the_reference_bit_for_bit() {
        for (rows, cols) in [
            (1, 1),
            (1, 7),
            (2, 2),
            (2, 9),
            (3, 5),
            (17, 16),
            (33, 40),
            (64, 9),
            (101, 77),
        ] {
            let g: Vec<f64> = (0..rows * cols)
                .map(|i| ((i * 7919) % 101) as f64 - 50.0 + (i as f64 * 0.37).sin() * 20.0)
                .collect();
            for levels in 0..=levels_for(rows, cols).max(2.min(rows.min(cols) / 2)) {
                for inv in [false, true] {
                    let (mut a, mut b) = (g.clone(), g.clone());
                    reference(&mut a, rows, cols, levels, inv);
                    if inv {
                        inverse(&mut b, rows, cols, levels);
                    } else {
                        forward(&mut b, rows, cols, levels);
                    }
                    let same = a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "{rows}x{cols}, {levels} levels, inverse {inv}");
                }
            }
        }
    }

    #[test]
    fn the_transform_inverts_on_every_shape() {
        for (rows, cols) in [(1, 1), (1, 7), (2, 2), (3, 5), (17, 16), (33, 40), (64, 9)] {
            let g: Vec<f64> = (0..rows * cols)
                .map(|i| ((i * 7919) % 101) as f64 - 50.0 + (i as f64 * 0.37).sin() * 20.0)
                .collect();
            let levels = levels_for(rows, cols).max(2.min(rows.min(cols) / 2));
            let mut x = g.clone();
            forward(&mut x, rows, cols, levels);
            assert!(x != g || rows * cols == 1 || levels == 0);
            inverse(&mut x, rows, cols, levels);
            let d = x
                .iter()
                .zip(&g)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-9, "{rows}x{cols}: {d}");
        }
    }

    #[test]
    fn cubics_leave_the_high_band_zero_away_from_the_ends() {
        // The 9/7 analysis high-pass has four vanishing moments.
        let n = 64;
        let mut x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / 8.0;
                5.0 + 3.0 * t - 2.0 * t * t + 0.5 * t * t * t
            })
            .collect();
        let mut tmp = vec![0.0; n];
        forward_line(&mut x, &mut tmp);
        let worst = x[n / 2 + 3..n - 3]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(worst < 1e-9, "{worst}");
        // The low-pass has a gain of 1 at zero frequency, the high-pass 0.
        let mut c = vec![7.0; n];
        forward_line(&mut c, &mut tmp);
        assert!(c[..n / 2].iter().all(|v| (v - 7.0).abs() < 1e-12), "{c:?}");
        assert!(c[n / 2..].iter().all(|v| v.abs() < 1e-12), "{c:?}");
    }

    #[test]
    fn inverting_the_levels_above_one_gives_that_levels_low_band() {
        let (rows, cols) = (70, 45);
        let g = crate::synthetic::fractal_terrain(rows, cols, 90.0, 3);
        let mut three = g.values().to_vec();
        forward(&mut three, rows, cols, 3);
        inverse_above(&mut three, rows, cols, 3, 1);
        let mut one = g.values().to_vec();
        forward(&mut one, rows, cols, 1);
        let worst = three
            .iter()
            .zip(&one)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst}");
        // A constant grid's low band is the constant times the gain, twice a level.
        let mut flat = vec![5.0; 64 * 64];
        forward(&mut flat, 64, 64, 2);
        let want = 5.0 * low_gain().powi(4);
        assert!(
            (flat[2 * 64 + 3] - want).abs() < 1e-9,
            "{} {want}",
            flat[2 * 64 + 3]
        );
    }

    #[test]
    fn norms_are_the_tables() {
        let n = 4096;
        let mut tmp = vec![0.0; n];
        for l in 1..=MAX_LEVELS {
            for (high, table) in [(false, LOW), (true, HIGH)] {
                let s = sides(n, l);
                let at = if high {
                    s[l] + (s[l - 1] - s[l]) / 2
                } else {
                    s[l] / 2
                };
                let mut x = vec![0.0; n];
                x[at] = 1.0;
                for k in (0..l).rev() {
                    inverse_line(&mut x[..s[k]], &mut tmp);
                }
                let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
                let want = table[l - 1];
                assert!(
                    (norm - want).abs() < 1e-12 * want,
                    "level {l} high {high}: {norm:.16}"
                );
            }
        }
    }
}
