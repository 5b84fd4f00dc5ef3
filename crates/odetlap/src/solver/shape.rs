//! What every solver of a grid shape shares: the checks of a shape and a point set, and
//! the cache of what is made once per shape and `R`.

use crate::error::{Error, Result};
use std::sync::Arc;

/// Per-shape preparations kept for reuse: tiled grids have a few domain shapes, solved
/// over and over by every thread (the analysis of a 160x160 domain takes 0.034 s, its
/// numeric factorization 0.047 s; tile cores alternate between two sizes along a row, so
/// one solver a thread would redo the work at every other tile). Bounded: the oldest goes
/// when a new shape comes past this many.
pub(super) const KEPT_SHAPES: usize = 12;

/// Largest grid, in cells, whose preparations are kept: tile domains (at most 320x320 with
/// the default tiles) are; a large grid solved in one piece is not, as its preparations
/// take far more memory (its solver keeps them while it lives).
pub(super) const KEPT_CELLS: usize = 1 << 18;

/// A grid shape and the bits of `R`.
type ShapeKey = (usize, usize, u64);

/// What solvers of one grid shape and `R` share, made once and kept (see
/// [`KEPT_SHAPES`]).
pub(crate) struct ShapeCache<T> {
    kept: std::sync::Mutex<Vec<(ShapeKey, Arc<T>)>>,
}

impl<T> ShapeCache<T> {
    pub(crate) const fn new() -> Self {
        Self {
            kept: std::sync::Mutex::new(Vec::new()),
        }
    }

    /// The kept value for `rows` x `cols` and `r`, or `make`'s, then kept.
    pub(crate) fn get(
        &self,
        (rows, cols, r): (usize, usize, f64),
        make: impl FnOnce() -> Result<T>,
    ) -> Result<Arc<T>> {
        if rows * cols > KEPT_CELLS {
            return Ok(Arc::new(make()?));
        }
        let key = (rows, cols, r.to_bits());
        let find = |kept: &[(ShapeKey, Arc<T>)]| {
            kept.iter()
                .find(|(k, _)| *k == key)
                .map(|(_, a)| Arc::clone(a))
        };
        if let Some(a) = find(&self.kept.lock().unwrap_or_else(|e| e.into_inner())) {
            return Ok(a);
        }
        // Made outside the lock: two threads may both make one; either copy is the same.
        let made = Arc::new(make()?);
        let mut kept = self.kept.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(a) = find(&kept) {
            return Ok(a);
        }
        if kept.len() >= KEPT_SHAPES {
            kept.remove(0);
        }
        kept.push((key, Arc::clone(&made)));
        Ok(made)
    }
}

/// Checks a smoothness weight and a grid shape: `r` finite and positive, 2 cells or more.
pub(crate) fn check_shape(rows: usize, cols: usize, r: f64) -> Result<()> {
    if !(r.is_finite() && r > 0.0) {
        return Err(Error::config(format!("r must be finite and > 0 (was {r})")));
    }
    if rows * cols < 2 {
        return Err(Error::config(format!(
            "the grid must have at least 2 cells (was {rows}x{cols})"
        )));
    }
    Ok(())
}

/// Checks that `points` are in a grid of `n` cells, distinct and finite.
pub(crate) fn check_points(n: usize, points: &[(usize, f64)]) -> Result<()> {
    if points.is_empty() {
        return Err(Error::input("at least one point is needed to reconstruct"));
    }
    let mut seen = vec![false; n];
    for &(i, h) in points {
        if i >= n || seen[i] {
            return Err(Error::input(format!(
                "point index {i} is outside the grid or repeated"
            )));
        }
        if !h.is_finite() {
            return Err(Error::input(format!("point {i} has value {h}")));
        }
        seen[i] = true;
    }
    Ok(())
}
