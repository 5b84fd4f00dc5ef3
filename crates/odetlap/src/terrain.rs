//! Slope and hillshade of an elevation grid, and the slope error of a reconstruction.
//!
//! Derivatives use Horn's 3x3 weighted differences (as `gdaldem slope` and `hillshade`
//! do). At the grid border the window is clamped to the grid and each difference divided
//! by the distance it spans, so every valid cell away from voids gets a value; a cell
//! with a void anywhere in its (clamped) 3x3 window has none (NaN).

use crate::grid::Grid;
use crate::metrics::ErrorStats;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Ground distance between cell centres, in the units of the elevations (metres).
///
/// Geographic grids have a column spacing that shrinks with latitude, so it is given per
/// row.
///
/// ```
/// use odetlap::terrain::Spacing;
///
/// // A projected grid of 30 m cells, and a 1-arc-second one at 45 N (columns narrower).
/// assert_eq!(Spacing::uniform(2, 30.0, 30.0), Spacing { dx: vec![30.0, 30.0], dy: 30.0 });
/// let geographic = Spacing { dx: (0..3).map(|r| 30.87 * (45.0 - r as f64 / 3600.0).to_radians().cos()).collect(), dy: 30.87 };
/// assert!((geographic.dx[0] - 21.83).abs() < 0.01);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Spacing {
    /// Distance between the centres of neighbouring columns, one value per row.
    pub dx: Vec<f64>,
    /// Distance between the centres of neighbouring rows.
    pub dy: f64,
}

impl Spacing {
    /// The same spacing on every row.
    pub fn uniform(rows: usize, dx: f64, dy: f64) -> Spacing {
        Spacing {
            dx: vec![dx; rows],
            dy,
        }
    }

    fn check(&self, grid: &Grid) {
        assert_eq!(self.dx.len(), grid.rows(), "one column spacing per row");
    }
}

/// The east and north gradients (dz/dx, dz/dy, with y pointing north, row 0 the north
/// edge) at cell `(r, c)`, or `None` when the 3x3 window touches a void.
///
/// At a border the window is clamped to the grid and the difference divided by the
/// distance it actually spans (one cell instead of two), so a plane has its exact slope
/// on every cell.
fn gradient(grid: &Grid, spacing: &Spacing, r: usize, c: usize) -> Option<(f64, f64)> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let (rn, rs) = (r.saturating_sub(1), (r + 1).min(rows - 1));
    let (cw, ce) = (c.saturating_sub(1), (c + 1).min(cols - 1));
    let mut w = [[0.0; 3]; 3];
    for (i, rr) in [rn, r, rs].into_iter().enumerate() {
        for (j, cc) in [cw, c, ce].into_iter().enumerate() {
            let v = grid.get(rr, cc);
            if v.is_nan() {
                return None;
            }
            w[i][j] = v;
        }
    }
    let x_span = (ce - cw) as f64;
    let y_span = (rs - rn) as f64;
    let dzdx = if x_span > 0.0 {
        ((w[0][2] + 2.0 * w[1][2] + w[2][2]) - (w[0][0] + 2.0 * w[1][0] + w[2][0]))
            / (4.0 * x_span * spacing.dx[r])
    } else {
        0.0
    };
    // Row 0 is north: north minus south.
    let dzdy = if y_span > 0.0 {
        ((w[0][0] + 2.0 * w[0][1] + w[0][2]) - (w[2][0] + 2.0 * w[2][1] + w[2][2]))
            / (4.0 * y_span * spacing.dy)
    } else {
        0.0
    };
    Some((dzdx, dzdy))
}

/// Slope in degrees of every cell (NaN where undefined).
///
/// ```
/// use odetlap::terrain::{slope_degrees, Spacing};
/// use odetlap::Grid;
///
/// // A plane rising one metre a 1-metre cell eastwards: 45 degrees.
/// let plane = Grid::from_fn(5, 5, |_, c| c as f64);
/// let slope = slope_degrees(&plane, &Spacing::uniform(5, 1.0, 1.0));
/// assert!((slope.get(2, 2) - 45.0).abs() < 1e-9);
/// ```
///
/// # Panics
/// When `spacing` does not have one column spacing per row.
pub fn slope_degrees(grid: &Grid, spacing: &Spacing) -> Grid {
    spacing.check(grid);
    let mut out = vec![f64::NAN; grid.len()];
    for r in 0..grid.rows() {
        for c in 0..grid.cols() {
            if let Some((gx, gy)) = gradient(grid, spacing, r, c) {
                out[r * grid.cols() + c] = gx.hypot(gy).atan().to_degrees();
            }
        }
    }
    Grid::new(grid.rows(), grid.cols(), out).expect("same shape")
}

/// Hillshade in `[0, 1]` (1 = facing the light), lit from `azimuth` degrees clockwise from
/// north at `altitude` degrees above the horizon, elevations multiplied by `z_factor`.
/// NaN where undefined.
///
/// ```
/// use odetlap::terrain::{hillshade, Spacing};
/// use odetlap::Grid;
///
/// let flat = Grid::from_fn(4, 4, |_, _| 100.0);
/// let shade = hillshade(&flat, &Spacing::uniform(4, 1.0, 1.0), 315.0, 45.0, 1.0);
/// assert!((shade.get(1, 1) - 45f64.to_radians().sin()).abs() < 1e-12); // lit from 45 degrees up
/// ```
///
/// # Panics
/// When `spacing` does not have one column spacing per row.
pub fn hillshade(
    grid: &Grid,
    spacing: &Spacing,
    azimuth: f64,
    altitude: f64,
    z_factor: f64,
) -> Grid {
    spacing.check(grid);
    let (az, alt) = (azimuth.to_radians(), altitude.to_radians());
    // Unit vector towards the light: east, north, up.
    let light = (az.sin() * alt.cos(), az.cos() * alt.cos(), alt.sin());
    let mut out = vec![f64::NAN; grid.len()];
    for r in 0..grid.rows() {
        for c in 0..grid.cols() {
            if let Some((gx, gy)) = gradient(grid, spacing, r, c) {
                let (gx, gy) = (gx * z_factor, gy * z_factor);
                // Surface normal (-gx, -gy, 1), normalised.
                let n = (gx * gx + gy * gy + 1.0).sqrt();
                let dot = (-gx * light.0 - gy * light.1 + light.2) / n;
                out[r * grid.cols() + c] = dot.clamp(0.0, 1.0);
            }
        }
    }
    Grid::new(grid.rows(), grid.cols(), out).expect("same shape")
}

/// Slope error of `recon` against `original`, in degrees, over the cells whose slope is
/// defined in the original. A cell whose slope the reconstruction lost counts as an
/// infinite error.
///
/// ```
/// use odetlap::terrain::{compare_slope, Spacing};
/// use odetlap::Grid;
///
/// let plane = Grid::from_fn(5, 5, |_, c| c as f64); // 45 degrees everywhere
/// let steeper = Grid::from_fn(5, 5, |_, c| 3f64.sqrt() * c as f64); // 60 degrees
/// let s = compare_slope(&plane, &steeper, &Spacing::uniform(5, 1.0, 1.0));
/// assert!((s.max_abs - 15.0).abs() < 1e-9 && s.cells == 25);
/// ```
///
/// # Panics
/// When the grids differ in shape or `spacing` does not fit them.
#[track_caller]
pub fn compare_slope(original: &Grid, recon: &Grid, spacing: &Spacing) -> ErrorStats {
    assert!(
        original.rows() == recon.rows() && original.cols() == recon.cols(),
        "grids differ in shape"
    );
    let a = slope_degrees(original, spacing);
    let b = slope_degrees(recon, spacing);
    crate::metrics::compare_values(a.values(), b.values())
}

/// The spikes of a reconstruction ([`spikes`]): cells curved more sharply than any cell of
/// the original (an example at [`spikes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spikes {
    /// Cells whose discrete Laplacian in the reconstruction exceeds [`Self::threshold`]
    /// in magnitude.
    pub cells: usize,
    /// The largest magnitude of the original's discrete Laplacian (0 on a grid with none).
    pub threshold: f64,
    /// The largest magnitude of the reconstruction's, over the same cells.
    pub largest: f64,
}

/// The discrete Laplacian of ODETLAP's smoothness equations at `(r, c)`, a cell off the
/// grid's border: the mean of its 4-neighbours minus the cell; `None` when the cell or a
/// neighbour is a void.
fn laplacian(grid: &Grid, r: usize, c: usize) -> Option<f64> {
    let (cols, i) = (grid.cols(), r * grid.cols() + c);
    let l = neighbours_mean(grid.values(), cols, i) - grid.values()[i];
    // A void anywhere makes it NaN.
    (!l.is_nan()).then_some(l)
}

/// The mean of the 4-neighbours of cell `i` (off the border) of a grid `cols` wide, in
/// the order north, south, west, east: the one sum [`spikes`] and [`limit_curvature`]
/// both take, so the limit leaves nothing the measure counts. NaN beside a void.
fn neighbours_mean(values: &[f64], cols: usize, i: usize) -> f64 {
    [
        values[i - cols],
        values[i + cols],
        values[i - 1],
        values[i + 1],
    ]
    .iter()
    .sum::<f64>()
        / 4.0
}

/// The largest magnitude of the discrete Laplacian of [`spikes`] over the cells of
/// `grid` off its border with no void in or beside them (0 where there is none): the
/// curvature past which [`spikes`] counts a reconstructed cell.
///
/// ```
/// use odetlap::terrain::largest_curvature;
/// use odetlap::Grid;
///
/// assert_eq!(largest_curvature(&Grid::from_fn(5, 5, |r, c| (r + 2 * c) as f64)), 0.0); // a plane
/// let pit = Grid::from_fn(5, 5, |r, c| if (r, c) == (2, 2) { -8.0 } else { 0.0 });
/// assert_eq!(largest_curvature(&pit), 8.0); // its neighbours' mean 0, the cell -8
/// ```
pub fn largest_curvature(grid: &Grid) -> f64 {
    let mut largest = 0.0f64;
    for r in 1..grid.rows().saturating_sub(1) {
        for c in 1..grid.cols().saturating_sub(1) {
            if let Some(a) = laplacian(grid, r, c) {
                largest = largest.max(a.abs());
            }
        }
    }
    largest
}

/// Sweeps of [`limit_curvature`] at most (each a pass over the grid in row-major order,
/// the last one moving nothing). A moved cell curves its neighbours by a quarter of its
/// move, so a cluster of cells past the limit settles geometrically: the property test's
/// grids of noise and spikes (every cell past the limit) took up to 53.
const LIMIT_SWEEPS: usize = 100;

/// `values` (a grid `cols` wide, row-major, NaN on voids) as a raster of `sample_type`
/// holds them, and no cell curved more sharply than `limit`: each cell off the border
/// with no void in or beside it whose discrete Laplacian (as [`spikes`] measures it)
/// exceeds `limit` in magnitude is moved towards the mean of its 4-neighbours to the
/// nearest value the type holds that brings it within `limit` (not moved when none
/// does), in row-major sweeps until none moves (at most [`LIMIT_SWEEPS`]). Returns the
/// cells moved.
///
/// With `limit` at least the original's largest curvature ([`largest_curvature`]) the
/// largest error over the grid does not grow: a cell curved past the original's largest
/// stands beyond its neighbours' mean by more than the original does, so the value
/// brought within `limit` is off the original by at most the mean of its neighbours'
/// errors (on an integer raster, that mean rounded outwards: at most the largest of
/// them). The decoder runs the same function on the same values, so the encoder measures
/// exactly what is written.
pub(crate) fn limit_curvature(
    values: &mut [f64],
    cols: usize,
    sample_type: crate::meta::SampleType,
    limit: f64,
) -> usize {
    limit_curvature_sweeping(values, cols, sample_type, limit, false)
}

/// [`limit_curvature`]; with `every_cell`, each sweep looks at every cell (what the
/// tests hold the skipping sweeps to).
pub(crate) fn limit_curvature_sweeping(
    values: &mut [f64],
    cols: usize,
    sample_type: crate::meta::SampleType,
    limit: f64,
    every_cell: bool,
) -> usize {
    values
        .par_chunks_mut(4096)
        .for_each(|v| sample_type.represent_all(v));
    let rows = values.len().checked_div(cols).unwrap_or(0);
    if rows < 3 || cols < 3 || limit.is_nan() || limit < 0.0 {
        return 0;
    }
    // The next value the type holds above `v` (below for `down`; `f64::next_up` and
    // `next_down` need Rust 1.86). `v` is finite: a value within reach of a finite mean.
    let next = |v: f64, down: bool| -> f64 {
        match sample_type {
            crate::meta::SampleType::F64 => next_float(v, down),
            crate::meta::SampleType::F32 => f64::from(next_f32(v as f32, down)),
            _ => {
                if down {
                    v - 1.0
                } else {
                    v + 1.0
                }
            }
        }
    };
    // One cell looked at: moved towards the mean of its neighbours (as `laplacian`
    // measures it: a void makes it NaN, and NaN passes) when past the limit and the
    // type holds a value that brings it within; whether it moved.
    let look = |values: &mut [f64], i: usize| -> bool {
        let v = values[i];
        let mean = neighbours_mean(values, cols, i);
        let within = |w: f64| (mean - w).abs() <= limit;
        if within(v) || (mean - v).is_nan() {
            return false;
        }
        // The ends of the values within `limit` that the type holds: each end as the
        // type writes it, stepped inwards while it is outside.
        let end = |x: f64, inwards_down: bool| -> Option<f64> {
            let mut w = sample_type.represent(x);
            for _ in 0..4 {
                if within(w) {
                    return Some(w);
                }
                w = next(w, inwards_down);
            }
            None
        };
        let (Some(lo), Some(hi)) = (end(mean - limit, false), end(mean + limit, true)) else {
            return false;
        };
        if lo > hi {
            return false;
        }
        let w = sample_type.represent(v.clamp(lo, hi));
        if w != v && within(w) {
            values[i] = w;
            true
        } else {
            false
        }
    };
    let mut moved = 0;
    if every_cell {
        for _ in 0..LIMIT_SWEEPS {
            let before = moved;
            for r in 1..rows - 1 {
                for i in r * cols + 1..(r + 1) * cols - 1 {
                    moved += usize::from(look(values, i));
                }
            }
            if moved == before {
                break;
            }
        }
        return moved;
    }
    // Which cells a sweep must look at: first those past the limit as the values stand;
    // then only those beside a cell moved since they were last looked at. A cell's move
    // depends on its value and its four neighbours' alone, and a cell just moved is
    // within the limit of the neighbours it was moved against, so the cells skipped are
    // the ones a sweep over every cell would leave as they are. A sweep takes its cells
    // in row-major order, a cell marked ahead of the one that moved in the same sweep,
    // one behind it in the next: the same values as sweeps over every cell, in the same
    // order.
    let mut stale = vec![false; values.len()];
    {
        // Rows at once (each reads the values, writes its own marks).
        let v: &[f64] = values;
        stale
            .par_chunks_mut(cols)
            .enumerate()
            .skip(1)
            .take(rows - 2)
            .with_min_len(16)
            .for_each(|(r, stale)| {
                for (c, s) in stale.iter_mut().enumerate().take(cols - 1).skip(1) {
                    // NaN (a void in reach) compares false: never moved.
                    let i = r * cols + c;
                    *s = (neighbours_mean(v, cols, i) - v[i]).abs() > limit;
                }
            });
    }
    let interior = |j: usize| {
        let (r, c) = (j / cols, j % cols);
        r >= 1 && r + 1 < rows && c >= 1 && c + 1 < cols
    };
    // The cells of the next sweep.
    let mut queued: Vec<usize> = (0..values.len()).filter(|&i| stale[i]).collect();
    for _ in 0..LIMIT_SWEEPS {
        if queued.is_empty() {
            break;
        }
        let mut sweep: BinaryHeap<Reverse<usize>> = queued.drain(..).map(Reverse).collect();
        while let Some(Reverse(i)) = sweep.pop() {
            stale[i] = false;
            if !look(values, i) {
                continue;
            }
            moved += 1;
            for j in [i - cols, i + cols, i - 1, i + 1] {
                if interior(j) && !std::mem::replace(&mut stale[j], true) {
                    if j > i {
                        sweep.push(Reverse(j));
                    } else {
                        queued.push(j);
                    }
                }
            }
        }
    }
    moved
}

/// The next `f64` above `v` (below for `down`), for finite `v`.
fn next_float(v: f64, down: bool) -> f64 {
    if v == 0.0 {
        let tiny = f64::from_bits(1);
        return if down { -tiny } else { tiny };
    }
    // Away from zero when the step goes the way of the sign.
    let away = (v > 0.0) != down;
    f64::from_bits(if away {
        v.to_bits() + 1
    } else {
        v.to_bits() - 1
    })
}

/// The next `f32` above `v` (below for `down`), for finite `v`.
fn next_f32(v: f32, down: bool) -> f32 {
    if v == 0.0 {
        let tiny = f32::from_bits(1);
        return if down { -tiny } else { tiny };
    }
    let away = (v > 0.0) != down;
    f32::from_bits(if away {
        v.to_bits() + 1
    } else {
        v.to_bits() - 1
    })
}

/// The cells of `recon` curved more sharply than any cell of `original`: pits and bumps
/// a reconstruction adds (a stored point or a corrected cell standing out of its
/// neighbours), which hillshades show as dimples. The curvature is the discrete
/// Laplacian of ODETLAP's smoothness equations (the mean of the 4-neighbours minus the
/// cell), over the cells off the grid's border where both grids have it (no void in the
/// cell or beside it; at the border the one-sided mean curves even a tilted plane); a
/// spike is a cell whose magnitude in `recon` exceeds the largest in `original`.
/// Wavelet codecs, which blur rather than dimple, leave none to ten on a 400x400 tile at
/// 1,500 to 20,000 bytes (`docs/algorithm.md`).
///
/// ```
/// use odetlap::terrain::spikes;
/// use odetlap::Grid;
///
/// let original = Grid::from_fn(6, 6, |r, c| ((r * r + c) as f64)); // curved by 0.5 at most
/// let mut recon = original.clone();
/// recon.values_mut()[2 * 6 + 3] += 4.0; // a bump
/// let s = spikes(&original, &recon);
/// // The bump (curved by 3.5) and its four neighbours (by 1.5) pass the original's 0.5.
/// assert_eq!((s.cells, s.threshold, s.largest), (5, 0.5, 3.5));
/// ```
///
/// # Panics
/// When the grids differ in shape.
#[track_caller]
pub fn spikes(original: &Grid, recon: &Grid) -> Spikes {
    assert!(
        original.rows() == recon.rows() && original.cols() == recon.cols(),
        "grids differ in shape"
    );
    let mut pairs = Vec::new();
    let mut threshold = 0.0f64;
    for r in 1..original.rows().saturating_sub(1) {
        for c in 1..original.cols().saturating_sub(1) {
            if let Some(a) = laplacian(original, r, c) {
                threshold = threshold.max(a.abs());
                if let Some(b) = laplacian(recon, r, c) {
                    pairs.push(b.abs());
                }
            }
        }
    }
    // Past the threshold by more than rounding: a surface shifted or tilted in floating
    // point keeps its curvature only to within a few ulps of its elevations.
    let scale = original
        .values()
        .iter()
        .filter(|v| !v.is_nan())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let limit = threshold + 1e-9 * (1.0 + scale);
    Spikes {
        cells: pairs.iter().filter(|&&b| b > limit).count(),
        threshold,
        largest: pairs.iter().copied().fold(0.0, f64::max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(rows: usize, cols: usize, gx: f64, gy: f64, cell: f64) -> Grid {
        // z rises by gx per metre east and gy per metre north (row 0 is north).
        let v = (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as f64, (i % cols) as f64);
                gx * c * cell + gy * (rows as f64 - 1.0 - r) * cell
            })
            .collect();
        Grid::new(rows, cols, v).unwrap()
    }

    #[test]
    fn slope_of_a_plane_is_its_angle_on_every_cell_including_borders() {
        // 3 m per 4 m east and 0 north: tan = 0.75.
        let g = plane(6, 7, 0.75, 0.0, 30.0);
        let s = slope_degrees(&g, &Spacing::uniform(6, 30.0, 30.0));
        let want = 0.75f64.atan().to_degrees();
        for (i, &v) in s.values().iter().enumerate() {
            assert!((v - want).abs() < 1e-9, "cell {i}: {v}");
        }
    }

    #[test]
    fn slope_uses_the_cell_spacing_of_each_axis() {
        // Rising 10 m per row to the north with rows 10 m apart: 45 degrees, whatever dx.
        let g = plane(5, 5, 0.0, 1.0, 10.0);
        let s = slope_degrees(&g, &Spacing::uniform(5, 3.0, 10.0));
        assert!((s.get(2, 2) - 45.0).abs() < 1e-9);
        // The same numbers read with rows 20 m apart: half the gradient.
        let s = slope_degrees(&g, &Spacing::uniform(5, 3.0, 20.0));
        assert!((s.get(2, 2) - 0.5f64.atan().to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn a_void_in_the_window_leaves_no_slope() {
        let mut v = vec![1.0; 25];
        v[12] = f64::NAN;
        let g = Grid::new(5, 5, v).unwrap();
        let s = slope_degrees(&g, &Spacing::uniform(5, 1.0, 1.0));
        for r in 0..5usize {
            for c in 0..5usize {
                let near = r.abs_diff(2) <= 1 && c.abs_diff(2) <= 1;
                assert_eq!(s.get(r, c).is_nan(), near, "{r},{c}");
            }
        }
    }

    #[test]
    fn hillshade_is_brightest_on_the_slope_facing_the_light() {
        // A slope falling to the north-west faces a light from 315 degrees.
        let facing = plane(5, 5, 0.5, -0.5, 1.0); // rises to the south-east
        let away = plane(5, 5, -0.5, 0.5, 1.0);
        let flat = plane(5, 5, 0.0, 0.0, 1.0);
        let sp = Spacing::uniform(5, 1.0, 1.0);
        let h = |g: &Grid| hillshade(g, &sp, 315.0, 45.0, 1.0).get(2, 2);
        assert!(h(&facing) > h(&flat) && h(&flat) > h(&away));
        assert!((h(&flat) - 45f64.to_radians().sin()).abs() < 1e-12);
    }

    #[test]
    fn slope_error_is_zero_for_an_exact_copy_and_positive_otherwise() {
        let g = plane(8, 8, 0.2, 0.1, 1.0);
        let sp = Spacing::uniform(8, 1.0, 1.0);
        assert_eq!(compare_slope(&g, &g, &sp).max_abs, 0.0);
        let flat = plane(8, 8, 0.0, 0.0, 1.0);
        let e = compare_slope(&g, &flat, &sp);
        assert!(e.rms > 0.0 && e.cells == 64);
    }

    #[test]
    fn a_corrected_cell_standing_out_of_smooth_terrain_is_a_spike() {
        // A gently curved bowl: its Laplacian is the same small value everywhere inside.
        let (rows, cols) = (9, 11);
        let bowl: Vec<f64> = (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as f64 - 4.0, (i % cols) as f64 - 5.0);
                0.1 * (r * r + c * c)
            })
            .collect();
        let g = Grid::new(rows, cols, bowl.clone()).unwrap();
        let same = spikes(&g, &g);
        assert_eq!(same.cells, 0);
        assert!(
            same.threshold > 0.09 && same.threshold < 1.0,
            "{}",
            same.threshold
        );
        // Shifting the whole surface or tilting it adds no curvature.
        let tilted: Vec<f64> = bowl
            .iter()
            .enumerate()
            .map(|(i, v)| v + 30.0 + 0.5 * (i % cols) as f64)
            .collect();
        assert_eq!(spikes(&g, &Grid::new(rows, cols, tilted).unwrap()).cells, 0);
        // One cell raised by 2 (a correction of one cell): its Laplacian 0.1 - 2, its four
        // neighbours' 0.1 + 2/4, all past the bowl's 0.1.
        let mut bumped = bowl.clone();
        bumped[4 * cols + 5] += 2.0;
        let s = spikes(&g, &Grid::new(rows, cols, bumped).unwrap());
        assert_eq!(s.cells, 5, "{s:?}");
        assert!((s.largest - 1.9).abs() < 1e-9, "{s:?}");
        // The same raise spread over the cell and its neighbours (2, 1 beside, 0.5 at the
        // corners) curves the centre by 2 - 1 = 1 only: still past 0.1, but half.
        let mut spread = bowl.clone();
        for (dr, dc, h) in [
            (0, 0, 2.0),
            (-1, 0, 1.0),
            (1, 0, 1.0),
            (0, -1, 1.0),
            (0, 1, 1.0),
        ] {
            spread[(4 + dr) as usize * cols + (5 + dc) as usize] += h;
        }
        let t = spikes(&g, &Grid::new(rows, cols, spread).unwrap());
        assert!((t.largest - 1.0 + 0.1).abs() < 1e-9, "{t:?}");
        assert!(t.largest < s.largest);
    }

    #[test]
    fn spikes_skip_cells_beside_voids() {
        let mut v = vec![1.0; 25];
        v[12] = f64::NAN;
        let g = Grid::new(5, 5, v.clone()).unwrap();
        let mut r = v;
        r[12] = 1.0;
        r[7] = 50.0; // beside the void: not measured; 6 and 8 beside it are (2, on the
                     // border, is not)
        let s = spikes(&g, &Grid::new(5, 5, r).unwrap());
        assert_eq!(s.threshold, 0.0);
        assert_eq!(s.cells, 2, "{s:?}");
    }
}
