//! The void mask, stored losslessly: run lengths of alternating valid and void cells in
//! row-major order (the first run is of valid cells and may be 0), as varints, then bzip2.

use super::bytes::{bunzip2, bzip2, Reader, Writer};
use crate::error::{Error, Result};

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
            let e = encode_mask(&m);
            assert_eq!(decode_mask(&e, m.len()).unwrap(), m);
            assert!(decode_mask(&e, m.len() + 1).is_err());
            assert!(decode_mask(&e, m.len() - 1).is_err());
        }
    }
}
