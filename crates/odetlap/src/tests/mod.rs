//! Cross-module scenarios: round trips through the container, truncation and corruption.

mod api;
mod fitted;
mod golden;
mod lattice;
mod modules;
mod properties;
mod roundtrip;
mod stability;
mod tiles;

/// The largest error of `b` against `a` over `a`'s valid cells.
fn max_error(a: &crate::Grid, b: &crate::Grid) -> f64 {
    a.values()
        .iter()
        .zip(b.values())
        .filter(|(t, _)| !t.is_nan())
        .map(|(t, v)| (t - v).abs())
        .fold(0.0, f64::max)
}

/// `f` run on a pool of `threads` threads.
fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
