//! The georeferencing block: a list of GeoTIFF-style tags, each `u16 code, u8 kind,
//! u32 count, data` (kind 1: u16 values, 2: f64 values, 3: ASCII bytes), in one of two
//! codings: `GEOR` (fixed widths, versions 1 to 5) and `GEOZ` (version 6: counts and u16
//! values as LEB128, f64 values as [`Writer::number`]s). A GDAL-written geographic
//! grid's five tags take 196 bytes in `GEOR`, 129 in `GEOZ`.

use super::bytes::{Reader, Writer};
use crate::error::{Error, Result};
use crate::meta::{GeoTag, TagValue};

/// How the counts and values of a block are coded.
#[derive(Clone, Copy, PartialEq)]
enum Coding {
    /// `GEOR`: fixed widths.
    Fixed,
    /// `GEOZ`: LEB128 counts and u16 values, f64 values as [`Writer::number`]s.
    Compact,
}

/// The `GEOR` coding of `tags` (refused past its 16-bit tag count and 32-bit lengths).
pub(crate) fn encode_georef(tags: &[GeoTag]) -> Result<Vec<u8>> {
    encode(tags, Coding::Fixed)
}

/// The `GEOZ` coding of `tags`.
pub(crate) fn encode_compact(tags: &[GeoTag]) -> Result<Vec<u8>> {
    encode(tags, Coding::Compact)
}

/// Decodes a `GEOR` section.
pub(crate) fn decode_georef(data: &[u8]) -> Result<Vec<GeoTag>> {
    decode(data, Coding::Fixed)
}

/// Decodes a `GEOZ` section.
pub(crate) fn decode_compact(data: &[u8]) -> Result<Vec<GeoTag>> {
    decode(data, Coding::Compact)
}

fn encode(tags: &[GeoTag], coding: Coding) -> Result<Vec<u8>> {
    let mut w = Writer::default();
    let compact = coding == Coding::Compact;
    let count = |w: &mut Writer, n: usize| {
        if compact {
            w.varint(n as u64);
            Ok(())
        } else {
            w.u32_of(n, "a georeferencing tag's length")
        }
    };
    if compact {
        w.varint(tags.len() as u64);
    } else {
        w.u16_of(tags.len(), "the number of georeferencing tags")?;
    }
    for t in tags {
        w.u16(t.code);
        match &t.value {
            TagValue::Shorts(v) => {
                w.u8(1);
                count(&mut w, v.len())?;
                for &x in v {
                    if compact {
                        w.varint(x.into());
                    } else {
                        w.u16(x);
                    }
                }
            }
            TagValue::Doubles(v) => {
                w.u8(2);
                count(&mut w, v.len())?;
                for &x in v {
                    if compact {
                        w.number(x);
                    } else {
                        w.f64(x);
                    }
                }
            }
            TagValue::Ascii(s) => {
                w.u8(3);
                count(&mut w, s.len())?;
                w.bytes(s.as_bytes());
            }
        }
    }
    Ok(w.buf)
}

fn decode(data: &[u8], coding: Coding) -> Result<Vec<GeoTag>> {
    let mut r = Reader::new(data, "georeferencing");
    let compact = coding == Coding::Compact;
    let count = if compact {
        r.varint()?
    } else {
        r.u16()?.into()
    };
    // Each tag takes at least 4 bytes (7 in `GEOR`).
    if count > (data.len() / 4) as u64 {
        return Err(Error::corrupt("georeferencing: more tags than bytes"));
    }
    let mut tags = Vec::with_capacity(count as usize);
    for _ in 0..count {
        let code = r.u16()?;
        let kind = r.u8()?;
        let n = if compact {
            r.varint()?
        } else {
            r.u32()?.into()
        };
        // Every value takes at least a byte.
        if n > r.remaining() as u64 {
            return Err(Error::corrupt("georeferencing tag too long"));
        }
        let value = match kind {
            1 => TagValue::Shorts(
                (0..n)
                    .map(|_| {
                        if compact {
                            u16::try_from(r.varint()?)
                                .map_err(|_| Error::corrupt("georeferencing value past u16"))
                        } else {
                            r.u16()
                        }
                    })
                    .collect::<Result<_>>()?,
            ),
            2 => TagValue::Doubles(
                (0..n)
                    .map(|_| if compact { r.number() } else { r.f64() })
                    .collect::<Result<_>>()?,
            ),
            3 => TagValue::Ascii(
                String::from_utf8(r.take(n as usize)?.to_vec())
                    .map_err(|_| Error::corrupt("georeferencing text is not UTF-8"))?,
            ),
            k => {
                return Err(Error::corrupt(format!(
                    "georeferencing tag kind {k} unknown"
                )))
            }
        };
        tags.push(GeoTag { code, value });
    }
    if r.remaining() != 0 {
        return Err(Error::corrupt("georeferencing: trailing bytes"));
    }
    Ok(tags)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_round_trip() {
        let tags = vec![
            GeoTag {
                code: 33550,
                value: TagValue::Doubles(vec![0.5, 0.25, 0.0]),
            },
            GeoTag {
                code: 34735,
                value: TagValue::Shorts(vec![1, 1, 0, 3, 1024, 0, 1, 2]),
            },
            GeoTag {
                code: 34737,
                value: TagValue::Ascii("WGS 84|".into()),
            },
        ];
        let e = encode_georef(&tags).unwrap();
        assert_eq!(decode_georef(&e).unwrap(), tags);
        assert!(decode_georef(&e[..e.len() - 1]).is_err());
        let z = encode_compact(&tags).unwrap();
        assert_eq!(decode_compact(&z).unwrap(), tags);
        assert!(z.len() < e.len());
        for cut in 0..z.len() {
            assert!(decode_compact(&z[..cut]).is_err(), "cut at {cut}");
        }
    }

    /// Every kind of f64 comes back bit for bit: integers small and large, fractions,
    /// signed zeros, infinities and NaN payloads.
    #[test]
    fn compact_doubles_bit_exact() {
        let v = vec![
            0.0,
            -0.0,
            1.0,
            -126.0,
            6378137.0,
            4503599627370495.0,
            4503599627370496.0,
            -4503599627370495.0,
            9.0e15,
            1.0 / 1200.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::from_bits(0x7ff8_0000_0000_0123),
            f64::MAX,
            f64::MIN_POSITIVE,
        ];
        let tags = vec![GeoTag {
            code: 33922,
            value: TagValue::Doubles(v.clone()),
        }];
        let Ok(back) = decode_compact(&encode_compact(&tags).unwrap()) else {
            panic!("no decode")
        };
        let TagValue::Doubles(w) = &back[0].value else {
            panic!("kind changed")
        };
        let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(w), bits(&v));
    }

    #[test]
    fn compact_refuses_malformed() {
        // A count larger than the bytes, a u16 value past its range, a number tag 3.
        assert!(decode_compact(&[0xff, 0xff, 0x03]).is_err());
        assert!(decode_compact(&[1, 0, 0, 1, 1, 0x80, 0x80, 0x04]).is_err());
        assert!(decode_compact(&[1, 0, 0, 2, 1, 3]).is_err());
        assert!(decode_compact(&[1, 0, 0, 9, 0]).is_err());
        assert_eq!(decode_compact(&[0]).unwrap(), vec![]);
    }
}
