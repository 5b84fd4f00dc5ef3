//! The `.odtl` container (byte layout in `docs/format.md`).
//!
//! Format 1 ([`container`](crate::codec::container)): the magic, the format version and the features a decoder
//! must know, the header's fields, sections by id (`GEOZ` georeferencing, `MASK` void
//! mask, `TDIR` and `TDAT` the tiles, `CURV` the curvature limit, `META` metadata) and a
//! CRC32. The paper's method and the fitted method (research, not the format) write
//! their points in a research container of their own: another magic, the fixed 60-byte
//! header of their pre-release versions 1, 3 and 4.

pub(crate) mod bytes;
pub mod container;
pub(crate) mod corrections;
pub(crate) mod detail;
pub(crate) mod directory;
pub(crate) mod entropy;
pub(crate) mod fitted;
mod georef;
pub(crate) mod lattice;
mod mask;
mod metadata;
mod mixing;
mod point_tiles;
pub(crate) mod rate;
pub(crate) mod scheme;

#[cfg(test)]
pub(crate) use metadata::this_release as metadata_release;
pub use metadata::Metadata;
pub use scheme::PointScheme;

use crate::error::{Error, Result};
use crate::layout::{Layout, Tiling};
use crate::meta::{GeoTag, RasterMeta, SampleType};
use crate::points::PointSet;
use bytes::{Reader, Writer};
use container::Sections;
pub(crate) use fitted::Lattice;
pub(crate) use point_tiles::{decode_tile_groups, encode_tile_groups};

/// The first 8 bytes of every `.odtl` file.
pub const MAGIC: [u8; 8] = *b"\x89ODTL\r\n\x1a";
/// The first 8 bytes of a research container (the paper's and the fitted method's
/// points; not the `.odtl` format, which no other decoder reads).
pub const RESEARCH_MAGIC: [u8; 8] = *b"\x89ODTR\r\n\x1a";
/// Research container version of the paper's points, solved in one piece.
pub const VERSION: u16 = 1;
/// Research container version of fitted values on a lattice plus extra points, coded by
/// context-adaptive range coding, and an optional error-bounding correction layer.
pub const VERSION_FITTED: u16 = 3;
/// Research container version of the paper's points in tiles, grouped streams (`TGRP`).
pub const VERSION_GROUPED: u16 = 4;
/// Research container versions this release reads.
const READS: &str = "1, 3 and 4 (research containers)";
/// Format 1's curvature limit: a step code, finite and not negative.
const TAG_CURVATURE: [u8; 4] = *b"CURV";
/// Format 1's metadata ([`Metadata`]).
const TAG_METADATA: [u8; 4] = *b"META";

/// `file` (format 1) with `more` merged into its metadata (each field `more` holds
/// replaces the file's; tags are added).
///
/// # Errors
/// [`Error::Corrupt`] when `file` is not a format-1 file this release reads.
pub(crate) fn with_metadata(file: &[u8], more: &Metadata) -> Result<Vec<u8>> {
    let (header, sections) = open(file, &DecodeLimits::NONE)?;
    if header.format.0 != container::FORMAT_MAJOR {
        return Err(Error::corrupt("metadata goes on a format-1 file"));
    }
    let m = match sections.iter().find(|(t, _)| *t == TAG_METADATA) {
        Some((_, p)) => Metadata::decode(p)?,
        None => Metadata::default(),
    }
    .merged(more);
    let mut owned: Vec<([u8; 4], Vec<u8>)> = sections
        .iter()
        .filter(|(t, _)| *t != TAG_METADATA)
        .map(|(t, p)| (*t, p.to_vec()))
        .collect();
    owned.push((TAG_METADATA, m.encode()));
    container::write(&container::Fields::of(&header), &owned)
}

/// `file` (format 1) without its curvature limit: what the decoder gives without one.
#[cfg(test)]
pub(crate) fn without_curvature(file: &[u8]) -> Result<Vec<u8>> {
    let (mut header, sections) = open(file, &DecodeLimits::default())?;
    let kept: Vec<([u8; 4], Vec<u8>)> = sections
        .iter()
        .filter(|(t, _)| *t != TAG_CURVATURE)
        .map(|(t, p)| (*t, p.to_vec()))
        .collect();
    header.layers.curvature = false;
    container::write(&container::Fields::of(&header), &kept)
}

/// Size of the research container's fixed header in bytes.
const HEADER_LEN: usize = 60;
/// Research header flag: the raster has a nodata value.
const FLAG_NODATA: u16 = 1;

const TAG_GEOREF: [u8; 4] = *b"GEOR";
const TAG_GEOREF_COMPACT: [u8; 4] = *b"GEOZ";
const TAG_MASK: [u8; 4] = *b"MASK";
const TAG_POINTS: [u8; 4] = *b"PNTS";
const TAG_TILES: [u8; 4] = *b"TILE";
const TAG_TILE_GROUPS: [u8; 4] = *b"TGRP";
const TAG_FITTED: [u8; 4] = *b"FITD";
const TAG_CORRECTIONS: [u8; 4] = *b"CORR";
const TAG_TILE_DIR: [u8; 4] = *b"TDIR";
const TAG_TILE_DATA: [u8; 4] = *b"TDAT";

/// Limits the decoder enforces before it allocates anything sized by the file, so that a
/// small file cannot make it allocate gigabytes (a 5 KB file can claim a 9000x12000
/// grid of voids). A file past a limit is refused with [`Error::LimitExceeded`], whose
/// message names the field to raise; the defaults take any grid up to 8192x8192.
///
/// ```
/// use odetlap::DecodeLimits;
///
/// // A 20000x20000 DEM: raise the cell limit, and the memory limit with it.
/// let limits = DecodeLimits::default().with_max_cells(400_000_000);
/// assert_eq!(limits.max_cells, 400_000_000);
/// assert!(limits.max_memory >= DecodeLimits::memory_for(20_000, 20_000, 1024 * 1024));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeLimits {
    /// Largest grid, in cells, the decoder accepts. Default: 2^26 (67,108,864 cells,
    /// 512 MiB as float64: 8192x8192).
    pub max_cells: u64,
    /// Largest memory, in bytes, the decode may take by the decoder's own upper estimate
    /// ([`DecodeLimits::memory_for`]): checked once the tile directory is read, before the
    /// grid is allocated. Default: 2^31 (2 GiB).
    pub max_memory: u64,
    /// Largest grid, in cells, solved in one piece (an untiled file of the paper's
    /// method; tiled files solve tile by tile in bounded memory). One solve takes far
    /// more memory than its grid (the sparse factor holds about 90 values a cell at
    /// 160x160, more on larger grids), so a small file claiming a huge untiled grid is
    /// refused. Default: 2^22 (2048x2048); the encoder tiles grids over 512 cells a side
    /// unless told not to.
    pub max_solve_cells: u64,
}

impl DecodeLimits {
    /// No limits: for a file this process has just written from a grid it holds.
    pub const NONE: DecodeLimits = DecodeLimits {
        max_cells: u64::MAX,
        max_memory: u64::MAX,
        max_solve_cells: u64::MAX,
    };
    /// The defaults: 2^26 cells, 2 GiB, 2^22 cells solved in one piece.
    pub const DEFAULT: DecodeLimits = DecodeLimits {
        max_cells: 1 << 26,
        max_memory: 1 << 31,
        max_solve_cells: 1 << 22,
    };
    /// Bytes the decoder takes for a grid's own memory: the float64 grid it returns and
    /// the void mask (9 bytes a cell).
    const GRID_BYTES_PER_CELL: u64 = 9;
    /// Bytes a cell of one tile being decoded takes at most beyond the grid: the
    /// lattice's surface, the detail layer's coefficients and wavelet strips, the
    /// correction offsets (a 400x400 tile's decode measured 7.3 MB, 46 bytes a cell).
    const TILE_BYTES_PER_CELL: u64 = 64;

    /// These limits with `max_cells` cells, and `max_memory` raised (never lowered) to
    /// what a grid of that many cells takes ([`Self::memory_for`] with tiles of 2^20
    /// cells).
    pub fn with_max_cells(mut self, max_cells: u64) -> Self {
        self.max_cells = max_cells;
        let side = (max_cells as f64).sqrt().ceil() as u64;
        self.max_memory = self.max_memory.max(Self::memory_for(side, side, 1 << 20));
        self
    }

    /// The decoder's upper estimate of the memory a decode takes, in bytes: 9 bytes a
    /// cell of a `rows` x `cols` grid and 64 bytes a cell of its largest tile
    /// (`tile_cells`), for each of the two tiles a core decodes at once on a machine of
    /// one core (saturating: never wraps).
    pub fn memory_for(rows: u64, cols: u64, tile_cells: u64) -> u64 {
        rows.saturating_mul(cols)
            .saturating_mul(Self::GRID_BYTES_PER_CELL)
            .saturating_add(tile_cells.saturating_mul(2 * Self::TILE_BYTES_PER_CELL))
    }

    /// Refuses a `rows` x `cols` grid of more than `max_cells` cells.
    pub(crate) fn check_cells(&self, rows: usize, cols: usize) -> Result<u64> {
        let cells = (rows as u64).saturating_mul(cols as u64);
        if cells > self.max_cells {
            return Err(Error::LimitExceeded(format!(
                "the file claims a {rows}x{cols} grid of {cells} cells, over the decoder's \
                 limit of {} cells (raise DecodeLimits::max_cells to decode it)",
                self.max_cells
            )));
        }
        Ok(cells)
    }

    /// Refuses a decode of a `rows` x `cols` grid whose largest tile has `tile_cells`
    /// cells when [`Self::memory_for`] is over `max_memory`.
    pub(crate) fn check_memory(&self, rows: usize, cols: usize, tile_cells: usize) -> Result<()> {
        let need = Self::memory_for(rows as u64, cols as u64, tile_cells as u64);
        if need > self.max_memory {
            return Err(Error::LimitExceeded(format!(
                "decoding the {rows}x{cols} grid takes up to {need} bytes, over the decoder's \
                 limit of {} bytes (raise DecodeLimits::max_memory to decode it)",
                self.max_memory
            )));
        }
        Ok(())
    }
}

impl Default for DecodeLimits {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What a file holds, from its header.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// The format version, `(major, minor)`: `(1, 0)` for a file of this release's
    /// format; `(0, v)` for a research container of version `v` (the paper's and the
    /// fitted method's points).
    pub format: (u8, u8),
    /// The features the file needs a decoder to know (bits; none are defined in 1.0).
    pub required: u64,
    /// The method that wrote it.
    pub method: StoredMethod,
    /// The layers its tiles hold.
    pub layers: Layers,
    /// A research container's version (1, 3 or 4); 0 for a format-1 file.
    pub version: u16,
    /// Grid rows.
    pub rows: usize,
    /// Grid columns.
    pub cols: usize,
    /// Smoothness weight R the decoder solves with.
    pub r: f64,
    /// Quantisation step of the stored elevations (research containers; 1 otherwise).
    pub z_step: f64,
    /// Sample type of the original raster.
    pub sample_type: SampleType,
    /// Nodata value of the original raster.
    pub nodata: Option<f64>,
    /// Number of stored points (research containers; lattice nodes are counted by
    /// [`FileInfo::nodes`]).
    pub points: usize,
    /// Point-coding scheme (research containers).
    pub scheme: PointScheme,
}

/// The method a file was written by.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoredMethod {
    /// The lattice method (format 1).
    Lattice,
    /// The paper's points (a research container).
    Paper,
    /// The fitted method (a research container).
    Fitted,
}

impl StoredMethod {
    /// Its name: `lattice`, `paper` or `fitted`.
    pub fn name(self) -> &'static str {
        match self {
            StoredMethod::Lattice => "lattice",
            StoredMethod::Paper => "paper",
            StoredMethod::Fitted => "fitted",
        }
    }
}

/// The layers a format-1 file's tiles hold beside their lattices, as its header says.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Layers {
    /// Some tile has a detail layer (wavelet coefficients of what the lattice misses).
    pub detail: bool,
    /// Some tile has a correction layer (a multiple of a step per cell: the bound).
    pub correction: bool,
    /// Some correction layer predicts its offsets from its decoded neighbours'.
    pub predicted: bool,
    /// The file has a curvature limit the decoder applies to each tile.
    pub curvature: bool,
}

impl Layers {
    /// The names of the layers it holds: `detail`, `correction`, `predicted`,
    /// `curvature`, in that order.
    pub fn names(&self) -> Vec<&'static str> {
        [
            (self.detail, "detail"),
            (self.correction, "correction"),
            (self.predicted, "predicted"),
            (self.curvature, "curvature"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
    }
}

/// What `odetlap info` shows: the header and the size of every part.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The header.
    pub header: Header,
    /// Each section's tag and payload size in bytes, in file order.
    pub sections: Vec<(String, usize)>,
    /// Number of georeferencing tags.
    pub georef_tags: usize,
    /// Bytes the point positions and the point values would take compressed each on its
    /// own under the point scheme (the paper's "XY size" and "Z size"; the file holds them
    /// in one stream). `None` for lattice and fitted files, which do not use the schemes.
    pub point_split: Option<(usize, usize)>,
    /// Total file size in bytes.
    pub total_bytes: usize,
    /// For a tiled file: the tiling and the number of tiles.
    pub tiles: Option<(Tiling, usize)>,
    /// For a lattice file, per tile holding a lattice, in row-major order: cells between
    /// lattice rows and columns, and the quantisation step of the node values (empty for
    /// other versions).
    pub lattice: Vec<(usize, usize, f64)>,
    /// Lattice nodes over all tiles (format 1).
    pub nodes: usize,
    /// Its metadata: the encoder, what it was asked to meet and the errors it measured,
    /// the caller's tags.
    pub metadata: Metadata,
}

/// A decoded file before the solve.
pub(crate) struct Parts {
    pub header: Header,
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
    /// For a format-1 file: its tiles.
    pub lattice: Option<directory::LatticeParts>,
    /// A format-1 file's metadata.
    pub metadata: Metadata,
    /// A format-1 file's curvature limit, if it has one.
    pub curvature: Option<f64>,
}

/// What a file stores: one point set, or one per tile.
pub(crate) enum Content<'a> {
    Whole(&'a PointSet),
    /// Version 4: tiles of points, grouped streams.
    Tiled(&'a Layout, &'a [PointSet]),
    /// Version 3: a lattice and its points, and optionally a correction step with one
    /// multiple per cell.
    Fitted(&'a Lattice, &'a PointSet, Option<(f64, &'a [i64])>),
    /// Version 8: one tile holding a lattice, optionally a detail layer's payload,
    /// optionally a correction step with one multiple per cell, and optionally the
    /// curvature limit the decoder applies.
    Lattice(
        &'a lattice::LatticeValues,
        Option<&'a [u8]>,
        Option<(f64, &'a [i64], corrections::Model)>,
        Option<f64>,
    ),
    /// Version 8: an even grid of tiles, each a lattice with or without its own
    /// correction layer, and optionally the curvature limit the decoder applies to each.
    LatticeTiles(&'a Layout, &'a [directory::TilePayload], Option<f64>),
}

/// Writes a file: a format-1 file for the lattice method's content, a research
/// container (version 1, 3 or 4) for the paper's and the fitted method's points.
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
    let lattice = matches!(content, Content::Lattice(..) | Content::LatticeTiles(..));
    if lattice {
        return write_lattice((rows, cols), r, meta, mask, content);
    }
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
        Content::Lattice(..) | Content::LatticeTiles(..) => unreachable!("written above"),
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

/// Writes the lattice method's `content` as a format-1 file: `GEOZ`, `MASK`, `TDIR`,
/// `TDAT`, `CURV` and `META` (the encoder's release) in that order.
fn write_lattice(
    (rows, cols): (usize, usize),
    r: f64,
    meta: &RasterMeta,
    mask: Option<&[bool]>,
    content: Content<'_>,
) -> Result<Vec<u8>> {
    let mut sections: Vec<([u8; 4], Vec<u8>)> = Vec::new();
    if !meta.georef.is_empty() {
        sections.push((TAG_GEOREF_COMPACT, georef::encode_keyed(&meta.georef)));
    }
    if let Some(m) = mask {
        sections.push((TAG_MASK, mask::encode_contexts(m, cols)));
    }
    let (layout, tiles, limit) = match content {
        Content::Lattice(values, detail, corrections, limit) => {
            let payload = directory::tile_payload(values, detail, corrections, cols, mask);
            (None, vec![payload], limit)
        }
        Content::LatticeTiles(layout, tiles, limit) => (Some(layout), tiles.to_vec(), limit),
        _ => unreachable!("lattice content"),
    };
    // Each tile's correction model, read from its payload once.
    let models: Vec<Option<u8>> = tiles
        .iter()
        .map(|t| directory::payload_layer_model(t.kind, &t.bytes))
        .collect();
    let layers = Layers {
        detail: tiles.iter().any(|t| t.kind == directory::PAYLOAD_DETAILED),
        correction: models.iter().any(Option::is_some),
        predicted: models.iter().flatten().any(|&c| c > 3),
        curvature: limit.is_some(),
    };
    let (dir, data) = directory::encode(layout, &tiles);
    sections.push((TAG_TILE_DIR, dir));
    sections.push((TAG_TILE_DATA, data));
    if let Some(limit) = limit {
        if !(limit.is_finite() && limit >= 0.0) {
            return Err(Error::config(format!("curvature limit {limit}")));
        }
        let mut w = Writer::default();
        w.step(limit);
        sections.push((TAG_CURVATURE, w.buf));
    }
    let m = Metadata {
        encoder: Some(metadata::this_release()),
        ..Metadata::default()
    };
    sections.push((TAG_METADATA, m.encode()));
    let fields = container::Fields {
        rows,
        cols,
        sample: meta.sample_type,
        nodata: meta.nodata,
        layers,
        r,
    };
    container::write(&fields, &sections)
}

/// Checks the magic and opens the container it names: a format-1 file or a research
/// container.
fn open<'a>(bytes: &'a [u8], limits: &DecodeLimits) -> Result<(Header, Sections<'a>)> {
    if bytes.len() < MAGIC.len() || (bytes[..8] != MAGIC && bytes[..8] != RESEARCH_MAGIC) {
        if !bytes.is_empty()
            && bytes.len() < MAGIC.len()
            && (MAGIC.starts_with(bytes) || RESEARCH_MAGIC.starts_with(bytes))
        {
            return Err(Error::Truncated(format!("only {} bytes", bytes.len())));
        }
        return Err(Error::BadMagic);
    }
    if bytes[..8] == MAGIC {
        container::open(bytes, limits)
    } else {
        open_research(bytes, limits)
    }
}

/// Opens a research container: version, length and checksum, then the fixed header and
/// the section table.
fn open_research<'a>(bytes: &'a [u8], limits: &DecodeLimits) -> Result<(Header, Sections<'a>)> {
    let mut r = Reader::new(&bytes[MAGIC.len()..], "header");
    let version = r.u16()?;
    if ![VERSION, VERSION_FITTED, VERSION_GROUPED].contains(&version) {
        return Err(Error::UnsupportedVersion {
            found: format!("0.{version} (research)"),
            supported: READS,
        });
    }
    let (flags, stated) = (r.u16()?, r.u64()?);
    let body = container::checked_body(bytes, stated, HEADER_LEN)?;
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
    let (mut header, sections) = open(bytes, limits)?;
    let find = |tag: [u8; 4]| sections.iter().find(|(t, _)| *t == tag).map(|(_, p)| *p);
    let lattice_file = header.format.0 == container::FORMAT_MAJOR;
    let known: &[[u8; 4]] = match header.version {
        _ if lattice_file => &container::SECTION_TAGS,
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
    let georef = match (find(TAG_GEOREF), find(TAG_GEOREF_COMPACT)) {
        (Some(p), None) => georef::decode_georef(p)?,
        (None, Some(p)) => georef::decode_keyed(p)?,
        (None, None) => Vec::new(),
        (Some(_), Some(_)) => unreachable!("no container holds both"),
    };
    // The grid's cells fit in memory's address range (`open` checked them against the
    // limits, which may be none).
    let cells = header.rows.checked_mul(header.cols).ok_or_else(|| {
        Error::LimitExceeded(format!(
            "a {}x{} grid does not fit in this machine's memory",
            header.rows, header.cols
        ))
    })?;
    // A tiled lattice's largest tile is known from its directory; anything else is one
    // piece, or paper tiles of at most 1024x1024 (`max_solve_cells` bounds an untiled
    // solve).
    let largest_tile = match find(TAG_TILE_DIR).map(directory::tile_size).transpose()? {
        Some(Some(side)) => side.saturating_mul(side).min(cells),
        Some(None) => cells,
        None => cells.min(1 << 20),
    };
    limits.check_memory(header.rows, header.cols, largest_tile)?;
    let mask = match find(TAG_MASK) {
        Some(p) if lattice_file => Some(mask::decode_contexts(p, header.rows, header.cols)?),
        Some(p) => Some(mask::decode_mask(p, cells)?),
        None => None,
    };
    let mut lattice = None;
    let (points, tiles) = if lattice_file {
        let dir = find(TAG_TILE_DIR).ok_or_else(|| Error::corrupt("no TDIR section"))?;
        let data = find(TAG_TILE_DATA).ok_or_else(|| Error::corrupt("no TDAT section"))?;
        let parts = directory::decode(&header, dir, data)?;
        let held = Layers {
            detail: parts.tiles.iter().any(|t| t.detail.is_some()),
            correction: parts.tiles.iter().any(|t| t.corrections.is_some()),
            predicted: parts.tiles.iter().any(directory::LatticeTile::predicted),
            curvature: find(TAG_CURVATURE).is_some(),
        };
        if held != header.layers {
            return Err(Error::corrupt(format!(
                "the header's layers ({:?}) are not the tiles' ({held:?})",
                header.layers
            )));
        }
        // The nodes inside the raster, as points (for pictures and `decode_points`).
        let mut all: Vec<(usize, i64)> = Vec::new();
        for t in &parts.tiles {
            let Some(v) = &t.values else { continue };
            let s = v.shape;
            for i in 0..s.mr {
                for j in 0..s.mc {
                    let (r, c) = s.node_cell(i, j);
                    if r < t.rect.rows() && c < t.rect.cols() {
                        all.push((
                            (t.rect.r0 + r) * header.cols + t.rect.c0 + c,
                            v.values[i * s.mc + j],
                        ));
                    }
                }
            }
        }
        all.sort_unstable_by_key(|p| p.0);
        // One value step for the point set: the first lattice's (the tiles may differ).
        let step = parts
            .tiles
            .iter()
            .find_map(|t| t.values.as_ref().map(|v| v.step))
            .unwrap_or(1.0);
        let (cells, quantised) = all.into_iter().unzip();
        let points = PointSet::new(cells, quantised, step)?;
        header.points = parts.tiles.iter().map(directory::LatticeTile::nodes).sum();
        lattice = Some(parts);
        (points, None)
    } else if header.version == VERSION_GROUPED {
        let dir = find(TAG_TILES).ok_or_else(|| Error::corrupt("no TILE section"))?;
        let data = find(TAG_TILE_GROUPS).ok_or_else(|| Error::corrupt("no TGRP section"))?;
        let (layout, tiles) = decode_tile_groups(&header, dir, data)?;
        let mut all: Vec<(usize, i64)> = tiles
            .iter()
            .flat_map(|t| t.cells().iter().copied().zip(t.quantised().iter().copied()))
            .collect();
        all.sort_unstable_by_key(|p| p.0);
        let (cells, values) = all.into_iter().unzip();
        (
            PointSet::new(cells, values, header.z_step)?,
            Some((layout, tiles)),
        )
    } else if header.version == VERSION_FITTED {
        let data = find(TAG_FITTED).ok_or_else(|| Error::corrupt("no FITD section"))?;
        let points = fitted::decode_fitted(
            data,
            header.rows,
            header.cols,
            mask.as_deref(),
            header.points,
            header.z_step,
        )?;
        (points, None)
    } else {
        let data = find(TAG_POINTS).ok_or_else(|| Error::corrupt("no PNTS section"))?;
        let points = scheme::decode_points(
            data,
            header.points,
            header.rows,
            header.cols,
            header.scheme,
            header.z_step,
        )?;
        (points, None)
    };
    // (Version-5 lattices hold a node in every block, voids or not.)
    if let (Some(m), None) = (&mask, &lattice) {
        if points.cells().iter().any(|&c| m[c]) {
            return Err(Error::corrupt("a point lies on a void cell"));
        }
    }
    let corrections = match (find(TAG_CORRECTIONS), &lattice) {
        // Version 5: each tile holds its layer.
        (_, Some(_)) => None,
        (Some(p), None) => Some(fitted::decode_corrections(
            p,
            header.rows,
            header.cols,
            mask.as_deref(),
        )?),
        (None, _) => None,
    };
    let metadata = find(TAG_METADATA)
        .map(Metadata::decode)
        .transpose()?
        .unwrap_or_default();
    let curvature = find(TAG_CURVATURE)
        .map(|p| {
            let mut r = Reader::new(p, "curvature limit");
            let limit = r.step()?;
            if r.remaining() != 0 || !(limit.is_finite() && limit >= 0.0) {
                return Err(Error::corrupt(format!("curvature limit {limit}")));
            }
            Ok(limit)
        })
        .transpose()?;
    Ok(Parts {
        lattice,
        metadata,
        curvature,
        corrections,
        sections: sections
            .iter()
            .map(|(t, p)| (String::from_utf8_lossy(t).into_owned(), p.len()))
            .collect(),
        header,
        georef,
        mask,
        points,
        tiles,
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

/// Reads the header of a file alone (magic, version, length, checksum and the header's
/// fields checked against `limits`), without decoding a section: what a caller that
/// knows the grid to expect (a zarr chunk's shape and type) checks before decoding.
///
/// # Errors
/// As [`crate::decompress_with`] for the header.
pub fn read_header(bytes: &[u8], limits: &DecodeLimits) -> Result<Header> {
    Ok(open(bytes, limits)?.0)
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
        point_split: (parts.header.method == StoredMethod::Paper)
            .then(|| scheme::split_sizes(&parts.points, parts.header.cols, parts.header.scheme)),
        georef_tags: parts.georef.len(),
        total_bytes: bytes.len(),
        tiles: parts
            .tiles
            .as_ref()
            .map(|(l, _)| l)
            .or(parts.lattice.as_ref().and_then(|l| l.layout.as_ref()))
            .map(|l| (l.tiling(), l.count())),
        lattice: parts.lattice.as_ref().map_or(Vec::new(), |l| {
            l.tiles
                .iter()
                .filter_map(|t| t.values.as_ref())
                .map(|v| (v.shape.sr, v.shape.sc, v.step))
                .collect()
        }),
        nodes: parts.lattice.as_ref().map_or(0, |l| {
            l.tiles.iter().map(directory::LatticeTile::nodes).sum()
        }),
        metadata: parts.metadata,
        header: parts.header,
        sections: parts.sections,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lattice file of a small grid with voids, as the encoder writes it.
    fn small_lattice_file() -> Vec<u8> {
        let grid = crate::Grid::from_fn(60, 70, |r, c| {
            if (r * 7 + c) % 31 == 0 {
                f64::NAN
            } else {
                (200.0 + 30.0 * (r as f64 / 9.0).sin() * (c as f64 / 11.0).cos()).round()
            }
        });
        let config = crate::Config::new(crate::Target::MaxError(2.0))
            .unwrap()
            .with_sample_type(SampleType::I16)
            .unwrap()
            .with_nodata(Some(-32768.0))
            .unwrap();
        crate::compress(&grid, &config).unwrap()
    }

    /// `file` with its header claiming a `rows` x `cols` grid, checksum made anew.
    fn claiming(file: &[u8], rows: usize, cols: usize) -> Vec<u8> {
        let (header, sections) = open(file, &DecodeLimits::NONE).unwrap();
        let owned: Vec<([u8; 4], Vec<u8>)> =
            sections.iter().map(|(t, p)| (*t, p.to_vec())).collect();
        let mut fields = container::Fields::of(&header);
        fields.rows = rows;
        fields.cols = cols;
        container::write(&fields, &owned).unwrap()
    }

    #[test]
    fn a_small_file_claiming_a_huge_grid_is_refused_before_anything_is_allocated() {
        let file = small_lattice_file();
        // 9000x12000 (1.08e8 cells) in a file of a few KB: refused by the header alone.
        let forged = claiming(&file, 9000, 12000);
        assert!(forged.len() < 20_000, "{}", forged.len());
        let err = read(&forged, &DecodeLimits::default()).err().unwrap();
        assert!(
            matches!(&err, Error::LimitExceeded(m) if m.contains("9000x12000") && m.contains("max_cells")),
            "{err}"
        );
        assert!(matches!(
            read_header(&forged, &DecodeLimits::default()),
            Err(Error::LimitExceeded(_))
        ));
        // Raised, the limits let the header through: the sections then disagree with it.
        // (The forged file is one tile: a tile of 1.08e8 cells is past the memory
        // limit too, which is raised with it here.)
        let raised = DecodeLimits::default().with_max_cells(200_000_000);
        let err = read(&forged, &raised).err().unwrap();
        assert!(
            matches!(&err, Error::LimitExceeded(m) if m.contains("max_memory")),
            "{err}"
        );
        let raised = DecodeLimits {
            max_memory: u64::MAX,
            ..raised
        };
        let err = read(&forged, &raised).err().unwrap();
        assert!(matches!(err, Error::Corrupt(_)), "{err}");
        assert_eq!(read_header(&forged, &raised).unwrap().rows, 9000);
        // The default takes 8192x8192, and no more.
        assert!(DecodeLimits::default().check_cells(8192, 8192).is_ok());
        assert!(DecodeLimits::default().check_cells(8192, 8193).is_err());
        // Lowered, it refuses the file itself.
        let low = DecodeLimits::default().with_max_cells(60 * 70 - 1);
        assert!(matches!(
            crate::decompress_with(&file, &low),
            Err(Error::LimitExceeded(_))
        ));
        let exact = DecodeLimits::default().with_max_cells(60 * 70);
        assert!(crate::decompress_with(&file, &exact).is_ok());
    }

    #[test]
    fn the_memory_limit_refuses_a_decode_past_it() {
        let file = small_lattice_file();
        let need = DecodeLimits::memory_for(60, 70, 60 * 70);
        let at = DecodeLimits {
            max_memory: need,
            ..DecodeLimits::default()
        };
        assert!(crate::decompress_with(&file, &at).is_ok());
        let under = DecodeLimits {
            max_memory: need - 1,
            ..DecodeLimits::default()
        };
        let err = crate::decompress_with(&file, &under).err().unwrap();
        assert!(
            matches!(&err, Error::LimitExceeded(m) if m.contains("max_memory")),
            "{err}"
        );
        // Raising the cells raises the memory with them, never lowers it.
        let big = DecodeLimits::default().with_max_cells(1 << 30);
        assert!(big.max_memory >= DecodeLimits::memory_for(1 << 15, 1 << 15, 1 << 20));
        assert_eq!(
            DecodeLimits::default().with_max_cells(4).max_memory,
            DecodeLimits::default().max_memory
        );
        assert_eq!(DecodeLimits::memory_for(u64::MAX, 3, 5), u64::MAX);
    }

    /// `file` written again with `f` applied to its header's fields and sections.
    fn rewritten(
        file: &[u8],
        f: impl FnOnce(&mut container::Fields, &mut Vec<([u8; 4], Vec<u8>)>),
    ) -> Vec<u8> {
        let (header, sections) = open(file, &DecodeLimits::NONE).unwrap();
        let mut owned: Vec<([u8; 4], Vec<u8>)> =
            sections.iter().map(|(t, p)| (*t, p.to_vec())).collect();
        let mut fields = container::Fields::of(&header);
        f(&mut fields, &mut owned);
        container::write(&fields, &owned).unwrap()
    }

    #[test]
    fn the_header_says_which_layers_the_tiles_hold_and_is_held_to_it() {
        let config = |e: f64| {
            crate::CompressConfig::paper()
                .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
                .unwrap()
                .with_max_error(e)
                .unwrap()
        };
        let meta = RasterMeta::new(crate::SampleType::I16);
        // A rough grid its neighbours predict: within 5 the predicted layer is smallest.
        let rough = crate::synthetic::rough_terrain(40, 44, 80.0, 99);
        let file = crate::compress_with(&rough, &meta, &config(5.0), &mut |_| {})
            .unwrap()
            .bytes;
        let parts = read(&file, &DecodeLimits::default()).unwrap();
        assert_eq!(parts.header.format, (1, 0));
        assert!(parts.header.layers.correction && parts.header.layers.predicted);
        let d = crate::decompress_with(&file, &DecodeLimits::default()).unwrap();
        let written = crate::represent(&d.grid, crate::SampleType::I16);
        assert!(crate::compare(&rough, &written).max_abs <= 5.0);
        // A header that says otherwise than the tiles is refused.
        for flip in 0..4 {
            let bad = rewritten(&file, |f, _| match flip {
                0 => f.layers.predicted = false,
                1 => f.layers.detail = !f.layers.detail,
                2 => f.layers.curvature = !f.layers.curvature,
                _ => {
                    f.layers.correction = false;
                    f.layers.predicted = false;
                }
            });
            let err = read(&bad, &DecodeLimits::default()).err();
            assert!(
                matches!(&err, Some(Error::Corrupt(m)) if m.contains("layers")),
                "{flip}: {err:?}"
            );
        }
        // A smooth grid's layer, if any, does not predict.
        let smooth = crate::Grid::from_fn(40, 44, |r, c| (3.0 * r as f64 + 2.0 * c as f64).round());
        let file = crate::compress_with(&smooth, &meta, &config(5.0), &mut |_| {})
            .unwrap()
            .bytes;
        assert!(
            !read(&file, &DecodeLimits::default())
                .unwrap()
                .header
                .layers
                .predicted
        );
    }

    #[test]
    fn later_versions_unknown_features_and_sections_are_refused_and_ancillary_ones_skipped() {
        let grid = crate::Grid::from_fn(12, 14, |r, c| ((r * 7 + c * c) % 23) as f64);
        let file = crate::compress(
            &grid,
            &crate::Config::new(crate::Target::MaxError(2.0)).unwrap(),
        )
        .unwrap();
        let with_crc = |mut b: Vec<u8>| {
            let n = b.len() - 4;
            let crc = crc32fast::hash(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
            b
        };
        // Format 1.1 and 2.0: a newer release's, named.
        for (at, v, found) in [(9, 1, "1.1"), (8, 2, "2.0")] {
            let mut b = file.clone();
            b[at] = v;
            let err = read(&with_crc(b), &DecodeLimits::default()).err().unwrap();
            assert!(
                matches!(&err, Error::UnsupportedVersion { found: f, .. } if f == found),
                "{err}"
            );
            assert!(err.to_string().contains("newer release"), "{err}");
        }
        // A required feature this release does not know (the byte after the version).
        let mut b = file.clone();
        assert_eq!(b[10], 0);
        b[10] = 4;
        assert!(matches!(
            read(&with_crc(b), &DecodeLimits::default()),
            Err(Error::UnsupportedFeatures(4))
        ));
        // An unknown section: id 7 is corrupt, id 200 (ancillary) skipped.
        let at_id = |id: u8| {
            // The file's sections but its metadata, then a metadata section last (id 6,
            // length 3, an effort of 0, before the checksum), its id byte made `id`.
            let b = rewritten(&file, |_, owned| {
                owned.retain(|(t, _)| *t != TAG_METADATA);
                owned.push((TAG_METADATA, vec![2, 1, 0]));
            });
            let last = b.len() - 9;
            assert_eq!(b[last..last + 5], [6, 3, 2, 1, 0]);
            let mut b = b;
            b[last] = id;
            with_crc(b)
        };
        let err = read(&at_id(7), &DecodeLimits::default()).err();
        assert!(
            matches!(&err, Some(Error::Corrupt(m)) if m.contains("section id 7")),
            "{err:?}"
        );
        assert!(read(&at_id(200), &DecodeLimits::default()).is_ok());
    }

    #[test]
    fn a_file_holds_its_curvature_limit_exactly_in_bytes_that_ignore_magnitude() {
        // A float grid (its largest curvature of many bits) at two magnitudes, and an
        // integer one (of quarters).
        let mut sizes = Vec::new();
        for (scale, st) in [
            (1.0, crate::SampleType::F64),
            (2f64.powi(70), crate::SampleType::F64),
            (1.0, crate::SampleType::I16),
        ] {
            let grid = crate::Grid::from_fn(40, 44, |r, c| {
                let v = ((r * 7 + c * c) % 23) as f64;
                let v = if st.is_integer() {
                    v
                } else {
                    v + (r as f64 * 0.37).sin()
                };
                v * scale
            });
            let config = crate::CompressConfig::paper()
                .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
                .unwrap()
                .with_bytes(600)
                .unwrap();
            let meta = RasterMeta::new(st);
            let file = crate::compress_with(&grid, &meta, &config, &mut |_| {})
                .unwrap()
                .bytes;
            let parts = read(&file, &DecodeLimits::default()).unwrap();
            assert_eq!(parts.header.format, (1, 0));
            let largest = crate::terrain::largest_curvature(&grid);
            assert_eq!(parts.curvature.map(f64::to_bits), Some(largest.to_bits()));
            let (_, sections) = open(&file, &DecodeLimits::default()).unwrap();
            let curv = sections.iter().find(|(t, _)| *t == TAG_CURVATURE).unwrap();
            sizes.push(curv.1.len());
        }
        // The same bytes at both magnitudes; an integer grid's quarters in a few.
        assert_eq!(sizes[0], sizes[1]);
        assert!(sizes[2] <= 3, "{sizes:?}");
    }

    #[test]
    fn a_curvature_limit_is_checked() {
        let grid = crate::Grid::from_fn(12, 14, |r, c| ((r * 7 + c * c) % 23) as f64);
        let config = crate::CompressConfig::paper()
            .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
            .unwrap()
            .with_max_error(2.0)
            .unwrap();
        let meta = RasterMeta::new(crate::SampleType::I16);
        let file = crate::compress_with(&grid, &meta, &config, &mut |_| {})
            .unwrap()
            .bytes;
        let parts = read(&file, &DecodeLimits::default()).unwrap();
        assert!(parts.header.layers.curvature);
        assert_eq!(
            parts.curvature,
            Some(crate::terrain::largest_curvature(&grid))
        );
        // The same sections with other limits.
        let (header, sections) = open(&file, &DecodeLimits::default()).unwrap();
        let fields = container::Fields::of(&header);
        let with_limit = |payload: Vec<u8>| {
            let owned: Vec<([u8; 4], Vec<u8>)> = sections
                .iter()
                .map(|(t, p)| {
                    (
                        *t,
                        if *t == TAG_CURVATURE {
                            payload.clone()
                        } else {
                            p.to_vec()
                        },
                    )
                })
                .collect();
            container::write(&fields, &owned).unwrap()
        };
        let number = |v: f64| {
            let mut w = Writer::default();
            w.step(v);
            w.buf
        };
        for bad in [-0.5, f64::NAN, f64::INFINITY] {
            let err = read(&with_limit(number(bad)), &DecodeLimits::default()).err();
            assert!(matches!(err, Some(Error::Corrupt(_))), "{bad}: {err:?}");
        }
        let trailing = [number(1.0), vec![0]].concat();
        assert!(read(&with_limit(trailing), &DecodeLimits::default()).is_err());
        let fine = read(&with_limit(number(0.25)), &DecodeLimits::default()).unwrap();
        assert_eq!(fine.curvature, Some(0.25));
        // A limit the writer cannot hold is refused, not written.
        assert!(write(
            (32, 32),
            0.01,
            &meta,
            None,
            Content::LatticeTiles(
                &crate::layout::Layout::new(32, 32, crate::layout::Tiling::new(16, 0).unwrap())
                    .unwrap(),
                &[],
                Some(-1.0)
            ),
            PointScheme::default(),
            1.0
        )
        .is_err());
    }
}
