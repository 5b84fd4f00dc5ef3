//! `--method lattice` through the binary: on every DEM of the shared corpus the odetlap
//! readers take (skipped without `ODETLAP_DATA`), every valid cell of the decoded file,
//! read back from disk, is within the bound, voids stay voids, georeferencing comes back;
//! flags the method cannot honour are refused in one line.

use crate::max_error::bounds_hold;
use crate::util::*;

#[test]
fn lattice_bounds_hold_on_the_real_dems() {
    let Some(data) = data_dir("lattice_bounds_hold_on_the_real_dems") else {
        return;
    };
    for (file, bounds) in [
        ("tiles400/hill2.tif", &[2.0, 10.0][..]),
        ("native/N44W072.hgt", &[5.0, 20.0]),
        ("voids/N22W160.tif", &[5.0, 20.0]),
        ("float/lidar_dem_1m.tif", &[0.1, 0.5]),
        ("float/topobathy_pnw.tif", &[5.0, 50.0]),
        ("native/srtmgl3_boulder_co.asc", &[10.0]),
        ("large/gebco2023_kyrgyz_west.tif", &[50.0]),
    ] {
        bounds_hold(&data.join(file), bounds, &["--method", "lattice"]);
    }
    // Tiles of the user's size (without a margin: lattice tiles have none).
    bounds_hold(
        &data.join("voids/N22W160.tif"),
        &[10.0],
        &["--tiles", "300"],
    );
}

#[test]
fn lattice_tiles_hold_the_bound_and_show_in_info() {
    let dir = Dir::new();
    let mut grid = odetlap::represent(
        &odetlap::synthetic::fractal_terrain(70, 90, 300.0, 4),
        odetlap::SampleType::I16,
    );
    for c in 0..90 {
        grid.values_mut()[35 * 90 + c] = f64::NAN;
    }
    let raster = odetlap_raster::Raster {
        grid,
        meta: odetlap::RasterMeta {
            nodata: Some(-32768.0),
            ..odetlap::RasterMeta::new(odetlap::SampleType::I16)
        },
    };
    let input = dir.write_raster("t.tif", &raster);
    let out = dir.path("t.odtl");
    ok(args![
        "compress",
        &input,
        "-o",
        &out,
        "--max-error",
        "3",
        "--tiles",
        "32"
    ]);
    let info = ok(args!["info", &out]);
    // 3 x 3 tiles of at most 32 cells, margin 0.
    assert!(
        info.contains("tiles       9, cores of about 32 cells a side, margin 0"),
        "{info}"
    );
    assert!(info.contains("9 lattices every"), "{info}");
    let back_path = dir.path("back.tif");
    ok(args!["decompress", &out, "-o", &back_path]);
    let back = read_raster(&back_path);
    assert_eq!(back.grid.void_mask(), raster.grid.void_mask());
    let (_, _, max) = errors(&raster, &back);
    assert!(max <= 3.0, "max error {max}");
}

/// A fractal terrain of `rows` x `cols` int16 cells.
pub fn synthetic_i16(rows: usize, cols: usize) -> odetlap_raster::Raster {
    odetlap_raster::Raster {
        grid: odetlap::represent(
            &odetlap::synthetic::fractal_terrain(rows, cols, 300.0, 2),
            odetlap::SampleType::I16,
        ),
        meta: odetlap::RasterMeta::new(odetlap::SampleType::I16),
    }
}

#[cfg(feature = "research")]
#[test]
fn lattice_flags_it_cannot_honour_are_refused() {
    let dir = Dir::new();
    let raster = synthetic_i16(40, 50);
    let input = dir.write_raster("t.tif", &raster);
    let out = dir.path("t.odtl");
    for (extra, needle) in [
        (&["--lattice", "4"][..], "odd"),
        (&["--lattice", "4.5"], "odd"),
        (&["--tiles", "16,4"], "margin must be 0"),
        (&["--rel-rms", "0.5"], "not on a relative RMS"),
        (&["--iters", "3"], "not on a relative RMS or iterations"),
        (
            &["--points", "300", "--lattice", "5"],
            "point count and a lattice spacing",
        ),
        (&["--max-rms", "5", "--bytes", "900"], "give one of them"),
        (
            &["--max-error", "5", "--init", "tin"],
            "--init set the paper's loop",
        ),
        (
            &["--per-iter", "5", "--scheme", "2"],
            "--per-iter, --scheme set",
        ),
        (&["--value-step", "0"], "value step"),
    ] {
        let mut a = args!["compress", &input, "-o", &out, "--method", "lattice"];
        a.extend(extra.iter().map(std::ffi::OsString::from));
        fails(a, &[needle]);
    }
}

#[cfg(feature = "research")]
#[test]
fn an_rms_target_takes_the_lattice_method_unless_the_paper_is_asked_for() {
    let dir = Dir::new();
    let raster = synthetic_i16(60, 70);
    let input = dir.write_raster("t.tif", &raster);
    let out = dir.path("t.odtl");
    let back_path = dir.path("back.tif");
    for (flags, method) in [
        (&["--max-rms", "4"][..], "lattice"),
        (&["--max-rms", "4", "--method", "paper"], "paper"),
        (&["--max-rms", "4", "--init", "tin"], "paper"),
    ] {
        let mut a = args!["compress", &input, "-o", &out, "-q", "--force"];
        a.extend(flags.iter().map(std::ffi::OsString::from));
        ok(a);
        let info: serde_json::Value =
            serde_json::from_str(&ok(args!["info", &out, "--json"])).unwrap();
        assert_eq!(info["method"], method, "{flags:?}");
        assert_eq!(
            info["format_version"] == "1.0",
            method == "lattice",
            "{flags:?}"
        );
        ok(args!["decompress", &out, "-o", &back_path, "--force"]);
        let back = read_raster(&back_path);
        let (rms, _, _) = errors(&raster, &back);
        assert!(rms <= 4.0, "{flags:?}: RMS {rms}");
    }
    // A point count with the lattice method: at most that many nodes.
    ok(args![
        "compress", &input, "-o", &out, "-q", "--force", "--method", "lattice", "--points", "100"
    ]);
    let info: serde_json::Value = serde_json::from_str(&ok(args!["info", &out, "--json"])).unwrap();
    // 60 x 70 cells every 7: 9 x 10 nodes (every 5: 12 x 14, over 100).
    assert_eq!(info["points"], 90);
}

/// The metadata (`info --json`) of the file `compress INPUT -o OUT` writes with `flags`.
fn metadata_after(
    input: &std::path::Path,
    out: &std::path::Path,
    flags: &[&str],
) -> serde_json::Value {
    let mut a = args!["compress", input, "-o", out, "-q", "--force"];
    a.extend(flags.iter().map(std::ffi::OsString::from));
    ok(a);
    let info: serde_json::Value = serde_json::from_str(&ok(args!["info", out, "--json"])).unwrap();
    info["metadata"].clone()
}

/// `--tag KEY=VALUE` goes into the file's metadata and `info --json` shows it, under a
/// bound and under a byte budget (within the budget); a tag without a key is refused in
/// one line.
#[test]
fn tags_are_kept_in_the_file() {
    let dir = Dir::new();
    let input = dir.write_raster("in.tif", &synthetic_i16(40, 50));
    let out = dir.path("t.odtl");
    for extra in [vec![], vec!["--bytes", "700"]] {
        let mut flags = vec!["--tag", "source=test", "--tag", "note=a = b"];
        flags.extend(&extra);
        let m = metadata_after(&input, &out, &flags);
        assert_eq!(
            m["tags"],
            serde_json::json!([["source", "test"], ["note", "a = b"]]),
            "{extra:?}"
        );
        if !extra.is_empty() {
            assert!(std::fs::metadata(&out).unwrap().len() <= 700);
        }
    }
    fails(
        args!["compress", &input, "-o", dir.path("u.odtl"), "--tag", "=x"],
        &["KEY=VALUE"],
    );
    fails(
        args![
            "compress",
            &input,
            "-o",
            dir.path("v.odtl"),
            "--tag",
            "a=1",
            "--tag",
            "a=2"
        ],
        &["given twice"],
    );
}

/// `--effort` reaches the file (`info` shows the level, as text and JSON), every level
/// meets the bound, and a level out of 1-9 is refused in one line.
#[test]
fn effort_levels_are_recorded_and_checked() {
    let dir = Dir::new();
    let input = dir.write_raster("in.tif", &synthetic_i16(60, 70));
    let out = dir.path("e.odtl");
    let compressed = |extra: &[&str]| {
        let mut flags = vec!["--max-error", "2"];
        flags.extend(extra);
        metadata_after(&input, &out, &flags)
    };
    for level in ["1", "3", "9"] {
        let m = compressed(&["--effort", level]);
        assert_eq!(m["effort"], level.parse::<u64>().unwrap());
        assert!(m["max_error"].as_f64().unwrap() <= 2.0);
        assert!(ok(args!["info", &out]).contains(&format!("effort      {level} (of 1-9)")));
    }
    // The default level when none is given.
    assert_eq!(
        compressed(&[])["effort"],
        u64::from(odetlap::CompressConfig::DEFAULT_EFFORT)
    );
    for bad in ["0", "10", "fast"] {
        fails(
            args![
                "compress",
                &input,
                "-o",
                dir.path("x.odtl"),
                "--effort",
                bad
            ],
            &["--effort"],
        );
    }
}
