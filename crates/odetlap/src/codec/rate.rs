//! A quick estimate of a correction layer's size, for the searches to choose the few
//! candidates they code: the layer's multiples counted in contexts like the coder's and
//! the counts' adaptive (Krichevsky–Trofimov) code length, which depends on the counts
//! alone, not on their order. Not the coder's size, but a figure that moves with it: the
//! coded bytes per estimated byte stay within a few per cent across the bounds of one
//! surface (0.73–0.80 on a 400x400 tile's candidates under `--bytes 2750`, 0.65–0.86 on
//! the LIDAR DEM's within 0.5 m), and the searches scale it by the ratio of a coded
//! candidate.

use super::corrections::BLOCK;

/// Symbols of [`estimate_bits`]: magnitudes 0 to 7 and an escape for 8 and more.
const EST_SYMBOLS: usize = 9;
/// Contexts of [`estimate_bits`]: west and north clipped to `−2..=2`, north-west and
/// north-east to `−1..=1`, and the farther sum of [`context`] clipped to `−2..=2`.
const EST_CONTEXTS: usize = 5 * 5 * 3 * 3 * 5;

/// `log2 Γ(x)` for `x ≥ 0.5` (Stirling's series past 8, the recurrence below it).
fn log2_gamma(mut x: f64) -> f64 {
    let mut shift = 0.0;
    while x < 8.0 {
        shift -= x.ln();
        x += 1.0;
    }
    let inv = 1.0 / x;
    let inv2 = inv * inv;
    let ln = (x - 0.5) * x.ln() - x
        + 0.918_938_533_204_672_8
        + inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 / 1260.0));
    (ln + shift) * std::f64::consts::LOG2_E
}

/// Counts below which [`kt_bits`] reads `log2 Γ` from a table.
const KT_TABLE: usize = 1 << 12;

/// `log2 Γ(n + 1/2) − log2 Γ(1/2)` and `log2 Γ(n + A/2) − log2 Γ(A/2)` (`A` the symbols)
/// for `n` below [`KT_TABLE`].
fn kt_tables() -> &'static (Vec<f64>, Vec<f64>) {
    static T: std::sync::OnceLock<(Vec<f64>, Vec<f64>)> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let a = EST_SYMBOLS as f64 / 2.0;
        let (mut one, mut all) = (vec![0.0; KT_TABLE], vec![0.0; KT_TABLE]);
        for n in 1..KT_TABLE {
            let x = (n - 1) as f64;
            one[n] = one[n - 1] + (x + 0.5).log2();
            all[n] = all[n - 1] + (x + a).log2();
        }
        (one, all)
    })
}

/// The code length (bits) of an adaptive Krichevsky–Trofimov code of symbols with these
/// final counts: the same whatever their order.
fn kt_bits(counts: &[u32; EST_SYMBOLS]) -> f64 {
    let total: u32 = counts.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let (one, all) = kt_tables();
    let a = EST_SYMBOLS as f64 / 2.0;
    let lg = |n: u32, table: &[f64], base: f64| match table.get(n as usize) {
        Some(&v) => v,
        None => log2_gamma(f64::from(n) + base) - log2_gamma(base),
    };
    let mut bits = lg(total, all, a);
    for &n in counts {
        if n > 0 {
            bits -= lg(n, one, 0.5);
        }
    }
    bits
}

/// [`kt_bits`] of a binary decision.
fn kt_bits2(counts: &[u32; 2]) -> f64 {
    let total = counts[0] + counts[1];
    let lg = |n: u32| log2_gamma(f64::from(n) + 0.5) - log2_gamma(0.5);
    if total == 0 {
        return 0.0;
    }
    log2_gamma(f64::from(total) + 1.0) - lg(counts[0]) - lg(counts[1])
}

/// A quick estimate of the bits of a layer as [`Model::Blocks`] codes it, from its
/// multiples in `plane` (a `rows` x `cols` grid with a border of zeros two rows above and
/// two columns either side, as [`Plane`]; voids hold 0 and are skipped where `void` says):
/// the block flags and, in the flagged blocks, each valid cell's magnitude (to 7, then an
/// escape and an Elias-gamma remainder) by a KT code in a context of its near and
/// farther neighbours, and a bit for each sign. Not the coder's size but a figure that
/// moves with it (within a few per cent of a constant multiple across the bounds of one
/// surface), for the searches to choose the few candidates they code.
#[cfg(test)]
pub(crate) fn estimate_bits(plane: &[i32], rows: usize, cols: usize, void: Option<&[bool]>) -> f64 {
    let nonzero: Vec<usize> = (0..plane.len()).filter(|&i| plane[i] != 0).collect();
    estimate_bits_of(plane, &nonzero, rows, cols, void)
}

/// [`estimate_bits`] of a `plane` whose nonzero multiples sit at the indices `nonzero`
/// (ascending): only the cells whose context holds a nonzero neighbour are visited, the
/// rest of the flagged blocks' valid cells counted as zeros in the all-zero context.
pub(crate) fn estimate_bits_of(
    plane: &[i32],
    nonzero: &[usize],
    rows: usize,
    cols: usize,
    void: Option<&[bool]>,
) -> f64 {
    let width = cols + 4;
    debug_assert_eq!(plane.len(), (rows + 2) * width);
    let at = |r: usize, c: usize| (r + 2) * width + c + 2;
    let cell = |i: usize| (i / width - 2, i % width - 2);
    let bcols = cols.div_ceil(BLOCK);
    let brows = rows.div_ceil(BLOCK);
    let mut flags = vec![false; brows * bcols];
    for &i in nonzero {
        let (r, c) = cell(i);
        flags[(r / BLOCK) * bcols + c / BLOCK] = true;
    }
    let mut flag_counts = [[0u32; 2]; 4];
    // Valid cells in the flagged blocks.
    let mut flagged_cells = 0u64;
    for br in 0..brows {
        for bc in 0..bcols {
            let w = bc > 0 && flags[br * bcols + bc - 1];
            let n = br > 0 && flags[(br - 1) * bcols + bc];
            let f = flags[br * bcols + bc];
            flag_counts[usize::from(w) + 2 * usize::from(n)][usize::from(f)] += 1;
            if f {
                let (r0, r1) = (br * BLOCK, ((br + 1) * BLOCK).min(rows));
                let (c0, c1) = (bc * BLOCK, ((bc + 1) * BLOCK).min(cols));
                flagged_cells += match void {
                    None => ((r1 - r0) * (c1 - c0)) as u64,
                    Some(v) => (r0..r1)
                        .map(|r| {
                            v[r * cols + c0..r * cols + c1]
                                .iter()
                                .filter(|&&x| !x)
                                .count()
                        })
                        .sum::<usize>() as u64,
                };
            }
        }
    }
    let c2 = |v: i32| (v.clamp(-2, 2) + 2) as usize;
    let c1 = |v: i32| (v.clamp(-1, 1) + 1) as usize;
    let context = |i: usize| {
        let (w, ww) = (plane[i - 1], plane[i - 2]);
        let up = &plane[i - width - 2..i - width + 3];
        let far = ww + plane[i - 2 * width] + up[0] + up[4];
        (((c2(w) * 5 + c2(up[2])) * 3 + c1(up[1])) * 3 + c1(up[3])) * 5 + c2(far)
    };
    // The context of a cell whose neighbours are all zero.
    let quiet = (((c2(0) * 5 + c2(0)) * 3 + c1(0)) * 3 + c1(0)) * 5 + c2(0);
    // The cells whose symbol or context is not a zero in `quiet`: the nonzero ones and
    // the cells whose context reads them, each once (marked in `seen`).
    const READERS: [(usize, isize); 8] = [
        (0, 1),
        (0, 2),
        (1, -2),
        (1, -1),
        (1, 0),
        (1, 1),
        (1, 2),
        (2, 0),
    ];
    let mut loud: Vec<usize> = Vec::with_capacity(nonzero.len() * 9);
    let mut seen = vec![false; plane.len()];
    let mut mark = |j: usize| {
        if !std::mem::replace(&mut seen[j], true) {
            loud.push(j);
        }
    };
    for &i in nonzero {
        let (r, c) = cell(i);
        mark(i);
        for (dr, dc) in READERS {
            let (rr, cc) = (r + dr, c as isize + dc);
            if rr < rows && cc >= 0 && (cc as usize) < cols {
                mark(at(rr, cc as usize));
            }
        }
    }
    let mut counts = vec![[0u32; EST_SYMBOLS]; EST_CONTEXTS];
    let mut extra = 0u64;
    let top = EST_SYMBOLS as u32 - 1;
    let mut visited = 0u64;
    for i in loud {
        let (r, c) = cell(i);
        if !flags[(r / BLOCK) * bcols + c / BLOCK] || void.is_some_and(|v| v[r * cols + c]) {
            continue;
        }
        visited += 1;
        let m = plane[i].unsigned_abs();
        counts[context(i)][m.min(top) as usize] += 1;
        extra += u64::from(m > 0);
        if m >= top {
            let x = m - top + 1;
            extra += u64::from(2 * (31 - x.leading_zeros()) + 1);
        }
    }
    counts[quiet][0] += u32::try_from(flagged_cells - visited).unwrap_or(u32::MAX);
    extra as f64
        + flag_counts.iter().map(kt_bits2).sum::<f64>()
        + counts.iter().map(kt_bits).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log2_gamma_meets_known_values() {
        let pi = std::f64::consts::PI;
        for (x, g) in [
            (0.5, pi.sqrt()),
            (1.0, 1.0),
            (5.0, 24.0),
            (4.5, 11.631_728_396_567_45),
            (30.0, 8.841_761_993_739_7e30),
        ] {
            let got = log2_gamma(x);
            assert!(
                (got - g.log2()).abs() < 1e-9 * g.log2().abs().max(1.0),
                "{x}: {got} against {}",
                g.log2()
            );
        }
    }

    #[test]
    fn kt_bits_are_the_sequential_code_length_in_any_order() {
        // The adaptive KT code of a sequence: each symbol costs
        // -log2((n_s + 1/2) / (n + A/2)) with the counts before it.
        let sequential = |seq: &[usize]| {
            let mut counts = [0u32; EST_SYMBOLS];
            let mut bits = 0.0;
            for (n, &s) in seq.iter().enumerate() {
                let p = (f64::from(counts[s]) + 0.5) / (n as f64 + EST_SYMBOLS as f64 / 2.0);
                bits -= p.log2();
                counts[s] += 1;
            }
            (bits, counts)
        };
        let a: Vec<usize> = (0..5000)
            .map(|i| [0, 0, 0, 1, 0, 2, 0, 8, 1, 0][i % 10])
            .collect();
        let mut b = a.clone();
        b.reverse();
        b.rotate_left(1234);
        let (sa, ca) = sequential(&a);
        let (sb, cb) = sequential(&b);
        assert_eq!(ca, cb);
        assert!((sa - sb).abs() < 1e-6 * sa, "{sa} {sb}");
        assert!(
            (kt_bits(&ca) - sa).abs() < 1e-6 * sa,
            "{} {sa}",
            kt_bits(&ca)
        );
        // Past the table too.
        let big: Vec<usize> = (0..20_000).map(|i| usize::from(i % 7 == 0)).collect();
        let (s, c) = sequential(&big);
        assert!((kt_bits(&c) - s).abs() < 1e-6 * s, "{} {s}", kt_bits(&c));
    }

    /// A `rows` x `cols` plane of multiples with the border [`estimate_bits`] reads.
    fn plane(rows: usize, cols: usize, k: impl Fn(usize, usize) -> i32) -> Vec<i32> {
        let w = cols + 4;
        let mut p = vec![0; (rows + 2) * w];
        for r in 0..rows {
            for c in 0..cols {
                p[(r + 2) * w + c + 2] = k(r, c);
            }
        }
        p
    }

    #[test]
    fn estimates_grow_with_the_corrections_and_skip_clean_blocks() {
        let (rows, cols) = (96, 80);
        let noise = |r: usize, c: usize| ((r * 7919 + c * 104_729) % 13) as i32;
        let none = plane(rows, cols, |_, _| 0);
        let sparse = plane(rows, cols, |r, c| i32::from(noise(r, c) == 0));
        let dense = plane(rows, cols, |r, c| noise(r, c) % 5 - 2);
        let wide = plane(rows, cols, |r, c| 6 * (noise(r, c) % 5 - 2));
        let (e0, e1, e2, e3) = (
            estimate_bits(&none, rows, cols, None),
            estimate_bits(&sparse, rows, cols, None),
            estimate_bits(&dense, rows, cols, None),
            estimate_bits(&wide, rows, cols, None),
        );
        // Only the flags of a clean layer: a few bits, not one a cell.
        assert!(e0 < 16.0, "{e0}");
        assert!(e0 < e1 && e1 < e2 && e2 < e3, "{e0} {e1} {e2} {e3}");
        // A layer whose corrections sit in one block pays for that block's cells only.
        let one = plane(rows, cols, |r, c| {
            i32::from(r < 32 && c < 32 && noise(r, c) < 6)
        });
        let all = plane(rows, cols, |r, c| i32::from(noise(r, c) < 6));
        let (b1, ball) = (
            estimate_bits(&one, rows, cols, None),
            estimate_bits(&all, rows, cols, None),
        );
        assert!(b1 < ball / 4.0, "{b1} {ball}");
        // Void cells are not counted.
        let void: Vec<bool> = (0..rows * cols).map(|i| i % cols >= 40).collect();
        let half = estimate_bits(&all, rows, cols, Some(&void));
        assert!(half < 0.6 * ball && half > 0.4 * ball, "{half} {ball}");
    }

    /// The estimate as first written: every cell of the flagged blocks visited.
    fn dense_estimate(plane: &[i32], rows: usize, cols: usize, void: Option<&[bool]>) -> f64 {
        let width = cols + 4;
        debug_assert_eq!(plane.len(), (rows + 2) * width);
        let at = |r: usize, c: usize| (r + 2) * width + c + 2;
        let bcols = cols.div_ceil(BLOCK);
        let brows = rows.div_ceil(BLOCK);
        let mut flags = vec![false; brows * bcols];
        for r in 0..rows {
            let line = &plane[at(r, 0)..at(r, 0) + cols];
            for (bc, chunk) in line.chunks(BLOCK).enumerate() {
                let f = &mut flags[(r / BLOCK) * bcols + bc];
                *f = *f || chunk.iter().any(|&x| x != 0);
            }
        }
        let mut flag_counts = [[0u32; 2]; 4];
        for br in 0..brows {
            for bc in 0..bcols {
                let w = bc > 0 && flags[br * bcols + bc - 1];
                let n = br > 0 && flags[(br - 1) * bcols + bc];
                let f = flags[br * bcols + bc];
                flag_counts[usize::from(w) + 2 * usize::from(n)][usize::from(f)] += 1;
            }
        }
        let mut counts = vec![[0u32; EST_SYMBOLS]; EST_CONTEXTS];
        let mut extra = 0u64;
        let c2 = |v: i32| (v.clamp(-2, 2) + 2) as usize;
        let c1 = |v: i32| (v.clamp(-1, 1) + 1) as usize;
        let top = EST_SYMBOLS as u32 - 1;
        for r in 0..rows {
            for bc in (0..bcols).filter(|&bc| flags[(r / BLOCK) * bcols + bc]) {
                for c in bc * BLOCK..((bc + 1) * BLOCK).min(cols) {
                    if void.is_some_and(|v| v[r * cols + c]) {
                        continue;
                    }
                    let i = at(r, c);
                    let (w, ww) = (plane[i - 1], plane[i - 2]);
                    let up = &plane[i - width - 2..i - width + 3];
                    let far = ww + plane[i - 2 * width] + up[0] + up[4];
                    let ctx =
                        (((c2(w) * 5 + c2(up[2])) * 3 + c1(up[1])) * 3 + c1(up[3])) * 5 + c2(far);
                    let m = plane[i].unsigned_abs();
                    counts[ctx][m.min(top) as usize] += 1;
                    extra += u64::from(m > 0);
                    if m >= top {
                        let x = m - top + 1;
                        extra += u64::from(2 * (31 - x.leading_zeros()) + 1);
                    }
                }
            }
        }
        extra as f64
            + flag_counts.iter().map(kt_bits2).sum::<f64>()
            + counts.iter().map(kt_bits).sum::<f64>()
    }

    #[test]
    fn the_sparse_estimate_is_the_dense_one() {
        let (rows, cols) = (77, 101);
        for (seed, density) in [(1usize, 2usize), (2, 10), (3, 50), (4, 400), (5, 5000)] {
            let hash = |r: usize, c: usize| (r * 7919 + c * 104_729 + seed * 15_485_863) % 9973;
            let p = plane(rows, cols, |r, c| {
                let h = hash(r, c);
                if h % density == 0 {
                    (h % 23) as i32 - 11
                } else {
                    0
                }
            });
            let void: Vec<bool> = (0..rows * cols).map(|i| (i * 31) % 17 == 0).collect();
            for v in [None, Some(&void[..])] {
                let mut q = p.clone();
                if let Some(v) = v {
                    for r in 0..rows {
                        for c in 0..cols {
                            if v[r * cols + c] {
                                q[(r + 2) * (cols + 4) + c + 2] = 0;
                            }
                        }
                    }
                }
                let (a, b) = (
                    estimate_bits(&q, rows, cols, v),
                    dense_estimate(&q, rows, cols, v),
                );
                assert_eq!(a.to_bits(), b.to_bits(), "density {density}: {a} {b}");
            }
        }
    }
}
