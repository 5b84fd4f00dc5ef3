//! Inputs kept from fuzzing (`fuzz/regressions/TARGET/`), replayed with each fuzz target's
//! checks: every crash the fuzzers ever found, and a few inputs that reach deep into each
//! parser. See `fuzz/README.md`.

use odetlap::{
    compress, decompress, inspect, represent, CompressConfig, DecodeLimits, Grid, RasterMeta,
    SampleType, Tiles, Tiling,
};
use std::path::PathBuf;

fn inputs(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions")
        .join(target);
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let p = e.unwrap().path();
            (p.display().to_string(), std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no inputs in {}", dir.display());
    v
}

fn decode_checks(data: &[u8]) {
    let limits = DecodeLimits { max_cells: 1 << 16 };
    if let Ok(d) = decompress(data, &limits) {
        let h = inspect(data).unwrap().header;
        assert_eq!((d.grid.rows(), d.grid.cols()), (h.rows, h.cols));
    }
}

#[test]
fn decoder_inputs_from_fuzzing_give_errors_or_right_shapes() {
    for (name, data) in inputs("decode") {
        eprintln!("{name}");
        decode_checks(&data);
        if data.len() >= 64 {
            let mut fixed = data.clone();
            let n = fixed.len();
            fixed[12..20].copy_from_slice(&(n as u64).to_le_bytes());
            let crc = crc32fast::hash(&fixed[..n - 4]);
            fixed[n - 4..].copy_from_slice(&crc.to_le_bytes());
            decode_checks(&fixed);
        }
    }
}

#[test]
fn raster_inputs_from_fuzzing_give_errors_or_right_shapes() {
    for (target, file) in [("geotiff", "f.tif"), ("asc", "f.asc")] {
        for (name, data) in inputs(target) {
            eprintln!("{name}");
            if let Ok(r) = odetlap_raster::read(&data, file) {
                assert_eq!(r.grid.values().len(), r.grid.rows() * r.grid.cols());
            }
        }
    }
    for (name, data) in inputs("hgt") {
        eprintln!("{name}");
        let Some((&head, rest)) = data.split_first() else {
            continue;
        };
        let n = ((head & 0x0f) as usize).min(rest.len());
        let file = format!("{}.hgt", String::from_utf8_lossy(&rest[..n]));
        let body = &rest[n..];
        let full: Vec<u8> = if head & 0x80 != 0 && !body.is_empty() {
            body.iter().copied().cycle().take(1201 * 1201 * 2).collect()
        } else {
            body.to_vec()
        };
        if let Ok(r) = odetlap_raster::read(&full, &file) {
            assert_eq!(r.grid.values().len() * 2, full.len());
        }
    }
}

#[test]
fn round_trip_inputs_from_fuzzing_keep_shape_voids_and_bound() {
    for (name, data) in inputs("roundtrip") {
        eprintln!("{name}");
        let [r, c, flags, bound, cells @ ..] = &data[..] else {
            continue;
        };
        let (rows, cols) = (2 + (*r as usize) % 16, 2 + (*c as usize) % 16);
        if cells.len() < rows * cols * 2 {
            continue;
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
            Err(e) => {
                assert_eq!(valid, 0, "{name}: refused with {valid} valid cells: {e}");
                continue;
            }
        };
        let back = decompress(&out.bytes, &DecodeLimits::default()).unwrap();
        assert_eq!((back.grid.rows(), back.grid.cols()), (rows, cols));
        for (a, b) in grid.values().iter().zip(back.grid.values()) {
            assert_eq!(a.is_nan(), b.is_nan(), "{name}");
            if let (Some(e), false) = (max_error, a.is_nan()) {
                assert!(
                    (a - b).abs() <= e + 1e-9,
                    "{name}: {a} against {b}, bound {e}"
                );
            }
        }
    }
}
