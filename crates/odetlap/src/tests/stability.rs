//! Damaged files give errors, never panics or wrong grids: every truncated prefix, every
//! single-bit flip, wrong magic and version, and limits.

use crate::*;

fn sample_file() -> Vec<u8> {
    let mut grid = Grid::from_fn(16, 20, |r, c| (r * 3 + c * c) as f64);
    grid.values_mut()[5] = f64::NAN;
    let meta = RasterMeta {
        nodata: Some(-9999.0),
        georef: vec![GeoTag {
            code: 33550,
            value: TagValue::Doubles(vec![1.0, 1.0, 0.0]),
        }],
        ..RasterMeta::new(SampleType::I16)
    };
    compress(
        &grid,
        &meta,
        &CompressConfig::default().with_points(40),
        &mut |_| {},
    )
    .unwrap()
    .bytes
}

#[test]
fn every_truncated_prefix_is_an_error() {
    let bytes = sample_file();
    for n in 0..bytes.len() {
        let r = decompress(&bytes[..n], &DecodeLimits::default());
        assert!(r.is_err(), "prefix of {n} bytes decoded");
        if n >= 18 {
            assert!(
                matches!(r, Err(Error::Truncated(_))),
                "prefix of {n}: {r:?}"
            );
        }
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(matches!(
        decompress(&longer, &DecodeLimits::default()),
        Err(Error::Corrupt(_))
    ));
}

#[test]
fn every_bit_flip_is_an_error() {
    let bytes = sample_file();
    for i in 0..bytes.len() {
        for bit in 0..8 {
            let mut b = bytes.clone();
            b[i] ^= 1 << bit;
            assert!(
                decompress(&b, &DecodeLimits::default()).is_err(),
                "flip of bit {bit} in byte {i} went unnoticed"
            );
        }
    }
}

#[test]
fn magic_version_and_checksum_are_named() {
    let bytes = sample_file();
    assert!(matches!(
        decompress(b"GIF89a....", &DecodeLimits::default()),
        Err(Error::BadMagic)
    ));
    let mut v = bytes.clone();
    v[8] = 9;
    assert!(matches!(
        decompress(&v, &DecodeLimits::default()),
        Err(Error::UnsupportedVersion { found: 9, .. })
    ));
    let mut c = bytes.clone();
    let last = c.len() - 10;
    c[last] ^= 0x40;
    assert!(matches!(
        decompress(&c, &DecodeLimits::default()),
        Err(Error::Checksum { .. })
    ));
}

#[test]
fn grid_limit_is_enforced() {
    let bytes = sample_file();
    let r = decompress(&bytes, &DecodeLimits { max_cells: 100 });
    assert!(matches!(r, Err(Error::LimitExceeded(_))));
}
