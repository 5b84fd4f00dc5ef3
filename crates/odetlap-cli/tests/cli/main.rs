//! Integration tests of the `odetlap` binary: one test binary, a small harness in
//! `util.rs`, scenarios by topic. Tests on the shared DEM corpus read it from
//! `ODETLAP_DATA` and are skipped, with a message, when it is unset.

#[macro_use]
mod util;

mod bad_input;
#[cfg(feature = "research")]
mod experiment;
mod flags;
mod fuzz_regressions;
mod gdal;
mod grid;
mod lattice;
mod max_error;
mod portable;
mod real_data;
mod roundtrip;
