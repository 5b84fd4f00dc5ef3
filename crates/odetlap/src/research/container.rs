//! The research container (magic `\x89ODTR\r\n\x1a`): the paper's points and the fitted
//! method's, in the fixed 60-byte header of their pre-release versions 1 (points in one
//! piece, `PNTS`), 3 (the fitted method: `FITD` and an optional `CORR`) and 4 (the paper's
//! tiles in grouped streams: `TILE`, `TGRP`), sections by four-byte tag, a CRC32. Not the
//! `.odtl` format: no other decoder reads it.

use super::codec::fitted::{self, Lattice};
use super::codec::point_tiles::{decode_tile_groups, encode_tile_groups};
use super::codec::scheme::{self, PointScheme};
use super::points::PointSet;
use crate::codec::bytes::{self, Reader, Writer};
use crate::codec::container::Sections;
use crate::codec::{georef, mask, DecodeLimits, Header, Layers, StoredMethod, RESEARCH_MAGIC};
use crate::error::{Error, Result};
use crate::layout::{Layout, Tiling};
use crate::meta::{GeoTag, RasterMeta, SampleType};

/// Version of the paper's points, solved in one piece.
pub const VERSION: u16 = 1;
/// Version of fitted values on a lattice plus extra points, coded by context-adaptive
/// range coding, and an optional error-bounding correction layer.
pub const VERSION_FITTED: u16 = 3;
/// Version of the paper's points in tiles, grouped streams (`TGRP`).
pub const VERSION_GROUPED: u16 = 4;
/// The versions this release reads.
const READS: &str = "1, 3 and 4 (research containers)";
/// Size of the fixed header in bytes.
const HEADER_LEN: usize = 60;
/// Header flag: the raster has a nodata value.
const FLAG_NODATA: u16 = 1;

const TAG_GEOREF: [u8; 4] = *b"GEOR";
const TAG_MASK: [u8; 4] = *b"MASK";
const TAG_POINTS: [u8; 4] = *b"PNTS";
const TAG_TILES: [u8; 4] = *b"TILE";
const TAG_TILE_GROUPS: [u8; 4] = *b"TGRP";
const TAG_FITTED: [u8; 4] = *b"FITD";
const TAG_CORRECTIONS: [u8; 4] = *b"CORR";

/// Whether `bytes` starts as a research container.
pub fn is_research(bytes: &[u8]) -> bool {
    bytes.len() >= RESEARCH_MAGIC.len() && bytes[..RESEARCH_MAGIC.len()] == RESEARCH_MAGIC
}

/// The research container's own header fields.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResearchHeader {
    /// The container's version: 1, 3 or 4.
    pub version: u16,
    /// Quantisation step of the stored elevations.
    pub z_step: f64,
    /// Point-coding scheme.
    pub scheme: PointScheme,
}

/// What a research container stores: one point set, or one per tile, or the fitted
/// method's lattice and points.
pub(crate) enum Content<'a> {
    Whole(&'a PointSet),
    /// Version 4: tiles of points, grouped streams.
    Tiled(&'a Layout, &'a [PointSet]),
    /// Version 3: a lattice and its points, and optionally a correction step with one
    /// multiple per cell.
    Fitted(&'a Lattice, &'a PointSet, Option<(f64, &'a [i64])>),
}

/// A research container read (no solve).
pub(crate) struct Parts {
    pub header: Header,
    pub research: ResearchHeader,
    /// Each section's tag and payload size, in file order.
    pub sections: Vec<(String, usize)>,
    pub georef: Vec<GeoTag>,
    pub mask: Option<Vec<bool>>,
    /// Every point, in global cells.
    pub points: PointSet,
    /// For a tiled file: the layout and each tile's points (global cells).
    pub tiles: Option<(Layout, Vec<PointSet>)>,
    /// For a version-3 file with a correction layer: the step and one multiple per cell.
    pub corrections: Option<(f64, Vec<i64>)>,
}

/// Writes a research container.
pub(crate) fn write(
    (rows, cols): (usize, usize),
    r: f64,
    meta: &RasterMeta,
    mask: Option<&[bool]>,
    content: Content<'_>,
    scheme: PointScheme,
    z_step: f64,
) -> Result<Vec<u8>> {
    let mut sections: Vec<([u8; 4], Vec<u8>)> = Vec::new();
    if !meta.georef.is_empty() {
        sections.push((TAG_GEOREF, georef::encode_georef(&meta.georef)?));
    }
    if let Some(m) = mask {
        sections.push((TAG_MASK, mask::encode_mask(m)));
    }
    let (version, n_points) = match content {
        Content::Whole(points) => {
            sections.push((TAG_POINTS, scheme::encode_points(points, cols, scheme)));
            (VERSION, points.len())
        }
        Content::Tiled(layout, tiles) => {
            let (dir, data) = encode_tile_groups(layout, tiles, cols, scheme, z_step)?;
            sections.push((TAG_TILES, dir));
            sections.push((TAG_TILE_GROUPS, data));
            (VERSION_GROUPED, tiles.iter().map(PointSet::len).sum())
        }
        Content::Fitted(lattice, points, corrections) => {
            sections.push((TAG_FITTED, fitted::encode_fitted(lattice, mask, points)?));
            if let Some((step, k)) = corrections {
                sections.push((
                    TAG_CORRECTIONS,
                    fitted::encode_corrections(step, k, cols, mask),
                ));
            }
            (VERSION_FITTED, points.len())
        }
    };
    let flags = if meta.nodata.is_some() {
        FLAG_NODATA
    } else {
        0
    };
    let total = HEADER_LEN + sections.iter().map(|(_, p)| 8 + p.len()).sum::<usize>() + 4;
    let mut w = Writer::default();
    w.bytes(&RESEARCH_MAGIC);
    w.u16(version);
    w.u16(flags);
    w.u64(total as u64);
    w.u32_of(rows, "the grid's rows")?;
    w.u32_of(cols, "the grid's columns")?;
    w.f64(r);
    w.f64(z_step);
    w.f64(meta.nodata.unwrap_or(0.0));
    w.u32_of(n_points, "the number of points")?;
    w.u8(meta.sample_type.code());
    w.u8(scheme.number());
    w.u16_of(sections.len(), "the number of sections")?;
    debug_assert_eq!(w.buf.len(), HEADER_LEN);
    for (tag, payload) in &sections {
        w.bytes(tag);
        w.u32_of(payload.len(), "a section's length")?;
        w.bytes(payload);
    }
    let crc = crc32fast::hash(&w.buf);
    w.u32(crc);
    debug_assert_eq!(w.buf.len(), total);
    Ok(w.buf)
}

/// Opens a research container: version, length and checksum, then the fixed header and
/// the section table.
pub(crate) fn open<'a>(
    bytes: &'a [u8],
    limits: &DecodeLimits,
) -> Result<(Header, ResearchHeader, Sections<'a>)> {
    if bytes.len() < RESEARCH_MAGIC.len() {
        return Err(Error::Truncated(format!("only {} bytes", bytes.len())));
    }
    let mut r = Reader::new(&bytes[RESEARCH_MAGIC.len()..], "header");
    let version = r.u16()?;
    if ![VERSION, VERSION_FITTED, VERSION_GROUPED].contains(&version) {
        return Err(Error::UnsupportedVersion {
            found: format!("0.{version} (research)"),
            supported: READS,
        });
    }
    let (flags, stated) = (r.u16()?, r.u64()?);
    let body = crate::codec::container::checked_body(bytes, stated, HEADER_LEN)?;
    let mut r = Reader::new(&body[20..], "header");
    let (rows, cols) = (r.u32()? as usize, r.u32()? as usize);
    let (rr, z_step, nodata) = (r.f64()?, r.f64()?, r.f64()?);
    let points = r.u32()? as usize;
    let (sample, scheme) = (r.u8()?, r.u8()?);
    let n_sections = r.u16()? as usize;
    if flags & !FLAG_NODATA != 0 {
        return Err(Error::corrupt(format!("unknown header flags {flags:#06x}")));
    }
    if rows < 2 || cols < 2 {
        return Err(Error::corrupt(format!("grid {rows}x{cols} is under 2x2")));
    }
    let cells = limits.check_cells(rows, cols)?;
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
        format: (0, version as u8),
        required: 0,
        method: if version == VERSION_FITTED {
            StoredMethod::Fitted
        } else {
            StoredMethod::Paper
        },
        layers: Layers::default(),
        rows,
        cols,
        r: rr,
        sample_type,
        nodata: (flags & FLAG_NODATA != 0).then_some(nodata),
        points,
    };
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
    let research = ResearchHeader {
        version,
        z_step,
        scheme,
    };
    Ok((header, research, sections))
}

/// Parses a research container into its parts (no solve).
pub(crate) fn read(bytes: &[u8], limits: &DecodeLimits) -> Result<Parts> {
    let (header, research, sections) = open(bytes, limits)?;
    let find = |tag: [u8; 4]| sections.iter().find(|(t, _)| *t == tag).map(|(_, p)| *p);
    let known: &[[u8; 4]] = match research.version {
        VERSION_FITTED => &[TAG_GEOREF, TAG_MASK, TAG_FITTED, TAG_CORRECTIONS],
        VERSION_GROUPED => &[
            TAG_GEOREF,
            TAG_MASK,
            TAG_TILES,
            TAG_TILE_GROUPS,
            TAG_CORRECTIONS,
        ],
        _ => &[TAG_GEOREF, TAG_MASK, TAG_POINTS],
    };
    for (tag, _) in &sections {
        if !known.contains(tag) {
            return Err(Error::corrupt(format!(
                "unknown section {}",
                String::from_utf8_lossy(tag)
            )));
        }
    }
    let georef = find(TAG_GEOREF)
        .map(georef::decode_georef)
        .transpose()?
        .unwrap_or_default();
    let cells = crate::codec::limits::grid_cells(header.rows, header.cols)?;
    // One piece, or paper tiles of at most 1024x1024 (`max_solve_cells` bounds an
    // untiled solve).
    limits.check_memory(header.rows, header.cols, cells.min(1 << 20))?;
    let mask = find(TAG_MASK)
        .map(|p| mask::decode_mask(p, cells))
        .transpose()?;
    let z_step = research.z_step;
    let (points, tiles) = if research.version == VERSION_GROUPED {
        let dir = find(TAG_TILES).ok_or_else(|| Error::corrupt("no TILE section"))?;
        let data = find(TAG_TILE_GROUPS).ok_or_else(|| Error::corrupt("no TGRP section"))?;
        let (layout, tiles) =
            decode_tile_groups(&header, (research.scheme, research.z_step), dir, data)?;
        let mut all: Vec<(usize, i64)> = tiles
            .iter()
            .flat_map(|t| t.cells().iter().copied().zip(t.quantised().iter().copied()))
            .collect();
        all.sort_unstable_by_key(|p| p.0);
        let (cells, values) = all.into_iter().unzip();
        (PointSet::new(cells, values, z_step)?, Some((layout, tiles)))
    } else if research.version == VERSION_FITTED {
        let data = find(TAG_FITTED).ok_or_else(|| Error::corrupt("no FITD section"))?;
        let points = fitted::decode_fitted(
            data,
            header.rows,
            header.cols,
            mask.as_deref(),
            header.points,
            z_step,
        )?;
        (points, None)
    } else {
        let data = find(TAG_POINTS).ok_or_else(|| Error::corrupt("no PNTS section"))?;
        let points = scheme::decode_points(
            data,
            header.points,
            header.rows,
            header.cols,
            research.scheme,
            z_step,
        )?;
        (points, None)
    };
    if let Some(m) = &mask {
        if points.cells().iter().any(|&c| m[c]) {
            return Err(Error::corrupt("a point lies on a void cell"));
        }
    }
    let corrections = find(TAG_CORRECTIONS)
        .map(|p| fitted::decode_corrections(p, header.rows, header.cols, mask.as_deref()))
        .transpose()?;
    Ok(Parts {
        corrections,
        sections: sections
            .iter()
            .map(|(t, p)| (String::from_utf8_lossy(t).into_owned(), p.len()))
            .collect(),
        header,
        research,
        georef,
        mask,
        points,
        tiles,
    })
}

/// What `odetlap info` shows of a research container beside the common fields.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct ResearchInfo {
    /// The research header's fields.
    pub header: ResearchHeader,
    /// Bytes the point positions and the point values would take compressed each on its
    /// own under the point scheme (the paper's "XY size" and "Z size"; the file holds them
    /// in one stream). `None` for fitted files, which do not use the schemes.
    pub point_split: Option<(usize, usize)>,
}

/// The research fields of `parts`, and the tiling and tile count of a tiled file.
pub(crate) fn info(parts: &Parts) -> (ResearchInfo, Option<(Tiling, usize)>) {
    let point_split = (parts.header.method == StoredMethod::Paper)
        .then(|| scheme::split_sizes(&parts.points, parts.header.cols, parts.research.scheme));
    let tiles = parts.tiles.as_ref().map(|(l, _)| (l.tiling(), l.count()));
    (
        ResearchInfo {
            header: parts.research,
            point_split,
        },
        tiles,
    )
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

/// Reads the header and the stored points of a research container (no solve): for
/// pictures of where the points are, or to rebuild with other tools.
pub fn decode_points(bytes: &[u8], limits: &DecodeLimits) -> Result<(Header, PointSet)> {
    let parts = read(bytes, limits)?;
    Ok((parts.header, parts.points))
}
