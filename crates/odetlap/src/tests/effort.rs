//! Effort levels: every level meets the bound, records itself, writes the same bytes on
//! any thread count, and the levels that try more candidates never write larger files.

use super::max_error;
use crate::*;

#[test]
fn every_level_meets_the_bound_and_the_wider_searches_are_never_larger() {
    // Tiled (4 tiles of 60 x 70, each its own search) with voids, so the tiled searches
    // and the refills run too.
    let mut g = represent(
        &synthetic::fractal_terrain(120, 140, 500.0, 21),
        SampleType::I16,
    );
    for c in 10..30 {
        g.values_mut()[50 * 140 + c] = f64::NAN;
    }
    let meta = RasterMeta {
        nodata: Some(-32768.0),
        ..RasterMeta::new(SampleType::I16)
    };
    let tiles = Tiles::Always(Tiling::new(70, 0).unwrap());
    let e = 4.0;
    let mut sizes = Vec::new();
    for level in CompressConfig::MIN_EFFORT..=CompressConfig::MAX_EFFORT {
        let config = CompressConfig::lattice()
            .with_tiles(tiles)
            .unwrap()
            .with_max_error(e)
            .unwrap()
            .with_effort(level)
            .unwrap();
        let files = super::on_1_and_3_threads(|| compress_with(&g, &meta, &config).unwrap().bytes);
        assert_eq!(
            files[0], files[1],
            "level {level}: threads changed the file"
        );
        let file = &files[0];
        assert_eq!(inspect(file).unwrap().metadata.effort, Some(level));
        let back = decompress(file).unwrap();
        assert!(
            max_error(&g, &back) <= e,
            "level {level}: max error {}",
            max_error(&g, &back)
        );
        assert!(back.get(50, 15).is_nan());
        sizes.push(file.len());
    }
    // Level 2 adds the predicted layer to level 1's candidates; 6 adds the plain
    // lattices to 5's, 7 more predicted layers, 8 more detail spacings.
    let at = |level: u8| sizes[usize::from(level - 1)];
    assert!(at(2) <= at(1), "{sizes:?}");
    assert!(
        at(6) <= at(5) && at(7) <= at(6) && at(8) <= at(7),
        "{sizes:?}"
    );
}

#[test]
fn levels_are_checked_and_fixed_settings_record_none() {
    assert!(CompressConfig::default().with_effort(0).is_err());
    assert!(CompressConfig::default()
        .with_effort(CompressConfig::MAX_EFFORT + 1)
        .is_err());
    assert!(Config::default().with_effort(10).is_err());
    assert_eq!(Config::default().with_effort(7).unwrap().effort(), 7);
    assert_eq!(
        CompressConfig::default().effort(),
        CompressConfig::DEFAULT_EFFORT
    );
    let g = Grid::from_fn(40, 40, |r, c| ((r * 7 + c * 3) % 40) as f64);
    let meta = RasterMeta::new(SampleType::I16);
    // Spacing and value step given: no search ran, so no level is recorded.
    let fixed = CompressConfig::lattice()
        .with_method(Method::Lattice(
            LatticeParams::default()
                .with_spacing(5)
                .unwrap()
                .with_value_step(2.0)
                .unwrap(),
        ))
        .unwrap()
        .with_max_error(1.0)
        .unwrap()
        .with_effort(9)
        .unwrap();
    let file = compress_with(&g, &meta, &fixed).unwrap().bytes;
    assert_eq!(inspect(&file).unwrap().metadata.effort, None);
    // The simple API's level reaches the file.
    let simple = Config::new(Target::MaxError(1.0))
        .unwrap()
        .with_sample_type(SampleType::I16)
        .unwrap()
        .with_effort(1)
        .unwrap();
    let file = compress(&g, &simple).unwrap();
    assert_eq!(inspect(&file).unwrap().metadata.effort, Some(1));
    assert!(max_error(&g, &decompress(&file).unwrap()) <= 1.0);
}
