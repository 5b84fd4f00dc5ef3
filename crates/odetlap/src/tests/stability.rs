//! Damaged files give errors, never panics or wrong grids: every truncated prefix, every
//! single-bit flip, wrong magic and version, and limits.

use crate::research::*;
use crate::*;

fn sample_file() -> Vec<u8> {
    let mut grid = Grid::from_fn(16, 20, |r, c| (r * 3 + c * c) as f64);
    grid.values_mut()[5] = f64::NAN;
    let meta = RasterMeta {
        nodata: Some(-9999.0),
        georef: vec![GeoTag {
            code: 33550,
            value: TagValue::Doubles(vec![1.0, 1.0, 0.0]),
        }],
        ..RasterMeta::new(SampleType::I16)
    };
    crate::research::compress(
        &grid,
        &meta,
        &CompressConfig::paper().with_points(40).unwrap(),
        &mut |_| {},
    )
    .unwrap()
    .bytes
}

/// A small file of each kind the format has: int with a void, float, a void block (mask
/// section), tiled, fitted with an error-bounding correction layer, tiled with one.
fn kinds() -> Vec<(&'static str, Vec<u8>)> {
    let terrain = |rows, cols| crate::synthetic::fractal_terrain(rows, cols, 200.0, 5);
    let int = |g: &Grid| represent(g, SampleType::I16);
    let meta_i16 = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    let run = |g: &Grid, meta: &RasterMeta, c: CompressConfig| {
        crate::research::compress(g, meta, &c, &mut |_| {})
            .unwrap()
            .bytes
    };
    let tiled = Tiles::Always(Tiling {
        size: 16,
        margin: 4,
    });
    let mut block = int(&terrain(20, 24));
    for r in 5..9 {
        for c in 3..11 {
            block.values_mut()[r * 24 + c] = f64::NAN;
        }
    }
    let float = represent(&terrain(18, 21), SampleType::F32);
    let meta_f32 = RasterMeta {
        georef: vec![GeoTag {
            code: 33922,
            value: TagValue::Doubles(vec![0.0, 0.0, 0.0, 500.0, 4200.0, 0.0]),
        }],
        ..RasterMeta::new(SampleType::F32)
    };
    let fit = FitParams::default()
        .with_spacing(5.0)
        .unwrap()
        .with_extras(8)
        .unwrap();
    // Tiles of at most 16 cells: the top-left one all voids, the next ones partly.
    let mut patchy = int(&terrain(34, 40));
    for r in 0..17 {
        for c in 0..20 {
            patchy.values_mut()[r * 40 + c] = f64::NAN;
        }
    }
    vec![
        ("int with a void", sample_file()),
        (
            "float",
            run(
                &float,
                &meta_f32,
                CompressConfig::paper().with_points(50).unwrap(),
            ),
        ),
        (
            "void block",
            run(
                &block,
                &meta_i16,
                CompressConfig::paper().with_points(45).unwrap(),
            ),
        ),
        (
            "tiled",
            run(
                &int(&terrain(36, 40)),
                &meta_i16,
                CompressConfig::paper()
                    .with_points(120)
                    .unwrap()
                    .with_tiles(tiled)
                    .unwrap(),
            ),
        ),
        (
            "max-error layer",
            run(
                &block,
                &meta_i16,
                CompressConfig::paper()
                    .with_method(Method::Fitted(fit))
                    .unwrap()
                    .with_max_error(2.0)
                    .unwrap(),
            ),
        ),
        (
            "lattice with a max-error layer",
            run(
                &block,
                &meta_i16,
                CompressConfig::paper()
                    .with_method(Method::Lattice(
                        LatticeParams::default().with_spacing(3).unwrap(),
                    ))
                    .unwrap()
                    .with_max_error(2.0)
                    .unwrap(),
            ),
        ),
        (
            "float lattice",
            run(
                &float,
                &meta_f32,
                // A spacing given: no detail layer, so the layer is the file's `CORR`.
                CompressConfig::paper()
                    .with_method(Method::Lattice(
                        LatticeParams::default().with_spacing(5).unwrap(),
                    ))
                    .unwrap()
                    .with_max_error(0.5)
                    .unwrap(),
            ),
        ),
        (
            "tiled lattice with a tile of voids",
            run(
                &patchy,
                &meta_i16,
                CompressConfig::paper()
                    .with_method(Method::Lattice(
                        LatticeParams::default().with_spacing(3).unwrap(),
                    ))
                    .unwrap()
                    .with_tiles(Tiles::Always(Tiling {
                        size: 16,
                        margin: 0,
                    }))
                    .unwrap()
                    .with_max_error(2.0)
                    .unwrap(),
            ),
        ),
        (
            "tiled lattice with detail layers",
            run(
                &patchy,
                &meta_i16,
                CompressConfig::paper()
                    .with_method(Method::Lattice(
                        LatticeParams::default()
                            .with_spacing(5)
                            .unwrap()
                            .with_detail_step(3.0)
                            .unwrap(),
                    ))
                    .unwrap()
                    .with_tiles(Tiles::Always(Tiling {
                        size: 16,
                        margin: 0,
                    }))
                    .unwrap()
                    .with_max_error(2.0)
                    .unwrap(),
            ),
        ),
    ]
}

#[test]
fn the_kinds_are_what_they_claim() {
    let sections = |b: &[u8]| -> Vec<String> {
        inspect(b)
            .unwrap()
            .sections
            .into_iter()
            .map(|s| s.0)
            .collect()
    };
    let k = kinds();
    assert!(sections(&k[0].1).contains(&"MASK".to_string()));
    assert_eq!(
        inspect(&k[1].1).unwrap().header.sample_type,
        SampleType::F32
    );
    assert!(sections(&k[2].1).contains(&"MASK".to_string()));
    assert!(inspect(&k[3].1).unwrap().tiles.is_some());
    assert!(sections(&k[4].1).contains(&"CORR".to_string()));
    assert!(sections(&k[4].1).contains(&"FITD".to_string()));
    for lattice in &k[5..7] {
        let info = inspect(&lattice.1).unwrap();
        assert_eq!(info.header.format, (1, 0));
        assert!(info.header.layers.correction);
        assert!(sections(&lattice.1).contains(&"TDAT".to_string()));
        assert!(!sections(&lattice.1).contains(&"CORR".to_string()));
    }
    let tiled = inspect(&k[7].1).unwrap();
    // 3 x 3 tiles (rows 0..11, 11..22, 22..34; columns 0..13, 13..26, 26..40).
    assert_eq!(tiled.tiles.map(|t| t.1), Some(9));
    // The tile of voids holds no lattice; each other tile its own layer (no CORR).
    assert_eq!(tiled.lattice.len(), 8);
    assert!(!sections(&k[7].1).contains(&"CORR".to_string()));
    // Payload kind 3 (a detail layer by the run coder from trained states, the steps
    // short) in every tile that is not all voids: 3 x 3 tiles of 16 cells.
    let detail = &k[8].1;
    let info = inspect(detail).unwrap();
    assert!(info.header.layers.detail);
    assert_eq!(info.tiles.map(|(t, n)| (t.size(), n)), Some((16, 9)));
    let parts = crate::codec::read(detail, &DecodeLimits::default()).unwrap();
    let tiles = parts.lattice.tiles;
    let runs = tiles.iter().filter(|t| t.detail.is_some()).count();
    assert_eq!((tiles.len(), runs), (9, 8));
}

#[test]
fn every_truncated_prefix_of_every_kind_is_an_error() {
    for (kind, bytes) in kinds() {
        for n in 0..bytes.len() {
            let r = crate::research::decompress(&bytes[..n], &DecodeLimits::default());
            assert!(
                matches!(r, Err(Error::Truncated(_) | Error::BadMagic)),
                "{kind}: prefix of {n} bytes: {:?}",
                r.map(|d| d.grid.len())
            );
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(
            crate::research::decompress(&longer, &DecodeLimits::default()),
            Err(Error::Corrupt(_))
        ));
    }
}

#[test]
fn every_bit_flip_of_every_kind_is_an_error() {
    for (kind, bytes) in kinds() {
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                assert!(
                    crate::research::decompress(&b, &DecodeLimits::default()).is_err(),
                    "{kind}: flip of bit {bit} in byte {i} went unnoticed"
                );
            }
        }
    }
}

/// The checksum catches every flip above; with the checksum made right again, a flip
/// reaches the parsers, which must answer with an error or a grid of the (flipped)
/// header's shape, without panicking and within the limits.
#[test]
fn bit_flips_behind_a_recomputed_checksum_give_errors_or_grids_of_the_right_shape() {
    let limits = DecodeLimits {
        max_cells: 1 << 16,
        ..Default::default()
    };
    let mut decoded = 0;
    let mut total = 0;
    for (kind, bytes) in kinds() {
        let n = bytes.len();
        // Not the length field or the checksum: those are rewritten. In a format-1 file
        // the length is a LEB128 after the required features' (one byte here); in a
        // research container bytes 12..20.
        let length = if bytes[..8] == crate::codec::MAGIC {
            let end = 11 + bytes[11..].iter().position(|b| b & 0x80 == 0).unwrap() + 1;
            11..end
        } else {
            12..20
        };
        for i in (0..length.start).chain(length.end..n - 4) {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                let crc = crc32fast::hash(&b[..n - 4]);
                b[n - 4..].copy_from_slice(&crc.to_le_bytes());
                total += 1;
                if let Ok(d) = crate::research::decompress(&b, &limits) {
                    let h = inspect(&b).unwrap().header;
                    assert_eq!(
                        (d.grid.rows(), d.grid.cols()),
                        (h.rows, h.cols),
                        "{kind}: flip of bit {bit} in byte {i}"
                    );
                    decoded += 1;
                }
            }
        }
    }
    // Flips of point values and of georeferencing decode to other grids of the shape;
    // most flips of structure are refused.
    assert!(
        decoded > 0 && decoded < total,
        "{decoded} of {total} decoded"
    );
}

#[test]
fn magic_version_and_checksum_are_named() {
    let bytes = sample_file();
    assert!(matches!(
        crate::research::decompress(b"GIF89a....", &DecodeLimits::default()),
        Err(Error::BadMagic)
    ));
    let mut v = bytes.clone();
    v[8] = 13;
    assert!(matches!(
        crate::research::decompress(&v, &DecodeLimits::default()),
        Err(Error::UnsupportedVersion { .. })
    ));
    let mut c = bytes.clone();
    let last = c.len() - 10;
    c[last] ^= 0x40;
    assert!(matches!(
        crate::research::decompress(&c, &DecodeLimits::default()),
        Err(Error::Checksum { .. })
    ));
}

#[test]
fn grid_limit_is_enforced() {
    let bytes = sample_file();
    let r = crate::research::decompress(
        &bytes,
        &DecodeLimits {
            max_cells: 100,
            ..Default::default()
        },
    );
    assert!(matches!(
        r,
        Err(Error::LimitExceeded {
            limit: Limit::Cells,
            ..
        })
    ));
    // 16x20 untiled: one piece of 320 cells.
    let one_piece = |n| DecodeLimits {
        max_solve_cells: n,
        ..Default::default()
    };
    let r = crate::research::decompress(&bytes, &one_piece(319));
    assert!(
        matches!(&r, Err(Error::LimitExceeded { limit: Limit::SolveCells, message: m }) if m.contains("one piece of 320 cells")),
        "{:?}",
        r.map(|d| d.grid.len())
    );
    assert!(crate::research::decompress(&bytes, &one_piece(320)).is_ok());
    // Tiled files are solved tile by tile, whatever the one-piece limit.
    let tiled = &kinds()[3].1;
    assert!(crate::research::decompress(tiled, &one_piece(64)).is_ok());
}
