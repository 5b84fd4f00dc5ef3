//! Small arbitrary grids compressed then decompressed: the shape and the voids come back,
//! and with an error bound every valid cell is within it.
//!
//! Input: rows (2..=17), columns (2..=17), a flags byte (bit 0: int16 rather than
//! float32; bit 1: bound the error; bit 2: tile the grid), the bound, then two bytes a
//! cell (i16, little-endian; -32768 is a void).
#![no_main]
use libfuzzer_sys::fuzz_target;
use odetlap::{
    compress, decompress, represent, CompressConfig, DecodeLimits, Grid, RasterMeta, SampleType,
    Tiles, Tiling,
};

fuzz_target!(|data: &[u8]| {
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
    let mut config = CompressConfig::default().with_points((valid / 3).max(1));
    let max_error = (flags & 2 != 0).then_some(0.5 + *bound as f64);
    if let Some(e) = max_error {
        config = config.with_max_error(e);
    }
    if flags & 4 != 0 {
        config = config.with_tiles(Tiles::Always(Tiling {
            size: 16,
            margin: 4,
        }));
    }
    let out = match compress(&grid, &meta, &config, &mut |_| {}) {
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
    let back = decompress(&out.bytes, &DecodeLimits::default()).expect("own file decodes");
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
});
