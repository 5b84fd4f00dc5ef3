//! Cross-module scenarios: round trips through the container, truncation and corruption.

mod fitted;
mod lattice;
mod roundtrip;
mod stability;
mod tiles;
