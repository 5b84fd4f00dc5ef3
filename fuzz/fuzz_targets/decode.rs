//! Any bytes given to the `.odtl` decoder: an error or a grid of the header's shape,
//! never a panic, a hang or an allocation past the limits.
//!
//! Each input is decoded twice: as it is, and with its length field and checksum made
//! right, so mutations reach the section parsers instead of stopping at the CRC.
#![no_main]
use libfuzzer_sys::fuzz_target;
use odetlap::{decompress, inspect, DecodeLimits};

fn check(data: &[u8]) {
    // Small grids keep each run fast; the limit itself is under test too.
    let limits = DecodeLimits { max_cells: 1 << 16 };
    if let Ok(d) = decompress(data, &limits) {
        let info = inspect(data).expect("a file that decodes can be inspected");
        assert_eq!(d.grid.rows(), info.header.rows);
        assert_eq!(d.grid.cols(), info.header.cols);
    }
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= 64 {
        let mut fixed = data.to_vec();
        let n = fixed.len();
        fixed[12..20].copy_from_slice(&(n as u64).to_le_bytes());
        let crc = crc32fast::hash(&fixed[..n - 4]);
        fixed[n - 4..].copy_from_slice(&crc.to_le_bytes());
        check(&fixed);
    }
});
