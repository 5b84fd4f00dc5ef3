//! Criterion benches on a 400x400 synthetic terrain (release, one thread): one solve of
//! 1000 points by each exact method (sparse factorization, point space), decompression of
//! a 1000-point file, and the refinement loop with exact and with windowed solves.
//!
//! `cargo bench -p odetlap --bench solve` (the loop benches take a few minutes).

use criterion::{criterion_group, criterion_main, Criterion};
use odetlap::research::LoopSolves;
use odetlap::solver::Solver;
use odetlap::{CompressConfig, DecodeLimits, RasterMeta, SampleType};
use std::hint::black_box;
use std::time::Duration;

const N: usize = 400;

fn terrain() -> odetlap::Grid {
    odetlap::synthetic::fractal_terrain(N, N, 800.0, 7)
}

fn points(grid: &odetlap::Grid) -> Vec<(usize, f64)> {
    let cells = odetlap::research::initial_points(
        grid,
        odetlap::research::InitialSelection::Random,
        1000,
        1,
    );
    cells
        .iter()
        .map(|&c| (c, grid.values()[c].round()))
        .collect()
}

fn solve(c: &mut Criterion) {
    let grid = terrain();
    let pts = points(&grid);
    let mut g = c.benchmark_group("400x400");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("sparse: analysis + factor + solve, 1000 points", |b| {
        b.iter(|| black_box(Solver::new(N, N, 0.01).unwrap().solve_sparse(&pts).unwrap()))
    });
    let mut solver = Solver::new(N, N, 0.01).unwrap();
    g.bench_function("sparse: factor + solve, 1000 points", |b| {
        b.iter(|| black_box(solver.solve_sparse(&pts).unwrap()))
    });
    g.bench_function("point space: setup + solve, 1000 points", |b| {
        b.iter(|| black_box(Solver::new(N, N, 0.01).unwrap().solve(&pts).unwrap()))
    });
    let mut solver = Solver::new(N, N, 0.01).unwrap();
    g.bench_function("point space: solve, 1000 points", |b| {
        b.iter(|| black_box(solver.solve(&pts).unwrap()))
    });
    let meta = RasterMeta::new(SampleType::I16);
    let file = odetlap::compress_with(
        &grid,
        &meta,
        &CompressConfig::paper()
            .with_iterations(0)
            .with_initial_points(1000)
            .unwrap(),
    )
    .unwrap()
    .bytes;
    g.bench_function("decompress, 1000 points", |b| {
        b.iter(|| black_box(odetlap::decompress_with(&file, &DecodeLimits::default()).unwrap()))
    });
    g.finish();
}

fn refine(c: &mut Criterion) {
    let grid = terrain();
    let mut g = c.benchmark_group("400x400 loop, 1000 points");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    let exact = CompressConfig::paper();
    let windowed = CompressConfig::paper()
        .with_solves(LoopSolves::Windowed {
            window: 41,
            exact_every: 10,
        })
        .unwrap();
    for (name, config) in [("exact solves", exact), ("windowed solves", windowed)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                black_box(
                    odetlap::research::refine(&grid, SampleType::I16, &config, 1.0, &mut |_| {})
                        .unwrap(),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, solve, refine);
criterion_main!(benches);
