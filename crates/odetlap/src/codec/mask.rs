//! The void mask, stored losslessly. Versions 1 to 5: run lengths of alternating valid
//! and void cells in row-major order (the first run is of valid cells and may be 0), as
//! varints, then bzip2. Version 6: one bit a cell in row-major order, range coded with
//! counts of the bits seen in its context, the ten cells decoded before it nearest (two
//! rows up, two columns either side; past the grid's edge counts as valid), as JBIG's
//! templates do (see [`Counts`] and [`CONTEXT_BITS`]).

#[cfg(feature = "research")]
use super::bytes::{bunzip2, bzip2, Reader, Writer};
use super::entropy::{Decoder, Encoder};
#[cfg(feature = "research")]
use crate::error::Error;
use crate::error::Result;

/// Bits of the context: the two cells west of the cell, the five of the row above from
/// two columns west to two east, the three of the row two above from one west to one
/// east (void = 1, past the grid's edge 0).
const CONTEXT_BITS: usize = 10;

/// The contexts along row `r` of a `cols`-wide mask, kept as shift registers of the
/// three rows: `next(c, v)` gives cell `c`'s context and then takes its value `v`.
struct Row<'a> {
    above: Option<&'a [bool]>,
    above2: Option<&'a [bool]>,
    /// Bit 0: column c - 1, bit 1: c - 2.
    west: usize,
    /// Bit k: column c + 2 - k of the row above.
    north: usize,
    /// Bit k: column c + 1 - k of the row two above.
    north2: usize,
}

/// Cell `c` of `row` as a bit (0 past its end or without the row).
fn at(row: Option<&[bool]>, c: usize) -> usize {
    usize::from(row.is_some_and(|x| c < x.len() && x[c]))
}

impl<'a> Row<'a> {
    /// Row `r` of `mask`, whose rows before `r` are known.
    fn new(mask: &'a [bool], cols: usize, r: usize) -> Self {
        let row = |k: usize| (r >= k).then(|| &mask[(r - k) * cols..(r - k + 1) * cols]);
        let (above, above2) = (row(1), row(2));
        Self {
            above,
            above2,
            west: 0,
            // Columns 2, 1, 0 (and -1, -2: 0) before the first cell.
            north: at(above, 0) << 2 | at(above, 1) << 1 | at(above, 2),
            north2: at(above2, 0) << 1 | at(above2, 1),
        }
    }

    fn context(&self) -> usize {
        self.west | self.north << 2 | self.north2 << 7
    }

    /// Moves past the current cell, of value `v`, at column `c`.
    fn advance(&mut self, c: usize, v: bool) {
        self.west = (self.west << 1 | usize::from(v)) & 0b11;
        self.north = (self.north << 1 | at(self.above, c + 3)) & 0b1_1111;
        self.north2 = (self.north2 << 1 | at(self.above2, c + 2)) & 0b111;
    }
}

/// The bits a context has seen: the probability of a void is the Krichevsky–Trofimov
/// estimate `(voids + 1/2) / (seen + 1)` in units of 2⁻¹⁶ (integer arithmetic, the same
/// on every machine), both counts halved once `seen` reaches 2¹⁶. Masks are skewed
/// (a void cell in a thousand), which a count follows closely and a moving average,
/// as [`BitModel`](super::entropy::BitModel)'s, does not: on `N22W160.tif` (4,279 void
/// cells of 1,442,401) 948 bytes, against 1,336 with moving averages and 1,858 as runs.
#[derive(Clone, Copy, Default)]
struct Counts {
    voids: u32,
    seen: u32,
}

impl Counts {
    fn p1(self) -> u32 {
        (((2 * self.voids as u64 + 1) << 16) / (2 * self.seen as u64 + 2)) as u32
    }

    fn update(&mut self, void: bool) {
        self.voids += u32::from(void);
        self.seen += 1;
        if self.seen >= 1 << 16 {
            self.voids /= 2;
            self.seen /= 2;
        }
    }
}

/// Version 6's coding of `void` (true = void cell), a `cols`-wide grid.
pub(crate) fn encode_contexts(void: &[bool], cols: usize) -> Vec<u8> {
    let mut counts = vec![Counts::default(); 1 << CONTEXT_BITS];
    let mut enc = Encoder::default();
    for r in 0..void.len() / cols {
        let mut row = Row::new(void, cols, r);
        for (c, &v) in void[r * cols..(r + 1) * cols].iter().enumerate() {
            let n = &mut counts[row.context()];
            enc.bit_at(n.p1(), v);
            n.update(v);
            row.advance(c, v);
        }
    }
    enc.finish()
}

/// Decodes the void mask of a `rows` x `cols` grid.
pub(crate) fn decode_contexts(data: &[u8], rows: usize, cols: usize) -> Result<Vec<bool>> {
    let mut counts = vec![Counts::default(); 1 << CONTEXT_BITS];
    let mut dec = Decoder::new(data, "void mask")?;
    let mut mask = vec![false; rows * cols];
    for r in 0..rows {
        let (done, rest) = mask.split_at_mut(r * cols);
        let mut row = Row::new(done, cols, r);
        for (c, cell) in rest[..cols].iter_mut().enumerate() {
            let n = &mut counts[row.context()];
            *cell = dec.bit_at(n.p1())?;
            n.update(*cell);
            row.advance(c, *cell);
        }
    }
    Ok(mask)
}

#[cfg(feature = "research")]
/// Compresses `void` (true = void cell).
pub(crate) fn encode_mask(void: &[bool]) -> Vec<u8> {
    let mut w = Writer::default();
    let mut current = false;
    let mut run = 0u64;
    for &v in void {
        if v == current {
            run += 1;
        } else {
            w.varint(run);
            current = v;
            run = 1;
        }
    }
    w.varint(run);
    bzip2(&w.buf)
}

#[cfg(feature = "research")]
/// Decodes a mask of exactly `cells` cells.
pub(crate) fn decode_mask(data: &[u8], cells: usize) -> Result<Vec<bool>> {
    // Each run covers at least one cell (but the first), and a varint of a run takes at
    // most 10 bytes.
    let raw = bunzip2(
        data,
        cells.saturating_add(1).saturating_mul(10),
        "void mask",
    )?;
    let mut r = Reader::new(&raw, "void mask");
    let mut mask = Vec::with_capacity(cells);
    let mut current = false;
    while r.remaining() > 0 {
        let run = r.varint()?;
        if run > (cells - mask.len()) as u64 {
            return Err(Error::corrupt("void mask covers more cells than the grid"));
        }
        mask.resize(mask.len() + run as usize, current);
        current = !current;
    }
    if mask.len() != cells {
        return Err(Error::corrupt(format!(
            "void mask covers {} of {cells} cells",
            mask.len()
        )));
    }
    Ok(mask)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_round_trip() {
        let cases: Vec<Vec<bool>> = vec![
            vec![false; 10],
            vec![true; 10],
            (0..1000).map(|i| (i / 7) % 3 == 0).collect(),
            (0..1000).map(|i| i % 2 == 1).collect(),
        ];
        for m in cases {
            #[cfg(feature = "research")]
            {
                let e = encode_mask(&m);
                assert_eq!(decode_mask(&e, m.len()).unwrap(), m);
                assert!(decode_mask(&e, m.len() + 1).is_err());
                assert!(decode_mask(&e, m.len() - 1).is_err());
            }
            let cols = if m.len() % 25 == 0 { 25 } else { 5 };
            let c = encode_contexts(&m, cols);
            assert_eq!(decode_contexts(&c, m.len() / cols, cols).unwrap(), m);
        }
    }

    /// Clustered voids (a few blobs, as SRTM's) take far fewer bytes as contexts than as
    /// runs; damaged streams decode to errors or to some mask of the grid's size.
    #[test]
    fn contexts_code_clustered_voids_smaller() {
        let (rows, cols) = (300, 400);
        let m: Vec<bool> = (0..rows * cols)
            .map(|i| {
                let (r, c) = ((i / cols) as f64, (i % cols) as f64);
                ((r - 80.0).powi(2) + (c - 120.0).powi(2)).sqrt() < 9.0
                    || ((r - 200.0).powi(2) / 4.0 + (c - 300.0).powi(2)).sqrt() < 6.0
                    || (r as usize * 7 + c as usize * 13) % 9973 == 0
            })
            .collect();
        let ctx = encode_contexts(&m, cols);
        assert_eq!(decode_contexts(&ctx, rows, cols).unwrap(), m);
        #[cfg(feature = "research")]
        {
            let runs = encode_mask(&m);
            assert!(
                ctx.len() * 3 < runs.len() * 2,
                "{} against {}",
                ctx.len(),
                runs.len()
            );
        }
        for cut in [0, 3, ctx.len() / 2] {
            if let Ok(d) = decode_contexts(&ctx[..cut], rows, cols) {
                assert_eq!(d.len(), rows * cols);
            }
        }
    }
}
