//! The five point-coding schemes of the paper's section 5.
//!
//! The point set is an n x 3 matrix (x = row, y = column, z = quantised elevation). A
//! scheme sorts it on {x, y} (row-major order) or on {z}, optionally replaces the {x, y}
//! and/or {z} columns by differences from the previous row ("linear prediction"), and the
//! columns are bzip2-compressed together as one stream.
//!
//! Position prediction codes the row-major key `k = x·cols + y` of each point as its
//! difference from the previous point's key: for the {x, y} sort that is the gap between
//! consecutive points, the delta of the sorted {x, y} pairs taken as one key. Without
//! prediction, x and y are stored as two columns. Measured on the six shared 400x400 tiles
//! (1000 points, default run): separate per-column deltas of x and y in two bzip2 streams
//! took 3,372-3,561 bytes of point data, key gaps in one stream 2,803-2,989.
//!
//! Each column is written as one width byte `w` (1 to 8) and then its n values as w
//! byte planes, most significant plane first, which bzip2 compresses better than
//! interleaved or variable-length integers (measured: 6-10% smaller than LEB128).
//! Signed columns (deltas, elevations) are zigzag-mapped first.

use crate::codec::bytes::{bunzip2, bzip2, Reader};
use crate::error::{Error, Result};
use crate::research::points::PointSet;

pub use crate::config::research::PointScheme;

pub(crate) fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}
pub(crate) fn unzigzag(u: u64) -> i64 {
    ((u >> 1) as i64) ^ -((u & 1) as i64)
}

/// Differences from the previous value (the first from 0), zigzag-mapped.
fn deltas(col: &[i64]) -> Vec<u64> {
    let mut prev = 0i64;
    col.iter()
        .map(|&v| {
            let d = zigzag(v.wrapping_sub(prev));
            prev = v;
            d
        })
        .collect()
}

/// Appends a column: width byte, then byte planes, most significant first.
pub(crate) fn put_column(out: &mut Vec<u8>, col: &[u64]) {
    let max = col.iter().copied().max().unwrap_or(0);
    let width = ((64 - max.leading_zeros() as usize).div_ceil(8)).max(1);
    out.push(width as u8);
    for plane in (0..width).rev() {
        out.extend(col.iter().map(|&v| (v >> (8 * plane)) as u8));
    }
}

pub(crate) fn get_column(r: &mut Reader<'_>, n: usize) -> Result<Vec<u64>> {
    let width = r.u8()? as usize;
    if !(1..=8).contains(&width) {
        return Err(Error::corrupt(format!("point column width {width}")));
    }
    let bytes = r.take(
        n.checked_mul(width)
            .ok_or_else(|| Error::corrupt("point column too long"))?,
    )?;
    let mut col = vec![0u64; n];
    for plane in bytes.chunks_exact(n.max(1)).take(width) {
        for (v, &b) in col.iter_mut().zip(plane) {
            *v = (*v << 8) | b as u64;
        }
    }
    Ok(col)
}

/// The raw (uncompressed) columns of a point set and the split between positions and
/// values: `(stream, position bytes)`.
pub(crate) fn raw_columns(points: &PointSet, cols: usize, scheme: PointScheme) -> (Vec<u8>, usize) {
    let mut order: Vec<usize> = (0..points.len()).collect();
    if scheme.sort_on_z() {
        let q = points.quantised();
        order.sort_by_key(|&k| (q[k], points.cells()[k]));
    }
    let cell = |k: usize| points.cells()[k] as i64;
    let mut out = Vec::new();
    if scheme.delta_xy() {
        let keys: Vec<i64> = order.iter().map(|&k| cell(k)).collect();
        put_column(&mut out, &deltas(&keys));
    } else {
        let xs: Vec<u64> = order
            .iter()
            .map(|&k| (cell(k) / cols as i64) as u64)
            .collect();
        let ys: Vec<u64> = order
            .iter()
            .map(|&k| (cell(k) % cols as i64) as u64)
            .collect();
        put_column(&mut out, &xs);
        put_column(&mut out, &ys);
    }
    let position_bytes = out.len();
    let zs: Vec<i64> = order.iter().map(|&k| points.quantised()[k]).collect();
    if scheme.delta_z() {
        put_column(&mut out, &deltas(&zs));
    } else {
        put_column(&mut out, &zs.iter().map(|&z| zigzag(z)).collect::<Vec<_>>());
    }
    (out, position_bytes)
}

/// The compressed point stream of `points` in a grid of `cols` columns.
pub(crate) fn encode_points(points: &PointSet, cols: usize, scheme: PointScheme) -> Vec<u8> {
    bzip2(&raw_columns(points, cols, scheme).0)
}

/// Bytes the positions and the values would take compressed each on its own (for
/// reports; the file holds them in one stream).
pub(crate) fn split_sizes(points: &PointSet, cols: usize, scheme: PointScheme) -> (usize, usize) {
    let (raw, pos) = raw_columns(points, cols, scheme);
    (bzip2(&raw[..pos]).len(), bzip2(&raw[pos..]).len())
}

/// Decodes `n` points of a `rows` x `cols` grid from the stream of [`encode_points`].
pub(crate) fn decode_points(
    data: &[u8],
    n: usize,
    rows: usize,
    cols: usize,
    scheme: PointScheme,
    z_step: f64,
) -> Result<PointSet> {
    let raw = bunzip2(data, raw_bound(n), "point stream")?;
    let mut r = Reader::new(&raw, "point stream");
    let points = parse_points(&mut r, n, rows, cols, scheme, z_step)?;
    if r.remaining() != 0 {
        return Err(Error::corrupt("point stream: trailing bytes"));
    }
    Ok(points)
}

/// Most bytes the raw columns of `n` points take (three columns of at most 8 bytes a
/// point, each with its width byte).
pub(crate) fn raw_bound(n: usize) -> usize {
    n.saturating_mul(24).saturating_add(3)
}

/// Parses `n` points of a `rows` x `cols` grid from raw columns (as [`raw_columns`] makes
/// them) at the reader's position, leaving it after them.
pub(crate) fn parse_points(
    r: &mut Reader<'_>,
    n: usize,
    rows: usize,
    cols: usize,
    scheme: PointScheme,
    z_step: f64,
) -> Result<PointSet> {
    let cells_total = (rows * cols) as i64;
    let keys: Vec<i64> = if scheme.delta_xy() {
        let mut prev = 0i64;
        get_column(r, n)?
            .into_iter()
            .map(|d| {
                prev = prev.wrapping_add(unzigzag(d));
                prev
            })
            .collect()
    } else {
        let xs = get_column(r, n)?;
        let ys = get_column(r, n)?;
        xs.iter()
            .zip(&ys)
            .map(|(&x, &y)| {
                if x >= rows as u64 || y >= cols as u64 {
                    -1
                } else {
                    (x * cols as u64 + y) as i64
                }
            })
            .collect()
    };
    let zcol = get_column(r, n)?;
    let zs: Vec<i64> = if scheme.delta_z() {
        let mut prev = 0i64;
        zcol.into_iter()
            .map(|d| {
                prev = prev.wrapping_add(unzigzag(d));
                prev
            })
            .collect()
    } else {
        zcol.into_iter().map(unzigzag).collect()
    };
    let mut pts: Vec<(usize, i64)> = Vec::with_capacity(n);
    for (k, (&key, &z)) in keys.iter().zip(&zs).enumerate() {
        if !(0..cells_total).contains(&key) {
            return Err(Error::corrupt(format!(
                "point {k} is outside the {rows}x{cols} grid"
            )));
        }
        if z.unsigned_abs() > i32::MAX as u64 {
            return Err(Error::corrupt(format!("point {k} value {z} out of range")));
        }
        pts.push((key as usize, z));
    }
    pts.sort_unstable_by_key(|p| p.0);
    if pts.windows(2).any(|w| w[0].0 == w[1].0) {
        return Err(Error::corrupt("a cell is stored twice"));
    }
    let (cells, values) = pts.into_iter().unzip();
    PointSet::new(cells, values, z_step)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> PointSet {
        let cells: Vec<usize> = (0..300)
            .map(|i| i * 37 % 5000)
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let values: Vec<i64> = cells
            .iter()
            .map(|&c| ((c * 7919) % 2000) as i64 - 300)
            .collect();
        PointSet::new(cells, values, 0.5).unwrap()
    }

    #[test]
    fn every_scheme_round_trips() {
        let p = sample();
        for s in PointScheme::ALL {
            let e = encode_points(&p, 100, s);
            let back = decode_points(&e, p.len(), 50, 100, s, 0.5).unwrap();
            assert_eq!(back, p, "scheme {}", s.number());
        }
    }

    #[test]
    fn wide_values_round_trip() {
        let p = PointSet::new(
            vec![0, 70_000, 4_000_000],
            vec![-2_000_000_000, 5, 2_000_000_000],
            1.0,
        )
        .unwrap();
        for s in PointScheme::ALL {
            let e = encode_points(&p, 2000, s);
            assert_eq!(decode_points(&e, 3, 2001, 2000, s, 1.0).unwrap(), p);
        }
    }

    #[test]
    fn out_of_grid_points_are_corrupt() {
        let p = PointSet::new(vec![10, 99], vec![1, 2], 1.0).unwrap();
        for s in PointScheme::ALL {
            let e = encode_points(&p, 10, s);
            assert!(decode_points(&e, 2, 10, 10, s, 1.0).is_ok());
            assert!(
                decode_points(&e, 2, 9, 10, s, 1.0).is_err(),
                "scheme {}",
                s.number()
            );
            assert!(decode_points(&e, 3, 10, 10, s, 1.0).is_err());
        }
    }

    #[test]
    fn split_sizes_are_reported() {
        let (xy, z) = split_sizes(&sample(), 100, PointScheme::default());
        assert!(xy > 0 && z > 0);
    }
}
