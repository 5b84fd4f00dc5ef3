//! Level-set components (paper 4.1.4): elevation slices, their 8-connected components,
//! and a selection that favours the lowest and highest slices.
//!
//! Slice `s` holds the valid cells with `h_min + s·step ≤ h < h_min + (s+1)·step`. The
//! paper gives the ingredients of the selection probability (the slices' areas and an
//! importance highest at the extreme slices, falling uniformly toward the middle one) but
//! not the formula. Our choice (also in `docs/algorithm.md`):
//!
//! - slice importance `1 + |s − mid| / mid` (2 at both ends, 1 in the middle), `mid =
//!   (S − 1)/2` for S slices;
//! - first, up to half of the points go one to a component, in descending order of slice
//!   importance × component area (so the extreme slices' components come first);
//! - the rest are shared among slices in proportion to importance × area, and within a
//!   slice among its components in proportion to area (largest remainders, never more
//!   points than cells); cells are drawn at random (seeded) within each component.
//!
//! So small, isolated components at the extremes — peaks, pits, plateaus — get points of
//! their own, which is what the strategy is for.

use crate::grid::Grid;
use rand::rngs::Xoshiro256PlusPlus;
use rand::SeedableRng;

/// Shares `total` among `weights` in proportion, capped by `caps` (largest remainders,
/// ties to the lower index).
fn share(total: usize, weights: &[f64], caps: &[usize]) -> Vec<usize> {
    let mut out = vec![0usize; weights.len()];
    let mut left = total.min(caps.iter().sum());
    while left > 0 {
        let open: Vec<usize> = (0..weights.len())
            .filter(|&i| out[i] < caps[i] && weights[i] > 0.0)
            .collect();
        if open.is_empty() {
            break;
        }
        let wsum: f64 = open.iter().map(|&i| weights[i]).sum();
        let mut rem: Vec<(f64, usize)> = Vec::new();
        let mut given = 0;
        for &i in &open {
            let exact = left as f64 * weights[i] / wsum;
            let whole = (exact.floor() as usize).min(caps[i] - out[i]);
            out[i] += whole;
            given += whole;
            rem.push((exact - exact.floor(), i));
        }
        left -= given;
        rem.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for &(_, i) in &rem {
            if left == 0 {
                break;
            }
            if out[i] < caps[i] {
                out[i] += 1;
                left -= 1;
            }
        }
    }
    out
}

/// The 8-connected components of the slices: `(slice, cells)` for each component.
fn components(grid: &Grid, step: f64) -> (usize, Vec<(usize, Vec<usize>)>) {
    let (rows, cols) = (grid.rows(), grid.cols());
    let (lo, hi) = grid.range().expect("the caller checked for valid cells");
    let slices = (((hi - lo) / step).floor() as usize + 1).max(1);
    let slice_of = |v: f64| (((v - lo) / step).floor() as usize).min(slices - 1);
    let mut seen = vec![false; grid.len()];
    let mut comps = Vec::new();
    let mut stack = Vec::new();
    for start in 0..grid.len() {
        if seen[start] || !grid.is_valid(start) {
            continue;
        }
        let s = slice_of(grid.values()[start]);
        let mut cells = Vec::new();
        seen[start] = true;
        stack.push(start);
        while let Some(k) = stack.pop() {
            cells.push(k);
            let (r, c) = ((k / cols) as i64, (k % cols) as i64);
            for dr in -1..=1i64 {
                for dc in -1..=1i64 {
                    let (nr, nc) = (r + dr, c + dc);
                    if nr < 0 || nc < 0 || nr >= rows as i64 || nc >= cols as i64 {
                        continue;
                    }
                    let n = nr as usize * cols + nc as usize;
                    if !seen[n] && grid.is_valid(n) && slice_of(grid.values()[n]) == s {
                        seen[n] = true;
                        stack.push(n);
                    }
                }
            }
        }
        cells.sort_unstable();
        comps.push((s, cells));
    }
    (slices, comps)
}

/// `count` distinct valid cells chosen by level-set components with slices `step` high
/// (grid units; `None`: a twentieth of the elevation range). Ascending order.
///
/// The caller guarantees `count <= grid.valid_count()`.
pub(crate) fn lsc_cells(grid: &Grid, count: usize, step: Option<f64>, seed: u64) -> Vec<usize> {
    let (lo, hi) = grid.range().expect("the caller checked for valid cells");
    let step = step.unwrap_or((hi - lo) / 20.0).max(f64::MIN_POSITIVE);
    let (slices, comps) = components(grid, step);
    let mid = (slices as f64 - 1.0) / 2.0;
    let importance = |s: usize| {
        if mid > 0.0 {
            1.0 + (s as f64 - mid).abs() / mid
        } else {
            1.0
        }
    };
    let mut area = vec![0usize; slices];
    for (s, cells) in &comps {
        area[*s] += cells.len();
    }
    // One point each for the most important components, up to half the budget.
    let mut order: Vec<usize> = (0..comps.len()).collect();
    let key = |i: usize| importance(comps[i].0) * comps[i].1.len() as f64;
    order.sort_by(|&a, &b| {
        key(b)
            .total_cmp(&key(a))
            .then(comps[a].1[0].cmp(&comps[b].1[0]))
    });
    let mut given = vec![0usize; comps.len()];
    for &i in order.iter().take(count / 2) {
        given[i] = 1;
    }
    let first: usize = given.iter().sum();
    // The rest by slice, then by component.
    let mut room = vec![0usize; slices];
    for (i, (s, cells)) in comps.iter().enumerate() {
        room[*s] += cells.len() - given[i];
    }
    let weights: Vec<f64> = (0..slices)
        .map(|s| importance(s) * area[s] as f64)
        .collect();
    let per_slice = share(count - first, &weights, &room);
    for (s, &quota) in per_slice.iter().enumerate() {
        let mine: Vec<usize> = (0..comps.len()).filter(|&i| comps[i].0 == s).collect();
        let caps: Vec<usize> = mine.iter().map(|&i| comps[i].1.len() - given[i]).collect();
        let w: Vec<f64> = caps.iter().map(|&c| c as f64).collect();
        for (k, extra) in share(quota, &w, &caps).into_iter().enumerate() {
            given[mine[k]] += extra;
        }
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut chosen = Vec::with_capacity(count);
    for (i, (_, cells)) in comps.iter().enumerate() {
        chosen.extend(
            rand::seq::index::sample(&mut rng, cells.len(), given[i])
                .into_iter()
                .map(|k| cells[k]),
        );
    }
    chosen.sort_unstable();
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_plateaus_get_points() {
        // Two small plateaus (one high, one low) on a sloping plain.
        let g = Grid::from_fn(40, 40, |r, c| {
            if (5..9).contains(&r) && (5..9).contains(&c) {
                1000.0
            } else if (30..33).contains(&r) && (30..33).contains(&c) {
                0.0
            } else {
                400.0 + r as f64 + c as f64
            }
        });
        let cells = lsc_cells(&g, 30, Some(50.0), 1);
        assert_eq!(cells.len(), 30);
        let on = |rr: std::ops::Range<usize>, cc: std::ops::Range<usize>| {
            cells
                .iter()
                .filter(|&&k| rr.contains(&(k / 40)) && cc.contains(&(k % 40)))
                .count()
        };
        assert!(on(5..9, 5..9) >= 1, "the high plateau");
        assert!(on(30..33, 30..33) >= 1, "the low plateau");
        assert!(cells.windows(2).all(|w| w[0] < w[1]), "distinct");
    }

    #[test]
    fn shares_respect_caps_and_total() {
        assert_eq!(share(10, &[1.0, 1.0], &[3, 100]), vec![3, 7]);
        assert_eq!(
            share(5, &[2.0, 1.0, 1.0], &[10, 10, 10])
                .iter()
                .sum::<usize>(),
            5
        );
        assert_eq!(share(50, &[1.0, 1.0], &[3, 4]), vec![3, 4]);
    }

    #[test]
    fn every_valid_cell_can_be_taken() {
        let mut g = Grid::from_fn(12, 9, |r, c| ((r * 31 + c * 17) % 23) as f64);
        g.values_mut()[3] = f64::NAN;
        let n = g.valid_count();
        let cells = lsc_cells(&g, n, None, 2);
        assert_eq!(cells.len(), n);
        assert!(cells.iter().all(|&k| g.is_valid(k)));
    }
}
