//! Criterion benches of the lattice method's stages (release, one thread unless the pool
//! says otherwise), on a 400x400 and a 1200x1200 synthetic terrain: the solver's tables,
//! one fit, one decode of a lattice every 3 cells, a whole `--max-error` compression (the
//! search included; the 1200x1200 grid both in its default 2x2 tiles and in one piece)
//! and a decompression; on the 400x400 grid also a `--bytes` compression (its search
//! tries detail layers and correction bounds) and its decompression.
//!
//! `cargo bench -p odetlap --bench lattice`

use criterion::{criterion_group, criterion_main, Criterion};
use odetlap::solver::{LatticeShape, LatticeSolver};
use odetlap::{CompressConfig, DecodeLimits, LatticeParams, Method, RasterMeta, SampleType};
use std::hint::black_box;
use std::time::Duration;

fn stages(c: &mut Criterion) {
    for n in [400usize, 1200] {
        let grid = odetlap::represent(
            &odetlap::synthetic::fractal_terrain(n, n, 800.0, 7),
            SampleType::I16,
        );
        let mut g = c.benchmark_group(format!("lattice {n}x{n}"));
        g.sample_size(10).measurement_time(Duration::from_secs(8));
        let shape = LatticeShape::covering(n, n, 3, 3).unwrap();
        g.bench_function("tables, spacing 3", |b| {
            b.iter(|| black_box(LatticeSolver::new(shape, 0.01).unwrap()))
        });
        let solver = LatticeSolver::new(shape, 0.01).unwrap();
        let target: Vec<f64> = (0..shape.rows() * shape.cols())
            .map(|i| grid.get((i / shape.cols()).min(n - 1), (i % shape.cols()).min(n - 1)))
            .collect();
        g.bench_function("fit, spacing 3", |b| {
            b.iter(|| black_box(solver.fit(&target)))
        });
        let h = solver.fit(&target);
        g.bench_function("decode, spacing 3", |b| {
            b.iter(|| black_box(solver.decode(&h)))
        });
        let meta = RasterMeta::new(SampleType::I16);
        let config = CompressConfig::lattice()
            .with_method(Method::Lattice(LatticeParams::default()))
            .unwrap()
            .with_max_error(10.0)
            .unwrap();
        g.bench_function("compress --max-error 10", |b| {
            b.iter(|| black_box(odetlap::compress_with(&grid, &meta, &config).unwrap()))
        });
        if n > 1024 {
            let whole = config.clone().with_tiles(odetlap::Tiles::Never).unwrap();
            g.bench_function("compress --max-error 10, one piece", |b| {
                b.iter(|| black_box(odetlap::compress_with(&grid, &meta, &whole).unwrap()))
            });
        }
        let file = odetlap::compress_with(&grid, &meta, &config).unwrap().bytes;
        g.bench_function("decompress --max-error 10 file", |b| {
            b.iter(|| black_box(odetlap::decompress_with(&file, &DecodeLimits::default()).unwrap()))
        });
        if n <= 400 {
            // The byte search: lattices, correction bounds and detail layers (about 3 s
            // each, so on the small grid only).
            let budget = config
                .clone()
                .without_max_error()
                .with_bytes(20_000)
                .unwrap();
            g.bench_function(
                "compress --bytes 20000 (lattice, detail and correction layers)",
                |b| b.iter(|| black_box(odetlap::compress_with(&grid, &meta, &budget).unwrap())),
            );
            let file = odetlap::compress_with(&grid, &meta, &budget).unwrap().bytes;
            g.bench_function("decompress --bytes 20000 file", |b| {
                b.iter(|| {
                    black_box(odetlap::decompress_with(&file, &DecodeLimits::default()).unwrap())
                })
            });
        }
        g.finish();
    }
}

criterion_group!(benches, stages);
criterion_main!(benches);
