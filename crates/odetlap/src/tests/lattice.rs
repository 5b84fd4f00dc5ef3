//! The lattice method under error bounds and byte budgets, voids,
//! floats, windows, thread counts, and the settings it refuses.

use crate::*;

fn terrain(rows: usize, cols: usize) -> Grid {
    represent(
        &synthetic::fractal_terrain(rows, cols, 600.0, 9),
        SampleType::I16,
    )
}

fn lattice(params: LatticeParams) -> CompressConfig {
    CompressConfig::lattice()
        .with_method(Method::Lattice(params))
        .unwrap()
}

fn decode(bytes: &[u8]) -> Decompressed {
    decompress_with(bytes, &DecodeLimits::default()).unwrap()
}

use super::max_error;

#[test]
fn every_valid_cell_is_within_the_bound_and_voids_stay_void() {
    let mut g = terrain(67, 83);
    for r in 20..31 {
        for c in 10..40 {
            g.values_mut()[r * 83 + c] = f64::NAN;
        }
    }
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    for e in [0.0, 1.0, 4.0, 15.0] {
        let out = compress_with(
            &g,
            &meta,
            &lattice(LatticeParams::default()).with_max_error(e).unwrap(),
        )
        .unwrap();
        let d = decode(&out.bytes);
        assert_eq!(d.header.format, (1, 0), "within {e}");
        let written = represent(&d.grid, SampleType::I16);
        for (i, (t, v)) in g.values().iter().zip(written.values()).enumerate() {
            assert_eq!(t.is_nan(), v.is_nan(), "cell {i}");
        }
        assert!(max_error(&g, &written) <= e, "bound {e}");
        assert_eq!(out.stats.max_abs, max_error(&g, &written));
    }
}

#[test]
fn the_curvature_limit_leaves_no_spike_and_never_grows_the_error() {
    // Within a bound the nearest multiples move corrected cells by up to twice the
    // bound: pits and bumps past the grid's own curvature, which the file's limit (the
    // grid's largest) takes down; under a byte budget the same. The encoder's figures
    // are the decoded grid's, the error within the bound, no larger than without the
    // limit, and a window decodes to the same cells as the whole.
    let mut g = terrain(90, 97);
    for r in 40..47 {
        for c in 20..33 {
            g.values_mut()[r * 97 + c] = f64::NAN;
        }
    }
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    let limit = crate::terrain::largest_curvature(&g);
    let configs = [
        lattice(LatticeParams::default())
            .with_max_error(2.0)
            .unwrap(),
        lattice(LatticeParams::default()).with_bytes(900).unwrap(),
    ];
    let mut taken = 0;
    for config in configs {
        let out = compress_with(&g, &meta, &config).unwrap();
        let info = inspect(&out.bytes).unwrap();
        assert!(info.sections.iter().any(|s| s.0 == "CURV"), "{info:?}");
        let limited = represent(&decode(&out.bytes).grid, SampleType::I16);
        let free = represent(
            &decode(&codec::without_curvature(&out.bytes).unwrap()).grid,
            SampleType::I16,
        );
        let (s_limited, s_free) = (
            crate::terrain::spikes(&g, &limited),
            crate::terrain::spikes(&g, &free),
        );
        assert_eq!(s_limited.threshold, limit);
        assert_eq!(s_limited.cells, 0, "{s_limited:?}");
        taken += s_free.cells;
        let (e_limited, e_free) = (max_error(&g, &limited), max_error(&g, &free));
        assert!(e_limited <= e_free, "{e_limited} against {e_free}");
        assert_eq!(out.stats.max_abs, e_limited);
        assert_eq!(out.stats.rms, crate::metrics::compare(&g, &limited).rms);
        if let Some(e) = config.max_error {
            assert!(e_limited <= e);
        }
        let rect = crate::layout::Rect {
            r0: 30,
            r1: 61,
            c0: 11,
            c1: 70,
        };
        let win = decompress_window(&out.bytes, &DecodeLimits::default(), rect).unwrap();
        for r in rect.r0..rect.r1 {
            for c in rect.c0..rect.c1 {
                let (a, b) = (
                    SampleType::I16.represent(win.grid.get(r - rect.r0, c - rect.c0)),
                    limited.get(r, c),
                );
                assert!(a == b || a.is_nan() && b.is_nan(), "({r}, {c}): {a} {b}");
            }
        }
    }
    assert!(taken > 0, "the test needs spikes to take down");
}

#[test]
fn looser_bounds_give_smaller_files() {
    let g = terrain(80, 90);
    let meta = RasterMeta::new(SampleType::I16);
    let size = |e: f64| {
        compress_with(
            &g,
            &meta,
            &lattice(LatticeParams::default()).with_max_error(e).unwrap(),
        )
        .unwrap()
        .bytes
        .len()
    };
    let (tight, loose) = (size(2.0), size(20.0));
    assert!(loose * 2 < tight, "{loose} vs {tight}");
}

#[test]
fn float_grids_keep_the_bound_as_written() {
    let g = represent(
        &synthetic::fractal_terrain(50, 61, 30.0, 4),
        SampleType::F32,
    );
    let meta = RasterMeta::new(SampleType::F32);
    let out = compress_with(
        &g,
        &meta,
        &lattice(LatticeParams::default())
            .with_max_error(0.05)
            .unwrap(),
    )
    .unwrap();
    let d = decode(&out.bytes);
    assert!(max_error(&g, &represent(&d.grid, SampleType::F32)) <= 0.05);
}

#[test]
fn grids_of_any_magnitude_take_every_target() {
    // One float32 terrain at scales 1 to 8e34 (from 1e15 its detail layers' steps pass
    // 1e12, refused by the decoder of earlier releases, and a lattice that fits exactly
    // once asked for a value step its values overflowed): the budget kept, the bound
    // held, and the errors the same fraction of the range at every scale. The scales are
    // powers of two, so the float32 grids are exactly proportional: at 1e3 the grid's
    // own rounding to float32 moved the lattice step by 2e-8 of itself and the error of
    // a near-lossless file by 2.8%, which is not the codec's doing.
    let shape = synthetic::fractal_terrain(40, 47, 500.0, 8);
    let mut first: Option<(f64, f64)> = None;
    for scale in [
        1.0,
        2f64.powi(10),
        2f64.powi(50),
        2f64.powi(83),
        2f64.powi(116),
    ] {
        let g = represent(
            &Grid::from_fn(40, 47, |r, c| {
                (2.0 + shape.values()[r * 47 + c] / 500.0) * scale
            }),
            SampleType::F32,
        );
        let (lo, hi) = g.range().unwrap();
        let config = |target| {
            Config::new(target)
                .unwrap()
                .with_sample_type(SampleType::F32)
                .unwrap()
        };
        let bytes = compress(&g, &config(Target::Bytes(1_500))).unwrap();
        assert!(bytes.len() <= 1_500, "{scale:e}: {} bytes", bytes.len());
        let back = decompress(&bytes).unwrap();
        let errors = (
            max_error(&g, &back) / (hi - lo),
            compare(&g, &back).rms / (hi - lo),
        );
        // The RMS the same fraction at every scale, the largest error no larger. (The
        // file's own numbers take a byte more or less at other magnitudes, so under the
        // budget the search may pick another of two candidates of near-equal RMS: at 2¹⁰
        // one whose largest error is 11% smaller.)
        let (max, rms) = *first.get_or_insert(errors);
        assert!(
            errors.0 / max < 1.02 && (errors.1 / rms - 1.0).abs() < 0.02,
            "{scale:e}: {errors:?} of the range against {max}, {rms} at scale 1"
        );
        let within = decompress(&compress(&g, &config(Target::MaxErrorOfRange(0.01))).unwrap());
        assert!(
            max_error(&g, &within.unwrap()) <= 0.01 * (hi - lo),
            "{scale:e}"
        );
        // The fitted method's search too.
        #[cfg(feature = "research")]
        {
            let fitted = CompressConfig::paper()
                .with_method(Method::Fitted(crate::research::FitParams::default()))
                .unwrap()
                .with_bytes(1_500)
                .unwrap();
            let meta = RasterMeta::new(SampleType::F32);
            let out = crate::research::compress(&g, &meta, &fitted, &mut |_| {}).unwrap();
            assert!(out.bytes.len() <= 1_500, "{scale:e}: {}", out.bytes.len());
        }
        let rms_target = 0.005 * (hi - lo);
        let rms_file = decompress(&compress(&g, &config(Target::Rms(rms_target))).unwrap());
        assert!(
            compare(&g, &rms_file.unwrap()).rms <= rms_target,
            "{scale:e}"
        );
    }
}

#[test]
fn a_byte_budget_is_kept_and_a_larger_one_buys_accuracy() {
    let g = terrain(90, 100);
    let meta = RasterMeta::new(SampleType::I16);
    let run = |n: usize| {
        let out = compress_with(
            &g,
            &meta,
            &lattice(LatticeParams::default()).with_bytes(n).unwrap(),
        )
        .unwrap();
        assert!(out.bytes.len() <= n, "{} > {n}", out.bytes.len());
        out.stats.rms
    };
    let (small, large) = (run(600), run(2400));
    assert!(large < 0.8 * small, "{small} -> {large}");
    // The candidates run on the pool: the same file for any number of threads, under a
    // budget and within a bound.
    for config in [
        lattice(LatticeParams::default()).with_bytes(1_500).unwrap(),
        lattice(LatticeParams::default())
            .with_max_error(4.0)
            .unwrap(),
    ] {
        let files = super::on_1_and_3_threads(|| compress_with(&g, &meta, &config).unwrap().bytes);
        assert_eq!(files[0], files[1]);
    }
    let err = compress_with(
        &g,
        &meta,
        &lattice(LatticeParams::default()).with_bytes(20).unwrap(),
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("no file fits in 20 bytes"),
        "{err}"
    );
}

#[test]
fn a_window_and_any_thread_count_decode_the_same_values() {
    // Over 2^16 cells, so the transforms run on the pool.
    let g = terrain(260, 270);
    let out = compress_with(
        &g,
        &RasterMeta::new(SampleType::I16),
        &lattice(LatticeParams::default().with_spacing(7).unwrap())
            .with_max_error(6.0)
            .unwrap(),
    )
    .unwrap();
    let pool = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let one = pool(1).install(|| decode(&out.bytes));
    let two = pool(2).install(|| decode(&out.bytes));
    assert_eq!(
        one.grid
            .values()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>(),
        two.grid
            .values()
            .iter()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
    );
    let win = Rect {
        r0: 31,
        r1: 97,
        c0: 200,
        c1: 270,
    };
    let part = decompress_window(&out.bytes, &DecodeLimits::default(), win).unwrap();
    for r in win.r0..win.r1 {
        for c in win.c0..win.c1 {
            assert_eq!(
                part.grid.get(r - win.r0, c - win.c0).to_bits(),
                one.grid.get(r, c).to_bits()
            );
        }
    }
}

#[test]
fn fixed_spacing_and_step_are_what_the_file_holds() {
    let g = terrain(40, 45);
    let meta = RasterMeta::new(SampleType::I16);
    let out = compress_with(
        &g,
        &meta,
        &lattice(
            LatticeParams::default()
                .with_spacing(5)
                .unwrap()
                .with_value_step(3.0)
                .unwrap(),
        ),
    )
    .unwrap();
    // 8 x 9 blocks of 5 cells.
    assert_eq!(out.points, 72);
    assert_eq!(inspect(&out.bytes).unwrap().header.points, 72);
    assert!(out.stats.rms > 0.0);
}

#[cfg(feature = "research")]
#[test]
fn settings_the_lattice_cannot_honour_are_refused() {
    let g = terrain(30, 30);
    let meta = RasterMeta::new(SampleType::I16);
    // Each is refused by the setter that would make the configuration invalid, and by
    // `compress_with` when the crate builds it behind the setters' back.
    let refused = |built: Result<CompressConfig>, behind: CompressConfig| -> String {
        let err = built.expect_err("the setter refuses it");
        assert!(matches!(err, Error::InvalidConfig(_)), "{err}");
        let again = compress_with(&g, &meta, &behind).unwrap_err();
        assert_eq!(again.to_string(), err.to_string());
        err.to_string()
    };
    let with_method = |l: LatticeParams, c: CompressConfig| CompressConfig {
        method: Method::Lattice(l),
        ..c
    };
    let plain = LatticeParams::default();
    let even = refused(
        plain.with_spacing(4).map(lattice),
        with_method(
            LatticeParams {
                spacing: Some(4),
                ..plain
            },
            CompressConfig::paper(),
        ),
    );
    assert!(even.contains("odd"), "{even}");
    let margin = refused(
        lattice(plain).with_tiles(Tiles::Always(Tiling::DEFAULT)),
        CompressConfig {
            tiles: Tiles::Always(Tiling::DEFAULT),
            ..lattice(plain)
        },
    );
    assert!(margin.contains("margin must be 0"), "{margin}");
    // A tiling is valid by construction.
    let small = Tiling::new(8, 0).unwrap_err().to_string();
    assert!(small.contains("size >= 16"), "{small}");
    let mut rel = lattice(plain);
    rel.stop.rel_rms = Some(0.5);
    let relative = refused(lattice(plain).with_rel_rms(0.5), rel);
    assert!(relative.contains("relative RMS"), "{relative}");
    let spaced = lattice(plain.with_spacing(5).unwrap());
    let mut both = spaced.clone();
    both.stop.points = Some(100);
    let both = refused(spaced.with_points(100), both);
    assert!(both.contains("point count and a lattice spacing"), "{both}");
    let mut few = lattice(plain);
    few.stop.points = Some(0);
    let few = refused(lattice(plain).with_points(0), few);
    assert!(few.contains("points"), "{few}");
    let rms = lattice(plain).with_max_rms(5.0).unwrap();
    let rms_and_bytes = refused(
        rms.clone().with_bytes(900),
        CompressConfig {
            bytes: Some(900),
            ..rms
        },
    );
    assert!(rms_and_bytes.contains("give one"), "{rms_and_bytes}");
    let step = refused(
        plain.with_value_step(-1.0).map(lattice),
        with_method(
            LatticeParams {
                value_step: Some(-1.0),
                ..plain
            },
            CompressConfig::paper(),
        ),
    );
    assert!(step.contains("value step"), "{step}");
}

/// A grid with voids whose first tile of 32 cells is all voids.
fn tiled_terrain() -> Grid {
    let mut g = terrain(90, 101);
    for r in 0..40 {
        for c in 0..40 {
            if r < 30 || c % 7 == 0 {
                g.values_mut()[r * 101 + c] = f64::NAN;
            }
        }
    }
    g
}

/// `g` compressed in lattice tiles of at most 32 cells with the settings of `with`.
fn tiled(
    g: &Grid,
    meta: &RasterMeta,
    with: impl Fn(CompressConfig) -> CompressConfig,
) -> Compressed {
    let tiles = Tiles::Always(Tiling::new(32, 0).unwrap());
    let config = with(lattice(LatticeParams::default()).with_tiles(tiles).unwrap());
    compress_with(g, meta, &config).unwrap()
}

#[test]
fn tiled_lattices_hold_the_bound_restore_voids_and_decode_alike_in_windows_and_threads() {
    let g = tiled_terrain();
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    for e in [0.0, 3.0, 12.0] {
        let out = tiled(&g, &meta, |c| c.with_max_error(e).unwrap());
        let info = inspect(&out.bytes).unwrap();
        assert_eq!(info.header.format, (1, 0), "within {e}");
        // 3 x 4 tiles of at most 32 cells (rows 0..30, 30..60, 60..90; columns 0..25,
        // 25..50, ...); the first all voids.
        assert_eq!(info.tiles.map(|t| t.1), Some(12));
        assert_eq!(info.lattice.len(), 11);
        assert!(!info.sections.iter().any(|s| s.0 == "CORR"));
        let d = decode(&out.bytes);
        let written = represent(&d.grid, SampleType::I16);
        for (i, (t, v)) in g.values().iter().zip(written.values()).enumerate() {
            assert_eq!(t.is_nan(), v.is_nan(), "cell {i}");
        }
        assert!(max_error(&g, &written) <= e, "bound {e}");
        assert_eq!(out.stats.max_abs, max_error(&g, &written));
        assert_eq!(out.stats.cells, g.valid_count());
        // A window across four tiles: the same cells as the whole decode.
        let win = Rect {
            r0: 20,
            r1: 47,
            c0: 25,
            c1: 70,
        };
        let w = decompress_window(&out.bytes, &DecodeLimits::default(), win).unwrap();
        for r in win.r0..win.r1 {
            for c in win.c0..win.c1 {
                let (a, b) = (d.grid.get(r, c), w.grid.get(r - win.r0, c - win.c0));
                assert!(a.to_bits() == b.to_bits(), "cell {r},{c}: {a} {b}");
            }
        }
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let again = pool.install(|| tiled(&g, &meta, |c| c.with_max_error(e).unwrap()));
            assert_eq!(again.bytes, out.bytes, "{threads} threads");
            let back = pool.install(|| decode(&out.bytes));
            assert!(back
                .grid
                .values()
                .iter()
                .zip(d.grid.values())
                .all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
}

#[test]
fn tiled_lattices_share_one_byte_budget() {
    let g = tiled_terrain();
    let meta = RasterMeta::new(SampleType::I16);
    let mut last = f64::INFINITY;
    for budget in [900, 2_500, 6_000] {
        let out = tiled(&g, &meta, |c| c.with_bytes(budget).unwrap());
        assert!(out.bytes.len() <= budget, "{} > {budget}", out.bytes.len());
        assert_eq!(inspect(&out.bytes).unwrap().tiles.map(|t| t.1), Some(12));
        let d = represent(&decode(&out.bytes).grid, SampleType::I16);
        assert_eq!(out.stats, compare(&g, &d));
        assert!(out.stats.rms < last, "{budget}: {:?}", out.stats);
        last = out.stats.rms;
    }
}

#[test]
fn an_rms_target_is_met_by_the_smallest_file_found() {
    let g = terrain(67, 83);
    let meta = RasterMeta::new(SampleType::I16);
    let run = |c: CompressConfig| compress_with(&g, &meta, &c).unwrap();
    let mut last = 0;
    for m in [12.0, 4.0, 1.5] {
        let out = run(lattice(LatticeParams::default()).with_max_rms(m).unwrap());
        let d = represent(&decode(&out.bytes).grid, SampleType::I16);
        assert_eq!(out.stats, compare(&g, &d));
        assert!(out.stats.rms <= m, "{m}: {:?}", out.stats);
        // Not far below the target: the search does not spend bytes past it.
        assert!(out.stats.rms > 0.5 * m, "{m}: {:?}", out.stats);
        assert!(out.bytes.len() > last, "{m}: {} bytes", out.bytes.len());
        last = out.bytes.len();
        // With a bound as well: both hold.
        let both = run(lattice(LatticeParams::default())
            .with_max_rms(m)
            .unwrap()
            .with_max_error(3.0 * m)
            .unwrap());
        assert!(
            both.stats.rms <= m && both.stats.max_abs <= 3.0 * m,
            "{:?}",
            both.stats
        );
    }
    // A tiled grid: the target is the whole file's.
    let g = tiled_terrain();
    for m in [10.0, 3.0] {
        let out = tiled(&g, &meta, |c| c.with_max_rms(m).unwrap());
        assert_eq!(inspect(&out.bytes).unwrap().tiles.map(|t| t.1), Some(12));
        let d = represent(&decode(&out.bytes).grid, SampleType::I16);
        assert_eq!(out.stats, compare(&g, &d));
        assert!(out.stats.rms <= m, "{m}: {:?}", out.stats);
    }
    // Floats.
    let f = synthetic::fractal_terrain(50, 60, 40.0, 4);
    let out = compress_with(
        &f,
        &RasterMeta::new(SampleType::F32),
        &lattice(LatticeParams::default()).with_max_rms(0.2).unwrap(),
    )
    .unwrap();
    let d = represent(&decode(&out.bytes).grid, SampleType::F32);
    assert!(compare(&f, &d).rms <= 0.2, "{:?}", compare(&f, &d));
}

#[test]
fn a_point_count_chooses_the_finest_lattice_within_it() {
    let g = terrain(67, 83);
    let meta = RasterMeta::new(SampleType::I16);
    for (n, spacing) in [(100, 9), (700, 3), (1_000_000, 1)] {
        let out = compress_with(
            &g,
            &meta,
            &lattice(LatticeParams::default()).with_points(n).unwrap(),
        )
        .unwrap();
        let info = inspect(&out.bytes).unwrap();
        assert!(out.points <= n, "{} > {n}", out.points);
        assert_eq!(
            (info.lattice[0].0, info.lattice[0].1),
            (spacing, spacing),
            "{n} points"
        );
    }
    // 67 x 83 cells every 9: 8 x 10 nodes; every 7: 10 x 12 = 120 > 100.
    let out = compress_with(
        &g,
        &meta,
        &lattice(LatticeParams::default()).with_points(100).unwrap(),
    )
    .unwrap();
    assert_eq!(out.points, 80);
    // Tiles count every tile's lattice.
    let t = tiled(&tiled_terrain(), &meta, |c| c.with_points(300).unwrap());
    assert!(t.points <= 300, "{}", t.points);
}
