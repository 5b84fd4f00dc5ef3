//! The plain structures and enums the C API passes: sample types, a file's description,
//! compression options.

use odetlap::SampleType;

/// The type of a raster's cells (the `.odtl` header's codes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OdtlSampleType {
    /// Signed 16-bit integers.
    Int16 = 1,
    /// Unsigned 16-bit integers.
    Uint16 = 2,
    /// Signed 32-bit integers.
    Int32 = 3,
    /// 32-bit IEEE floats.
    Float32 = 4,
    /// 64-bit IEEE floats.
    Float64 = 5,
}

impl OdtlSampleType {
    pub(crate) fn from_library(t: SampleType) -> OdtlSampleType {
        match t {
            SampleType::I16 => OdtlSampleType::Int16,
            SampleType::U16 => OdtlSampleType::Uint16,
            SampleType::I32 => OdtlSampleType::Int32,
            SampleType::F32 => OdtlSampleType::Float32,
            _ => OdtlSampleType::Float64,
        }
    }

    /// The type of a C caller's code, which may be any integer: `None` for one that
    /// names none.
    pub(crate) fn library(code: u32) -> Option<SampleType> {
        u8::try_from(code).ok().and_then(SampleType::from_code)
    }
}

/// Bytes a cell of `t` takes.
pub(crate) fn cell_bytes(t: SampleType) -> usize {
    match t {
        SampleType::I16 | SampleType::U16 => 2,
        SampleType::I32 | SampleType::F32 => 4,
        _ => 8,
    }
}

/// What an opened file holds (`odtl_reader_info`). Unset numbers are NaN.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct OdtlInfo {
    /// Format version, major (1).
    pub format_major: u32,
    /// Format version, minor.
    pub format_minor: u32,
    /// Grid rows.
    pub rows: u64,
    /// Grid columns.
    pub cols: u64,
    /// The original raster's cell type (an `OdtlSampleType` code).
    pub sample_type: u32,
    /// 1 when the raster has a nodata value.
    pub has_nodata: u32,
    /// The nodata value (NaN when there is none).
    pub nodata: f64,
    /// 1 when the file is georeferenced.
    pub has_geotransform: u32,
    /// 1 when its georeferencing has no rotation terms.
    pub north_up: u32,
    /// GDAL's geotransform: x of the top-left corner, x step per column, x step per
    /// row, y of the top-left corner, y step per column, y step per row.
    pub geotransform: [f64; 6],
    /// The CRS's EPSG code as the file's GeoKeys name it; 0 when they name none (read
    /// the CRS from `odtl_reader_georef_geotiff` then).
    pub epsg: u32,
    /// Tiles down.
    pub tiles_down: u64,
    /// Tiles across.
    pub tiles_across: u64,
    /// The largest tile's rows: a block height whose blocks meet at most two tiles down.
    pub block_rows: u64,
    /// The largest tile's columns.
    pub block_cols: u64,
    /// Lattice nodes over all tiles.
    pub nodes: u64,
    /// Overview levels (`odtl_reader_read_overview`): level `k` is the grid reduced
    /// `2^k` times on each side, down to 256 cells on the longer side.
    pub overview_count: u32,
    /// The error bound the encoder was asked to meet (NaN: none asked).
    pub max_error_asked: f64,
    /// The RMS target the encoder was asked to meet (NaN: none asked).
    pub max_rms_asked: f64,
    /// The largest error the encoder measured on the decoded grid (NaN: not recorded).
    pub max_error: f64,
    /// The RMS error the encoder measured on the decoded grid (NaN: not recorded).
    pub rms: f64,
    /// The file's size in bytes.
    pub file_bytes: u64,
}

/// How `odtl_compress` compresses. Start from `odtl_compress_options_default` and set
/// what you need; with no target set, every valid cell within 1% of the grid's
/// elevation range (what `odetlap compress` does with no options).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct OdtlCompressOptions {
    /// Every valid cell within this of the original (grid units); NaN: unset.
    pub max_error: f64,
    /// The smallest file whose RMS error is at most this; NaN: unset.
    pub max_rms: f64,
    /// The file at most this many bytes, its error as small as it can be; 0: unset.
    pub bytes: u64,
    /// 1 when `nodata` marks void cells of the input (and is kept in the file).
    pub has_nodata: u32,
    /// The input's nodata value (with `has_nodata`).
    pub nodata: f64,
    /// Threads to compress with; 0: one a core. The file does not depend on it.
    pub threads: u32,
    /// A GeoTIFF whose georeferencing tags (ModelPixelScale, ModelTiepoint,
    /// ModelTransformation, the GeoKeys) the file keeps, or null; its cells are not read.
    pub georef_geotiff: *const u8,
    /// Bytes of `georef_geotiff`.
    pub georef_geotiff_len: usize,
    /// How hard the search tries within an error bound, 1 (fastest) to 9 (smallest
    /// files); 0: the default (3). Every level meets the bound and decodes alike.
    pub effort: u32,
}

impl Default for OdtlCompressOptions {
    fn default() -> Self {
        Self {
            max_error: f64::NAN,
            max_rms: f64::NAN,
            bytes: 0,
            has_nodata: 0,
            nodata: f64::NAN,
            threads: 0,
            georef_geotiff: std::ptr::null(),
            georef_geotiff_len: 0,
            effort: 0,
        }
    }
}
