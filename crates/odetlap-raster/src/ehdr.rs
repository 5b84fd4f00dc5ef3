//! Raw band files (`.bil`, `.bip`, `.bsq`) described by a `.hdr` beside them, in either of
//! the two header dialects GDAL reads: ESRI's EHdr (`NROWS`, `NCOLS`, `NBITS`,
//! `PIXELTYPE`, `BYTEORDER`, `ULXMAP`/`ULYMAP` at the top-left cell's centre, `XDIM`,
//! `YDIM`, `NODATA`, `SKIPBYTES`, `TOTALROWBYTES`) and ENVI's (a first line `ENVI`, then
//! `samples`, `lines`, `bands`, `data type`, `byte order`, `header offset`, `data ignore
//! value`, and `map info = {projection, reference pixel x, y (1-based, (1, 1) the
//! top-left cell's corner), easting, northing, cell sizes, zone, North/South, datum}`).
//! The CRS comes from a `.prj` (ESRI WKT) when there is one, else from ENVI's
//! `coordinate system string` (the same WKT), else from ENVI's map info:
//! UTM or geographic on WGS 84, WGS 72, NAD 83 or NAD 27, as EPSG codes. One band only:
//! a DEM has one.

use crate::error::{RasterError, Result};
use crate::georef::{geographic_keys, projected_keys, Datum, GeoTransform};
use crate::samples::{apply_nodata, parse_nodata};
use crate::Raster;
use odetlap::{Grid, RasterMeta, SampleType};

const FMT: &str = "EHdr/ENVI raw raster";

/// How the cells are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cell {
    U8,
    I8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Cell {
    fn size(self) -> usize {
        match self {
            Cell::U8 | Cell::I8 => 1,
            Cell::I16 | Cell::U16 => 2,
            Cell::I32 | Cell::U32 | Cell::F32 => 4,
            Cell::F64 => 8,
        }
    }

    /// The sample type that holds every value of this cell type exactly.
    fn sample_type(self) -> SampleType {
        match self {
            Cell::I8 | Cell::I16 => SampleType::I16,
            Cell::U8 | Cell::U16 => SampleType::U16,
            Cell::I32 => SampleType::I32,
            Cell::F32 => SampleType::F32,
            Cell::U32 | Cell::F64 => SampleType::F64,
        }
    }

    fn value(self, b: &[u8], big: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n].try_into().expect("cell size");
                if big {
                    <$t>::from_be_bytes(a) as f64
                } else {
                    <$t>::from_le_bytes(a) as f64
                }
            }};
        }
        match self {
            Cell::U8 => f64::from(b[0]),
            Cell::I8 => f64::from(b[0] as i8),
            Cell::I16 => get!(i16, 2),
            Cell::U16 => get!(u16, 2),
            Cell::I32 => get!(i32, 4),
            Cell::U32 => get!(u32, 4),
            Cell::F32 => get!(f32, 4),
            Cell::F64 => get!(f64, 8),
        }
    }
}

/// The header's keys (lower case) and values, braces removed from ENVI's lists.
struct Header {
    envi: bool,
    keys: Vec<(String, String)>,
}

impl Header {
    fn parse(text: &str) -> Result<Header> {
        let envi = text.trim_start().starts_with("ENVI");
        let mut keys = Vec::new();
        if envi {
            // `key = value`, a value in braces running over lines.
            let mut lines = text.lines().skip(1);
            while let Some(line) = lines.next() {
                let Some((k, v)) = line.split_once('=') else {
                    continue;
                };
                let mut value = v.trim().to_string();
                if value.starts_with('{') {
                    while !value.contains('}') {
                        let Some(more) = lines.next() else {
                            return Err(RasterError::format(
                                FMT,
                                format!("header value of {:?} has no closing brace", k.trim()),
                            ));
                        };
                        value.push(' ');
                        value.push_str(more.trim());
                    }
                    let inner = &value[1..value.find('}').expect("a closing brace")];
                    value = inner.trim().to_string();
                }
                keys.push((k.trim().to_ascii_lowercase(), value));
            }
        } else {
            for line in text.lines() {
                let mut it = line.split_ascii_whitespace();
                if let (Some(k), Some(v)) = (it.next(), it.next()) {
                    keys.push((k.to_ascii_lowercase(), v.to_string()));
                }
            }
        }
        Ok(Header { envi, keys })
    }

    fn get(&self, key: &str) -> Option<&str> {
        self.keys
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn num(&self, key: &str) -> Result<Option<f64>> {
        self.get(key)
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        RasterError::format(FMT, format!("{key} = {v:?} is not a number"))
                    })
            })
            .transpose()
    }

    fn count(&self, key: &str) -> Result<Option<usize>> {
        self.get(key)
            .map(|v| {
                v.trim().parse::<usize>().map_err(|_| {
                    RasterError::format(FMT, format!("{key} = {v:?} is not a whole number"))
                })
            })
            .transpose()
    }

    fn need(&self, key: &str) -> Result<usize> {
        self.count(key)?
            .filter(|&n| n > 0)
            .ok_or_else(|| RasterError::format(FMT, format!("the header has no positive {key}")))
    }
}

/// What the header says about the cells and the grid.
struct Layout {
    rows: usize,
    cols: usize,
    cell: Cell,
    big: bool,
    skip: usize,
    stride: usize,
    nodata: Option<f64>,
    transform: Option<GeoTransform>,
    /// ENVI's map info, for its CRS.
    map_info: Option<Vec<String>>,
}

/// The bytes of `cols` cells, refused where they overflow.
fn row_bytes(cols: usize, cell: Cell) -> Result<usize> {
    cols.checked_mul(cell.size())
        .ok_or_else(|| RasterError::format(FMT, format!("{cols} columns")))
}

fn esri_layout(h: &Header) -> Result<Layout> {
    let rows = h.need("nrows")?;
    let cols = h.need("ncols")?;
    let bands = h.count("nbands")?.unwrap_or(1);
    if bands != 1 {
        return Err(RasterError::unsupported(
            FMT,
            format!("{bands} bands; a DEM has one"),
        ));
    }
    let bits = h.count("nbits")?.unwrap_or(8);
    let kind = h.get("pixeltype").unwrap_or("").to_ascii_uppercase();
    let signed = kind.starts_with("SIGNED");
    let float = kind.starts_with("FLOAT");
    let cell = match (bits, signed, float) {
        (8, true, _) => Cell::I8,
        (8, _, _) => Cell::U8,
        (16, true, _) => Cell::I16,
        (16, _, _) => Cell::U16,
        (32, _, true) => Cell::F32,
        (32, true, _) => Cell::I32,
        (32, _, _) => Cell::U32,
        (64, _, true) => Cell::F64,
        _ => {
            return Err(RasterError::unsupported(
                FMT,
                format!("NBITS {bits} with PIXELTYPE {kind:?}"),
            ))
        }
    };
    let big = match h.get("byteorder").map(str::to_ascii_uppercase).as_deref() {
        None | Some("I") | Some("LSBFIRST") => false,
        Some("M") | Some("MSBFIRST") => true,
        Some(o) => {
            return Err(RasterError::format(
                FMT,
                format!("BYTEORDER {o:?} (I or M)"),
            ))
        }
    };
    let skip = h.count("skipbytes")?.unwrap_or(0);
    let stride = match h.count("totalrowbytes")? {
        Some(n) => n,
        None => row_bytes(cols, cell)?,
    };
    let nodata = match h.get("nodata").or_else(|| h.get("nodata_value")) {
        Some(s) => Some(
            parse_nodata(s)
                .ok_or_else(|| RasterError::format(FMT, format!("NODATA {s:?} is not a number")))?,
        ),
        None => None,
    };
    let transform = match (h.num("ulxmap")?, h.num("ulymap")?) {
        (Some(x), Some(y)) => {
            let dx = h.num("xdim")?.unwrap_or(1.0);
            let dy = h.num("ydim")?.unwrap_or(1.0);
            Some(GeoTransform {
                x0: x - dx / 2.0,
                dx,
                rx: 0.0,
                y0: y + dy / 2.0,
                ry: 0.0,
                dy: -dy,
            })
        }
        _ => None,
    };
    Ok(Layout {
        rows,
        cols,
        cell,
        big,
        skip,
        stride,
        nodata,
        transform,
        map_info: None,
    })
}

fn envi_layout(h: &Header) -> Result<Layout> {
    let cols = h.need("samples")?;
    let rows = h.need("lines")?;
    let bands = h.count("bands")?.unwrap_or(1);
    if bands != 1 {
        return Err(RasterError::unsupported(
            FMT,
            format!("{bands} bands; a DEM has one"),
        ));
    }
    let code = h
        .count("data type")?
        .ok_or_else(|| RasterError::format(FMT, "the header has no data type"))?;
    let cell = match code {
        1 => Cell::U8,
        2 => Cell::I16,
        3 => Cell::I32,
        4 => Cell::F32,
        5 => Cell::F64,
        12 => Cell::U16,
        13 => Cell::U32,
        _ => {
            return Err(RasterError::unsupported(
                FMT,
                format!("ENVI data type {code} (1-5, 12 and 13 are read)"),
            ))
        }
    };
    let big = match h.count("byte order")?.unwrap_or(0) {
        0 => false,
        1 => true,
        o => return Err(RasterError::format(FMT, format!("byte order {o} (0 or 1)"))),
    };
    let nodata = match h.get("data ignore value") {
        Some(s) => Some(parse_nodata(s).ok_or_else(|| {
            RasterError::format(FMT, format!("data ignore value {s:?} is not a number"))
        })?),
        None => None,
    };
    let mut transform = None;
    let mut map_info = None;
    if let Some(info) = h.get("map info") {
        let f: Vec<String> = info.split(',').map(|s| s.trim().to_string()).collect();
        let at = |i: usize| -> Result<f64> {
            f.get(i)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    RasterError::format(
                        FMT,
                        format!("map info {info:?}: field {} is not a number", i + 1),
                    )
                })
        };
        if let Some(rot) = f.iter().find_map(|s| s.strip_prefix("rotation=")) {
            if rot.trim().parse::<f64>().ok() != Some(0.0) {
                return Err(RasterError::unsupported(
                    FMT,
                    format!("a rotated grid (map info rotation={rot})"),
                ));
            }
        }
        let (rx, ry, e, n, dx, dy) = (at(1)?, at(2)?, at(3)?, at(4)?, at(5)?, at(6)?);
        transform = Some(GeoTransform {
            x0: e - (rx - 1.0) * dx,
            dx,
            rx: 0.0,
            y0: n + (ry - 1.0) * dy,
            ry: 0.0,
            dy: -dy,
        });
        map_info = Some(f);
    }
    Ok(Layout {
        rows,
        cols,
        cell,
        big,
        skip: h.count("header offset")?.unwrap_or(0),
        stride: row_bytes(cols, cell)?,
        nodata,
        transform,
        map_info,
    })
}

/// An ENVI datum name.
fn envi_datum(name: &str) -> Option<Datum> {
    match name.trim().to_ascii_uppercase().as_str() {
        "WGS-84" | "WGS84" | "WGS 84" => Some(Datum::Wgs84),
        "WGS-72" | "WGS72" | "WGS 72" => Some(Datum::Wgs72),
        "NORTH AMERICA 1983" | "NAD83" | "NAD 83" => Some(Datum::Nad83),
        "NORTH AMERICA 1927" | "NAD27" | "NAD 27" => Some(Datum::Nad27),
        _ => None,
    }
}

/// The CRS of ENVI's map info as GeoKeys: UTM and geographic ones.
fn map_info_keys(f: &[String]) -> Result<Option<[(u16, u16); 2]>> {
    let name = f
        .first()
        .map(|s| s.to_ascii_lowercase())
        .unwrap_or_default();
    let unknown = || {
        RasterError::unsupported(
            FMT,
            format!(
                "map info {:?}: only UTM and geographic ones on WGS 84/72 or NAD 83/27 are read; convert the file to GeoTIFF first (gdal_translate)",
                f.join(", ")
            ),
        )
    };
    let datum_at = |i: usize| match f.get(i) {
        Some(s) if !s.contains('=') => envi_datum(s).ok_or_else(unknown),
        _ => Ok(Datum::Wgs84),
    };
    if name.starts_with("utm") {
        let zone: u32 = f.get(7).and_then(|s| s.parse().ok()).ok_or_else(unknown)?;
        let north = !f.get(8).is_some_and(|s| s.eq_ignore_ascii_case("south"));
        // GDAL takes NAD 27 where the datum is not given.
        let datum = match f.get(9) {
            Some(s) if !s.contains('=') => envi_datum(s).ok_or_else(unknown)?,
            _ => Datum::Nad27,
        };
        let code = datum.utm(zone, north).ok_or_else(unknown)?;
        return Ok(Some(projected_keys(code)));
    }
    if name.starts_with("geographic lat") {
        if f.iter().any(|s| {
            s.to_ascii_lowercase()
                .strip_prefix("units=")
                .is_some_and(|u| u != "degrees")
        }) {
            return Err(unknown());
        }
        return Ok(Some(geographic_keys(datum_at(7)?.geographic())));
    }
    if name.starts_with("arbitrary") || name.is_empty() {
        return Ok(None);
    }
    Err(unknown())
}

/// The CRS of a `.prj` (ESRI WKT, or WKT naming an EPSG code last) as GeoKeys.
fn prj_keys(text: &str) -> Result<[(u16, u16); 2]> {
    let t = text.trim();
    let unknown = || {
        RasterError::unsupported(
            FMT,
            format!(
                "the .prj's CRS {:?} is not one read here (UTM or geographic on WGS 84/72, NAD 83/27, or an EPSG code); convert the file to GeoTIFF first (gdal_translate)",
                t.chars().take(80).collect::<String>()
            ),
        )
    };
    let projected = t.starts_with("PROJCS[");
    if !(projected || t.starts_with("GEOGCS[")) {
        return Err(unknown());
    }
    // WKT 1 from an EPSG database: the top-level AUTHORITY closes the text.
    if let Some(i) = t.rfind("AUTHORITY[\"EPSG\",\"") {
        if let Some((code, tail)) = t[i + 18..].split_once('"') {
            let closes = tail.chars().filter(|c| !c.is_whitespace()).eq("]]".chars());
            if let (true, Ok(code)) = (closes, code.parse::<u16>()) {
                return Ok(if projected {
                    projected_keys(code)
                } else {
                    geographic_keys(code)
                });
            }
        }
    }
    let name = t[7..].split('"').nth(1).unwrap_or("").to_ascii_uppercase();
    let datum = |s: &str| {
        if s.contains("WGS_1984") || s.contains("WGS_84") || s.contains("WGS 84") {
            Some(Datum::Wgs84)
        } else if s.contains("WGS_1972") || s.contains("WGS 72") {
            Some(Datum::Wgs72)
        } else if s.contains("NAD_1983") || s.contains("NORTH_AMERICAN_1983") || s.contains("NAD83")
        {
            Some(Datum::Nad83)
        } else if s.contains("NAD_1927") || s.contains("NORTH_AMERICAN_1927") || s.contains("NAD27")
        {
            Some(Datum::Nad27)
        } else {
            None
        }
    };
    let d = datum(&name).ok_or_else(unknown)?;
    if !projected {
        return Ok(geographic_keys(d.geographic()));
    }
    // `..._UTM_Zone_11N`, `... / UTM zone 11N`.
    let upper = name.replace(' ', "_");
    let zone_part = upper.split("UTM_ZONE_").nth(1).ok_or_else(unknown)?;
    let digits: String = zone_part.chars().take_while(char::is_ascii_digit).collect();
    let zone: u32 = digits.parse().map_err(|_| unknown())?;
    let north = !zone_part[digits.len()..].starts_with('S');
    Ok(projected_keys(d.utm(zone, north).ok_or_else(unknown)?))
}

/// Reads the raw band `bytes` with its header `hdr` and, when there is one, its `.prj`.
pub(crate) fn read(bytes: &[u8], hdr: &[u8], prj: Option<&[u8]>) -> Result<Raster> {
    let text =
        std::str::from_utf8(hdr).map_err(|_| RasterError::format(FMT, "the .hdr is not text"))?;
    let h = Header::parse(text)?;
    let l = if h.envi {
        envi_layout(&h)?
    } else {
        esri_layout(&h)?
    };
    let size = l.cell.size();
    let row = row_bytes(l.cols, l.cell)?;
    if l.stride < row {
        return Err(RasterError::format(
            FMT,
            format!("rows of {} bytes hold {} cells of {size}", l.stride, l.cols),
        ));
    }
    // Every record (row) within the file, checked before anything is allocated.
    l
        .rows
        .checked_sub(1)
        .and_then(|r| r.checked_mul(l.stride))
        .and_then(|n| n.checked_add(l.skip))
        .and_then(|n| n.checked_add(row))
        .filter(|&n| n <= bytes.len())
        .ok_or_else(|| {
            RasterError::format(
                FMT,
                format!(
                    "{} x {} cells of {size} bytes (from byte {}) need more than the file's {} bytes",
                    l.rows,
                    l.cols,
                    l.skip,
                    bytes.len()
                ),
            )
        })?;
    let mut values = Vec::with_capacity(l.rows * l.cols);
    for r in 0..l.rows {
        let start = l.skip + r * l.stride;
        let cells = &bytes[start..start + row];
        values.extend(cells.chunks_exact(size).map(|c| l.cell.value(c, l.big)));
    }
    let sample_type = l.cell.sample_type();
    for v in values.iter_mut() {
        if v.is_infinite() {
            *v = f64::NAN;
        }
    }
    apply_nodata(&mut values, sample_type, l.nodata);
    let keys = match prj {
        Some(p) => {
            let t = std::str::from_utf8(p)
                .map_err(|_| RasterError::format(FMT, "the .prj is not text"))?;
            Some(prj_keys(t)?)
        }
        // ENVI's WKT of the CRS, which GDAL reads before the map info.
        None => match (
            h.envi.then(|| h.get("coordinate system string")).flatten(),
            &l.map_info,
        ) {
            (Some(wkt), _) if !wkt.trim().is_empty() => Some(prj_keys(wkt)?),
            (_, Some(f)) => map_info_keys(f)?,
            _ => None,
        },
    };
    let georef = match (l.transform, keys) {
        (Some(gt), Some(k)) => gt.to_tags(&k, false),
        (Some(gt), None) => gt.to_plain_tags(),
        (None, _) => Vec::new(),
    };
    let nodata = match l.nodata {
        Some(nd) if nd.is_nan() && sample_type.is_integer() => None,
        Some(nd) if !nd.is_nan() && !sample_type.holds(nd) => {
            return Err(RasterError::format(
                FMT,
                format!("nodata {nd} does not fit the cells ({:?})", l.cell),
            ))
        }
        nd => nd,
    };
    Ok(Raster {
        grid: Grid::new(l.rows, l.cols, values)?,
        meta: RasterMeta {
            sample_type,
            nodata,
            georef,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn epsg(r: &Raster) -> Option<u16> {
        r.meta.georef.iter().find_map(|t| match &t.value {
            odetlap::TagValue::Shorts(d) => d
                .chunks(4)
                .skip(1)
                .find(|k| k[0] == 3072 || k[0] == 2048)
                .map(|k| k[3]),
            _ => None,
        })
    }

    #[test]
    fn esri_headers_big_endian_with_nodata_and_a_prj() {
        let hdr = b"BYTEORDER M\nLAYOUT BIL\nNROWS 2\nNCOLS 3\nNBANDS 1\nNBITS 16\nPIXELTYPE SIGNEDINT\nULXMAP 500015\nULYMAP 4000045\nXDIM 30\nYDIM 30\nNODATA -9999\n";
        let cells: [i16; 6] = [1, -2, 3, -9999, 500, 6];
        let data: Vec<u8> = cells.iter().flat_map(|v| v.to_be_bytes()).collect();
        let prj = br#"PROJCS["WGS_1984_UTM_Zone_17N",GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],UNIT["Meter",1.0]]"#;
        let r = read(&data, hdr, Some(prj)).unwrap();
        assert_eq!(r.meta.sample_type, SampleType::I16);
        assert_eq!(r.meta.nodata, Some(-9999.0));
        assert_eq!(r.grid.get(0, 1), -2.0);
        assert_eq!(r.grid.get(1, 1), 500.0);
        assert!(r.grid.get(1, 0).is_nan());
        let gt = GeoTransform::from_meta(&r.meta).unwrap();
        assert_eq!(
            (gt.x0, gt.y0, gt.dx, gt.dy),
            (500_000.0, 4_000_060.0, 30.0, -30.0)
        );
        assert_eq!(epsg(&r), Some(32617));
        // Without the .prj: placed, but no CRS.
        let r = read(&data, hdr, None).unwrap();
        assert_eq!(epsg(&r), None);
        assert!(GeoTransform::from_meta(&r.meta).is_some());
        // 16 bits without PIXELTYPE are unsigned, as GDAL reads them.
        let plain = b"NROWS 2\nNCOLS 3\nNBITS 16\nBYTEORDER M\n";
        let r = read(&data, plain, None).unwrap();
        assert_eq!(r.meta.sample_type, SampleType::U16);
        assert_eq!(r.grid.get(0, 1), f64::from(-2i16 as u16));
    }

    #[test]
    fn envi_headers_with_map_info() {
        let hdr = b"ENVI\ndescription = {\n  a test}\nsamples = 2\nlines   = 2\nbands   = 1\nheader offset = 4\nfile type = ENVI Standard\ndata type = 4\ninterleave = bsq\nbyte order = 0\nmap info = {UTM, 1, 1, 696282, 3978146, 1, 1, 11, North,WGS-84}\ndata ignore value = -9999\n";
        let cells: [f32; 4] = [187.5, -9999.0, 190.25, 200.0];
        let mut data = vec![0u8; 4];
        data.extend(cells.iter().flat_map(|v| v.to_le_bytes()));
        let r = read(&data, hdr, None).unwrap();
        assert_eq!(r.meta.sample_type, SampleType::F32);
        assert_eq!(r.meta.nodata, Some(-9999.0));
        assert_eq!(r.grid.get(0, 0), 187.5);
        assert!(r.grid.get(0, 1).is_nan());
        assert_eq!(r.grid.get(1, 0), 190.25);
        let gt = GeoTransform::from_meta(&r.meta).unwrap();
        assert_eq!(
            (gt.x0, gt.y0, gt.dx, gt.dy),
            (696_282.0, 3_978_146.0, 1.0, -1.0)
        );
        assert_eq!(epsg(&r), Some(32611));
        // A reference pixel at the centre of the top-left cell (1.5, 1.5).
        let centred = String::from_utf8_lossy(hdr).replace("{UTM, 1, 1,", "{UTM, 1.5, 1.5,");
        let r = read(&data, centred.as_bytes(), None).unwrap();
        let gt = GeoTransform::from_meta(&r.meta).unwrap();
        assert_eq!((gt.x0, gt.y0), (696_281.5, 3_978_146.5));
        // The coordinate system string wins over the map info, as in GDAL.
        let css = format!(
            "{}coordinate system string = {{PROJCS[\"NAD_1983_UTM_Zone_10N\",GEOGCS[\"GCS_North_American_1983\"]]}}\n",
            String::from_utf8_lossy(hdr)
        );
        assert_eq!(
            epsg(&read(&data, css.as_bytes(), None).unwrap()),
            Some(26910)
        );
        // Geographic, NAD 83.
        let geo = String::from_utf8_lossy(hdr).replace(
            "{UTM, 1, 1, 696282, 3978146, 1, 1, 11, North,WGS-84}",
            "{Geographic Lat/Lon, 1, 1, -120.5, 36.0, 0.001, 0.001, North America 1983, units=Degrees}",
        );
        assert_eq!(
            epsg(&read(&data, geo.as_bytes(), None).unwrap()),
            Some(4269)
        );
    }

    #[test]
    fn prj_files_name_their_crs() {
        let keys = |t: &str| prj_keys(t).map(|k| k[1].1);
        assert_eq!(
            keys(r#"GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984"]]"#).unwrap(),
            4326
        );
        assert_eq!(
            keys(r#"PROJCS["NAD_1983_UTM_Zone_10N",GEOGCS["GCS_North_American_1983"]]"#).unwrap(),
            26910
        );
        assert_eq!(
            keys(r#"PROJCS["WGS 84 / UTM zone 33S",GEOGCS["WGS 84"]]"#).unwrap(),
            32733
        );
        assert_eq!(
            keys(r#"PROJCS["ETRS89 / LAEA Europe",GEOGCS["ETRS89",AUTHORITY["EPSG","4258"]],AUTHORITY["EPSG","3035"]]"#).unwrap(),
            3035
        );
        assert!(
            prj_keys(r#"PROJCS["Lambert_Conformal_Conic",GEOGCS["GCS_Clarke_1866"]]"#)
                .unwrap_err()
                .to_string()
                .contains("gdal_translate")
        );
    }

    #[test]
    fn broken_or_unsupported_raw_bands_are_clear_errors() {
        let message = |data: &[u8], hdr: &[u8]| read(data, hdr, None).unwrap_err().to_string();
        let hdr = b"NROWS 2\nNCOLS 3\nNBITS 16\nPIXELTYPE SIGNEDINT\n";
        assert!(message(&[0; 11], hdr).contains("need more than"));
        assert!(message(&[0; 12], b"NROWS 2\nNCOLS 3\nNBITS 16\nNBANDS 3\n").contains("3 bands"));
        assert!(message(&[0; 12], b"NROWS 2\nNBITS 16\n").contains("ncols"));
        assert!(message(&[0; 12], b"NROWS 2\nNCOLS 3\nNBITS 12\n").contains("NBITS 12"));
        assert!(message(
            &[0; 12],
            b"NROWS 99999999999\nNCOLS 99999999999\nNBITS 16\n"
        )
        .contains("need more than"));
        // Columns whose bytes overflow (a panic where arithmetic is checked).
        let huge = format!(
            "NROWS 2\nNCOLS {}\nNBITS 32\nPIXELTYPE FLOAT\n",
            usize::MAX / 2
        );
        assert!(message(&[0; 12], huge.as_bytes()).contains("columns"));
        let huge = format!(
            "ENVI\nsamples = {}\nlines = 2\ndata type = 5\n",
            usize::MAX / 4
        );
        assert!(message(&[0; 12], huge.as_bytes()).contains("columns"));
        assert!(message(&[0; 12], b"NROWS 2\nNCOLS 3\nNBITS 8\nNODATA -9999\n").contains("nodata"));
        let envi = b"ENVI\nsamples = 3\nlines = 2\nbands = 1\ndata type = 6\n";
        assert!(message(&[0; 48], envi).contains("data type 6"));
        let rotated = b"ENVI\nsamples = 3\nlines = 2\ndata type = 2\nmap info = {UTM, 1, 1, 0, 0, 1, 1, 11, North, WGS-84, rotation=30}\n";
        assert!(message(&[0; 12], rotated).contains("rotated"));
        let lcc = b"ENVI\nsamples = 3\nlines = 2\ndata type = 2\nmap info = {Lambert Conformal Conic, 1, 1, 0, 0, 1, 1}\n";
        assert!(message(&[0; 12], lcc).contains("gdal_translate"));
        // The crate's entry point insists on the header.
        let e = crate::read(&[0; 12], "dem.bil").unwrap_err().to_string();
        assert!(e.contains(".hdr"), "{e}");
    }
}
