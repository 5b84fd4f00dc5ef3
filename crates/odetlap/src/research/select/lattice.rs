//! A regular lattice of points (the paper's follow-up work): positions that cost almost
//! nothing to store.
//!
//! For a budget of N points on a rows x cols grid, the lattice has `m_r x m_c` nodes with
//! `m_c / m_r` close to `cols / rows` and `m_r·m_c ≤ N` as large as possible; node (i, j)
//! sits at row `round(i·(rows−1)/(m_r−1))`, column `round(j·(cols−1)/(m_c−1))`, so the
//! lattice reaches all four borders. Nodes on void cells are dropped. The points the
//! lattice leaves of the budget are drawn at random (seeded) from the other valid cells.

use super::random::random_cells;
use crate::grid::Grid;

/// Rows and columns of the lattice for `count` points: the most nodes whose row and
/// column spacings are within a factor 1.25 of each other (failing that, the most even
/// spacing), ties to the more even spacing.
fn shape(rows: usize, cols: usize, count: usize) -> (usize, usize) {
    let spacing = |m: usize, n: usize| {
        if m <= 1 {
            n as f64
        } else {
            (n - 1) as f64 / (m - 1) as f64
        }
    };
    let mut best: Option<((usize, usize), f64)> = None;
    let mut fallback: Option<((usize, usize), f64)> = None;
    for mr in 1..=rows.min(count) {
        let mc = (count / mr).clamp(1, cols);
        let ratio = spacing(mr, rows) / spacing(mc, cols);
        let skew = ratio.max(1.0 / ratio);
        if skew <= 1.25 {
            let better = match best {
                None => true,
                Some(((br, bc), bs)) => mr * mc > br * bc || (mr * mc == br * bc && skew < bs),
            };
            if better {
                best = Some(((mr, mc), skew));
            }
        }
        if fallback.is_none_or(|(_, fs)| skew < fs) {
            fallback = Some(((mr, mc), skew));
        }
    }
    best.or(fallback).map(|(s, _)| s).unwrap_or((1, 1))
}

fn place(i: usize, m: usize, n: usize) -> usize {
    if m <= 1 {
        0
    } else {
        ((i * (n - 1)) as f64 / (m - 1) as f64).round() as usize
    }
}

/// `count` distinct valid cells: a lattice, topped up at random. Ascending order.
///
/// The caller guarantees `count <= grid.valid_count()`.
pub(crate) fn lattice_cells(grid: &Grid, count: usize, seed: u64) -> Vec<usize> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let (mr, mc) = shape(rows, cols, count);
    let mut cells: Vec<usize> = (0..mr)
        .flat_map(|i| (0..mc).map(move |j| place(i, mr, rows) * cols + place(j, mc, cols)))
        .filter(|&k| grid.is_valid(k))
        .collect();
    cells.sort_unstable();
    cells.dedup();
    if cells.len() < count {
        // Draw the rest from the valid cells off the lattice.
        let mut rest = grid.clone();
        for &k in &cells {
            rest.values_mut()[k] = f64::NAN;
        }
        cells.extend(random_cells(&rest, count - cells.len(), seed));
        cells.sort_unstable();
    }
    cells
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_lattice_reaches_the_borders() {
        let g = Grid::from_fn(41, 81, |_, _| 0.0);
        let cells = lattice_cells(&g, 5 * 9, 1);
        assert_eq!(cells.len(), 45);
        let rows: std::collections::BTreeSet<usize> = cells.iter().map(|k| k / 81).collect();
        let cols: std::collections::BTreeSet<usize> = cells.iter().map(|k| k % 81).collect();
        assert_eq!(
            rows.into_iter().collect::<Vec<_>>(),
            vec![0, 10, 20, 30, 40]
        );
        assert_eq!(
            cols.into_iter().collect::<Vec<_>>(),
            (0..9).map(|j| j * 10).collect::<Vec<_>>()
        );
    }

    #[test]
    fn voids_and_remainders_are_filled_with_valid_cells() {
        let mut g = Grid::from_fn(30, 30, |_, _| 1.0);
        g.values_mut()[0] = f64::NAN; // a lattice node
        let cells = lattice_cells(&g, 50, 3);
        assert_eq!(cells.len(), 50);
        assert!(cells.iter().all(|&k| g.is_valid(k)));
        assert!(cells.windows(2).all(|w| w[0] < w[1]));
    }
}
