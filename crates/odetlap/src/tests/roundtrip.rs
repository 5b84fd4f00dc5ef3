//! compress → bytes → decompress keeps shape, voids, metadata and the reported error.

use crate::research::*;
use crate::*;

fn terrain(rows: usize, cols: usize) -> Grid {
    Grid::from_fn(rows, cols, |r, c| {
        let (x, y) = (c as f64, r as f64);
        (800.0 + 120.0 * (x / 9.0).sin() * (y / 13.0).cos() + 40.0 * ((x + y) / 5.0).sin()).round()
    })
}

fn georef() -> Vec<GeoTag> {
    vec![
        GeoTag {
            code: meta::tags::MODEL_PIXEL_SCALE,
            value: TagValue::Doubles(vec![30.0, 30.0, 0.0]),
        },
        GeoTag {
            code: meta::tags::MODEL_TIEPOINT,
            value: TagValue::Doubles(vec![0.0, 0.0, 0.0, 500000.0, 4000000.0, 0.0]),
        },
        GeoTag {
            code: meta::tags::GEO_KEY_DIRECTORY,
            value: TagValue::Shorts(vec![1, 1, 0, 1, 3072, 0, 1, 32611]),
        },
    ]
}

/// The default configuration with a budget of `points`.
fn squeeze(grid: &Grid, meta: &RasterMeta, points: usize) -> crate::research::Compressed {
    crate::research::compress(
        grid,
        meta,
        &CompressConfig::paper().with_points(points).unwrap(),
        &mut |_| {},
    )
    .unwrap()
}

#[test]
fn decoded_error_equals_the_reported_error() {
    let grid = terrain(48, 64);
    let meta = RasterMeta {
        georef: georef(),
        ..RasterMeta::new(SampleType::I16)
    };
    let out = squeeze(&grid, &meta, 300);
    let back = crate::research::decompress(&out.bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(back.meta, meta);
    let stats = compare(&grid, &represent(&back.grid, SampleType::I16));
    assert_eq!(stats, out.stats);
    assert_eq!(out.stats.rms, out.history.last().unwrap().stats.rms);
    assert!(out.stats.rms < 10.0, "{:?}", out.stats);
}

#[test]
fn voids_come_back_in_the_same_cells() {
    let mut grid = terrain(40, 40);
    for i in 0..grid.len() {
        let (r, c) = (i / 40, i % 40);
        if (r as i64 - 20).pow(2) + (c as i64 - 12).pow(2) < 40 || r == 39 {
            grid.values_mut()[i] = f64::NAN;
        }
    }
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    let out = squeeze(&grid, &meta, 200);
    let back = crate::research::decompress(&out.bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(back.grid.void_mask(), grid.void_mask());
    assert_eq!(back.meta.nodata, Some(-32768.0));
    assert_eq!(out.stats.cells, grid.valid_count());
    assert!(out.stats.max_abs.is_finite());
}

#[test]
fn float_rasters_use_a_fine_step() {
    let grid = Grid::from_fn(30, 30, |r, c| {
        380.0 + (r as f64 * 0.37).sin() + c as f64 * 0.013
    });
    let meta = RasterMeta::new(SampleType::F32);
    let out = squeeze(&grid, &meta, 150);
    let info = inspect(&out.bytes).unwrap();
    assert_eq!(
        info.research.as_ref().unwrap().header.z_step,
        CompressConfig::DEFAULT_FLOAT_Z_STEP
    );
    assert_eq!(info.header.sample_type, SampleType::F32);
    assert!(out.stats.rms < 0.1, "{:?}", out.stats);
}

#[test]
fn same_input_same_bytes() {
    let grid = terrain(30, 40);
    let meta = RasterMeta::new(SampleType::I16);
    let c = CompressConfig::paper().with_points(150).unwrap();
    let a = crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap();
    let b = crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap();
    assert_eq!(a.bytes, b.bytes);
}

#[test]
fn every_scheme_decodes_to_the_same_grid() {
    let grid = terrain(30, 30);
    let meta = RasterMeta::new(SampleType::I16);
    let mut grids = Vec::new();
    for s in PointScheme::ALL {
        let c = CompressConfig::paper()
            .with_points(120)
            .unwrap()
            .with_scheme(s);
        let out = crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap();
        assert_eq!(
            inspect(&out.bytes).unwrap().research.unwrap().header.scheme,
            s
        );
        grids.push(
            crate::research::decompress(&out.bytes, &DecodeLimits::default())
                .unwrap()
                .grid,
        );
    }
    assert!(grids.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn info_lists_the_sections() {
    let grid = terrain(20, 20);
    let meta = RasterMeta {
        georef: georef(),
        ..RasterMeta::new(SampleType::I16)
    };
    let out = squeeze(&grid, &meta, 50);
    let info = inspect(&out.bytes).unwrap();
    let tags: Vec<&str> = info.sections.iter().map(|(t, _)| t.as_str()).collect();
    assert_eq!(tags, ["GEOR", "PNTS"]);
    let split = info.research.as_ref().unwrap().point_split.unwrap();
    assert!(split.0 > 0 && split.1 > 0);
    assert_eq!(info.georef_tags, 3);
    assert_eq!(info.header.points, 50);
    assert_eq!((info.header.rows, info.header.cols), (20, 20));
    assert_eq!(info.total_bytes, out.bytes.len());
}

#[test]
fn decoded_points_are_the_stored_points_and_agree_with_the_decoded_grid() {
    let grid = terrain(30, 40);
    let meta = RasterMeta::new(SampleType::I16);
    let out = squeeze(&grid, &meta, 150);
    let (header, points) =
        crate::research::decode_points(&out.bytes, &DecodeLimits::default()).unwrap();
    assert_eq!((header.rows, header.cols), (30, 40));
    assert_eq!(points.len(), out.points);
    // Every stored cell keeps (almost exactly) its stored value after the solve.
    let back = crate::research::decompress(&out.bytes, &DecodeLimits::default()).unwrap();
    for (&cell, &(_, h)) in points.cells().iter().zip(&points.solver_input()) {
        assert!((back.grid.values()[cell] - h).abs() < 0.5, "cell {cell}");
        assert_eq!(
            h,
            grid.values()[cell],
            "cell {cell} stores its original height"
        );
    }
}
