//! The checks of every fuzz target, shared with the normal tests that replay
//! `regressions/` (`crates/odetlap-cli/tests/cli/fuzz_regressions.rs` includes this file).
//! Each panics when the property fails and returns quietly otherwise.

use odetlap::{
    inspect, represent, CompressConfig, DecodeLimits, Grid, LatticeParams, Method, RasterMeta,
    SampleType, Tiles, Tiling,
};

/// Any file this build reads, decoded (research containers with the `research` feature).
fn decompress(data: &[u8], limits: &DecodeLimits) -> odetlap::Result<odetlap::Decompressed> {
    #[cfg(feature = "research")]
    return odetlap::research::decompress(data, limits);
    #[cfg(not(feature = "research"))]
    odetlap::decompress_with(data, limits)
}

/// The file of `grid` under `config`, whatever its method.
fn compress(grid: &Grid, meta: &RasterMeta, config: &CompressConfig) -> odetlap::Result<Vec<u8>> {
    #[cfg(feature = "research")]
    return odetlap::research::compress(grid, meta, config, &mut |_| {}).map(|c| c.bytes);
    #[cfg(not(feature = "research"))]
    odetlap::compress_with(grid, meta, config).map(|c| c.bytes)
}

fn decode_once(data: &[u8]) {
    // Small grids keep each run fast; the limit itself is under test too.
    let limits = DecodeLimits {
        max_cells: 1 << 16,
        ..Default::default()
    };
    if let Ok(d) = decompress(data, &limits) {
        let info = inspect(data).expect("a file that decodes can be inspected");
        assert_eq!(d.grid.rows(), info.header.rows);
        assert_eq!(d.grid.cols(), info.header.cols);
    }
}

/// The `.odtl` decoder on `data` as it is and with its length field and checksum made
/// right (a format-1 file, or a research container's fixed header), so mutations reach
/// the section parsers: an error or a grid of the header's shape.
pub fn decode(data: &[u8]) {
    decode_once(data);
    if data.len() >= 16 && data[..8] == odetlap::codec::MAGIC {
        decode_once(&with_compact_length(data));
    } else if data.len() >= 64 {
        let mut fixed = data.to_vec();
        let n = fixed.len();
        fixed[12..20].copy_from_slice(&(n as u64).to_le_bytes());
        let crc = crc32fast::hash(&fixed[..n - 4]);
        fixed[n - 4..].copy_from_slice(&crc.to_le_bytes());
        decode_once(&fixed);
    }
}

/// A format-1 file's bytes with the LEB128 length after the required features and the
/// checksum made right (the length counts its own bytes, so it is rewritten until it
/// holds).
pub fn with_compact_length(data: &[u8]) -> Vec<u8> {
    let n = data.len();
    // The end of the LEB128 starting at `i` (at most `n - 4`).
    let end = |mut i: usize| {
        while i < n - 4 && data[i] & 0x80 != 0 {
            i += 1;
        }
        (i + 1).min(n - 4)
    };
    let after_flags = end(10);
    let after_length = end(after_flags);
    let (head, rest) = (&data[..after_flags], &data[after_length..n - 4]);
    let leb = |mut v: u64| {
        let mut out = Vec::new();
        loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                out.push(b);
                return out;
            }
            out.push(b | 0x80);
        }
    };
    let mut total = head.len() + 1 + rest.len() + 4;
    while head.len() + leb(total as u64).len() + rest.len() + 4 != total {
        total = head.len() + leb(total as u64).len() + rest.len() + 4;
    }
    let mut fixed = [head, &leb(total as u64), rest].concat();
    let crc = crc32fast::hash(&fixed);
    fixed.extend_from_slice(&crc.to_le_bytes());
    fixed
}

/// A raster reader (the format from `file_name`): an error or rows x cols values.
pub fn raster(data: &[u8], file_name: &str) {
    if let Ok(r) = odetlap_raster::read(data, file_name) {
        assert_eq!(r.grid.values().len(), r.grid.rows() * r.grid.cols());
    }
}

/// The readers of the formats read only (DTED, USGS DEM, raw bands with a `.hdr`). The
/// first byte picks one (`% 3`); for a raw band the next two (little-endian) say how many
/// of the following bytes are its `.hdr`, the rest its cells.
pub fn native(data: &[u8]) {
    let Some((&head, rest)) = data.split_first() else {
        return;
    };
    let read = match head % 3 {
        0 => odetlap_raster::read(rest, "fuzz.dt1"),
        1 => odetlap_raster::read(rest, "fuzz.dem"),
        _ => {
            if rest.len() < 2 {
                return;
            }
            let n = (usize::from(u16::from_le_bytes([rest[0], rest[1]]))).min(rest.len() - 2);
            let (hdr, cells) = rest[2..].split_at(n);
            odetlap_raster::read_with(cells, "fuzz.bil", &mut |ext| {
                (ext == "hdr").then(|| hdr.to_vec())
            })
        }
    };
    if let Ok(r) = read {
        assert_eq!(r.grid.values().len(), r.grid.rows() * r.grid.cols());
    }
}

/// `.hgt` reading with any name and length. The first byte says how long the name is (up
/// to 15 bytes, then `.hgt`); if its top bit is set the rest is repeated to the length of
/// a 1201x1201 tile, so the fuzzer reaches the reading of cells too.
pub fn hgt(data: &[u8]) {
    let Some((&head, rest)) = data.split_first() else {
        return;
    };
    let n = ((head & 0x0f) as usize).min(rest.len());
    let name = format!("{}.hgt", String::from_utf8_lossy(&rest[..n]));
    let body = &rest[n..];
    let full: Vec<u8>;
    let bytes = if head & 0x80 != 0 && !body.is_empty() {
        full = body.iter().copied().cycle().take(1201 * 1201 * 2).collect();
        &full[..]
    } else {
        body
    };
    if let Ok(r) = odetlap_raster::read(bytes, &name) {
        assert_eq!(r.grid.values().len(), r.grid.rows() * r.grid.cols());
        assert_eq!(bytes.len(), r.grid.values().len() * 2);
    }
}

/// A small grid compressed then decompressed: shape and voids come back, and with an
/// error bound every valid cell is within it.
///
/// Input: rows (2..=17), columns (2..=17), a flags byte (bit 0: int16 rather than
/// float32; bit 1: bound the error; bit 2: tile the grid), the bound, then two bytes a
/// cell (i16, little-endian; -32768 is a void).
pub fn roundtrip(data: &[u8]) {
    let [r, c, flags, bound, cells @ ..] = data else {
        return;
    };
    let (rows, cols) = (2 + (*r as usize) % 16, 2 + (*c as usize) % 16);
    if cells.len() < rows * cols * 2 {
        return;
    }
    let t = if flags & 1 != 0 {
        SampleType::I16
    } else {
        SampleType::F32
    };
    let grid = Grid::from_fn(rows, cols, |i, j| {
        let k = 2 * (i * cols + j);
        match i16::from_le_bytes([cells[k], cells[k + 1]]) {
            -32768 => f64::NAN,
            v => v as f64 * if t == SampleType::I16 { 1.0 } else { 0.37 },
        }
    });
    let valid = grid.values().iter().filter(|v| !v.is_nan()).count();
    let grid = represent(&grid, t);
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(t)
    };
    // The paper's points with the research feature, else a lattice of that many nodes.
    #[cfg(feature = "research")]
    let base = CompressConfig::paper();
    #[cfg(not(feature = "research"))]
    let base = CompressConfig::lattice();
    let mut config = base.with_points((valid / 3).max(1)).unwrap();
    let max_error = (flags & 2 != 0).then_some(0.5 + *bound as f64);
    let tiled = flags & 4 != 0;
    if let Some(e) = max_error {
        // The fitted method does not tile: a bound on tiles is the lattice method's,
        // whose tiles do not overlap.
        if tiled {
            config = config
                .with_method(Method::Lattice(LatticeParams::default()))
                .unwrap();
        }
        config = config.with_max_error(e).unwrap();
    }
    if tiled {
        let margin = if max_error.is_some() || !cfg!(feature = "research") {
            0
        } else {
            4
        };
        config = config
            .with_tiles(Tiles::Always(Tiling::new(16, margin).unwrap()))
            .unwrap();
    }
    let out = match compress(&grid, &meta, &config) {
        Ok(out) => out,
        // A grid with no valid cell has nothing to store; that is the only refusal.
        Err(e) => {
            assert_eq!(
                valid, 0,
                "compress refused a grid with {valid} valid cells: {e}"
            );
            return;
        }
    };
    let back = decompress(&out, &DecodeLimits::default()).expect("own file decodes");
    assert_eq!((back.grid.rows(), back.grid.cols()), (rows, cols));
    for (i, (a, b)) in grid.values().iter().zip(back.grid.values()).enumerate() {
        assert_eq!(a.is_nan(), b.is_nan(), "cell {i}: void {a} against {b}");
        if let (Some(e), false) = (max_error, a.is_nan()) {
            assert!(
                (a - b).abs() <= e + 1e-9,
                "cell {i}: {a} against {b}, bound {e}"
            );
        }
    }
}
