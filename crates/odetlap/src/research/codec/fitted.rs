//! Format version 3: a lattice of points plus extra points, with fitted values, coded by
//! context-adaptive range coding; and an optional correction layer that bounds the error.
//!
//! `FITD` payload: `u32` lattice rows `mr`, `u32` lattice columns `mc`, then one range-coded
//! stream (see `docs/format.md`):
//! 1. the values of the lattice nodes on valid cells, node rows top to bottom, each
//!    predicted from its decoded west, north and north-west nodes (W + N − NW);
//! 2. for every valid cell off the lattice, in row-major order, a flag: is it a point;
//! 3. the value of each such extra point, predicted by bilinear interpolation of the
//!    lattice values around it.
//!
//! `CORR` payload: `f64` step `s`, then one range-coded stream of one integer `k` per valid
//! cell in row-major order; the decoded cell is the solved value plus `k·s`.

use crate::codec::bytes::{Reader, Writer};
use crate::codec::entropy::{BitModel, Decoder, Encoder, IntModel};
use crate::codec::lattice::predict;
use crate::error::{Error, Result};
use crate::research::points::PointSet;

/// Contexts of the roughness buckets.
const BUCKETS: usize = 4;

fn bucket(v: u64) -> usize {
    crate::codec::entropy::bucket(v, &[0, 2, 6])
}

/// Row (or column) of lattice line `i` of `m` lines across `n` cells.
pub(crate) fn place(i: usize, m: usize, n: usize) -> usize {
    if m <= 1 {
        0
    } else {
        ((i * (n - 1)) as f64 / (m - 1) as f64).round() as usize
    }
}

/// A lattice of `mr` x `mc` nodes spread over a `rows` x `cols` grid, corners included.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Lattice {
    pub mr: usize,
    pub mc: usize,
    pub rows: usize,
    pub cols: usize,
}

impl Lattice {
    /// Checks `2 <= mr <= rows` and `2 <= mc <= cols` (so nodes are distinct).
    pub(crate) fn new(mr: usize, mc: usize, rows: usize, cols: usize) -> Result<Self> {
        if !(2..=rows).contains(&mr) || !(2..=cols).contains(&mc) {
            return Err(Error::config(format!(
                "a lattice of {mr}x{mc} nodes does not fit a {rows}x{cols} grid (2 to the grid's size a side)"
            )));
        }
        Ok(Self { mr, mc, rows, cols })
    }

    /// The cell of node `(i, j)`.
    pub(crate) fn cell(&self, i: usize, j: usize) -> usize {
        place(i, self.mr, self.rows) * self.cols + place(j, self.mc, self.cols)
    }

    /// Per cell: the node index `i·mc + j` when the cell is a node.
    pub(crate) fn node_of_cells(&self) -> Vec<Option<u32>> {
        let mut of = vec![None; self.rows * self.cols];
        for i in 0..self.mr {
            for j in 0..self.mc {
                of[self.cell(i, j)] = Some((i * self.mc + j) as u32);
            }
        }
        of
    }

    /// The lattice quad around `(r, c)`: top-left node `(i, j)` and the fractions `(ti, tj)`
    /// of the way to the next nodes.
    fn quad(&self, r: usize, c: usize) -> (usize, usize, f64, f64) {
        let find = |x: usize, m: usize, n: usize| {
            // The last line at or before x, then the fraction between it and the next.
            let mut i = ((x as f64) * (m - 1) as f64 / (n - 1).max(1) as f64) as usize;
            i = i.min(m - 2);
            while i > 0 && place(i, m, n) > x {
                i -= 1;
            }
            while i + 2 < m && place(i + 1, m, n) <= x {
                i += 1;
            }
            let (a, b) = (place(i, m, n), place(i + 1, m, n));
            (i, (x.saturating_sub(a)) as f64 / (b - a) as f64)
        };
        let (i, ti) = find(r, self.mr, self.rows);
        let (j, tj) = find(c, self.mc, self.cols);
        (i, j, ti, tj)
    }
}

/// Node values with the voids' filled by their prediction, and each node's residual
/// magnitude (0 for voids), from coded residuals or known values.
struct NodeField {
    values: Vec<i64>,
    residual: Vec<u64>,
}

fn node_context(field: &NodeField, mc: usize, i: usize, j: usize) -> usize {
    let w = if j > 0 {
        field.residual[i * mc + j - 1]
    } else {
        0
    };
    let n = if i > 0 {
        field.residual[(i - 1) * mc + j]
    } else {
        0
    };
    bucket(w + n)
}

/// The roughness context of a cell: the largest residual at the corners of its quad.
fn cell_context(lat: &Lattice, field: &NodeField, r: usize, c: usize) -> (usize, f64) {
    let (i, j, ti, tj) = lat.quad(r, c);
    let mc = lat.mc;
    let k = [
        i * mc + j,
        i * mc + j + 1,
        (i + 1) * mc + j,
        (i + 1) * mc + j + 1,
    ];
    let rough = k.iter().map(|&k| field.residual[k]).max().unwrap_or(0);
    let v = |k: usize| field.values[k] as f64;
    let bilinear = v(k[0]) * (1.0 - ti) * (1.0 - tj)
        + v(k[1]) * (1.0 - ti) * tj
        + v(k[2]) * ti * (1.0 - tj)
        + v(k[3]) * ti * tj;
    (bucket(rough), bilinear)
}

/// Whether a point was flagged west of column `c` on this row (`this`) or at north-west,
/// north or north-east on the row above (`above`).
fn flagged_near(this: &[bool], above: &[bool], c: usize) -> bool {
    (c > 0 && (this[c - 1] || above[c - 1])) || above[c] || above.get(c + 1) == Some(&true)
}

/// Encodes the `FITD` payload of `points` (ascending cells, every valid lattice node among
/// them) on `lat`, with `void[i]` marking void cells.
pub(crate) fn encode_fitted(
    lat: &Lattice,
    void: Option<&[bool]>,
    points: &PointSet,
) -> Result<Vec<u8>> {
    let is_void = |i: usize| void.is_some_and(|v| v[i]);
    let node_of = lat.node_of_cells();
    let mut value_at = vec![None; lat.rows * lat.cols];
    for (&c, &q) in points.cells().iter().zip(points.quantised()) {
        value_at[c] = Some(q);
    }
    let mut w = Writer::default();
    w.u32_of(lat.mr, "the lattice's rows")?;
    w.u32_of(lat.mc, "the lattice's columns")?;
    let mut enc = Encoder::default();
    let nodes = lat.mr * lat.mc;
    let mut field = NodeField {
        values: vec![0; nodes],
        residual: vec![0; nodes],
    };
    let mut node_models = vec![IntModel::default(); BUCKETS];
    for i in 0..lat.mr {
        for j in 0..lat.mc {
            let k = i * lat.mc + j;
            let p = predict(&field.values, lat.mc, i, j);
            let cell = lat.cell(i, j);
            if is_void(cell) {
                field.values[k] = p;
                continue;
            }
            let q = value_at[cell].expect("every valid lattice node is a point");
            let ctx = node_context(&field, lat.mc, i, j);
            enc.int(&mut node_models[ctx], q - p);
            field.values[k] = q;
            field.residual[k] = (q - p).unsigned_abs();
        }
    }
    let mut flag_models = [BitModel::default(); 2 * BUCKETS];
    let mut value_models = vec![IntModel::default(); BUCKETS];
    let mut extra = vec![false; lat.cols];
    let mut prev = vec![false; lat.cols];
    for r in 0..lat.rows {
        for c in 0..lat.cols {
            let cell = r * lat.cols + c;
            extra[c] = false;
            if is_void(cell) || node_of[cell].is_some() {
                continue;
            }
            let (ctx, bilinear) = cell_context(lat, &field, r, c);
            let near = flagged_near(&extra, &prev, c);
            let is = value_at[cell].is_some();
            enc.bit(&mut flag_models[ctx * 2 + near as usize], is);
            if let Some(q) = value_at[cell] {
                enc.int(&mut value_models[ctx], q - bilinear.round() as i64);
                extra[c] = true;
            }
        }
        std::mem::swap(&mut extra, &mut prev);
    }
    w.bytes(&enc.finish());
    Ok(w.buf)
}

/// Decodes a `FITD` payload of a `rows` x `cols` grid holding `n_points` points.
pub(crate) fn decode_fitted(
    payload: &[u8],
    rows: usize,
    cols: usize,
    void: Option<&[bool]>,
    n_points: usize,
    z_step: f64,
) -> Result<PointSet> {
    let is_void = |i: usize| void.is_some_and(|v| v[i]);
    let mut r = Reader::new(payload, "FITD section");
    let mr = r.u32()? as usize;
    let mc = r.u32()? as usize;
    let lat = Lattice::new(mr, mc, rows, cols).map_err(|e| Error::corrupt(format!("FITD: {e}")))?;
    let rest = r.take(r.remaining())?;
    let mut dec = Decoder::new(rest, "FITD stream")?;
    let node_of = lat.node_of_cells();
    let nodes = mr * mc;
    let mut field = NodeField {
        values: vec![0; nodes],
        residual: vec![0; nodes],
    };
    let mut node_models = vec![IntModel::default(); BUCKETS];
    let mut points: Vec<(usize, i64)> = Vec::new();
    let limit = i32::MAX as i64;
    for i in 0..mr {
        for j in 0..mc {
            let k = i * mc + j;
            let p = predict(&field.values, mc, i, j);
            let cell = lat.cell(i, j);
            if is_void(cell) {
                field.values[k] = p;
                continue;
            }
            let ctx = node_context(&field, mc, i, j);
            let d = dec.int(&mut node_models[ctx])?;
            let q = p
                .checked_add(d)
                .filter(|q| q.abs() <= limit)
                .ok_or_else(|| Error::corrupt("FITD: a lattice value is out of range"))?;
            field.values[k] = q;
            field.residual[k] = d.unsigned_abs();
            points.push((cell, q));
            if points.len() > n_points {
                return Err(Error::corrupt("FITD holds more points than the header"));
            }
        }
    }
    let mut flag_models = [BitModel::default(); 2 * BUCKETS];
    let mut value_models = vec![IntModel::default(); BUCKETS];
    let mut extra = vec![false; cols];
    let mut prev = vec![false; cols];
    for rr in 0..rows {
        for c in 0..cols {
            let cell = rr * cols + c;
            extra[c] = false;
            if is_void(cell) || node_of[cell].is_some() {
                continue;
            }
            let (ctx, bilinear) = cell_context(&lat, &field, rr, c);
            let near = flagged_near(&extra, &prev, c);
            if dec.bit(&mut flag_models[ctx * 2 + near as usize])? {
                let d = dec.int(&mut value_models[ctx])?;
                let q = (bilinear.round() as i64)
                    .checked_add(d)
                    .filter(|q| q.abs() <= limit)
                    .ok_or_else(|| Error::corrupt("FITD: a point value is out of range"))?;
                points.push((cell, q));
                if points.len() > n_points {
                    return Err(Error::corrupt("FITD holds more points than the header"));
                }
                extra[c] = true;
            }
        }
        std::mem::swap(&mut extra, &mut prev);
    }
    if points.len() != n_points {
        return Err(Error::corrupt(format!(
            "FITD holds {} points, the header {n_points}",
            points.len()
        )));
    }
    points.sort_unstable_by_key(|p| p.0);
    let (cells, values) = points.into_iter().unzip();
    PointSet::new(cells, values, z_step)
}

/// Context of a correction: how many of the decoded west, north-west, north and
/// north-east corrections are not zero.
fn correction_context(k: &[i64], cols: usize, r: usize, c: usize) -> usize {
    let at = |rr: usize, cc: usize| (k[rr * cols + cc] != 0) as usize;
    let mut n = 0;
    if c > 0 {
        n += at(r, c - 1);
    }
    if r > 0 {
        n += at(r - 1, c);
        if c > 0 {
            n += at(r - 1, c - 1);
        }
        if c + 1 < cols {
            n += at(r - 1, c + 1);
        }
    }
    n.min(BUCKETS - 1)
}

/// Encodes the `CORR` payload: step `step` and one multiple `k[i]` per valid cell.
pub(crate) fn encode_corrections(
    step: f64,
    k: &[i64],
    cols: usize,
    void: Option<&[bool]>,
) -> Vec<u8> {
    crate::codec::corrections::encode_with(step, k, cols, void, BUCKETS, |k, r, c| {
        correction_context(k, cols, r, c)
    })
}

/// Decodes a `CORR` payload: the step and one multiple per cell (0 on voids).
pub(crate) fn decode_corrections(
    payload: &[u8],
    rows: usize,
    cols: usize,
    void: Option<&[bool]>,
) -> Result<(f64, Vec<i64>)> {
    let (step, stream) = crate::codec::corrections::read_step(payload)?;
    let k =
        crate::codec::corrections::decode_with(stream, rows, cols, void, BUCKETS, |k, r, c| {
            correction_context(k, cols, r, c)
        })?;
    Ok((step, k))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_quads_hold_their_cells() {
        let lat = Lattice::new(5, 7, 23, 31).unwrap();
        for r in 0..23 {
            for c in 0..31 {
                let (i, j, ti, tj) = lat.quad(r, c);
                assert!(place(i, 5, 23) <= r && r <= place(i + 1, 5, 23));
                assert!(place(j, 7, 31) <= c && c <= place(j + 1, 7, 31));
                assert!((0.0..=1.0).contains(&ti) && (0.0..=1.0).contains(&tj));
            }
        }
        assert!(Lattice::new(1, 4, 10, 10).is_err());
        assert!(Lattice::new(11, 4, 10, 10).is_err());
    }

    #[test]
    fn points_and_corrections_round_trip_with_voids() {
        let (rows, cols) = (37, 41);
        let lat = Lattice::new(6, 7, rows, cols).unwrap();
        let void: Vec<bool> = (0..rows * cols)
            .map(|i| (i / cols) < 4 && (i % cols) < 9)
            .collect();
        let node_of = lat.node_of_cells();
        let mut pts: Vec<(usize, i64)> = (0..rows * cols)
            .filter(|&i| !void[i] && (node_of[i].is_some() || i % 53 == 7))
            .map(|i| (i, 300 + ((i * 31) % 17) as i64 - (i / cols) as i64))
            .collect();
        pts.sort_unstable();
        let (cells, values): (Vec<usize>, Vec<i64>) = pts.iter().copied().unzip();
        let set = PointSet::new(cells, values, 4.0).unwrap();
        let bytes = encode_fitted(&lat, Some(&void), &set).unwrap();
        let back = decode_fitted(&bytes, rows, cols, Some(&void), set.len(), 4.0).unwrap();
        assert_eq!(back, set);
        assert!(decode_fitted(&bytes, rows, cols, Some(&void), set.len() + 1, 4.0).is_err());

        let k: Vec<i64> = (0..rows * cols)
            .map(|i| {
                if void[i] {
                    0
                } else if i % 11 == 0 {
                    (i % 5) as i64 - 2
                } else {
                    0
                }
            })
            .collect();
        let corr = encode_corrections(2.5, &k, cols, Some(&void));
        let (step, back) = decode_corrections(&corr, rows, cols, Some(&void)).unwrap();
        assert_eq!((step, back), (2.5, k));
    }
}
