//! The georeferencing block: a list of GeoTIFF-style tags, each `u16 code, u8 kind,
//! u32 count, data` (kind 1: u16 values, 2: f64 values, 3: ASCII bytes).

use super::bytes::{Reader, Writer};
use crate::error::{Error, Result};
use crate::meta::{GeoTag, TagValue};

pub(crate) fn encode_georef(tags: &[GeoTag]) -> Result<Vec<u8>> {
    let mut w = Writer::default();
    w.u16_of(tags.len(), "the number of georeferencing tags")?;
    for t in tags {
        w.u16(t.code);
        match &t.value {
            TagValue::Shorts(v) => {
                w.u8(1);
                w.u32_of(v.len(), "a georeferencing tag's length")?;
                v.iter().for_each(|&x| w.u16(x));
            }
            TagValue::Doubles(v) => {
                w.u8(2);
                w.u32_of(v.len(), "a georeferencing tag's length")?;
                v.iter().for_each(|&x| w.f64(x));
            }
            TagValue::Ascii(s) => {
                w.u8(3);
                w.u32_of(s.len(), "a georeferencing tag's length")?;
                w.bytes(s.as_bytes());
            }
        }
    }
    Ok(w.buf)
}

pub(crate) fn decode_georef(data: &[u8]) -> Result<Vec<GeoTag>> {
    let mut r = Reader::new(data, "georeferencing");
    let count = r.u16()? as usize;
    let mut tags = Vec::with_capacity(count.min(data.len() / 7));
    for _ in 0..count {
        let code = r.u16()?;
        let kind = r.u8()?;
        let n = r.u32()? as usize;
        let value = match kind {
            1 => {
                let b = r.take(
                    n.checked_mul(2)
                        .ok_or_else(|| Error::corrupt("tag too long"))?,
                )?;
                TagValue::Shorts(
                    b.chunks_exact(2)
                        .map(|c| u16::from_le_bytes([c[0], c[1]]))
                        .collect(),
                )
            }
            2 => {
                let b = r.take(
                    n.checked_mul(8)
                        .ok_or_else(|| Error::corrupt("tag too long"))?,
                )?;
                TagValue::Doubles(
                    b.chunks_exact(8)
                        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                        .collect(),
                )
            }
            3 => TagValue::Ascii(
                String::from_utf8(r.take(n)?.to_vec())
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
    }
}
