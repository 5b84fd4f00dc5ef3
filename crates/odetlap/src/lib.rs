//! # odetlap
//!
//! Lossy compression of terrain elevation grids (DEMs) with ODETLAP, the Over-determined
//! Laplacian approximation (Xie, Franklin, Cutler, Andrade, Inanc and Tracy, SPIE 2007).
//!
//! A grid is represented by a small set of stored points; the decoder rebuilds every
//! cell as the least-squares solution of "each cell is the mean of its neighbours" (weight
//! R) and "each stored point keeps its elevation". The paper's encoder picks the points:
//! an initial set, then repeatedly the cells of largest error; the lattice method fits
//! the values of a regular lattice and bounds the error with a correction layer.
//!
//! The simple API: a grid and a [`Target`] in, bytes out.
//!
//! ```
//! use odetlap::{compress, decompress, Config, Grid, SampleType, Target};
//!
//! let grid = Grid::from_fn(40, 50, |r, c| (100.0 + 30.0 * (r as f64 / 7.0).sin() * (c as f64 / 9.0).cos()).round());
//! let config = Config::new(Target::MaxError(2.0))?.with_sample_type(SampleType::I16)?;
//! let bytes = compress(&grid, &config)?;
//! let back = decompress(&bytes)?;
//! assert!(grid.values().iter().zip(back.values()).all(|(a, b)| (a - b).abs() <= 2.0));
//! # Ok::<(), odetlap::Error>(())
//! ```
//!
//! The detailed API: every setting, the progress of the loop, the error measured.
//!
//! ```
//! use odetlap::{compress_with, decompress_with, CompressConfig, DecodeLimits, Grid, RasterMeta, SampleType};
//!
//! let grid = Grid::from_fn(40, 50, |r, c| (100.0 + 30.0 * (r as f64 / 7.0).sin() * (c as f64 / 9.0).cos()).round());
//! let meta = RasterMeta::new(SampleType::I16);
//! let config = CompressConfig::paper().with_points(200)?;
//! let out = compress_with(&grid, &meta, &config, &mut |_| {})?;
//! assert_eq!(out.points, 200);
//! let back = decompress_with(&out.bytes, &DecodeLimits::default())?;
//! assert_eq!((back.grid.rows(), back.grid.cols()), (40, 50));
//! # Ok::<(), odetlap::Error>(())
//! ```
//!
//! The library never prints and never touches a file: it takes and returns grids and
//! bytes. File formats live in `odetlap-raster`, the command line in `odetlap-cli`.

#![deny(missing_docs)]
#![forbid(unsafe_code)]

/// The simple API: `compress(&grid, &config)`, `decompress(&bytes)`.
mod api;
/// The lattice method's stages one at a time, for the benches (not API).
#[cfg(any(test, feature = "bench"))]
#[doc(hidden)]
pub mod bench;
/// The `.odtl` container: header, sections, point schemes, limits.
pub mod codec;
/// `compress`: the method a configuration asks for, its file checked.
mod compress;
/// Compression settings.
pub mod config;
/// `decompress`: a file's parts solved, corrections added, voids restored.
mod decompress;
/// The library's error type.
pub mod error;
/// Least-squares point values.
pub mod fit;
/// The fitted method's encoder and searches.
mod fitted_search;
/// The elevation grid.
pub mod grid;
/// The lattice method's fit, quantisation and surface.
mod lattice;
/// How a grid is cut into tiles: tilings, rectangles, layouts.
pub mod layout;
/// Sample type, nodata and georeferencing carried through compression.
pub mod meta;
/// Error figures between grids.
pub mod metrics;
/// The tiling layer: a per-tile encoder driven over a layout.
mod pipeline;
/// The stored point set.
pub mod points;
/// The refinement loop.
pub mod refine;
/// Point selection strategies.
mod select;
/// The ODETLAP least-squares solver.
pub mod solver;
/// Surfaces from scattered points and contours.
pub mod surface;
/// Synthetic terrains for demos and tests.
pub mod synthetic;
/// Slope, hillshade and slope error.
pub mod terrain;
/// Tiled compression of large grids.
pub mod tiles;
/// The CDF 9/7 wavelet of the detail layer.
mod wavelet;

pub use api::{compress, decompress, Config, Target};
pub use codec::{
    decode_points, inspect, read_header, DecodeLimits, FileInfo, Header, Layers, Metadata,
    PointScheme, StoredMethod,
};
pub use compress::{compress as compress_with, Compressed};
pub use config::{
    CompressConfig, FitParams, InitialSelection, LatticeParams, LoopSolves, Method, StopRules,
    Tiles,
};
pub use decompress::{
    decompress as decompress_with, decompress_window, decompress_with_progress,
    decompress_with_transforms, represent, Decompressed,
};
pub use error::{Error, Result};
pub use grid::Grid;
pub use meta::{GeoTag, RasterMeta, SampleType, TagValue};
pub use metrics::{compare, ErrorStats};
pub use refine::{refine, Refinement};
pub use solver::Transforms;
pub use tiles::{Rect, Tiling};

/// The initial point set of a strategy alone (paper 4.1): `count` distinct valid cells of
/// `grid` (row-major indices, sorted), as the refinement loop would start from with the
/// same `seed`. For timing and inspecting the strategies.
pub fn initial_points(grid: &Grid, how: InitialSelection, count: usize, seed: u64) -> Vec<usize> {
    let mut cells = select::initial(grid, how, count.min(grid.valid_count()), seed);
    cells.sort_unstable();
    cells
}
pub use refine::{IterationStats, StopReason};

#[cfg(test)]
mod tests;
