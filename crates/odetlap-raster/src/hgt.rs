//! SRTM `.hgt`: raw big-endian int16, 1201x1201 (3 arc-second) or 3601x3601 (1
//! arc-second) cells, -32768 = void. The file name (`N44W072.hgt`) gives the latitude and
//! longitude of the centre of the south-west cell.

use crate::error::{RasterError, Result};
use crate::georef::{GeoTransform, WGS84_KEYS};
use crate::samples::{apply_nodata, to_cells};
use crate::Raster;
use odetlap::{Grid, RasterMeta, SampleType};

const FMT: &str = "SRTM .hgt";
const VOID: f64 = -32768.0;

/// Side length for a file of `len` bytes.
fn side(len: usize) -> Option<usize> {
    [1201usize, 3601].into_iter().find(|s| s * s * 2 == len)
}

/// `(lat, lon)` of the south-west cell centre from a name like `N44W072.hgt` (any
/// directory prefix, any case).
pub(crate) fn parse_name(name: &str) -> Option<(i32, i32)> {
    let base = name.rsplit(['/', '\\']).next()?;
    let b = base.as_bytes();
    if b.len() < 7 {
        return None;
    }
    let lat_sign = match b[0].to_ascii_uppercase() {
        b'N' => 1,
        b'S' => -1,
        _ => return None,
    };
    let lon_sign = match b[3].to_ascii_uppercase() {
        b'E' => 1,
        b'W' => -1,
        _ => return None,
    };
    let lat: i32 = std::str::from_utf8(&b[1..3]).ok()?.parse().ok()?;
    let lon: i32 = std::str::from_utf8(&b[4..7]).ok()?.parse().ok()?;
    if lat > 90 || lon > 180 {
        return None;
    }
    Some((lat_sign * lat, lon_sign * lon))
}

/// The file name (`N44W072.hgt`) an SRTM tile with this georeferencing must have, or
/// `None` when the georeferencing is not that of a 1° SRTM tile.
pub fn tile_name(meta: &RasterMeta, rows: usize, cols: usize) -> Option<String> {
    let gt = GeoTransform::from_meta(meta)?;
    if rows != cols || side(rows * cols * 2).is_none() || !gt.is_north_up() {
        return None;
    }
    // South-west cell centre.
    let lon = gt.x0 + 0.5 * gt.dx;
    let lat = gt.y0 + (rows as f64 - 0.5) * gt.dy;
    let (la, lo) = (lat.round(), lon.round());
    if (lat - la).abs() > 1e-6 || (lon - lo).abs() > 1e-6 || la.abs() > 90.0 || lo.abs() > 180.0 {
        return None;
    }
    let ns = if la < 0.0 { 'S' } else { 'N' };
    let ew = if lo < 0.0 { 'W' } else { 'E' };
    Some(format!(
        "{ns}{:02}{ew}{:03}.hgt",
        la.abs() as i32,
        lo.abs() as i32
    ))
}

pub(crate) fn read(bytes: &[u8], name: &str) -> Result<Raster> {
    let n = side(bytes.len()).ok_or_else(|| {
        RasterError::format(
            FMT,
            format!(
                "{} bytes; a .hgt file holds 1201x1201 or 3601x3601 int16 cells ({} or {} bytes)",
                bytes.len(),
                1201 * 1201 * 2,
                3601 * 3601 * 2
            ),
        )
    })?;
    let mut values: Vec<f64> = bytes
        .chunks_exact(2)
        .map(|c| i16::from_be_bytes([c[0], c[1]]) as f64)
        .collect();
    apply_nodata(&mut values, SampleType::I16, Some(VOID));
    let georef = match parse_name(name) {
        Some((lat, lon)) => {
            let cell = 1.0 / (n - 1) as f64;
            GeoTransform {
                x0: lon as f64 - 0.5 * cell,
                dx: cell,
                rx: 0.0,
                y0: lat as f64 + 1.0 + 0.5 * cell,
                ry: 0.0,
                dy: -cell,
            }
            .to_tags(&WGS84_KEYS, true)
        }
        None => Vec::new(),
    };
    let meta = RasterMeta {
        sample_type: SampleType::I16,
        nodata: Some(VOID),
        georef,
    };
    Ok(Raster {
        grid: Grid::new(n, n, values)?,
        meta,
    })
}

pub(crate) fn write(raster: &Raster, out: &mut Vec<u8>) -> Result<()> {
    let g = &raster.grid;
    if g.rows() != g.cols() || side(g.rows() * g.cols() * 2).is_none() {
        return Err(RasterError::unsupported(
            FMT,
            format!(
                "a {}x{} grid; .hgt holds 1201x1201 or 3601x3601 cells",
                g.rows(),
                g.cols()
            ),
        ));
    }
    for v in to_cells(g.values(), SampleType::I16, Some(VOID)) {
        out.extend_from_slice(&(v as i16).to_be_bytes());
    }
    Ok(())
}
