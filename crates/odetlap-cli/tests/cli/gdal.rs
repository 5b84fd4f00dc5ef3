//! The GDAL driver (`scripts/gdal-plugin.sh` builds it; `scripts/test.sh` builds it
//! before the tests where GDAL is installed): GDAL's own tools open `.odtl` files as the
//! CLI decodes them and write the files the CLI writes. Skipped, with a message, where
//! GDAL or the plugin is missing.

use crate::util::{data_dir, ok, read_raster, Dir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The folder holding `gdal_ODTL.so`, when it and GDAL's tools are there.
fn plugins(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("ODETLAP_GDAL_PLUGINS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/gdal-plugins"));
    let tools = Command::new("gdalinfo")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if tools && dir.join("gdal_ODTL.so").is_file() {
        return Some(dir);
    }
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test}: needs GDAL's tools and the plugin (apt-get install libgdal-dev gdal-bin python3-gdal; bash scripts/gdal-plugin.sh)"
    );
    None
}

/// Runs a GDAL tool with the plugin on its driver path.
fn gdal(plugins: &Path, tool: &str, args: &[&std::ffi::OsStr]) -> Output {
    Command::new(tool)
        .args(args)
        .env("GDAL_DRIVER_PATH", plugins)
        .env("GDAL_PAM_ENABLED", "NO")
        .output()
        .unwrap_or_else(|e| panic!("run {tool}: {e}"))
}

#[track_caller]
fn gdal_ok(plugins: &Path, tool: &str, args: &[&std::ffi::OsStr]) -> String {
    let out = gdal(plugins, tool, args);
    assert!(
        out.status.success(),
        "{tool} {args:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

macro_rules! os {
    ($($a:expr),* $(,)?) => { &[$(AsRef::<std::ffi::OsStr>::as_ref(&$a)),*] };
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).expect("gdalinfo -json")
}

/// Cells of two rasters equal, voids where voids are.
#[track_caller]
fn assert_same_cells(a: &Path, b: &Path) {
    let (a, b) = (read_raster(a), read_raster(b));
    assert_eq!(
        (a.grid.rows(), a.grid.cols()),
        (b.grid.rows(), b.grid.cols())
    );
    assert_eq!(a.meta.sample_type, b.meta.sample_type);
    let differ = a
        .grid
        .values()
        .iter()
        .zip(b.grid.values())
        .filter(|(x, y)| !(x == y || x.is_nan() && y.is_nan()))
        .count();
    assert_eq!(differ, 0, "cells differ");
}

#[test]
fn gdal_lists_the_driver_and_its_creation_options() {
    let Some(p) = plugins("gdal_lists_the_driver_and_its_creation_options") else {
        return;
    };
    let formats = gdal_ok(&p, "gdalinfo", os!["--formats"]);
    assert!(
        formats
            .lines()
            .any(|l| l.trim_start().starts_with("ODTL -raster- (rwv)")),
        "{formats}"
    );
    let details = gdal_ok(&p, "gdalinfo", os!["--format", "ODTL"]);
    for option in [
        "MAX_ERROR",
        "MAX_RMS",
        "BYTES",
        "METHOD",
        "EFFORT",
        "THREADS",
    ] {
        assert!(details.contains(&format!("name=\"{option}\"")), "{details}");
    }
}

/// Corpus DEMs: GDAL writes the bytes the CLI writes, reports what the source GeoTIFF
/// reports, and decodes (whole, in windows, warped, shaded) what the CLI decodes.
#[test]
fn corpus_dems_through_gdal() {
    let Some(p) = plugins("corpus_dems_through_gdal") else {
        return;
    };
    let Some(data) = data_dir("corpus_dems_through_gdal") else {
        return;
    };
    let dir = Dir::new();
    // int16 with voids (one tile), float32 (one tile), int16 in 6 tiles.
    for (name, srcwin) in [
        ("voids/N22W160.tif", ["100", "200", "300", "256"]),
        ("float/lidar_dem_1m.tif", ["7", "9", "256", "256"]),
        (
            "large/gebco2023_kyrgyz_west.tif",
            ["600", "900", "256", "256"],
        ),
    ] {
        let src = data.join(name);
        let (by_gdal, by_cli) = (dir.path("gdal.odtl"), dir.path("cli.odtl"));
        // The default level, and EFFORT as `--effort` (on the first DEM).
        let levels: &[&str] = if name.starts_with("voids") {
            &["3", "1"]
        } else {
            &["3"]
        };
        for level in levels {
            let effort = format!("EFFORT={level}");
            gdal_ok(
                &p,
                "gdal_translate",
                os![
                    "-q",
                    "-of",
                    "ODTL",
                    "-co",
                    "MAX_ERROR=20",
                    "-co",
                    effort,
                    src,
                    by_gdal
                ],
            );
            ok(args![
                "compress",
                src,
                "-o",
                by_cli,
                "--max-error",
                "20",
                "--effort",
                level,
                "-q",
                "--force"
            ]);
            assert!(
                std::fs::read(&by_gdal).unwrap() == std::fs::read(&by_cli).unwrap(),
                "{name}: other bytes at EFFORT={level}"
            );
        }

        let (a, b) = (
            json(&gdal_ok(&p, "gdalinfo", os!["-json", src])),
            json(&gdal_ok(&p, "gdalinfo", os!["-json", by_cli])),
        );
        for key in ["size", "geoTransform", "coordinateSystem"] {
            assert_eq!(a[key], b[key], "{name}: {key}");
        }
        assert_eq!(a["bands"][0]["type"], b["bands"][0]["type"], "{name}");
        assert_eq!(
            a["bands"][0]["noDataValue"], b["bands"][0]["noDataValue"],
            "{name}"
        );
        let meta = &b["metadata"][""];
        assert_eq!(
            (meta["METHOD"].as_str(), meta["MAX_ERROR_ASKED"].as_str()),
            (Some("lattice"), Some("20"))
        );
        assert!(meta["MAX_ERROR"].as_str().unwrap().parse::<f64>().unwrap() <= 20.0);

        let (t, d) = (dir.path("gdal.tif"), dir.path("cli.tif"));
        gdal_ok(&p, "gdal_translate", os!["-q", by_cli, t]);
        ok(args!["decompress", by_cli, "-o", d, "-q", "--force"]);
        assert_same_cells(&t, &d);
        // A window: the same crop of the whole decode.
        let (w, wd) = (dir.path("win.tif"), dir.path("win_cli.tif"));
        let mut a = vec!["-q", "-srcwin"];
        a.extend(srcwin);
        let mut args: Vec<&std::ffi::OsStr> = a.iter().map(|s| s.as_ref()).collect();
        args.extend([by_cli.as_os_str(), w.as_os_str()]);
        gdal_ok(&p, "gdal_translate", &args);
        let mut a = vec!["-q", "-srcwin"];
        a.extend(srcwin);
        let mut args: Vec<&std::ffi::OsStr> = a.iter().map(|s| s.as_ref()).collect();
        args.extend([d.as_os_str(), wd.as_os_str()]);
        gdal_ok(&p, "gdal_translate", &args);
        assert_same_cells(&w, &wd);

        gdal_ok(
            &p,
            "gdalwarp",
            os![
                "-q",
                "-overwrite",
                "-t_srs",
                "EPSG:3857",
                by_cli,
                dir.path("warped.tif")
            ],
        );
        gdal_ok(
            &p,
            "gdaldem",
            os!["hillshade", "-q", by_cli, dir.path("shade.tif")],
        );
    }
    // A tiled file's block is its tile; its overviews halve it down to 256 cells.
    let info = json(&gdal_ok(&p, "gdalinfo", os!["-json", dir.path("cli.odtl")]));
    assert_eq!(info["bands"][0]["block"], serde_json::json!([733, 1007]));
    let sizes: Vec<_> = info["bands"][0]["overviews"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["size"].clone())
        .collect();
    assert_eq!(
        sizes,
        [[1100, 1007], [550, 504], [275, 252], [138, 126]].map(|s| serde_json::json!(s))
    );
    // A map a tenth of the size reads the overview; its cells stay near the grid's.
    let small = dir.path("small.tif");
    gdal_ok(
        &p,
        "gdal_translate",
        os!["-q", "-outsize", "10%", "10%", dir.path("cli.odtl"), small],
    );
    let (small, whole) = (read_raster(&small), read_raster(&dir.path("cli.tif")));
    assert_eq!((small.grid.rows(), small.grid.cols()), (201, 219));
    let (lo, hi) = whole.grid.range().unwrap();
    let (slo, shi) = small.grid.range().unwrap();
    assert!(
        slo >= lo - 300.0 && shi <= hi + 300.0,
        "{slo}..{shi} against {lo}..{hi}"
    );
}

/// `osgeo.gdal` (Debian's python3-gdal) reads a file as the CLI decodes it.
#[test]
fn python_gdal_reads_as_array() {
    let Some(p) = plugins("python_gdal_reads_as_array") else {
        return;
    };
    let python = "/usr/bin/python3";
    let has = Command::new(python)
        .args(["-c", "import numpy\nfrom osgeo import gdal"])
        .output();
    if !has.is_ok_and(|o| o.status.success()) {
        eprintln!("SKIPPED python_gdal_reads_as_array: no osgeo.gdal with numpy for {python}");
        return;
    }
    let dir = Dir::new();
    let grid = odetlap::synthetic::fractal_terrain(300, 1100, 300.0, 5);
    let raster = odetlap_raster::Raster {
        grid: odetlap::represent(&grid, odetlap::SampleType::I16),
        meta: odetlap::RasterMeta::new(odetlap::SampleType::I16),
    };
    let src = dir.write_raster("src.tif", &raster);
    let file = dir.path("x.odtl");
    ok(args!["compress", src, "-o", file, "--max-error", "2", "-q"]);
    let decoded = dir.path("x.tif");
    ok(args!["decompress", file, "-o", decoded, "-q"]);
    let script = "import sys, numpy\nfrom osgeo import gdal\ngdal.UseExceptions()\n\
        a = gdal.Open(sys.argv[1]).ReadAsArray()\nb = gdal.Open(sys.argv[2]).ReadAsArray()\n\
        w = gdal.Open(sys.argv[1]).ReadAsArray(1000, 100, 100, 150)\n\
        assert a.dtype == numpy.int16 and a.shape == (300, 1100)\n\
        assert numpy.array_equal(a, b) and numpy.array_equal(w, b[100:250, 1000:1100])\nprint('same')";
    let out = Command::new(python)
        .args([
            std::ffi::OsStr::new("-c"),
            script.as_ref(),
            file.as_os_str(),
            decoded.as_os_str(),
        ])
        .env("GDAL_DRIVER_PATH", &p)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "same");
}

/// Damaged files through `gdalinfo -stats` and `gdal_translate`: a GDAL error each time
/// (or a file that still reads), never a crash of the host.
#[test]
fn damaged_files_are_gdal_errors_not_crashes() {
    let Some(p) = plugins("damaged_files_are_gdal_errors_not_crashes") else {
        return;
    };
    let dir = Dir::new();
    let mut grid = odetlap::synthetic::fractal_terrain(90, 1100, 200.0, 8);
    for v in &mut grid.values_mut()[5000..5400] {
        *v = f64::NAN;
    }
    let raster = odetlap_raster::Raster {
        grid: odetlap::represent(&grid, odetlap::SampleType::I16),
        meta: odetlap::RasterMeta {
            nodata: Some(-32768.0),
            ..odetlap::RasterMeta::new(odetlap::SampleType::I16)
        },
    };
    let src = dir.write_raster("src.tif", &raster);
    let file = dir.path("x.odtl");
    ok(args!["compress", src, "-o", file, "--max-error", "3", "-q"]);
    let bytes = std::fs::read(&file).unwrap();
    let mut x: u64 = 99;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 33) as usize
    };
    let (mut refused, mut read) = (0, 0);
    let bad = dir.path("bad.odtl");
    // ODETLAP_GDAL_DAMAGE files (default 40; the measurement ran 1,000).
    let count: usize = std::env::var("ODETLAP_GDAL_DAMAGE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    for k in 0..count {
        let mut d = bytes.clone();
        match k % 4 {
            0 => d.truncate(next() % d.len()),
            _ => {
                for _ in 0..1 + next() % 3 {
                    let i = next() % d.len();
                    d[i] = next() as u8;
                }
                if k % 4 != 1 {
                    // The checksum repaired, so the damage reaches the sections.
                    let n = d.len();
                    let crc = crc32fast::hash(&d[..n - 4]);
                    d[n - 4..].copy_from_slice(&crc.to_le_bytes());
                }
            }
        }
        std::fs::write(&bad, &d).unwrap();
        let out_tif = dir.path("out.tif");
        let runs: [(&str, &[&std::ffi::OsStr]); 2] = [
            ("gdalinfo", os!["-stats", bad]),
            ("gdal_translate", os!["-q", bad, out_tif]),
        ];
        for (tool, args) in runs {
            let out = gdal(&p, tool, args);
            // A signal (a crash) leaves no exit code.
            let code = out
                .status
                .code()
                .unwrap_or_else(|| panic!("{tool} crashed on damage {k}"));
            if code == 0 {
                read += 1;
            } else {
                refused += 1;
                let err = String::from_utf8_lossy(&out.stderr);
                assert!(
                    err.contains("ERROR"),
                    "{tool} failed without a GDAL error: {err}"
                );
            }
        }
    }
    assert!(refused > 0, "{refused} refused, {read} read");
}

/// QGIS (Debian's python3-qgis, headless) renders an `.odtl` layer as it renders the
/// GeoTIFF the file decodes to (`gdal/qgis_render.py`).
#[test]
fn qgis_renders_an_odtl_layer_like_its_geotiff() {
    let Some(p) = plugins("qgis_renders_an_odtl_layer_like_its_geotiff") else {
        return;
    };
    let python = "/usr/bin/python3";
    let has = Command::new(python)
        .args(["-c", "import qgis.core"])
        .output();
    if !has.is_ok_and(|o| o.status.success()) {
        eprintln!("SKIPPED qgis_renders_an_odtl_layer_like_its_geotiff: no python3-qgis for {python} (apt-get install python3-qgis)");
        return;
    }
    let dir = Dir::new();
    let mut grid = odetlap::represent(
        &odetlap::synthetic::fractal_terrain(1100, 500, 900.0, 12),
        odetlap::SampleType::I16,
    );
    for v in &mut grid.values_mut()[200_000..203_000] {
        *v = f64::NAN;
    }
    let gt = odetlap_raster::GeoTransform {
        x0: 500_000.0,
        dx: 30.0,
        rx: 0.0,
        y0: 4_200_000.0,
        ry: 0.0,
        dy: -30.0,
    };
    let raster = odetlap_raster::Raster {
        grid,
        meta: odetlap::RasterMeta {
            nodata: Some(-32768.0),
            georef: gt.to_plain_tags(),
            ..odetlap::RasterMeta::new(odetlap::SampleType::I16)
        },
    };
    let src = dir.write_raster("src.tif", &raster);
    let (file, decoded) = (dir.path("x.odtl"), dir.path("x.tif"));
    ok(args!["compress", src, "-o", file, "--max-error", "4", "-q"]);
    ok(args!["decompress", file, "-o", decoded, "-q"]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../gdal/qgis_render.py");
    let render = |mode: &str| {
        let out = Command::new(python)
            .arg(&script)
            .args([
                file.as_os_str(),
                decoded.as_os_str(),
                dir.path("").as_os_str(),
                mode.as_ref(),
            ])
            .env("GDAL_DRIVER_PATH", &p)
            .env("QT_QPA_PLATFORM", "offscreen")
            .env("GDAL_PAM_ENABLED", "NO")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let line = stdout
            .lines()
            .rev()
            .find(|l| l.starts_with('{'))
            .expect("a JSON line");
        let r = json(line);
        assert_eq!(
            (r["odtl_valid"].as_bool(), r["tif_valid"].as_bool()),
            (Some(true), Some(true)),
            "{r}"
        );
        assert_eq!(r["odtl_driver"], "ODTL");
        r
    };
    // A pixel or more a cell: drawn from the full grid, the same image.
    let zoom = render("zoom");
    assert!(zoom["pixels_painted"].as_u64().unwrap() > 300_000, "{zoom}");
    assert_eq!(
        (zoom["max_diff"].as_u64(), zoom["pixels_differing"].as_u64()),
        (Some(0), Some(0)),
        "{zoom}"
    );
    // The whole grid (500 x 1100 cells in 273 x 600 pixels, less its voids): drawn from
    // the .odtl file's overview against the GeoTIFF's cells (measured: grey levels of
    // 3.5 m, at most 8 apart, 0.47 on average).
    let whole = render("whole");
    assert!(
        whole["pixels_painted"].as_u64().unwrap() > 150_000,
        "{whole}"
    );
    assert!(
        whole["max_diff"].as_u64().unwrap() <= 16 && whole["mean_diff"].as_f64().unwrap() < 1.0,
        "{whole}"
    );
}
