//! # odetlap
//!
//! Lossy compression of terrain elevation grids (DEMs) with ODETLAP, the Over-determined
//! Laplacian approximation (Xie, Franklin, Cutler, Andrade, Inanc and Tracy, SPIE 2007).
//!
//! A grid is represented by a small set of stored points; the decoder rebuilds every
//! cell as the least-squares solution of "each cell is the mean of its neighbours" (weight
//! R) and "each stored point keeps its elevation". The lattice method, this library's,
//! fits the values of a regular lattice in the DCT domain, adds a wavelet detail layer
//! and bounds the error with a correction layer, all range coded (`docs/algorithm.md`);
//! its files are the `.odtl` format 1 (`docs/format.md`).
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
//! The detailed API: every setting, the error measured, the file's header.
//!
//! ```
//! use odetlap::{compress_with, decompress_with, CompressConfig, DecodeLimits, Grid, RasterMeta, SampleType};
//!
//! let grid = Grid::from_fn(40, 50, |r, c| (100.0 + 30.0 * (r as f64 / 7.0).sin() * (c as f64 / 9.0).cos()).round());
//! let meta = RasterMeta::new(SampleType::I16);
//! let config = CompressConfig::default().with_max_error(1.0)?;
//! let out = compress_with(&grid, &meta, &config)?;
//! assert!(out.stats.max_abs <= 1.0);
//! let back = decompress_with(&out.bytes, &DecodeLimits::default())?;
//! assert_eq!((back.grid.rows(), back.grid.cols()), (40, 50));
//! assert_eq!(back.header.format, (1, 0));
//! # Ok::<(), odetlap::Error>(())
//! ```
//!
//! The paper's method and the fitted method, their point selection and their research
//! container are in the `research` module with the `research` feature (`docs/reproduction.md`).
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
/// The `.odtl` container: header, sections, payloads, limits.
pub mod codec;
/// `compress`: the method a configuration asks for, its file checked.
mod compress;
/// Compression settings.
pub mod config;
/// The correction layer's encoder: the step and multiples that bound the error.
mod correction;
/// `decompress`: a file's parts solved, corrections added, voids restored.
mod decompress;
/// The library's error type.
pub mod error;
/// A file's header and parts, whichever container holds them.
mod file;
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
/// Files opened once, windows read through a cache of decoded tiles.
mod reader;
/// Research (the `research` feature): the paper's method, the fitted method, their
/// container.
#[cfg(feature = "research")]
pub mod research;
/// The ODETLAP least-squares solver.
pub mod solver;
/// Surfaces from scattered points and contours.
pub mod surface;
/// Synthetic terrains for demos and tests.
pub mod synthetic;
/// Slope, hillshade and slope error.
pub mod terrain;
/// The CDF 9/7 wavelet of the detail layer.
mod wavelet;

pub use api::{compress, decompress, Config, Target};
pub use codec::{DecodeLimits, Header, Layers, Metadata, StoredMethod};
pub use compress::{compress as compress_with, Compressed};
pub use config::{CompressConfig, LatticeParams, Method, StopRules, Tiles};
pub use decompress::{
    decompress as decompress_with, decompress_window, decompress_with_progress,
    decompress_with_transforms, represent, Decompressed,
};
pub use error::{Error, Limit, Result};
pub use file::{inspect, node_cells, read_header, FileInfo};
pub use grid::Grid;
pub use layout::{Rect, Tiling};
pub use meta::{GeoTag, RasterMeta, SampleType, TagValue};
pub use metrics::{compare, ErrorStats};
pub use reader::Reader;
pub use solver::Transforms;

#[cfg(test)]
mod tests;
