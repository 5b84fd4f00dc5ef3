//! USGS ASCII DEM (`.dem`): a 1,024-byte type A record (projection, units, the four
//! corners of the quadrangle, the spatial resolution, the number of profiles), then one
//! type B record per profile, west to east: its row and column, its number of
//! elevations, the ground coordinates of its first (southern) elevation, a local datum
//! elevation, then the elevations as integers, south to north. Profiles may differ in
//! length and start; the grid is the rectangle around the quadrangle, voids outside the
//! profiles. Read as GDAL's USGSDEM driver reads it: the rows from the corners' northings
//! snapped to the resolution, the columns from the first profile's easting, PixelIsPoint,
//! nodata −32767, int16 unless the elevations are in feet or finer than a unit (then
//! float32); geographic files (arc-seconds) in degrees.

use crate::error::{RasterError, Result};
use crate::georef::{geographic_keys, projected_keys, Datum, GeoTransform};
use crate::Raster;
use odetlap::{Grid, RasterMeta, SampleType};

const FMT: &str = "USGS ASCII DEM";
/// The void value, as GDAL reports it.
const VOID: i64 = -32767;
const A_LEN: usize = 1024;

/// True when `head` (at least 1,024 bytes of it) looks like a USGS DEM's type A record:
/// the elevation pattern and the planimetric system where GDAL looks for them.
pub(crate) fn is_usgs_dem(head: &[u8]) -> bool {
    let field = |off: usize| head.get(off..off + 6);
    let pattern = matches!(field(150), Some(b"     1") | Some(b"     4"));
    let system = matches!(
        field(156),
        Some(b"     0") | Some(b"     1") | Some(b"     2") | Some(b"     3") | Some(b" -9999")
    );
    pattern && system
}

/// Reads numbers from a position, as the format's readers do.
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Cursor<'_> {
    /// The next integer, after any whitespace: an optional sign and digits, ending at the
    /// first other byte (so `  1601-32767` reads 1601, then −32767).
    fn int(&mut self, what: &str) -> Result<i64> {
        let b = self.bytes;
        while self.at < b.len() && b[self.at].is_ascii_whitespace() {
            self.at += 1;
        }
        let start = self.at;
        if self.at < b.len() && (b[self.at] == b'-' || b[self.at] == b'+') {
            self.at += 1;
        }
        let digits = self.at;
        while self.at < b.len() && b[self.at].is_ascii_digit() && self.at - digits < 18 {
            self.at += 1;
        }
        if self.at == digits {
            return Err(RasterError::format(
                FMT,
                format!("{what}: no integer at byte {start}"),
            ));
        }
        let text = std::str::from_utf8(&b[start..self.at]).expect("ASCII");
        Ok(text.parse().expect("a sign and at most 18 digits"))
    }

    /// A real number in the next `width` bytes (Fortran `D` exponents read as `E`).
    fn real(&mut self, width: usize, what: &str) -> Result<f64> {
        let end = self.at + width;
        let field = self
            .bytes
            .get(self.at..end)
            .ok_or_else(|| RasterError::format(FMT, format!("{what}: the file ends")))?;
        self.at = end;
        real(field, what)
    }
}

/// A real number written in `field` (`D` exponents read as `E`; blank reads 0).
fn real(field: &[u8], what: &str) -> Result<f64> {
    let text: String = field
        .iter()
        .map(|&c| {
            if c == b'D' || c == b'd' {
                'E'
            } else {
                c as char
            }
        })
        .collect();
    let t = text.trim();
    if t.is_empty() {
        return Ok(0.0);
    }
    t.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| RasterError::format(FMT, format!("{what} {t:?} is not a number")))
}

/// An `I6` integer field at `off` of the type A record.
fn int6(a: &[u8], off: usize, what: &str) -> Result<i64> {
    let t = std::str::from_utf8(&a[off..off + 6]).unwrap_or("").trim();
    t.parse::<i64>()
        .map_err(|_| RasterError::format(FMT, format!("{what} {t:?} is not an integer")))
}

/// One profile: its first elevation's ground coordinates and its elevations (raw).
struct Profile {
    x: f64,
    y: f64,
    offset: f64,
    posts: Vec<i64>,
}

pub(crate) fn read(bytes: &[u8]) -> Result<Raster> {
    if bytes.len() < A_LEN || !is_usgs_dem(bytes) {
        return Err(RasterError::format(
            FMT,
            format!(
                "{} bytes without a type A record (1,024 bytes, elevation pattern 1 and a planimetric system at bytes 150 and 156)",
                bytes.len()
            ),
        ));
    }
    let a = &bytes[..A_LEN];
    let system = int6(a, 156, "planimetric reference system")?;
    let zone = int6(a, 162, "zone")?;
    let v_unit = int6(a, 534, "elevation unit")?;
    let dx = real(&a[816..828], "x resolution")?;
    let dy = real(&a[828..840], "y resolution")?;
    let z_res = real(&a[840..852], "z resolution")?;
    if !(dx > 0.0 && dy > 0.0 && z_res > 0.0) {
        return Err(RasterError::format(
            FMT,
            format!("resolution {dx} x {dy} x {z_res} is not positive"),
        ));
    }
    // SW, NW, NE, SE.
    let mut corners = [(0.0, 0.0); 4];
    for (k, c) in corners.iter_mut().enumerate() {
        let at = 546 + 48 * k;
        *c = (
            real(&a[at..at + 24], "corner x")?,
            real(&a[at + 24..at + 48], "corner y")?,
        );
    }
    let profiles = int6(a, 858, "number of profiles")?;
    // The old layout's profiles start at byte 864 (its row and column there read 1, 1).
    let mut c864 = Cursor { bytes, at: 864 };
    let old = c864.int("row")? == 1 && c864.int("column")? == 1;
    let start = if old { 864 } else { A_LEN };
    let datum = if old {
        Datum::Nad27
    } else {
        match std::str::from_utf8(&a[890..892]).unwrap_or("").trim() {
            "2" => Datum::Wgs72,
            "3" => Datum::Wgs84,
            "4" => Datum::Nad83,
            _ => Datum::Nad27,
        }
    };
    let cols = usize::try_from(profiles)
        .ok()
        .filter(|&n| n >= 1 && n <= bytes.len() / 16)
        .ok_or_else(|| {
            RasterError::format(
                FMT,
                format!("{profiles} profiles in a file of {} bytes", bytes.len()),
            )
        })?;

    let mut cur = Cursor { bytes, at: start };
    let mut read_profiles = Vec::with_capacity(cols);
    let mut total = 0usize;
    for p in 0..cols {
        let what = format!("profile {}", p + 1);
        let _row = cur.int(&what)?;
        let _col = cur.int(&what)?;
        let m = cur.int(&what)?;
        let _n = cur.int(&what)?;
        let m = usize::try_from(m)
            .ok()
            .filter(|&m| m <= (bytes.len() - cur.at.min(bytes.len())) / 2 + 1)
            .ok_or_else(|| {
                RasterError::format(
                    FMT,
                    format!("{what}: {m} elevations cannot fit in the file"),
                )
            })?;
        let x = cur.real(24, &what)?;
        let y = cur.real(24, &what)?;
        let offset = cur.real(24, &what)?;
        let _min = cur.real(24, &what)?;
        let _max = cur.real(24, &what)?;
        let mut posts = Vec::with_capacity(m);
        for _ in 0..m {
            posts.push(cur.int(&what)?);
        }
        total += m;
        read_profiles.push(Profile {
            x,
            y,
            offset,
            posts,
        });
    }

    let geographic = system == 0;
    let (ymin, ymax) = (
        corners[0].1.min(corners[3].1),
        corners[1].1.max(corners[2].1),
    );
    let (ymin, ymax) = if geographic {
        (ymin, ymax)
    } else {
        ((ymin / dy).floor() * dy, (ymax / dy).ceil() * dy)
    };
    let rows_f = (ymax - ymin) / dy + 1.5;
    let rows = if (1.0..1e9).contains(&rows_f) {
        rows_f as usize
    } else {
        0
    };
    // A rectangle at most 64 times the elevations read: larger is a hostile header.
    if rows == 0 || rows.saturating_mul(cols) > 64 * total.max(1) {
        return Err(RasterError::format(
            FMT,
            format!(
                "corners {ymin}..{ymax} at {dy} give {rows} rows for {total} elevations in {cols} profiles"
            ),
        ));
    }
    let (x0, y0, cdx, cdy) = if geographic {
        let xmin = corners[0].0.min(corners[1].0);
        (
            (xmin - dx / 2.0) / 3600.0,
            (ymax + dy / 2.0) / 3600.0,
            dx / 3600.0,
            dy / 3600.0,
        )
    } else {
        (read_profiles[0].x - dx / 2.0, ymax + dy / 2.0, dx, dy)
    };
    let float = v_unit == 1 || z_res < 1.0;
    let sample_type = if float {
        SampleType::F32
    } else {
        SampleType::I16
    };
    // The centre of the bottom row, in the profiles' units.
    let y_bottom = y0 - (rows as f64 - 0.5) * cdy;
    let mut values = vec![f64::NAN; rows * cols];
    for (c, p) in read_profiles.iter().enumerate() {
        let y = if geographic { p.y / 3600.0 } else { p.y };
        let gap = ((y - y_bottom) / cdy + 0.5).floor();
        for (j, &e) in p.posts.iter().enumerate() {
            let k = gap + j as f64;
            if !(0.0..rows as f64).contains(&k) {
                return Err(RasterError::format(
                    FMT,
                    format!(
                        "profile {} runs past the quadrangle's {rows} rows (elevation {j})",
                        c + 1
                    ),
                ));
            }
            if e == VOID {
                continue;
            }
            let v = (e as f64 * z_res + p.offset) as f32;
            let v = if float {
                f64::from(v)
            } else {
                f64::from(v.trunc())
            };
            if !sample_type.holds(v) {
                return Err(RasterError::format(
                    FMT,
                    format!("profile {}: elevation {v} outside int16", c + 1),
                ));
            }
            values[(rows - 1 - k as usize) * cols + c] = v;
        }
    }
    let gt = GeoTransform {
        x0,
        dx: cdx,
        rx: 0.0,
        y0,
        ry: 0.0,
        dy: -cdy,
    };
    let georef = match system {
        0 => gt.to_tags(&geographic_keys(datum.geographic()), true),
        1 => {
            let code = u32::try_from(zone)
                .ok()
                .and_then(|z| datum.utm(z, true))
                .ok_or_else(|| {
                    RasterError::unsupported(
                        FMT,
                        format!("UTM zone {zone} on {datum:?}: no EPSG code for it"),
                    )
                })?;
            gt.to_tags(&projected_keys(code), true)
        }
        2 => {
            return Err(RasterError::unsupported(
                FMT,
                format!(
                    "state plane zone {zone}: convert the file to GeoTIFF first (gdal_translate)"
                ),
            ))
        }
        _ => gt.to_tags(&[], true),
    };
    Ok(Raster {
        grid: Grid::new(rows, cols, values)?,
        meta: RasterMeta {
            sample_type,
            nodata: Some(VOID as f64),
            georef,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d24(v: f64) -> String {
        // Fortran's D24.15: a mantissa below 10 and a D exponent.
        let s = format!("{v:.15E}").replace('E', "D");
        let (m, e) = s.split_once('D').unwrap();
        let e: i32 = e.parse().unwrap();
        format!(
            "{:>24}",
            format!("{m}D{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
        )
    }

    /// A USGS DEM: planimetric `system`, UTM `zone`, resolution `dx`, `dy`, the four
    /// corners (SW, NW, NE, SE) and one profile per `(x, y, elevations)`.
    fn dem(
        system: i32,
        zone: i32,
        (dx, dy): (f64, f64),
        corners: [(f64, f64); 4],
        profiles: &[(f64, f64, Vec<i32>)],
    ) -> Vec<u8> {
        let mut a = vec![b' '; A_LEN];
        let mut put = |off: usize, s: &str| a[off..off + s.len()].copy_from_slice(s.as_bytes());
        put(0, "synthetic");
        put(150, &format!("{:6}{:6}{:6}", 1, system, zone));
        put(528, &format!("{:6}{:6}{:6}", 2, 2, 4));
        for (k, (x, y)) in corners.iter().enumerate() {
            put(546 + 48 * k, &(d24(*x) + &d24(*y)));
        }
        put(
            816,
            &format!(
                "{:>12}{:>12}{:>12}",
                format!("{dx:.6E}"),
                format!("{dy:.6E}"),
                "1.000000E+00"
            ),
        );
        put(852, &format!("{:6}{:6}", 1, profiles.len()));
        put(890, " 3");
        let mut out = a;
        for (c, (x, y, posts)) in profiles.iter().enumerate() {
            let mut b = format!("{:6}{:6}{:6}{:6}", 1, c + 1, posts.len(), 1);
            b += &(d24(*x) + &d24(*y) + &d24(0.0) + &d24(0.0) + &d24(0.0));
            for p in posts {
                b += &format!("{p:6}");
            }
            let mut b = b.into_bytes();
            b.resize(b.len().div_ceil(1024) * 1024, b' ');
            out.extend_from_slice(&b);
        }
        out
    }

    fn corners() -> [(f64, f64); 4] {
        [
            (1000.0, 2015.0),
            (1000.0, 2135.0),
            (1060.0, 2135.0),
            (1060.0, 2015.0),
        ]
    }

    #[test]
    fn profiles_of_unequal_length_fill_the_quadrangle_with_voids_outside() {
        let f = dem(
            1,
            11,
            (30.0, 30.0),
            corners(),
            &[
                (1000.0, 2040.0, vec![10, 11, 12]),
                (1030.0, 2010.0, vec![20, 21, 22, 23, 24, 25]),
                (1060.0, 2070.0, vec![30, -32767, 32]),
            ],
        );
        assert!(is_usgs_dem(&f));
        let r = read(&f).unwrap();
        // Northings 2010 to 2160 (the corners snapped to 30 m): six rows.
        assert_eq!((r.grid.rows(), r.grid.cols()), (6, 3));
        let col = |c: usize| -> Vec<f64> { (0..6).map(|row| r.grid.get(row, c)).collect() };
        let show = |v: Vec<f64>| -> Vec<Option<f64>> {
            v.into_iter().map(|x| (!x.is_nan()).then_some(x)).collect()
        };
        assert_eq!(
            show(col(0)),
            [None, None, Some(12.0), Some(11.0), Some(10.0), None]
        );
        assert_eq!(
            show(col(1)),
            [
                Some(25.0),
                Some(24.0),
                Some(23.0),
                Some(22.0),
                Some(21.0),
                Some(20.0)
            ]
        );
        assert_eq!(
            show(col(2)),
            [None, Some(32.0), None, Some(30.0), None, None]
        );
        assert_eq!(r.meta.nodata, Some(-32767.0));
        assert_eq!(r.meta.sample_type, SampleType::I16);
        let gt = GeoTransform::from_meta(&r.meta).unwrap();
        assert_eq!((gt.x0, gt.y0, gt.dx, gt.dy), (985.0, 2175.0, 30.0, -30.0));
        assert!(r.meta.georef.iter().any(|t| matches!(&t.value,
            odetlap::TagValue::Shorts(d) if d.chunks(4).any(|k| k == [3072, 0, 1, 32611]))));
    }

    #[test]
    fn hostile_or_unsupported_dems_are_clear_errors() {
        let message = |b: &[u8]| read(b).unwrap_err().to_string();
        let one = || vec![(1000.0, 2040.0, vec![10, 11, 12])];
        // A profile running past the top of the quadrangle.
        let f = dem(
            1,
            11,
            (30.0, 30.0),
            corners(),
            &[(1000.0, 2100.0, vec![1, 2, 3, 4, 5])],
        );
        assert!(message(&f).contains("runs past"), "{}", message(&f));
        // Corners a million rows apart for three elevations.
        let mut far = corners();
        far[1].1 = 3.0e7;
        assert!(message(&dem(1, 11, (30.0, 30.0), far, &one())).contains("rows"));
        // State plane coordinates are not turned into a CRS here.
        assert!(message(&dem(2, 401, (30.0, 30.0), corners(), &one())).contains("state plane"));
        // Truncated in a profile.
        let f = dem(1, 11, (30.0, 30.0), corners(), &one());
        assert!(
            message(&f[..1100]).contains("profile 1"),
            "{}",
            message(&f[..1100])
        );
        assert!(message(&f[..500]).contains("type A"));
        let mut bad = f.clone();
        bad[816..828].copy_from_slice(b"       x.0  ");
        assert!(message(&bad).contains("x resolution"));
    }

    #[test]
    fn geographic_dems_are_in_degrees() {
        // Arc-seconds: a 3-second grid at 44N 72W.
        let c = [
            (-259200.0, 158400.0),
            (-259200.0, 158406.0),
            (-259194.0, 158406.0),
            (-259194.0, 158400.0),
        ];
        let f = dem(
            0,
            0,
            (3.0, 3.0),
            c,
            &[
                (-259200.0, 158400.0, vec![1, 2, 3]),
                (-259197.0, 158400.0, vec![4, 5, 6]),
                (-259194.0, 158400.0, vec![7, 8, 9]),
            ],
        );
        let r = read(&f).unwrap();
        assert_eq!((r.grid.rows(), r.grid.cols()), (3, 3));
        assert_eq!(r.grid.get(0, 0), 3.0);
        assert_eq!(r.grid.get(2, 2), 7.0);
        let gt = GeoTransform::from_meta(&r.meta).unwrap();
        assert!((gt.x0 - (-72.0 - 1.5 / 3600.0)).abs() < 1e-12, "{gt:?}");
        assert!((gt.y0 - (44.0 + 7.5 / 3600.0)).abs() < 1e-12, "{gt:?}");
    }
}
