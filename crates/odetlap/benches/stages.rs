//! Criterion benches of the lattice method's stages one at a time (release, the global
//! pool's threads), on a 400x400 int16 synthetic terrain with a few voids, a lattice every
//! 9 cells and every cell within 5: the robust fit, the quantised lattice's surface, the
//! correction layer's multiples, its range coding and decoding, and the container's
//! writing and parsing; then a detail layer's coding and decoding and the curvature limit.
//! Internals come from the `bench` feature.
//!
//! `cargo bench -p odetlap --features bench --bench stages`

use criterion::{criterion_group, criterion_main, Criterion};
use odetlap::bench::{Case, DetailCase};
use odetlap::SampleType;
use std::hint::black_box;
use std::time::Duration;

fn stages(c: &mut Criterion) {
    let n = 400;
    let mut grid = odetlap::represent(
        &odetlap::synthetic::fractal_terrain(n, n, 800.0, 7),
        SampleType::I16,
    );
    for i in (0..n * n).step_by(997) {
        grid.values_mut()[i] = f64::NAN;
    }
    let case = Case::new(grid, SampleType::I16, 9, 4.0, 5.0).unwrap();
    let mut g = c.benchmark_group(format!("stages {n}x{n}, spacing 9, within 5"));
    g.sample_size(20).measurement_time(Duration::from_secs(4));
    g.bench_function("fit (robust)", |b| {
        b.iter(|| black_box(case.fit().unwrap()))
    });
    g.bench_function("quantise + surface", |b| {
        b.iter(|| black_box(case.surface().unwrap()))
    });
    g.bench_function("correction multiples", |b| {
        b.iter(|| black_box(case.bound().unwrap()))
    });
    g.bench_function("correction layer: encode", |b| {
        b.iter(|| black_box(case.encode_layer()))
    });
    g.bench_function("correction layer: decode", |b| {
        b.iter(|| black_box(case.decode_layer().unwrap()))
    });
    g.bench_function("container: write", |b| {
        b.iter(|| black_box(case.write().unwrap().len()))
    });
    g.bench_function("container: read", |b| {
        b.iter(|| black_box(case.read().unwrap()))
    });
    g.finish();

    // The detail layer of a smooth lattice's residual at about 3% of its coefficients
    // nonzero (what the 400x400 tiles' files under 2,750 bytes hold), and the curvature
    // limit of what it decodes to.
    let terrain = odetlap::represent(
        &odetlap::synthetic::fractal_terrain(n, n, 800.0, 7),
        SampleType::I16,
    );
    let detail = DetailCase::new(terrain, SampleType::I16, 27, 24.0).unwrap();
    let (nonzero, bytes) = detail.size();
    let mut g = c.benchmark_group(format!(
        "detail layer {n}x{n}, spacing 27: {nonzero} coefficients nonzero, {bytes} bytes"
    ));
    g.sample_size(20).measurement_time(Duration::from_secs(4));
    g.bench_function("encode", |b| b.iter(|| black_box(detail.encode().unwrap())));
    g.bench_function("decode", |b| b.iter(|| black_box(detail.decode().unwrap())));
    g.bench_function("curvature limit", |b| b.iter(|| black_box(detail.limit())));
    g.finish();
}

criterion_group!(benches, stages);
criterion_main!(benches);
