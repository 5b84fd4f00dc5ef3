//! Golden files of format 1.0 (`tests/golden/f1-*.odtl`): one for every payload kind and
//! sample type, voids, tiles, georeferencing and a curvature limit. Each decodes to the
//! values written beside it (`.txt`: the grid as its raster type holds it, one value a
//! line, row-major, NaN for voids) and its recipe re-encodes it byte for byte.
//!
//! `ODETLAP_BLESS=1 cargo test -p odetlap --lib golden` writes the files that are missing
//! (a new recipe); it never rewrites a committed one. The files' metadata names release
//! 0.1.0 as their encoder whatever release runs the recipe (that entry is the only one
//! a release changes), so the recipes' files are pinned to it before they are compared.

use crate::codec::{self, Metadata};
use crate::*;
use std::path::PathBuf;

/// The encoder release golden files name.
const GOLDEN_RELEASE: (u64, u64, u64) = (0, 1, 0);

/// The effort level whose searches are those that wrote the golden files (before levels).
const SEARCH_BEFORE_LEVELS: u8 = 6;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// A fractal int16 terrain with one void cell.
fn grid(rows: usize, cols: usize) -> Grid {
    let mut g = represent(
        &synthetic::fractal_terrain(rows, cols, 300.0, 3),
        SampleType::I16,
    );
    g.values_mut()[cols + 2] = f64::NAN;
    g
}

fn meta(sample_type: SampleType, nodata: Option<f64>) -> RasterMeta {
    RasterMeta {
        nodata,
        ..RasterMeta::new(sample_type)
    }
}

fn lattice(spacing: usize, step: f64, detail: Option<f64>) -> CompressConfig {
    let mut p = LatticeParams::default()
        .with_spacing(spacing)
        .unwrap()
        .with_value_step(step)
        .unwrap();
    if let Some(d) = detail {
        p = p.with_detail_step(d).unwrap();
    }
    CompressConfig::lattice()
        .with_method(Method::Lattice(p))
        .unwrap()
}

/// `bytes` with its metadata's encoder pinned to [`GOLDEN_RELEASE`] and without the
/// effort level (the golden files predate its entry).
fn pinned(bytes: &[u8]) -> Vec<u8> {
    codec::with_metadata(
        &codec::without_effort(bytes).unwrap(),
        &Metadata {
            encoder: Some(GOLDEN_RELEASE),
            ..Metadata::default()
        },
    )
    .unwrap()
}

/// The golden file `name`: decoded to its values and re-encoded by `make` byte for
/// byte, the file `make` writes recording the effort level `effort` (`None`: a recipe
/// that gives every setting, so no search ran). Returns its bytes.
fn check(name: &str, effort: Option<u8>, make: impl FnOnce() -> Vec<u8>) -> Vec<u8> {
    let (file, expected) = (
        dir().join(format!("{name}.odtl")),
        dir().join(format!("{name}.txt")),
    );
    let made = make();
    assert_eq!(inspect(&made).unwrap().metadata.effort, effort, "{name}");
    let made = pinned(&made);
    if std::env::var_os("ODETLAP_BLESS").is_some() && !file.exists() {
        let d = decompress_with(&made, &DecodeLimits::default()).unwrap();
        let grid = represent(&d.grid, d.meta.sample_type);
        let text: String = grid.values().iter().map(|v| format!("{v:e}\n")).collect();
        std::fs::write(&file, &made).unwrap();
        std::fs::write(&expected, text).unwrap();
    }
    let bytes = std::fs::read(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    assert!(
        made == bytes,
        "{name}: the recipe writes {} bytes, not the golden file's {} (or other bytes)",
        made.len(),
        bytes.len()
    );
    let want: Vec<f64> = std::fs::read_to_string(&expected)
        .unwrap()
        .lines()
        .map(|l| l.parse().unwrap())
        .collect();
    let got = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    let grid = represent(&got.grid, got.meta.sample_type);
    assert_eq!(grid.len(), want.len());
    let exact = got.meta.sample_type.is_integer();
    for (i, (a, b)) in grid.values().iter().zip(&want).enumerate() {
        // Integer rasters decode to the same integers; float ones within 1e-6.
        let same = if exact {
            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
        } else {
            (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-6
        };
        assert!(same, "{name} cell {i}: {a} against {b}");
    }
    assert_eq!(inspect(&bytes).unwrap().header.format, (1, 0));
    bytes
}

/// The payload kinds of a file's tiles, in tile order.
fn kinds(bytes: &[u8]) -> Vec<u8> {
    let parts = codec::read(bytes, &DecodeLimits::default()).unwrap();
    parts
        .lattice
        .tiles
        .iter()
        .map(|t| match (&t.values, &t.detail, &t.corrections) {
            (None, _, _) => 0,
            (Some(_), Some(_), _) => 3,
            (Some(_), None, Some(_)) => 2,
            (Some(_), None, None) => 1,
        })
        .collect()
}

#[test]
fn a_lattice_alone_int16() {
    // One tile of kind 1: 6 x 7 blocks of 5 cells at value step 4, no bound.
    let b = check("f1-lattice-i16", None, || {
        compress_with(
            &grid(29, 33),
            &meta(SampleType::I16, Some(-32768.0)),
            &lattice(5, 4.0, None),
        )
        .unwrap()
        .bytes
    });
    let info = inspect(&b).unwrap();
    assert_eq!(kinds(&b), [1]);
    let l = info.header.layers;
    assert!(!l.detail && !l.correction && !l.predicted && l.curvature);
    assert_eq!((info.nodes, info.header.nodata), (42, Some(-32768.0)));
    assert!(info.sections.iter().any(|s| s.0 == "MASK"));
}

#[test]
fn a_corrected_lattice_uint16_with_voids() {
    // One tile of kind 2: a uint16 grid with a block of voids, every valid cell within 2.
    let b = check("f1-corrected-u16", None, || {
        let mut g = grid(40, 44);
        for (i, v) in g.values_mut().iter_mut().enumerate() {
            let (r, c) = (i / 44, i % 44);
            *v = if (10..18).contains(&r) && (5..20).contains(&c) {
                f64::NAN
            } else if v.is_nan() {
                *v
            } else {
                *v + 1000.0
            };
        }
        compress_with(
            &g,
            &meta(SampleType::U16, Some(65535.0)),
            &lattice(5, 4.0, None).with_max_error(2.0).unwrap(),
        )
        .unwrap()
        .bytes
    });
    let info = inspect(&b).unwrap();
    assert_eq!(kinds(&b), [2]);
    assert!(info.header.layers.correction && info.header.layers.curvature);
    assert_eq!(info.metadata.max_error_asked, Some(2.0));
    assert!(info.metadata.max_error.unwrap() <= 2.0);
}

#[test]
fn a_detail_layer_int16() {
    // One tile of kind 3: a lattice every 9 cells, a detail layer (3 levels on 70 x 75)
    // and a correction layer within 3.
    let b = check("f1-detail-i16", None, || {
        compress_with(
            &grid(70, 75),
            &meta(SampleType::I16, Some(-32768.0)),
            &lattice(9, 4.0, Some(6.0)).with_max_error(3.0).unwrap(),
        )
        .unwrap()
        .bytes
    });
    assert_eq!(kinds(&b), [3]);
    let l = inspect(&b).unwrap().header.layers;
    assert!(l.detail && l.correction);
}

#[test]
fn a_predicted_correction_layer_int32() {
    // A rough int32 grid its neighbours predict: within 5 the predicted layer.
    let b = check("f1-predicted-i32", Some(SEARCH_BEFORE_LEVELS), || {
        compress_with(
            &synthetic::rough_terrain(40, 44, 80.0, 99),
            &meta(SampleType::I32, None),
            &CompressConfig::lattice()
                .with_method(Method::Lattice(LatticeParams::default()))
                .unwrap()
                .with_max_error(5.0)
                .unwrap()
                .with_effort(SEARCH_BEFORE_LEVELS)
                .unwrap(),
        )
        .unwrap()
        .bytes
    });
    let l = inspect(&b).unwrap().header.layers;
    assert!(l.correction && l.predicted);
}

#[test]
fn tiles_with_a_void_tile_float32() {
    // 3 x 4 tiles of 16 cells (margin 0), the first all voids (kind 0), the others
    // lattices with detail layers (kind 3), float32 values.
    let b = check("f1-tiles-f32", None, || {
        let mut g = synthetic::fractal_terrain(40, 50, 120.0, 7);
        for r in 0..13 {
            for c in 0..12 {
                g.values_mut()[r * 50 + c] = f64::NAN;
            }
        }
        let g = represent(&g, SampleType::F32);
        compress_with(
            &g,
            &meta(SampleType::F32, None),
            &lattice(3, 0.5, Some(1.0))
                .with_tiles(Tiles::Always(Tiling::new(16, 0).unwrap()))
                .unwrap()
                .with_max_error(0.75)
                .unwrap(),
        )
        .unwrap()
        .bytes
    });
    let k = kinds(&b);
    assert_eq!(k.len(), 12);
    assert_eq!(k[0], 0);
    assert!(k[1..].iter().all(|&x| x == 3), "{k:?}");
    assert_eq!(inspect(&b).unwrap().header.sample_type, SampleType::F32);
}

/// UTM georeferencing (integers and fractions among the doubles).
fn utm_tags() -> Vec<GeoTag> {
    vec![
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
    ]
}

/// The five tags GDAL writes for an SRTM tile (`voids/N22W160.tif`'s): the WGS 84
/// geographic set and a placement at a whole fraction of a degree.
fn srtm_tags() -> Vec<GeoTag> {
    vec![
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
                -384_001.0 / 2400.0,
                55_201.0 / 2400.0,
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
    ]
}

#[test]
fn georeferencing_under_a_byte_budget_float64() {
    // A float64 grid with UTM georeferencing under a budget of 900 bytes: the search's
    // file, its curvature limit written exactly.
    let b = check("f1-georef-f64", Some(SEARCH_BEFORE_LEVELS), || {
        let g = synthetic::fractal_terrain(60, 64, 200.0, 11);
        let m = RasterMeta {
            georef: utm_tags(),
            ..meta(SampleType::F64, None)
        };
        let config = CompressConfig::lattice()
            .with_method(Method::Lattice(LatticeParams::default()))
            .unwrap()
            // 900 for the search: the effort level's entry (3 bytes) and the 4 its
            // section's and the file's lengths may grow by are kept out of the budget.
            .with_bytes(907)
            .unwrap()
            .with_effort(SEARCH_BEFORE_LEVELS)
            .unwrap();
        compress_with(&g, &m, &config).unwrap().bytes
    });
    assert!(b.len() <= 900);
    let d = decompress_with(&b, &DecodeLimits::default()).unwrap();
    assert_eq!(d.meta.georef, utm_tags());
    assert!(inspect(&b).unwrap().header.layers.curvature);
}

#[test]
fn gdal_srtm_georeferencing_int16() {
    let b = check("f1-georef-sets-i16", None, || {
        let m = RasterMeta {
            georef: srtm_tags(),
            ..meta(SampleType::I16, Some(-32768.0))
        };
        compress_with(
            &grid(29, 33),
            &m,
            &lattice(5, 4.0, None).with_max_error(3.0).unwrap(),
        )
        .unwrap()
        .bytes
    });
    let d = decompress_with(&b, &DecodeLimits::default()).unwrap();
    assert_eq!(d.meta.georef, srtm_tags());
    // The five tags in a few bytes: the two sets.
    let geoz = inspect(&b)
        .unwrap()
        .sections
        .into_iter()
        .find(|s| s.0 == "GEOZ");
    assert!(geoz.is_some_and(|s| s.1 <= 16));
}

#[test]
fn pinning_the_encoder_changes_the_metadata_alone() {
    let file = compress_with(
        &grid(29, 33),
        &meta(SampleType::I16, None),
        &lattice(5, 4.0, None),
    )
    .unwrap()
    .bytes;
    let p = pinned(&file);
    let (a, b) = (inspect(&file).unwrap(), inspect(&p).unwrap());
    assert_eq!(b.metadata.encoder, Some(GOLDEN_RELEASE));
    assert_eq!(a.metadata.encoder, Some(codec::metadata_release()));
    assert_eq!(a.header, b.header);
    let (x, y) = (
        decompress_with(&file, &DecodeLimits::default()).unwrap(),
        decompress_with(&p, &DecodeLimits::default()).unwrap(),
    );
    assert!(x
        .grid
        .values()
        .iter()
        .zip(y.grid.values())
        .all(|(u, v)| u.to_bits() == v.to_bits()));
}
