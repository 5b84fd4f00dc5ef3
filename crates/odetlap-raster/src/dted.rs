//! DTED (`.dt0`, `.dt1`, `.dt2`; MIL-PRF-89020): an 80-byte User Header Label (UHL), a
//! 648-byte Data Set Identification (DSI) and a 2,700-byte Accuracy (ACC) record, then one
//! record per longitude line, west to east: a sentinel byte `0xAA`, a block count, the
//! longitude and latitude counts, the line's elevations south to north as big-endian
//! signed-magnitude int16 (−32767 = void), and a checksum. The UHL gives the south-west
//! post and the post spacing (tenths of an arc-second); the grid is read as GDAL's DTED
//! driver reads it: int16, nodata −32767, PixelIsPoint, WGS 84 (or WGS 72 where the DSI
//! says so).

use crate::error::{RasterError, Result};
use crate::georef::{geographic_keys, GeoTransform};
use crate::samples::apply_nodata;
use crate::Raster;
use odetlap::{Grid, RasterMeta, SampleType};

const FMT: &str = "DTED";
/// The void value, as GDAL reports it.
const VOID: f64 = -32767.0;
const UHL_LEN: usize = 80;
const DSI_LEN: usize = 648;
const ACC_LEN: usize = 2700;
/// Where the first longitude line's record starts.
const DATA_START: usize = UHL_LEN + DSI_LEN + ACC_LEN;
/// Sentinel, block count, longitude count, latitude count.
const LINE_HEAD: usize = 8;
const CHECKSUM: usize = 4;

/// True when `head` starts with a DTED User Header Label.
pub(crate) fn is_dted(head: &[u8]) -> bool {
    head.starts_with(b"UHL1")
}

/// An angle written `DDDMMSSH` (degrees, minutes, seconds, hemisphere `N`/`S`/`E`/`W`).
fn angle(field: &[u8], what: &str) -> Result<f64> {
    let bad = || {
        RasterError::format(
            FMT,
            format!(
                "{what} {:?} is not DDDMMSSH",
                String::from_utf8_lossy(field)
            ),
        )
    };
    // Bytes, not text: a field of any bytes is refused, never sliced inside a character.
    let (&hemi, digits) = field.split_last().ok_or_else(bad)?;
    let sign = match hemi.to_ascii_uppercase() {
        b'N' | b'E' => 1.0,
        b'S' | b'W' => -1.0,
        _ => return Err(bad()),
    };
    if digits.len() != 7 || !digits.iter().all(u8::is_ascii_digit) {
        return Err(bad());
    }
    let num = |d: &[u8]| d.iter().fold(0u32, |n, &b| 10 * n + u32::from(b - b'0'));
    let (d, m, s) = (num(&digits[..3]), num(&digits[3..5]), num(&digits[5..]));
    if m >= 60 || s >= 60 {
        return Err(bad());
    }
    Ok(sign * (f64::from(d) + f64::from(m) / 60.0 + f64::from(s) / 3600.0))
}

/// A count or interval written as ASCII digits.
fn number(field: &[u8], what: &str) -> Result<usize> {
    std::str::from_utf8(field)
        .ok()
        .map(str::trim)
        .and_then(|s| s.parse::<usize>().ok())
        .ok_or_else(|| {
            RasterError::format(
                FMT,
                format!(
                    "{what} {:?} is not a number",
                    String::from_utf8_lossy(field)
                ),
            )
        })
}

pub(crate) fn read(bytes: &[u8]) -> Result<Raster> {
    if bytes.len() < DATA_START || !is_dted(bytes) {
        return Err(RasterError::format(
            FMT,
            format!(
                "{} bytes; a DTED file starts with its UHL, DSI and ACC records ({DATA_START} bytes)",
                bytes.len()
            ),
        ));
    }
    let uhl = &bytes[..UHL_LEN];
    let lon0 = angle(&uhl[4..12], "origin longitude")?;
    let lat0 = angle(&uhl[12..20], "origin latitude")?;
    let dlon = number(&uhl[20..24], "longitude interval")?;
    let dlat = number(&uhl[24..28], "latitude interval")?;
    let cols = number(&uhl[47..51], "number of longitude lines")?;
    let rows = number(&uhl[51..55], "number of latitude points")?;
    if !(lon0.abs() <= 180.0 && lat0.abs() <= 90.0) {
        return Err(RasterError::format(
            FMT,
            format!("origin {lat0}, {lon0} is off the globe"),
        ));
    }
    if dlon == 0 || dlat == 0 || rows < 2 || cols < 2 {
        return Err(RasterError::format(
            FMT,
            format!("{cols} x {rows} posts at {dlon} x {dlat} tenths of a second"),
        ));
    }
    if &bytes[UHL_LEN..UHL_LEN + 3] != b"DSI"
        || &bytes[UHL_LEN + DSI_LEN..UHL_LEN + DSI_LEN + 3] != b"ACC"
    {
        return Err(RasterError::format(
            FMT,
            "no DSI and ACC records after the UHL",
        ));
    }
    let line = LINE_HEAD + 2 * rows + CHECKSUM;
    // Every record (row) within the file, checked before anything is allocated.
    cols.checked_mul(line)
        .and_then(|n| n.checked_add(DATA_START))
        .filter(|&n| n <= bytes.len())
        .ok_or_else(|| {
            RasterError::format(
                FMT,
                format!(
                    "{cols} longitude lines of {rows} posts need more than the file's {} bytes",
                    bytes.len()
                ),
            )
        })?;
    let mut values = vec![0.0; rows * cols];
    for c in 0..cols {
        let rec = &bytes[DATA_START + c * line..DATA_START + (c + 1) * line];
        if rec[0] != 0xAA {
            return Err(RasterError::format(
                FMT,
                format!("longitude line {c} does not start with the sentinel 0xAA"),
            ));
        }
        let count = usize::from(u16::from_be_bytes([rec[4], rec[5]]));
        if count != c {
            return Err(RasterError::format(
                FMT,
                format!("longitude line {c} is numbered {count}"),
            ));
        }
        let posts = &rec[LINE_HEAD..LINE_HEAD + 2 * rows];
        let sum: u32 = rec[..LINE_HEAD + 2 * rows]
            .iter()
            .map(|&b| u32::from(b))
            .sum();
        let stored =
            u32::from_be_bytes([rec[line - 4], rec[line - 3], rec[line - 2], rec[line - 1]]);
        if sum != stored {
            return Err(RasterError::format(
                FMT,
                format!("longitude line {c}: checksum {stored} where its bytes sum to {sum}"),
            ));
        }
        for (k, p) in posts.chunks_exact(2).enumerate() {
            let raw = u16::from_be_bytes([p[0], p[1]]);
            let magnitude = f64::from(raw & 0x7fff);
            let v = if raw & 0x8000 != 0 {
                -magnitude
            } else {
                magnitude
            };
            // Posts run south to north; the grid's rows north first.
            values[(rows - 1 - k) * cols + c] = v;
        }
    }
    apply_nodata(&mut values, SampleType::I16, Some(VOID));
    let (dx, dy) = (dlon as f64 / 36_000.0, dlat as f64 / 36_000.0);
    // The DSI's horizontal datum (bytes 144..149 of the record).
    let datum = &bytes[UHL_LEN + 144..UHL_LEN + 149];
    let keys = geographic_keys(if datum == b"WGS72" { 4322 } else { 4326 });
    let georef = GeoTransform {
        x0: lon0 - 0.5 * dx,
        dx,
        rx: 0.0,
        y0: lat0 + (rows - 1) as f64 * dy + 0.5 * dy,
        ry: 0.0,
        dy: -dy,
    }
    .to_tags(&keys, true);
    Ok(Raster {
        grid: Grid::new(rows, cols, values)?,
        meta: RasterMeta {
            sample_type: SampleType::I16,
            nodata: Some(VOID),
            georef,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A DTED file of `cols` longitude lines of `rows` posts, south-west post at
    /// `origin` (`DDDMMSSH` longitude, latitude), 30 tenths of a second apart; post `k`
    /// (south to north) of line `c` is `v(c, k)`, written in signed magnitude.
    fn dted(
        origin: (&str, &str),
        cols: usize,
        rows: usize,
        v: impl Fn(usize, usize) -> i16,
    ) -> Vec<u8> {
        let mut uhl = format!(
            "UHL1{}{}00300030NA  U  {:12}{cols:04}{rows:04}0",
            origin.0, origin.1, ""
        )
        .into_bytes();
        uhl.resize(UHL_LEN, b' ');
        let mut dsi = b"DSIU".to_vec();
        dsi.resize(DSI_LEN, b' ');
        dsi[144..149].copy_from_slice(b"WGS84");
        let mut acc = b"ACC".to_vec();
        acc.resize(ACC_LEN, b' ');
        let mut out = [uhl, dsi, acc].concat();
        for c in 0..cols {
            let mut rec = vec![0xAA, 0, 0, c as u8];
            rec.extend_from_slice(&(c as u16).to_be_bytes());
            rec.extend_from_slice(&0u16.to_be_bytes());
            for k in 0..rows {
                let x = v(c, k);
                let sm = if x < 0 {
                    0x8000 | x.unsigned_abs()
                } else {
                    x as u16
                };
                rec.extend_from_slice(&sm.to_be_bytes());
            }
            let sum: u32 = rec.iter().map(|&b| u32::from(b)).sum();
            rec.extend_from_slice(&sum.to_be_bytes());
            out.extend_from_slice(&rec);
        }
        out
    }

    #[test]
    fn posts_run_south_to_north_in_signed_magnitude_and_are_georeferenced() {
        let f = dted(("0720000W", "0440000N"), 4, 3, |c, k| match (c, k) {
            (1, 2) => -32767,
            (2, 0) => -12,
            _ => (100 * c + k) as i16,
        });
        assert!(is_dted(&f));
        let r = read(&f).unwrap();
        assert_eq!((r.grid.rows(), r.grid.cols()), (3, 4));
        // Row 0 is the north: post 2 of each line.
        assert_eq!(r.grid.get(0, 0), 2.0);
        assert_eq!(r.grid.get(2, 3), 300.0);
        assert_eq!(
            r.grid.get(2, 2),
            -12.0,
            "signed magnitude, not two's complement"
        );
        assert!(r.grid.get(0, 1).is_nan(), "-32767 is void");
        assert_eq!(r.meta.nodata, Some(-32767.0));
        assert_eq!(r.meta.sample_type, SampleType::I16);
        let gt = GeoTransform::from_meta(&r.meta).unwrap();
        let d = 3.0 / 3600.0;
        assert!((gt.x0 - (-72.0 - d / 2.0)).abs() < 1e-12, "{gt:?}");
        assert!((gt.y0 - (44.0 + 2.0 * d + d / 2.0)).abs() < 1e-12, "{gt:?}");
        assert!((gt.dx - d).abs() < 1e-15 && (gt.dy + d).abs() < 1e-15);
    }

    #[test]
    fn broken_dted_files_are_clear_errors() {
        let f = dted(("0720000W", "0440000N"), 3, 3, |_, _| 5);
        let message = |b: &[u8]| read(b).unwrap_err().to_string();
        assert!(message(&f[..f.len() - 1]).contains("need more than"));
        let mut bad = f.clone();
        bad[DATA_START + LINE_HEAD] ^= 1;
        assert!(message(&bad).contains("checksum"));
        let mut bad = f.clone();
        bad[DATA_START] = 0;
        assert!(message(&bad).contains("sentinel"));
        let mut bad = f.clone();
        bad[4..12].copy_from_slice(b"0729900W");
        assert!(message(&bad).contains("DDDMMSSH"));
        // A character of two bytes across the field's end (found by fuzzing: a panic).
        let mut bad = f.clone();
        bad[11..13].copy_from_slice("é".as_bytes());
        assert!(message(&bad).contains("DDDMMSSH"));
        // A header claiming 9,999 x 9,999 posts in a small file.
        let mut bad = f.clone();
        bad[47..55].copy_from_slice(b"99999999");
        assert!(message(&bad).contains("need more than"));
        assert!(message(&f[..100]).contains("UHL"));
    }
}
