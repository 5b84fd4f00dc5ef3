//! Cross-module scenarios: round trips through the container, truncation and corruption.

mod api;
mod fitted;
mod lattice;
mod modules;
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
