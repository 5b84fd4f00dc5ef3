//! Cross-module scenarios: round trips through the container, truncation and corruption.

mod roundtrip;
mod stability;
mod tiles;
