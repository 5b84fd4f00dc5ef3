//! Error figures between an original grid and its reconstruction, over valid cells only.

use crate::grid::Grid;

/// Vertical error of a reconstruction, in the grid's units (metres for DEMs): what
/// [`compare`] measures and [`Compressed::stats`](crate::Compressed::stats) reports.
///
/// ```
/// use odetlap::{compare, Grid};
///
/// let a = Grid::from_fn(1, 4, |_, c| c as f64);
/// let b = Grid::new(1, 4, vec![0.0, 1.5, 2.0, 2.5])?;
/// let s = compare(&a, &b);
/// assert_eq!((s.max_abs, s.mean_abs, s.cells), (0.5, 0.25, 4));
/// assert!((s.rms - 0.125_f64.sqrt()).abs() < 1e-15);
/// # Ok::<(), odetlap::Error>(())
/// ```
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// Root-mean-square error.
    pub rms: f64,
    /// Mean absolute error.
    pub mean_abs: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// Number of cells compared (cells valid in the original).
    pub cells: usize,
}

/// Compares `recon` with `original` over the cells valid in `original`.
///
/// A cell valid in the original but void in the reconstruction counts as an infinite
/// error: the reconstruction lost data.
///
/// ```
/// use odetlap::{compare, Grid};
///
/// let a = Grid::from_fn(2, 2, |r, c| (r + c) as f64);
/// let b = Grid::from_fn(2, 2, |r, c| (r + c) as f64 + if r == 1 && c == 1 { 2.0 } else { 0.0 });
/// let s = compare(&a, &b);
/// assert_eq!((s.max_abs, s.rms, s.cells), (2.0, 1.0, 4));
/// ```
///
/// # Panics
/// When the two grids differ in shape.
#[track_caller]
pub fn compare(original: &Grid, recon: &Grid) -> ErrorStats {
    assert!(
        original.rows() == recon.rows() && original.cols() == recon.cols(),
        "grids differ in shape"
    );
    compare_values(original.values(), recon.values())
}

/// [`compare`] on raw row-major slices of equal length.
#[track_caller]
pub(crate) fn compare_values(original: &[f64], recon: &[f64]) -> ErrorStats {
    assert_eq!(original.len(), recon.len(), "grids differ in size");
    let mut acc = StatsAccumulator::default();
    for (&o, &r) in original.iter().zip(recon) {
        acc.add(o, r);
    }
    acc.finish()
}

/// [`ErrorStats`] gathered cell by cell, in the order the cells are given (row-major for
/// the same figures as [`compare`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StatsAccumulator {
    sum_sq: f64,
    sum_abs: f64,
    max_abs: f64,
    cells: usize,
}

impl StatsAccumulator {
    /// Adds one cell: `o` original (NaN: void, skipped), `r` reconstruction (NaN where
    /// the original is valid: an infinite error).
    pub(crate) fn add(&mut self, o: f64, r: f64) {
        if o.is_nan() {
            return;
        }
        let e = if r.is_nan() {
            f64::INFINITY
        } else {
            (r - o).abs()
        };
        self.sum_sq += e * e;
        self.sum_abs += e;
        self.max_abs = self.max_abs.max(e);
        self.cells += 1;
    }

    /// Adds `n` valid cells, each with the error `e` (>= 0).
    pub(crate) fn add_cells(&mut self, e: f64, n: usize) {
        if n == 0 {
            return;
        }
        self.sum_sq += e * e * n as f64;
        self.sum_abs += e * n as f64;
        self.max_abs = self.max_abs.max(e);
        self.cells += n;
    }

    /// Adds the cells of `other` (gathered apart, e.g. on another tile): the figures of
    /// both sets of cells, as if `other`'s had been added after these.
    pub(crate) fn merge(&mut self, other: &StatsAccumulator) {
        self.sum_sq += other.sum_sq;
        self.sum_abs += other.sum_abs;
        self.max_abs = self.max_abs.max(other.max_abs);
        self.cells += other.cells;
    }

    /// The figures so far.
    pub(crate) fn finish(&self) -> ErrorStats {
        if self.cells == 0 {
            return ErrorStats::default();
        }
        ErrorStats {
            rms: (self.sum_sq / self.cells as f64).sqrt(),
            mean_abs: self.sum_abs / self.cells as f64,
            max_abs: self.max_abs,
            cells: self.cells,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_on_a_known_difference() {
        let a = Grid::new(2, 2, vec![0.0, 1.0, f64::NAN, 3.0]).unwrap();
        let b = Grid::new(2, 2, vec![1.0, 1.0, 100.0, 0.0]).unwrap();
        let s = compare(&a, &b);
        assert_eq!(s.cells, 3);
        assert!((s.rms - (10.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((s.mean_abs - 4.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.max_abs, 3.0);
    }

    #[test]
    fn a_lost_cell_is_an_infinite_error() {
        let a = Grid::new(1, 2, vec![0.0, 1.0]).unwrap();
        let b = Grid::new(1, 2, vec![0.0, f64::NAN]).unwrap();
        assert!(compare(&a, &b).max_abs.is_infinite());
    }
}
