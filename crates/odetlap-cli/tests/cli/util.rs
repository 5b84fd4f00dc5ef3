//! Test harness: a scratch folder, the binary, and helpers to read what it wrote.

use odetlap_raster::{Format, Raster};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A scratch folder removed at the end of the test.
pub struct Dir {
    tmp: tempfile::TempDir,
}

impl Dir {
    pub fn new() -> Self {
        Self {
            tmp: tempfile::tempdir().expect("temporary folder"),
        }
    }
    pub fn path(&self, name: &str) -> PathBuf {
        self.tmp.path().join(name)
    }
    /// Writes `raster` as `name` in the format of its extension.
    pub fn write_raster(&self, name: &str, raster: &Raster) -> PathBuf {
        let p = self.path(name);
        let format = Format::from_file_name(name).expect("known extension");
        let mut bytes = Vec::new();
        odetlap_raster::write(raster, format, &mut bytes).expect("write raster");
        std::fs::write(&p, bytes).expect("write file");
        p
    }
    /// Names of the files in the folder, sorted.
    pub fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

/// Arguments of any path or string type, as `OsString`s.
#[macro_export]
macro_rules! args {
    ($($a:expr),* $(,)?) => {
        vec![$(std::ffi::OsString::from(AsRef::<std::ffi::OsStr>::as_ref(&$a))),*]
    };
}

/// Runs `odetlap` with `args`.
pub fn odetlap(args: Vec<OsString>) -> Output {
    Command::new(env!("CARGO_BIN_EXE_odetlap"))
        .args(&args)
        .output()
        .expect("run odetlap")
}

/// Runs `odetlap` and insists on success; returns stdout.
#[track_caller]
pub fn ok(args: Vec<OsString>) -> String {
    let shown = format!("{args:?}");
    let out = odetlap(args);
    assert!(
        out.status.success(),
        "odetlap {shown} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Runs `odetlap`, insists on exit status 2 and a one-line message containing every
/// `needles`; returns the message.
#[track_caller]
pub fn fails(args: Vec<OsString>, needles: &[&str]) -> String {
    let out = odetlap(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "exit status; stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("odetlap: error: "), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
    for n in needles {
        assert!(err.contains(n), "{err:?} should mention {n:?}");
    }
    err
}

/// Reads a raster file (with the `.hdr` and `.prj` beside a raw band).
pub fn read_raster(path: &Path) -> Raster {
    let bytes = std::fs::read(path).expect("read");
    odetlap_raster::read_with(&bytes, &path.to_string_lossy(), &mut |ext| {
        std::fs::read(path.with_extension(ext)).ok()
    })
    .expect("parse raster")
}

/// The value after `key` on the line of `text` that contains it (e.g. `RMS`).
pub fn field(text: &str, line_start: &str, key: &str) -> String {
    let line = text
        .lines()
        .find(|l| l.starts_with(line_start))
        .unwrap_or_else(|| panic!("no line {line_start:?} in {text}"));
    let mut words = line.split_whitespace();
    while let Some(w) = words.next() {
        if w == key {
            return words.next().expect("value").to_string();
        }
    }
    panic!("no {key:?} in {line:?}")
}

/// RMS, mean and max absolute error over the cells valid in `a`, computed here
/// independently of the library.
pub fn errors(a: &Raster, b: &Raster) -> (f64, f64, f64) {
    let (mut sq, mut abs, mut max, mut n) = (0.0, 0.0, 0.0f64, 0usize);
    for (&x, &y) in a.grid.values().iter().zip(b.grid.values()) {
        if x.is_nan() {
            continue;
        }
        assert!(!y.is_nan(), "a valid cell came back void");
        let e = (y - x).abs();
        sq += e * e;
        abs += e;
        max = max.max(e);
        n += 1;
    }
    ((sq / n as f64).sqrt(), abs / n as f64, max)
}

/// The shared data folder, or `None` (with a message) when `ODETLAP_DATA` is unset.
pub fn data_dir(test: &str) -> Option<PathBuf> {
    match std::env::var_os("ODETLAP_DATA") {
        Some(d) => Some(PathBuf::from(d)),
        None => {
            // Written to the stream itself, not through eprintln!, so the test harness does
            // not capture it and the skip shows in the test output.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED {test}: set ODETLAP_DATA to the shared DEM folder to run it"
            );
            None
        }
    }
}

/// A PNG file's size and 8-bit RGB pixels (the pictures odetlap draws are RGB).
pub fn read_png(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = png::Decoder::new(file).read_info().expect("a PNG");
    let mut data = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut data).expect("a PNG");
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    data.truncate(info.buffer_size());
    let pixels = data.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    (info.width, info.height, pixels)
}
