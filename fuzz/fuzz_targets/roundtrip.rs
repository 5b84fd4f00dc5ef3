//! Small arbitrary grids through compress and decompress (see `checks::roundtrip`).
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../checks.rs"]
#[allow(dead_code)]
mod checks;

fuzz_target!(|data: &[u8]| {
    checks::roundtrip(data);
});
