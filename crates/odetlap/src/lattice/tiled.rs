//! The lattice method on a grid cut into tiles (an even grid of tiles without margins,
//! each with its own lattice and layers: `docs/format.md`, *`TDIR`*).
//!
//! Within an error bound every tile runs its own search (its spacing and value step are
//! its own: the smallest tile within the bound makes the smallest file). Under a byte
//! budget the tiles share the spacing, the value step and the correction bound, and the
//! search over those runs on the whole grid ([`Tiled`]): one quantiser step everywhere
//! spends the bytes where they buy the most error (each tile's marginal return is the
//! same, the condition of the best allocation at high rates), and the budget is the
//! file's, not a share per tile. Tiles are encoded in parallel; the file does not depend
//! on the number of threads.

use super::job::{Candidates, Encoded, Job, Output, Quantised};
use super::search::{Goal, Search};
use super::Fitted;
use crate::codec::directory::{self, TilePayload};
use crate::codec::{self, Content};
use crate::config::{LatticeParams, Tiles};
use crate::correction::{LayerRate, Rule};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::layout::{Layout, Rect, Tiling};
use crate::meta::{RasterMeta, SampleType};
use crate::metrics::StatsAccumulator;
use crate::pipeline::{drive, Order, TileEncoder};
use std::marker::PhantomData;

/// Tile side of [`Tiles::Auto`]: grids with a side over this are cut into tiles of about
/// this many cells a side.
pub(crate) const AUTO_TILE: usize = 1024;

/// The tiles of a `rows` x `cols` grid under `tiles`: `None` for one piece.
///
/// # Errors
/// [`Error::InvalidConfig`] for a tiling [`Tiling::new`] refuses (a margin is
/// refused before, by the configuration's check).
pub(crate) fn plan(rows: usize, cols: usize, tiles: Tiles) -> Result<Option<Layout>> {
    let tiling = match tiles {
        Tiles::Never => return Ok(None),
        Tiles::Auto if rows.max(cols) <= AUTO_TILE => return Ok(None),
        Tiles::Auto => Tiling {
            size: AUTO_TILE,
            margin: 0,
        },
        // A margin is refused by `CompressConfig::validate` (lattice tiles do not
        // overlap).
        Tiles::Always(t) => t.without_margin(),
    };
    let layout = Layout::new(rows, cols, tiling)?;
    Ok((layout.count() > 1).then_some(layout))
}

/// The cells of `rect` of `grid` and their void mask (`None` when none is void).
fn tile_input(grid: &Grid, mask: Option<&[bool]>, rect: Rect) -> Result<(Grid, Option<Vec<bool>>)> {
    let cols = grid.cols();
    let g = Grid::new(rect.rows(), rect.cols(), rect.cut(grid.values(), cols))?;
    let void = mask
        .map(|m| rect.cut(m, cols))
        .filter(|v| v.iter().any(|&x| x));
    Ok((g, void))
}

/// A tile of voids only, encoded.
fn void_tile() -> Encoded {
    let p = directory::void_payload();
    Encoded {
        bytes: p.bytes,
        kind: p.kind,
        nodes: 0,
        acc: StatsAccumulator::default(),
    }
}

/// Tile `t`'s fit.
fn tile_fit(fit: &[Option<Fitted>], t: usize) -> Result<&Fitted> {
    fit[t]
        .as_ref()
        .ok_or_else(|| Error::Solver("a tile lost its fit".into()))
}

/// Tile `t`'s surface.
fn tile_surface(surface: &[Option<Quantised>], t: usize) -> Result<&Quantised> {
    surface[t]
        .as_ref()
        .ok_or_else(|| Error::Solver("a tile lost its surface".into()))
}

/// The lattice method's per-tile encoder: `f` on the job of one tile's cells. Lattice
/// tiles are independent (no margins, no pins): each is its own file's worth of lattice,
/// detail and correction layers.
struct EachTile<'t, 'a, F, T> {
    tiled: &'t Tiled<'a>,
    f: F,
    out: PhantomData<fn() -> T>,
}

impl<F, T> TileEncoder for EachTile<'_, '_, F, T>
where
    F: Fn(usize, &Job<'_>) -> Result<T> + Sync,
    T: Send + Sync,
{
    type Out = Option<T>;
    type Report = ();

    fn order(&self) -> Order {
        Order::Independent
    }

    /// The tile's roughness: the sum of its cells' discrete Laplacians' magnitudes, on
    /// every fourth row and column (a rough tile's layers take longer to search and code).
    fn cost(&self, t: usize) -> f64 {
        let rect = self.tiled.layout.core(t);
        let (v, cols) = (self.tiled.grid.values(), self.tiled.grid.cols());
        let mut sum = 0.0;
        for r in (rect.r0 + 1..rect.r1.saturating_sub(1)).step_by(4) {
            for c in (rect.c0 + 1..rect.c1.saturating_sub(1)).step_by(4) {
                let i = r * cols + c;
                let lap = 4.0 * v[i] - v[i - 1] - v[i + 1] - v[i - cols] - v[i + cols];
                if lap.is_finite() {
                    sum += lap.abs();
                }
            }
        }
        sum
    }

    fn encode(&self, t: usize, _: &[Option<Option<T>>]) -> Result<Option<T>> {
        let tiled = self.tiled;
        let (g, void) = tile_input(tiled.grid, tiled.mask, tiled.layout.core(t))?;
        if g.valid_count() == 0 {
            return Ok(None);
        }
        let job = Job {
            grid: &g,
            sample_type: tiled.meta.sample_type,
            r: tiled.r,
            out: Output::Tile {
                void: void.as_deref(),
            },
            rule: tiled.rule,
            curvature: tiled.curvature,
        };
        (self.f)(t, &job).map(Some)
    }

    fn report(&self, _: &Option<T>) {}
}

/// A tiled grid: what its candidates share.
pub(crate) struct Tiled<'a> {
    pub grid: &'a Grid,
    pub meta: &'a RasterMeta,
    pub mask: Option<&'a [bool]>,
    pub r: f64,
    pub layout: Layout,
    /// How its tiles' correction layers pick their multiples.
    pub rule: Rule,
    /// The curvature limit of the file, applied to each tile (see [`Job::curvature`]).
    pub curvature: Option<f64>,
}

impl Tiled<'_> {
    /// `f` on every tile's job (in parallel, through the tiling layer's driver; results
    /// in tile order), `None` for tiles of voids only.
    fn each<T: Send + Sync>(
        &self,
        f: impl Fn(usize, &Job<'_>) -> Result<T> + Sync,
    ) -> Result<Vec<Option<T>>> {
        let encoder = EachTile {
            tiled: self,
            f,
            out: PhantomData,
        };
        drive(&self.layout, &encoder, &mut |_, ()| {})
    }

    /// The file of the tiles' encodings (tile order), their error merged in that order.
    fn assemble(&self, tiles: Vec<Option<Encoded>>) -> Result<Encoded> {
        let mut acc = StatsAccumulator::default();
        let payloads: Vec<TilePayload> = tiles
            .into_iter()
            .map(|t| {
                let t = t.unwrap_or_else(void_tile);
                acc.merge(&t.acc);
                t.payload()
            })
            .collect();
        let nodes = payloads.iter().map(|p| p.nodes).sum();
        let bytes = codec::write(
            (self.grid.rows(), self.grid.cols()),
            self.r,
            self.meta,
            self.mask,
            Content::LatticeTiles(&self.layout, &payloads, self.curvature),
        )?;
        Ok(Encoded {
            bytes,
            kind: 0,
            nodes,
            acc,
        })
    }

    /// The size of the file of the tiles' payloads `payload(t, job)`.
    fn payload_size(
        &self,
        payload: impl Fn(usize, &Job<'_>) -> Result<TilePayload> + Sync,
    ) -> Result<usize> {
        let tiles = self.each(|t, job| {
            let p = payload(t, job)?;
            Ok(Encoded {
                bytes: p.bytes,
                kind: p.kind,
                nodes: p.nodes,
                acc: StatsAccumulator::default(),
            })
        })?;
        Ok(self.assemble(tiles)?.bytes.len())
    }

    /// The file in which every tile is its own search's choice for `params` within
    /// `goal`'s bound, with its breadth (or its default step without a bound).
    pub(crate) fn each_its_own(&self, params: &LatticeParams, goal: &Goal) -> Result<Encoded> {
        let tiles = self.each(|_, job| job.run(params, goal))?;
        self.assemble(tiles)
    }
}

impl Candidates for Tiled<'_> {
    /// One fit per tile (`None`: voids only).
    type Fit = Vec<Option<Fitted>>;
    /// One surface per tile (`None`: voids only).
    type Surface = Vec<Option<Quantised>>;
    /// One per tile (`None`: voids only).
    type Rate = Vec<Option<LayerRate>>;

    fn fit(&self, spacing: usize, e: Option<f64>) -> Result<Self::Fit> {
        Ok(self
            .each(|_, job| job.fit(spacing, e))?
            .into_iter()
            .collect())
    }

    fn quick_fit(&self, spacing: usize) -> Result<Self::Fit> {
        self.each(|_, job| job.quick_fit(spacing))
    }

    fn quick_is_full(&self, quick: &Self::Fit) -> bool {
        quick.iter().flatten().all(|f| f.complete)
    }

    fn surface(&self, fit: &Self::Fit, step: f64) -> Result<Self::Surface> {
        self.each(|t, job| job.surface(tile_fit(fit, t)?, step))
    }

    fn detailed(&self, surface: &Self::Surface, delta: f64) -> Result<Self::Surface> {
        self.each(|t, job| job.detailed(tile_surface(surface, t)?, delta))
    }

    fn detailed_size(&self, surface: &Self::Surface, delta: f64) -> Result<usize> {
        self.payload_size(|t, job| job.detailed_plain(tile_surface(surface, t)?, delta))
    }

    fn encode_surface(&self, surface: &Self::Surface, e: Option<f64>) -> Result<Encoded> {
        let tiles = self.each(|t, job| job.encode_surface(tile_surface(surface, t)?, e))?;
        self.assemble(tiles)
    }

    fn measure_surface(
        &self,
        surface: &Self::Surface,
        bounds: &[Option<f64>],
    ) -> Result<Vec<Option<StatsAccumulator>>> {
        let tiles = self.each(|t, job| job.measure_surface(tile_surface(surface, t)?, bounds))?;
        let mut all: Vec<Option<StatsAccumulator>> =
            vec![Some(StatsAccumulator::default()); bounds.len()];
        for tile in tiles.into_iter().flatten() {
            for (a, t) in all.iter_mut().zip(tile) {
                *a = match (a.take(), t) {
                    (Some(mut a), Some(t)) => {
                        a.merge(&t);
                        Some(a)
                    }
                    _ => None,
                };
            }
        }
        Ok(all)
    }

    fn rate(&self, surface: &Self::Surface) -> Result<Self::Rate> {
        self.each(|t, job| job.rate(tile_surface(surface, t)?))
    }

    fn layer_bits(&self, rate: &Self::Rate, e: f64) -> Result<Option<f64>> {
        let bits = self.each(|t, job| match &rate[t] {
            Some(r) => job.layer_bits(r, e),
            None => Ok(Some(0.0)),
        })?;
        // Voids-only tiles have no layer; a bound a tile cannot hold, none for the grid.
        Ok(bits.into_iter().map(|b| b.unwrap_or(Some(0.0))).sum())
    }

    fn plain_size_of(&self, surface: &Self::Surface) -> Result<usize> {
        self.payload_size(|t, job| {
            let q = tile_surface(surface, t)?;
            job.write(&q.lattice, q.detail.as_deref(), None)
        })
    }

    fn plain_size(&self, fit: &Self::Fit, step: f64) -> Result<usize> {
        self.payload_size(|t, job| job.write_plain(tile_fit(fit, t)?, step))
    }

    fn fit_error(&self, fit: &Self::Fit) -> StatsAccumulator {
        let mut acc = StatsAccumulator::default();
        let each = self.each(|t, job| Ok(fit[t].as_ref().map(|f| job.fit_error(f))));
        for a in each.into_iter().flatten().flatten().flatten() {
            acc.merge(&a);
        }
        acc
    }

    fn sample_type(&self) -> SampleType {
        self.meta.sample_type
    }

    fn largest(&self) -> f64 {
        crate::correction::largest_magnitude(self.grid)
    }

    fn shape(&self) -> (usize, usize) {
        (self.grid.rows(), self.grid.cols())
    }

    fn valid_count(&self) -> usize {
        self.grid.valid_count()
    }
}
