//! The `.odtl` container, format versions 1 to 6 (byte layout in `docs/format.md`).
//!
//! Versions 1 to 5: a fixed 60-byte header, a list of tagged sections (`GEOR`
//! georeferencing, `MASK` void mask, `PNTS` the point set, ...) and a CRC32 of everything
//! before it. Version 6 holds the same fields and version 5's sections with
//! variable-length integers (`compact_container`). New versions add sections or header
//! fields; the reader dispatches on the version so every older file keeps decoding.

pub(crate) mod bytes;
pub(crate) mod corrections;
pub(crate) mod detail;
pub(crate) mod directory;
pub(crate) mod entropy;
pub(crate) mod fitted;
mod georef;
pub(crate) mod lattice;
mod mask;
mod mixing;
mod point_tiles;
pub(crate) mod rate;
pub(crate) mod scheme;

pub use scheme::PointScheme;

use crate::error::{Error, Result};
use crate::layout::{Layout, Tiling};
use crate::meta::{GeoTag, RasterMeta, SampleType};
use crate::points::PointSet;
use bytes::{Reader, Writer};
pub(crate) use fitted::Lattice;
#[cfg(test)]
pub(crate) use point_tiles::encode_tiles;
pub(crate) use point_tiles::{decode_tile_groups, decode_tiles, encode_tile_groups};

/// The first 8 bytes of every `.odtl` file.
pub const MAGIC: [u8; 8] = *b"\x89ODTL\r\n\x1a";
/// The format version this release writes for grids solved in one piece.
pub const VERSION: u16 = 1;
/// Format version of tiled grids with one point stream a tile (written before version 4;
/// still read).
pub const VERSION_TILED: u16 = 2;
/// Format version of files with fitted values on a lattice plus extra points, coded by
/// context-adaptive range coding, and an optional error-bounding correction layer (and,
/// before version 4, of tiled files with a correction layer).
pub const VERSION_FITTED: u16 = 3;
/// Format version this release writes for tiled grids: as versions 2 and 3, with the
/// tiles' point streams grouped (several tiles to one compressed stream, `TGRP`).
pub const VERSION_GROUPED: u16 = 4;
/// Format version of files whose grid is held by tiles with typed payloads (a tile
/// directory `TDIR` and the payloads `TDAT`, see `docs/format.md`): block-centred lattices
/// of fitted values, each with an optional correction layer.
pub const VERSION_TILES: u16 = 5;
/// Format version of lattice tiles in a compact container: version 5's sections, the
/// header's fields and the section lengths as variable-length integers, the
/// georeferencing as `GEOZ` (about 100 bytes less than version 5 on a georeferenced file).
pub const VERSION_COMPACT: u16 = 6;
/// Format version of lattice tiles until 2026-12 (version 8 adds a section): version 6 with each section's
/// tag one byte, no unused header fields, version-7 numbers (decimals and ratios in a few
/// bytes) and the georeferencing's keys coded by their structure (`docs/format.md`).
pub const VERSION_LEAN: u16 = 7;
/// Format version this release writes for lattice tiles: version 7 with an optional
/// curvature limit (`CURV`), which the decoder applies to each tile as written (no cell
/// curved past it: `docs/format.md`, *Version 8*).
pub const VERSION_CURVED: u16 = 8;
/// Format version this release writes for lattice tiles whose correction layers predict
/// each cell's offset from its decoded neighbours' (context models 4 and 5 of `CORR`
/// payloads, `docs/format.md`, *Version 9*): version 8 otherwise. Files without such a
/// layer stay version 8, which earlier releases read.
pub const VERSION_PREDICTED: u16 = 9;
/// Format version this release writes for lattice tiles with a detail layer: version 9
/// with the detail layer's payload kind 5, the run coder (`docs/format.md`, *Version
/// 10*). Files without a detail layer stay version 8 or 9.
pub const VERSION_RUNS: u16 = 10;
/// Format version this release writes for lattice tiles with a detail layer: version 10
/// with the detail layer's payload kind 6, the run coder from trained starting states
/// (`docs/format.md`, *Version 11*). Files without a detail layer stay version 8 or 9.
pub const VERSION_PRIMED: u16 = 11;
/// Format version this release writes for lattice tiles with a detail layer: version 11
/// with payload kind 7, kind 6 with its steps in fewer bytes (`docs/format.md`, *Version
/// 12*). Files without a detail layer stay version 8 or 9.
pub const VERSION_SHORT: u16 = 12;
/// Versions this release reads.
const READS: &str = "1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12";
/// Version 7's and 8's section ids: the tag of section id `i + 1` (version 7 has the
/// first six).
const LEAN_TAGS: [[u8; 4]; 7] = [
    TAG_GEOREF_COMPACT,
    TAG_MASK,
    TAG_TILE_DIR,
    TAG_TILE_DATA,
    TAG_CORRECTIONS,
    TAG_SUMMARY,
    TAG_CURVATURE,
];
/// Section ids version 7 has.
const LEAN_TAGS_7: usize = 6;
/// Version 8's curvature limit: one version-7 number, finite and not negative.
const TAG_CURVATURE: [u8; 4] = *b"CURV";
/// Version 7's summary: the errors asked and measured ([`Summary`]).
const TAG_SUMMARY: [u8; 4] = *b"STAT";

/// What a file was asked to meet and what its encoder measured on the decoded grid (the
/// optional `STAT` section of version 7, written under an error bound or an RMS target
/// without a byte budget: there the budget is the file's size).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// The error bound asked (every valid cell within it), if one was.
    pub max_error_asked: Option<f64>,
    /// The RMS target asked, if one was.
    pub max_rms_asked: Option<f64>,
    /// The largest error over the valid cells of the decoded grid, rounded up to an f32.
    pub max_error: f64,
    /// The RMS error over the valid cells of the decoded grid, rounded to an f32.
    pub rms: f64,
}

impl Summary {
    /// The section's payload: a flags byte (bit 0: a bound asked, bit 1: an RMS target
    /// asked), those values as version-7 numbers, then the two errors as f32.
    fn encode(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.u8(u8::from(self.max_error_asked.is_some()) | u8::from(self.max_rms_asked.is_some()) << 1);
        for v in [self.max_error_asked, self.max_rms_asked]
            .into_iter()
            .flatten()
        {
            w.number7(v);
        }
        // The largest error is never understated: rounded up.
        let mut max = self.max_error as f32;
        if f64::from(max) < self.max_error {
            // The next f32 up (errors are not negative; `f32::next_up` needs Rust 1.86).
            max = f32::from_bits(max.to_bits() + 1);
        }
        w.bytes(&max.to_le_bytes());
        w.bytes(&(self.rms as f32).to_le_bytes());
        w.buf
    }

    fn decode(payload: &[u8]) -> Result<Self> {
        let mut r = Reader::new(payload, "summary");
        let flags = r.u8()?;
        if flags > 3 {
            return Err(Error::corrupt(format!("summary flags {flags}")));
        }
        let mut asked = |bit: u8| -> Result<Option<f64>> {
            (flags & bit != 0).then(|| r.number7()).transpose()
        };
        let (max_error_asked, max_rms_asked) = (asked(1)?, asked(2)?);
        let f32_of = |r: &mut Reader| -> Result<f64> {
            Ok(f64::from(f32::from_le_bytes(
                r.take(4)?.try_into().unwrap(),
            )))
        };
        let (max_error, rms) = (f32_of(&mut r)?, f32_of(&mut r)?);
        if r.remaining() != 0 {
            return Err(Error::corrupt("summary: trailing bytes"));
        }
        Ok(Self {
            max_error_asked,
            max_rms_asked,
            max_error,
            rms,
        })
    }
}

/// `file` (version 7 or 8) with `summary` as its last section, as version 8.
///
/// # Errors
/// [`Error::Corrupt`] when `file` is not a version-7 or 8 file this release reads.
pub(crate) fn with_summary(file: &[u8], summary: &Summary) -> Result<Vec<u8>> {
    let (header, sections) = open(file, &DecodeLimits::default())?;
    if header.version < VERSION_LEAN || sections.iter().any(|(t, _)| *t == TAG_SUMMARY) {
        return Err(Error::corrupt(
            "a summary goes on a version-7 file without one",
        ));
    }
    let mut owned: Vec<([u8; 4], Vec<u8>)> =
        sections.iter().map(|(t, p)| (*t, p.to_vec())).collect();
    owned.push((TAG_SUMMARY, summary.encode()));
    let fields = Fields::of(&header);
    compact_container(&fields, &owned)
}
/// `file` (version 8) without its curvature limit: what the decoder gives without one.
#[cfg(test)]
pub(crate) fn without_curvature(file: &[u8]) -> Result<Vec<u8>> {
    let (header, sections) = open(file, &DecodeLimits::default())?;
    let kept: Vec<([u8; 4], Vec<u8>)> = sections
        .iter()
        .filter(|(t, _)| *t != TAG_CURVATURE)
        .map(|(t, p)| (*t, p.to_vec()))
        .collect();
    let fields = Fields::of(&header);
    compact_container(&fields, &kept)
}

/// Size of the fixed header in bytes.
const HEADER_LEN: usize = 60;
/// Header flag: the raster has a nodata value.
const FLAG_NODATA: u16 = 1;

const TAG_GEOREF: [u8; 4] = *b"GEOR";
const TAG_GEOREF_COMPACT: [u8; 4] = *b"GEOZ";
const TAG_MASK: [u8; 4] = *b"MASK";
const TAG_POINTS: [u8; 4] = *b"PNTS";
const TAG_TILES: [u8; 4] = *b"TILE";
const TAG_TILE_POINTS: [u8; 4] = *b"TPTS";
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

/// The fixed header of a file.
#[non_exhaustive]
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
    /// in one stream). `None` for fitted version-3 and lattice version-5 files, which do not use the schemes.
    pub point_split: Option<(usize, usize)>,
    /// Total file size in bytes.
    pub total_bytes: usize,
    /// For a tiled file: the tiling and the number of tiles.
    pub tiles: Option<(Tiling, usize)>,
    /// For a lattice file (version 5 or 6), per tile holding a lattice, in row-major order: cells between
    /// lattice rows and columns, and the quantisation step of the node values (empty for
    /// other versions).
    pub lattice: Vec<(usize, usize, f64)>,
    /// What the file was asked to meet and the errors its encoder measured, when it holds
    /// them (version 7 under an error bound or an RMS target without a byte budget).
    pub summary: Option<Summary>,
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
    /// For a version-5 file: its tiles.
    pub lattice: Option<directory::LatticeParts>,
    /// A version-7 file's summary, if it has one.
    pub summary: Option<Summary>,
    /// A version-8 file's curvature limit, if it has one.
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

/// Writes a version-1 file (the paper's points, whole), a version-3 file (fitted), a
/// version-4 file (the paper's points, tiled) or a version-5 file (lattice tiles).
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
    // Version 12 only where a detail layer is written (kind 7, its steps short; the
    // curvature limit too).
    let short = match content {
        Content::Lattice(_, detail, _, _) => detail.is_some(),
        Content::LatticeTiles(_, tiles, _) => tiles
            .iter()
            .any(|t| t.kind == directory::PAYLOAD_DETAILED_SHORT),
        _ => false,
    };
    // Lattice files are version 7, with its codings of the georeferencing and the mask.
    let compact = matches!(content, Content::Lattice(..) | Content::LatticeTiles(..));
    if !meta.georef.is_empty() {
        sections.push(if compact {
            (TAG_GEOREF_COMPACT, georef::encode_keyed(&meta.georef))
        } else {
            (TAG_GEOREF, georef::encode_georef(&meta.georef)?)
        });
    }
    if let Some(m) = mask {
        sections.push((
            TAG_MASK,
            if compact {
                mask::encode_contexts(m, cols)
            } else {
                mask::encode_mask(m)
            },
        ));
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
        Content::Lattice(values, Some(detail), corrections, _) => {
            // The detail layer's payload kind holds the correction layer too.
            let payload = directory::tile_payload(values, Some(detail), corrections, cols, mask);
            let (dir, data) = directory::encode(None, &[payload]);
            sections.push((TAG_TILE_DIR, dir));
            sections.push((TAG_TILE_DATA, data));
            (VERSION_LEAN, values.values.len())
        }
        Content::Lattice(values, None, corrections, _) => {
            let payload = directory::tile_payload(values, None, None, cols, mask);
            let (dir, data) = directory::encode(None, &[payload]);
            sections.push((TAG_TILE_DIR, dir));
            sections.push((TAG_TILE_DATA, data));
            if let Some((step, k, model)) = corrections {
                sections.push((
                    TAG_CORRECTIONS,
                    corrections::encode(step, k, cols, mask, values, model),
                ));
            }
            (VERSION_LEAN, values.values.len())
        }
        Content::LatticeTiles(layout, tiles, _) => {
            let (dir, data) = directory::encode(Some(layout), tiles);
            sections.push((TAG_TILE_DIR, dir));
            sections.push((TAG_TILE_DATA, data));
            (VERSION_LEAN, tiles.iter().map(|t| t.nodes).sum())
        }
    };
    if let Content::Lattice(.., Some(limit)) | Content::LatticeTiles(.., Some(limit)) = content {
        if !(limit.is_finite() && limit >= 0.0) {
            return Err(Error::config(format!("curvature limit {limit}")));
        }
        let mut w = Writer::default();
        if short {
            w.step(limit);
        } else {
            w.number7(limit);
        }
        sections.push((TAG_CURVATURE, w.buf));
    }

    let flags = if meta.nodata.is_some() {
        FLAG_NODATA
    } else {
        0
    };
    // Version 9 only where a correction layer predicts its offsets.
    let predicted = match content {
        Content::Lattice(_, _, Some((_, _, model)), _) => model.prediction().is_some(),
        Content::LatticeTiles(_, tiles, _) => tiles
            .iter()
            .any(|t| directory::payload_predicted(t.kind, &t.bytes)),
        _ => false,
    };
    let fields = Fields {
        version: if short {
            VERSION_SHORT
        } else if predicted {
            VERSION_PREDICTED
        } else {
            VERSION_CURVED
        },
        flags,
        rows,
        cols,
        r,
        nodata: meta.nodata.unwrap_or(0.0),
        points: n_points,
        sample: meta.sample_type.code(),
        scheme: scheme.number(),
    };
    if version == VERSION_LEAN {
        return compact_container(&fields, &sections);
    }
    let total = HEADER_LEN + sections.iter().map(|(_, p)| 8 + p.len()).sum::<usize>() + 4;
    let mut w = Writer::default();
    w.bytes(&MAGIC);
    w.u16(version);
    w.u16(flags);
    w.u64(total as u64);
    w.u32_of(rows, "the grid's rows")?;
    w.u32_of(cols, "the grid's columns")?;
    w.f64(r);
    w.f64(z_step);
    w.f64(fields.nodata);
    w.u32_of(n_points, "the number of points")?;
    w.u8(fields.sample);
    w.u8(fields.scheme);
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

/// The header's fields after the length (the fixed container writes the z step beside
/// them; the compact one, version 7, writes neither the z step nor the point scheme).
struct Fields {
    /// The version written (8, 9 or 10: [`compact_container`]).
    version: u16,
    flags: u16,
    rows: usize,
    cols: usize,
    r: f64,
    nodata: f64,
    points: usize,
    sample: u8,
    scheme: u8,
}

impl Fields {
    /// The fields of a file read back (`header`), to write its sections again.
    fn of(header: &Header) -> Self {
        Fields {
            version: header.version.max(VERSION_CURVED),
            flags: if header.nodata.is_some() {
                FLAG_NODATA
            } else {
                0
            },
            rows: header.rows,
            cols: header.cols,
            r: header.r,
            nodata: header.nodata.unwrap_or(0.0),
            points: header.points,
            sample: header.sample_type.code(),
            scheme: header.scheme.number(),
        }
    }
}

/// Writes a version-8 file: magic and version, then the flags and the total length as
/// LEB128, the other fields (numbers as [`Writer::number`]), the section count, each
/// section's tag, LEB128 length and payload, and the CRC32.
fn compact_container(f: &Fields, sections: &[([u8; 4], Vec<u8>)]) -> Result<Vec<u8>> {
    let mut rest = Writer::default();
    rest.varint(f.rows as u64);
    rest.varint(f.cols as u64);
    rest.number7(f.r);
    if f.flags & FLAG_NODATA != 0 {
        rest.number7(f.nodata);
    }
    rest.varint(f.points as u64);
    rest.u8(f.sample);
    rest.varint(sections.len() as u64);
    for (tag, payload) in sections {
        let id = LEAN_TAGS
            .iter()
            .position(|t| t == tag)
            .ok_or_else(|| Error::config("a section version 8 has no id for"))?;
        rest.u8(id as u8 + 1);
        rest.varint(payload.len() as u64);
        rest.bytes(payload);
    }
    // The length counts its own bytes: the smallest LEB128 size that holds the total.
    let fixed = MAGIC.len() + 2 + varint_len(f.flags.into()) + rest.buf.len() + 4;
    let mut total = fixed + 1;
    while fixed + varint_len(total as u64) != total {
        total = fixed + varint_len(total as u64);
    }
    let mut w = Writer::default();
    w.bytes(&MAGIC);
    w.u16(f.version);
    w.varint(f.flags.into());
    w.varint(total as u64);
    w.bytes(&rest.buf);
    let crc = crc32fast::hash(&w.buf);
    w.u32(crc);
    debug_assert_eq!(w.buf.len(), total);
    Ok(w.buf)
}

/// Bytes of the LEB128 coding of `v`.
fn varint_len(v: u64) -> usize {
    (64 - v.max(1).leading_zeros() as usize).div_ceil(7)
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
    if ![
        VERSION,
        VERSION_TILED,
        VERSION_FITTED,
        VERSION_GROUPED,
        VERSION_TILES,
        VERSION_COMPACT,
        VERSION_LEAN,
        VERSION_CURVED,
        VERSION_PREDICTED,
        VERSION_RUNS,
        VERSION_PRIMED,
        VERSION_SHORT,
    ]
    .contains(&version)
    {
        return Err(Error::UnsupportedVersion {
            found: version,
            supported: READS,
        });
    }
    let compact = version >= VERSION_COMPACT;
    let lean = version >= VERSION_LEAN;
    let ids = if version == VERSION_LEAN {
        LEAN_TAGS_7
    } else {
        LEAN_TAGS.len()
    };
    let (flags, stated) = if compact {
        let flags =
            u16::try_from(r.varint()?).map_err(|_| Error::corrupt("header flags past 16 bits"))?;
        (flags, r.varint()?)
    } else {
        (r.u16()?, r.u64()?)
    };
    // Where the fields after the length start; the smallest file is that and the CRC.
    let after_length = MAGIC.len() + r.position();
    let smallest = if compact { after_length } else { HEADER_LEN } + 4;
    if (bytes.len() as u64) < stated {
        return Err(Error::Truncated(format!(
            "the file has {} of its {stated} bytes",
            bytes.len()
        )));
    }
    if stated < smallest as u64 || bytes.len() as u64 > stated {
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
    // The fields, and where the section table starts.
    let mut r = Reader::new(&body[after_length..], "header");
    let (rows, cols, rr, z_step, nodata, points, sample, scheme, n_sections) = if compact {
        let rows = r.varint()?;
        let cols = r.varint()?;
        let number = |r: &mut Reader| if lean { r.number7() } else { r.number() };
        let rr = number(&mut r)?;
        // Version 7 has no z step and no point scheme (version 6's are unused: 1 and 3).
        let z_step = if lean { 1.0 } else { r.number()? };
        let nodata = if flags & FLAG_NODATA != 0 {
            number(&mut r)?
        } else {
            0.0
        };
        let points = r.varint()?;
        let (sample, scheme) = if lean {
            (r.u8()?, PointScheme::XySortedDeltaXyz.number())
        } else {
            (r.u8()?, r.u8()?)
        };
        let n_sections = r.varint()?;
        // Each section takes at least 5 bytes (2 in version 7).
        if n_sections > (r.remaining() / if lean { 2 } else { 5 }) as u64 {
            return Err(Error::corrupt(format!("{n_sections} sections")));
        }
        let big = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
        (
            big(rows),
            big(cols),
            rr,
            z_step,
            nodata,
            big(points),
            sample,
            scheme,
            n_sections as usize,
        )
    } else {
        (
            r.u32()? as usize,
            r.u32()? as usize,
            r.f64()?,
            r.f64()?,
            r.f64()?,
            r.u32()? as usize,
            r.u8()?,
            r.u8()?,
            r.u16()? as usize,
        )
    };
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
        let tag: [u8; 4] = if lean {
            let id = usize::from(r.u8()?);
            *id.checked_sub(1)
                .and_then(|i| LEAN_TAGS[..ids].get(i))
                .ok_or_else(|| Error::corrupt(format!("unknown section id {id}")))?
        } else {
            r.take(4)?.try_into().unwrap()
        };
        let len = if compact {
            usize::try_from(r.varint()?).unwrap_or(usize::MAX)
        } else {
            r.u32()? as usize
        };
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
    let known: &[[u8; 4]] = match header.version {
        VERSION_TILED => &[TAG_GEOREF, TAG_MASK, TAG_TILES, TAG_TILE_POINTS],
        VERSION_FITTED => &[
            TAG_GEOREF,
            TAG_MASK,
            TAG_FITTED,
            TAG_TILES,
            TAG_TILE_POINTS,
            TAG_CORRECTIONS,
        ],
        VERSION_GROUPED => &[
            TAG_GEOREF,
            TAG_MASK,
            TAG_TILES,
            TAG_TILE_GROUPS,
            TAG_CORRECTIONS,
        ],
        VERSION_TILES => &[
            TAG_GEOREF,
            TAG_MASK,
            TAG_TILE_DIR,
            TAG_TILE_DATA,
            TAG_CORRECTIONS,
        ],
        VERSION_COMPACT => &[
            TAG_GEOREF_COMPACT,
            TAG_MASK,
            TAG_TILE_DIR,
            TAG_TILE_DATA,
            TAG_CORRECTIONS,
        ],
        VERSION_LEAN => &LEAN_TAGS[..LEAN_TAGS_7],
        VERSION_CURVED | VERSION_PREDICTED | VERSION_RUNS | VERSION_PRIMED | VERSION_SHORT => {
            &LEAN_TAGS
        }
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
        (Some(_), Some(_)) => return Err(Error::corrupt("both GEOR and GEOZ sections")),
        (Some(p), None) => georef::decode_georef(p)?,
        (None, Some(p)) if header.version >= VERSION_LEAN => georef::decode_keyed(p)?,
        (None, Some(p)) => georef::decode_compact(p)?,
        (None, None) => Vec::new(),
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
        Some(p) if header.version >= VERSION_COMPACT => {
            Some(mask::decode_contexts(p, header.rows, header.cols)?)
        }
        Some(p) => Some(mask::decode_mask(p, cells)?),
        None => None,
    };
    let tiled = header.version == VERSION_TILED
        || header.version == VERSION_GROUPED
        || (header.version == VERSION_FITTED && find(TAG_FITTED).is_none());
    let mut lattice = None;
    let (points, tiles) = if header.version >= VERSION_TILES {
        let dir = find(TAG_TILE_DIR).ok_or_else(|| Error::corrupt("no TDIR section"))?;
        let data = find(TAG_TILE_DATA).ok_or_else(|| Error::corrupt("no TDAT section"))?;
        let parts = directory::decode(&header, dir, data, find(TAG_CORRECTIONS))?;
        let nodes: usize = parts.tiles.iter().map(|t| t.nodes()).sum();
        if nodes != header.points {
            return Err(Error::corrupt(format!(
                "the lattices have {nodes} nodes, the header {} points",
                header.points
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
        lattice = Some(parts);
        (points, None)
    } else if tiled {
        let dir = find(TAG_TILES).ok_or_else(|| Error::corrupt("no TILE section"))?;
        let (layout, tiles) = if header.version == VERSION_GROUPED {
            let data = find(TAG_TILE_GROUPS).ok_or_else(|| Error::corrupt("no TGRP section"))?;
            decode_tile_groups(&header, dir, data)?
        } else {
            let data = find(TAG_TILE_POINTS).ok_or_else(|| Error::corrupt("no TPTS section"))?;
            decode_tiles(&header, dir, data)?
        };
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
    let summary = find(TAG_SUMMARY).map(Summary::decode).transpose()?;
    let curvature = find(TAG_CURVATURE)
        .map(|p| {
            let mut r = Reader::new(p, "curvature limit");
            let limit = if header.version >= VERSION_SHORT {
                r.step()?
            } else {
                r.number7()?
            };
            if r.remaining() != 0 || !(limit.is_finite() && limit >= 0.0) {
                return Err(Error::corrupt(format!("curvature limit {limit}")));
            }
            Ok(limit)
        })
        .transpose()?;
    Ok(Parts {
        lattice,
        summary,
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
        point_split: (parts.tiles.is_some()
            || ![
                VERSION_FITTED,
                VERSION_TILES,
                VERSION_COMPACT,
                VERSION_LEAN,
                VERSION_CURVED,
                VERSION_PREDICTED,
                VERSION_RUNS,
                VERSION_PRIMED,
                VERSION_SHORT,
            ]
            .contains(&parts.header.version))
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
        summary: parts.summary,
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
        let mut fields = Fields::of(&header);
        fields.rows = rows;
        fields.cols = cols;
        compact_container(&fields, &owned).unwrap()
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

    #[test]
    fn a_summary_never_understates_the_largest_error() {
        for (max, rms) in [
            (0.1, 0.03),
            (3.0, 1.25),
            (1e-40, 1e-41),
            (0.0, 0.0),
            (7e30, 1e30),
        ] {
            for (asked_e, asked_r) in [(Some(0.1), None), (None, Some(2.5)), (Some(5.0), Some(1.0))]
            {
                let s = Summary {
                    max_error_asked: asked_e,
                    max_rms_asked: asked_r,
                    max_error: max,
                    rms,
                };
                let back = Summary::decode(&s.encode()).unwrap();
                assert_eq!(
                    (back.max_error_asked, back.max_rms_asked),
                    (asked_e, asked_r)
                );
                assert!(back.max_error >= max && back.max_error <= max * (1.0 + 1e-6) + 1e-44);
                assert!((back.rms - rms).abs() <= rms * 1e-7 + 1e-44);
            }
        }
        let s = Summary {
            max_error_asked: Some(1.0),
            max_rms_asked: None,
            max_error: 1.0,
            rms: 0.5,
        }
        .encode();
        for cut in 0..s.len() {
            assert!(Summary::decode(&s[..cut]).is_err(), "cut at {cut}");
        }
        assert!(Summary::decode(&[s.as_slice(), &[0]].concat()).is_err());
        assert!(Summary::decode(&[[4u8].as_slice(), &s[1..]].concat()).is_err());
    }

    #[test]
    fn predicted_layers_are_version_9_and_refused_in_earlier_versions() {
        let config = |e: f64| {
            crate::CompressConfig::default()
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
        assert_eq!(parts.header.version, VERSION_PREDICTED);
        let (_, sections) = open(&file, &DecodeLimits::default()).unwrap();
        let corr = sections
            .iter()
            .find(|(t, _)| *t == TAG_CORRECTIONS)
            .unwrap()
            .1;
        assert!(corrections::model_code(corr).unwrap() > 3);
        let d = crate::decompress_with(&file, &DecodeLimits::default()).unwrap();
        let written = crate::represent(&d.grid, crate::SampleType::I16);
        assert!(crate::compare(&rough, &written).max_abs <= 5.0);
        // The same file as version 8: its layer is refused, by name.
        let mut v8 = file.clone();
        v8[MAGIC.len()..MAGIC.len() + 2].copy_from_slice(&VERSION_CURVED.to_le_bytes());
        let n = v8.len() - 4;
        let crc = crc32fast::hash(&v8[..n]);
        v8[n..].copy_from_slice(&crc.to_le_bytes());
        let err = read(&v8, &DecodeLimits::default()).err();
        assert!(
            matches!(&err, Some(Error::Corrupt(m)) if m.contains("version 9")),
            "{err:?}"
        );
        // A smooth grid keeps version 8, which earlier releases read.
        let smooth = crate::Grid::from_fn(40, 44, |r, c| (3.0 * r as f64 + 2.0 * c as f64).round());
        let file = crate::compress_with(&smooth, &meta, &config(5.0), &mut |_| {})
            .unwrap()
            .bytes;
        assert_eq!(
            read(&file, &DecodeLimits::default())
                .unwrap()
                .header
                .version,
            VERSION_CURVED
        );
    }

    #[test]
    fn a_version_12_file_holds_its_curvature_limit_exactly_in_bytes_that_ignore_magnitude() {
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
            let config = crate::CompressConfig::default()
                .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
                .unwrap()
                .with_bytes(600)
                .unwrap();
            let meta = RasterMeta::new(st);
            let file = crate::compress_with(&grid, &meta, &config, &mut |_| {})
                .unwrap()
                .bytes;
            let parts = read(&file, &DecodeLimits::default()).unwrap();
            assert_eq!(parts.header.version, VERSION_SHORT);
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
    fn a_curvature_limit_is_read_from_version_8_only_and_checked() {
        let grid = crate::Grid::from_fn(12, 14, |r, c| ((r * 7 + c * c) % 23) as f64);
        let config = crate::CompressConfig::default()
            .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
            .unwrap()
            .with_max_error(2.0)
            .unwrap();
        let meta = RasterMeta::new(crate::SampleType::I16);
        let file = crate::compress_with(&grid, &meta, &config, &mut |_| {})
            .unwrap()
            .bytes;
        let parts = read(&file, &DecodeLimits::default()).unwrap();
        assert_eq!(parts.header.version, VERSION_CURVED);
        assert_eq!(
            parts.curvature,
            Some(crate::terrain::largest_curvature(&grid))
        );
        // The same sections with other limits, or in a version-7 container.
        let (header, sections) = open(&file, &DecodeLimits::default()).unwrap();
        let fields = Fields::of(&header);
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
            compact_container(&fields, &owned).unwrap()
        };
        let number = |v: f64| {
            let mut w = Writer::default();
            w.number7(v);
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
        // Version 7 has no section id 7.
        let mut v7 = file.clone();
        v7[MAGIC.len()..MAGIC.len() + 2].copy_from_slice(&VERSION_LEAN.to_le_bytes());
        let n = v7.len() - 4;
        let crc = crc32fast::hash(&v7[..n]);
        v7[n..].copy_from_slice(&crc.to_le_bytes());
        let err = read(&v7, &DecodeLimits::default()).err();
        assert!(
            matches!(&err, Some(Error::Corrupt(m)) if m.contains("section id 7")),
            "{err:?}"
        );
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
