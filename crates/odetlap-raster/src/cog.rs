//! Cloud-Optimized GeoTIFF: the layout GDAL's COG driver writes, so that a reader fetches
//! the header, then only the tiles of the window and the overview it shows.
//!
//! - 256 x 256 tiles, deflate (zlib) with a predictor: horizontal differencing for
//!   integers (2), the floating-point byte-plane predictor for floats (3);
//! - overviews by averaging the valid cells of each 2 x 2 block (a void where all four
//!   are void), halving until the smallest fits in one tile;
//! - after the 8-byte header, GDAL's structural metadata ("ghost area":
//!   `LAYOUT=IFDS_BEFORE_DATA`, `BLOCK_ORDER=ROW_MAJOR`, `BLOCK_LEADER=SIZE_AS_UINT4`,
//!   `BLOCK_TRAILER=LAST_4_BYTES_REPEATED`), then every IFD (the full resolution first,
//!   the overviews by decreasing size, each with its out-of-line values), then the tiles:
//!   the smallest overview's first, the full resolution's last, each level's in row
//!   order, each tile preceded by its size (4 bytes) and followed by its last 4 bytes
//!   again. GDAL reports such a file as `LAYOUT=COG`.
//!
//! The georeferencing tags and GDAL_NODATA are those of the plain GeoTIFF writer, on the
//! full-resolution IFD (GDAL_NODATA on every IFD).

use crate::error::{RasterError, Result};
use crate::samples::{format_nodata, output_nodata, to_cells};
use crate::Raster;
use odetlap::meta::tags;
use odetlap::{SampleType, TagValue};
use rayon::prelude::*;
use std::io::Write;

const FMT: &str = "Cloud-Optimized GeoTIFF";
/// Tile side, in cells.
pub(crate) const TILE: usize = 256;
/// zlib level: GDAL's default for DEFLATE.
const LEVEL: u32 = 6;

/// The structural metadata after the header (its first line says how many bytes follow
/// it; the two spaces at the end keep the first IFD on a word boundary).
fn ghost_area() -> Vec<u8> {
    let body = "LAYOUT=IFDS_BEFORE_DATA\nBLOCK_ORDER=ROW_MAJOR\nBLOCK_LEADER=SIZE_AS_UINT4\nBLOCK_TRAILER=LAST_4_BYTES_REPEATED\nKNOWN_INCOMPATIBLE_EDITION=NO\n  ";
    let mut g = format!("GDAL_STRUCTURAL_METADATA_SIZE={:06} bytes\n", body.len()).into_bytes();
    g.extend_from_slice(body.as_bytes());
    g
}

/// One level of the pyramid: its size and its cells as written (voids as nodata or NaN).
struct Level {
    rows: usize,
    cols: usize,
    cells: Vec<f64>,
}

/// The next level: the mean of the valid cells of each 2 x 2 block of `values` (NaN for
/// voids; at the far edges the block's cells that exist).
fn halve(values: &[f64], rows: usize, cols: usize) -> (Vec<f64>, usize, usize) {
    let (r2, c2) = (rows.div_ceil(2), cols.div_ceil(2));
    let mut out = vec![f64::NAN; r2 * c2];
    out.par_chunks_mut(c2).enumerate().for_each(|(i, line)| {
        for (j, o) in line.iter_mut().enumerate() {
            let (mut sum, mut n) = (0.0, 0u32);
            for r in 2 * i..(2 * i + 2).min(rows) {
                for c in 2 * j..(2 * j + 2).min(cols) {
                    let v = values[r * cols + c];
                    if !v.is_nan() {
                        sum += v;
                        n += 1;
                    }
                }
            }
            if n > 0 {
                *o = sum / f64::from(n);
            }
        }
    });
    (out, r2, c2)
}

/// The bytes of one tile: `TILE` rows of `TILE` cells (past the grid's edge, `fill`),
/// little-endian, with the type's predictor applied row by row.
fn tile_bytes(level: &Level, ti: usize, tj: usize, t: SampleType, fill: f64) -> Vec<u8> {
    let size = bytes_of(t);
    let mut out = Vec::with_capacity(TILE * TILE * size);
    let mut row = Vec::with_capacity(TILE);
    for r in ti * TILE..(ti + 1) * TILE {
        row.clear();
        for c in tj * TILE..(tj + 1) * TILE {
            row.push(if r < level.rows && c < level.cols {
                level.cells[r * level.cols + c]
            } else {
                fill
            });
        }
        predicted_row(&row, t, &mut out);
    }
    out
}

fn bytes_of(t: SampleType) -> usize {
    match t {
        SampleType::I16 | SampleType::U16 => 2,
        SampleType::I32 | SampleType::F32 => 4,
        _ => 8,
    }
}

/// A row of cells after the TIFF predictor: integers differenced (wrapping), floats
/// split into byte planes (most significant first) and the bytes differenced.
fn predicted_row(row: &[f64], t: SampleType, out: &mut Vec<u8>) {
    macro_rules! ints {
        ($ty:ty) => {{
            let mut prev: $ty = 0;
            for &v in row {
                let x = v as $ty;
                out.extend_from_slice(&x.wrapping_sub(prev).to_le_bytes());
                prev = x;
            }
        }};
    }
    macro_rules! floats {
        ($ty:ty, $n:expr) => {{
            let w = row.len();
            let start = out.len();
            out.resize(start + w * $n, 0);
            let planes = &mut out[start..];
            for (i, &v) in row.iter().enumerate() {
                let b = (v as $ty).to_be_bytes();
                for (k, &x) in b.iter().enumerate() {
                    planes[k * w + i] = x;
                }
            }
            for k in (1..planes.len()).rev() {
                planes[k] = planes[k].wrapping_sub(planes[k - 1]);
            }
        }};
    }
    match t {
        SampleType::I16 => ints!(i16),
        SampleType::U16 => ints!(u16),
        SampleType::I32 => ints!(i32),
        SampleType::F32 => floats!(f32, 4),
        _ => floats!(f64, 8),
    }
}

fn deflate(raw: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(LEVEL));
    enc.write_all(raw).expect("writing to memory");
    enc.finish().expect("writing to memory")
}

/// A TIFF field: its tag, type and values (little-endian bytes).
struct Field {
    tag: u16,
    kind: u16,
    count: u32,
    bytes: Vec<u8>,
}

impl Field {
    fn shorts(tag: u16, v: &[u16]) -> Field {
        Field {
            tag,
            kind: 3,
            count: v.len() as u32,
            bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
    fn longs(tag: u16, v: &[u32]) -> Field {
        Field {
            tag,
            kind: 4,
            count: v.len() as u32,
            bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
    fn doubles(tag: u16, v: &[f64]) -> Field {
        Field {
            tag,
            kind: 12,
            count: v.len() as u32,
            bytes: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
    fn ascii(tag: u16, s: &str) -> Field {
        let mut bytes = s.as_bytes().to_vec();
        bytes.push(0);
        Field {
            tag,
            kind: 2,
            count: bytes.len() as u32,
            bytes,
        }
    }
}

/// The size of an IFD of `fields` with its out-of-line values (each on a word boundary).
fn ifd_size(fields: &[Field]) -> usize {
    2 + 12 * fields.len()
        + 4
        + fields
            .iter()
            .filter(|f| f.bytes.len() > 4)
            .map(|f| f.bytes.len().next_multiple_of(2))
            .sum::<usize>()
}

/// Writes the IFD of `fields` (sorted by tag) at `at`, its out-of-line values after it,
/// pointing on to the IFD at `next` (0: the last).
fn write_ifd(out: &mut Vec<u8>, fields: &[Field], next: u32) -> Result<()> {
    let at = out.len();
    let mut extra = at + 2 + 12 * fields.len() + 4;
    let mut tail = Vec::new();
    out.extend_from_slice(&(fields.len() as u16).to_le_bytes());
    for f in fields {
        out.extend_from_slice(&f.tag.to_le_bytes());
        out.extend_from_slice(&f.kind.to_le_bytes());
        out.extend_from_slice(&f.count.to_le_bytes());
        if f.bytes.len() <= 4 {
            let mut v = f.bytes.clone();
            v.resize(4, 0);
            out.extend_from_slice(&v);
        } else {
            out.extend_from_slice(&offset(extra)?.to_le_bytes());
            tail.extend_from_slice(&f.bytes);
            if f.bytes.len() % 2 == 1 {
                tail.push(0);
            }
            extra += f.bytes.len().next_multiple_of(2);
        }
    }
    out.extend_from_slice(&next.to_le_bytes());
    out.extend_from_slice(&tail);
    debug_assert_eq!(out.len() - at, ifd_size(fields));
    Ok(())
}

fn offset(x: usize) -> Result<u32> {
    u32::try_from(x)
        .map_err(|_| RasterError::unsupported(FMT, "a file over 4 GiB (BigTIFF is not written)"))
}

/// Appends `raster` as a Cloud-Optimized GeoTIFF (see the module docs) to `dest`.
pub(crate) fn write(raster: &Raster, dest: &mut Vec<u8>) -> Result<()> {
    let grid = &raster.grid;
    let meta = &raster.meta;
    let t = meta.sample_type;
    let (bits, format) = crate::geotiff::bits_and_format(t, FMT)?;
    let has_voids = grid.values().iter().any(|v| v.is_nan());
    let nodata = output_nodata(meta, has_voids);
    let fill = nodata.map_or(0.0, |nd| t.represent(nd));
    // The pyramid: the full resolution, then halved until one tile holds it.
    let mut levels = vec![Level {
        rows: grid.rows(),
        cols: grid.cols(),
        cells: to_cells(grid.values(), t, nodata),
    }];
    // Each level halves the one before (the grid's own values first, not a copy).
    let mut last: Option<Vec<f64>> = None;
    let (mut rows, mut cols) = (grid.rows(), grid.cols());
    while rows > TILE || cols > TILE {
        let (v, r, c) = halve(last.as_deref().unwrap_or(grid.values()), rows, cols);
        levels.push(Level {
            rows: r,
            cols: c,
            cells: to_cells(&v, t, nodata),
        });
        (last, rows, cols) = (Some(v), r, c);
    }
    drop(last);
    // Every level's tiles, compressed.
    let tiles: Vec<Vec<Vec<u8>>> = levels
        .iter()
        .map(|l| {
            let (tr, tc) = (l.rows.div_ceil(TILE), l.cols.div_ceil(TILE));
            (0..tr * tc)
                .into_par_iter()
                .map(|k| deflate(&tile_bytes(l, k / tc, k % tc, t, fill)))
                .collect()
        })
        .collect();
    let predictor = if t.is_integer() { 2 } else { 3 };
    // The fields of each level, with the tiles' offsets to be filled in.
    let fields_of = |k: usize, offsets: &[u32]| -> Vec<Field> {
        let l = &levels[k];
        let counts: Vec<u32> = tiles[k].iter().map(|d| d.len() as u32).collect();
        let mut f = vec![
            Field::longs(254, &[u32::from(k > 0)]),
            Field::longs(256, &[l.cols as u32]),
            Field::longs(257, &[l.rows as u32]),
            Field::shorts(258, &[bits]),
            Field::shorts(259, &[8]),
            Field::shorts(262, &[1]),
            Field::shorts(277, &[1]),
            Field::shorts(284, &[1]),
            Field::shorts(317, &[predictor]),
            Field::shorts(322, &[TILE as u16]),
            Field::shorts(323, &[TILE as u16]),
            Field::longs(324, offsets),
            Field::longs(325, &counts),
            Field::shorts(339, &[format]),
        ];
        if k == 0 {
            for tag in &meta.georef {
                f.push(match &tag.value {
                    TagValue::Shorts(v) => Field::shorts(tag.code, v),
                    TagValue::Doubles(v) => Field::doubles(tag.code, v),
                    TagValue::Ascii(s) => Field::ascii(tag.code, s),
                });
            }
        }
        if let Some(nd) = nodata {
            f.push(Field::ascii(tags::GDAL_NODATA, &format_nodata(nd)));
        }
        f.sort_by_key(|f| f.tag);
        f
    };
    let mut ghost = ghost_area();
    // TIFF structures start on a word boundary.
    if ghost.len() % 2 == 1 {
        ghost.push(b' ');
    }
    let first_ifd = 8 + ghost.len();
    let sizes: Vec<usize> = (0..levels.len())
        .map(|k| ifd_size(&fields_of(k, &vec![0; tiles[k].len()])))
        .collect();
    let data_start = first_ifd + sizes.iter().sum::<usize>();
    // Tile offsets: the smallest level first; each tile after its 4-byte leader.
    let mut offsets: Vec<Vec<u32>> = vec![Vec::new(); levels.len()];
    let mut at = data_start;
    for k in (0..levels.len()).rev() {
        for d in &tiles[k] {
            offsets[k].push(offset(at + 4)?);
            at += 4 + d.len() + 4;
        }
    }
    offset(at)?;
    // Offsets count from the file's first byte: built apart, then appended.
    let mut out = Vec::with_capacity(at);
    out.extend_from_slice(b"II*\0");
    out.extend_from_slice(&offset(first_ifd)?.to_le_bytes());
    out.extend_from_slice(&ghost);
    let mut next = first_ifd;
    for k in 0..levels.len() {
        next += sizes[k];
        let link = if k + 1 < levels.len() {
            offset(next)?
        } else {
            0
        };
        write_ifd(&mut out, &fields_of(k, &offsets[k]), link)?;
    }
    debug_assert_eq!(out.len(), data_start);
    for level in tiles.iter().rev() {
        for d in level {
            out.extend_from_slice(&(d.len() as u32).to_le_bytes());
            out.extend_from_slice(d);
            out.extend_from_slice(&d[d.len() - 4..]);
        }
    }
    dest.append(&mut out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use odetlap::{Grid, RasterMeta};

    fn u16_at(b: &[u8], at: usize) -> u16 {
        u16::from_le_bytes([b[at], b[at + 1]])
    }
    fn u32_at(b: &[u8], at: usize) -> u32 {
        u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
    }

    /// An IFD's fields: tag, values as u32 where they are SHORT or LONG.
    type Fields = Vec<(u16, Vec<u32>)>;

    /// Each IFD of a little-endian classic TIFF: its offset and its fields.
    fn ifds(b: &[u8]) -> Vec<(usize, Fields)> {
        let mut out = Vec::new();
        let mut at = u32_at(b, 4) as usize;
        while at != 0 {
            let n = usize::from(u16_at(b, at));
            let mut fields = Vec::new();
            for e in 0..n {
                let p = at + 2 + 12 * e;
                let (tag, kind, count) =
                    (u16_at(b, p), u16_at(b, p + 2), u32_at(b, p + 4) as usize);
                let size = match kind {
                    3 => 2,
                    4 => 4,
                    _ => {
                        fields.push((tag, Vec::new()));
                        continue;
                    }
                };
                let base = if size * count <= 4 {
                    p + 8
                } else {
                    u32_at(b, p + 8) as usize
                };
                let v = (0..count)
                    .map(|i| {
                        let q = base + i * size;
                        if size == 2 {
                            u32::from(u16_at(b, q))
                        } else {
                            u32_at(b, q)
                        }
                    })
                    .collect();
                fields.push((tag, v));
            }
            out.push((at, fields));
            at = u32_at(b, at + 2 + 12 * n) as usize;
        }
        out
    }

    fn field(f: &[(u16, Vec<u32>)], tag: u16) -> &[u32] {
        &f.iter().find(|(t, _)| *t == tag).unwrap().1
    }

    fn raster(rows: usize, cols: usize, t: SampleType) -> Raster {
        let v = (0..rows * cols)
            .map(|i| {
                let (r, c) = (i / cols, i % cols);
                if (r / 7 + c / 5) % 23 == 3 {
                    f64::NAN
                } else {
                    300.0 + 2.5 * (r as f64 / 9.0).sin() * c as f64 - 0.37 * r as f64
                }
            })
            .collect();
        let mut meta = RasterMeta::new(t);
        meta.nodata = Some(-9999.0);
        meta.georef = crate::GeoTransform {
            x0: 500_000.0,
            dx: 30.0,
            rx: 0.0,
            y0: 4_000_000.0,
            ry: 0.0,
            dy: -30.0,
        }
        .to_tags(&crate::georef::projected_keys(32611), false);
        Raster {
            grid: Grid::new(rows, cols, v).unwrap(),
            meta,
        }
    }

    #[test]
    fn the_layout_is_gdal_s_cog_layout() {
        for t in [SampleType::I16, SampleType::F32] {
            let r = raster(600, 530, t);
            let mut b = Vec::new();
            write(&r, &mut b).unwrap();
            // The structural metadata right after the header, the first IFD after it.
            let head = String::from_utf8_lossy(&b[8..200]).into_owned();
            assert!(head.starts_with("GDAL_STRUCTURAL_METADATA_SIZE="), "{head}");
            let size: usize = head[30..36].parse().unwrap();
            let ifd = ifds(&b);
            let expected = (8 + 43 + size).next_multiple_of(2);
            assert_eq!(ifd[0].0, expected);
            for flag in [
                "LAYOUT=IFDS_BEFORE_DATA",
                "BLOCK_ORDER=ROW_MAJOR",
                "BLOCK_LEADER=SIZE_AS_UINT4",
                "BLOCK_TRAILER=LAST_4_BYTES_REPEATED",
            ] {
                assert!(head[43..43 + size].contains(flag), "{flag}");
            }
            // 600x530, 300x265, 150x133: halved until one tile holds it.
            let dims: Vec<(u32, u32)> = ifd
                .iter()
                .map(|(_, f)| (field(f, 257)[0], field(f, 256)[0]))
                .collect();
            assert_eq!(dims, [(600, 530), (300, 265), (150, 133)]);
            let firsts: Vec<u32> = ifd.iter().map(|(_, f)| field(f, 324)[0]).collect();
            // Every IFD before every tile; the smallest level's tiles first.
            assert!(ifd.windows(2).all(|w| w[0].0 < w[1].0));
            assert!(ifd.iter().all(|(at, _)| (*at as u32) < firsts[2]));
            assert!(firsts[2] < firsts[1] && firsts[1] < firsts[0]);
            for (k, (_, f)) in ifd.iter().enumerate() {
                assert_eq!(field(f, 254), [u32::from(k > 0)]);
                assert_eq!((field(f, 322), field(f, 323)), (&[256][..], &[256][..]));
                assert_eq!(field(f, 259), [8]);
                assert_eq!(field(f, 317), [if t.is_integer() { 2 } else { 3 }]);
                let (offs, counts) = (field(f, 324), field(f, 325));
                let (r, c) = (field(f, 257)[0] as usize, field(f, 256)[0] as usize);
                assert_eq!(offs.len(), r.div_ceil(256) * c.div_ceil(256));
                // Row order within the level; each tile between its size and its last
                // four bytes again.
                assert!(offs.windows(2).all(|w| w[0] < w[1]));
                for (&o, &n) in offs.iter().zip(counts) {
                    let (o, n) = (o as usize, n as usize);
                    assert_eq!(u32_at(&b, o - 4) as usize, n);
                    assert_eq!(b[o + n - 4..o + n], b[o + n..o + n + 4]);
                }
            }
            // The full resolution reads back as the plain GeoTIFF writer's cells.
            let back = crate::read(&b, "x.tif").unwrap();
            let mut plain = Vec::new();
            crate::write(&r, crate::Format::GeoTiff, &mut plain).unwrap();
            let plain = crate::read(&plain, "p.tif").unwrap();
            assert_eq!(back.meta, plain.meta);
            assert!(back
                .grid
                .values()
                .iter()
                .zip(plain.grid.values())
                .all(|(a, b)| a == b || (a.is_nan() && b.is_nan())));
            // The first overview: the mean of each 2x2 block's valid cells.
            let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(&b)).unwrap();
            dec.next_image().unwrap();
            let ov: Vec<f64> = match dec.read_image().unwrap() {
                tiff::decoder::DecodingResult::I16(v) => v.iter().map(|&x| f64::from(x)).collect(),
                tiff::decoder::DecodingResult::F32(v) => v.iter().map(|&x| f64::from(x)).collect(),
                _ => unreachable!(),
            };
            let g = &r.grid;
            for (i, j) in [(0, 0), (17, 131), (299, 264), (150, 5)] {
                let cells: Vec<f64> = [(0, 0), (0, 1), (1, 0), (1, 1)]
                    .iter()
                    .filter(|(a, b)| 2 * i + a < 600 && 2 * j + b < 530)
                    .map(|(a, b)| g.get(2 * i + a, 2 * j + b))
                    .filter(|v| !v.is_nan())
                    .collect();
                let got = ov[i * 265 + j];
                if cells.is_empty() {
                    assert_eq!(got, -9999.0, "({i}, {j}): a void block");
                } else {
                    let mean = cells.iter().sum::<f64>() / cells.len() as f64;
                    assert!(
                        (got - t.represent(mean)).abs() < 1e-3,
                        "({i}, {j}): {got} {mean}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_grid_within_one_tile_has_no_overviews() {
        let r = raster(100, 256, SampleType::I16);
        let mut b = Vec::new();
        write(&r, &mut b).unwrap();
        let ifd = ifds(&b);
        assert_eq!(ifd.len(), 1);
        assert_eq!(field(&ifd[0].1, 324).len(), 1);
        let back = crate::read(&b, "x.tif").unwrap();
        assert_eq!(back.grid.void_mask(), r.grid.void_mask());
    }
}
