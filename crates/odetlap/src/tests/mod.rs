//! Cross-module scenarios: round trips through the container, truncation and corruption.

mod api;
mod effort;
#[cfg(feature = "research")]
mod fitted;
mod golden;
mod lattice;
mod modules;
mod properties;
mod reader;
#[cfg(feature = "research")]
mod roundtrip;
#[cfg(feature = "research")]
mod stability;
#[cfg(feature = "research")]
mod tiles;

/// `f`'s result on a pool of 1 thread and on one of 3.
fn on_1_and_3_threads<T: Send>(f: impl Fn() -> T + Sync) -> [T; 2] {
    [1, 3].map(|threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(&f)
    })
}

/// The largest error of `b` against `a` over `a`'s valid cells.
fn max_error(a: &crate::Grid, b: &crate::Grid) -> f64 {
    a.values()
        .iter()
        .zip(b.values())
        .filter(|(t, _)| !t.is_nan())
        .map(|(t, v)| (t - v).abs())
        .fold(0.0, f64::max)
}

/// The file of `grid` under `config`, whatever its method (the research ones with the
/// `research` feature).
fn any_compress(
    grid: &crate::Grid,
    meta: &crate::RasterMeta,
    config: &crate::CompressConfig,
) -> Vec<u8> {
    #[cfg(feature = "research")]
    return crate::research::compress(grid, meta, config, &mut |_| {})
        .unwrap()
        .bytes;
    #[cfg(not(feature = "research"))]
    crate::compress_with(grid, meta, config).unwrap().bytes
}

/// The decoded grid (or `window` of it) of any file this build reads.
fn any_decompress(
    bytes: &[u8],
    limits: &crate::DecodeLimits,
    window: Option<crate::Rect>,
) -> crate::Grid {
    #[cfg(feature = "research")]
    return crate::research::decompress_with_progress(bytes, limits, window, &mut |_, _| {})
        .unwrap()
        .grid;
    #[cfg(not(feature = "research"))]
    crate::decompress_with_progress(bytes, limits, window, &mut |_, _| {})
        .unwrap()
        .grid
}

/// `f` run on a pool of `threads` threads.
fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
