//! The `.odtl` container (byte layout in `docs/format.md`).
//!
//! Format 1 ([`container`](crate::codec::container)): the magic, the format version and the features a decoder
//! must know, the header's fields, sections by id (`GEOZ` georeferencing, `MASK` void
//! mask, `TDIR` and `TDAT` the tiles, `CURV` the curvature limit, `META` metadata) and a
//! CRC32; the tiles' payloads (`directory`: a lattice (`lattice`), a detail layer
//! (`detail`), a correction layer (`corrections`)), coded by the range coder of
//! `entropy` with the models of `mixing`.

pub(crate) mod bytes;
pub mod container;
pub(crate) mod corrections;
pub(crate) mod detail;
pub(crate) mod directory;
pub(crate) mod entropy;
pub(crate) mod georef;
pub(crate) mod header;
pub(crate) mod lattice;
pub(crate) mod limits;
pub(crate) mod mask;
mod metadata;
pub(crate) mod mixing;
pub(crate) mod rate;

pub use container::{FORMAT_MAJOR, FORMAT_MINOR, KNOWN_FEATURES, MAGIC, RESEARCH_MAGIC};
pub use header::{Header, Layers, StoredMethod};
pub use limits::DecodeLimits;
#[cfg(test)]
pub(crate) use metadata::this_release as metadata_release;
pub use metadata::Metadata;

use crate::error::{Error, Result};
use crate::layout::Layout;
use crate::meta::{GeoTag, RasterMeta};
use bytes::{Reader, Writer};
use container::{
    Sections, TAG_CURVATURE, TAG_GEOREF_COMPACT, TAG_MASK, TAG_METADATA, TAG_TILE_DATA,
    TAG_TILE_DIR,
};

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

/// `file` (format 1) without the effort level in its metadata.
#[cfg(test)]
pub(crate) fn without_effort(file: &[u8]) -> Result<Vec<u8>> {
    let (header, sections) = open(file, &DecodeLimits::NONE)?;
    let owned: Vec<([u8; 4], Vec<u8>)> = sections
        .iter()
        .map(|(t, p)| {
            if *t != TAG_METADATA {
                return Ok((*t, p.to_vec()));
            }
            let m = Metadata {
                effort: None,
                ..Metadata::decode(p)?
            };
            Ok((*t, m.encode()))
        })
        .collect::<Result<_>>()?;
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

/// A format-1 file read (no solve).
pub(crate) struct Parts {
    pub header: Header,
    /// Each section's tag and payload size, in file order.
    pub sections: Vec<(String, usize)>,
    pub georef: Vec<GeoTag>,
    pub mask: Option<Vec<bool>>,
    /// Its tiles.
    pub lattice: directory::LatticeParts,
    /// Its metadata.
    pub metadata: Metadata,
    /// Its curvature limit, if it has one.
    pub curvature: Option<f64>,
}

/// What a format-1 file stores.
pub(crate) enum Content<'a> {
    /// One tile holding a lattice, optionally a detail layer's payload, optionally a
    /// correction step with one multiple per cell, and optionally the curvature limit the
    /// decoder applies.
    Lattice(
        &'a lattice::LatticeValues,
        Option<&'a [u8]>,
        Option<(f64, &'a [i64], corrections::Model)>,
        Option<f64>,
    ),
    /// An even grid of tiles, each a lattice with or without its own layers, and
    /// optionally the curvature limit the decoder applies to each.
    LatticeTiles(&'a Layout, &'a [directory::TilePayload], Option<f64>),
}

/// Writes the lattice method's `content` as a format-1 file: `GEOZ`, `MASK`, `TDIR`,
/// `TDAT`, `CURV` and `META` (the encoder's release) in that order.
pub(crate) fn write(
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

/// Checks the magic and opens a format-1 file; a research container is refused (the
/// `research` feature reads it, in [`crate::decompress_with`]).
fn open<'a>(bytes: &'a [u8], limits: &DecodeLimits) -> Result<(Header, Sections<'a>)> {
    if bytes.len() < MAGIC.len() || bytes[..8] != MAGIC {
        if !bytes.is_empty()
            && bytes.len() < MAGIC.len()
            && (MAGIC.starts_with(bytes) || RESEARCH_MAGIC.starts_with(bytes))
        {
            return Err(Error::Truncated(format!("only {} bytes", bytes.len())));
        }
        if bytes.len() >= RESEARCH_MAGIC.len() && bytes[..8] == RESEARCH_MAGIC {
            return Err(Error::ResearchContainer);
        }
        return Err(Error::BadMagic);
    }
    container::open(bytes, limits)
}

/// Parses a format-1 file into its parts (no solve).
pub(crate) fn read(bytes: &[u8], limits: &DecodeLimits) -> Result<Parts> {
    let (mut header, sections) = open(bytes, limits)?;
    let find = |tag: [u8; 4]| sections.iter().find(|(t, _)| *t == tag).map(|(_, p)| *p);
    let georef = find(TAG_GEOREF_COMPACT)
        .map(georef::decode_keyed)
        .transpose()?
        .unwrap_or_default();
    // The grid's cells fit in memory's address range (`open` checked them against the
    // limits, which may be none).
    let cells = limits::grid_cells(header.rows, header.cols)?;
    let dir = find(TAG_TILE_DIR).ok_or_else(|| Error::corrupt("no TDIR section"))?;
    let data = find(TAG_TILE_DATA).ok_or_else(|| Error::corrupt("no TDAT section"))?;
    // The largest tile is known from the directory.
    let largest_tile = match directory::tile_size(dir)? {
        Some(side) => side.saturating_mul(side).min(cells),
        None => cells,
    };
    limits.check_memory(header.rows, header.cols, largest_tile)?;
    let mask = find(TAG_MASK)
        .map(|p| mask::decode_contexts(p, header.rows, header.cols))
        .transpose()?;
    let lattice = directory::decode(&header, dir, data)?;
    let held = Layers {
        detail: lattice.tiles.iter().any(|t| t.detail.is_some()),
        correction: lattice.tiles.iter().any(|t| t.corrections.is_some()),
        predicted: lattice.tiles.iter().any(directory::LatticeTile::predicted),
        curvature: find(TAG_CURVATURE).is_some(),
    };
    if held != header.layers {
        return Err(Error::corrupt(format!(
            "the header's layers ({:?}) are not the tiles' ({held:?})",
            header.layers
        )));
    }
    header.points = lattice
        .tiles
        .iter()
        .map(directory::LatticeTile::nodes)
        .sum();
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
        sections: sections
            .iter()
            .map(|(t, p)| (String::from_utf8_lossy(t).into_owned(), p.len()))
            .collect(),
        header,
        georef,
        mask,
    })
}

/// Reads the header of a format-1 file alone (magic, version, length, checksum and the
/// header's fields checked against `limits`), without decoding a section.
pub(crate) fn read_header(bytes: &[u8], limits: &DecodeLimits) -> Result<Header> {
    Ok(open(bytes, limits)?.0)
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
            .with_sample_type(crate::SampleType::I16)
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
            matches!(&err, Error::LimitExceeded { limit: crate::Limit::Cells, message: m } if m.contains("9000x12000") && m.contains("max_cells")),
            "{err}"
        );
        assert!(matches!(
            read_header(&forged, &DecodeLimits::default()),
            Err(Error::LimitExceeded { .. })
        ));
        // Raised, the limits let the header through: the sections then disagree with it.
        // (The forged file is one tile: a tile of 1.08e8 cells is past the memory
        // limit too, which is raised with it here.)
        let raised = DecodeLimits::default().with_max_cells(200_000_000);
        let err = read(&forged, &raised).err().unwrap();
        assert!(
            matches!(&err, Error::LimitExceeded { limit: crate::Limit::Memory, message: m } if m.contains("max_memory")),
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
            Err(Error::LimitExceeded { .. })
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
            matches!(&err, Error::LimitExceeded { limit: crate::Limit::Memory, message: m } if m.contains("max_memory")),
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

    /// The format-1 decoder refuses a research container by name (the research feature's
    /// `research::decompress` reads it), and its first bytes alone as truncated.
    #[test]
    fn a_research_container_is_refused_by_name() {
        let mut research = RESEARCH_MAGIC.to_vec();
        research.extend_from_slice(&[1, 0, 0, 0, 64, 0, 0, 0]);
        let limits = DecodeLimits::default();
        assert!(matches!(
            crate::decompress_with(&research, &limits),
            Err(Error::ResearchContainer)
        ));
        assert!(matches!(
            crate::decompress(&research),
            Err(Error::ResearchContainer)
        ));
        #[cfg(not(feature = "research"))]
        assert!(matches!(
            crate::read_header(&research, &limits),
            Err(Error::ResearchContainer)
        ));
        assert!(matches!(
            crate::decompress_with(&RESEARCH_MAGIC[..5], &DecodeLimits::default()),
            Err(Error::Truncated(_))
        ));
        let message = Error::ResearchContainer.to_string();
        assert!(message.contains("research feature"), "{message}");
    }

    #[test]
    fn the_header_says_which_layers_the_tiles_hold_and_is_held_to_it() {
        let config = |e: f64| {
            crate::CompressConfig::lattice()
                .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
                .unwrap()
                .with_max_error(e)
                .unwrap()
        };
        let meta = RasterMeta::new(crate::SampleType::I16);
        // A rough grid its neighbours predict: within 5 the predicted layer is smallest.
        let rough = crate::synthetic::rough_terrain(40, 44, 80.0, 99);
        let file = crate::compress_with(&rough, &meta, &config(5.0))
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
        let file = crate::compress_with(&smooth, &meta, &config(5.0))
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
            let config = crate::CompressConfig::lattice()
                .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
                .unwrap()
                .with_bytes(600)
                .unwrap();
            let meta = RasterMeta::new(st);
            let file = crate::compress_with(&grid, &meta, &config).unwrap().bytes;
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
        let config = crate::CompressConfig::lattice()
            .with_method(crate::Method::Lattice(crate::LatticeParams::default()))
            .unwrap()
            .with_max_error(2.0)
            .unwrap();
        let meta = RasterMeta::new(crate::SampleType::I16);
        let file = crate::compress_with(&grid, &meta, &config).unwrap().bytes;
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
        )
        .is_err());
    }
}
