//! Property tests (proptest): the codec's pieces round-trip every input, tile layouts
//! partition every grid shape, and the whole codec keeps its promises (windows, thread
//! counts, error bounds) on random small grids. The seed is fixed, so every run tries the
//! same cases (CI stays deterministic); a failure prints its shrunk input.

use super::in_pool;
use crate::codec::bytes::{unzigzag, zigzag, Reader, Writer};
use crate::codec::entropy::{BitModel, Decoder, Encoder, IntModel};
#[cfg(feature = "research")]
use crate::research::codec::scheme::{self, get_column, put_column, PointScheme};
#[cfg(feature = "research")]
use crate::research::points::PointSet;
use crate::*;
use proptest::prelude::*;
use proptest::test_runner::{Config as Runner, RngSeed};

/// `cases` cases from a fixed seed, nothing written to disk.
fn runner(cases: u32) -> Runner {
    Runner {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x0de7_1a90),
        ..Runner::default()
    }
}

/// A small terrain of `rows` x `cols` from `seed` (smooth, with relief), voids where
/// `void` says, as `st` holds it.
fn small_grid(
    rows: usize,
    cols: usize,
    seed: u64,
    voids: &[(usize, usize)],
    st: SampleType,
) -> Grid {
    let mut g = represent(&synthetic::fractal_terrain(rows, cols, 300.0, seed), st);
    for &(r, c) in voids {
        g.values_mut()[(r % rows) * cols + c % cols] = f64::NAN;
    }
    g
}

proptest! {
    #![proptest_config(runner(256))]

    #[test]
    fn zigzag_round_trips_and_keeps_small_magnitudes_small(v in any::<i64>()) {
        prop_assert_eq!(unzigzag(zigzag(v)), v);
        // |v| ordered: zigzag(v) is 2|v| or 2|v| - 1.
        let m = v.unsigned_abs();
        prop_assert!(zigzag(v) == m.wrapping_mul(2) || zigzag(v) == m.wrapping_mul(2) - 1);
    }

    #[test]
    fn varints_and_numbers_round_trip(
        ints in prop::collection::vec(any::<u64>(), 0..40),
        numbers in prop::collection::vec(any::<f64>(), 0..40),
    ) {
        let mut w = Writer::default();
        for &v in &ints {
            w.varint(v);
        }
        for &x in &numbers {
            w.number7(x);
        }
        let mut r = Reader::new(&w.buf, "test");
        for &v in &ints {
            prop_assert_eq!(r.varint().unwrap(), v);
        }
        for &x in &numbers {
            let y = r.number7().unwrap();
            prop_assert!(y.to_bits() == x.to_bits() || (x == 0.0 && y == 0.0), "{} -> {}", x, y);
        }
        prop_assert_eq!(r.remaining(), 0);
        // Every strict prefix of a varint is refused, never misread.
        if let Some(&v) = ints.first() {
            let mut w = Writer::default();
            w.varint(v);
            for cut in 0..w.buf.len() {
                prop_assert!(Reader::new(&w.buf[..cut], "test").varint().is_err());
            }
        }
    }

    #[cfg(feature = "research")]
    #[test]
    fn byte_planes_round_trip(col in prop::collection::vec(any::<u64>(), 0..200), small in any::<bool>()) {
        // Small values too, so narrow widths are tried.
        let col: Vec<u64> = if small { col.iter().map(|v| v % 300).collect() } else { col };
        let mut out = Vec::new();
        put_column(&mut out, &col);
        let max = col.iter().copied().max().unwrap_or(0);
        prop_assert_eq!(out.len(), 1 + col.len() * ((64 - max.leading_zeros() as usize).div_ceil(8)).max(1));
        let mut r = Reader::new(&out, "test");
        prop_assert_eq!(get_column(&mut r, col.len()).unwrap(), col);
        prop_assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn the_entropy_coder_round_trips(
        symbols in prop::collection::vec((any::<bool>(), -5000i64..5000, 0usize..3), 0..400),
        wide in prop::collection::vec(-(1i64 << 41) + 1..(1i64 << 41), 0..8),
    ) {
        // Three integer models, one bit model, and a few integers of any size the coder
        // takes (magnitudes below 2^41; callers refuse larger ones before coding).
        let mut enc = Encoder::default();
        let (mut ints, mut bit) = (vec![IntModel::default(); 3], BitModel::default());
        for &(b, v, m) in &symbols {
            enc.bit(&mut bit, b);
            enc.int(&mut ints[m], v);
        }
        let mut wide_model = IntModel::default();
        for &v in &wide {
            enc.int(&mut wide_model, v);
        }
        let bytes = enc.finish();
        let mut dec = Decoder::new(&bytes, "test").unwrap();
        let (mut ints, mut bit) = (vec![IntModel::default(); 3], BitModel::default());
        for &(b, v, m) in &symbols {
            prop_assert_eq!(dec.bit(&mut bit).unwrap(), b);
            prop_assert_eq!(dec.int(&mut ints[m]).unwrap(), v);
        }
        let mut wide_model = IntModel::default();
        for &v in &wide {
            prop_assert_eq!(dec.int(&mut wide_model).unwrap(), v);
        }
    }

    #[cfg(feature = "research")]
    #[test]
    fn point_schemes_round_trip(
        rows in 1usize..60,
        cols in 1usize..60,
        picks in prop::collection::vec((any::<prop::sample::Index>(), -40_000i64..40_000), 0..300),
        z_step in prop::sample::select(vec![1.0, 0.5, 0.01, 3.0]),
    ) {
        let n = rows * cols;
        let mut pts: Vec<(usize, i64)> = picks.iter().map(|(i, z)| (i.index(n), *z)).collect();
        pts.sort_unstable_by_key(|p| p.0);
        pts.dedup_by_key(|p| p.0);
        let (cells, values): (Vec<usize>, Vec<i64>) = pts.into_iter().unzip();
        let points = PointSet::new(cells, values, z_step).unwrap();
        for number in 1..=5 {
            let s = PointScheme::from_number(number).unwrap();
            let data = scheme::encode_points(&points, cols, s);
            let back = scheme::decode_points(&data, points.len(), rows, cols, s, z_step).unwrap();
            prop_assert_eq!(back.cells(), points.cells());
            prop_assert_eq!(back.quantised(), points.quantised());
            // One point fewer than were coded is refused, not misread.
            if !points.is_empty() {
                prop_assert!(scheme::decode_points(&data, points.len() - 1, rows, cols, s, z_step).is_err());
            }
        }
    }

    #[cfg(feature = "research")]
    #[test]
    fn point_sets_take_strictly_ascending_cells_only(
        cells in prop::collection::vec(0usize..1000, 0..50),
        z_step in prop::sample::select(vec![1.0, 0.25, 0.0, -1.0, f64::NAN, f64::INFINITY]),
    ) {
        let values = vec![7i64; cells.len()];
        let ascending = cells.windows(2).all(|w| w[0] < w[1]);
        let step_ok = z_step.is_finite() && z_step > 0.0;
        let p = PointSet::new(cells.clone(), values, z_step);
        prop_assert_eq!(p.is_ok(), ascending && step_ok);
        if let Ok(p) = p {
            prop_assert_eq!(p.cells(), &cells[..]);
        }
        // Lengths that differ are refused.
        prop_assert!(PointSet::new(cells.clone(), vec![1; cells.len() + 1], 1.0).is_err());
    }

    #[test]
    fn tile_layouts_cover_every_cell_once(
        rows in 1usize..300,
        cols in 1usize..300,
        size in 1usize..80,
        margin in 0usize..20,
    ) {
        let tiling = Tiling { size, margin };
        let Ok(layout) = layout::Layout::new(rows, cols, tiling) else {
            // Refused only for what `Tiling::validate` refuses.
            prop_assert!(tiling.validate().is_err());
            return Ok(());
        };
        let mut owner = vec![usize::MAX; rows * cols];
        for t in 0..layout.count() {
            let core = layout.core(t);
            let domain = layout.domain(t);
            prop_assert!(core.r0 < core.r1 && core.c0 < core.c1, "empty core {:?}", core);
            prop_assert!(domain.r0 <= core.r0 && domain.c0 <= core.c0);
            prop_assert!(domain.r1 >= core.r1 && domain.c1 >= core.c1);
            prop_assert!(domain.r1 <= rows && domain.c1 <= cols);
            for r in core.r0..core.r1 {
                for c in core.c0..core.c1 {
                    prop_assert_eq!(owner[r * cols + c], usize::MAX, "cell ({}, {}) twice", r, c);
                    owner[r * cols + c] = t;
                }
            }
        }
        prop_assert!(owner.iter().all(|&t| t != usize::MAX), "a cell in no tile");
    }
}

proptest! {
    #![proptest_config(runner(32))]

    #[test]
    fn every_valid_cell_is_within_the_bound(
        rows in 2usize..40,
        cols in 2usize..40,
        seed in any::<u64>(),
        voids in prop::collection::vec((0usize..40, 0usize..40), 0..30),
        e in prop::sample::select(vec![0.0, 0.5, 1.0, 3.0, 12.5]),
        float in any::<bool>(),
    ) {
        let st = if float { SampleType::F32 } else { SampleType::I16 };
        let grid = small_grid(rows, cols, seed, &voids, st);
        prop_assume!(grid.values().iter().any(|v| !v.is_nan()));
        let meta = RasterMeta { nodata: Some(-9999.0), ..RasterMeta::new(st) };
        let config = CompressConfig::lattice()
            .with_method(Method::Lattice(LatticeParams::default())).unwrap()
            .with_max_error(e).unwrap();
        let out = match compress_with(&grid, &meta, &config) {
            Ok(out) => out,
            // A float32 raster cannot hold its values exactly: refused, and said.
            Err(Error::InvalidConfig(m)) if float && e == 0.0 => {
                prop_assert!(m.contains("float32"), "{}", m);
                return Ok(());
            }
            Err(err) => return Err(TestCaseError::fail(format!("within {e}: {err}"))),
        };
        let back = decompress_with(&out.bytes, &DecodeLimits::default()).unwrap();
        let written = represent(&back.grid, st);
        for (&t, &v) in grid.values().iter().zip(written.values()) {
            prop_assert_eq!(t.is_nan(), v.is_nan());
            if !t.is_nan() {
                prop_assert!((v - t).abs() <= e, "{} written {} within {}", t, v, e);
            }
        }
        prop_assert!(out.stats.max_abs <= e);
    }

    #[test]
    fn windows_and_thread_counts_decode_the_same_cells(
        rows in 20usize..70,
        cols in 20usize..70,
        seed in any::<u64>(),
        size in 16usize..40,
        window in (any::<prop::sample::Index>(), any::<prop::sample::Index>(), 1usize..30, 1usize..30),
        paper in any::<bool>(),
    ) {
        let grid = small_grid(rows, cols, seed, &[], SampleType::I16);
        let meta = RasterMeta::new(SampleType::I16);
        // Tiled files of both kinds: the lattice method's tiles, the paper's points.
        let config = match paper {
            #[cfg(feature = "research")]
            true => CompressConfig::paper().with_points(rows * cols / 20).unwrap()
                .with_tiles(Tiles::Always(Tiling { size, margin: 4 })).unwrap(),
            _ => CompressConfig::lattice()
                .with_method(Method::Lattice(LatticeParams::default())).unwrap()
                .with_max_error(2.0).unwrap()
                .with_tiles(Tiles::Always(Tiling { size, margin: 0 })).unwrap(),
        };
        let bytes = in_pool(2, || super::any_compress(&grid, &meta, &config));
        let one = in_pool(1, || super::any_compress(&grid, &meta, &config));
        prop_assert_eq!(&one, &bytes, "the file depends on the thread count");
        let limits = DecodeLimits::default();
        let full = in_pool(1, || super::any_decompress(&bytes, &limits, None));
        for threads in [2, 3] {
            let g = in_pool(threads, || super::any_decompress(&bytes, &limits, None));
            prop_assert!(g == full, "{} threads decode other values", threads);
        }
        let (r0, c0) = (window.0.index(rows), window.1.index(cols));
        let win = Rect { r0, c0, r1: (r0 + window.2).min(rows), c1: (c0 + window.3).min(cols) };
        let part = super::any_decompress(&bytes, &limits, Some(win));
        for r in win.r0..win.r1 {
            for c in win.c0..win.c1 {
                prop_assert_eq!(
                    part.get(r - win.r0, c - win.c0).to_bits(),
                    full.get(r, c).to_bits(),
                    "cell ({}, {}) of window {:?}", r, c, win
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(runner(256))]

    /// The curvature limit ([`crate::terrain::limit_curvature`]) at the original's largest
    /// curvature leaves no cell curved past it (where the type holds a value within it)
    /// and never grows the largest error, on integer, float32 and float64 rasters with
    /// noise, spikes and voids; its sweeps, skipping the cells no move reached, end where
    /// sweeps over every cell do, bit for bit.
    #[test]
    fn the_curvature_limit_removes_spikes_and_never_grows_the_largest_error(
        rows in 3usize..24,
        cols in 3usize..24,
        seed in any::<u64>(),
        noise in prop::collection::vec(-6i32..=6, 24 * 24),
        spikes in prop::collection::vec((0usize..24, 0usize..24, -80i32..=80), 0..12),
        voids in prop::collection::vec((0usize..24, 0usize..24), 0..8),
        kind in 0u8..3,
        scale in prop::sample::select(vec![0.01, 1.0, 7.3]),
    ) {
        let st = [SampleType::I16, SampleType::F32, SampleType::F64][kind as usize];
        let mut original = small_grid(rows, cols, seed, &voids, st);
        for v in original.values_mut() {
            *v = st.represent(*v * scale);
        }
        let limit = crate::terrain::largest_curvature(&original);
        let mut recon: Vec<f64> = original
            .values()
            .iter()
            .zip(&noise)
            .map(|(&v, &n)| st.represent(v + f64::from(n) * scale))
            .collect();
        for &(r, c, h) in &spikes {
            let i = (r % rows) * cols + c % cols;
            recon[i] = st.represent(recon[i] + f64::from(h) * scale);
        }
        let largest = |z: &[f64]| {
            original
                .values()
                .iter()
                .zip(z)
                .filter(|(t, _)| !t.is_nan())
                .fold(0.0f64, |m, (t, v)| m.max((v - t).abs()))
        };
        let before = largest(&recon);
        let mut swept = recon.clone();
        let moved = crate::terrain::limit_curvature(&mut recon, cols, st, limit);
        // Skipping the cells no move reached changes nothing: the same cells moved, to
        // the same bits, as sweeps over every cell.
        let moved_sweeping =
            crate::terrain::limit_curvature_sweeping(&mut swept, cols, st, limit, true);
        prop_assert_eq!(moved, moved_sweeping);
        prop_assert!(recon.iter().zip(&swept).all(|(a, b)| a.to_bits() == b.to_bits()));
        prop_assert!(recon.iter().all(|&v| st.holds(v) || v.is_nan()));
        prop_assert!(largest(&recon) <= before, "{} > {}", largest(&recon), before);
        // The type holds a value within the limit of any mean when the limit is at least
        // half its spacing at the grid's magnitude: 1 on an integer raster (a mean of
        // x.5 under a limit of 0.25 has none), an ulp of the largest value on a float
        // one (a grid of f32 values near 3 whose largest curvature is 6e-8, below the
        // half ulp of 1.8e-7, has none either: found with 3,000 cases).
        let magnitude = recon
            .iter()
            .filter(|v| !v.is_nan())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let spacing = match st {
            SampleType::F32 => magnitude * f64::from(f32::EPSILON),
            SampleType::F64 => magnitude * f64::EPSILON,
            _ => 1.0,
        };
        let after = crate::terrain::spikes(&original, &Grid::new(rows, cols, recon).unwrap());
        if limit >= spacing / 2.0 {
            prop_assert_eq!(after.cells, 0, "{:?}", after);
        }
    }
}
