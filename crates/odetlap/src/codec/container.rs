//! The format-1 container (`docs/format.md`, *Container*): the magic, the format version,
//! the features a decoder must know, the length, the header's fields, the sections, a
//! CRC32.

use super::bytes::{Reader, Writer};
use super::header::{Header, Layers, StoredMethod};
use super::limits::DecodeLimits;
use crate::error::{Error, Result};
use crate::meta::SampleType;

/// The first 8 bytes of every `.odtl` file, then the major and minor version bytes.
///
/// ```
/// use odetlap::codec::{FORMAT_MAJOR, FORMAT_MINOR, MAGIC};
/// use odetlap::{compress, Config, Grid};
///
/// let file = compress(&Grid::from_fn(20, 20, |r, c| (r + c) as f64), &Config::default())?;
/// assert_eq!(file[..8], MAGIC);
/// assert_eq!((file[8], file[9]), (FORMAT_MAJOR, FORMAT_MINOR)); // 1.0
/// # Ok::<(), odetlap::Error>(())
/// ```
pub const MAGIC: [u8; 8] = *b"\x89ODTL\r\n\x1a";
/// The first 8 bytes of a research container (the paper's and the fitted method's
/// points, with the `research` feature; not the `.odtl` format).
pub const RESEARCH_MAGIC: [u8; 8] = *b"\x89ODTR\r\n\x1a";
/// Format 1's curvature limit: a step code, finite and not negative.
pub(crate) const TAG_CURVATURE: [u8; 4] = *b"CURV";
/// Format 1's metadata ([`Metadata`]).
pub(crate) const TAG_METADATA: [u8; 4] = *b"META";
pub(crate) const TAG_GEOREF_COMPACT: [u8; 4] = *b"GEOZ";
pub(crate) const TAG_MASK: [u8; 4] = *b"MASK";
pub(crate) const TAG_TILE_DIR: [u8; 4] = *b"TDIR";
pub(crate) const TAG_TILE_DATA: [u8; 4] = *b"TDAT";

/// The format's major version: a decoder refuses any other.
pub const FORMAT_MAJOR: u8 = 1;
/// The format's minor version this release writes and reads up to: a later revision
/// (a new payload, a new section a decoder must know) is a new minor version, which this
/// decoder refuses with a message that names it.
pub const FORMAT_MINOR: u8 = 0;
/// The required-feature bits this decoder knows (none are defined in 1.0): a file with
/// any other bit set is refused.
pub const KNOWN_FEATURES: u64 = 0;

/// Header flag: the raster has a nodata value.
const FLAG_NODATA: u8 = 1;
/// Method code of the lattice method.
const METHOD_LATTICE: u8 = 1;
/// Layer bits of the header's layers byte.
const LAYER_DETAIL: u8 = 1;
const LAYER_CORRECTION: u8 = 2;
const LAYER_PREDICTED: u8 = 4;
const LAYER_CURVATURE: u8 = 8;

/// The sections of format 1 by id (`id - 1` indexes it). Ids from 128 up are ancillary:
/// a decoder skips one it does not know; any other unknown id is corrupt.
pub(crate) const SECTION_TAGS: [[u8; 4]; 6] = [
    TAG_GEOREF_COMPACT,
    TAG_MASK,
    TAG_TILE_DIR,
    TAG_TILE_DATA,
    TAG_CURVATURE,
    TAG_METADATA,
];
/// First ancillary section id.
const ANCILLARY: u8 = 128;

/// The header's fields a writer gives.
pub(crate) struct Fields {
    pub rows: usize,
    pub cols: usize,
    pub sample: SampleType,
    pub nodata: Option<f64>,
    pub layers: Layers,
    pub r: f64,
}

impl Layers {
    fn bits(&self) -> u8 {
        [
            (self.detail, LAYER_DETAIL),
            (self.correction, LAYER_CORRECTION),
            (self.predicted, LAYER_PREDICTED),
            (self.curvature, LAYER_CURVATURE),
        ]
        .into_iter()
        .filter_map(|(on, bit)| on.then_some(bit))
        .fold(0, |a, b| a | b)
    }

    fn from_bits(b: u8) -> Result<Self> {
        if b & !(LAYER_DETAIL | LAYER_CORRECTION | LAYER_PREDICTED | LAYER_CURVATURE) != 0 {
            return Err(Error::corrupt(format!("layer bits {b:#04x}")));
        }
        let l = Layers {
            detail: b & LAYER_DETAIL != 0,
            correction: b & LAYER_CORRECTION != 0,
            predicted: b & LAYER_PREDICTED != 0,
            curvature: b & LAYER_CURVATURE != 0,
        };
        if l.predicted && !l.correction {
            return Err(Error::corrupt(
                "predicted layers without a correction layer",
            ));
        }
        Ok(l)
    }
}

/// Bytes of the LEB128 coding of `v`.
fn varint_len(v: u64) -> usize {
    (64 - v.max(1).leading_zeros() as usize).div_ceil(7)
}

/// A format-1.0 file of `f` and `sections` (tag and payload, in file order; every tag
/// one of [`SECTION_TAGS`]).
pub(crate) fn write(f: &Fields, sections: &[([u8; 4], Vec<u8>)]) -> Result<Vec<u8>> {
    let mut rest = Writer::default();
    rest.varint(f.rows as u64);
    rest.varint(f.cols as u64);
    rest.u8(f.sample.code());
    rest.u8(METHOD_LATTICE);
    rest.u8(if f.nodata.is_some() { FLAG_NODATA } else { 0 });
    rest.u8(f.layers.bits());
    rest.number7(f.r);
    if let Some(nd) = f.nodata {
        rest.number7(nd);
    }
    rest.varint(sections.len() as u64);
    for (tag, payload) in sections {
        let id = SECTION_TAGS
            .iter()
            .position(|t| t == tag)
            .ok_or_else(|| Error::config("a section format 1 has no id for"))?;
        rest.u8(id as u8 + 1);
        rest.varint(payload.len() as u64);
        rest.bytes(payload);
    }
    let required = 0u64;
    // The length counts its own bytes: the smallest LEB128 size that holds the total.
    let fixed = MAGIC.len() + 2 + varint_len(required) + rest.buf.len() + 4;
    let mut total = fixed + 1;
    while fixed + varint_len(total as u64) != total {
        total = fixed + varint_len(total as u64);
    }
    let mut w = Writer::default();
    w.bytes(&MAGIC);
    w.u8(FORMAT_MAJOR);
    w.u8(FORMAT_MINOR);
    w.varint(required);
    w.varint(total as u64);
    w.bytes(&rest.buf);
    let crc = crc32fast::hash(&w.buf);
    w.u32(crc);
    debug_assert_eq!(w.buf.len(), total);
    Ok(w.buf)
}

/// The bytes of a file before its CRC32, once the file is `stated` bytes long (at least
/// `header` and the checksum's 4) and the checksum holds.
pub(crate) fn checked_body(bytes: &[u8], stated: u64, header: usize) -> Result<&[u8]> {
    if (bytes.len() as u64) < stated {
        return Err(Error::Truncated(format!(
            "the file has {} of its {stated} bytes",
            bytes.len()
        )));
    }
    if stated < (header + 4) as u64 || bytes.len() as u64 > stated {
        return Err(Error::corrupt(format!(
            "the header gives a length of {stated} bytes, the file has {}",
            bytes.len()
        )));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(Error::Checksum { stored, computed });
    }
    Ok(body)
}

/// The sections of a file: tag and payload, in file order.
pub(crate) type Sections<'a> = Vec<([u8; 4], &'a [u8])>;

/// Opens a format-1 file (`bytes` starts with [`MAGIC`]): the version and the required
/// features, the length, the CRC32, then the header's fields (the grid's cells against
/// `limits`) and the section table.
pub(crate) fn open<'a>(bytes: &'a [u8], limits: &DecodeLimits) -> Result<(Header, Sections<'a>)> {
    let mut r = Reader::new(&bytes[MAGIC.len()..], "header");
    let (major, minor) = (r.u8()?, r.u8()?);
    if major != FORMAT_MAJOR || minor > FORMAT_MINOR {
        return Err(Error::UnsupportedVersion {
            found: format!("{major}.{minor}"),
            supported: "1.0",
        });
    }
    let required = r.varint()?;
    if required & !KNOWN_FEATURES != 0 {
        return Err(Error::UnsupportedFeatures(required & !KNOWN_FEATURES));
    }
    let stated = r.varint()?;
    let after_length = MAGIC.len() + r.position();
    let body = checked_body(bytes, stated, after_length)?;
    let mut r = Reader::new(&body[after_length..], "header");
    let big = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
    let (rows, cols) = (big(r.varint()?), big(r.varint()?));
    let sample = r.u8()?;
    let method = r.u8()?;
    let flags = r.u8()?;
    let layers = Layers::from_bits(r.u8()?)?;
    if rows < 2 || cols < 2 {
        return Err(Error::corrupt(format!("grid {rows}x{cols} is under 2x2")));
    }
    limits.check_cells(rows, cols)?;
    let sample_type = SampleType::from_code(sample)
        .ok_or_else(|| Error::corrupt(format!("sample type code {sample} unknown")))?;
    if method != METHOD_LATTICE {
        return Err(Error::corrupt(format!("method {method} unknown")));
    }
    if flags & !FLAG_NODATA != 0 {
        return Err(Error::corrupt(format!("unknown header flags {flags:#04x}")));
    }
    let rr = r.number7()?;
    if !(rr.is_finite() && rr > 0.0) {
        return Err(Error::corrupt(format!("r = {rr}")));
    }
    let nodata = (flags & FLAG_NODATA != 0)
        .then(|| r.number7())
        .transpose()?;
    let n_sections = r.varint()?;
    // Each section takes at least 2 bytes.
    if n_sections > (r.remaining() / 2) as u64 {
        return Err(Error::corrupt(format!("{n_sections} sections")));
    }
    let mut sections: Sections<'a> = Vec::new();
    let mut ids: Vec<u8> = Vec::new();
    for _ in 0..n_sections {
        let id = r.u8()?;
        let len = big(r.varint()?);
        let payload = r.take(len)?;
        if ids.contains(&id) {
            return Err(Error::corrupt(format!("section id {id} appears twice")));
        }
        ids.push(id);
        match SECTION_TAGS.get(usize::from(id).wrapping_sub(1)) {
            Some(tag) => sections.push((*tag, payload)),
            // An ancillary section of a later revision: skipped.
            None if id >= ANCILLARY => {}
            None => return Err(Error::corrupt(format!("unknown section id {id}"))),
        }
    }
    if r.remaining() != 0 {
        return Err(Error::corrupt("bytes after the last section"));
    }
    let header = Header {
        format: (major, minor),
        required,
        method: StoredMethod::Lattice,
        layers,
        rows,
        cols,
        r: rr,
        sample_type,
        nodata,
        points: 0,
    };
    Ok((header, sections))
}

impl Fields {
    /// The fields of a file read back (`header`), to write its sections again.
    pub(crate) fn of(header: &Header) -> Self {
        Fields {
            rows: header.rows,
            cols: header.cols,
            sample: header.sample_type,
            nodata: header.nodata,
            layers: header.layers,
            r: header.r,
        }
    }
}
