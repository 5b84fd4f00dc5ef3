//! Raster file formats for odetlap: GeoTIFF, SRTM `.hgt` and ESRI ASCII grid, read into
//! the core's [`Grid`] (NaN = void) and [`RasterMeta`] (sample type, nodata,
//! georeferencing as GeoTIFF tags) and written back from them; EHdr/ENVI raw bands
//! (`.bil`, `.bip`, `.bsq` with their `.hdr`), DTED (`.dt0`, `.dt1`, `.dt2`) and USGS
//! ASCII DEM (`.dem`) read.
//!
//! Readers take the file's bytes and its name (the `.hgt` georeferencing lives in the
//! name) and, for formats with sidecar files, a function that returns a sidecar's bytes
//! by extension ([`read_with`]); writers append to a byte vector. Paths and I/O stay
//! with the caller.

#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod ascii_grid;
mod cog;
mod dted;
mod ehdr;
mod error;
mod georef;
mod geotiff;
mod hgt;
mod samples;
mod usgs_dem;

pub use error::{RasterError, Result};
pub use georef::{
    epsg, ground_spacing, metres_per_degree, pixel_is_point, shift_georef, GeoTransform,
    SpacingSource,
};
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
    /// A raw band (`.bil`, `.bip`, `.bsq`) with an ESRI EHdr or ENVI `.hdr` beside it
    /// (and optionally a `.prj`): read only.
    Ehdr,
    /// DTED level 0, 1 or 2 (`.dt0`, `.dt1`, `.dt2`): read only.
    Dted,
    /// USGS ASCII DEM (`.dem`): read only.
    UsgsDem,
}

impl Format {
    /// The format named by a file name's extension, if known.
    pub fn from_file_name(name: &str) -> Option<Format> {
        let ext = name.rsplit_once('.')?.1.to_ascii_lowercase();
        match ext.as_str() {
            "tif" | "tiff" | "gtiff" => Some(Format::GeoTiff),
            "hgt" => Some(Format::Hgt),
            "asc" => Some(Format::AsciiGrid),
            "bil" | "bip" | "bsq" => Some(Format::Ehdr),
            "dt0" | "dt1" | "dt2" => Some(Format::Dted),
            "dem" => Some(Format::UsgsDem),
            _ => None,
        }
    }

    /// The format of a file from its first bytes (TIFF magic, DTED's UHL, a USGS DEM's
    /// type A record) or, failing that, its name.
    pub fn detect(name: &str, head: &[u8]) -> Option<Format> {
        if head.starts_with(b"II*\0")
            || head.starts_with(b"MM\0*")
            || head.starts_with(b"II+\0")
            || head.starts_with(b"MM\0+")
        {
            return Some(Format::GeoTiff);
        }
        if dted::is_dted(head) {
            return Some(Format::Dted);
        }
        if usgs_dem::is_usgs_dem(head) && head.len() >= 1024 {
            return Some(Format::UsgsDem);
        }
        Self::from_file_name(name)
    }

    /// True for the formats [`write()`] writes.
    pub fn can_write(self) -> bool {
        matches!(self, Format::GeoTiff | Format::Hgt | Format::AsciiGrid)
    }

    /// Short name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Format::GeoTiff => "GeoTIFF",
            Format::Hgt => "SRTM .hgt",
            Format::AsciiGrid => "ESRI ASCII grid",
            Format::Ehdr => "EHdr/ENVI raw band",
            Format::Dted => "DTED",
            Format::UsgsDem => "USGS ASCII DEM",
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
    read_with(bytes, file_name, &mut |_| None)
}

/// [`read`] for formats whose file comes with others beside it: `sidecar(ext)` returns
/// the bytes of the file of the same name with extension `ext` (a raw band's `hdr` and
/// `prj`), or `None` when there is none.
///
/// # Errors
/// As [`read`]; a raw band without its `.hdr` is refused.
pub fn read_with(
    bytes: &[u8],
    file_name: &str,
    sidecar: &mut dyn FnMut(&str) -> Option<Vec<u8>>,
) -> Result<Raster> {
    match Format::detect(file_name, bytes) {
        Some(Format::GeoTiff) => geotiff::read(bytes),
        Some(Format::Hgt) => hgt::read(bytes, file_name),
        Some(Format::AsciiGrid) => ascii_grid::read(bytes),
        Some(Format::Ehdr) => {
            let hdr = sidecar("hdr").ok_or_else(|| {
                RasterError::format(
                    "EHdr/ENVI raw band",
                    "no .hdr header beside it (a raw band is described by its .hdr)",
                )
            })?;
            let prj = sidecar("prj");
            ehdr::read(bytes, &hdr, prj.as_deref())
        }
        Some(Format::Dted) => dted::read(bytes),
        Some(Format::UsgsDem) => usgs_dem::read(bytes),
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
        Format::Ehdr | Format::Dted | Format::UsgsDem => Err(RasterError::unsupported(
            format.name(),
            "writing it (odetlap reads it; write .tif, .hgt or .asc)",
        )),
    }
}

/// Writes `raster` as a Cloud-Optimized GeoTIFF: 256x256 tiles, deflate with a
/// predictor, overviews by averaging, every IFD before the tiles and the smallest
/// overview's tiles first, as GDAL's COG driver lays them out (GDAL reports the file as
/// `LAYOUT=COG`). Cells, voids and georeferencing as [`write()`] writes a GeoTIFF.
///
/// # Errors
/// [`RasterError::Unsupported`] for a file past 4 GiB (BigTIFF is not written).
pub fn write_cog(raster: &Raster, out: &mut Vec<u8>) -> Result<()> {
    cog::write(raster, out)
}

/// A GeoTIFF of one cell carrying `meta`'s georeferencing tags as the source raster had
/// them (tiepoint or transformation, pixel scale, GeoKeys with their double and ASCII
/// parameters): what a GIS reads to find the CRS exactly as it found the source's.
/// `None` when `meta` has no georeferencing.
///
/// ```
/// use odetlap::{RasterMeta, SampleType};
/// use odetlap_raster::{georef_geotiff, GeoTransform};
///
/// let mut meta = RasterMeta::new(SampleType::I16);
/// assert!(georef_geotiff(&meta)?.is_none());
/// let gt = GeoTransform { x0: 500.0, dx: 30.0, rx: 0.0, y0: 4000.0, ry: 0.0, dy: -30.0 };
/// meta.georef = gt.to_plain_tags();
/// let tiff = georef_geotiff(&meta)?.expect("georeferenced");
/// let back = odetlap_raster::read(&tiff, "carrier.tif")?;
/// assert_eq!(GeoTransform::from_meta(&back.meta), Some(gt));
/// # Ok::<(), odetlap_raster::RasterError>(())
/// ```
///
/// # Errors
/// What [`write()`] gives (nothing for tags a GeoTIFF holds).
pub fn georef_geotiff(meta: &RasterMeta) -> Result<Option<Vec<u8>>> {
    if meta.georef.is_empty() {
        return Ok(None);
    }
    let raster = Raster {
        grid: Grid::from_fn(1, 1, |_, _| 0.0),
        meta: RasterMeta {
            nodata: None,
            ..meta.clone()
        },
    };
    let mut tiff = Vec::new();
    write(&raster, Format::GeoTiff, &mut tiff)?;
    Ok(Some(tiff))
}

#[cfg(test)]
mod tests;
