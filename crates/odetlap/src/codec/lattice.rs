//! The lattice payload (`docs/format.md`, *The lattice*): the spacings, the value step
//! and one quantised value per node of a block-centred lattice, range coded.
//!
//! Layout: `sr` and `sc` (LEB128 varints, odd, at most [`MAX_SPACING`]), the value step
//! (f64), then one range-coded stream of the node residuals in row-major node order. Each
//! node is predicted from the nodes already decoded ([`predict`]: `(2W + N
//! − NW + NE)/3` inside, simpler rules at the edges) and its residual coded with the
//! integer model of its context (see [`context`]).

use super::bytes::{Reader, Writer};
use super::entropy::{Decoder, Encoder, IntModel};
use crate::error::{Error, Result};
use crate::solver::LatticeShape;

/// Largest lattice spacing a file may hold (bounds the padded grid a decoder allocates).
pub(crate) const MAX_SPACING: usize = 255;

/// A lattice's values as stored: the shape, the value step and the quantised values.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LatticeValues {
    pub shape: LatticeShape,
    pub step: f64,
    /// One multiple of `step` per node, row-major.
    pub values: Vec<i64>,
}

impl LatticeValues {
    /// The node values in grid units.
    pub(crate) fn levels(&self) -> Vec<f64> {
        self.values.iter().map(|&v| v as f64 * self.step).collect()
    }
}

/// Contexts of the node residuals.
const CONTEXTS: usize = 8;

/// The context of node `(i, j)`: the bucket of `2(|r_W| + |r_N|) + |r_NE| + |r_NW|` over
/// the residual magnitudes of the nodes already decoded (0 where there is none). On the
/// GEBCO DEM within 20 m (a lattice every 3 cells) these 8 buckets code the lattice
/// 3.1% smaller than 4 buckets of `|r_W| + |r_N|` (an earlier draft's context), the file 0.7%.
fn context(residual: &[u64], mc: usize, i: usize, j: usize) -> usize {
    let w = if j > 0 { residual[i * mc + j - 1] } else { 0 };
    let n = if i > 0 { residual[(i - 1) * mc + j] } else { 0 };
    let ne = if i > 0 && j + 1 < mc {
        residual[(i - 1) * mc + j + 1]
    } else {
        0
    };
    let nw = if i > 0 && j > 0 {
        residual[(i - 1) * mc + j - 1]
    } else {
        0
    };
    super::entropy::bucket(2 * (w + n) + ne + nw, &[0, 2, 5, 9, 15, 25, 45])
}

/// Encodes the payload of `lattice`.
pub(crate) fn encode_lattice(lattice: &LatticeValues) -> Vec<u8> {
    let s = lattice.shape;
    debug_assert_eq!(lattice.values.len(), s.nodes());
    let mut w = Writer::default();
    w.varint(s.sr as u64);
    w.varint(s.sc as u64);
    w.f64(lattice.step);
    let mut enc = Encoder::default();
    let mut models = vec![IntModel::default(); CONTEXTS];
    let mut residual = vec![0u64; s.nodes()];
    for i in 0..s.mr {
        for j in 0..s.mc {
            let k = i * s.mc + j;
            let d = lattice.values[k] - predict(&lattice.values, s.mc, i, j);
            enc.int(&mut models[context(&residual, s.mc, i, j)], d);
            residual[k] = d.unsigned_abs();
        }
    }
    w.bytes(&enc.finish());
    w.buf
}

/// Decodes a lattice payload of a `rows` x `cols` grid.
pub(crate) fn decode_lattice(payload: &[u8], rows: usize, cols: usize) -> Result<LatticeValues> {
    let mut r = Reader::new(payload, "lattice payload");
    let spacing = |v: u64| -> Result<usize> {
        if v % 2 == 1 && v <= MAX_SPACING as u64 {
            Ok(v as usize)
        } else {
            Err(Error::corrupt(format!(
                "lattice spacing {v} (odd, at most {MAX_SPACING})"
            )))
        }
    };
    let sr = spacing(r.varint()?)?;
    let sc = spacing(r.varint()?)?;
    let step = r.f64()?;
    if !(step.is_finite() && step > 0.0) {
        return Err(Error::corrupt(format!("lattice value step {step}")));
    }
    let shape = LatticeShape::covering(rows, cols, sr, sc)
        .map_err(|e| Error::corrupt(format!("lattice: {e}")))?;
    let rest = r.take(r.remaining())?;
    let mut dec = Decoder::new(rest, "lattice stream")?;
    let mut models = vec![IntModel::default(); CONTEXTS];
    let mut values = vec![0i64; shape.nodes()];
    let mut residual = vec![0u64; shape.nodes()];
    let limit = i32::MAX as i64;
    for i in 0..shape.mr {
        for j in 0..shape.mc {
            let k = i * shape.mc + j;
            let d = dec.int(&mut models[context(&residual, shape.mc, i, j)])?;
            values[k] = predict(&values, shape.mc, i, j)
                .checked_add(d)
                .filter(|v| v.abs() <= limit)
                .ok_or_else(|| Error::corrupt("lattice: a node value is out of range"))?;
            residual[k] = d.unsigned_abs();
        }
    }
    Ok(LatticeValues {
        shape,
        step,
        values,
    })
}

/// The prediction of node `(i, j)` from decoded nodes: `(2W + N − NW + NE) / 3` rounded to
/// the nearest integer inside, `W + N − NW` on the last column, W on the first row, N on
/// the first column, 0 at the corner. (On the shared tiles the inside rule codes the
/// lattice 7–12% smaller than `W + N − NW` everywhere.)
pub(crate) fn predict(values: &[i64], mc: usize, i: usize, j: usize) -> i64 {
    let v = |i: usize, j: usize| values[i * mc + j];
    match (i, j) {
        (0, 0) => 0,
        (0, _) => v(0, j - 1),
        (_, 0) => v(i - 1, 0),
        _ if j + 1 == mc => v(i, j - 1) + v(i - 1, j) - v(i - 1, j - 1),
        _ => {
            let x = 2 * v(i, j - 1) + v(i - 1, j) - v(i - 1, j - 1) + v(i - 1, j + 1);
            (x + 1).div_euclid(3)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_values_round_trip() {
        let shape = LatticeShape::covering(37, 41, 5, 3).unwrap();
        let values: Vec<i64> = (0..shape.nodes())
            .map(|k| 200 + ((k * 31) % 17) as i64 - (k / shape.mc) as i64 * 3)
            .collect();
        let lat = LatticeValues {
            shape,
            step: 2.5,
            values,
        };
        let bytes = encode_lattice(&lat);
        assert_eq!(decode_lattice(&bytes, 37, 41).unwrap(), lat);
        // Another grid size gives another lattice: the stream runs short or long, but
        // never panics.
        let _ = decode_lattice(&bytes, 80, 80);
        for n in 0..bytes.len() {
            let _ = decode_lattice(&bytes[..n], 37, 41);
        }
    }

    #[test]
    fn bad_spacings_and_steps_are_refused() {
        let mut w = Writer::default();
        w.varint(4);
        w.varint(3);
        w.f64(1.0);
        assert!(decode_lattice(&w.buf, 10, 10).is_err());
        let mut w = Writer::default();
        w.varint(3);
        w.varint(3);
        w.f64(-1.0);
        assert!(decode_lattice(&w.buf, 10, 10).is_err());
    }
}
