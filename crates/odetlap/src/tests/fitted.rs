//! Format version 3: fitted values, byte budgets, error bounds, damage.

use crate::research::*;
use crate::*;

fn terrain(rows: usize, cols: usize) -> Grid {
    represent(
        &synthetic::fractal_terrain(rows, cols, 600.0, 9),
        SampleType::I16,
    )
}

fn fitted(spacing: f64, extras: usize) -> CompressConfig {
    let p = FitParams::default()
        .with_spacing(spacing)
        .unwrap()
        .with_extras(extras)
        .unwrap();
    CompressConfig::paper()
        .with_method(Method::Fitted(p))
        .unwrap()
}

fn decode(bytes: &[u8]) -> Decompressed {
    crate::research::decompress(bytes, &DecodeLimits::default()).unwrap()
}

#[test]
fn fitted_files_round_trip_with_voids_and_beat_the_paper() {
    let mut grid = terrain(70, 90);
    for r in 10..20 {
        for c in 30..45 {
            grid.values_mut()[r * 90 + c] = f64::NAN;
        }
    }
    let mut meta = RasterMeta::new(SampleType::I16);
    meta.nodata = Some(-32768.0);
    let out = crate::research::compress(&grid, &meta, &fitted(6.0, 40), &mut |_| {}).unwrap();
    let info = inspect(&out.bytes).unwrap();
    assert_eq!(
        info.research.as_ref().unwrap().header.version,
        crate::research::container::VERSION_FITTED
    );
    let back = decode(&out.bytes);
    assert_eq!(back.meta.nodata, Some(-32768.0));
    assert!((0..grid.len()).all(|i| grid.is_valid(i) == back.grid.is_valid(i)));
    assert_eq!(
        compare(&grid, &represent(&back.grid, SampleType::I16)),
        out.stats
    );
    // The same number of points stored as the paper stores them takes more bytes, and
    // (values quantised as finely as the paper's) has a larger error than fitted values.
    let paper = CompressConfig::paper()
        .with_points(out.points)
        .unwrap()
        .with_initial_points(out.points / 2)
        .unwrap();
    let p = crate::research::compress(&grid, &meta, &paper, &mut |_| {}).unwrap();
    assert!(
        out.bytes.len() < p.bytes.len(),
        "{} vs {}",
        out.bytes.len(),
        p.bytes.len()
    );
    let fine = FitParams::default()
        .with_spacing(6.0)
        .unwrap()
        .with_extras(40)
        .unwrap()
        .with_value_step(1.0)
        .unwrap();
    let f = crate::research::compress(
        &grid,
        &meta,
        &CompressConfig::paper()
            .with_method(Method::Fitted(fine))
            .unwrap(),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(f.points, out.points);
    assert!(
        f.stats.rms < p.stats.rms,
        "{} vs {}",
        f.stats.rms,
        p.stats.rms
    );
    // Deterministic.
    let again = crate::research::compress(&grid, &meta, &fitted(6.0, 40), &mut |_| {}).unwrap();
    assert_eq!(again.bytes, out.bytes);
}

#[test]
fn a_byte_budget_is_never_exceeded_and_more_bytes_buy_less_error() {
    let grid = terrain(80, 80);
    let meta = RasterMeta::new(SampleType::I16);
    let mut last: Option<ErrorStats> = None;
    for budget in [400usize, 800, 1600, 3200] {
        let c = CompressConfig::paper().with_bytes(budget).unwrap();
        let out = crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap();
        assert!(out.bytes.len() <= budget, "{} > {budget}", out.bytes.len());
        assert!(
            out.bytes.len() * 10 >= budget * 7,
            "{} of {budget} used",
            out.bytes.len()
        );
        if let Some(prev) = last {
            assert!(
                out.stats.rms < prev.rms,
                "{budget}: {} vs {}",
                out.stats.rms,
                prev.rms
            );
        }
        last = Some(out.stats);
    }
    let tiny = CompressConfig::paper().with_bytes(60).unwrap();
    match crate::research::compress(&grid, &meta, &tiny, &mut |_| {}) {
        Err(Error::InvalidConfig(msg)) => assert!(msg.contains("60 bytes"), "{msg}"),
        other => panic!("expected a clear error, got {other:?}"),
    }
}

#[test]
fn an_error_bound_holds_on_every_cell() {
    let grid = terrain(60, 75);
    let meta = RasterMeta::new(SampleType::I16);
    let mut sizes = Vec::new();
    for e in [0.0, 0.5, 1.0, 2.0, 5.0, 20.0] {
        let c = CompressConfig::paper().with_max_error(e).unwrap();
        let out = crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap();
        let back = represent(&decode(&out.bytes).grid, SampleType::I16);
        let worst = compare(&grid, &back).max_abs;
        assert!(worst <= e, "bound {e}: max error {worst}");
        assert_eq!(out.stats.max_abs, worst);
        sizes.push(out.bytes.len());
    }
    // Bound 0 on integers is lossless; looser bounds cost fewer bytes.
    assert!(sizes.windows(2).all(|w| w[0] >= w[1]), "{sizes:?}");
}

#[test]
fn float_rasters_keep_small_bounds_after_rounding_to_f32() {
    let grid = Grid::from_fn(50, 60, |r, c| {
        (380.0 + 3.0 * (r as f64 / 7.0).sin() + 0.013 * c as f64 + 0.37 * ((r * c) % 7) as f64)
            as f32 as f64
    });
    let meta = RasterMeta::new(SampleType::F32);
    for e in [0.05, 0.5] {
        let out = crate::research::compress(
            &grid,
            &meta,
            &CompressConfig::paper().with_max_error(e).unwrap(),
            &mut |_| {},
        )
        .unwrap();
        let back = represent(&decode(&out.bytes).grid, SampleType::F32);
        let worst = compare(&grid, &back).max_abs;
        assert!(worst <= e, "bound {e}: {worst}");
    }
}

#[test]
fn bounds_and_budgets_together_or_tiled() {
    let grid = terrain(90, 100);
    let meta = RasterMeta::new(SampleType::I16);
    // Within 3 m and 6000 bytes: the RMS is the smallest the search found.
    let mut c = CompressConfig::paper().with_bytes(6000).unwrap();
    c.max_error = Some(3.0);
    let out = crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap();
    assert!(out.bytes.len() <= 6000 && out.stats.max_abs <= 3.0);
    // The fitted method does not tile: a bound on a tiled grid is refused, not coded
    // with the paper's tiled points instead.
    let c = CompressConfig::paper()
        .with_tiles(Tiles::Always(Tiling {
            size: 40,
            margin: 6,
        }))
        .unwrap()
        .with_max_error(4.0)
        .unwrap();
    let err = crate::research::compress(&grid, &meta, &c, &mut |_| {}).unwrap_err();
    assert!(matches!(err, Error::InvalidConfig(_)), "{err}");
    assert!(err.to_string().contains("does not tile"), "{err}");
    // A budget on a tiled grid is refused with a reason.
    let c = CompressConfig::paper()
        .with_tiles(Tiles::Always(Tiling {
            size: 40,
            margin: 6,
        }))
        .unwrap()
        .with_bytes(3000)
        .unwrap();
    assert!(matches!(
        crate::research::compress(&grid, &meta, &c, &mut |_| {}),
        Err(Error::InvalidConfig(_))
    ));
}

#[test]
fn damaged_fitted_files_give_errors_not_panics() {
    let grid = terrain(40, 44);
    let meta = RasterMeta::new(SampleType::I16);
    let out = crate::research::compress(
        &grid,
        &meta,
        &CompressConfig::paper().with_max_error(3.0).unwrap(),
        &mut |_| {},
    )
    .unwrap();
    let bytes = &out.bytes;
    for n in (0..bytes.len()).step_by(7) {
        assert!(
            crate::research::decompress(&bytes[..n], &DecodeLimits::default()).is_err(),
            "prefix {n}"
        );
    }
    let shape = (grid.rows(), grid.cols());
    for i in (0..bytes.len()).step_by(3) {
        let mut b = bytes.clone();
        b[i] ^= 1 << (i % 8);
        if let Ok(d) = crate::research::decompress(&b, &DecodeLimits::default()) {
            assert_eq!((d.grid.rows(), d.grid.cols()), shape, "flip at {i}");
        }
    }
}

#[test]
fn a_window_of_a_fitted_file_is_the_same_cells_of_the_whole() {
    let grid = terrain(50, 64);
    let meta = RasterMeta::new(SampleType::I16);
    let out = crate::research::compress(
        &grid,
        &meta,
        &fitted(5.0, 20).with_max_error(2.0).unwrap(),
        &mut |_| {},
    )
    .unwrap();
    let full = decode(&out.bytes);
    let w = Rect {
        r0: 7,
        r1: 31,
        c0: 20,
        c1: 63,
    };
    let win = crate::research::decompress_with_progress(
        &out.bytes,
        &DecodeLimits::default(),
        Some(w),
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!((win.grid.rows(), win.grid.cols()), (24, 43));
    for r in w.r0..w.r1 {
        for c in w.c0..w.c1 {
            assert_eq!(win.grid.get(r - w.r0, c - w.c0), full.grid.get(r, c));
        }
    }
    let back = represent(&full.grid, SampleType::I16);
    assert!(compare(&grid, &back).max_abs <= 2.0);
}
