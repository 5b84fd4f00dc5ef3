//! The max-error guarantee on other CPUs (skipped without `ODETLAP_DATA`): every DEM of
//! the shared corpus that odetlap reads, compressed within two bounds (1% and 0.2% of its
//! elevation range), decodes within the bound with the lattice method's transforms on
//! each of rustfft's code paths (the fastest this CPU has, SSE4.1, scalar), as CPUs
//! without AVX or without SIMD decode it; each float raster also as a lattice every 5
//! cells written as float64 (a surface the transforms make in every cell, unrounded:
//! thousands of cells differ there by up to about 1e-12). The paths round differently,
//! and the test insists that they do somewhere on the corpus (on a CPU with AVX and
//! FMA), so it is not comparing a decode with itself.

use crate::util::*;
use odetlap::{
    CompressConfig, Config, DecodeLimits, LatticeParams, Method, RasterMeta, SampleType, Target,
    Transforms,
};
use std::path::{Path, PathBuf};

/// Every file under `dir`, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Largest difference between two decodes over the cells valid in both, and how many
/// cells differ.
fn difference(a: &odetlap::Grid, b: &odetlap::Grid) -> (f64, usize) {
    let (mut max, mut n) = (0.0f64, 0);
    for (&x, &y) in a.values().iter().zip(b.values()) {
        if x.is_nan() || y.is_nan() {
            assert_eq!(x.is_nan(), y.is_nan(), "a void on one path only");
            continue;
        }
        if x != y {
            max = max.max((x - y).abs());
            n += 1;
        }
    }
    (max, n)
}

#[test]
fn max_error_holds_on_every_fft_path() {
    let Some(data) = data_dir("max_error_holds_on_every_fft_path") else {
        return;
    };
    let mut read = 0;
    let mut differed = false;
    for path in files(&data) {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&path).unwrap();
        // What odetlap does not read (yet) is left out, and said.
        let Ok(raster) = odetlap_raster::read(&bytes, &name) else {
            eprintln!("{name}: not a raster odetlap reads, left out");
            continue;
        };
        read += 1;
        let st = raster.meta.sample_type;
        let (lo, hi) = raster.grid.range().expect("valid cells");
        for fraction in [0.01, 0.002] {
            let e = fraction * (hi - lo);
            let config = Config::new(Target::MaxError(e))
                .unwrap()
                .with_sample_type(st)
                .unwrap()
                .with_nodata(raster.meta.nodata)
                .unwrap();
            let searched = odetlap::compress(&raster.grid, &config).unwrap();
            let mut files = vec![("searched", searched, st)];
            // On a float raster also a lattice every 5 cells under its layer, written as
            // float64: a surface the transforms make in every cell, unrounded (the search
            // may keep a single node under a predicted layer, whose surface no path
            // rounds differently, and float32's rounding hides most differences).
            if !st.is_integer() {
                let lattice = CompressConfig::lattice()
                    .with_method(Method::Lattice(
                        LatticeParams::default().with_spacing(5).unwrap(),
                    ))
                    .unwrap()
                    .with_max_error(e)
                    .unwrap();
                let meta = RasterMeta {
                    sample_type: SampleType::F64,
                    ..raster.meta.clone()
                };
                let out = odetlap::compress_with(&raster.grid, &meta, &lattice);
                files.push((
                    "every 5 cells, float64",
                    out.unwrap().bytes,
                    SampleType::F64,
                ));
            }
            for (what, file, st) in &files {
                let st = *st;
                let limits = DecodeLimits::default();
                let decode = |t| odetlap::decompress_with_transforms(file, &limits, t).unwrap();
                let fastest = decode(Transforms::Fastest).grid;
                for t in [Transforms::Fastest, Transforms::Sse, Transforms::Scalar] {
                    let grid = match t {
                        Transforms::Fastest => fastest.clone(),
                        _ => decode(t).grid,
                    };
                    let (diff, cells) = difference(&grid, &fastest);
                    differed |= cells > 0;
                    let written = odetlap::represent(&grid, st);
                    let mut max = 0.0f64;
                    for (&o, &w) in raster.grid.values().iter().zip(written.values()) {
                        assert_eq!(o.is_nan(), w.is_nan(), "{name}: voids");
                        if !o.is_nan() {
                            max = max.max((w - o).abs());
                        }
                    }
                    eprintln!(
                        "{name} ({what}) within {e:.4}: {t:?} max error {max}, {cells} cells \
                         off the fastest path's surface by up to {diff:.3e}"
                    );
                    assert!(
                        max <= e,
                        "{name} ({what}) within {e} on {t:?}: max error {max}"
                    );
                }
            }
        }
    }
    assert!(read >= 10, "only {read} DEMs of the corpus read");
    let simd = {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    };
    assert!(
        differed || !simd,
        "the FFT paths decoded every file identically: the test compares nothing"
    );
}
