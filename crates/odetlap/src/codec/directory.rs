//! Format 1's tile directory (`TDIR`) and tile payloads (`TDAT`): how the grid is cut
//! (one tile, or an even grid of tiles without margins) and, per tile, which payload it
//! holds and how long it is.
//!
//! Payload kinds: 0, nothing (a tile of voids only); 1, a block-centred lattice
//! ([`lattice`](super::lattice)); 2, a lattice and the tile's correction layer
//! ([`corrections`](super::corrections)); 3, a lattice, its detail layer
//! ([`detail`](super::detail), the run coder from trained starting states) and optionally
//! its correction layer, their steps in short codes ([`shorten`]). A tile decodes from
//! its bytes alone.

use super::bytes::{Reader, Writer};
use super::corrections::{self, Model};
use super::header::Header;
use super::lattice::{self, LatticeValues};
use crate::error::{Error, Result};
use crate::layout::{Layout, Rect, Tiling};

/// Layout kind: the grid is one tile.
pub(crate) const LAYOUT_WHOLE: u8 = 0;
/// Layout kind: an even grid of tiles of about `size` cells a side, no margins (the
/// cores of [`Layout`] with margin 0).
pub(crate) const LAYOUT_GRID: u8 = 1;
/// Payload kind: nothing (every cell of the tile is a void).
pub(crate) const PAYLOAD_VOID: u8 = 0;
/// Payload kind: a lattice.
pub(crate) const PAYLOAD_LATTICE: u8 = 1;
/// Payload kind: a lattice and its correction layer.
pub(crate) const PAYLOAD_CORRECTED: u8 = 2;
/// Payload kind: a lattice, its detail layer and, when any bytes follow, its correction
/// layer, their steps short.
pub(crate) const PAYLOAD_DETAILED: u8 = 3;

/// The parts of a detailed payload with their steps short (kind 3): the lattice's `sr`,
/// `sc` and value step (an `f64`) become `sr`, `sc` and the step's code
/// ([`Writer::step`]: `m · 2^e` with `m` below 2¹² in one LEB128, else the `f64`); the
/// detail layer's base step `Δ` (an `f64`), levels `L` and offset `θ` (a byte each)
/// become `Δ`'s code and the LEB128 of `θ·16 + L`; the correction layer's step (an `f64`)
/// becomes its code. The streams and every other byte are as they were. An encoder that
/// stores steps of 12 significant bits ([`super::bytes::short`]) saves 5 bytes a step, 7
/// for an integer one below 128.
pub(crate) fn shorten(nodes: &[u8], detail: &[u8], layer: Option<&[u8]>) -> [Vec<u8>; 3] {
    let expect = "the encoder's own parts";
    let mut r = Reader::new(nodes, "lattice");
    let mut w = Writer::default();
    w.varint(r.varint().expect(expect));
    w.varint(r.varint().expect(expect));
    w.step(r.f64().expect(expect));
    w.bytes(r.take(r.remaining()).expect(expect));
    let nodes = w.buf;
    let mut r = Reader::new(detail, "detail layer");
    let mut w = Writer::default();
    w.step(r.f64().expect(expect));
    let levels = r.u8().expect(expect);
    let theta = r.u8().expect(expect);
    w.varint(u64::from(theta) * 16 + u64::from(levels));
    w.bytes(r.take(r.remaining()).expect(expect));
    let detail = w.buf;
    let layer = layer.map_or(Vec::new(), |c| {
        let mut r = Reader::new(c, "correction layer");
        let mut w = Writer::default();
        w.step(r.f64().expect(expect));
        w.bytes(r.take(r.remaining()).expect(expect));
        w.buf
    });
    [nodes, detail, layer]
}

/// The parts of a kind-3 payload with their steps long (what [`shorten`] undoes): the
/// layout the lattice, detail and correction decoders read; an empty layer stays empty.
fn lengthen(nodes: &[u8], detail: &[u8], layer: &[u8]) -> Result<[Vec<u8>; 3]> {
    let mut r = Reader::new(nodes, "lattice");
    let mut w = Writer::default();
    w.varint(r.varint()?);
    w.varint(r.varint()?);
    w.f64(r.step()?);
    w.bytes(r.take(r.remaining())?);
    let nodes = w.buf;
    let mut r = Reader::new(detail, "detail layer");
    let mut w = Writer::default();
    w.f64(r.step()?);
    let v = r.varint()?;
    let theta = u8::try_from(v / 16)
        .map_err(|_| Error::corrupt(format!("detail layer: offset {}/64", v / 16)))?;
    w.u8((v % 16) as u8);
    w.u8(theta);
    w.bytes(r.take(r.remaining())?);
    let detail = w.buf;
    let layer = if layer.is_empty() {
        Vec::new()
    } else {
        let mut r = Reader::new(layer, "correction layer");
        let mut w = Writer::default();
        w.f64(r.step()?);
        w.bytes(r.take(r.remaining())?);
        w.buf
    };
    Ok([nodes, detail, layer])
}

/// One tile's payload as written: its kind and bytes.
#[derive(Debug, Clone)]
pub(crate) struct TilePayload {
    pub kind: u8,
    pub bytes: Vec<u8>,
    /// Lattice nodes it holds.
    pub nodes: usize,
}

/// The payload of a tile `cols` wide holding `values`, when given its detail layer's
/// payload (by the run coder) and its correction layer (step, one multiple per cell of the tile, context
/// model); `void` is the tile's void mask.
pub(crate) fn tile_payload(
    values: &LatticeValues,
    detail: Option<&[u8]>,
    layer: Option<(f64, &[i64], Model)>,
    cols: usize,
    void: Option<&[bool]>,
) -> TilePayload {
    let nodes = lattice::encode_lattice(values);
    if let Some(d) = detail {
        let layer =
            layer.map(|(step, k, model)| corrections::encode(step, k, cols, void, values, model));
        let [nodes, d, layer] = shorten(&nodes, d, layer.as_deref());
        let mut w = Writer::default();
        w.varint(nodes.len() as u64);
        w.bytes(&nodes);
        w.varint(d.len() as u64);
        w.bytes(&d);
        w.bytes(&layer);
        return TilePayload {
            kind: PAYLOAD_DETAILED,
            bytes: w.buf,
            nodes: values.values.len(),
        };
    }
    match layer {
        None => TilePayload {
            kind: PAYLOAD_LATTICE,
            bytes: nodes,
            nodes: values.values.len(),
        },
        Some((step, k, model)) => {
            let mut w = Writer::default();
            w.varint(nodes.len() as u64);
            w.bytes(&nodes);
            w.bytes(&corrections::encode(step, k, cols, void, values, model));
            TilePayload {
                kind: PAYLOAD_CORRECTED,
                bytes: w.buf,
                nodes: values.values.len(),
            }
        }
    }
}

/// The context model code of the correction layer of the tile payload of `kind` (the
/// byte after its step), read in place; `None` without a layer or for a payload it cannot
/// parse.
pub(crate) fn payload_layer_model(kind: u8, payload: &[u8]) -> Option<u8> {
    let mut p = Reader::new(payload, "tile payload");
    let mut skip = || -> Result<()> {
        let n = usize::try_from(p.varint()?).map_err(|_| Error::corrupt("length"))?;
        p.take(n).map(|_| ())
    };
    match kind {
        PAYLOAD_CORRECTED => {
            skip().ok()?;
            p.f64().ok()?;
        }
        PAYLOAD_DETAILED => {
            skip().ok()?;
            skip().ok()?;
            if p.remaining() == 0 {
                return None;
            }
            p.step().ok()?;
        }
        _ => return None,
    }
    p.u8().ok()
}

/// The payload of a tile whose cells are all voids.
pub(crate) fn void_payload() -> TilePayload {
    TilePayload {
        kind: PAYLOAD_VOID,
        bytes: Vec::new(),
        nodes: 0,
    }
}

/// A tile read from a file: its cells, its lattice (`None`: voids only) and its
/// correction layer's payload (decoded on demand, with the tile's void mask: it holds one
/// multiple per cell).
#[derive(Debug, Clone)]
pub(crate) struct LatticeTile {
    pub rect: Rect,
    pub values: Option<LatticeValues>,
    /// Its detail layer's payload ([`detail`](super::detail)), decoded on demand.
    pub detail: Option<Vec<u8>>,
    pub corrections: Option<Vec<u8>>,
}

impl LatticeTile {
    /// The correction layer, if any: what it adds to each cell of the tile (0 on voids;
    /// `void` is the tile's mask), [`corrections::offsets`].
    pub(crate) fn layer(&self, void: Option<&[bool]>) -> Result<Option<corrections::Offsets>> {
        match (&self.values, self.corrections.as_deref()) {
            (Some(v), Some(p)) => {
                corrections::decode_offsets(p, self.rect.rows(), self.rect.cols(), void, v)
                    .map(Some)
            }
            _ => Ok(None),
        }
    }

    /// Whether its correction layer predicts its offsets (context models 4 to 6).
    pub(crate) fn predicted(&self) -> bool {
        self.corrections
            .as_deref()
            .and_then(corrections::model_code)
            .is_some_and(|c| c > 3)
    }

    /// Nodes of its lattice.
    pub(crate) fn nodes(&self) -> usize {
        self.values.as_ref().map_or(0, |v| v.values.len())
    }
}

/// The tiles of a version-5 file: the layout (`None` for one tile) and the tiles in
/// row-major order.
pub(crate) struct LatticeParts {
    pub layout: Option<Layout>,
    pub tiles: Vec<LatticeTile>,
}

/// Writes the directory and the payload data of `tiles` (one tile when `layout` is
/// `None`).
pub(crate) fn encode(layout: Option<&Layout>, tiles: &[TilePayload]) -> (Vec<u8>, Vec<u8>) {
    let mut dir = Writer::default();
    match layout {
        None => dir.u8(LAYOUT_WHOLE),
        Some(l) => {
            dir.u8(LAYOUT_GRID);
            dir.varint(l.tiling().size as u64);
        }
    }
    dir.varint(tiles.len() as u64);
    let mut data = Vec::with_capacity(tiles.iter().map(|t| t.bytes.len()).sum());
    for t in tiles {
        dir.u8(t.kind);
        dir.varint(t.bytes.len() as u64);
        data.extend_from_slice(&t.bytes);
    }
    (dir.buf, data)
}

/// The tile side of the directory `dir`: `None` for one tile holding the grid.
pub(crate) fn tile_size(dir: &[u8]) -> Result<Option<usize>> {
    let mut r = Reader::new(dir, "TDIR section");
    match r.u8()? {
        LAYOUT_WHOLE => Ok(None),
        LAYOUT_GRID => Ok(Some(usize::try_from(r.varint()?).unwrap_or(usize::MAX))),
        kind => Err(Error::corrupt(format!("tile layout kind {kind} unknown"))),
    }
}

/// Reads the directory `dir` and the payloads `data` of a file with `header`.
pub(crate) fn decode(header: &Header, dir: &[u8], data: &[u8]) -> Result<LatticeParts> {
    let (rows, cols) = (header.rows, header.cols);
    let mut r = Reader::new(dir, "TDIR section");
    let layout = match r.u8()? {
        LAYOUT_WHOLE => None,
        LAYOUT_GRID => {
            let size = r.varint()?;
            let size = usize::try_from(size)
                .ok()
                .filter(|&s| s >= 16 && s <= rows.max(cols).max(16))
                .ok_or_else(|| Error::corrupt(format!("TDIR: tile size {size}")))?;
            Some(Layout::new(rows, cols, Tiling { size, margin: 0 })?)
        }
        kind => return Err(Error::corrupt(format!("tile layout kind {kind} unknown"))),
    };
    let expected = layout.as_ref().map_or(1, Layout::count);
    let count = r.varint()?;
    if count != expected as u64 {
        return Err(Error::corrupt(format!(
            "TDIR: {count} tiles where the layout has {expected}"
        )));
    }
    // Every entry takes at least 2 bytes of the directory: no more room than it can hold.
    let mut tiles = Vec::with_capacity(expected.min(r.remaining() / 2));
    let mut data = Reader::new(data, "TDAT section");
    for t in 0..expected {
        let rect = layout
            .as_ref()
            .map_or(Rect::whole(rows, cols), |l| l.core(t));
        let kind = r.u8()?;
        let len = usize::try_from(r.varint()?)
            .ok()
            .filter(|&n| n <= data.remaining())
            .ok_or_else(|| Error::corrupt(format!("TDIR: tile {t} runs past TDAT")))?;
        let tile = read_tile(kind, data.take(len)?, rect)?;
        tiles.push(tile);
    }
    if r.remaining() != 0 || data.remaining() != 0 {
        return Err(Error::corrupt(format!(
            "the tile directory leaves {} bytes of TDIR and {} of TDAT unread",
            r.remaining(),
            data.remaining()
        )));
    }
    Ok(LatticeParts { layout, tiles })
}

/// The tile at `rect` from its payload of `kind`.
pub(crate) fn read_tile(kind: u8, payload: &[u8], rect: Rect) -> Result<LatticeTile> {
    let (nodes, layer) = match kind {
        PAYLOAD_VOID => {
            if !payload.is_empty() {
                return Err(Error::corrupt("a tile of voids with a payload"));
            }
            return Ok(LatticeTile {
                rect,
                values: None,
                detail: None,
                corrections: None,
            });
        }
        PAYLOAD_LATTICE => (payload, None),
        PAYLOAD_DETAILED => {
            let mut p = Reader::new(payload, "tile payload");
            let mut part = |what: &str| -> Result<&[u8]> {
                let n = usize::try_from(p.varint()?)
                    .ok()
                    .filter(|&n| n <= p.remaining())
                    .ok_or_else(|| {
                        Error::corrupt(format!("a tile's {what} runs past its payload"))
                    })?;
                p.take(n)
            };
            let nodes = part("lattice")?;
            let detail = part("detail layer")?;
            let rest = p.take(p.remaining())?;
            let [nodes, detail, rest] = lengthen(nodes, detail, rest)?;
            return Ok(LatticeTile {
                rect,
                values: Some(lattice::decode_lattice(&nodes, rect.rows(), rect.cols())?),
                detail: Some(detail),
                corrections: (!rest.is_empty()).then_some(rest),
            });
        }
        PAYLOAD_CORRECTED => {
            let mut p = Reader::new(payload, "tile payload");
            let n = usize::try_from(p.varint()?)
                .ok()
                .filter(|&n| n <= p.remaining())
                .ok_or_else(|| Error::corrupt("a tile's lattice runs past its payload"))?;
            let nodes = p.take(n)?;
            (nodes, Some(p.take(p.remaining())?.to_vec()))
        }
        _ => return Err(Error::corrupt(format!("tile payload kind {kind} unknown"))),
    };
    Ok(LatticeTile {
        rect,
        values: Some(lattice::decode_lattice(nodes, rect.rows(), rect.cols())?),
        detail: None,
        corrections: layer,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::meta::SampleType;

    fn header(rows: usize, cols: usize) -> Header {
        Header {
            format: (1, 0),
            required: 0,
            method: crate::codec::StoredMethod::Lattice,
            layers: crate::codec::Layers::default(),
            rows,
            cols,
            r: 0.01,
            sample_type: SampleType::I16,
            nodata: None,
            points: 0,
        }
    }

    #[test]
    fn directories_that_do_not_match_their_layout_are_refused() {
        let h = header(16_384, 16_384);
        // A million tiles of 16 cells claimed by a directory of four bytes.
        let mut w = Writer::default();
        w.u8(LAYOUT_GRID);
        w.varint(16);
        w.varint(1_048_576);
        assert!(decode(&h, &w.buf, &[]).is_err());
        // A count that is not the layout's, a size under 16, an unknown layout.
        let mut w = Writer::default();
        w.u8(LAYOUT_GRID);
        w.varint(64);
        w.varint(3);
        assert!(decode(&header(100, 100), &w.buf, &[]).is_err());
        for bad in [[LAYOUT_GRID, 8, 1], [7, 1, 1]] {
            assert!(decode(&header(100, 100), &bad, &[]).is_err());
        }
        // A tile of voids with a payload; kinds past 3 are unknown.
        let rect = Rect::whole(20, 20);
        assert!(read_tile(PAYLOAD_VOID, &[1], rect).is_err());
        for kind in 4..=7 {
            assert!(read_tile(kind, &[], rect).is_err());
        }
        let dir = [LAYOUT_WHOLE, 1, PAYLOAD_VOID, 0];
        assert!(decode(&header(20, 20), &dir, &[]).is_ok());
    }

    /// A 20x20 tile's lattice at `step`, a detail payload of base step `delta` and a
    /// correction layer of step `c` (the parts with their steps long).
    fn long_parts(step: f64, delta: f64, c: f64) -> (LatticeValues, Vec<u8>, Vec<u8>) {
        let shape = crate::solver::LatticeShape::covering(20, 20, 5, 5).unwrap();
        let values = LatticeValues {
            shape,
            step,
            values: (0..shape.nodes() as i64)
                .map(|i| (i * 7) % 11 - 5)
                .collect(),
        };
        let mut w = Writer::default();
        w.f64(delta);
        w.u8(2);
        w.u8(0);
        w.bytes(&[0x5a, 0x13, 0x77]);
        let k: Vec<i64> = (0..400).map(|i| i64::from(i % 37 == 0)).collect();
        let layer = corrections::encode(c, &k, 20, None, &values, Model::Blocks);
        (values, w.buf, layer)
    }

    #[test]
    fn short_steps_read_back_as_the_long_parts() {
        let rect = Rect::whole(20, 20);
        for (step, delta, c) in [(43.90625, 88.875, 17.0), (0.1, 1.0 / 3.0, 0.2)] {
            let (values, detail, layer) = long_parts(step, delta, c);
            let short = tile_payload(
                &values,
                Some(&detail),
                Some((
                    c,
                    &(0..400).map(|i| i64::from(i % 37 == 0)).collect::<Vec<_>>(),
                    Model::Blocks,
                )),
                20,
                None,
            );
            assert_eq!(short.kind, PAYLOAD_DETAILED);
            // The parts as the decoders read them, steps long.
            let nodes = lattice::encode_lattice(&values);
            let mut w = Writer::default();
            w.varint(nodes.len() as u64);
            w.bytes(&nodes);
            w.varint(detail.len() as u64);
            w.bytes(&detail);
            w.bytes(&layer);
            let back = read_tile(PAYLOAD_DETAILED, &short.bytes, rect).unwrap();
            assert_eq!(back.values.as_ref(), Some(&values));
            assert_eq!(back.detail, Some(detail.clone()));
            assert_eq!(back.corrections, Some(layer.clone()));
            assert_eq!(
                payload_layer_model(short.kind, &short.bytes),
                corrections::model_code(&layer)
            );
            // Steps of 12 bits save 5 bytes each (the integer correction step 7) and the
            // levels' byte; others are written whole, a byte more each.
            let saved = w.buf.len() as i64 - short.bytes.len() as i64;
            assert_eq!(saved, if c == 17.0 { 5 + 5 + 1 + 7 } else { 1 - 3 });
            let (dir, data) = encode(None, &[short]);
            assert!(decode(&header(20, 20), &dir, &data).is_ok());
        }
    }
}
