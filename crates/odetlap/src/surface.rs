//! Surfaces from scattered points and contour lines (paper section 3.1): known elevations
//! are rasterized onto the grid and the over-determined Laplacian system is solved once.
//!
//! Coordinates here are *cell coordinates*: `x` is the column and `y` the row of a cell's
//! centre (`(0, 0)` the centre of the top-left cell), both real numbers. Callers map
//! their map coordinates to these with the grid's geotransform.

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::solver::Solver;

/// Known elevations collected on a grid: every cell that receives one or more values
/// keeps their mean; [`KnownCells::approximate`] solves the ODETLAP system for the rest.
///
/// ```
/// use odetlap::surface::KnownCells;
///
/// let mut known = KnownCells::new(20, 30)?;
/// known.add_point(2.0, 3.0, 100.0)?;
/// known.add_point(25.0, 15.0, 140.0)?;
/// known.add_polyline(&[(0.0, 19.0, 120.0), (29.0, 19.0, 120.0)])?; // a contour line
/// let grid = known.approximate(0.01)?;
/// assert_eq!((grid.rows(), grid.cols()), (20, 30));
/// assert!((grid.get(3, 2) - 100.0).abs() < 1.0);
/// known.add_point(99.0, 5.0, 0.0)?; // outside: counted, not kept
/// assert_eq!(known.outside(), 1);
/// assert_eq!(known.cells()[0], (3 * 30 + 2, 100.0)); // row 3, column 2
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct KnownCells {
    rows: usize,
    cols: usize,
    sum: Vec<f64>,
    count: Vec<u32>,
    outside: usize,
}

impl KnownCells {
    /// An empty set on a `rows` x `cols` grid.
    pub fn new(rows: usize, cols: usize) -> Result<KnownCells> {
        if rows == 0 || cols == 0 {
            return Err(Error::config(format!("grid {rows}x{cols} is empty")));
        }
        let n = rows
            .checked_mul(cols)
            .ok_or_else(|| Error::config(format!("grid {rows}x{cols} is too large")))?;
        Ok(KnownCells {
            rows,
            cols,
            sum: vec![0.0; n],
            count: vec![0; n],
            outside: 0,
        })
    }

    /// The cell whose area holds the point, if inside the grid.
    fn cell_of(&self, x: f64, y: f64) -> Option<usize> {
        let (c, r) = ((x + 0.5).floor(), (y + 0.5).floor());
        (c >= 0.0 && r >= 0.0 && (c as usize) < self.cols && (r as usize) < self.rows)
            .then(|| r as usize * self.cols + c as usize)
    }

    /// Adds one known elevation at cell coordinates `(x, y)`. Points outside the grid are
    /// counted (see [`KnownCells::outside`]) and otherwise ignored.
    ///
    /// # Errors
    /// When a coordinate or `z` is not finite.
    pub fn add_point(&mut self, x: f64, y: f64, z: f64) -> Result<()> {
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(Error::input(format!("point ({x}, {y}, {z}) is not finite")));
        }
        match self.cell_of(x, y) {
            Some(i) => {
                self.sum[i] += z;
                self.count[i] += 1;
            }
            None => self.outside += 1,
        }
        Ok(())
    }

    /// Adds a polyline through `vertices` (cell coordinates and elevation): every cell the
    /// line passes through gets the elevation interpolated linearly along the line (the
    /// mean of it over the cell, when the line crosses a cell more than once). Close a
    /// contour by repeating its first vertex.
    ///
    /// # Errors
    /// When a coordinate or elevation is not finite.
    pub fn add_polyline(&mut self, vertices: &[(f64, f64, f64)]) -> Result<()> {
        if let Some(v) = vertices
            .iter()
            .find(|v| !(v.0.is_finite() && v.1.is_finite() && v.2.is_finite()))
        {
            return Err(Error::input(format!("vertex {v:?} is not finite")));
        }
        if vertices.len() == 1 {
            let (x, y, z) = vertices[0];
            return self.add_point(x, y, z);
        }
        // Each cell takes one value from the polyline: the mean of the samples in it.
        let mut mine: std::collections::BTreeMap<usize, (f64, u32)> = Default::default();
        let mut was_outside = false;
        for w in vertices.windows(2) {
            let ((x0, y0, z0), (x1, y1, z1)) = (w[0], w[1]);
            let len = (x1 - x0).hypot(y1 - y0);
            // The midpoints of quarter-cell pieces: every cell the segment crosses (a
            // corner clip of less than a quarter cell aside), each with the mean height of
            // the segment inside it.
            let steps = ((len * 4.0).ceil() as usize).max(1);
            for s in 0..steps {
                let t = (s as f64 + 0.5) / steps as f64;
                let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
                match self.cell_of(x, y) {
                    Some(i) => {
                        let e = mine.entry(i).or_insert((0.0, 0));
                        e.0 += z0 + (z1 - z0) * t;
                        e.1 += 1;
                        was_outside = false;
                    }
                    None => {
                        if !was_outside {
                            self.outside += 1;
                        }
                        was_outside = true;
                    }
                }
            }
        }
        for (i, (sum, n)) in mine {
            self.sum[i] += sum / n as f64;
            self.count[i] += 1;
        }
        Ok(())
    }

    /// How many points, or runs of a polyline, fell outside the grid.
    pub fn outside(&self) -> usize {
        self.outside
    }

    /// The known cells and their elevations, in cell order.
    pub fn cells(&self) -> Vec<(usize, f64)> {
        (0..self.sum.len())
            .filter(|&i| self.count[i] > 0)
            .map(|i| (i, self.sum[i] / self.count[i] as f64))
            .collect()
    }

    /// Solves the over-determined Laplacian system with smoothness weight `r` over the
    /// known cells: the approximated surface.
    ///
    /// # Errors
    /// When no cell is known, `r` is not positive, or the solve fails.
    pub fn approximate(&self, r: f64) -> Result<Grid> {
        let known = self.cells();
        if known.is_empty() {
            return Err(Error::input("no known elevation falls inside the grid"));
        }
        let mut solver = Solver::new(self.rows, self.cols, r)?;
        let z = solver.solve(&known)?;
        Grid::new(self.rows, self.cols, z)
    }
}

/// The cells (row, column) higher than all eight neighbours (the neighbours that exist, at
/// the border), ignoring voids.
///
/// ```
/// use odetlap::surface::local_maxima;
/// use odetlap::Grid;
///
/// let hill = Grid::from_fn(7, 9, |r, c| -((r as f64 - 2.0).powi(2) + (c as f64 - 6.0).powi(2)));
/// assert_eq!(local_maxima(&hill), vec![(2, 6)]);
/// ```
pub fn local_maxima(grid: &Grid) -> Vec<(usize, usize)> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let v = grid.get(r, c);
            if v.is_nan() {
                continue;
            }
            let higher = (r.saturating_sub(1)..(r + 2).min(rows))
                .flat_map(|rr| (c.saturating_sub(1)..(c + 2).min(cols)).map(move |cc| (rr, cc)))
                .filter(|&(rr, cc)| (rr, cc) != (r, c))
                .all(|(rr, cc)| {
                    let n = grid.get(rr, cc);
                    n.is_nan() || n < v
                });
            if higher {
                out.push((r, c));
            }
        }
    }
    out
}

/// The paper's Figure 2 input: four nested square contours centred on an `n` x `n` grid,
/// at elevations 1 to 4 from the outside in, as closed polylines in cell coordinates.
/// Their half-widths are 0.4, 0.3, 0.2 and 0.1 of `n` plus half a cell, so that for even
/// `n` the corners fall on cell centres.
///
/// ```
/// use odetlap::surface::{nested_squares, KnownCells};
///
/// let squares = nested_squares(16);
/// assert_eq!(squares.len(), 4);
/// assert_eq!(squares[0].first(), squares[0].last()); // closed
/// let mut known = KnownCells::new(16, 16)?;
/// for s in &squares {
///     known.add_polyline(s)?;
/// }
/// let surface = known.approximate(1.0)?; // the paper's Figure 2
/// assert!(surface.get(8, 8) > surface.get(1, 1));
/// # Ok::<(), odetlap::Error>(())
/// ```
pub fn nested_squares(n: usize) -> Vec<Vec<(f64, f64, f64)>> {
    let mid = (n as f64 - 1.0) / 2.0;
    (1..=4)
        .map(|k| {
            let h = ((0.5 - 0.1 * k as f64) * n as f64).round() + 0.5;
            let z = k as f64;
            vec![
                (mid - h, mid - h, z),
                (mid + h, mid - h, z),
                (mid + h, mid + h, z),
                (mid - h, mid + h, z),
                (mid - h, mid - h, z),
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_land_in_their_cells_and_share_by_mean() {
        let mut k = KnownCells::new(3, 4).unwrap();
        k.add_point(0.0, 0.0, 1.0).unwrap();
        k.add_point(2.4, 1.49, 5.0).unwrap();
        k.add_point(1.6, 1.0, 7.0).unwrap();
        k.add_point(9.0, 0.0, 1.0).unwrap();
        k.add_point(-0.6, 0.0, 1.0).unwrap();
        assert_eq!(k.cells(), vec![(0, 1.0), (6, 6.0)]);
        assert_eq!(k.outside(), 2);
        assert!(k.add_point(f64::NAN, 0.0, 1.0).is_err());
    }

    #[test]
    fn a_polyline_marks_every_cell_it_crosses_with_interpolated_heights() {
        let mut k = KnownCells::new(5, 10).unwrap();
        k.add_polyline(&[(0.0, 2.0, 0.0), (9.0, 2.0, 9.0)]).unwrap();
        let cells = k.cells();
        assert_eq!(cells.len(), 10);
        for (i, (cell, z)) in cells.iter().enumerate() {
            assert_eq!(*cell, 20 + i);
            // The mean along the part of the line inside the cell: the cell's centre
            // height, except at the ends, where the line covers only half the cell.
            let want = match i {
                0 => 0.25,
                9 => 8.75,
                _ => i as f64,
            };
            assert!((z - want).abs() < 1e-9, "cell {cell}: {z}");
        }
        // A diagonal visits a connected chain of cells from end to end.
        let mut d = KnownCells::new(20, 20).unwrap();
        d.add_polyline(&[(0.0, 0.0, 1.0), (19.0, 13.0, 1.0)])
            .unwrap();
        let cells = d.cells();
        assert_eq!(cells.first().unwrap().0, 0);
        assert_eq!(cells.last().unwrap().0, 13 * 20 + 19);
        for w in cells.windows(2) {
            let (a, b) = (w[0].0, w[1].0);
            assert!((b / 20).abs_diff(a / 20) <= 1, "rows {a} {b}");
        }
    }

    #[test]
    fn a_closed_square_contour_has_its_vertex_counted_once() {
        let mut k = KnownCells::new(10, 10).unwrap();
        let sq = [
            (2.0, 2.0, 3.0),
            (7.0, 2.0, 3.0),
            (7.0, 7.0, 3.0),
            (2.0, 7.0, 3.0),
            (2.0, 2.0, 3.0),
        ];
        k.add_polyline(&sq).unwrap();
        assert_eq!(k.cells().len(), 20, "the ring of a 6x6 square");
        assert!(k.cells().iter().all(|&(_, z)| z == 3.0));
        assert!(k.count.iter().all(|&c| c <= 1), "no cell visited twice");
    }

    #[test]
    fn figure_2_nested_contours_give_a_peak_inside_the_innermost() {
        let n = 60;
        let mut k = KnownCells::new(n, n).unwrap();
        for c in nested_squares(n) {
            k.add_polyline(&c).unwrap();
        }
        for r in [1.0, 10.0] {
            let g = k.approximate(r).unwrap();
            // One maximum inside the innermost square (cells 24 to 35); the grid's
            // corners may hold others, from the border equations.
            let inner: Vec<_> = local_maxima(&g)
                .into_iter()
                .filter(|&(r, c)| (24..=35).contains(&r) && (24..=35).contains(&c))
                .collect();
            assert_eq!(inner.len(), 1, "R = {r}: {inner:?}");
            let (mr, mc) = inner[0];
            assert!(
                mr.abs_diff(30) <= 1 && mc.abs_diff(30) <= 1,
                "R = {r}: {mr},{mc}"
            );
            // A peak, not a plateau at the contour's height (the maximum principle of
            // plain Laplace interpolation would cap it at 4).
            let inner_ring: Vec<f64> = k
                .cells()
                .iter()
                .filter(|&&(_, z)| z == 4.0)
                .map(|&(i, _)| g.values()[i])
                .collect();
            let ring_max = inner_ring.iter().cloned().fold(f64::MIN, f64::max);
            assert!(g.get(mr, mc) > ring_max, "R = {r}");
        }
        // R = 1 keeps closer to the contours than R = 10.
        let miss = |r: f64| {
            let g = k.approximate(r).unwrap();
            let e: f64 = k
                .cells()
                .iter()
                .map(|&(i, z)| (g.values()[i] - z).powi(2))
                .sum();
            e.sqrt()
        };
        assert!(miss(1.0) < miss(10.0));
    }

    #[test]
    fn nothing_known_inside_is_an_error() {
        let mut k = KnownCells::new(4, 4).unwrap();
        k.add_point(100.0, 100.0, 1.0).unwrap();
        assert!(k.approximate(0.01).is_err());
        assert!(KnownCells::new(0, 3).is_err());
    }

    #[test]
    fn local_maxima_of_a_two_peak_grid() {
        let g = Grid::from_fn(5, 7, |r, c| {
            let a = -((r as f64 - 1.0).powi(2) + (c as f64 - 1.0).powi(2));
            let b = -((r as f64 - 3.0).powi(2) + (c as f64 - 5.0).powi(2)) + 0.5;
            a.max(b)
        });
        assert_eq!(local_maxima(&g), vec![(1, 1), (3, 5)]);
    }
}
