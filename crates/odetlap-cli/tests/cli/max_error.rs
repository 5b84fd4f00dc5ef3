//! The default method under `--max-error E` and `--bytes N` on the shared corpus (skipped
//! without `ODETLAP_DATA`): every valid cell of the decoded file, read back from disk, is
//! within E of the original, on the six 400x400 tiles, the DEM with voids and the float
//! LIDAR DEM; `--bytes N` never writes more than N bytes and prints the decoded file's
//! figures; the fitted method (research) once each way.

use crate::util::*;
use std::path::Path;

/// Compresses `input` within each bound with `extra` flags and checks the decoded file,
/// as written and read back: voids, georeferencing, every valid cell within the bound,
/// sizes falling as the bound loosens.
pub fn bounds_hold(input: &Path, bounds: &[f64], extra: &[&str]) {
    let dir = Dir::new();
    let original = read_raster(input);
    let mut sizes = Vec::new();
    for &e in bounds {
        let odtl = dir.path(&format!("e{e}.odtl"));
        let es = e.to_string();
        let mut a = args!["compress", input, "-o", odtl, "--max-error", &es, "--force"];
        a.extend(extra.iter().map(std::ffi::OsString::from));
        let out = ok(a);
        let size = std::fs::metadata(&odtl).unwrap().len();
        assert_eq!(field(&out, "bytes", "bytes"), size.to_string());
        let decoded = dir.path(&format!("e{e}.tif"));
        ok(args!["decompress", odtl, "-o", decoded, "--force"]);
        let back = read_raster(&decoded);
        assert_eq!(
            back.grid.void_mask(),
            original.grid.void_mask(),
            "{}",
            input.display()
        );
        assert_eq!(
            back.meta.georef,
            original.meta.georef,
            "{}",
            input.display()
        );
        let (_, _, max) = errors(&original, &back);
        assert!(max <= e, "{} within {e}: max error {max}", input.display());
        sizes.push(size);
    }
    assert!(
        sizes.windows(2).all(|w| w[0] >= w[1]),
        "{}: sizes {sizes:?} for bounds {bounds:?}",
        input.display()
    );
}

/// The fitted method with a fixed lattice and no extra points, so the test stays short
/// (the search itself is tested on synthetic terrain).
fn fitted_bounds_hold(input: &Path, bounds: &[f64], lattice: &str) {
    bounds_hold(input, bounds, &["--lattice", lattice, "--extras", "0"]);
}

const BOUNDS: [f64; 5] = [1.0, 2.0, 5.0, 10.0, 20.0];

/// The tiles' bounds: the tightest, a middle and the loosest of [`BOUNDS`].
const TILE_BOUNDS: [f64; 3] = [1.0, 5.0, 20.0];

/// A tile under every bound of [`TILE_BOUNDS`] and under byte budgets by the default
/// method (no method flag), and under one bound by the fitted method (research).
fn tile(name: &str) {
    let Some(data) = data_dir(&format!("max_error_{name}")) else {
        return;
    };
    let input = data.join(format!("tiles400/{name}.tif"));
    bounds_hold(&input, &TILE_BOUNDS, &[]);
    budgets_hold(&input, &[1500, 2750, 20000]);
    if name == "hill1" && cfg!(feature = "research") {
        fitted_bounds_hold(&input, &[5.0], "8");
    }
}

/// `compress --bytes N` by the default method: at most N bytes, the printed figures
/// those of the decoded file, and the error falling as the budget grows.
fn budgets_hold(input: &Path, budgets: &[usize]) {
    let dir = Dir::new();
    let original = read_raster(input);
    let mut last = f64::INFINITY;
    for &n in budgets {
        let odtl = dir.path(&format!("b{n}.odtl"));
        let ns = n.to_string();
        let out = ok(args!["compress", input, "-o", odtl, "--bytes", &ns]);
        let size = std::fs::metadata(&odtl).unwrap().len();
        assert!(size <= n as u64, "{size} bytes over {n}");
        assert_eq!(field(&out, "bytes", "bytes"), size.to_string());
        assert!(out.contains("method lattice"), "{out}");
        let tif = dir.path(&format!("b{n}.tif"));
        ok(args!["decompress", odtl, "-o", tif, "-q"]);
        let (rms, _, max) = errors(&original, &read_raster(&tif));
        let printed: f64 = field(&out, "error", "RMS").parse().unwrap();
        assert!(
            (printed - rms).abs() <= 5e-5,
            "{n} bytes: {printed} against {rms}"
        );
        assert!(
            max.is_finite() && rms < last,
            "{n} bytes: RMS {rms} after {last}"
        );
        last = rms;
    }
}

#[test]
fn max_error_hill1() {
    tile("hill1");
}
#[test]
fn max_error_hill2() {
    tile("hill2");
}
#[test]
fn max_error_hill3() {
    tile("hill3");
}
#[test]
fn max_error_mtn1() {
    tile("mtn1");
}
#[test]
fn max_error_mtn2() {
    tile("mtn2");
}
#[test]
fn max_error_mtn3() {
    tile("mtn3");
}

#[test]
fn max_error_on_the_void_dem() {
    let Some(data) = data_dir("max_error_on_the_void_dem") else {
        return;
    };
    // 1201x1201, the lattice method's tiles (its own test covers bounds 5 and 20).
    bounds_hold(&data.join("voids/N22W160.tif"), &[1.0, 2.0, 10.0], &[]);
    // The fitted method does not tile: refused, not replaced by the paper's points.
    if !cfg!(feature = "research") {
        return;
    }
    let dir = Dir::new();
    fails(
        args![
            "compress",
            data.join("voids/N22W160.tif"),
            "-o",
            dir.path("f.odtl"),
            "--method",
            "fitted",
            "--max-error",
            "5"
        ],
        &["does not tile", "--method lattice"],
    );
}

#[test]
fn max_error_on_the_float_lidar_dem() {
    let Some(data) = data_dir("max_error_on_the_float_lidar_dem") else {
        return;
    };
    let mut bounds = vec![0.05];
    bounds.extend(BOUNDS);
    let input = data.join("float/lidar_dem_1m.tif");
    bounds_hold(&input, &bounds, &[]);
    budgets_hold(&input, &[2000, 20000]);
}

#[cfg(feature = "research")]
#[test]
fn byte_budgets_are_kept_on_a_real_tile_by_the_fitted_method() {
    let Some(data) = data_dir("byte_budgets_are_kept_on_a_real_tile_by_the_fitted_method") else {
        return;
    };
    let dir = Dir::new();
    let input = data.join("tiles400/mtn3.tif");
    let odtl = dir.path("b.odtl");
    let out = ok(args![
        "compress", &input, "-o", odtl, "--bytes", "2750", "--rounds", "1"
    ]);
    let size = std::fs::metadata(&odtl).unwrap().len();
    assert!(size <= 2750, "{size} bytes over 2750");
    assert_eq!(field(&out, "bytes", "bytes"), size.to_string());
}
