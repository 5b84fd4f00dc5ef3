//! Cells between a caller's typed buffer and the library's `f64` grid, the compression
//! a caller's options ask for, and the byte buffers the API hands out and takes back.

use crate::status::{fail, from_error, OdtlStatus};
use crate::types::{cell_bytes, OdtlCompressOptions};
use odetlap::{CompressConfig, Grid, RasterMeta, SampleType};

/// Bytes of a `rows` x `cols` buffer of `t`, or `None` past the address space.
pub(crate) fn buffer_bytes(rows: u64, cols: u64, t: SampleType) -> Option<usize> {
    let cells = usize::try_from(rows.checked_mul(cols)?).ok()?;
    cells.checked_mul(cell_bytes(t))
}

/// Writes `values` (NaN on voids) into `out` as cells of `t` in native byte order, each
/// as a raster of `t` holds it, voids as `void_value`.
pub(crate) fn write(
    values: &[f64],
    t: SampleType,
    void_value: f64,
    out: &mut [u8],
) -> Result<(), String> {
    let fits = if t.is_integer() {
        !void_value.is_nan() && t.holds(void_value)
    } else {
        void_value.is_nan() || t.holds(void_value)
    };
    if !fits && values.iter().any(|v| v.is_nan()) {
        return Err(format!(
            "the window has void cells, and {void_value} is not a value of {} to write there",
            t.name()
        ));
    }
    let void = t.represent(void_value);
    let size = cell_bytes(t);
    for (v, cell) in values.iter().zip(out.chunks_exact_mut(size)) {
        let v = if v.is_nan() { void } else { t.represent(*v) };
        match t {
            SampleType::I16 => cell.copy_from_slice(&(v as i16).to_ne_bytes()),
            SampleType::U16 => cell.copy_from_slice(&(v as u16).to_ne_bytes()),
            SampleType::I32 => cell.copy_from_slice(&(v as i32).to_ne_bytes()),
            SampleType::F32 => cell.copy_from_slice(&(v as f32).to_ne_bytes()),
            _ => cell.copy_from_slice(&v.to_ne_bytes()),
        }
    }
    Ok(())
}

/// The cells of `input` (native byte order) as `f64`, voids (`nodata`, or NaN) NaN.
fn read(input: &[u8], t: SampleType, nodata: Option<f64>) -> Vec<f64> {
    let size = cell_bytes(t);
    input
        .chunks_exact(size)
        .map(|b| {
            let v = match t {
                SampleType::I16 => f64::from(i16::from_ne_bytes([b[0], b[1]])),
                SampleType::U16 => f64::from(u16::from_ne_bytes([b[0], b[1]])),
                SampleType::I32 => f64::from(i32::from_ne_bytes([b[0], b[1], b[2], b[3]])),
                SampleType::F32 => f64::from(f32::from_ne_bytes([b[0], b[1], b[2], b[3]])),
                _ => f64::from_ne_bytes(b.try_into().unwrap_or([0; 8])),
            };
            if nodata.is_some_and(|n| v == n) {
                f64::NAN
            } else {
                v
            }
        })
        .collect()
}

/// The configuration `options` ask for: the default (1% of the elevation range) with no
/// target, else the lattice method with the targets set.
fn config(options: &OdtlCompressOptions) -> odetlap::Result<CompressConfig> {
    let (e, m, b) = (options.max_error, options.max_rms, options.bytes);
    let effort = match options.effort {
        0 => CompressConfig::DEFAULT_EFFORT,
        n => u8::try_from(n).unwrap_or(u8::MAX),
    };
    if e.is_nan() && m.is_nan() && b == 0 {
        return CompressConfig::default().with_effort(effort);
    }
    let mut c = CompressConfig::lattice().with_effort(effort)?;
    if !e.is_nan() {
        c = c.with_max_error(e)?;
    }
    if !m.is_nan() {
        c = c.with_max_rms(m)?;
    }
    if b > 0 {
        c = c.with_bytes(usize::try_from(b).unwrap_or(usize::MAX))?;
    }
    Ok(c)
}

/// Compresses a caller's grid as `options` ask, its georeferencing read from the GeoTIFF
/// `georef`.
pub(crate) fn compress(
    input: &[u8],
    t: SampleType,
    (rows, cols): (usize, usize),
    options: &OdtlCompressOptions,
    georef: Option<&[u8]>,
) -> Result<Vec<u8>, OdtlStatus> {
    let nodata = (options.has_nodata != 0).then_some(options.nodata);
    let grid = Grid::new(rows, cols, read(input, t, nodata)).map_err(|e| from_error(&e))?;
    let georef = match georef {
        Some(tiff) => {
            odetlap_raster::read(tiff, "georef.tif")
                .map_err(|e| fail(OdtlStatus::InvalidArgument, format!("georef_geotiff: {e}")))?
                .meta
                .georef
        }
        None => Vec::new(),
    };
    let meta = RasterMeta {
        sample_type: t,
        nodata,
        georef,
    };
    let config = config(options).map_err(|e| from_error(&e))?;
    let run = || odetlap::compress_with(&grid, &meta, &config).map(|c| c.bytes);
    let result = match options.threads {
        0 => run(),
        n => rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build()
            .map_err(|e| fail(OdtlStatus::Failed, format!("threads: {e}")))?
            .install(run),
    };
    result.map_err(|e| from_error(&e))
}

/// `bytes` handed to a C caller: a pointer and length for [`take_back`].
pub(crate) fn hand_out(bytes: Vec<u8>) -> (*mut u8, usize) {
    let boxed = bytes.into_boxed_slice();
    let len = boxed.len();
    (Box::into_raw(boxed).cast::<u8>(), len)
}

/// Frees what [`hand_out`] gave.
///
/// # Safety
/// `ptr` and `len` come from one [`hand_out`], not taken back before (or `ptr` is null).
pub(crate) unsafe fn take_back(ptr: *mut u8, len: usize) {
    if !ptr.is_null() {
        // SAFETY: by the contract, the boxed slice `hand_out` leaked, of `len` bytes.
        drop(unsafe { Box::from_raw(std::ptr::slice_from_raw_parts_mut(ptr, len)) });
    }
}
