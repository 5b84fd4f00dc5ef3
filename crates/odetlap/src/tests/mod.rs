//! Cross-module scenarios: round trips through the container, truncation and corruption.

mod fitted;
mod lattice;
mod modules;
mod roundtrip;
mod stability;
mod tiles;
