//! The five point-coding schemes of the paper's section 5: sort the n x 3 matrix (x = row,
//! y = column, z = quantised elevation) on {x, y} or on {z}, optionally replace columns by
//! their differences from the previous row, then bzip2 the {x, y} and {z} columns apart.

use super::bytes::{bunzip2, bzip2, Reader, Writer};
use crate::error::{Error, Result};
use crate::points::PointSet;

/// A sort/prediction scheme for the point set (paper section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum PointScheme {
    /// 1: sort on {x, y}; no prediction.
    XySorted,
    /// 2: sort on {x, y}; delta-code z.
    XySortedDeltaZ,
    /// 3: sort on {x, y}; delta-code x, y and z (the default).
    #[default]
    XySortedDeltaXyz,
    /// 4: sort on z; delta-code z.
    ZSortedDeltaZ,
    /// 5: sort on z; delta-code x, y and z.
    ZSortedDeltaXyz,
}

impl PointScheme {
    /// All schemes, by number.
    pub const ALL: [PointScheme; 5] = [
        PointScheme::XySorted,
        PointScheme::XySortedDeltaZ,
        PointScheme::XySortedDeltaXyz,
        PointScheme::ZSortedDeltaZ,
        PointScheme::ZSortedDeltaXyz,
    ];

    /// The scheme's number in the paper (1 to 5), also its header code.
    pub fn number(self) -> u8 {
        match self {
            PointScheme::XySorted => 1,
            PointScheme::XySortedDeltaZ => 2,
            PointScheme::XySortedDeltaXyz => 3,
            PointScheme::ZSortedDeltaZ => 4,
            PointScheme::ZSortedDeltaXyz => 5,
        }
    }

    /// The scheme with paper number `n`.
    pub fn from_number(n: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.number() == n)
    }

    fn sort_on_z(self) -> bool {
        matches!(
            self,
            PointScheme::ZSortedDeltaZ | PointScheme::ZSortedDeltaXyz
        )
    }
    fn delta_xy(self) -> bool {
        matches!(
            self,
            PointScheme::XySortedDeltaXyz | PointScheme::ZSortedDeltaXyz
        )
    }
    fn delta_z(self) -> bool {
        self != PointScheme::XySorted
    }
}

/// Writes `col` as zigzag varints, delta-coded from 0 when `delta`.
fn put_column(w: &mut Writer, col: impl Iterator<Item = i64>, delta: bool) {
    let mut prev = 0i64;
    for v in col {
        w.svarint(if delta { v - prev } else { v });
        prev = v;
    }
}

fn get_column(r: &mut Reader<'_>, n: usize, delta: bool) -> Result<Vec<i64>> {
    let mut out = Vec::with_capacity(n.min(r.remaining()));
    let mut prev = 0i64;
    for _ in 0..n {
        let d = r.svarint()?;
        let v = if delta {
            prev.checked_add(d)
                .ok_or_else(|| Error::corrupt("point column overflows"))?
        } else {
            d
        };
        out.push(v);
        prev = v;
    }
    Ok(out)
}

/// The two compressed streams of a point set: `(xy, z)`.
pub(crate) fn encode_points(
    points: &PointSet,
    cols: usize,
    scheme: PointScheme,
) -> (Vec<u8>, Vec<u8>) {
    let mut order: Vec<usize> = (0..points.len()).collect();
    if scheme.sort_on_z() {
        let q = points.quantised();
        order.sort_by_key(|&k| (q[k], points.cells()[k]));
    }
    let cell = |k: usize| points.cells()[k];
    let mut xy = Writer::default();
    put_column(
        &mut xy,
        order.iter().map(|&k| (cell(k) / cols) as i64),
        scheme.delta_xy(),
    );
    put_column(
        &mut xy,
        order.iter().map(|&k| (cell(k) % cols) as i64),
        scheme.delta_xy(),
    );
    let mut z = Writer::default();
    put_column(
        &mut z,
        order.iter().map(|&k| points.quantised()[k]),
        scheme.delta_z(),
    );
    (bzip2(&xy.buf), bzip2(&z.buf))
}

/// Decodes `n` points of a `rows` x `cols` grid from the streams of [`encode_points`].
pub(crate) fn decode_points(
    xy: &[u8],
    z: &[u8],
    n: usize,
    rows: usize,
    cols: usize,
    scheme: PointScheme,
    z_step: f64,
) -> Result<PointSet> {
    // A zigzag varint of a 64-bit value takes at most 10 bytes.
    let xy_raw = bunzip2(xy, n.saturating_mul(20), "point positions")?;
    let z_raw = bunzip2(z, n.saturating_mul(10), "point values")?;
    let mut r = Reader::new(&xy_raw, "point positions");
    let xs = get_column(&mut r, n, scheme.delta_xy())?;
    let ys = get_column(&mut r, n, scheme.delta_xy())?;
    if r.remaining() != 0 {
        return Err(Error::corrupt("point positions: trailing bytes"));
    }
    let mut r = Reader::new(&z_raw, "point values");
    let zs = get_column(&mut r, n, scheme.delta_z())?;
    if r.remaining() != 0 {
        return Err(Error::corrupt("point values: trailing bytes"));
    }
    let mut pts: Vec<(usize, i64)> = Vec::with_capacity(n);
    for k in 0..n {
        let (x, y) = (xs[k], ys[k]);
        if x < 0 || y < 0 || x as u64 >= rows as u64 || y as u64 >= cols as u64 {
            return Err(Error::corrupt(format!(
                "point {k} at ({x}, {y}) is outside the {rows}x{cols} grid"
            )));
        }
        if zs[k].unsigned_abs() > i32::MAX as u64 {
            return Err(Error::corrupt(format!(
                "point {k} value {} out of range",
                zs[k]
            )));
        }
        pts.push((x as usize * cols + y as usize, zs[k]));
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

    #[test]
    fn every_scheme_round_trips() {
        let cells: Vec<usize> = (0..300)
            .map(|i| i * 37 % 5000)
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let values: Vec<i64> = cells
            .iter()
            .map(|&c| ((c * 7919) % 2000) as i64 - 300)
            .collect();
        let p = PointSet::new(cells, values, 0.5).unwrap();
        for s in PointScheme::ALL {
            let (xy, z) = encode_points(&p, 100, s);
            let back = decode_points(&xy, &z, p.len(), 50, 100, s, 0.5).unwrap();
            assert_eq!(back, p, "scheme {}", s.number());
        }
    }

    #[test]
    fn out_of_grid_points_are_corrupt() {
        let p = PointSet::new(vec![10, 99], vec![1, 2], 1.0).unwrap();
        let (xy, z) = encode_points(&p, 10, PointScheme::default());
        assert!(decode_points(&xy, &z, 2, 10, 10, PointScheme::default(), 1.0).is_ok());
        assert!(decode_points(&xy, &z, 2, 9, 10, PointScheme::default(), 1.0).is_err());
        assert!(decode_points(&xy, &z, 3, 10, 10, PointScheme::default(), 1.0).is_err());
    }
}
