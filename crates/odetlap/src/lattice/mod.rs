//! The lattice method's numerics: a block-centred lattice whose values are fitted by least
//! squares over every valid cell, quantised, and decoded exactly by
//! [`LatticeSolver`](crate::solver::LatticeSolver).
//!
//! The lattice's grid covers the raster and overhangs it by less than a block at the
//! bottom and the right. The fit in the DCT domain is exact over every cell of that grid,
//! so the cells it should not serve (voids and the overhang) get target values that cost
//! the valid cells nothing: first a fill (voids interpolated along rows and columns, the
//! overhang mirrored), then a few rounds in which those cells take the value the fitted
//! surface gives them and the fit is redone. Each round can only lower the squared error
//! over the valid cells (it is the EM iteration of the least-squares fit with missing
//! data), and it costs four transforms of the grid.

pub(crate) mod effort;
pub(crate) mod estimates;
pub(crate) mod job;
pub(crate) mod search;
pub(crate) mod tiled;

use crate::codec::directory::LatticeTile;
use crate::codec::lattice::LatticeValues;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::solver::{LatticeShape, LatticeSolver, Transforms};

/// A lattice fitted to a grid, before quantisation.
pub(crate) struct Fitted {
    pub solver: LatticeSolver,
    /// Fitted node values, row-major.
    pub values: Vec<f64>,
    /// Every cell of the lattice's grid known (no voids, no overhang): re-filling rounds
    /// change nothing, so a fit with them is the quick fit.
    pub complete: bool,
}

/// Rounds of re-filling the voids and the overhang before the last fit.
pub(crate) const FILL_ROUNDS: usize = 3;

/// [`fit`], then `n` rounds of a Huber fit when `robust = Some((c, n))`: each valid
/// cell's target becomes the surface plus its residual clipped to `±c`, and the lattice is
/// refitted. Under an error bound the cells far off are paid for by the correction layer
/// anyway; clipped, they stop pulling their neighbours' nodes away from the cells the
/// lattice can still bring within the bound.
pub(crate) fn fit_robust(
    grid: &Grid,
    (sr, sc): (usize, usize),
    r: f64,
    robust: Option<(f64, usize)>,
) -> Result<Fitted> {
    fit_with(grid, (sr, sc), r, FILL_ROUNDS, robust)
}

/// [`fit_robust`] with `fill` rounds of re-filling the voids and the overhang (0: the
/// first fill alone, the searches' quick fit for ranking spacings).
pub(crate) fn fit_with(
    grid: &Grid,
    (sr, sc): (usize, usize),
    r: f64,
    fill: usize,
    robust: Option<(f64, usize)>,
) -> Result<Fitted> {
    let (solver, target, known) = prepare(grid, sr, sc, r)?;
    let mut values = solver.fit(&target);
    let complete = known.iter().all(|&k| k);
    if fill > 0 && !complete {
        values = refit(&solver, values, &target, &known, fill, None);
    }
    if let Some((c, n)) = robust {
        values = refit(&solver, values, &target, &known, n, Some(c));
    }
    Ok(Fitted {
        solver,
        values,
        complete,
    })
}

/// [`fit_with`] with `fill` rounds and no bound, from `quick`, its result with no rounds
/// ([`fit_with`]'s first fit is the quick fit: the same values, bit for bit).
pub(crate) fn refilled(grid: &Grid, quick: Fitted, fill: usize) -> Result<Fitted> {
    if quick.complete || fill == 0 {
        return Ok(quick);
    }
    let s = quick.solver.shape();
    let (target, known) = filled(grid, s.rows(), s.cols())?;
    let values = refit(&quick.solver, quick.values, &target, &known, fill, None);
    Ok(Fitted {
        solver: quick.solver,
        values,
        complete: false,
    })
}

/// The lattice of spacings `sr` x `sc` fitted to `grid` with smoothness `r`, the unknown
/// cells refilled `rounds` times (tests compare round counts; the encoder takes
/// [`fit_robust`]).
#[cfg(test)]
pub(crate) fn fit(grid: &Grid, sr: usize, sc: usize, r: f64, rounds: usize) -> Result<Fitted> {
    let (solver, target, known) = prepare(grid, sr, sc, r)?;
    let mut values = solver.fit(&target);
    let complete = known.iter().all(|&k| k);
    if !complete {
        values = refit(&solver, values, &target, &known, rounds, None);
    }
    Ok(Fitted {
        solver,
        values,
        complete,
    })
}

/// The solver of the lattice covering `grid`, the filled target and which cells are known.
fn prepare(
    grid: &Grid,
    sr: usize,
    sc: usize,
    r: f64,
) -> Result<(LatticeSolver, Vec<f64>, Vec<bool>)> {
    let shape = LatticeShape::covering(grid.rows(), grid.cols(), sr, sc)?;
    let solver = LatticeSolver::new(shape, r)?;
    let (target, known) = filled(grid, shape.rows(), shape.cols())?;
    Ok((solver, target, known))
}

/// `rounds` refits of `values`: each round the unknown cells take the surface's value and,
/// with `clip = Some(c)`, the known ones the surface plus their residual clipped to `±c`
/// (else their own value).
fn refit(
    solver: &LatticeSolver,
    mut values: Vec<f64>,
    target: &[f64],
    known: &[bool],
    rounds: usize,
    clip: Option<f64>,
) -> Vec<f64> {
    for _ in 0..rounds {
        let z = solver.decode(&values);
        let t: Vec<f64> = target
            .iter()
            .zip(known)
            .zip(&z)
            .map(|((&t, &k), &z)| match (k, clip) {
                (false, _) => z,
                (true, None) => t,
                (true, Some(c)) => z + (t - z).clamp(-c, c),
            })
            .collect();
        values = solver.fit(&t);
    }
    values
}

/// The finest odd spacing whose lattices (one per tile of `layout`, or one over the
/// `rows` x `cols` grid) hold at most `points` nodes in all.
///
/// # Errors
/// [`Error::InvalidConfig`] when even the coarsest spacing the format holds needs more.
pub(crate) fn spacing_for_points(
    rows: usize,
    cols: usize,
    layout: Option<&crate::layout::Layout>,
    points: usize,
) -> Result<usize> {
    let pieces: Vec<(usize, usize)> = match layout {
        Some(l) => (0..l.count())
            .map(|t| (l.core(t).rows(), l.core(t).cols()))
            .collect(),
        None => vec![(rows, cols)],
    };
    let nodes = |s: usize| -> usize {
        pieces
            .iter()
            .map(|&(r, c)| r.div_ceil(s) * c.div_ceil(s))
            .sum()
    };
    let max = crate::codec::lattice::MAX_SPACING;
    (1..=max)
        .step_by(2)
        .find(|&s| nodes(s) <= points)
        .ok_or_else(|| {
            Error::config(format!(
                "{points} points are too few: the coarsest lattice (every {max} cells) has {}",
                nodes(max)
            ))
        })
}

/// The surface of `lattice` on the `rows` x `cols` raster (the overhang cut off).
pub(crate) fn surface(
    solver: &LatticeSolver,
    lattice: &LatticeValues,
    rows: usize,
    cols: usize,
) -> Vec<f64> {
    let mut z = solver.decode(&lattice.levels());
    let nc = solver.shape().cols();
    // Each row moved down to its place in the cut grid (no second grid).
    for r in 1..rows {
        z.copy_within(r * nc..r * nc + cols, r * cols);
    }
    z.truncate(rows * cols);
    z
}

/// The decoded values of `tile`'s cells (row-major): its lattice's surface plus its
/// detail layer and its correction layer, NaN everywhere for a tile of voids; `void` is the tile's mask.
/// With `split` the three layers are decoded at once (for a tile that has the threads to
/// itself; the values do not depend on it).
pub(crate) fn tile_values(
    tile: &LatticeTile,
    r: f64,
    void: Option<&[bool]>,
    split: bool,
    transforms: Transforms,
) -> Result<Vec<f64>> {
    let (rows, cols) = (tile.rect.rows(), tile.rect.cols());
    let Some(values) = &tile.values else {
        if void.is_some_and(|m| m.iter().all(|&v| v)) {
            return Ok(vec![f64::NAN; rows * cols]);
        }
        return Err(Error::corrupt("a tile of voids holds valid cells"));
    };
    // The three layers decode independently (the correction layer's contexts read the
    // stored lattice values, not the surface): at once when asked, added in the same
    // order either way. (Tiles decoded side by side are faster each on one thread:
    // `N44W072.hgt` in 4 tiles 0.080 s on 2 threads, 0.089-0.100 s split.)
    let lattice = || -> Result<Vec<f64>> {
        let solver = LatticeSolver::with_transforms(values.shape, r, transforms)?;
        Ok(surface(&solver, values, rows, cols))
    };
    let detail = || {
        tile.detail
            .as_ref()
            .map(|d| crate::codec::detail::decode(d, rows, cols))
            .transpose()
    };
    // Split, the detail layer (the longest: a serial walk, then its inverse wavelet on
    // the threads free by then) starts at once on this thread; another takes the
    // correction layer, then the lattice.
    let (x, (layer, z)) = if split {
        rayon::join(detail, || rayon::join(|| tile.layer(void), lattice))
    } else {
        (detail(), (tile.layer(void), lattice()))
    };
    let mut z = z?;
    let (x, layer) = (x?, layer?);
    match (x, layer) {
        (Some(x), Some(offsets)) => offsets.rows(|r, o| {
            let at = r * cols..(r + 1) * cols;
            for ((v, x), o) in z[at.clone()].iter_mut().zip(&x[at]).zip(o) {
                *v += x;
                *v += o;
            }
        }),
        (None, Some(offsets)) => offsets.rows(|r, o| {
            let at = r * cols..(r + 1) * cols;
            for (v, o) in z[at].iter_mut().zip(o) {
                *v += o;
            }
        }),
        (Some(x), None) => {
            for (v, x) in z.iter_mut().zip(x) {
                *v += x;
            }
        }
        (None, None) => {}
    }
    Ok(z)
}

/// The values an overview of `2^skip` cells a side gives `tile` at rows `xs` and columns
/// `ys` of the tile (cell positions, fractional allowed; row-major): its lattice's
/// surface low-passed to the overview's frequencies ([`LatticeSolver::decode_low_at`]:
/// no transform of every cell) plus, where the tile has one, its detail layer seen
/// through a low-pass of `2^skip` cells
/// ([`detail::decode_coarse`](crate::codec::detail::decode_coarse): the finest levels
/// neither decoded nor inverted), without the correction layer (cell-sized offsets
/// within the file's bound beside a detail layer or a lattice as fine as the overview).
/// `None` for a tile of voids, or with neither a detail layer nor such a lattice (its
/// correction layer then carries what a coarse lattice leaves, or, predicted over one
/// node, the whole terrain): an overview reads those whole.
pub(crate) fn tile_overview(
    tile: &LatticeTile,
    r: f64,
    skip: usize,
    xs: &[f64],
    ys: &[f64],
) -> Result<Option<Vec<f64>>> {
    let f = 1usize << skip;
    let Some(values) = tile
        .values
        .as_ref()
        .filter(|_| !overview_reads_whole(tile, skip))
    else {
        return Ok(None);
    };
    let (rows, cols) = (tile.rect.rows(), tile.rect.cols());
    let (z, low) = rayon::join(
        || -> Result<Vec<f64>> {
            let solver = LatticeSolver::with_transforms(values.shape, r, Transforms::Fastest)?;
            let s = values.shape;
            let kept = (s.rows().div_ceil(f), s.cols().div_ceil(f));
            Ok(solver.decode_low_at(&values.levels(), kept, xs, ys))
        },
        || {
            tile.detail
                .as_ref()
                .map(|d| crate::codec::detail::decode_coarse(d, rows, cols, skip))
                .transpose()
        },
    );
    let mut z = z?;
    let Some((low, low_cols, s)) = low? else {
        return Ok(Some(z));
    };
    let low_rows = low.len() / low_cols.max(1);
    // The low band's sample k stands at cell k·2^s (each the centre of its filter, the
    // even samples at every level): a position's value is interpolated between the two
    // samples on each side of it.
    let step = (1usize << s) as f64;
    let at = |x: f64, n: usize| {
        let u = (x / step).clamp(0.0, n.saturating_sub(1) as f64);
        let k = (u.floor() as usize).min(n.saturating_sub(2));
        (k, (k + 1).min(n - 1), u - k as f64)
    };
    let l = |r: usize, c: usize| low[r * low_cols + c];
    let columns: Vec<_> = ys.iter().map(|&y| at(y, low_cols)).collect();
    for (row, &x) in z.chunks_exact_mut(ys.len().max(1)).zip(xs) {
        let (r0, r1, a) = at(x, low_rows);
        for (v, &(c0, c1, b)) in row.iter_mut().zip(&columns) {
            *v += (1.0 - a) * ((1.0 - b) * l(r0, c0) + b * l(r0, c1))
                + a * ((1.0 - b) * l(r1, c0) + b * l(r1, c1));
        }
    }
    Ok(Some(z))
}

/// True when [`tile_overview`] gives `None` for `tile` at `skip`: a tile of voids, or
/// one with neither a detail layer nor a lattice of spacing at most `2^skip`.
pub(crate) fn overview_reads_whole(tile: &LatticeTile, skip: usize) -> bool {
    let f = 1usize << skip;
    match &tile.values {
        None => true,
        Some(v) => tile.detail.is_none() && !(v.shape.sr <= f && v.shape.sc <= f),
    }
}

/// The fitted values of `fitted` as multiples of `step`.
///
/// # Errors
/// [`Error::InvalidConfig`] when a value does not fit in 32 bits at that step (a step
/// too fine for the grid's magnitude: the searches take it as a file too large).
pub(crate) fn quantise(fitted: &Fitted, step: f64) -> Result<LatticeValues> {
    let values = fitted
        .values
        .iter()
        .map(|&v| {
            let q = (v / step).round();
            if q.abs() <= i32::MAX as f64 {
                Ok(q as i64)
            } else {
                Err(Error::config(format!(
                    "fitted value {v} does not fit in 32 bits at step {step}"
                )))
            }
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(LatticeValues {
        shape: fitted.solver.shape(),
        step,
        values,
    })
}

/// The grid padded to `nr` x `nc` with every unknown cell filled, and which cells are
/// known (valid cells of the raster).
fn filled(grid: &Grid, nr: usize, nc: usize) -> Result<(Vec<f64>, Vec<bool>)> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let g = grid.values();
    if grid.valid_count() == 0 {
        return Err(Error::input("every cell is void (nodata)"));
    }
    // Voids: the mean of linear interpolation along the row and along the column, each
    // between the nearest valid cells (held constant past the last one).
    let along = |len: usize, at: &dyn Fn(usize) -> f64, out: &mut [f64], hits: &mut [bool]| {
        let mut prev: Option<usize> = None;
        let mut i = 0;
        while i < len {
            if !at(i).is_nan() {
                prev = Some(i);
                i += 1;
                continue;
            }
            let next = (i..len).find(|&k| !at(k).is_nan());
            for k in i..next.unwrap_or(len) {
                let v = match (prev, next) {
                    (Some(a), Some(b)) => {
                        let t = (k - a) as f64 / (b - a) as f64;
                        at(a) * (1.0 - t) + at(b) * t
                    }
                    (Some(a), None) => at(a),
                    (None, Some(b)) => at(b),
                    (None, None) => continue,
                };
                out[k] += v;
                hits[k] = true;
            }
            i = next.unwrap_or(len);
        }
    };
    let mut sum = vec![0.0; rows * cols];
    let mut count = vec![0u8; rows * cols];
    let mut line = vec![0.0; rows.max(cols)];
    let mut hits = vec![false; rows.max(cols)];
    // Lines of `len` cells, the `a`-th holding cell `a·outer + b·inner` at position `b`.
    let mut lines = |n: usize, len: usize, outer: usize, inner: usize| {
        for a in 0..n {
            line[..len].fill(0.0);
            hits[..len].fill(false);
            let at = |b: usize| g[a * outer + b * inner];
            along(len, &at, &mut line[..len], &mut hits[..len]);
            for b in 0..len {
                if hits[b] {
                    sum[a * outer + b * inner] += line[b];
                    count[a * outer + b * inner] += 1;
                }
            }
        }
    };
    lines(rows, cols, cols, 1);
    lines(cols, rows, 1, cols);
    let mean = g.iter().filter(|v| !v.is_nan()).sum::<f64>() / grid.valid_count() as f64;
    let mirror = |x: usize, n: usize| {
        // Symmetric extension past the end (as the DCT's own boundary), folded again for
        // grids thinner than the overhang.
        let period = 2 * n;
        let y = x % period;
        if y < n {
            y
        } else {
            period - 1 - y
        }
    };
    let mut target = vec![0.0; nr * nc];
    let mut known = vec![false; nr * nc];
    for r in 0..nr {
        let sr = mirror(r, rows);
        for c in 0..nc {
            let sc = mirror(c, cols);
            let i = sr * cols + sc;
            let v = g[i];
            let here = r * nc + c;
            if v.is_nan() {
                target[here] = if count[i] > 0 {
                    sum[i] / count[i] as f64
                } else {
                    mean
                };
            } else {
                target[here] = v;
                known[here] = r < rows && c < cols;
            }
        }
    }
    Ok((target, known))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::compare_values;

    #[test]
    fn refills_go_on_from_the_quick_fit_and_change_nothing_on_a_complete_lattice() {
        // 35x35 cells: spacing 5 and 7 cover them exactly, 9 overhangs; a void breaks
        // completeness anywhere.
        let g = hills(35, 35);
        let mut holed = g.clone();
        holed.values_mut()[40] = f64::NAN;
        for (grid, s, complete) in [
            (&g, 5, true),
            (&g, 7, true),
            (&g, 9, false),
            (&holed, 5, false),
        ] {
            let quick = fit_with(grid, (s, s), 0.01, 0, None).unwrap();
            let full = fit_with(grid, (s, s), 0.01, FILL_ROUNDS, None).unwrap();
            assert_eq!(quick.complete, complete, "spacing {s}");
            assert_eq!(full.complete, complete, "spacing {s}");
            // Complete: the refills change nothing, bit for bit; else they do.
            assert_eq!(quick.values == full.values, complete, "spacing {s}");
            // Going on from the quick fit is the full fit, bit for bit.
            let on = refilled(grid, quick, FILL_ROUNDS).unwrap();
            assert!(on.values == full.values, "spacing {s}");
            assert_eq!(on.complete, complete, "spacing {s}");
        }
    }

    fn hills(rows: usize, cols: usize) -> Grid {
        let g = crate::synthetic::fractal_terrain(rows, cols, 120.0, 2);
        Grid::from_fn(rows, cols, |r, c| g.get(r, c).round())
    }

    #[test]
    fn refilling_the_unknown_cells_lowers_the_error_on_the_valid_ones() {
        let mut g = hills(47, 53);
        for r in 10..22 {
            for c in 5..19 {
                g.values_mut()[r * 53 + c] = f64::NAN;
            }
        }
        let err = |rounds: usize| {
            let f = fit(&g, 5, 5, 0.01, rounds).unwrap();
            let z = f.solver.decode(&f.values);
            let nc = f.solver.shape().cols();
            let crop: Vec<f64> = (0..47 * 53).map(|i| z[(i / 53) * nc + i % 53]).collect();
            compare_values(g.values(), &crop).rms
        };
        let (none, some) = (err(0), err(FILL_ROUNDS));
        assert!(some < none, "{none} -> {some}");
        assert!(some < 2.0, "{some}");
    }

    #[test]
    fn a_robust_fit_leaves_fewer_cells_far_off() {
        // Smooth hills with spikes: the plain fit bends towards the spikes, the Huber fit
        // gives them up and keeps more cells close.
        let mut g = hills(60, 60);
        for i in (0..3600).step_by(37) {
            g.values_mut()[i] += 200.0;
        }
        let far = |f: &Fitted, c: f64| {
            let z = f.solver.decode(&f.values);
            let nc = f.solver.shape().cols();
            (0..3600)
                .filter(|&i| (z[(i / 60) * nc + i % 60] - g.values()[i]).abs() > c)
                .count()
        };
        let plain = fit(&g, 3, 3, 0.01, FILL_ROUNDS).unwrap();
        let robust = fit_robust(&g, (3, 3), 0.01, Some((2.0, 4))).unwrap();
        let (a, b) = (far(&plain, 4.0), far(&robust, 4.0));
        assert!(b < a, "cells over 4: plain {a}, robust {b}");
        assert!(fit_robust(&g, (3, 3), 0.01, None).unwrap().values == plain.values);
    }

    #[test]
    fn quantised_lattice_decodes_within_the_step() {
        let g = hills(40, 41);
        let f = fit(&g, 3, 5, 0.01, FILL_ROUNDS).unwrap();
        let exact = {
            let z = f.solver.decode(&f.values);
            let nc = f.solver.shape().cols();
            (0..40 * 41)
                .map(|i| z[(i / 41) * nc + i % 41])
                .collect::<Vec<_>>()
        };
        let lat = quantise(&f, 2.0).unwrap();
        let z = surface(&f.solver, &lat, 40, 41);
        assert_eq!(z.len(), 40 * 41);
        let d = z
            .iter()
            .zip(&exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(d > 0.0 && d < 2.0, "{d}");
    }
}
