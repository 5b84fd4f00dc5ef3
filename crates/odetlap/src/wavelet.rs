//! The CDF 9/7 wavelet (the lifting steps of JPEG 2000's irreversible transform) on a
//! grid of any shape, with whole-sample symmetric extension at every border: the
//! transform of the detail layer (see [`codec::detail`](crate::codec::detail)).
//!
//! One level transforms each row of the current low band, then each column; the band
//! then splits into four (`LL` top left, `HL` top right, `LH` bottom left, `HH` bottom
//! right: the Mallat layout), the even samples (`⌈n/2⌉` of them) low, the odd high. Every
//! operation is a fixed sequence of IEEE additions and multiplications, so the transform
//! gives the same bits on every machine and for every thread count.

/// The lifting coefficients and the scaling of JPEG 2000 Part 1's 9/7 filter.
const ALPHA: f64 = -1.586_134_342_059_924;
const BETA: f64 = -0.052_980_118_572_961;
const GAMMA: f64 = 0.882_911_075_530_934;
const DELTA: f64 = 0.443_506_852_043_971;
const K: f64 = 1.230_174_104_914_001;

/// Most levels of a transform.
pub(crate) const MAX_LEVELS: usize = 8;

/// One lifting step over the samples of parity `first` (0 even, 1 odd) of `x`: each adds
/// `c` times the sum of its two neighbours, mirrored at the ends.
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

/// Applies `line` to the rows (`rows` x `cols` at the top left of `x`, `stride` cells a
/// row), then the columns.
fn rows_then_columns(
    x: &mut [f64],
    stride: usize,
    (rows, cols): (usize, usize),
    line: fn(&mut [f64], &mut [f64]),
    columns_first: bool,
) {
    let mut buf = vec![0.0; rows.max(cols)];
    let mut tmp = vec![0.0; rows.max(cols)];
    let do_rows = |x: &mut [f64], tmp: &mut [f64]| {
        for r in 0..rows {
            line(&mut x[r * stride..r * stride + cols], tmp);
        }
    };
    let mut do_cols = |x: &mut [f64], tmp: &mut [f64]| {
        for c in 0..cols {
            for r in 0..rows {
                buf[r] = x[r * stride + c];
            }
            line(&mut buf[..rows], tmp);
            for r in 0..rows {
                x[r * stride + c] = buf[r];
            }
        }
    };
    if columns_first {
        do_cols(x, &mut tmp);
        do_rows(x, &mut tmp);
    } else {
        do_rows(x, &mut tmp);
        do_cols(x, &mut tmp);
    }
}

/// The `levels`-level forward transform of the `rows` x `cols` grid `x`, in place.
pub(crate) fn forward(x: &mut [f64], rows: usize, cols: usize, levels: usize) {
    debug_assert_eq!(x.len(), rows * cols);
    let (rs, cs) = (sides(rows, levels), sides(cols, levels));
    for l in 0..levels {
        rows_then_columns(x, cols, (rs[l], cs[l]), forward_line, false);
    }
}

/// The inverse of [`forward`].
pub(crate) fn inverse(x: &mut [f64], rows: usize, cols: usize, levels: usize) {
    debug_assert_eq!(x.len(), rows * cols);
    let (rs, cs) = (sides(rows, levels), sides(cols, levels));
    for l in (0..levels).rev() {
        rows_then_columns(x, cols, (rs[l], cs[l]), inverse_line, true);
    }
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
