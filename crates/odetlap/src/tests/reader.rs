//! `Reader`: windows equal to the same cells of the whole decode, only the tiles they
//! reach solved, the cache, threads.

use crate::*;

/// A tiled int16 file (tiles of 32 cells, 4 x 3 of them) with a block of voids, and its
/// whole decode as `decompress` gives it.
fn tiled_file() -> (Vec<u8>, Grid) {
    let mut g = represent(
        &synthetic::fractal_terrain(100, 90, 400.0, 4),
        SampleType::I16,
    );
    for r in 40..52 {
        for c in 10..50 {
            g.values_mut()[r * 90 + c] = f64::NAN;
        }
    }
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    let config = CompressConfig::lattice()
        .with_max_error(3.0)
        .unwrap()
        .with_tiles(Tiles::Always(Tiling::new(32, 0).unwrap()))
        .unwrap();
    let bytes = compress_with(&g, &meta, &config).unwrap().bytes;
    let all = decompress(&bytes).unwrap();
    (bytes, all)
}

fn assert_window_is_crop(part: &Grid, all: &Grid, win: Rect) {
    assert_eq!((part.rows(), part.cols()), (win.rows(), win.cols()));
    for r in win.r0..win.r1 {
        for c in win.c0..win.c1 {
            assert_eq!(
                part.get(r - win.r0, c - win.c0).to_bits(),
                all.get(r, c).to_bits(),
                "({r}, {c})"
            );
        }
    }
}

#[test]
fn windows_are_crops_of_the_whole_decode_and_solve_only_their_tiles() {
    let (bytes, all) = tiled_file();
    let reader = Reader::new(&bytes, &DecodeLimits::default()).unwrap();
    assert_eq!((reader.tile_grid(), reader.tile_count()), ((4, 3), 12));
    assert_eq!(reader.block_size(), (25, 30));
    let wins = [
        Rect {
            r0: 0,
            r1: 1,
            c0: 0,
            c1: 1,
        },
        Rect {
            r0: 30,
            r1: 60,
            c0: 5,
            c1: 70,
        },
        Rect {
            r0: 99,
            r1: 100,
            c0: 0,
            c1: 90,
        },
        Rect::whole(100, 90),
        Rect {
            r0: 24,
            r1: 26,
            c0: 29,
            c1: 31,
        },
    ];
    for win in wins {
        let fresh = Reader::new(&bytes, &DecodeLimits::default()).unwrap();
        let part = fresh.read(win).unwrap();
        assert_window_is_crop(&part, &all, win);
        assert_eq!(
            fresh.tiles_solved(),
            fresh.tiles_meeting(win).len(),
            "{win:?}"
        );
    }
    // The corner cell: one tile; the 2 x 2 cells around a tile corner: four.
    assert_eq!(reader.tiles_meeting(wins[0]), [0]);
    assert_eq!(reader.tiles_meeting(wins[4]), [0, 1, 3, 4]);
    assert!(part_has_voids(&reader, &all));
}

/// The reader's voids are the decode's (NaN) where the grid had them.
fn part_has_voids(reader: &Reader, all: &Grid) -> bool {
    let win = Rect {
        r0: 38,
        r1: 54,
        c0: 8,
        c1: 52,
    };
    let part = reader.read(win).unwrap();
    assert_window_is_crop(&part, all, win);
    part.get(5, 5).is_nan() && !part.get(0, 0).is_nan()
}

#[test]
fn the_cache_keeps_tiles_and_a_small_one_gives_the_same_values() {
    let (bytes, all) = tiled_file();
    let reader = Reader::new(&bytes, &DecodeLimits::default()).unwrap();
    let win = Rect {
        r0: 10,
        r1: 60,
        c0: 10,
        c1: 50,
    };
    reader.read(win).unwrap();
    let first = reader.tiles_solved();
    assert_eq!(first, 6);
    let again = reader.read(win).unwrap();
    assert_eq!(reader.tiles_solved(), first, "served from the cache");
    assert_window_is_crop(&again, &all, win);

    // Room for two tiles of 25 x 30 cells: every read solves what it does not hold.
    let small = Reader::new(&bytes, &DecodeLimits::default())
        .unwrap()
        .with_cache_bytes(2 * 25 * 30 * 8);
    for _ in 0..2 {
        assert_window_is_crop(&small.read(win).unwrap(), &all, win);
    }
    assert!(small.tiles_solved() > first, "{}", small.tiles_solved());
    let none = Reader::new(&bytes, &DecodeLimits::default())
        .unwrap()
        .with_cache_bytes(0);
    none.read(win).unwrap();
    none.read(win).unwrap();
    assert_eq!(none.tiles_solved(), 2 * first);
}

#[test]
fn reads_from_many_threads_agree() {
    let (bytes, all) = tiled_file();
    let reader = Reader::new(&bytes, &DecodeLimits::default())
        .unwrap()
        .with_cache_bytes(3 * 25 * 30 * 8);
    std::thread::scope(|s| {
        for k in 0..8 {
            let (reader, all) = (&reader, &all);
            s.spawn(move || {
                for i in 0..12 {
                    let r0 = (i * 7 + k * 11) % 80;
                    let c0 = (i * 13 + k * 5) % 70;
                    let win = Rect {
                        r0,
                        r1: r0 + 20,
                        c0,
                        c1: c0 + 20,
                    };
                    assert_window_is_crop(&reader.read(win).unwrap(), all, win);
                }
            });
        }
    });
}

#[test]
fn a_file_of_one_tile_and_the_other_sample_types() {
    let g = synthetic::fractal_terrain(60, 70, 50.0, 2);
    for t in [
        SampleType::F32,
        SampleType::F64,
        SampleType::U16,
        SampleType::I32,
    ] {
        let g = represent(&g, t);
        let config = CompressConfig::lattice().with_max_error(0.3).unwrap();
        let bytes = compress_with(&g, &RasterMeta::new(t), &config)
            .unwrap()
            .bytes;
        let all = decompress(&bytes).unwrap();
        let reader = Reader::new(&bytes, &DecodeLimits::default()).unwrap();
        assert_eq!((reader.tile_count(), reader.block_size()), (1, (60, 70)));
        assert_eq!(reader.meta().sample_type, t);
        assert_eq!(reader.header().rows, 60);
        let win = Rect {
            r0: 7,
            r1: 33,
            c0: 40,
            c1: 70,
        };
        assert_window_is_crop(&reader.read(win).unwrap(), &all, win);
    }
}

#[test]
fn bad_windows_and_files_are_errors() {
    let (bytes, _) = tiled_file();
    let reader = Reader::new(&bytes, &DecodeLimits::default()).unwrap();
    for win in [
        Rect {
            r0: 5,
            r1: 5,
            c0: 0,
            c1: 3,
        },
        Rect {
            r0: 0,
            r1: 101,
            c0: 0,
            c1: 3,
        },
        Rect {
            r0: 0,
            r1: 3,
            c0: 89,
            c1: 91,
        },
    ] {
        assert!(
            matches!(reader.read(win), Err(Error::InvalidInput(_))),
            "{win:?}"
        );
    }
    assert!(matches!(
        Reader::new(&bytes[..bytes.len() - 3], &DecodeLimits::default()),
        Err(Error::Truncated(_))
    ));
    assert!(matches!(
        Reader::new(&bytes, &DecodeLimits::default().with_max_cells(8999)),
        Err(Error::LimitExceeded { .. })
    ));
}

/// RMS over the whole squares of `level` of (what `cell(i, j)` gives) − (the mean of
/// the decoded grid over the square).
fn rms_from_means(all: &Grid, level: usize, cell: impl Fn(usize, usize) -> f64) -> f64 {
    let f = 1 << level;
    let (n, m) = (all.rows() / f, all.cols() / f);
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..m {
            let mut mean = 0.0;
            for r in i * f..(i + 1) * f {
                for c in j * f..(j + 1) * f {
                    mean += all.get(r, c);
                }
            }
            let d = cell(i, j) - mean / (f * f) as f64;
            sum += d * d;
        }
    }
    (sum / (n * m) as f64).sqrt()
}

#[test]
fn overviews_stand_for_their_squares_without_solving_the_tiles() {
    let g = represent(
        &synthetic::fractal_terrain(1100, 300, 300.0, 6),
        SampleType::I16,
    );
    let meta = RasterMeta::new(SampleType::I16);
    let spacing = |s| {
        CompressConfig::lattice()
            .with_method(Method::Lattice(
                LatticeParams::default().with_spacing(s).unwrap(),
            ))
            .unwrap()
    };
    // A lattice coarser than level 2 without a detail layer (its tiles are solved), one
    // as fine (read from the lattice), and the default's detail layer.
    let default = CompressConfig::lattice().with_max_error(2.0).unwrap();
    for (name, config, solved) in [
        ("coarse", spacing(9), 2),
        ("fine", spacing(3), 0),
        ("detail", default, 0),
    ] {
        let bytes = compress_with(&g, &meta, &config).unwrap().bytes;
        let all = decompress(&bytes).unwrap();
        let reader = Reader::new(&bytes, &DecodeLimits::default()).unwrap();
        let with_detail = crate::inspect(&bytes)
            .unwrap()
            .header
            .layers
            .names()
            .contains(&"detail");
        assert_eq!(with_detail, name == "detail", "{name}");
        assert_eq!(reader.overview_count(), 3);
        assert_eq!(
            (1..=3).map(|l| reader.overview_size(l)).collect::<Vec<_>>(),
            [(550, 150), (275, 75), (138, 38)]
        );
        // Level 1 last: a lattice of spacing 3 is coarser than it (its tiles solved).
        for level in [3, 2, 1] {
            if level == 1 {
                assert_eq!(reader.tiles_solved(), solved, "{name}");
            }
            let solved = if name == "fine" && level == 1 {
                2
            } else {
                solved
            };
            let (rows, cols) = reader.overview_size(level);
            let ov = reader
                .read_overview(level, Rect::whole(rows, cols))
                .unwrap();
            let f = 1 << level;
            let centre = |i: usize, j: usize| all.get(i * f + f / 2, j * f + f / 2);
            let centres = rms_from_means(&all, level, centre);
            let ours = rms_from_means(&all, level, |i, j| ov.get(i, j));
            if solved > 0 {
                // From the solved tiles: the cells at the squares' centres.
                assert_eq!(ours, centres, "{name} {level}");
            } else {
                // From the lattice (and the detail layer's coarse levels), low-passed:
                // nearer the squares' means than their centre cells are (measured: 0.40
                // to 0.75 of their distance).
                assert!(
                    ours <= 0.85 * centres,
                    "{name} level {level}: {ours} against {centres}"
                );
            }
        }
        // A window of a level is the same cells of the whole level.
        let level = 2;
        let ov = reader.read_overview(level, Rect::whole(275, 75)).unwrap();
        let part = reader
            .read_overview(
                level,
                Rect {
                    r0: 100,
                    r1: 180,
                    c0: 30,
                    c1: 75,
                },
            )
            .unwrap();
        assert_eq!(part.get(5, 7).to_bits(), ov.get(105, 37).to_bits());
        assert!(reader.read_overview(4, Rect::whole(69, 19)).is_err());
        assert!(reader.read_overview(2, Rect::whole(276, 75)).is_err());
        assert_eq!(
            reader.read_overview(0, Rect::whole(1100, 300)).unwrap(),
            all
        );
    }
}
