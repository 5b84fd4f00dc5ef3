//! The stored point set: distinct cells in ascending row-major order, each with an
//! elevation quantised to a multiple of `z_step`.

use crate::error::{Error, Result};
use crate::grid::Grid;

/// A point set as stored in a file.
#[derive(Debug, Clone, PartialEq)]
pub struct PointSet {
    cells: Vec<usize>,
    values: Vec<i64>,
    z_step: f64,
}

impl PointSet {
    /// Builds a point set from its parts.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] when the lengths differ, cells are not strictly ascending,
    /// or `z_step` is not finite and positive.
    pub fn new(cells: Vec<usize>, values: Vec<i64>, z_step: f64) -> Result<Self> {
        if cells.len() != values.len() {
            return Err(Error::input("point cells and values differ in number"));
        }
        if !cells.windows(2).all(|w| w[0] < w[1]) {
            return Err(Error::input("point cells must be strictly ascending"));
        }
        if !(z_step.is_finite() && z_step > 0.0) {
            return Err(Error::input(format!("z_step must be > 0 (was {z_step})")));
        }
        Ok(Self {
            cells,
            values,
            z_step,
        })
    }

    /// The points at `cells` (ascending) of `grid`, values rounded to multiples of `z_step`.
    pub(crate) fn quantise(grid: &Grid, cells: Vec<usize>, z_step: f64) -> Result<Self> {
        let values: Vec<f64> = cells.iter().map(|&i| grid.values()[i]).collect();
        Self::from_values(cells, &values, z_step, "elevation")
    }

    /// The points at `cells` (ascending) with `values` rounded to multiples of `z_step`;
    /// `what` names the values in the error when one does not fit in 32 bits.
    pub(crate) fn from_values(
        cells: Vec<usize>,
        values: &[f64],
        z_step: f64,
        what: &str,
    ) -> Result<Self> {
        let values = values
            .iter()
            .map(|&v| {
                let q = (v / z_step).round();
                if q.abs() > i32::MAX as f64 {
                    Err(Error::input(format!(
                        "{what} {v} does not fit in 32 bits at step {z_step}"
                    )))
                } else {
                    Ok(q as i64)
                }
            })
            .collect::<Result<Vec<_>>>()?;
        Self::new(cells, values, z_step)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.cells.len()
    }
    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
    /// Row-major cell indices, ascending.
    pub fn cells(&self) -> &[usize] {
        &self.cells
    }
    /// Quantised values (multiples of [`Self::z_step`]).
    pub fn quantised(&self) -> &[i64] {
        &self.values
    }
    /// The quantisation step.
    pub fn z_step(&self) -> f64 {
        self.z_step
    }
    /// The points as the solver takes them: `(cell, elevation)`.
    pub fn solver_input(&self) -> Vec<(usize, f64)> {
        self.cells
            .iter()
            .zip(&self.values)
            .map(|(&c, &q)| (c, q as f64 * self.z_step))
            .collect()
    }
}
