//! Committed files of every format version keep decoding to the values they decoded to
//! when they were written (to 1e-6, the format's promise).
//!
//! `ODETLAP_BLESS=1 cargo test -p odetlap --test golden` writes the files that are
//! missing (a new format version or kind); it never rewrites a committed one. The
//! version-2 and version-3 tiled files were written before version 4 replaced them: their
//! recipes now write version 4.

use odetlap::*;
use std::path::PathBuf;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn grid(rows: usize, cols: usize) -> Grid {
    let mut g = represent(
        &synthetic::fractal_terrain(rows, cols, 300.0, 3),
        SampleType::I16,
    );
    g.values_mut()[cols + 2] = f64::NAN;
    g
}

/// The tiles of the tiled golden files: 16-cell cores, 4-cell margins.
fn tiles16() -> Tiles {
    Tiles::Always(Tiling::new(16, 4).unwrap())
}

/// Int16 with the SRTM nodata value.
fn i16_meta() -> RasterMeta {
    RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    }
}

/// An int16 `grid(rows, cols)` as one lattice of `spacing` at value step `step`, every
/// valid cell within `e`.
fn lattice_file(rows: usize, cols: usize, spacing: usize, step: f64, e: f64) -> Vec<u8> {
    let meta = i16_meta();
    let config = CompressConfig::default()
        .with_method(Method::Lattice(
            LatticeParams::default()
                .with_spacing(spacing)
                .unwrap()
                .with_value_step(step)
                .unwrap(),
        ))
        .unwrap()
        .with_max_error(e)
        .unwrap();
    compress_with(&grid(rows, cols), &meta, &config, &mut |_| {})
        .unwrap()
        .bytes
}

fn check(name: &str, make: impl FnOnce() -> Vec<u8>) {
    let (file, expected) = (
        dir().join(format!("{name}.odtl")),
        dir().join(format!("{name}.txt")),
    );
    if std::env::var_os("ODETLAP_BLESS").is_some() && !file.exists() {
        let bytes = make();
        let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
        let text: String = d.grid.values().iter().map(|v| format!("{v:e}\n")).collect();
        std::fs::write(&file, &bytes).unwrap();
        std::fs::write(&expected, text).unwrap();
    }
    let bytes = std::fs::read(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let want: Vec<f64> = std::fs::read_to_string(&expected)
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    let got = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(got.grid.len(), want.len());
    for (i, (a, b)) in got.grid.values().iter().zip(&want).enumerate() {
        assert!(
            (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-6,
            "{name} cell {i}: {a} against {b}"
        );
    }
}

#[test]
fn version_1_file_decodes_as_written() {
    check("v1", || {
        let meta = RasterMeta {
            nodata: Some(-32768.0),
            ..RasterMeta::new(SampleType::I16)
        };
        compress_with(
            &grid(24, 30),
            &meta,
            &CompressConfig::default().with_points(80).unwrap(),
            &mut |_| {},
        )
        .unwrap()
        .bytes
    });
    let info = inspect(&std::fs::read(dir().join("v1.odtl")).unwrap()).unwrap();
    assert_eq!(info.header.version, 1);
}

#[test]
fn version_2_tiled_file_decodes_as_written() {
    check("v2-tiled", || {
        let meta = RasterMeta {
            nodata: Some(-32768.0),
            ..RasterMeta::new(SampleType::I16)
        };
        let c = CompressConfig::default()
            .with_points(200)
            .unwrap()
            .with_tiles(tiles16())
            .unwrap();
        compress_with(&grid(40, 50), &meta, &c, &mut |_| {})
            .unwrap()
            .bytes
    });
    let info = inspect(&std::fs::read(dir().join("v2-tiled.odtl")).unwrap()).unwrap();
    assert_eq!(info.header.version, 2);
    assert_eq!(info.tiles.map(|t| t.1), Some(12));
}

#[test]
fn version_3_fitted_file_with_corrections_decodes_as_written() {
    check("v3-fitted", || {
        let meta = RasterMeta {
            nodata: Some(-32768.0),
            ..RasterMeta::new(SampleType::I16)
        };
        let p = FitParams::default()
            .with_spacing(5.0)
            .unwrap()
            .with_extras(12)
            .unwrap();
        let c = CompressConfig::default()
            .with_method(Method::Fitted(p))
            .unwrap()
            .with_max_error(3.0)
            .unwrap();
        compress_with(&grid(24, 30), &meta, &c, &mut |_| {})
            .unwrap()
            .bytes
    });
    let bytes = std::fs::read(dir().join("v3-fitted.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 3);
    assert!(info.sections.iter().any(|s| s.0 == "FITD"));
    assert!(info.sections.iter().any(|s| s.0 == "CORR"));
}

/// A tiled file with a correction layer: the paper's tiled points under the fitted
/// method's bound (`CompressConfig::default().with_tiles(tiles16()).unwrap().with_max_error(2.0).unwrap()` on
/// `grid(40, 50)`), written as version 3, then 4, by earlier releases. This release
/// refuses the fitted method on tiles rather than write the paper's points for it, so
/// the files are kept as written and only decoded.
fn tiled_with_corrections() -> Vec<u8> {
    panic!("written by an earlier release; this one does not write it again")
}

#[test]
fn version_3_tiled_file_with_corrections_decodes_as_written() {
    check("v3-tiled", tiled_with_corrections);
    let bytes = std::fs::read(dir().join("v3-tiled.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 3);
    assert_eq!(info.tiles.map(|t| t.1), Some(12));
    assert!(info.sections.iter().any(|s| s.0 == "CORR"));
}

#[test]
fn version_4_tiled_file_decodes_as_written() {
    // 530 rows of 16-cell tiles: two groups of streams down, two tiles across.
    check("v4-tiled", || {
        let meta = RasterMeta {
            nodata: Some(-32768.0),
            ..RasterMeta::new(SampleType::I16)
        };
        let c = CompressConfig::default()
            .with_points(300)
            .unwrap()
            .with_tiles(tiles16())
            .unwrap();
        compress_with(&grid(530, 17), &meta, &c, &mut |_| {})
            .unwrap()
            .bytes
    });
    let info = inspect(&std::fs::read(dir().join("v4-tiled.odtl")).unwrap()).unwrap();
    assert_eq!(info.header.version, 4);
    assert_eq!(info.tiles.map(|t| t.1), Some(34 * 2));
    assert!(info.sections.iter().any(|s| s.0 == "TGRP"));
}

#[test]
fn version_4_tiled_file_with_corrections_decodes_as_written() {
    check("v4-tiled-corrected", tiled_with_corrections);
    let bytes = std::fs::read(dir().join("v4-tiled-corrected.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 4);
    assert_eq!(info.tiles.map(|t| t.1), Some(12));
    assert!(info.sections.iter().any(|s| s.0 == "CORR"));
}

#[test]
fn version_1_float_file_decodes_as_written() {
    check("v1-float", || {
        let grid = represent(
            &synthetic::fractal_terrain(22, 27, 150.0, 8),
            SampleType::F32,
        );
        let meta = RasterMeta {
            georef: vec![GeoTag {
                code: 33550,
                value: TagValue::Doubles(vec![0.5, 0.5, 0.0]),
            }],
            ..RasterMeta::new(SampleType::F32)
        };
        compress_with(
            &grid,
            &meta,
            &CompressConfig::default().with_points(70).unwrap(),
            &mut |_| {},
        )
        .unwrap()
        .bytes
    });
    let info = inspect(&std::fs::read(dir().join("v1-float.odtl")).unwrap()).unwrap();
    assert_eq!(info.header.version, 1);
    assert_eq!(info.header.sample_type, SampleType::F32);
    assert_eq!(info.georef_tags, 1);
}

#[test]
fn version_5_lattice_file_with_corrections_decodes_as_written() {
    check("v5-lattice", || lattice_file(29, 33, 5, 4.0, 3.0));
    let info = inspect(&std::fs::read(dir().join("v5-lattice.odtl")).unwrap()).unwrap();
    assert_eq!(info.header.version, 5);
    // 6 x 7 blocks of 5 cells cover 29 x 33.
    assert_eq!(info.header.points, 42);
    assert!(info.sections.iter().any(|s| s.0 == "CORR"));
}

#[test]
fn version_5_tiled_lattice_file_decodes_as_written() {
    check("v5-tiles", || {
        let meta = RasterMeta {
            nodata: Some(-32768.0),
            ..RasterMeta::new(SampleType::I16)
        };
        // The first tile all voids (payload kind 0), the others lattices with their
        // own mixed-context layers (kind 2).
        let mut g = grid(40, 50);
        for r in 0..13 {
            for c in 0..16 {
                g.values_mut()[r * 50 + c] = f64::NAN;
            }
        }
        let config = CompressConfig::default()
            .with_method(Method::Lattice(
                LatticeParams::default().with_spacing(3).unwrap(),
            ))
            .unwrap()
            .with_tiles(Tiles::Always(Tiling::new(16, 0).unwrap()))
            .unwrap()
            .with_max_error(3.0)
            .unwrap();
        compress_with(&g, &meta, &config, &mut |_| {})
            .unwrap()
            .bytes
    });
    let info = inspect(&std::fs::read(dir().join("v5-tiles.odtl")).unwrap()).unwrap();
    assert_eq!(info.header.version, 5);
    // 3 x 4 tiles (rows 0..13, 13..26, 26..40; columns 0..12, 12..25, ...).
    assert_eq!(info.tiles.map(|t| t.1), Some(12));
    assert_eq!(info.lattice.len(), 11);
    assert!(!info.sections.iter().any(|s| s.0 == "CORR"));
}

#[test]
fn version_5_lattice_file_with_block_flags_decodes_as_written() {
    // 3 x 3 blocks of 32 cells (context model 3).
    check("v5-blocks", || lattice_file(70, 75, 3, 2.0, 2.0));
    let bytes = std::fs::read(dir().join("v5-blocks.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 5);
    assert!(info.sections.iter().any(|s| s.0 == "CORR"));
    // The section: its tag, its length (u32), the step (f64: 2·2 + 1), the model.
    let at = bytes.windows(4).position(|w| w == b"CORR").unwrap();
    assert_eq!(
        f64::from_le_bytes(bytes[at + 8..at + 16].try_into().unwrap()),
        5.0
    );
    assert_eq!(bytes[at + 16], 3);
}

/// A 70 x 75 int16 grid as one lattice every 9 cells (value step 4) under a detail layer
/// (base step 6), every valid cell within 3.
fn detail_file() -> Vec<u8> {
    detail_file_at(6.0)
}

/// [`detail_file`] with the detail layer's base step `delta`.
fn detail_file_at(delta: f64) -> Vec<u8> {
    let config = CompressConfig::default()
        .with_method(Method::Lattice(
            LatticeParams::default()
                .with_spacing(9)
                .unwrap()
                .with_value_step(4.0)
                .unwrap()
                .with_detail_step(delta)
                .unwrap(),
        ))
        .unwrap()
        .with_max_error(3.0)
        .unwrap();
    compress_with(&grid(70, 75), &i16_meta(), &config, &mut |_| {})
        .unwrap()
        .bytes
}

#[test]
fn version_5_file_with_a_detail_layer_decodes_as_written() {
    // One tile of payload kind 3: a lattice every 9 cells, a detail layer (CDF 9/7, 3
    // levels on 70 x 75) and a correction layer within 3, all in the tile's payload.
    check("v5-detail", detail_file);
    let bytes = std::fs::read(dir().join("v5-detail.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 5);
    assert!(!info.sections.iter().any(|s| s.0 == "CORR"));
    // The directory: one tile (layout 0, count 1) of payload kind 3.
    let at = bytes.windows(4).position(|w| w == b"TDIR").unwrap();
    assert_eq!(&bytes[at + 8..at + 11], &[0, 1, 3]);
}

#[test]
fn version_6_file_with_a_mixed_detail_layer_decodes_as_written() {
    // One tile of payload kind 4: the v5-detail recipe, its detail layer coded by the
    // mixed coder, in the compact container.
    check("v6-detail-mixed", detail_file);
    let bytes = std::fs::read(dir().join("v6-detail-mixed.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 6);
    assert!(!info.sections.iter().any(|s| s.0 == "CORR"));
    // The directory (its length as LEB128 after the tag): one tile (layout 0, count 1)
    // of payload kind 4.
    let at = bytes.windows(4).position(|w| w == b"TDIR").unwrap() + 5;
    assert_eq!(&bytes[at..at + 3], &[0, 1, 4]);
}

/// UTM georeferencing (integers and fractions among the doubles) on an int16 grid with
/// a nodata value.
fn utm_meta() -> RasterMeta {
    RasterMeta {
        georef: vec![
            GeoTag {
                code: 33550,
                value: TagValue::Doubles(vec![30.0, 30.0, 0.0]),
            },
            GeoTag {
                code: 33922,
                value: TagValue::Doubles(vec![0.0, 0.0, 0.0, 429252.31, 5150885.42, 0.0]),
            },
            GeoTag {
                code: 34735,
                value: TagValue::Shorts(vec![1, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, 26915]),
            },
            GeoTag {
                code: 34737,
                value: TagValue::Ascii("NAD83 / UTM zone 15N|".into()),
            },
        ],
        ..i16_meta()
    }
}

/// A 29 x 33 grid with `utm_meta` as a lattice every 5 cells with its correction layer.
fn georef_file() -> Vec<u8> {
    lattice5_file(&utm_meta())
}

/// A 29 x 33 grid with `meta` as a lattice every 5 cells at value step 4 with its
/// correction layer within 3.
fn lattice5_file(meta: &RasterMeta) -> Vec<u8> {
    lattice5_within(meta, 3.0)
}

/// [`lattice5_file`] within `e`.
fn lattice5_within(meta: &RasterMeta, e: f64) -> Vec<u8> {
    let config = CompressConfig::default()
        .with_method(Method::Lattice(
            LatticeParams::default()
                .with_spacing(5)
                .unwrap()
                .with_value_step(4.0)
                .unwrap(),
        ))
        .unwrap()
        .with_max_error(e)
        .unwrap();
    compress_with(&grid(29, 33), meta, &config, &mut |_| {})
        .unwrap()
        .bytes
}

#[test]
fn version_6_file_with_georeferencing_decodes_as_written() {
    // Version 5's sections in the compact container: an int16 grid with a nodata value,
    // UTM georeferencing (integers and fractions among the doubles) and a lattice with
    // its correction layer.
    let meta = utm_meta();
    check("v6-georef", georef_file);
    let bytes = std::fs::read(dir().join("v6-georef.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 6);
    assert_eq!(info.header.nodata, Some(-32768.0));
    let tags: Vec<&str> = info.sections.iter().map(|s| s.0.as_str()).collect();
    assert_eq!(tags, ["GEOZ", "MASK", "TDIR", "TDAT", "CORR"]);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(d.meta.georef, meta.georef);
    assert_eq!(d.meta.nodata, Some(-32768.0));
}

#[test]
fn version_7_file_with_georeferencing_decodes_as_written() {
    // The v6-georef recipe in version 7's container: one-byte section ids, the header's
    // numbers and the georeferencing's doubles as version-7 numbers, its keys by their
    // structure.
    check("v7-georef", georef_file);
    let bytes = std::fs::read(dir().join("v7-georef.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 7);
    assert_eq!(info.header.nodata, Some(-32768.0));
    let tags: Vec<&str> = info.sections.iter().map(|s| s.0.as_str()).collect();
    assert_eq!(tags, ["GEOZ", "MASK", "TDIR", "TDAT", "CORR"]);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(d.meta.georef, utm_meta().georef);
    let v6 = std::fs::read(dir().join("v6-georef.odtl")).unwrap();
    assert!(
        bytes.len() + 30 < v6.len(),
        "{} against {}",
        bytes.len(),
        v6.len()
    );
}

/// GDAL's five tags of a geographic SRTM-style grid (`voids/N22W160.tif`'s).
fn geographic_meta() -> RasterMeta {
    RasterMeta {
        georef: vec![
            GeoTag {
                code: 33550,
                value: TagValue::Doubles(vec![1.0 / 1200.0, 1.0 / 1200.0, 0.0]),
            },
            GeoTag {
                code: 33922,
                value: TagValue::Doubles(vec![
                    0.0,
                    0.0,
                    0.0,
                    -160.00041666666667,
                    23.000416666666666,
                    0.0,
                ]),
            },
            GeoTag {
                code: 34735,
                value: TagValue::Shorts(vec![
                    1, 1, 0, 7, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326, 2049, 34737, 7, 0,
                    2054, 0, 1, 9102, 2057, 34736, 1, 1, 2059, 34736, 1, 0,
                ]),
            },
            GeoTag {
                code: 34736,
                value: TagValue::Doubles(vec![298.257223563, 6378137.0]),
            },
            GeoTag {
                code: 34737,
                value: TagValue::Ascii("WGS 84|".into()),
            },
        ],
        ..i16_meta()
    }
}

#[test]
fn version_7_file_with_sets_of_georeferencing_tags_decodes_as_written() {
    // The v7-georef recipe with a GDAL-written geographic grid's tags: its placement (a
    // cell of 1/1200 degree, the corner on the half-cell grid) and its WGS 84 set, one
    // entry each.
    let make = || lattice5_file(&geographic_meta());
    check("v7-georef-sets", make);
    let bytes = std::fs::read(dir().join("v7-georef-sets.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 7);
    let geoz = info.sections.iter().find(|s| s.0 == "GEOZ").unwrap();
    assert!(geoz.1 <= 12, "GEOZ of {} bytes", geoz.1);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(d.meta.georef, geographic_meta().georef);
}

#[test]
fn version_8_file_with_a_curvature_limit_decodes_as_written() {
    // Version 7's sections and a curvature limit (`CURV`, the grid's largest), which the
    // decoder applies: a lattice every 5 cells at value step 4 within 2, whose nearest
    // multiples leave pits and bumps the limit takes down.
    let make = || lattice5_within(&i16_meta(), 2.0);
    check("v8-curvature", make);
    let bytes = std::fs::read(dir().join("v8-curvature.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 8);
    let tags: Vec<&str> = info.sections.iter().map(|s| s.0.as_str()).collect();
    assert_eq!(tags, ["MASK", "TDIR", "TDAT", "CORR", "CURV", "STAT"]);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    let written = represent(&d.grid, SampleType::I16);
    let original = grid(29, 33);
    assert_eq!(terrain::spikes(&original, &written).cells, 0);
    assert!(compare(&original, &written).max_abs <= 2.0);
}

/// A rough int16 grid its neighbours predict (`synthetic::rough_terrain`), a void at
/// (1, 2).
fn rough(rows: usize, cols: usize) -> Grid {
    let mut g = synthetic::rough_terrain(rows, cols, 80.0, 99);
    g.values_mut()[cols + 2] = f64::NAN;
    g
}

#[test]
fn version_9_file_with_a_predicted_layer_decodes_as_written() {
    // The search within 5 m on a rough grid: one node and a correction layer whose
    // multiples count steps from each cell's prediction by fitted taps.
    let make = || {
        let config = CompressConfig::default()
            .with_method(Method::Lattice(LatticeParams::default()))
            .unwrap()
            .with_max_error(5.0)
            .unwrap();
        compress_with(&rough(31, 37), &i16_meta(), &config, &mut |_| {})
            .unwrap()
            .bytes
    };
    check("v9-predicted", make);
    let bytes = std::fs::read(dir().join("v9-predicted.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    assert_eq!(info.header.version, 9);
    let tags: Vec<&str> = info.sections.iter().map(|s| s.0.as_str()).collect();
    assert_eq!(tags, ["MASK", "TDIR", "TDAT", "CORR", "CURV", "STAT"]);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    let written = represent(&d.grid, SampleType::I16);
    assert!(compare(&rough(31, 37), &written).max_abs <= 5.0);
}

#[test]
fn version_10_file_with_a_run_coded_detail_layer_decodes_as_written() {
    // One tile of payload kind 5: the v5-detail recipe at a detail step of 24, its
    // layer coded by the run coder (most of the finest bands' runs flagged zero).
    let make = || detail_file_at(24.0);
    check("v10-detail-runs", make);
    let bytes = std::fs::read(dir().join("v10-detail-runs.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    // Version 10: written only for a tile of payload kind 5.
    assert_eq!(info.header.version, 10);
    let tags: Vec<&str> = info.sections.iter().map(|s| s.0.as_str()).collect();
    assert_eq!(tags, ["MASK", "TDIR", "TDAT", "CURV", "STAT"]);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    let written = represent(&d.grid, SampleType::I16);
    assert!(compare(&grid(70, 75), &written).max_abs <= 3.0);
}

#[test]
fn version_11_file_with_a_primed_detail_layer_decodes_as_written() {
    // One tile of payload kind 6: the v10-detail-runs recipe, its layer coded by the
    // run coder from the learned starting states.
    let make = || detail_file_at(24.0);
    check("v11-detail-primed", make);
    let bytes = std::fs::read(dir().join("v11-detail-primed.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    // Version 11: written only for a tile of payload kind 6.
    assert_eq!(info.header.version, 11);
    let tags: Vec<&str> = info.sections.iter().map(|s| s.0.as_str()).collect();
    assert_eq!(tags, ["MASK", "TDIR", "TDAT", "CURV", "STAT"]);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    let written = represent(&d.grid, SampleType::I16);
    assert!(compare(&grid(70, 75), &written).max_abs <= 3.0);
    // The same layer from ½ (version 10) is larger.
    let runs = std::fs::read(dir().join("v10-detail-runs.odtl")).unwrap();
    assert!(
        bytes.len() < runs.len(),
        "{} against {}",
        bytes.len(),
        runs.len()
    );
}

#[test]
fn version_12_file_with_short_steps_decodes_as_written() {
    // One tile of payload kind 7: the v11-detail-primed recipe, its lattice's, detail
    // layer's and correction layer's steps (4, 24 and 7) in a byte each.
    let make = || detail_file_at(24.0);
    check("v12-detail-short", make);
    let bytes = std::fs::read(dir().join("v12-detail-short.odtl")).unwrap();
    let info = inspect(&bytes).unwrap();
    // Version 12: written only for a tile of payload kind 7.
    assert_eq!(info.header.version, 12);
    let tags: Vec<&str> = info.sections.iter().map(|s| s.0.as_str()).collect();
    assert_eq!(tags, ["MASK", "TDIR", "TDAT", "CURV", "STAT"]);
    let d = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    let written = represent(&d.grid, SampleType::I16);
    assert!(compare(&grid(70, 75), &written).max_abs <= 3.0);
    // The same layers as version 11, in 7 + 7 + 7 + 1 bytes fewer.
    let primed = std::fs::read(dir().join("v11-detail-primed.odtl")).unwrap();
    assert_eq!(primed.len() - bytes.len(), 22);
    let old = decompress_with(&primed, &DecodeLimits::default()).unwrap();
    let bits = |g: &odetlap::Grid| g.values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&old.grid), bits(&d.grid));
}
