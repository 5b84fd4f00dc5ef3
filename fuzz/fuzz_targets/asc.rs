//! The ESRI ASCII grid reader on any bytes (see `checks::raster`).
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../checks.rs"]
#[allow(dead_code)]
mod checks;

fuzz_target!(|data: &[u8]| {
    checks::raster(data, "fuzz.asc");
});
