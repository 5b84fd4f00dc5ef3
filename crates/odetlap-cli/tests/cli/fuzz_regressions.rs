//! Inputs kept from fuzzing (`fuzz/regressions/TARGET/`), replayed with the fuzz targets'
//! own checks (`fuzz/checks.rs`): every crash the fuzzers ever found, and a few inputs
//! from each corpus that reach deep into the parsers. See `fuzz/README.md`.

use std::path::PathBuf;

#[path = "../../../../fuzz/checks.rs"]
#[allow(dead_code)]
mod checks;

fn inputs(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions")
        .join(target);
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| {
            let p = e.unwrap().path();
            (p.display().to_string(), std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    assert!(v.len() >= 5, "only {} inputs in {}", v.len(), dir.display());
    v
}

/// Runs `check` on every input of `target`, naming the input that fails.
fn replay(target: &str, check: impl Fn(&[u8])) {
    for (name, data) in inputs(target) {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(&data)));
        assert!(r.is_ok(), "{name} fails the {target} target's checks");
    }
}

#[test]
fn decoder_inputs_from_fuzzing_give_errors_or_right_shapes() {
    replay("decode", checks::decode);
}

#[test]
fn raster_inputs_from_fuzzing_give_errors_or_right_shapes() {
    replay("geotiff", |d| checks::raster(d, "f.tif"));
    replay("asc", |d| checks::raster(d, "f.asc"));
    replay("hgt", checks::hgt);
    replay("native", checks::native);
}

#[test]
fn the_oom_fuzzing_found_is_a_clear_error() {
    let data = inputs("geotiff")
        .into_iter()
        .find(|(n, _)| n.contains("oom-bb0d0ee4"))
        .expect("the regression file")
        .1;
    let e = odetlap_raster::read(&data, "f.tif")
        .unwrap_err()
        .to_string();
    assert!(e.contains("claims"), "{e}");
}

#[test]
fn round_trip_inputs_from_fuzzing_keep_shape_voids_and_bound() {
    replay("roundtrip", checks::roundtrip);
}

/// The decode target's repair of a format-1 file: a file as written comes back byte for
/// byte, and one whose length and checksum a mutation broke passes both checks again.
#[test]
fn the_decode_targets_repair_of_compact_lengths_is_exact() {
    let dir = format!("{}/../odetlap/tests/golden", env!("CARGO_MANIFEST_DIR"));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            name.strip_suffix(".odtl").map(str::to_string)
        })
        .collect();
    names.sort();
    assert!(names.len() >= 7, "{names:?}");
    for name in names {
        repair_is_exact(&name);
    }
}

fn repair_is_exact(name: &str) {
    let path = format!(
        "{}/../odetlap/tests/golden/{name}.odtl",
        env!("CARGO_MANIFEST_DIR")
    );
    let file = std::fs::read(path).unwrap();
    assert_eq!(file[8..10], [1, 0], "{name}: format 1.0");
    assert_eq!(checks::with_compact_length(&file), file);
    // A payload byte more at the end (the length and the CRC now wrong), and the
    // length's first byte garbled.
    let n = file.len();
    let mut grown = [&file[..n - 4], &[0u8], &file[n - 4..]].concat();
    grown[11] ^= 0x15;
    let fixed = checks::with_compact_length(&grown);
    assert_eq!(fixed.len(), n + 1);
    let e = odetlap::decompress(&fixed).unwrap_err().to_string();
    assert!(!e.contains("checksum") && !e.contains("length"), "{e}");
}
