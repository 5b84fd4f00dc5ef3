//! `.hgt` reading with any name and any length. The first byte says how long the name
//! is (up to 15 bytes, then `.hgt`); if its top bit is set the rest is repeated to the
//! length of a 1201x1201 tile, so the fuzzer reaches the reading of cells too.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&head, rest)) = data.split_first() else {
        return;
    };
    let n = ((head & 0x0f) as usize).min(rest.len());
    let name = format!("{}.hgt", String::from_utf8_lossy(&rest[..n]));
    let body = &rest[n..];
    let full: Vec<u8>;
    let bytes = if head & 0x80 != 0 && !body.is_empty() {
        full = body.iter().copied().cycle().take(1201 * 1201 * 2).collect();
        &full[..]
    } else {
        body
    };
    if let Ok(r) = odetlap_raster::read(bytes, &name) {
        assert_eq!(r.grid.values().len(), r.grid.rows() * r.grid.cols());
        assert_eq!(bytes.len(), r.grid.values().len() * 2);
    }
});
