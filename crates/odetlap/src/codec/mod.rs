//! The `.odtl` container, format version 1 (byte layout in `docs/format.md`).
//!
//! A fixed 60-byte header, a list of tagged sections (`GEOR` georeferencing, `MASK` void
//! mask, `PNTS` the point set) and a CRC32 of everything before it.
//! New versions add sections or header fields; the reader dispatches on the version so
//! every older file keeps decoding.

mod bytes;
mod georef;
mod mask;
mod scheme;

pub use scheme::PointScheme;

use crate::error::{Error, Result};
use crate::meta::{GeoTag, RasterMeta, SampleType};
use crate::points::PointSet;
use bytes::{Reader, Writer};

/// The first 8 bytes of every `.odtl` file.
pub const MAGIC: [u8; 8] = *b"\x89ODTL\r\n\x1a";
/// The format version this release writes.
pub const VERSION: u16 = 1;
/// Versions this release reads.
const READS: &str = "1";
/// Size of the fixed header in bytes.
const HEADER_LEN: usize = 60;
/// Header flag: the raster has a nodata value.
const FLAG_NODATA: u16 = 1;

const TAG_GEOREF: [u8; 4] = *b"GEOR";
const TAG_MASK: [u8; 4] = *b"MASK";
const TAG_POINTS: [u8; 4] = *b"PNTS";

/// Limits the decoder enforces before it allocates anything sized by the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeLimits {
    /// Largest grid, in cells, the decoder accepts. Default: 2^28 (2 GiB as f64).
    pub max_cells: u64,
}

impl Default for DecodeLimits {
    fn default() -> Self {
        Self { max_cells: 1 << 28 }
    }
}

/// The fixed header of a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Format version.
    pub version: u16,
    /// Grid rows.
    pub rows: usize,
    /// Grid columns.
    pub cols: usize,
    /// Smoothness weight R the decoder solves with.
    pub r: f64,
    /// Quantisation step of the stored elevations.
    pub z_step: f64,
    /// Sample type of the original raster.
    pub sample_type: SampleType,
    /// Nodata value of the original raster.
    pub nodata: Option<f64>,
    /// Number of stored points.
    pub points: usize,
    /// Point-coding scheme.
    pub scheme: PointScheme,
}

/// What `odetlap info` shows: the header and the size of every part.
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The header.
    pub header: Header,
    /// Each section's tag and payload size in bytes, in file order.
    pub sections: Vec<(String, usize)>,
    /// Number of georeferencing tags.
    pub georef_tags: usize,
    /// Bytes the point positions and the point values would take compressed each on its
    /// own (the paper's "XY size" and "Z size"; the file holds them in one stream).
    pub point_split: (usize, usize),
    /// Total file size in bytes.
    pub total_bytes: usize,
}

/// A decoded file before the solve.
pub(crate) struct Parts {
    pub header: Header,
    /// Each section's tag and payload size, in file order.
    pub sections: Vec<(String, usize)>,
    pub georef: Vec<GeoTag>,
    pub mask: Option<Vec<bool>>,
    pub points: PointSet,
}

/// Writes a version-1 file.
pub(crate) fn write(
    rows: usize,
    cols: usize,
    r: f64,
    meta: &RasterMeta,
    mask: Option<&[bool]>,
    points: &PointSet,
    scheme: PointScheme,
) -> Vec<u8> {
    let mut sections: Vec<([u8; 4], Vec<u8>)> = Vec::new();
    if !meta.georef.is_empty() {
        sections.push((TAG_GEOREF, georef::encode_georef(&meta.georef)));
    }
    if let Some(m) = mask {
        sections.push((TAG_MASK, mask::encode_mask(m)));
    }
    sections.push((TAG_POINTS, scheme::encode_points(points, cols, scheme)));

    let total = HEADER_LEN + sections.iter().map(|(_, p)| 8 + p.len()).sum::<usize>() + 4;
    let mut w = Writer::default();
    w.bytes(&MAGIC);
    w.u16(VERSION);
    w.u16(if meta.nodata.is_some() {
        FLAG_NODATA
    } else {
        0
    });
    w.u64(total as u64);
    w.u32(rows as u32);
    w.u32(cols as u32);
    w.f64(r);
    w.f64(points.z_step());
    w.f64(meta.nodata.unwrap_or(0.0));
    w.u32(points.len() as u32);
    w.u8(meta.sample_type.code());
    w.u8(scheme.number());
    w.u16(sections.len() as u16);
    debug_assert_eq!(w.buf.len(), HEADER_LEN);
    for (tag, payload) in &sections {
        w.bytes(tag);
        w.u32(payload.len() as u32);
        w.bytes(payload);
    }
    let crc = crc32fast::hash(&w.buf);
    w.u32(crc);
    debug_assert_eq!(w.buf.len(), total);
    w.buf
}

/// The sections of a file: tag and payload, in file order.
type Sections<'a> = Vec<([u8; 4], &'a [u8])>;

/// Checks magic, version and checksum, then parses the header and the section table.
fn open<'a>(bytes: &'a [u8], limits: &DecodeLimits) -> Result<(Header, Sections<'a>)> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) && !bytes.is_empty() {
            return Err(Error::Truncated(format!("only {} bytes", bytes.len())));
        }
        return Err(Error::BadMagic);
    }
    let mut r = Reader::new(&bytes[MAGIC.len()..], "header");
    let version = r.u16()?;
    if version != 1 {
        return Err(Error::UnsupportedVersion {
            found: version,
            supported: READS,
        });
    }
    let flags = r.u16()?;
    let stated = r.u64()?;
    if (bytes.len() as u64) < stated {
        return Err(Error::Truncated(format!(
            "the file has {} of its {stated} bytes",
            bytes.len()
        )));
    }
    if stated < (HEADER_LEN + 4) as u64 || bytes.len() as u64 > stated {
        return Err(Error::corrupt(format!(
            "the header gives a length of {stated} bytes, the file has {}",
            bytes.len()
        )));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().unwrap());
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(Error::Checksum { stored, computed });
    }
    let rows = r.u32()? as usize;
    let cols = r.u32()? as usize;
    let rr = r.f64()?;
    let z_step = r.f64()?;
    let nodata = r.f64()?;
    let points = r.u32()? as usize;
    let sample = r.u8()?;
    let scheme = r.u8()?;
    let n_sections = r.u16()?;
    if flags & !FLAG_NODATA != 0 {
        return Err(Error::corrupt(format!("unknown header flags {flags:#06x}")));
    }
    let cells = rows as u64 * cols as u64;
    if rows < 2 || cols < 2 {
        return Err(Error::corrupt(format!("grid {rows}x{cols} is under 2x2")));
    }
    if cells > limits.max_cells {
        return Err(Error::LimitExceeded(format!(
            "grid {rows}x{cols} has {cells} cells, the limit is {}",
            limits.max_cells
        )));
    }
    if !(rr.is_finite() && rr > 0.0) {
        return Err(Error::corrupt(format!("r = {rr}")));
    }
    if !(z_step.is_finite() && z_step > 0.0) {
        return Err(Error::corrupt(format!("z_step = {z_step}")));
    }
    if points == 0 || points as u64 > cells {
        return Err(Error::corrupt(format!("{points} points in {cells} cells")));
    }
    let sample_type = SampleType::from_code(sample)
        .ok_or_else(|| Error::corrupt(format!("sample type code {sample} unknown")))?;
    let scheme = PointScheme::from_number(scheme)
        .ok_or_else(|| Error::corrupt(format!("point scheme {scheme} unknown")))?;
    let header = Header {
        version,
        rows,
        cols,
        r: rr,
        z_step,
        sample_type,
        nodata: (flags & FLAG_NODATA != 0).then_some(nodata),
        points,
        scheme,
    };
    let mut r = Reader::new(&body[HEADER_LEN..], "section table");
    let mut sections = Vec::new();
    for _ in 0..n_sections {
        let tag: [u8; 4] = r.take(4)?.try_into().unwrap();
        let len = r.u32()? as usize;
        let payload = r.take(len)?;
        if sections.iter().any(|(t, _)| *t == tag) {
            return Err(Error::corrupt(format!(
                "section {} appears twice",
                String::from_utf8_lossy(&tag)
            )));
        }
        sections.push((tag, payload));
    }
    if r.remaining() != 0 {
        return Err(Error::corrupt("bytes after the last section"));
    }
    Ok((header, sections))
}

/// Parses a file into its parts (no solve).
pub(crate) fn read(bytes: &[u8], limits: &DecodeLimits) -> Result<Parts> {
    let (header, sections) = open(bytes, limits)?;
    let find = |tag: [u8; 4]| sections.iter().find(|(t, _)| *t == tag).map(|(_, p)| *p);
    for (tag, _) in &sections {
        if ![TAG_GEOREF, TAG_MASK, TAG_POINTS].contains(tag) {
            return Err(Error::corrupt(format!(
                "unknown section {}",
                String::from_utf8_lossy(tag)
            )));
        }
    }
    let georef = match find(TAG_GEOREF) {
        Some(p) => georef::decode_georef(p)?,
        None => Vec::new(),
    };
    let cells = header.rows * header.cols;
    let mask = match find(TAG_MASK) {
        Some(p) => Some(mask::decode_mask(p, cells)?),
        None => None,
    };
    let data = find(TAG_POINTS).ok_or_else(|| Error::corrupt("no PNTS section"))?;
    let points = scheme::decode_points(
        data,
        header.points,
        header.rows,
        header.cols,
        header.scheme,
        header.z_step,
    )?;
    if let Some(m) = &mask {
        if points.cells().iter().any(|&c| m[c]) {
            return Err(Error::corrupt("a point lies on a void cell"));
        }
    }
    Ok(Parts {
        sections: sections
            .iter()
            .map(|(t, p)| (String::from_utf8_lossy(t).into_owned(), p.len()))
            .collect(),
        header,
        georef,
        mask,
        points,
    })
}

/// Bytes of the compressed point stream of `points` (a grid of `cols` columns) under
/// `scheme`: the `PNTS` section's payload.
pub fn point_stream_bytes(points: &PointSet, cols: usize, scheme: PointScheme) -> usize {
    scheme::encode_points(points, cols, scheme).len()
}

/// Bytes of bzip2 on the raw n x 3 point matrix, the paper's section 5 baseline: one row
/// per point in `order`, columns row, column and quantised elevation as little-endian
/// `i32`, row after row.
pub fn raw_matrix_bytes(points: &PointSet, order: &[usize], cols: usize) -> usize {
    let value: std::collections::HashMap<usize, i64> = points
        .cells()
        .iter()
        .copied()
        .zip(points.quantised().iter().copied())
        .collect();
    let mut raw = Vec::with_capacity(order.len() * 12);
    for &k in order {
        for v in [(k / cols) as i32, (k % cols) as i32, value[&k] as i32] {
            raw.extend_from_slice(&v.to_le_bytes());
        }
    }
    bytes::bzip2(&raw).len()
}

/// Reads the header and the stored points of a file (no solve): for pictures of where
/// the points are, or to rebuild with other tools.
pub fn decode_points(bytes: &[u8], limits: &DecodeLimits) -> Result<(Header, PointSet)> {
    let parts = read(bytes, limits)?;
    Ok((parts.header, parts.points))
}

/// Reads the header, section sizes and point-stream split of a file (no solve).
pub fn inspect(bytes: &[u8]) -> Result<FileInfo> {
    let parts = read(bytes, &DecodeLimits::default())?;
    Ok(FileInfo {
        point_split: scheme::split_sizes(&parts.points, parts.header.cols, parts.header.scheme),
        georef_tags: parts.georef.len(),
        total_bytes: bytes.len(),
        header: parts.header,
        sections: parts.sections,
    })
}
