//! The shared DEM corpus through the CLI (skipped without `ODETLAP_DATA`): round trips
//! keep shape, georeferencing and nodata cells; figures are recomputed from the decoded
//! file; the paper's default run (with the research methods) on the six 400x400 tiles
//! stays within 3,400 bytes, and the default run (no flags: the lattice method within 1%
//! of the elevation range) holds its bound.

use crate::util::*;
use odetlap::SampleType;
use std::path::Path;

/// `flags` (the paper's loop) in a build with the research methods, else none (the
/// default run): the round trips below go through both.
fn paper_or_default(flags: &'static [&'static str]) -> &'static [&'static str] {
    if cfg!(feature = "research") {
        flags
    } else {
        &[]
    }
}

/// Compresses `input` with `flags`, decompresses to `ext`, and checks the round trip.
/// Returns (bytes, RMS).
fn round_trip(input: &Path, flags: &[&str], ext: &str) -> (u64, f64) {
    round_trip_out(input, flags, ext).0
}

/// [`round_trip`], also returning what `compress` printed and the largest error.
fn round_trip_out(input: &Path, flags: &[&str], ext: &str) -> ((u64, f64), String, f64) {
    let dir = Dir::new();
    let odtl = dir.path("x.odtl");
    let mut args = args!["compress", input, "-o", odtl];
    args.extend(flags.iter().map(std::ffi::OsString::from));
    let out = ok(args);
    // Keep the input's name: an .hgt file is georeferenced by it.
    let stem = input.file_stem().unwrap().to_string_lossy();
    let decoded = dir.path(&format!("{stem}.{ext}"));
    ok(args!["decompress", odtl, "-o", decoded]);
    let original = read_raster(input);
    let back = read_raster(&decoded);
    let name = input.display();
    assert_eq!(
        (back.grid.rows(), back.grid.cols()),
        (original.grid.rows(), original.grid.cols()),
        "{name}"
    );
    assert_eq!(
        back.grid.void_mask(),
        original.grid.void_mask(),
        "{name}: void cells"
    );
    if ext != "asc" || original.meta.sample_type == back.meta.sample_type {
        assert_eq!(
            back.meta, original.meta,
            "{name}: type, nodata, georeferencing"
        );
    }
    let (rms, mean, max) = errors(&original, &back);
    assert_eq!(format!("{rms:.4}"), field(&out, "error", "RMS"), "{name}");
    assert_eq!(format!("{mean:.4}"), field(&out, "error", "mean"), "{name}");
    assert_eq!(format!("{max:.4}"), field(&out, "error", "max"), "{name}");
    let eval = ok(args!["eval", input, decoded]);
    assert_eq!(
        field(&eval, "RMS", "RMS"),
        field(&out, "error", "RMS"),
        "{name}: eval agrees"
    );
    ((std::fs::metadata(&odtl).unwrap().len(), rms), out, max)
}

/// The paper's default run (`--method paper`: 1000 points) and the default run (no
/// flags) on one of the six shared 400x400 tiles.
fn default_tile(tile: &str) {
    let Some(data) = data_dir(&format!("tile_{tile}_default_run")) else {
        return;
    };
    let input = data.join(format!("tiles400/{tile}.tif"));
    if cfg!(feature = "research") {
        let (bytes, rms) = round_trip(&input, &["--method", "paper"], "tif");
        assert!(bytes <= 3400, "{tile}: {bytes} bytes");
        assert!(rms < 30.0, "{tile}: RMS {rms}");
    }
    let ((bytes, _), out, max) = round_trip_out(&input, &[], "tif");
    let original = read_raster(&input);
    let (lo, hi) = original.grid.range().unwrap();
    let bound = (hi - lo) * odetlap::Config::DEFAULT_RANGE_FRACTION;
    assert!(max <= bound, "{tile}: max error {max} over {bound}");
    assert!(
        out.contains(&format!("target max error {bound} (the default")),
        "{out}"
    );
    assert!(bytes < 20_000, "{tile}: {bytes} bytes");
}

#[test]
fn tile_hill1_default_run() {
    default_tile("hill1");
}
#[test]
fn tile_hill2_default_run() {
    default_tile("hill2");
}
#[test]
fn tile_hill3_default_run() {
    default_tile("hill3");
}
#[test]
fn tile_mtn1_default_run() {
    default_tile("mtn1");
}
#[test]
fn tile_mtn2_default_run() {
    default_tile("mtn2");
}
#[test]
fn tile_mtn3_default_run() {
    default_tile("mtn3");
}

#[test]
fn srtm_hgt_native() {
    let Some(data) = data_dir("srtm_hgt_native") else {
        return;
    };
    let input = data.join("native/N44W072.hgt");
    round_trip(
        &input,
        paper_or_default(&["--points", "300", "--per-iter", "200"]),
        "hgt",
    );
    // A name that does not match the georeferencing is written, with a warning.
    let dir = Dir::new();
    let odtl = dir.path("n.odtl");
    let mut a = args!["compress", input, "-o", odtl, "-q"];
    a.extend(
        paper_or_default(&["--iters", "0"])
            .iter()
            .map(std::ffi::OsString::from),
    );
    ok(a);
    let out = odetlap(args!["decompress", odtl, "-o", dir.path("tile.hgt")]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("should be named N44W072.hgt"), "{err}");
}

#[test]
fn esri_ascii_grid() {
    let Some(data) = data_dir("esri_ascii_grid") else {
        return;
    };
    round_trip(
        &data.join("native/srtmgl3_boulder_co.asc"),
        paper_or_default(&["--points", "400", "--per-iter", "300"]),
        "asc",
    );
}

/// The GeoKeys of a raster's CRS: (model type, the geographic or projected EPSG code).
fn crs_keys(meta: &odetlap::RasterMeta) -> (u16, u16) {
    let Some(odetlap::TagValue::Shorts(dir)) = meta.tag(odetlap::meta::tags::GEO_KEY_DIRECTORY)
    else {
        panic!("no GeoKeyDirectory");
    };
    let key = |id: u16| dir[4..].chunks(4).find(|k| k[0] == id).map(|k| k[3]);
    let model = key(1024).expect("GTModelTypeGeoKey");
    let code = key(if model == 1 { 3072 } else { 2048 }).expect("an EPSG code");
    (model, code)
}

/// DTED, USGS DEM and an ENVI raw band with its `.hdr` (formats read, not written)
/// compress and decompress to GeoTIFF with the georeferencing, type and nodata GDAL reads
/// in the source (GDAL 3.x through rasterio: the geotransforms, EPSG codes and nodata
/// below), within the bound; the DTED tile's elevations are the `.hgt` tile's and the
/// USGS DEM's the 30 m Tujunga tile's, read by the other readers.
#[test]
fn dted_usgs_dem_and_raw_band_to_geotiff() {
    let Some(data) = data_dir("dted_usgs_dem_and_raw_band_to_geotiff") else {
        return;
    };
    let third = 1.0 / 1200.0;
    let cases = [
        (
            "n44w072.dt1",
            "5",
            (-72.0 - third / 2.0, 45.0 + third / 2.0, third),
            (2, 4326),
            SampleType::I16,
            -32767.0,
        ),
        (
            "tujunga_subset_utm11.dem",
            "5",
            (397_313.655_454_263_5, 3_803_445.0, 30.0),
            (1, 32611),
            SampleType::I16,
            -32767.0,
        ),
        (
            "gabilan_lidar_1m.bil",
            "0.1",
            (696_282.0, 3_978_146.0, 1.0),
            (1, 32611),
            SampleType::F32,
            -9999.0,
        ),
    ];
    for (file, bound, (x0, y0, cell), crs, sample_type, nodata) in cases {
        let input = data.join("native").join(file);
        let source = read_raster(&input);
        let gt = odetlap_raster::GeoTransform::from_meta(&source.meta).expect(file);
        assert!(
            (gt.x0 - x0).abs() < 1e-9 && (gt.y0 - y0).abs() < 1e-9,
            "{file}: {gt:?}"
        );
        assert!(
            (gt.dx - cell).abs() < 1e-15 && (gt.dy + cell).abs() < 1e-15,
            "{file}: {gt:?}"
        );
        assert_eq!(crs_keys(&source.meta), crs, "{file}");
        assert_eq!(source.meta.sample_type, sample_type, "{file}");
        assert_eq!(source.meta.nodata, Some(nodata), "{file}");
        // The decoded GeoTIFF's metadata equals the source's (round_trip checks), so
        // GDAL reads the same geotransform, CRS and nodata from it.
        let ((_, _), _, max) = round_trip_out(&input, &["--max-error", bound], "tif");
        assert!(max <= bound.parse::<f64>().unwrap(), "{file}: max {max}");
    }
    let dted = read_raster(&data.join("native/n44w072.dt1"));
    let hgt = read_raster(&data.join("native/N44W072.hgt"));
    assert!(
        dted.grid
            .values()
            .iter()
            .zip(hgt.grid.values())
            .all(|(a, b)| a == b || (a.is_nan() && b.is_nan())),
        "the DTED tile holds the .hgt tile's elevations"
    );
    let dem = read_raster(&data.join("native/tujunga_subset_utm11.dem"));
    let tile = read_raster(&data.join("tiles400/mtn3.tif"));
    assert_eq!(dem.grid.valid_count(), 300 * 300, "one row of voids on top");
    for r in 0..300 {
        for c in 0..300 {
            assert_eq!(dem.grid.get(r + 1, c), tile.grid.get(r, c), "({r}, {c})");
        }
    }
}

#[test]
fn voids_geotiff() {
    let Some(data) = data_dir("voids_geotiff") else {
        return;
    };
    let input = data.join("voids/N22W160.tif");
    assert!(
        read_raster(&input).grid.valid_count() < 1201 * 1201,
        "the file has voids"
    );
    round_trip(
        &input,
        paper_or_default(&["--points", "300", "--per-iter", "200"]),
        "tif",
    );
}

#[test]
fn float_lidar() {
    let Some(data) = data_dir("float_lidar") else {
        return;
    };
    let input = data.join("float/lidar_dem_1m.tif");
    assert_eq!(read_raster(&input).meta.sample_type, SampleType::F32);
    let (_, rms) = round_trip(
        &input,
        paper_or_default(&["--points", "600", "--per-iter", "50"]),
        "tif",
    );
    assert!(rms < 0.5, "RMS {rms} m on a 31 m relief");
}

#[cfg(feature = "research")]
/// The point-space solve the decoder uses for up to `Solver::spectral_limit` points gives
/// the sparse direct solve's surface to 1e-6 m on a real tile, at 1,000 points (the
/// default run's) and at the limit.
#[test]
fn point_space_solve_matches_the_direct_solve_on_a_tile() {
    let Some(data) = data_dir("point_space_solve_matches_the_direct_solve_on_a_tile") else {
        return;
    };
    let raster = read_raster(&data.join("tiles400/mtn1.tif"));
    let grid = &raster.grid;
    let (rows, cols) = (grid.rows(), grid.cols());
    let limit = odetlap::solver::Solver::spectral_limit(rows, cols);
    for count in [1000, limit] {
        let cells = odetlap::research::initial_points(
            grid,
            odetlap::research::InitialSelection::Random,
            count,
            3,
        );
        let points: Vec<(usize, f64)> = cells.iter().map(|&c| (c, grid.values()[c])).collect();
        let mut solver = odetlap::solver::Solver::new(rows, cols, 0.01).unwrap();
        let fast = solver.solve(&points).unwrap();
        let direct = solver.solve_sparse(&points).unwrap();
        let worst = fast
            .iter()
            .zip(&direct)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!("{count} points: largest difference {worst:e} m");
        assert!(worst <= 1e-6, "{count} points: {worst:e} m");
    }
}
