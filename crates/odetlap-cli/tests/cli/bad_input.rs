//! Bad input gets a one-line error naming the file and the problem, exit status 2, no
//! panic; failed runs leave no output or temporary file; inputs are never touched.

use crate::util::*;
use odetlap::{Grid, RasterMeta, SampleType};
use odetlap_raster::Raster;

fn small_dem(dir: &Dir) -> std::path::PathBuf {
    let grid = odetlap::synthetic::fractal_terrain(24, 24, 300.0, 5);
    dir.write_raster(
        "dem.tif",
        &Raster {
            grid,
            meta: RasterMeta::new(SampleType::I16),
        },
    )
}

fn small_odtl(dir: &Dir) -> std::path::PathBuf {
    let input = small_dem(dir);
    let out = dir.path("dem.odtl");
    ok(args![
        "compress",
        input,
        "-o",
        out,
        "--max-error",
        "2",
        "-q"
    ]);
    out
}

#[test]
fn missing_and_unknown_inputs() {
    let dir = Dir::new();
    let missing = dir.path("nothere.tif");
    fails(
        args!["compress", missing, "-o", dir.path("x.odtl")],
        &["nothere.tif", "reading"],
    );
    let png = dir.path("picture.png");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n....").unwrap();
    fails(
        args!["compress", png, "-o", dir.path("x.odtl")],
        &["picture.png", "unknown raster format"],
    );
    fails(
        args!["decompress", dir.path("none.odtl"), "-o", dir.path("x.tif")],
        &["none.odtl"],
    );
    assert_eq!(dir.files(), ["picture.png"], "nothing written");
}

/// A raw band is read with its `.hdr` (as `dem.hdr` or ENVI's `dem.bil.hdr`) and refused
/// without one; the formats read only are refused as outputs.
#[test]
fn raw_bands_need_their_header_and_read_only_formats_are_not_written() {
    let dir = Dir::new();
    let bil = dir.path("dem.bil");
    let cells: Vec<u8> = (0..40 * 30)
        .flat_map(|i| (500 + (i % 40) as i16 * 3 - (i / 40) as i16).to_le_bytes())
        .collect();
    std::fs::write(&bil, &cells).unwrap();
    fails(
        args!["compress", bil, "-o", dir.path("x.odtl")],
        &["dem.bil", ".hdr"],
    );
    let header = "NROWS 30\nNCOLS 40\nNBITS 16\nPIXELTYPE SIGNEDINT\nBYTEORDER I\n";
    std::fs::write(dir.path("dem.bil.hdr"), header).unwrap();
    let odtl = dir.path("x.odtl");
    ok(args!["compress", bil, "-o", odtl, "--max-error", "1", "-q"]);
    std::fs::remove_file(dir.path("dem.bil.hdr")).unwrap();
    std::fs::write(dir.path("dem.hdr"), header).unwrap();
    ok(args![
        "compress",
        bil,
        "-o",
        odtl,
        "--max-error",
        "1",
        "-q",
        "--force"
    ]);
    let back = dir.path("back.tif");
    ok(args!["decompress", odtl, "-o", back, "-q"]);
    let (rms, _, max) = errors(&read_raster(&bil), &read_raster(&back));
    assert!(max <= 1.0 && rms <= 1.0, "{rms} {max}");
    for out in ["x.dt1", "x.dem", "x.bil"] {
        fails(
            args!["decompress", odtl, "-o", dir.path(out)],
            &[out, "read, not written"],
        );
    }
}

#[test]
fn truncated_or_corrupt_tiff() {
    let dir = Dir::new();
    let good = std::fs::read(small_dem(&dir)).unwrap();
    let cut = dir.path("cut.tif");
    std::fs::write(&cut, &good[..good.len() / 2]).unwrap();
    fails(
        args!["compress", cut, "-o", dir.path("x.odtl")],
        &["cut.tif"],
    );
    let junk = dir.path("junk.tif");
    let mut bytes = good.clone();
    for b in bytes.iter_mut().skip(8).take(64) {
        *b = 0xff;
    }
    std::fs::write(&junk, &bytes).unwrap();
    fails(
        args!["compress", junk, "-o", dir.path("x.odtl")],
        &["junk.tif"],
    );
    assert!(!dir.path("x.odtl").exists());
}

#[test]
fn damaged_odtl_files() {
    let dir = Dir::new();
    let odtl = small_odtl(&dir);
    let good = std::fs::read(&odtl).unwrap();
    let out = dir.path("out.tif");

    let trunc = dir.path("trunc.odtl");
    std::fs::write(&trunc, &good[..good.len() - 7]).unwrap();
    fails(
        args!["decompress", trunc, "-o", out],
        &["trunc.odtl", "truncated"],
    );

    let flip = dir.path("flip.odtl");
    let mut b = good.clone();
    let mid = b.len() - 20;
    b[mid] ^= 0x10;
    std::fs::write(&flip, &b).unwrap();
    fails(
        args!["decompress", flip, "-o", out],
        &["flip.odtl", "checksum mismatch"],
    );

    let magic = dir.path("magic.odtl");
    std::fs::write(&magic, b"this is not an odetlap file at all, no").unwrap();
    fails(
        args!["decompress", magic, "-o", out],
        &["magic.odtl", "not an odetlap file"],
    );
    fails(args!["info", magic], &["magic.odtl", "not an odetlap file"]);

    let version = dir.path("version.odtl");
    let mut b = good.clone();
    b[8] = 13;
    std::fs::write(&version, &b).unwrap();
    fails(
        args!["decompress", version, "-o", out],
        &[
            "version.odtl",
            "unsupported odetlap format version 13.0",
            "reads 1.0",
        ],
    );
    assert!(!out.exists());

    // A grid over --max-cells is refused before it is decoded; at the limit it decodes.
    fails(
        args!["decompress", odtl, "-o", out, "--max-cells", "575"],
        &[
            "dem.odtl",
            "24x24 grid of 576 cells",
            "limit of 575 cells",
            "--max-cells",
        ],
    );
    assert!(!out.exists());
    ok(args![
        "decompress",
        odtl,
        "-o",
        out,
        "--max-cells",
        "576",
        "-q"
    ]);
    assert!(out.exists());
}

#[test]
fn impossible_grids() {
    let dir = Dir::new();
    let void = Raster {
        grid: Grid::from_fn(8, 8, |_, _| f64::NAN),
        meta: RasterMeta::new(SampleType::F32),
    };
    let v = dir.write_raster("void.tif", &void);
    fails(
        args!["compress", v, "-o", dir.path("v.odtl")],
        &["void.tif", "every cell is void"],
    );
    let thin = Raster {
        grid: Grid::from_fn(1, 9, |_, c| c as f64),
        meta: RasterMeta::new(SampleType::I16),
    };
    let t = dir.write_raster("thin.tif", &thin);
    fails(
        args!["compress", t, "-o", dir.path("t.odtl")],
        &["thin.tif", "at least 2x2"],
    );
    // The paper's loop cannot store more points than valid cells.
    #[cfg(feature = "research")]
    {
        let dem = small_dem(&dir);
        fails(
            args!["compress", dem, "-o", dir.path("p.odtl"), "--points", "577"],
            &["dem.tif", "exceeds the 576 valid cells"],
        );
    }
}

#[cfg(feature = "research")]
#[test]
fn negative_or_nan_options() {
    let dir = Dir::new();
    let dem = small_dem(&dir);
    let out = dir.path("o.odtl");
    for (flag, value, says) in [
        ("--r", "-1", "r must be"),
        ("--r", "NaN", "r must be"),
        ("--max-rms", "nan", "max_rms must be"),
        ("--max-rms", "-3", "max_rms must be"),
        ("--rel-rms", "-0.5", "rel_rms must be"),
        ("--z-step", "0", "z_step must be"),
        ("--per-iter", "0", "per_iteration must be"),
        ("--initial", "0", "initial_points must be"),
    ] {
        fails(args!["compress", dem, "-o", out, flag, value], &[says]);
    }
    // clap rejects what does not parse, with its usage message and status 2.
    let o = odetlap(args!["compress", dem, "-o", out, "--points", "-5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}

#[test]
fn outputs_are_never_clobbered_and_inputs_never_touched() {
    let dir = Dir::new();
    let dem = small_dem(&dir);
    let before = std::fs::read(&dem).unwrap();
    let out = dir.path("o.odtl");
    std::fs::write(&out, b"keep me").unwrap();
    fails(
        args!["compress", dem, "-o", out, "--points", "50"],
        &["o.odtl", "already exists", "--force"],
    );
    assert_eq!(std::fs::read(&out).unwrap(), b"keep me");
    ok(args![
        "compress", dem, "-o", out, "--points", "50", "--force", "-q"
    ]);
    assert_ne!(std::fs::read(&out).unwrap(), b"keep me");
    fails(
        args!["compress", dem, "-o", dem, "--force"],
        &["overwrite the input"],
    );
    let decoded = dir.path("d.tif");
    ok(args!["decompress", out, "-o", decoded]);
    fails(
        args!["decompress", out, "-o", decoded],
        &["d.tif", "already exists"],
    );
    fails(
        args!["decompress", out, "-o", dir.path("d.png")],
        &["d.png", "output format"],
    );
    fails(
        args!["decompress", out, "-o", dir.path("e.tif"), "--type", "int8"],
        &["--type"],
    );
    fails(
        args!["decompress", out, "-o", dir.path("e.hgt")],
        &["e.hgt", "1201x1201"],
    );
    assert_eq!(
        std::fs::read(&dem).unwrap(),
        before,
        "the input is untouched"
    );
    assert_eq!(
        dir.files(),
        ["d.tif", "dem.tif", "o.odtl"],
        "no temporary files left"
    );
}

/// Outputs are ordinary files: the umask decides their mode, not the temporary file's 0600.
#[cfg(unix)]
#[test]
fn outputs_get_ordinary_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = Dir::new();
    let dem = small_dem(&dir);
    let reference = dir.path("reference");
    std::fs::write(&reference, b"x").unwrap();
    let mode = |p: &std::path::Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    let out = dir.path("o.odtl");
    ok(args!["compress", dem, "-o", out, "--points", "40", "-q"]);
    assert_eq!(mode(&out), mode(&reference));
    let tif = dir.path("o.tif");
    ok(args!["decompress", out, "-o", tif]);
    assert_eq!(mode(&tif), mode(&reference));
}

#[cfg(feature = "research")]
/// A `compress` killed mid-run leaves no output; one killed while writing leaves only its
/// temporary, which the next run writing that output removes.
#[cfg(unix)]
#[test]
fn a_killed_compress_leaves_nothing_behind_after_the_next_run() {
    use std::time::{Duration, Instant};
    let dir = Dir::new();
    let grid = odetlap::synthetic::fractal_terrain(300, 300, 300.0, 9);
    let dem = dir.write_raster(
        "big.tif",
        &Raster {
            grid,
            meta: RasterMeta::new(SampleType::I16),
        },
    );
    let out = dir.path("big.odtl");
    // Thousands of points one by one: seconds of work, killed long before it ends.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_odetlap"))
        .args(args![
            "compress",
            dem,
            "-o",
            out,
            "--points",
            "6000",
            "--per-iter",
            "1",
            "-q"
        ])
        .spawn()
        .unwrap();
    let start = Instant::now();
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        child.try_wait().unwrap().is_none(),
        "compress ended before it could be killed"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(start.elapsed() < Duration::from_secs(30));
    assert_eq!(dir.files(), ["big.tif"], "a killed run left files");
    // What a run killed between writing its temporary and the rename leaves.
    let stale = dir.path(".big.odtl.Ab3dE9.tmp");
    std::fs::write(&stale, b"half a file").unwrap();
    ok(args!["compress", dem, "-o", out, "--points", "300", "-q"]);
    assert_eq!(dir.files(), ["big.odtl", "big.tif"], "the temporary stayed");
    ok(args!["decompress", out, "-o", dir.path("back.tif"), "-q"]);
}

#[cfg(feature = "research")]
#[test]
fn an_untiled_grid_over_the_one_piece_limit_is_refused() {
    let dir = Dir::new();
    // The paper's points, solved in one piece.
    let odtl = dir.path("dem.odtl");
    ok(args![
        "compress",
        small_dem(&dir),
        "-o",
        odtl,
        "--points",
        "60",
        "-q"
    ]);
    fails(
        args![
            "decompress",
            odtl,
            "-o",
            dir.path("d.tif"),
            "--max-solve-cells",
            "500"
        ],
        &["dem.odtl", "one piece of 576 cells", "500"],
    );
    ok(args![
        "decompress",
        odtl,
        "-o",
        dir.path("d.tif"),
        "--max-solve-cells",
        "576",
        "-q"
    ]);
}

/// Issue 14: `--tiles 0` divided by zero (exit 101).
#[test]
fn tiles_of_size_zero_are_refused_in_one_line() {
    let dir = Dir::new();
    let dem = small_dem(&dir);
    let out = dir.path("t.odtl");
    for tiles in ["0", "0,0", "8", "64,40"] {
        fails(
            args!["compress", &dem, "-o", &out, "--tiles", tiles],
            &["tiles need size >= 16"],
        );
    }
}
