//! Random initial selection (paper 4.1.1), seeded for reproducible runs.

use crate::grid::Grid;
use rand::rngs::Xoshiro256PlusPlus;
use rand::SeedableRng;

/// `count` distinct valid cells drawn uniformly, in ascending index order.
///
/// The caller guarantees `count <= grid.valid_count()`.
pub(crate) fn random_cells(grid: &Grid, count: usize, seed: u64) -> Vec<usize> {
    let valid: Vec<usize> = (0..grid.len()).filter(|&i| grid.is_valid(i)).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut chosen: Vec<usize> = rand::seq::index::sample(&mut rng, valid.len(), count)
        .into_iter()
        .map(|k| valid[k])
        .collect();
    chosen.sort_unstable();
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distinct_valid_and_reproducible() {
        let g = Grid::from_fn(20, 30, |r, c| if (r + c) % 3 == 0 { f64::NAN } else { 1.0 });
        let a = random_cells(&g, 150, 9);
        assert_eq!(a.len(), 150);
        assert!(a.windows(2).all(|w| w[0] < w[1]), "sorted and distinct");
        assert!(a.iter().all(|&i| g.is_valid(i)));
        assert_eq!(a, random_cells(&g, 150, 9));
        assert_ne!(a, random_cells(&g, 150, 10));
    }
}
