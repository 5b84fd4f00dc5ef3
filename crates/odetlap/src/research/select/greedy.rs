//! Greedy refinement with a forbidden zone (paper 4.2 and 4.3): the cells of largest
//! absolute vertical error, skipping any within the zone of a cell taken in the same round.

use crate::grid::Grid;

/// Up to `k` cells not yet in the set, in descending order of `|approx − original|`, such
/// that no two are within Chebyshev distance `zone` of each other (`zone = 0`: no zone).
///
/// Ties are broken by the lower row-major index, so the choice is deterministic. Void
/// cells and cells with `taken[i]` are never chosen.
pub(crate) fn worst_cells(
    original: &Grid,
    approx: &[f64],
    taken: &[bool],
    k: usize,
    zone: usize,
) -> Vec<usize> {
    let cols = original.cols();
    let mut candidates: Vec<(f64, usize)> = original
        .values()
        .iter()
        .zip(approx)
        .enumerate()
        .filter(|&(i, (o, _))| !o.is_nan() && !taken[i])
        .map(|(i, (o, a))| ((a - o).abs(), i))
        .collect();
    let order = |a: &(f64, usize), b: &(f64, usize)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
    // Only the head of the order is ever scanned: sort the worst `head` candidates, and
    // widen the head (the choice is the same as with a full sort) if the zone rejects too
    // many of them.
    let mut head = (8 * k + 64).min(candidates.len());
    loop {
        if head < candidates.len() {
            candidates.select_nth_unstable_by(head, order);
        }
        candidates[..head].sort_unstable_by(order);
        let mut chosen: Vec<usize> = Vec::with_capacity(k);
        for &(_, i) in &candidates[..head] {
            if chosen.len() == k {
                break;
            }
            let (r, c) = (i / cols, i % cols);
            let clear = zone == 0
                || chosen.iter().all(|&j| {
                    let (rj, cj) = (j / cols, j % cols);
                    r.abs_diff(rj).max(c.abs_diff(cj)) > zone
                });
            if clear {
                chosen.push(i);
            }
        }
        if chosen.len() == k || head == candidates.len() {
            return chosen;
        }
        head = (head * 4).min(candidates.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition: every candidate in order, no head.
    fn by_full_sort(g: &Grid, approx: &[f64], taken: &[bool], k: usize, zone: usize) -> Vec<usize> {
        let cols = g.cols();
        let mut all: Vec<(f64, usize)> = (0..g.len())
            .filter(|&i| !g.values()[i].is_nan() && !taken[i])
            .map(|i| ((approx[i] - g.values()[i]).abs(), i))
            .collect();
        all.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut chosen: Vec<usize> = Vec::new();
        for (_, i) in all {
            let far = |&j: &usize| {
                (i / cols)
                    .abs_diff(j / cols)
                    .max((i % cols).abs_diff(j % cols))
                    > zone
            };
            if chosen.len() < k && (zone == 0 || chosen.iter().all(far)) {
                chosen.push(i);
            }
        }
        chosen
    }

    #[test]
    fn the_head_chooses_what_a_full_sort_would() {
        // Coarse errors (many ties), voids and taken cells; zones wide enough that the
        // first head runs out.
        let g = Grid::from_fn(
            60,
            70,
            |r, c| if (r * 7 + c) % 23 == 0 { f64::NAN } else { 0.0 },
        );
        let approx: Vec<f64> = (0..g.len()).map(|i| ((i * 7919) % 97 / 5) as f64).collect();
        let taken: Vec<bool> = (0..g.len()).map(|i| i % 31 == 0).collect();
        for (k, zone) in [
            (0, 0),
            (1, 0),
            (10, 0),
            (10, 3),
            (40, 6),
            (200, 2),
            (100, 9),
            (5000, 0),
        ] {
            assert_eq!(
                worst_cells(&g, &approx, &taken, k, zone),
                by_full_sort(&g, &approx, &taken, k, zone),
                "k {k}, zone {zone}"
            );
        }
    }

    #[test]
    fn takes_the_worst_and_respects_the_zone() {
        // Error grows to the right and downwards; the worst cell is the last one.
        let g = Grid::from_fn(10, 10, |_, _| 0.0);
        let approx: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let taken = vec![false; 100];
        let no_zone = worst_cells(&g, &approx, &taken, 3, 0);
        assert_eq!(no_zone, vec![99, 98, 97]);
        let zoned = worst_cells(&g, &approx, &taken, 3, 2);
        assert_eq!(zoned[0], 99);
        for (a, &i) in zoned.iter().enumerate() {
            for &j in &zoned[a + 1..] {
                let d = (i / 10).abs_diff(j / 10).max((i % 10).abs_diff(j % 10));
                assert!(d > 2, "{i} and {j} are {d} apart");
            }
        }
        // 99 (9,9) forbids rows/cols 7..9; next worst allowed is 96 (9,6).
        assert_eq!(zoned[1], 96);
    }

    #[test]
    fn skips_voids_and_taken_cells() {
        let g = Grid::from_fn(3, 3, |r, _| if r == 2 { f64::NAN } else { 0.0 });
        let approx: Vec<f64> = (0..9).map(|i| i as f64).collect();
        let mut taken = vec![false; 9];
        taken[5] = true;
        assert_eq!(worst_cells(&g, &approx, &taken, 10, 0), vec![4, 3, 2, 1, 0]);
    }
}
