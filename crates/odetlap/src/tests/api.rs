//! The simple API: targets mapped to methods, values back as the sample type holds them.

use crate::*;

fn terrain() -> Grid {
    represent(
        &synthetic::fractal_terrain(70, 90, 500.0, 3),
        SampleType::I16,
    )
}

use super::max_error;

#[test]
fn the_default_target_bounds_the_error_by_a_hundredth_of_the_range() {
    let mut g = terrain();
    g.values_mut()[5] = f64::NAN;
    let config = Config::default()
        .with_sample_type(SampleType::I16)
        .unwrap()
        .with_nodata(Some(-32768.0))
        .unwrap();
    assert_eq!(config.target(), Target::DEFAULT);
    let bytes = compress(&g, &config).unwrap();
    let info = inspect(&bytes).unwrap();
    // A detail layer under the bound, in format 1.0.
    assert_eq!(info.header.format, (1, 0));
    assert!(info.header.layers.detail);
    assert_eq!(info.header.nodata, Some(-32768.0));
    let back = decompress(&bytes).unwrap();
    assert!(back.values()[5].is_nan());
    assert!(back.values().iter().all(|v| v.is_nan() || v.fract() == 0.0));
    let (lo, hi) = g.range().unwrap();
    let e = max_error(&g, &back);
    assert!(e <= 0.01 * (hi - lo), "{e} over {}", 0.01 * (hi - lo));
    assert!(e > 0.0);
}

#[cfg(feature = "research")]
#[test]
fn targets_choose_their_method() {
    let g = terrain();
    let run = |t: Target| {
        compress(
            &g,
            &Config::new(t)
                .unwrap()
                .with_sample_type(SampleType::I16)
                .unwrap(),
        )
        .unwrap()
    };
    let bytes = run(Target::Bytes(1_500));
    assert!(bytes.len() <= 1_500);
    assert_eq!(
        inspect(&bytes).unwrap().header.method,
        crate::StoredMethod::Lattice
    );
    let within = run(Target::MaxError(3.0));
    assert!(max_error(&g, &decompress(&within).unwrap()) <= 3.0);
    let points = run(Target::Points(150));
    let info = inspect(&points).unwrap();
    assert_eq!(
        (info.header.method, info.header.points),
        (crate::StoredMethod::Paper, 150)
    );
    let rms = run(Target::Rms(20.0));
    assert_eq!(inspect(&rms).unwrap().header.format, (1, 0));
    assert!(compare(&g, &decompress(&rms).unwrap()).rms <= 20.0);
    let rel = run(Target::RelativeRms(0.5));
    assert_eq!(
        inspect(&rel).unwrap().header.method,
        crate::StoredMethod::Paper
    );
}

#[cfg(feature = "research")]
#[test]
fn bad_targets_and_damaged_files_are_errors() {
    let g = terrain();
    for t in [
        Target::MaxErrorOfRange(-0.1),
        Target::MaxErrorOfRange(f64::NAN),
        Target::MaxError(-1.0),
        Target::MaxError(f64::INFINITY),
        Target::Bytes(0),
        Target::Rms(f64::NAN),
        Target::RelativeRms(0.0),
        Target::Points(0),
    ] {
        // No configuration is built for them.
        let err = Config::new(t).unwrap_err();
        assert!(matches!(err, Error::InvalidConfig(_)), "{t:?}: {err}");
    }
    // A nodata value the sample type cannot hold, in either order.
    let err = Config::default()
        .with_sample_type(SampleType::U16)
        .unwrap()
        .with_nodata(Some(-32768.0))
        .unwrap_err();
    assert!(matches!(err, Error::InvalidInput(_)), "{err}");
    let err = Config::default()
        .with_nodata(Some(-32768.0))
        .unwrap()
        .with_sample_type(SampleType::U16)
        .unwrap_err();
    assert!(matches!(err, Error::InvalidInput(_)), "{err}");
    // A fraction of the range is taken on the grid: none without a valid cell.
    let fraction = Config::new(Target::MaxErrorOfRange(0.01)).unwrap();
    let void = Grid::from_fn(4, 4, |_, _| f64::NAN);
    assert!(matches!(
        compress(&void, &fraction),
        Err(Error::InvalidInput(_))
    ));
    let void = Grid::from_fn(4, 4, |_, _| f64::NAN);
    assert!(matches!(
        compress(&void, &Config::default()),
        Err(Error::InvalidInput(_))
    ));
    let mut bytes = compress(&g, &Config::new(Target::MaxError(4.0)).unwrap()).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0x10;
    assert!(decompress(&bytes).is_err());
    assert!(decompress(&bytes[..10]).is_err());
}

#[test]
fn a_file_that_cannot_hold_its_metadata_is_refused_not_written_wrong() {
    // 65,536 georeferencing tags: the count is a 16-bit field.
    let g = terrain();
    let meta = RasterMeta {
        georef: (0..65_536)
            .map(|i| GeoTag {
                code: (i % 60_000) as u16,
                value: TagValue::Shorts(vec![1]),
            })
            .collect(),
        ..RasterMeta::new(SampleType::I16)
    };
    // The paper's method writes version 1, whose tag count is 16 bits wide.
    #[cfg(feature = "research")]
    {
        let config = CompressConfig::paper().with_points(50).unwrap();
        let err = crate::research::compress(&g, &meta, &config, &mut |_| {}).unwrap_err();
        assert!(matches!(err, Error::InvalidInput(_)), "{err}");
        assert!(err.to_string().contains("16-bit field"), "{err}");
    }
    // Version 6 counts them in a variable-length integer: all come back.
    let config = CompressConfig::lattice()
        .with_method(Method::Lattice(LatticeParams::default()))
        .unwrap()
        .with_max_error(5.0)
        .unwrap();
    let bytes = compress_with(&g, &meta, &config).unwrap().bytes;
    let back = decompress_with(&bytes, &DecodeLimits::default()).unwrap();
    assert_eq!(back.meta.georef, meta.georef);
}

#[test]
fn a_file_says_what_it_was_asked_and_what_it_holds() {
    let g = terrain();
    let (lo, hi) = g.range().unwrap();
    let config = |t| {
        Config::new(t)
            .unwrap()
            .with_sample_type(SampleType::I16)
            .unwrap()
    };
    for (target, bound, rms) in [
        (Target::MaxError(4.0), Some(4.0), None),
        (Target::MaxErrorOfRange(0.01), Some(0.01 * (hi - lo)), None),
        (Target::Rms(2.0), None, Some(2.0)),
    ] {
        let bytes = compress(&g, &config(target)).unwrap();
        let back = decompress(&bytes).unwrap();
        let s = inspect(&bytes).unwrap().metadata;
        assert_eq!(
            (s.max_error_asked, s.max_rms_asked),
            (bound, rms),
            "{target:?}"
        );
        assert_eq!(s.encoder, Some(crate::codec::metadata_release()));
        let (max, measured_rms) = (s.max_error.unwrap(), s.rms.unwrap());
        // Integer errors: the f32 holds them exactly.
        assert_eq!(max, max_error(&g, &back), "{target:?}");
        let measured = metrics::compare(&g, &back).rms;
        assert!(
            (measured_rms - measured).abs() <= 1e-6 * measured,
            "{target:?}"
        );
        assert!(bound.is_none_or(|b| max <= b) && rms.is_none_or(|r| measured_rms <= r));
    }
    // Under a byte budget the size is what was asked: the encoder alone.
    let bytes = compress(&g, &config(Target::Bytes(2_000))).unwrap();
    let m = inspect(&bytes).unwrap().metadata;
    assert!(m.encoder.is_some() && m.max_error.is_none() && m.max_error_asked.is_none());
}

#[cfg(feature = "research")]
#[test]
fn the_detailed_default_is_the_simple_default() {
    let d = CompressConfig::default();
    assert!(matches!(d.method(), Method::Lattice(_)));
    assert_eq!(d.range_fraction(), Some(Config::DEFAULT_RANGE_FRACTION));
    // Any other target or method replaces the default target.
    assert_eq!(
        d.clone().with_max_error(2.0).unwrap().range_fraction(),
        None
    );
    assert_eq!(d.clone().with_bytes(900).unwrap().range_fraction(), None);
    assert_eq!(d.clone().with_points(50).unwrap().range_fraction(), None);
    let paper = d.clone().with_method(Method::Paper).unwrap();
    assert_eq!(
        (paper.range_fraction(), paper.method()),
        (None, Method::Paper)
    );
    assert_eq!(CompressConfig::paper().method(), Method::Paper);
    // The same file as the simple API's default, and every cell within 1% of the range.
    let g = terrain();
    let meta = RasterMeta::new(SampleType::F64);
    let detailed = compress_with(&g, &meta, &d).unwrap().bytes;
    assert_eq!(detailed, compress(&g, &Config::default()).unwrap());
    let (lo, hi) = g.range().unwrap();
    assert!(max_error(&g, &decompress(&detailed).unwrap()) <= 0.01 * (hi - lo));
}

/// The caller's tags come back from the file in their order, under a bound and under a
/// byte budget (whose bytes they count against); bad tags are refused when set.
#[test]
fn tags_come_back_and_count_against_a_budget() {
    let grid = terrain();
    let meta = RasterMeta::new(SampleType::I16);
    let tagged = |c: CompressConfig| {
        c.with_tag("source", "synthetic, seed 3")
            .unwrap()
            .with_tag("datum", "EGM96 ✓")
            .unwrap()
    };
    let want = vec![
        ("source".to_string(), "synthetic, seed 3".to_string()),
        ("datum".to_string(), "EGM96 ✓".to_string()),
    ];
    let bound = CompressConfig::default().with_max_error(3.0).unwrap();
    let plain = compress_with(&grid, &meta, &bound).unwrap();
    let with = compress_with(&grid, &meta, &tagged(bound)).unwrap();
    let m = inspect(&with.bytes).unwrap().metadata;
    assert_eq!(m.tags, want);
    assert_eq!(m.max_error_asked, Some(3.0));
    // The same surface: the tags add their bytes and change nothing else.
    assert_eq!(with.stats, plain.stats);
    assert!(with.bytes.len() > plain.bytes.len());
    for n in [900, 2_000] {
        let budget = CompressConfig::default().with_bytes(n).unwrap();
        let out = compress_with(&grid, &meta, &tagged(budget)).unwrap();
        assert!(out.bytes.len() <= n, "{} bytes over {n}", out.bytes.len());
        assert_eq!(inspect(&out.bytes).unwrap().metadata.tags, want);
        let back = decompress_with(&out.bytes, &DecodeLimits::default()).unwrap();
        assert_eq!(
            compare(&grid, &represent(&back.grid, SampleType::I16)),
            out.stats
        );
    }
    let tiny = tagged(CompressConfig::default().with_bytes(30).unwrap());
    let err = compress_with(&grid, &meta, &tiny).unwrap_err();
    assert!(
        err.to_string()
            .contains("the metadata (the effort level and the tags) takes"),
        "{err}"
    );
    let c = CompressConfig::default();
    assert!(c.clone().with_tag("", "x").is_err());
    assert!(c
        .clone()
        .with_tag("a", "1")
        .unwrap()
        .with_tag("a", "2")
        .is_err());
    let long = "x".repeat(CompressConfig::MAX_TAG_BYTES + 1);
    assert!(c.clone().with_tag("a", long).is_err());
}
