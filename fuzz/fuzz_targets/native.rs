//! The DTED, USGS DEM and EHdr/ENVI readers on any bytes (see `checks::native`).
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../checks.rs"]
#[allow(dead_code)]
mod checks;

fuzz_target!(|data: &[u8]| {
    checks::native(data);
});
