//! Tiled files: round trips, thread-count independence, window decodes, damage.

use super::in_pool;
use crate::*;

fn terrain(rows: usize, cols: usize) -> Grid {
    represent(
        &synthetic::fractal_terrain(rows, cols, 600.0, 5),
        SampleType::I16,
    )
}

fn tiled(size: usize, margin: usize) -> CompressConfig {
    CompressConfig::paper()
        .with_tiles(Tiles::Always(Tiling { size, margin }))
        .unwrap()
}

#[test]
fn tiled_files_are_the_same_for_any_thread_count() {
    let grid = terrain(150, 170);
    let meta = RasterMeta::new(SampleType::I16);
    let c = tiled(64, 12).with_points(900).unwrap();
    let one = in_pool(1, || {
        crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap()
    });
    let two = in_pool(2, || {
        crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap()
    });
    assert_eq!(one.bytes, two.bytes);
    assert_eq!(one.points, 900);
    let info = inspect(&one.bytes).unwrap();
    assert_eq!(
        info.research.as_ref().unwrap().header.version,
        crate::research::container::VERSION_GROUPED
    );
    assert_eq!(info.header.points, 900);
    let d1 = in_pool(1, || {
        crate::research::decompress(&one.bytes, &DecodeLimits::default()).unwrap()
    });
    let d2 = in_pool(2, || {
        crate::research::decompress(&one.bytes, &DecodeLimits::default()).unwrap()
    });
    assert_eq!(d1.grid, d2.grid);
    // What compress reported is what the decoder gives.
    assert_eq!(
        compare(&grid, &represent(&d1.grid, SampleType::I16)),
        one.stats
    );
}

#[test]
fn a_window_decodes_to_the_same_cells_as_the_full_grid() {
    let grid = terrain(150, 170);
    let meta = RasterMeta::new(SampleType::I16);
    let bytes = crate::research::compress(
        &grid,
        &meta,
        &tiled(64, 12).with_points(700).unwrap(),
        &mut |_| {},
    )
    .unwrap()
    .bytes;
    let full = crate::research::decompress(&bytes, &DecodeLimits::default())
        .unwrap()
        .grid;
    for w in [
        Rect {
            r0: 0,
            r1: 150,
            c0: 0,
            c1: 170,
        },
        Rect {
            r0: 10,
            r1: 20,
            c0: 100,
            c1: 101,
        },
        Rect {
            r0: 40,
            r1: 110,
            c0: 50,
            c1: 140,
        },
        Rect {
            r0: 149,
            r1: 150,
            c0: 0,
            c1: 170,
        },
    ] {
        let part = crate::research::decompress_with_progress(
            &bytes,
            &DecodeLimits::default(),
            Some(w),
            &mut |_, _| {},
        )
        .unwrap()
        .grid;
        assert_eq!((part.rows(), part.cols()), (w.rows(), w.cols()));
        for r in 0..w.rows() {
            for c in 0..w.cols() {
                assert_eq!(
                    part.get(r, c),
                    full.get(w.r0 + r, w.c0 + c),
                    "{w:?} {r},{c}"
                );
            }
        }
    }
    let bad = Rect {
        r0: 10,
        r1: 10,
        c0: 0,
        c1: 5,
    };
    assert!(crate::research::decompress_with_progress(
        &bytes,
        &DecodeLimits::default(),
        Some(bad),
        &mut |_, _| {}
    )
    .is_err());
    let outside = Rect {
        r0: 0,
        r1: 151,
        c0: 0,
        c1: 5,
    };
    assert!(crate::research::decompress_with_progress(
        &bytes,
        &DecodeLimits::default(),
        Some(outside),
        &mut |_, _| {}
    )
    .is_err());
}

#[test]
fn tiles_keep_voids_and_cope_with_a_tile_that_is_all_void() {
    let mut grid = terrain(130, 130);
    for r in 0..64 {
        for c in 0..64 {
            grid.values_mut()[r * 130 + c] = f64::NAN;
        }
    }
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    let out = crate::research::compress(
        &grid,
        &meta,
        &tiled(64, 16).with_points(500).unwrap(),
        &mut |_| {},
    )
    .unwrap();
    let back = crate::research::decompress(&out.bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(back.grid.void_mask(), grid.void_mask());
    assert!(out.stats.max_abs.is_finite());
    assert_eq!(inspect(&out.bytes).unwrap().header.points, 500);
}

#[test]
fn tiled_reconstruction_is_close_to_the_whole_one_and_has_no_seams() {
    let grid = terrain(200, 200);
    let meta = RasterMeta::new(SampleType::I16);
    let whole = crate::research::compress(
        &grid,
        &meta,
        &CompressConfig::paper().with_points(1200).unwrap(),
        &mut |_| {},
    )
    .unwrap();
    let tiled = crate::research::compress(
        &grid,
        &meta,
        &tiled(100, 24).with_points(1200).unwrap(),
        &mut |_| {},
    )
    .unwrap();
    assert!(
        tiled.stats.rms < 1.15 * whole.stats.rms,
        "tiled {:?} vs whole {:?}",
        tiled.stats,
        whole.stats
    );
    // Max error on the cells next to the tile border (rows and columns 98..102) against
    // the rest.
    let back = crate::research::decompress(&tiled.bytes, &DecodeLimits::default())
        .unwrap()
        .grid;
    let (mut border, mut inner) = (0.0f64, 0.0f64);
    for r in 0..200 {
        for c in 0..200 {
            let e = (SampleType::I16.represent(back.get(r, c)) - grid.get(r, c)).abs();
            if (98..102).contains(&r) || (98..102).contains(&c) {
                border = border.max(e);
            } else {
                inner = inner.max(e);
            }
        }
    }
    assert!(
        border <= 1.5 * inner,
        "border {border} vs elsewhere {inner}"
    );
}

/// Recomputes the CRC of an edited file.
fn reseal(b: &mut [u8]) {
    let n = b.len();
    let crc = crc32fast::hash(&b[..n - 4]);
    b[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn damaged_tiled_files_are_errors() {
    let grid = terrain(70, 80);
    let meta = RasterMeta::new(SampleType::I16);
    let bytes = crate::research::compress(
        &grid,
        &meta,
        &tiled(32, 8).with_points(200).unwrap(),
        &mut |_| {},
    )
    .unwrap()
    .bytes;
    for n in 0..bytes.len() {
        assert!(crate::research::decompress(&bytes[..n], &DecodeLimits::default()).is_err());
    }
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0x10;
        assert!(
            crate::research::decompress(&b, &DecodeLimits::default()).is_err(),
            "byte {i}"
        );
    }
    // Consistent checksums over inconsistent contents: every edit of the tile
    // directory's fields is refused or decodes, never panics.
    let dir = bytes
        .windows(4)
        .position(|w| w == b"TILE")
        .expect("a TILE section")
        + 8;
    for i in dir..dir + 12 + 8 * 9 {
        for v in [0u8, 1, 0xff] {
            let mut b = bytes.clone();
            b[i] = v;
            reseal(&mut b);
            let _ = crate::research::decompress(&b, &DecodeLimits::default());
        }
    }
    let mut b = bytes.clone();
    b[dir] = 8; // tile size 8: below the minimum
    reseal(&mut b);
    assert!(matches!(
        crate::research::decompress(&b, &DecodeLimits::default()),
        Err(Error::Corrupt(_))
    ));
}

#[test]
fn decoding_reports_tile_progress_up_to_the_tiles_it_needs() {
    let grid = terrain(100, 100);
    let meta = RasterMeta::new(SampleType::I16);
    let bytes = crate::research::compress(
        &grid,
        &meta,
        &tiled(32, 8).with_points(300).unwrap(),
        &mut |_| {},
    )
    .unwrap()
    .bytes;
    let mut seen = Vec::new();
    let d = crate::research::decompress_with_progress(
        &bytes,
        &DecodeLimits::default(),
        None,
        &mut |a, b| seen.push((a, b)),
    )
    .unwrap();
    assert_eq!(seen.last(), Some(&(16, 16)), "4x4 tiles: {seen:?}");
    assert!(seen.windows(2).all(|w| w[0].0 < w[1].0));
    assert_eq!(
        d.grid,
        crate::research::decompress(&bytes, &DecodeLimits::default())
            .unwrap()
            .grid
    );
    // A window in one corner needs the corner tile and its neighbours only.
    let w = Rect {
        r0: 0,
        r1: 5,
        c0: 0,
        c1: 5,
    };
    seen.clear();
    crate::research::decompress_with_progress(
        &bytes,
        &DecodeLimits::default(),
        Some(w),
        &mut |a, b| seen.push((a, b)),
    )
    .unwrap();
    assert_eq!(seen.last(), Some(&(1, 1)), "{seen:?}");
}

#[test]
fn grouped_streams_hold_the_tiles_points() {
    // 600 rows of 16-cell tiles make two groups down (32 tiles a side each).
    let grid = terrain(600, 40);
    let meta = RasterMeta::new(SampleType::I16);
    let bytes = crate::research::compress(
        &grid,
        &meta,
        &tiled(16, 4).with_points(500).unwrap(),
        &mut |_| {},
    )
    .unwrap()
    .bytes;
    let info = inspect(&bytes).unwrap();
    assert_eq!(
        info.research.as_ref().unwrap().header.version,
        crate::research::container::VERSION_GROUPED
    );
    assert!(info.sections.iter().any(|s| s.0 == "TGRP"));
    let parts = crate::research::container::read(&bytes, &DecodeLimits::default()).unwrap();
    let (layout, tiles) = parts.tiles.expect("a tiled file");
    assert_eq!(layout.tile_grid(), (38, 3));
    assert!(tiles.iter().all(|t| !t.is_empty()));
    let (h, rh, cols) = (&parts.header, &parts.research, parts.header.cols);
    use crate::research::codec::point_tiles::{decode_tile_groups, encode_tile_groups};
    let (dir, data) = encode_tile_groups(&layout, &tiles, cols, rh.scheme, rh.z_step).unwrap();
    let (_, grouped) = decode_tile_groups(h, (rh.scheme, rh.z_step), &dir, &data).unwrap();
    assert_eq!(grouped, tiles);
}

#[test]
fn auto_tiles_are_small_when_every_tile_stops_on_its_own() {
    let c = CompressConfig::paper;
    let (big, small) = ((600, 530), (512, 400));
    let tiling = |c: CompressConfig, (r, k): (usize, usize)| c.tiling(r, k);
    // A point budget (the default one included) is shared: large tiles.
    assert_eq!(tiling(c(), big), Some(Tiling::DEFAULT));
    assert_eq!(
        tiling(c().with_points(5000).unwrap(), big),
        Some(Tiling::DEFAULT)
    );
    assert_eq!(
        tiling(
            c().with_max_rms(5.0).unwrap().with_points(5000).unwrap(),
            big
        ),
        Some(Tiling::DEFAULT)
    );
    assert_eq!(
        tiling(
            c().with_max_error(3.0).unwrap().with_points(5000).unwrap(),
            big
        ),
        Some(Tiling::DEFAULT)
    );
    // Each tile stops on its own: small tiles.
    assert_eq!(
        tiling(c().with_max_rms(5.0).unwrap(), big),
        Some(Tiling::SMALL)
    );
    assert_eq!(tiling(c().with_iterations(20), big), Some(Tiling::SMALL));
    assert_eq!(
        tiling(c().with_max_error(3.0).unwrap(), big),
        Some(Tiling::SMALL)
    );
    // Small grids are one piece; explicit choices stand.
    assert_eq!(tiling(c().with_max_rms(5.0).unwrap(), small), None);
    assert_eq!(tiling(c().with_tiles(Tiles::Never).unwrap(), big), None);
    let t = Tiling {
        size: 40,
        margin: 5,
    };
    assert_eq!(
        tiling(
            c().with_max_rms(5.0)
                .unwrap()
                .with_tiles(Tiles::Always(t))
                .unwrap(),
            small
        ),
        Some(t)
    );
}
