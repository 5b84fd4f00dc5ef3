//! How a grid is cut into tiles: the tiling (core size and margin), rectangles of cells,
//! and the layout of one grid (cores, domains, blending weights). Geometry only: it
//! depends on nothing but the error type, so the container, the tile loops and the
//! decoders all build on it.
//!
//! The grid is cut into a `tr` x `tc` array of *cores* of about `size` x `size` cells
//! (cut evenly: core `i` of an axis of length `n` split in `k` spans cells
//! `⌊i·n/k⌋ .. ⌊(i+1)·n/k⌋`). A tile's *domain* is its core grown by `margin` cells on
//! every side (clipped to the grid); its blending weight is 1 inside the core, falling
//! linearly to 0 across the margin.

use crate::error::{Error, Result};

/// How a grid is cut into tiles: built by [`Tiling::new`], which refuses sizes no
/// layout can have.
///
/// ```
/// use odetlap::Tiling;
///
/// let t = Tiling::new(128, 16)?;
/// assert_eq!((t.size(), t.margin()), (128, 16));
/// assert_eq!(t.without_margin().margin(), 0);
/// assert_eq!(Tiling::DEFAULT.size(), 256);
/// assert!(Tiling::new(8, 0).is_err()); // cores under 16 cells
/// assert!(Tiling::new(64, 40).is_err()); // a margin past half the core
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tiling {
    pub(crate) size: usize,
    pub(crate) margin: usize,
}

impl Tiling {
    /// The default tiling of large grids: 256-cell cores, 32-cell margins.
    pub const DEFAULT: Tiling = Tiling {
        size: 256,
        margin: 32,
    };

    /// The default tiling of large grids whose tiles each stop on their own (an RMS
    /// target, an iteration count, an error bound's lattice): 64-cell cores, 8-cell
    /// margins (the research loop's; see `CompressConfig::tiling`).
    pub const SMALL: Tiling = Tiling {
        size: 64,
        margin: 8,
    };

    /// Cores of about `size` x `size` cells, each solve reaching `margin` cells beyond its
    /// core.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] unless `size` is at least 16 and `margin` at most
    /// `size / 2`.
    pub fn new(size: usize, margin: usize) -> Result<Tiling> {
        let t = Tiling { size, margin };
        t.validate()?;
        Ok(t)
    }
    /// Side of a tile's core, in cells (at least 16).
    pub fn size(&self) -> usize {
        self.size
    }
    /// Cells each tile's solve reaches beyond its core (at most `size / 2`).
    pub fn margin(&self) -> usize {
        self.margin
    }
    /// The same cores without margins.
    pub fn without_margin(self) -> Tiling {
        Tiling { margin: 0, ..self }
    }

    /// Checks the sizes (the rule of [`Tiling::new`]).
    pub(crate) fn validate(&self) -> Result<()> {
        if self.size < 16 || self.margin > self.size / 2 {
            return Err(Error::config(format!(
                "tiles need size >= 16 and margin <= size / 2 (were {} and {})",
                self.size, self.margin
            )));
        }
        Ok(())
    }
}

/// A half-open rectangle of cells: rows `r0..r1`, columns `c0..c1` (what
/// [`decompress_window`](crate::decompress_window) takes).
///
/// ```
/// use odetlap::Rect;
///
/// let w = Rect { r0: 10, r1: 14, c0: 20, c1: 25 };
/// assert_eq!((w.rows(), w.cols()), (4, 5));
/// assert!(w.holds(13, 24) && !w.holds(14, 24));
/// assert!(w.meets(&Rect::whole(11, 21)) && !w.meets(&Rect::whole(10, 100)));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// First row.
    pub r0: usize,
    /// One past the last row.
    pub r1: usize,
    /// First column.
    pub c0: usize,
    /// One past the last column.
    pub c1: usize,
}

impl Rect {
    /// Rows.
    pub fn rows(&self) -> usize {
        self.r1 - self.r0
    }
    /// Columns.
    pub fn cols(&self) -> usize {
        self.c1 - self.c0
    }
    /// Whether the two rectangles share a cell.
    pub fn meets(&self, o: &Rect) -> bool {
        self.r0 < o.r1 && o.r0 < self.r1 && self.c0 < o.c1 && o.c0 < self.c1
    }
    /// The whole of a `rows` x `cols` grid.
    pub fn whole(rows: usize, cols: usize) -> Rect {
        Rect {
            r0: 0,
            r1: rows,
            c0: 0,
            c1: cols,
        }
    }
    /// Whether the cell is inside.
    pub fn holds(&self, r: usize, c: usize) -> bool {
        (self.r0..self.r1).contains(&r) && (self.c0..self.c1).contains(&c)
    }
    /// Its cells of `all`, a row-major grid `cols` wide, row-major.
    pub(crate) fn cut<T: Copy>(&self, all: &[T], cols: usize) -> Vec<T> {
        let mut out = Vec::with_capacity(self.rows() * self.cols());
        for r in self.r0..self.r1 {
            out.extend_from_slice(&all[r * cols + self.c0..r * cols + self.c1]);
        }
        out
    }
}

/// The tiles of one grid: a [`Tiling`] laid on a `rows` x `cols` grid, its cores cut
/// evenly (the module's rule).
///
/// ```
/// use odetlap::layout::Layout;
/// use odetlap::{Rect, Tiling};
///
/// let layout = Layout::new(1000, 300, Tiling::new(256, 8)?)?;
/// assert_eq!((layout.tile_grid(), layout.count()), ((4, 2), 8));
/// assert_eq!(layout.tiling(), Tiling::new(256, 8)?);
/// assert_eq!(layout.core(3), Rect { r0: 250, r1: 500, c0: 150, c1: 300 });
/// assert_eq!(layout.domain(3), Rect { r0: 242, r1: 508, c0: 142, c1: 300 });
/// # Ok::<(), odetlap::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    rows: usize,
    cols: usize,
    margin: usize,
    size: usize,
    tr: usize,
    tc: usize,
}

fn split(len: usize, n: usize, i: usize) -> (usize, usize) {
    (i * len / n, (i + 1) * len / n)
}

/// Weight along one axis of a cell at `x` for a core `[a, b)` with `margin`.
#[cfg(feature = "research")]
pub(crate) fn ramp(x: usize, a: usize, b: usize, margin: usize) -> f64 {
    let d = if x < a {
        a - x
    } else if x >= b {
        x + 1 - b
    } else {
        0
    };
    if d > margin {
        0.0
    } else {
        1.0 - d as f64 / (margin + 1) as f64
    }
}

impl Layout {
    /// The layout of `tiling` on a `rows` x `cols` grid.
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] when the tiling fails the rule of [`Tiling::new`] (a size of 0
    /// included), so no layout with empty tiles exists.
    pub fn new(rows: usize, cols: usize, tiling: Tiling) -> Result<Layout> {
        tiling.validate()?;
        Ok(Layout {
            rows,
            cols,
            margin: tiling.margin,
            size: tiling.size,
            tr: rows.div_ceil(tiling.size).max(1),
            tc: cols.div_ceil(tiling.size).max(1),
        })
    }

    /// Columns of the grid.
    #[cfg(feature = "research")]
    pub(crate) fn grid_cols(&self) -> usize {
        self.cols
    }
    /// Cells each tile's solve reaches beyond its core.
    #[cfg(feature = "research")]
    pub(crate) fn margin(&self) -> usize {
        self.margin
    }

    /// The tiling this layout was made from.
    pub fn tiling(&self) -> Tiling {
        Tiling {
            size: self.size,
            margin: self.margin,
        }
    }

    /// Tiles down and across: `(tr, tc)`.
    pub fn tile_grid(&self) -> (usize, usize) {
        (self.tr, self.tc)
    }

    /// Number of tiles.
    pub fn count(&self) -> usize {
        self.tr * self.tc
    }

    /// Core of tile `t` (row-major tile order).
    pub fn core(&self, t: usize) -> Rect {
        let (r0, r1) = split(self.rows, self.tr, t / self.tc);
        let (c0, c1) = split(self.cols, self.tc, t % self.tc);
        Rect { r0, r1, c0, c1 }
    }

    /// Domain of tile `t`: its core grown by the margin, clipped to the grid.
    pub fn domain(&self, t: usize) -> Rect {
        let c = self.core(t);
        Rect {
            r0: c.r0.saturating_sub(self.margin),
            r1: (c.r1 + self.margin).min(self.rows),
            c0: c.c0.saturating_sub(self.margin),
            c1: (c.c1 + self.margin).min(self.cols),
        }
    }

    #[cfg(feature = "research")]
    /// Blending weight of tile `t` at cell `(r, c)` (0 outside its domain). The blend in
    /// [`solve_tile_rows`] takes it as its two ramps, the column one computed once a tile.
    #[cfg(test)]
    pub fn weight(&self, t: usize, r: usize, c: usize) -> f64 {
        let k = self.core(t);
        ramp(r, k.r0, k.r1, self.margin) * ramp(c, k.c0, k.c1, self.margin)
    }

    /// The tile whose core holds cell `(r, c)`.
    #[cfg(test)]
    pub(crate) fn tile_of(&self, r: usize, c: usize) -> usize {
        let find = |x: usize, len: usize, n: usize| {
            let mut i = (x * n / len).min(n - 1);
            while split(len, n, i).0 > x {
                i -= 1;
            }
            while split(len, n, i).1 <= x {
                i += 1;
            }
            i
        };
        find(r, self.rows, self.tr) * self.tc + find(c, self.cols, self.tc)
    }

    #[cfg(feature = "research")]
    /// Tiles whose cores meet domain of `t` (itself and its neighbours), in tile order.
    pub(crate) fn neighbours(&self, t: usize) -> impl Iterator<Item = usize> + '_ {
        let (i, j) = (t / self.tc, t % self.tc);
        let rows = i.saturating_sub(1)..(i + 2).min(self.tr);
        rows.flat_map(move |a| {
            (j.saturating_sub(1)..(j + 2).min(self.tc)).map(move |b| a * self.tc + b)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_of_invalid_tilings_cannot_be_made() {
        for (size, margin) in [(0, 0), (15, 2), (64, 33)] {
            assert!(Layout::new(100, 100, Tiling { size, margin }).is_err());
        }
        assert!(Layout::new(100, 100, Tiling::SMALL).is_ok());
    }

    #[test]
    fn cores_partition_the_grid_and_domains_add_the_margin() {
        let l = Layout::new(
            1000,
            530,
            Tiling {
                size: 256,
                margin: 32,
            },
        )
        .unwrap();
        assert_eq!((l.tr, l.tc, l.count()), (4, 3, 12));
        let mut seen = vec![0u8; 1000 * 530];
        for t in 0..l.count() {
            let k = l.core(t);
            assert!(k.rows() <= 256 && k.cols() <= 256 && k.rows() >= 128);
            for r in k.r0..k.r1 {
                for c in k.c0..k.c1 {
                    seen[r * 530 + c] += 1;
                }
            }
            let d = l.domain(t);
            assert_eq!(d.r0, k.r0.saturating_sub(32));
            assert!(d.r1 <= 1000 && d.c1 <= 530);
        }
        assert!(seen.iter().all(|&s| s == 1));
        for r in 0..1000 {
            for c in (0..530).step_by(7) {
                assert!(l.core(l.tile_of(r, c)).holds(r, c), "{r},{c}");
            }
        }
    }

    #[cfg(feature = "research")]
    #[test]
    fn weights_are_one_in_the_core_and_fall_across_the_margin() {
        let l = Layout::new(
            100,
            100,
            Tiling {
                size: 50,
                margin: 4,
            },
        )
        .unwrap();
        // Tile 0's core is rows and columns 0..50.
        assert_eq!(l.weight(0, 10, 10), 1.0);
        assert_eq!(l.weight(0, 10, 50), 0.8);
        assert!((l.weight(0, 10, 53) - 0.2).abs() < 1e-12);
        assert_eq!(l.weight(0, 10, 54), 0.0);
        // Every cell has total weight at least 1.
        for r in 0..100 {
            for c in 0..100 {
                let w: f64 = (0..4).map(|t| l.weight(t, r, c)).sum();
                assert!(w >= 1.0, "{r},{c}: {w}");
            }
        }
    }
}
