//! Raster file formats for odetlap: GeoTIFF, SRTM `.hgt` and ESRI ASCII grid, read into
//! the core's [`Grid`] (NaN = void) and [`RasterMeta`] (sample type, nodata,
//! georeferencing as GeoTIFF tags) and written back from them.
//!
//! Readers take the file's bytes and its name (the `.hgt` georeferencing lives in the
//! name); writers append to a byte vector. Paths and I/O stay with the caller.

#![deny(missing_docs)]

mod ascii_grid;
mod error;
mod georef;
mod geotiff;
mod hgt;
mod samples;

pub use error::{RasterError, Result};
pub use georef::{ground_spacing, metres_per_degree, shift_georef, GeoTransform, SpacingSource};
pub use hgt::tile_name as hgt_tile_name;

use odetlap::{Grid, RasterMeta};

/// A raster: cell values and everything else about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    /// Cell values, row-major, north row first; voids are NaN.
    pub grid: Grid,
    /// Sample type, nodata and georeferencing.
    pub meta: RasterMeta,
}

/// A raster file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Format {
    /// GeoTIFF (`.tif`, `.tiff`).
    GeoTiff,
    /// SRTM height file (`.hgt`): big-endian int16, 1201² or 3601² cells.
    Hgt,
    /// ESRI ASCII grid (`.asc`).
    AsciiGrid,
}

impl Format {
    /// The format named by a file name's extension, if known.
    pub fn from_file_name(name: &str) -> Option<Format> {
        let ext = name.rsplit_once('.')?.1.to_ascii_lowercase();
        match ext.as_str() {
            "tif" | "tiff" | "gtiff" => Some(Format::GeoTiff),
            "hgt" => Some(Format::Hgt),
            "asc" => Some(Format::AsciiGrid),
            _ => None,
        }
    }

    /// The format of a file from its first bytes (TIFF magic) or, failing that, its name.
    pub fn detect(name: &str, head: &[u8]) -> Option<Format> {
        if head.starts_with(b"II*\0")
            || head.starts_with(b"MM\0*")
            || head.starts_with(b"II+\0")
            || head.starts_with(b"MM\0+")
        {
            return Some(Format::GeoTiff);
        }
        Self::from_file_name(name)
    }

    /// Short name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Format::GeoTiff => "GeoTIFF",
            Format::Hgt => "SRTM .hgt",
            Format::AsciiGrid => "ESRI ASCII grid",
        }
    }
}

/// Reads a raster from `bytes`; `file_name` picks the format when the bytes do not, and
/// georeferences `.hgt` files.
///
/// # Errors
/// [`RasterError::UnknownFormat`] when neither bytes nor name tell the format; a format
/// error naming the problem otherwise.
pub fn read(bytes: &[u8], file_name: &str) -> Result<Raster> {
    match Format::detect(file_name, bytes) {
        Some(Format::GeoTiff) => geotiff::read(bytes),
        Some(Format::Hgt) => hgt::read(bytes, file_name),
        Some(Format::AsciiGrid) => ascii_grid::read(bytes),
        None => Err(RasterError::UnknownFormat(file_name.to_string())),
    }
}

/// Writes `raster` in `format`, its cells as `raster.meta.sample_type` (rounded and
/// clamped as [`odetlap::SampleType::represent`] does), void cells as the nodata value.
///
/// A valid cell whose value would equal the nodata value is moved one unit (integers) or
/// one float step away from it, so voids and data never mix.
pub fn write(raster: &Raster, format: Format, out: &mut Vec<u8>) -> Result<()> {
    match format {
        Format::GeoTiff => geotiff::write(raster, out),
        Format::Hgt => hgt::write(raster, out),
        Format::AsciiGrid => ascii_grid::write(raster, out),
    }
}

#[cfg(test)]
mod tests;
