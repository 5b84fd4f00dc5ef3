//! Format version 5: the lattice method under error bounds and byte budgets, voids,
//! floats, windows, thread counts, and the settings it refuses.

use crate::*;

fn terrain(rows: usize, cols: usize) -> Grid {
    represent(
        &synthetic::fractal_terrain(rows, cols, 600.0, 9),
        SampleType::I16,
    )
}

fn lattice(params: LatticeParams) -> CompressConfig {
    CompressConfig::default().with_method(Method::Lattice(params))
}

fn decode(bytes: &[u8]) -> Decompressed {
    decompress(bytes, &DecodeLimits::default()).unwrap()
}

fn max_error(a: &Grid, b: &Grid) -> f64 {
    a.values()
        .iter()
        .zip(b.values())
        .filter(|(t, _)| !t.is_nan())
        .map(|(t, v)| (t - v).abs())
        .fold(0.0, f64::max)
}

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
        let out = compress(
            &g,
            &meta,
            &lattice(LatticeParams::default()).with_max_error(e),
            &mut |_| {},
        )
        .unwrap();
        let d = decode(&out.bytes);
        assert_eq!(d.header.version, 5);
        let written = represent(&d.grid, SampleType::I16);
        for (i, (t, v)) in g.values().iter().zip(written.values()).enumerate() {
            assert_eq!(t.is_nan(), v.is_nan(), "cell {i}");
        }
        assert!(max_error(&g, &written) <= e, "bound {e}");
        assert_eq!(out.stats.max_abs, max_error(&g, &written));
    }
}

#[test]
fn looser_bounds_give_smaller_files() {
    let g = terrain(80, 90);
    let meta = RasterMeta::new(SampleType::I16);
    let size = |e: f64| {
        compress(
            &g,
            &meta,
            &lattice(LatticeParams::default()).with_max_error(e),
            &mut |_| {},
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
    let out = compress(
        &g,
        &meta,
        &lattice(LatticeParams::default()).with_max_error(0.05),
        &mut |_| {},
    )
    .unwrap();
    let d = decode(&out.bytes);
    assert!(max_error(&g, &represent(&d.grid, SampleType::F32)) <= 0.05);
}

#[test]
fn a_byte_budget_is_kept_and_a_larger_one_buys_accuracy() {
    let g = terrain(90, 100);
    let meta = RasterMeta::new(SampleType::I16);
    let run = |n: usize| {
        let out = compress(
            &g,
            &meta,
            &lattice(LatticeParams::default()).with_bytes(n),
            &mut |_| {},
        )
        .unwrap();
        assert!(out.bytes.len() <= n, "{} > {n}", out.bytes.len());
        out.stats.rms
    };
    let (small, large) = (run(600), run(2400));
    assert!(large < 0.8 * small, "{small} -> {large}");
    let err = compress(
        &g,
        &meta,
        &lattice(LatticeParams::default()).with_bytes(20),
        &mut |_| {},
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
    let out = compress(
        &g,
        &RasterMeta::new(SampleType::I16),
        &lattice(LatticeParams::default().with_spacing(7)).with_max_error(6.0),
        &mut |_| {},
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
    let out = compress(
        &g,
        &meta,
        &lattice(
            LatticeParams::default()
                .with_spacing(5)
                .with_value_step(3.0),
        ),
        &mut |_| {},
    )
    .unwrap();
    // 8 x 9 blocks of 5 cells.
    assert_eq!(out.points, 72);
    assert_eq!(inspect(&out.bytes).unwrap().header.points, 72);
    assert!(out.stats.rms > 0.0);
}

#[test]
fn settings_the_lattice_cannot_honour_are_refused() {
    let g = terrain(30, 30);
    let meta = RasterMeta::new(SampleType::I16);
    let refused = |c: CompressConfig| compress(&g, &meta, &c, &mut |_| {}).unwrap_err();
    let even = refused(lattice(LatticeParams::default().with_spacing(4)));
    assert!(even.to_string().contains("odd"), "{even}");
    let tiles =
        refused(lattice(LatticeParams::default()).with_tiles(Tiles::Always(Tiling::DEFAULT)));
    assert!(tiles.to_string().contains("one piece"), "{tiles}");
    let points = refused(lattice(LatticeParams::default()).with_points(100));
    assert!(points.to_string().contains("not on points"), "{points}");
    let step = refused(lattice(LatticeParams::default().with_value_step(-1.0)));
    assert!(step.to_string().contains("value step"), "{step}");
}
