//! The C API of odetlap: open an `.odtl` stream from memory, read its description and
//! metadata, decode any window into the caller's buffer (solving only the tiles it
//! reaches, through a cache of decoded tiles), and compress a caller's buffer.
//!
//! `include/odetlap.h` is made from this crate by cbindgen (`tests/header.rs` checks the
//! committed one is current). Every function returns an `OdtlStatus` (or is infallible),
//! catches any panic before it reaches the caller, and leaves a message for
//! `odtl_last_error`; memory the API hands out is freed with the API (`odtl_free`,
//! `odtl_reader_close`). An `OdtlReader` may be read from several threads at once.
//!
//! ```c
//! OdtlReader *r;
//! if (odtl_reader_open(bytes, len, 0, &r) != ODTL_STATUS_OK) {
//!     fprintf(stderr, "%s\n", odtl_last_error());
//!     return 1;
//! }
//! OdtlInfo info;
//! odtl_reader_info(r, &info);
//! int16_t *cells = malloc(256 * 256 * 2);
//! odtl_reader_read(r, 0, 0, 256, 256, ODTL_SAMPLE_TYPE_INT16, -32768.0, cells, 256 * 256 * 2);
//! odtl_reader_close(r);
//! ```

// The one crate of the library's that is not `forbid(unsafe_code)`: a C API takes raw
// pointers. Each unsafe block says what it relies on; nothing else is unsafe.
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

mod cells;
mod status;
mod types;

pub use status::{odtl_last_error, OdtlStatus};
pub use types::{OdtlCompressOptions, OdtlInfo, OdtlSampleType};

use odetlap::{DecodeLimits, Reader, Rect};
use status::{fail, from_error, guard};
use std::ffi::{c_char, c_void, CString};

/// An opened `.odtl` file (opaque).
pub struct OdtlReader {
    reader: Reader,
    /// Its metadata as (key, value) strings, in `odtl_reader_metadata` order.
    metadata: Vec<(CString, CString)>,
    file_bytes: u64,
}

/// The library's release, e.g. "0.1.0": static, NUL-terminated.
#[no_mangle]
pub extern "C" fn odtl_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// Opens the `.odtl` file in `data[0..len]`: checks it (magic, version, features,
/// length, checksum), refuses a grid of more than `max_cells` cells (0: the default
/// limit, 2^26 cells) and reads everything but the tiles. The bytes are not kept: the
/// caller may free them once this returns. On success `*out` is a reader to close with
/// `odtl_reader_close`; on failure it is null.
///
/// # Safety
/// `data` points to `len` readable bytes; `out` is a valid pointer to write to.
#[no_mangle]
pub unsafe extern "C" fn odtl_reader_open(
    data: *const u8,
    len: usize,
    max_cells: u64,
    out: *mut *mut OdtlReader,
) -> OdtlStatus {
    guard(|| {
        if out.is_null() {
            return fail(OdtlStatus::InvalidArgument, "out is null");
        }
        // SAFETY: `out` is non-null and, by the contract, valid to write.
        unsafe { *out = std::ptr::null_mut() };
        if data.is_null() {
            return fail(OdtlStatus::InvalidArgument, "data is null");
        }
        // SAFETY: by the contract `data` points to `len` readable bytes, alive for the call.
        let bytes = unsafe { std::slice::from_raw_parts(data, len) };
        let limits = match max_cells {
            0 => DecodeLimits::default(),
            n => DecodeLimits::default().with_max_cells(n),
        };
        match Reader::new(bytes, &limits) {
            Ok(reader) => {
                let metadata = metadata_items(&reader);
                let boxed = Box::new(OdtlReader {
                    reader,
                    metadata,
                    file_bytes: len as u64,
                });
                // SAFETY: as above.
                unsafe { *out = Box::into_raw(boxed) };
                OdtlStatus::Ok
            }
            Err(e) => from_error(&e),
        }
    })
}

/// Closes a reader from `odtl_reader_open` (null: nothing).
///
/// # Safety
/// `reader` is null or a reader from `odtl_reader_open` not closed before, and no other
/// thread uses it.
#[no_mangle]
pub unsafe extern "C" fn odtl_reader_close(reader: *mut OdtlReader) {
    if !reader.is_null() {
        // SAFETY: by the contract it came from `Box::into_raw` in `odtl_reader_open` and
        // is dropped once.
        drop(unsafe { Box::from_raw(reader) });
    }
}

/// The reader behind a pointer from `odtl_reader_open`, or an error.
///
/// # Safety
/// `reader` is null or a live reader from `odtl_reader_open`.
unsafe fn borrow<'a>(reader: *const OdtlReader) -> Result<&'a OdtlReader, OdtlStatus> {
    // SAFETY: by the contract a non-null pointer is a live reader.
    unsafe { reader.as_ref() }.ok_or_else(|| fail(OdtlStatus::InvalidArgument, "reader is null"))
}

/// Describes the file: shape, type, nodata, georeferencing, tiles, the bounds asked and
/// the errors measured.
///
/// # Safety
/// `reader` is a live reader; `out` a valid pointer to write to.
#[no_mangle]
pub unsafe extern "C" fn odtl_reader_info(
    reader: *const OdtlReader,
    out: *mut OdtlInfo,
) -> OdtlStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let r = match unsafe { borrow(reader) } {
            Ok(r) => r,
            Err(s) => return s,
        };
        if out.is_null() {
            return fail(OdtlStatus::InvalidArgument, "out is null");
        }
        let info = describe(r);
        // SAFETY: non-null and, by the contract, valid to write.
        unsafe { *out = info };
        OdtlStatus::Ok
    })
}

fn describe(r: &OdtlReader) -> OdtlInfo {
    let reader = &r.reader;
    let h = reader.header();
    let meta = reader.meta();
    let m = reader.metadata();
    let gt = odetlap_raster::GeoTransform::from_meta(meta);
    let (down, across) = reader.tile_grid();
    let (block_rows, block_cols) = reader.block_size();
    let nan = f64::NAN;
    OdtlInfo {
        format_major: u32::from(h.format.0),
        format_minor: u32::from(h.format.1),
        rows: h.rows as u64,
        cols: h.cols as u64,
        sample_type: OdtlSampleType::from_library(h.sample_type) as u32,
        has_nodata: u32::from(h.nodata.is_some()),
        nodata: h.nodata.unwrap_or(nan),
        has_geotransform: u32::from(gt.is_some()),
        north_up: u32::from(gt.is_some_and(|g| g.is_north_up())),
        geotransform: gt.map_or([0.0, 1.0, 0.0, 0.0, 0.0, 1.0], |g| {
            [g.x0, g.dx, g.rx, g.y0, g.ry, g.dy]
        }),
        epsg: odetlap_raster::epsg(meta).map_or(0, u32::from),
        tiles_down: down as u64,
        tiles_across: across as u64,
        block_rows: block_rows as u64,
        block_cols: block_cols as u64,
        nodes: h.points as u64,
        overview_count: reader.overview_count() as u32,
        max_error_asked: m.max_error_asked.unwrap_or(nan),
        max_rms_asked: m.max_rms_asked.unwrap_or(nan),
        max_error: m.max_error.unwrap_or(nan),
        rms: m.rms.unwrap_or(nan),
        file_bytes: r.file_bytes,
    }
}

/// The file's metadata as strings: what it holds and how it was written, then the
/// caller's tags (their own keys).
fn metadata_items(reader: &Reader) -> Vec<(CString, CString)> {
    let h = reader.header();
    let m = reader.metadata();
    let mut items: Vec<(String, String)> = vec![
        (
            "FORMAT_VERSION".into(),
            format!("{}.{}", h.format.0, h.format.1),
        ),
        ("METHOD".into(), h.method.name().into()),
        ("LAYERS".into(), h.layers.names().join(",")),
    ];
    if let Some((a, b, c)) = m.encoder {
        items.push(("ENCODER".into(), format!("odetlap {a}.{b}.{c}")));
    }
    let numbers = [
        ("MAX_ERROR_ASKED", m.max_error_asked),
        ("MAX_RMS_ASKED", m.max_rms_asked),
        ("MAX_ERROR", m.max_error),
        ("RMS", m.rms),
    ];
    for (k, v) in numbers {
        if let Some(v) = v {
            items.push((k.into(), v.to_string()));
        }
    }
    if let Some(e) = m.effort {
        items.push(("EFFORT".into(), e.to_string()));
    }
    items.extend(m.tags.iter().cloned());
    let c = |s: String| CString::new(s.replace('\0', " ")).unwrap_or_default();
    items.into_iter().map(|(k, v)| (c(k), c(v))).collect()
}

/// Number of metadata items (`odtl_reader_metadata`).
///
/// # Safety
/// `reader` is a live reader.
#[no_mangle]
pub unsafe extern "C" fn odtl_reader_metadata_count(reader: *const OdtlReader) -> usize {
    // SAFETY: the caller's contract; a null reader has none.
    unsafe { reader.as_ref() }.map_or(0, |r| r.metadata.len())
}

/// Metadata item `index`: `FORMAT_VERSION`, `METHOD`, `LAYERS` (comma-separated),
/// `ENCODER`, `MAX_ERROR_ASKED`, `MAX_RMS_ASKED`, `MAX_ERROR`, `RMS`, `EFFORT` where the
/// file holds them, then the caller's tags. The strings are UTF-8, NUL-terminated and
/// owned by the reader (valid until it is closed).
///
/// # Safety
/// `reader` is a live reader; `key` and `value` valid pointers to write to.
#[no_mangle]
pub unsafe extern "C" fn odtl_reader_metadata(
    reader: *const OdtlReader,
    index: usize,
    key: *mut *const c_char,
    value: *mut *const c_char,
) -> OdtlStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let r = match unsafe { borrow(reader) } {
            Ok(r) => r,
            Err(s) => return s,
        };
        if key.is_null() || value.is_null() {
            return fail(OdtlStatus::InvalidArgument, "key or value is null");
        }
        let Some((k, v)) = r.metadata.get(index) else {
            return fail(
                OdtlStatus::InvalidArgument,
                format!("item {index} of {}", r.metadata.len()),
            );
        };
        // SAFETY: both non-null and, by the contract, valid to write.
        unsafe {
            *key = k.as_ptr();
            *value = v.as_ptr();
        }
        OdtlStatus::Ok
    })
}

/// A GeoTIFF of one cell carrying the file's georeferencing tags as the source raster
/// had them (tiepoint or transformation, pixel scale, GeoKeys with their double and
/// ASCII parameters), for a GIS to read the CRS exactly as it read the source's; freed
/// with `odtl_free`. A file without georeferencing gives `*out` null and `*len` 0.
///
/// # Safety
/// `reader` is a live reader; `out` and `len` valid pointers to write to.
#[no_mangle]
pub unsafe extern "C" fn odtl_reader_georef_geotiff(
    reader: *const OdtlReader,
    out: *mut *mut u8,
    len: *mut usize,
) -> OdtlStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let r = match unsafe { borrow(reader) } {
            Ok(r) => r,
            Err(s) => return s,
        };
        if out.is_null() || len.is_null() {
            return fail(OdtlStatus::InvalidArgument, "out or len is null");
        }
        // SAFETY: non-null and, by the contract, valid to write.
        unsafe {
            *out = std::ptr::null_mut();
            *len = 0;
        }
        let tiff = match odetlap_raster::georef_geotiff(r.reader.meta()) {
            Ok(Some(tiff)) => tiff,
            Ok(None) => return OdtlStatus::Ok,
            Err(e) => return fail(OdtlStatus::Failed, format!("georeferencing GeoTIFF: {e}")),
        };
        let (p, n) = cells::hand_out(tiff);
        // SAFETY: as above.
        unsafe {
            *out = p;
            *len = n;
        }
        OdtlStatus::Ok
    })
}

/// Decodes the window of `rows` x `cols` cells whose top-left cell is (`row`, `col`)
/// into `buf` (`buf_bytes` bytes), row-major, as cells of `sample_type` (an
/// `OdtlSampleType` code; values are the file's, converted as a raster of that type
/// holds them): void cells take `void_value` (NaN for floats without nodata; an integer
/// buffer needs a value its type holds when the window has voids). Only the tiles the
/// window reaches are solved; decoded tiles stay in the reader's cache for the next
/// window. The values equal the same cells of the whole decode.
///
/// # Safety
/// `reader` is a live reader; `buf` points to `buf_bytes` writable bytes.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn odtl_reader_read(
    reader: *const OdtlReader,
    row: u64,
    col: u64,
    rows: u64,
    cols: u64,
    sample_type: u32,
    void_value: f64,
    buf: *mut c_void,
    buf_bytes: usize,
) -> OdtlStatus {
    // SAFETY: the caller's contract, passed on.
    unsafe {
        odtl_reader_read_overview(
            reader,
            0,
            row,
            col,
            rows,
            cols,
            sample_type,
            void_value,
            buf,
            buf_bytes,
        )
    }
}

/// `odtl_reader_read` of overview level `level` (`OdtlInfo::overview_count` of them;
/// level `k` is the grid reduced `2^k` times on each side, rounded up; 0 is the grid):
/// each cell the value at the centre of the square of cells it stands for, at a
/// fraction of the tiles' decode (from the lattice's nodes, or the lattice's surface
/// and the detail layer's coarse levels; `Reader::read_overview`), without the
/// correction layer.
///
/// # Safety
/// As `odtl_reader_read`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn odtl_reader_read_overview(
    reader: *const OdtlReader,
    level: u32,
    row: u64,
    col: u64,
    rows: u64,
    cols: u64,
    sample_type: u32,
    void_value: f64,
    buf: *mut c_void,
    buf_bytes: usize,
) -> OdtlStatus {
    guard(|| {
        // SAFETY: the caller's contract.
        let r = match unsafe { borrow(reader) } {
            Ok(r) => r,
            Err(s) => return s,
        };
        let Some(t) = OdtlSampleType::library(sample_type) else {
            return fail(
                OdtlStatus::InvalidArgument,
                format!("sample type {sample_type}"),
            );
        };
        let need = cells::buffer_bytes(rows, cols, t);
        if buf.is_null() || need.is_none_or(|n| n > buf_bytes) {
            return fail(
                OdtlStatus::InvalidArgument,
                format!(
                    "a {rows}x{cols} window of {} needs {} bytes; the buffer has {buf_bytes}",
                    t.name(),
                    need.map_or("more than memory holds".into(), |n| n.to_string()),
                ),
            );
        }
        let size = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
        let window = Rect {
            r0: size(row),
            r1: size(row).saturating_add(size(rows)),
            c0: size(col),
            c1: size(col).saturating_add(size(cols)),
        };
        let grid = match r.reader.read_overview(level as usize, window) {
            Ok(g) => g,
            Err(e) => return from_error(&e),
        };
        // SAFETY: `buf` is non-null and, by the contract, `buf_bytes` writable bytes.
        let out = unsafe { std::slice::from_raw_parts_mut(buf.cast::<u8>(), buf_bytes) };
        match cells::write(grid.values(), t, void_value, out) {
            Ok(()) => OdtlStatus::Ok,
            Err(message) => fail(OdtlStatus::InvalidArgument, message),
        }
    })
}

/// Compresses the `rows` x `cols` grid of cells of `sample_type` at `cells` (row-major,
/// north row first) as `options` ask (null: the defaults), writing the `.odtl` file to
/// `*out` (`*out_len` bytes; free it with `odtl_free`). The same grid and options give
/// the same bytes as `odetlap compress` and the other APIs, whatever the threads.
///
/// # Safety
/// `cells` points to `rows * cols` cells of `sample_type`; `options` is null or a valid
/// pointer; `out` and `out_len` valid pointers to write to; a `georef_geotiff` in the
/// options points to `georef_geotiff_len` readable bytes.
#[no_mangle]
pub unsafe extern "C" fn odtl_compress(
    cells: *const c_void,
    sample_type: u32,
    rows: u64,
    cols: u64,
    options: *const OdtlCompressOptions,
    out: *mut *mut u8,
    out_len: *mut usize,
) -> OdtlStatus {
    guard(|| {
        if out.is_null() || out_len.is_null() || cells.is_null() {
            return fail(OdtlStatus::InvalidArgument, "cells, out or out_len is null");
        }
        // SAFETY: non-null and, by the contract, valid to write.
        unsafe {
            *out = std::ptr::null_mut();
            *out_len = 0;
        }
        let Some(t) = OdtlSampleType::library(sample_type) else {
            return fail(
                OdtlStatus::InvalidArgument,
                format!("sample type {sample_type}"),
            );
        };
        // SAFETY: null or, by the contract, a valid pointer.
        let options = unsafe { options.as_ref() }.copied().unwrap_or_default();
        let Some(n) = cells::buffer_bytes(rows, cols, t) else {
            return fail(
                OdtlStatus::InvalidArgument,
                format!("a {rows}x{cols} grid is too large"),
            );
        };
        // SAFETY: by the contract `cells` holds rows * cols cells of the type: `n` bytes.
        let input = unsafe { std::slice::from_raw_parts(cells.cast::<u8>(), n) };
        let georef = if options.georef_geotiff.is_null() || options.georef_geotiff_len == 0 {
            None
        } else {
            // SAFETY: by the contract it points to `georef_geotiff_len` readable bytes.
            Some(unsafe {
                std::slice::from_raw_parts(options.georef_geotiff, options.georef_geotiff_len)
            })
        };
        match cells::compress(input, t, (rows as usize, cols as usize), &options, georef) {
            Ok(bytes) => {
                let (p, n) = cells::hand_out(bytes);
                // SAFETY: as above.
                unsafe {
                    *out = p;
                    *out_len = n;
                }
                OdtlStatus::Ok
            }
            Err(status) => status,
        }
    })
}

/// The defaults of `odtl_compress`: no target (1% of the elevation range), no nodata,
/// one thread a core, no georeferencing.
#[no_mangle]
pub extern "C" fn odtl_compress_options_default() -> OdtlCompressOptions {
    OdtlCompressOptions::default()
}

/// Frees `len` bytes at `ptr` that the API handed out (`odtl_compress`,
/// `odtl_reader_georef_geotiff`); null: nothing.
///
/// # Safety
/// `ptr` and `len` are what one of those calls gave, not freed before.
#[no_mangle]
pub unsafe extern "C" fn odtl_free(ptr: *mut u8, len: usize) {
    // SAFETY: the caller's contract.
    unsafe { cells::take_back(ptr, len) }
}
