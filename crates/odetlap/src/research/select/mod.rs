//! Point selection: the initial set (paper 4.1) and the greedy refinement (4.2, 4.3).

mod greedy;
mod lattice;
mod lsc;
mod random;
mod tin;
mod vix;

pub(crate) use greedy::worst_cells;
pub(crate) use random::random_cells;
pub(crate) use tin::tin_cells;

use crate::config::research::InitialSelection;
use crate::grid::Grid;

/// Chooses `count` distinct valid cells of `grid` as the initial point set.
pub(crate) fn initial(grid: &Grid, how: InitialSelection, count: usize, seed: u64) -> Vec<usize> {
    match how {
        InitialSelection::Random => random_cells(grid, count, seed),
        InitialSelection::Lattice => lattice::lattice_cells(grid, count, seed),
        InitialSelection::LevelSets { slice } => lsc::lsc_cells(grid, count, slice, seed),
        InitialSelection::Visibility => vix::vix_cells(grid, count, seed),
        InitialSelection::Tin | InitialSelection::TinBreadthFirst => {
            let bfs = how == InitialSelection::TinBreadthFirst;
            let mut cells = tin_cells(grid, count, bfs);
            cells.sort_unstable();
            cells
        }
    }
}
