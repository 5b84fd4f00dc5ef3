//! The elevation grid: row-major `f64` cells, NaN marks a void (nodata) cell.

use crate::error::{Error, Result};

/// A rectangular elevation grid in row-major order (row 0 is the top, north, row).
///
/// Void cells (nodata) are `NaN`; every other value must be finite.
///
/// ```
/// use odetlap::Grid;
///
/// let mut grid = Grid::from_fn(3, 4, |r, c| (10 * r + c) as f64);
/// grid.values_mut()[5] = f64::NAN; // a void at row 1, column 1
/// assert_eq!((grid.rows(), grid.cols(), grid.valid_count()), (3, 4, 11));
/// assert_eq!(grid.get(2, 3), 23.0);
/// assert_eq!(grid.range(), Some((0.0, 23.0)));
/// assert!(!grid.is_valid(5) && grid.void_mask()[5]);
/// assert_eq!((grid.len(), grid.is_empty()), (12, false));
/// assert_eq!(grid.values()[4], 10.0);
/// assert_eq!(grid.into_values().len(), 12);
/// assert!(Grid::new(2, 2, vec![0.0; 3]).is_err()); // 4 values needed
/// assert!(Grid::new(1, 2, vec![0.0, f64::INFINITY]).is_err()); // voids are NaN
/// ```
///
/// The accessors each do what this example shows; [`Grid::from_fn`] and
/// [`Grid::new`] are the two ways to make one.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    rows: usize,
    cols: usize,
    values: Vec<f64>,
}

impl Grid {
    /// Builds a grid from row-major values.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] when `values.len() != rows * cols` or a value is infinite.
    pub fn new(rows: usize, cols: usize, values: Vec<f64>) -> Result<Self> {
        let n = rows
            .checked_mul(cols)
            .ok_or_else(|| Error::input(format!("grid {rows}x{cols} is too large")))?;
        if values.len() != n {
            return Err(Error::input(format!(
                "grid {rows}x{cols} needs {n} values, got {}",
                values.len()
            )));
        }
        if let Some(i) = values.iter().position(|v| v.is_infinite()) {
            return Err(Error::input(format!(
                "cell (row {}, col {}) is infinite",
                i / cols,
                i % cols
            )));
        }
        Ok(Self { rows, cols, values })
    }

    /// Builds a grid by calling `f(row, col)` for every cell.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> f64) -> Self {
        let mut values = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            for c in 0..cols {
                values.push(f(r, c));
            }
        }
        Self { rows, cols, values }
    }

    /// Checks that the grid can be compressed: at least 2x2 cells, sides that fit in 32
    /// bits, no infinite value, at least one valid cell.
    pub(crate) fn check_compressible(&self) -> Result<()> {
        if self.rows < 2 || self.cols < 2 {
            return Err(Error::input(format!(
                "grid is {}x{}; at least 2x2 cells are needed",
                self.rows, self.cols
            )));
        }
        if self.rows > u32::MAX as usize || self.cols > u32::MAX as usize {
            return Err(Error::input("grid dimensions must fit in 32 bits"));
        }
        if let Some(i) = self.values.iter().position(|v| v.is_infinite()) {
            return Err(Error::input(format!("cell {i} is infinite")));
        }
        if self.valid_count() == 0 {
            return Err(Error::input("every cell is void (nodata)"));
        }
        Ok(())
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// Number of cells, `rows * cols`.
    pub fn len(&self) -> usize {
        self.values.len()
    }
    /// True when the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
    /// Row-major values (NaN = void).
    pub fn values(&self) -> &[f64] {
        &self.values
    }
    /// Mutable row-major values.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }
    /// Consumes the grid, giving its values.
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }
    /// Value at `(row, col)`.
    ///
    /// # Panics
    /// When the cell is outside the grid.
    #[track_caller]
    pub fn get(&self, row: usize, col: usize) -> f64 {
        assert!(row < self.rows && col < self.cols, "cell outside the grid");
        self.values[row * self.cols + col]
    }
    /// True when cell `i` (row-major index) holds data.
    pub fn is_valid(&self, i: usize) -> bool {
        !self.values[i].is_nan()
    }
    /// Number of cells that hold data.
    pub fn valid_count(&self) -> usize {
        self.values.iter().filter(|v| !v.is_nan()).count()
    }
    /// Smallest and largest valid value, or `None` when every cell is void.
    pub fn range(&self) -> Option<(f64, f64)> {
        self.values
            .iter()
            .filter(|v| !v.is_nan())
            .fold(None, |acc, &v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })
    }
    /// The void mask: `true` where the cell is void.
    pub fn void_mask(&self) -> Vec<bool> {
        self.values.iter().map(|v| v.is_nan()).collect()
    }
}
