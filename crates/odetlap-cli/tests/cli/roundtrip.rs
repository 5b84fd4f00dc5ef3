//! compress → decompress → eval on synthetic rasters written by the test: the numbers
//! printed agree with each other and with errors recomputed here.

use crate::util::*;
use odetlap::meta::tags;
use odetlap::{GeoTag, Grid, RasterMeta, SampleType, TagValue};
use odetlap_raster::Raster;

fn synthetic(rows: usize, cols: usize, voids: bool) -> Raster {
    let mut grid = odetlap::synthetic::fractal_terrain(rows, cols, 600.0, 11);
    if voids {
        for i in 0..grid.len() {
            let (r, c) = (i / cols, i % cols);
            if (r as i64 - 20).pow(2) + (c as i64 - 30).pow(2) < 50 {
                grid.values_mut()[i] = f64::NAN;
            }
        }
    }
    let georef = vec![
        GeoTag {
            code: tags::MODEL_PIXEL_SCALE,
            value: TagValue::Doubles(vec![30.0, 30.0, 0.0]),
        },
        GeoTag {
            code: tags::MODEL_TIEPOINT,
            value: TagValue::Doubles(vec![0.0, 0.0, 0.0, 397_313.5, 3_803_417.5, 0.0]),
        },
        GeoTag {
            code: tags::GEO_KEY_DIRECTORY,
            value: TagValue::Shorts(vec![
                1, 1, 0, 3, 1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, 32611,
            ]),
        },
    ];
    Raster {
        grid,
        meta: RasterMeta {
            sample_type: SampleType::I16,
            nodata: voids.then_some(-32768.0),
            georef,
        },
    }
}

#[cfg(feature = "research")]
#[test]
fn printed_figures_agree_with_the_decoded_file() {
    let dir = Dir::new();
    let original = synthetic(60, 80, true);
    let input = dir.write_raster("in.tif", &original);
    let odtl = dir.path("in.odtl");
    let out = ok(args!["compress", input, "-o", odtl, "--points", "400",]);
    assert_eq!(field(&out, "points", "points"), "400");
    let bytes = std::fs::metadata(&odtl).unwrap().len();
    assert_eq!(field(&out, "bytes", "bytes"), bytes.to_string());
    let printed_rms = field(&out, "error", "RMS");

    let decoded = dir.path("out.tif");
    ok(args!["decompress", odtl, "-o", decoded]);
    let back = read_raster(&decoded);
    assert_eq!(
        back.meta, original.meta,
        "type, nodata and georeferencing come back"
    );
    assert_eq!(
        back.grid.void_mask(),
        original.grid.void_mask(),
        "voids in the same cells"
    );

    let (rms, mean, max) = errors(&original, &back);
    assert_eq!(format!("{rms:.4}"), printed_rms);
    assert_eq!(format!("{mean:.4}"), field(&out, "error", "mean"));
    assert_eq!(format!("{max:.4}"), field(&out, "error", "max"));

    let eval = ok(args!["eval", input, decoded]);
    assert_eq!(field(&eval, "RMS", "RMS"), printed_rms);
    let json: serde_json::Value =
        serde_json::from_str(&ok(args!["eval", input, decoded, "--json"])).unwrap();
    assert!((json["rms"].as_f64().unwrap() - rms).abs() < 1e-9);
    assert_eq!(
        json["valid_cells"].as_u64().unwrap() as usize,
        original.grid.valid_count()
    );
    assert_eq!(json["voids_lost"].as_u64(), Some(0));

    let info: serde_json::Value = serde_json::from_str(&ok(args!["info", odtl, "--json"])).unwrap();
    assert_eq!(info["points"].as_u64(), Some(400));
    assert_eq!(info["rows"].as_u64(), Some(60));
    assert_eq!(info["total_bytes"].as_u64(), Some(bytes));
    assert_eq!(info["sample_type"], "int16");
    assert_eq!(info["nodata"].as_f64(), Some(-32768.0));
    assert!(info["section_bytes"]["MASK"].as_u64().unwrap() > 0);
}

#[cfg(feature = "research")]
#[test]
fn ascii_output_and_type_override() {
    let dir = Dir::new();
    let original = synthetic(30, 40, false);
    let input = dir.write_raster("in.tif", &original);
    let odtl = dir.path("a.odtl");
    ok(args![
        "compress", input, "-o", odtl, "--points", "200", "-q"
    ]);
    let asc = dir.path("a.asc");
    ok(args!["decompress", odtl, "-o", asc]);
    let a = read_raster(&asc);
    assert_eq!((a.grid.rows(), a.grid.cols()), (30, 40));
    let f = dir.path("f.tif");
    ok(args!["decompress", odtl, "-o", f, "--type", "float32"]);
    let fr = read_raster(&f);
    assert_eq!(fr.meta.sample_type, SampleType::F32);
    assert!(
        fr.grid.values().iter().any(|v| v.fract() != 0.0),
        "float output keeps fractions"
    );
    // The ASCII grid holds the int16 values exactly.
    let t = read_raster(&{
        let p = dir.path("i.tif");
        ok(args!["decompress", odtl, "-o", p]);
        p
    });
    assert_eq!(a.grid.values(), t.grid.values());
}

#[cfg(feature = "research")]
#[test]
fn iters_zero_and_reproducible_output() {
    let dir = Dir::new();
    let input = dir.write_raster("in.tif", &synthetic(30, 30, false));
    let a = dir.path("a.odtl");
    let b = dir.path("b.odtl");
    for p in [&a, &b] {
        let out = ok(args!["compress", input, "-o", p, "--iters", "0"]);
        assert_eq!(field(&out, "points", "points"), "100");
    }
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "same input, same bytes"
    );
}

#[cfg(feature = "research")]
#[test]
fn demo_prints_the_error_table() {
    let out = ok(args!["demo", "--size", "48", "--points", "150", "-q"]);
    assert!(
        out.contains("compress") && out.contains("decompress"),
        "{out}"
    );
    // The decoded RMS equals the one compress reported.
    let rms: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("error"))
        .map(|l| l.split_whitespace().nth(2).unwrap())
        .collect();
    assert_eq!(rms.len(), 2, "{out}");
    assert_eq!(rms[0], rms[1]);
    assert!(out.contains("points 150"), "{out}");
}

#[cfg(feature = "research")]
#[test]
fn float_rasters_round_trip() {
    let dir = Dir::new();
    let grid = Grid::from_fn(40, 40, |r, c| {
        380.0 + (r as f64 * 0.21).sin() * 3.0 + c as f64 * 0.05
    });
    let original = Raster {
        grid,
        meta: RasterMeta::new(SampleType::F32),
    };
    let input = dir.write_raster("f.tif", &original);
    let odtl = dir.path("f.odtl");
    let out = ok(args!["compress", input, "-o", odtl, "--points", "300"]);
    let decoded = dir.path("g.tif");
    ok(args!["decompress", odtl, "-o", decoded]);
    let back = read_raster(&decoded);
    assert_eq!(back.meta.sample_type, SampleType::F32);
    let (rms, _, _) = errors(&original, &back);
    assert_eq!(format!("{rms:.4}"), field(&out, "error", "RMS"));
    assert!(rms < 0.05, "{rms}");
}

#[cfg(feature = "research")]
#[test]
fn every_initial_selection_gives_the_asked_count() {
    let dir = Dir::new();
    let input = dir.write_raster("in.tif", &synthetic(40, 50, true));
    for init in ["random", "tin", "tin-bfs", "vix", "lsc", "grid"] {
        let out_path = dir.path(&format!("{init}.odtl"));
        let out = ok(args![
            "compress",
            input,
            "-o",
            out_path,
            "--init",
            init,
            "--initial",
            "120",
            "--iters",
            "0"
        ]);
        assert_eq!(field(&out, "points", "points"), "120", "--init {init}");
        let decoded = dir.path(&format!("{init}.tif"));
        ok(args!["decompress", out_path, "-o", decoded]);
        let back = read_raster(&decoded);
        assert_eq!(
            back.grid.void_mask(),
            synthetic(40, 50, true).grid.void_mask(),
            "--init {init}"
        );
    }
    fails(
        args![
            "compress",
            input,
            "-o",
            dir.path("x.odtl"),
            "--init",
            "lsc",
            "--lsc-slice",
            "-2"
        ],
        &["lsc slice must be"],
    );
}

#[test]
fn eval_reports_slope_error_and_draws_pictures() {
    let dir = Dir::new();
    let original = synthetic(50, 60, true);
    let input = dir.write_raster("in.tif", &original);
    let odtl = dir.path("in.odtl");
    ok(args!["compress", input, "-o", odtl, "--points", "200"]);
    let decoded = dir.path("out.tif");
    ok(args!["decompress", odtl, "-o", decoded]);
    let back = read_raster(&decoded);

    // Slope error against the core's, with the 30 m cells of the georeferencing.
    let json: serde_json::Value =
        serde_json::from_str(&ok(args!["eval", input, decoded, "--json"])).unwrap();
    let sp = odetlap::terrain::Spacing::uniform(50, 30.0, 30.0);
    let want = odetlap::terrain::compare_slope(&original.grid, &back.grid, &sp);
    assert!(want.rms > 0.0);
    assert!((json["slope_rms_deg"].as_f64().unwrap() - want.rms).abs() < 1e-9);
    assert!((json["slope_max_abs_deg"].as_f64().unwrap() - want.max_abs).abs() < 1e-9);
    assert_eq!(json["cell_size_m"]["dy"].as_f64(), Some(30.0));
    // The spike count is the core's, and an original against itself has none.
    let spikes = odetlap::terrain::spikes(&original.grid, &back.grid);
    assert_eq!(json["spike_cells"].as_u64(), Some(spikes.cells as u64));
    assert_eq!(json["spike_threshold"].as_f64(), Some(spikes.threshold));
    let itself: serde_json::Value =
        serde_json::from_str(&ok(args!["eval", input, input, "--json"])).unwrap();
    assert_eq!(itself["spike_cells"].as_u64(), Some(0));
    assert!(itself["spike_threshold"].as_f64().unwrap() > 0.0);
    // Cells twice as far apart halve the gradients: a smaller slope error.
    let wide: serde_json::Value = serde_json::from_str(&ok(args![
        "eval",
        input,
        decoded,
        "--json",
        "--cell-size",
        "60"
    ]))
    .unwrap();
    assert!(wide["slope_rms_deg"].as_f64().unwrap() < want.rms);
    fails(
        args!["eval", input, decoded, "--cell-size", "-3"],
        &["--cell-size", "positive"],
    );

    let pics = dir.path("pics");
    ok(args!["eval", input, decoded, "--png", pics, "--odtl", odtl]);
    let mut names: Vec<String> = std::fs::read_dir(&pics)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "error.png",
            "original-hillshade.png",
            "points.png",
            "reconstructed-hillshade.png"
        ]
    );
    for n in &names {
        let (width, height, _) = read_png(&pics.join(n));
        // 50x60 cells drawn 6 pixels a cell, plus title band and margins.
        assert!(width >= 360 && height >= 300, "{n}");
    }
    // Pictures are not overwritten without --force.
    fails(
        args!["eval", input, decoded, "--png", pics],
        &["already exists"],
    );
    ok(args!["eval", input, decoded, "--png", pics, "--force"]);

    // Without georeferencing there is no slope, and the output says why.
    let bare = Raster {
        grid: original.grid.clone(),
        meta: RasterMeta {
            georef: Vec::new(),
            ..original.meta.clone()
        },
    };
    let bare_in = dir.write_raster("bare.tif", &bare);
    let text = ok(args!["eval", bare_in, bare_in]);
    assert!(text.contains("slope      not measured"), "{text}");
}

#[cfg(feature = "research")]
#[test]
fn windowed_loop_solves_from_the_command_line() {
    let dir = Dir::new();
    let original = synthetic(60, 70, false);
    let input = dir.write_raster("in.tif", &original);
    let odtl = dir.path("w.odtl");
    let out = ok(args![
        "compress",
        input,
        "-o",
        odtl,
        "--points",
        "300",
        "--solves",
        "windowed",
        "--window",
        "15",
        "--exact-every",
        "4"
    ]);
    let decoded = dir.path("w.tif");
    ok(args!["decompress", odtl, "-o", decoded]);
    let eval = ok(args!["eval", input, decoded]);
    assert_eq!(field(&eval, "RMS", "RMS"), field(&out, "error", "RMS"));
    fails(
        args![
            "compress",
            input,
            "-o",
            dir.path("x.odtl"),
            "--solves",
            "windowed",
            "--window",
            "3"
        ],
        &["window >= 5"],
    );
}

#[cfg(feature = "research")]
#[test]
fn tiled_files_decode_by_window_with_shifted_georeferencing_and_any_threads() {
    let dir = Dir::new();
    let original = synthetic(90, 110, true);
    let input = dir.write_raster("in.tif", &original);
    let (a, b) = (dir.path("one.odtl"), dir.path("two.odtl"));
    let tiles = ["--tiles", "40,8", "--points", "500", "-q"];
    ok(args!["compress", input, "-o", a, "--threads", "1"]
        .into_iter()
        .chain(args![tiles[0], tiles[1], tiles[2], tiles[3], tiles[4]])
        .collect());
    ok(args!["compress", input, "-o", b, "--threads", "2"]
        .into_iter()
        .chain(args![tiles[0], tiles[1], tiles[2], tiles[3], tiles[4]])
        .collect());
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let info: serde_json::Value = serde_json::from_str(&ok(args!["info", a, "--json"])).unwrap();
    assert_eq!(info["method"], "paper");
    assert!(info["format_version"]
        .as_str()
        .is_some_and(|v| v.starts_with("research container 4")));
    assert_eq!(info["tiles"]["count"].as_u64(), Some(9));

    let full = dir.path("full.tif");
    ok(args!["decompress", a, "-o", full]);
    let win = dir.path("win.tif");
    ok(args![
        "decompress",
        a,
        "-o",
        win,
        "--window",
        "30,45,20,50",
        "--threads",
        "2"
    ]);
    let (f, w) = (read_raster(&full), read_raster(&win));
    assert_eq!((w.grid.rows(), w.grid.cols()), (20, 50));
    for r in 0..20 {
        for c in 0..50 {
            let (x, y) = (w.grid.get(r, c), f.grid.get(30 + r, 45 + c));
            assert!(x == y || (x.is_nan() && y.is_nan()), "{r},{c}: {x} vs {y}");
        }
    }
    // The window's top-left cell sits where cell (30, 45) of the whole grid does.
    let gf = odetlap_raster::GeoTransform::from_meta(&f.meta).unwrap();
    let gw = odetlap_raster::GeoTransform::from_meta(&w.meta).unwrap();
    assert_eq!(gw.x0, gf.x0 + 45.0 * gf.dx);
    assert_eq!(gw.y0, gf.y0 + 30.0 * gf.dy);
    fails(
        args![
            "decompress",
            a,
            "-o",
            dir.path("x.tif"),
            "--window",
            "80,0,20,10"
        ],
        &["window"],
    );
    fails(
        args!["compress", input, "-o", dir.path("y.odtl"), "--tiles", "8"],
        &["tiles need size >= 16"],
    );
}

/// `decompress --cog` writes the cells, voids and georeferencing of the plain GeoTIFF in
/// a tiled file with overviews; it refuses an output that is not a GeoTIFF.
#[test]
fn decompress_writes_a_cloud_optimized_geotiff() {
    let dir = Dir::new();
    let original = synthetic(300, 270, true);
    let input = dir.write_raster("in.tif", &original);
    let odtl = dir.path("in.odtl");
    ok(args![
        "compress",
        input,
        "-o",
        odtl,
        "--max-error",
        "3",
        "-q"
    ]);
    let (plain, cog) = (dir.path("plain.tif"), dir.path("cog.tif"));
    ok(args!["decompress", odtl, "-o", plain, "-q"]);
    let out = ok(args!["decompress", odtl, "-o", cog, "--cog"]);
    assert!(out.contains("Cloud-Optimized GeoTIFF"), "{out}");
    let (a, b) = (read_raster(&plain), read_raster(&cog));
    assert_eq!(a.meta, b.meta);
    assert_eq!(a.grid.void_mask(), b.grid.void_mask());
    assert!(a
        .grid
        .values()
        .iter()
        .zip(b.grid.values())
        .all(|(x, y)| x == y || (x.is_nan() && y.is_nan())));
    let bytes = std::fs::read(&cog).unwrap();
    assert!(bytes[8..].starts_with(b"GDAL_STRUCTURAL_METADATA_SIZE="));
    // 300x270 has one overview, 150x135.
    let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(&bytes)).unwrap();
    assert_eq!(dec.chunk_dimensions(), (256, 256));
    dec.next_image().unwrap();
    assert_eq!(dec.dimensions().unwrap(), (135, 150));
    assert!(!dec.more_images());
    fails(
        args!["decompress", odtl, "-o", dir.path("x.asc"), "--cog"],
        &["--cog", ".tif"],
    );
}

/// `-q` prints nothing at all; without it `compress` says what the lattice method did;
/// `decompress --max-cells` under the grid's cells refuses the file and names the flag
/// that raises the limit.
#[test]
fn quiet_runs_print_nothing_and_the_cell_limit_is_the_callers() {
    let dir = Dir::new();
    let input = dir.write_raster("in.tif", &synthetic(90, 80, false));
    let odtl = dir.path("in.odtl");
    let quiet = odetlap(args![
        "compress",
        input,
        "-o",
        odtl,
        "--max-error",
        "2",
        "-q"
    ]);
    assert!(quiet.status.success());
    assert_eq!((quiet.stdout.len(), quiet.stderr.len()), (0, 0));
    let out = ok(args![
        "compress",
        input,
        "-o",
        dir.path("again.odtl"),
        "--max-error",
        "2"
    ]);
    assert!(out.contains("method lattice: 1 lattice every"), "{out}");
    assert!(!out.contains("iterations"), "{out}");
    let tif = dir.path("out.tif");
    let quiet = odetlap(args!["decompress", odtl, "-o", tif, "-q"]);
    assert!(quiet.status.success());
    assert_eq!((quiet.stdout.len(), quiet.stderr.len()), (0, 0));
    fails(
        args![
            "decompress",
            odtl,
            "-o",
            dir.path("no.tif"),
            "--max-cells",
            "7199"
        ],
        &["90x80", "7200 cells", "--max-cells"],
    );
    ok(args![
        "decompress",
        odtl,
        "-o",
        dir.path("yes.tif"),
        "--max-cells",
        "7200"
    ]);
}

/// The same grid with no options gives the same bytes from the command line, the simple
/// API (`compress` with `Config::default()`) and the detailed one (`compress_with` with
/// `CompressConfig::default()`): the lattice method within 1% of the elevation range.
#[test]
fn no_options_give_the_same_file_everywhere() {
    let dir = Dir::new();
    let grid = Grid::from_fn(70, 90, |r, c| {
        300.0 + 40.0 * (r as f64 / 9.0).sin() * (c as f64 / 13.0).cos() + (r * c % 7) as f64 * 0.1
    });
    let raster = Raster {
        grid: grid.clone(),
        meta: RasterMeta::new(SampleType::F64),
    };
    let input = dir.write_raster("in.tif", &raster);
    let odtl = dir.path("in.odtl");
    ok(args!["compress", input, "-o", odtl, "-q"]);
    let cli = std::fs::read(&odtl).unwrap();
    let simple = odetlap::compress(&grid, &odetlap::Config::default()).unwrap();
    let detailed = odetlap::compress_with(
        &grid,
        &RasterMeta::new(SampleType::F64),
        &odetlap::CompressConfig::default(),
    )
    .unwrap()
    .bytes;
    assert_eq!(cli, simple);
    assert_eq!(simple, detailed);
    let info = odetlap::inspect(&cli).unwrap();
    assert_eq!(info.header.method, odetlap::StoredMethod::Lattice);
    let (lo, hi) = grid.range().unwrap();
    assert_eq!(info.metadata.max_error_asked, Some(0.01 * (hi - lo)));
}
