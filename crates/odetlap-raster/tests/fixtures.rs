//! GDAL-written GeoTIFFs in layouts our writer does not produce (`testdata/README.md`):
//! values, voids, type and georeferencing are read right, and survive a write/read.

use odetlap::SampleType;
use odetlap_raster::{read, write, Format, GeoTransform};
use std::path::PathBuf;

fn fixture(name: &str) -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn expected(r: usize, c: usize, float: bool) -> f64 {
    let v = 1000.0 + 7.0 * r as f64 - 3.0 * c as f64 + ((r * c) % 11) as f64;
    if float {
        v + 0.25
    } else {
        v
    }
}

#[test]
fn gdal_layouts_read_right() {
    let cases = [
        ("int16_tiled_lzw.tif", SampleType::I16, Some(-32768.0)),
        ("uint16_strips_none.tif", SampleType::U16, Some(0.0)),
        ("int32_strips_deflate.tif", SampleType::I32, Some(-9999.0)),
        ("float32_tiled_deflate_fp.tif", SampleType::F32, None),
        ("float64_strips_lzw.tif", SampleType::F64, Some(-9999.0)),
    ];
    for (name, t, nodata) in cases {
        let bytes = fixture(name);
        let r = read(&bytes, name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(r.meta.sample_type, t, "{name}");
        assert_eq!(r.meta.nodata, nodata, "{name}");
        assert_eq!((r.grid.rows(), r.grid.cols()), (48, 64), "{name}");
        for row in 0..48 {
            for col in 0..64 {
                let v = r.grid.get(row, col);
                if (row, col) == (5, 9) {
                    assert!(v.is_nan(), "{name}: the void cell");
                } else {
                    assert_eq!(
                        v,
                        expected(row, col, !t.is_integer()),
                        "{name} ({row}, {col})"
                    );
                }
            }
        }
        let gt = GeoTransform::from_meta(&r.meta).expect("georeferenced");
        assert_eq!(
            (gt.x0, gt.y0, gt.dx, gt.dy),
            (397_000.0, 3_804_000.0, 30.0, -30.0),
            "{name}"
        );
        let mut out = Vec::new();
        write(&r, Format::GeoTiff, &mut out).unwrap();
        let again = read(&out, "again.tif").unwrap();
        assert_eq!(again.meta, r.meta, "{name}: metadata survives a rewrite");
        assert_eq!(again.grid.void_mask(), r.grid.void_mask());
    }
}
