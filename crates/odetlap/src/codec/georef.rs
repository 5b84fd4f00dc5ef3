//! The georeferencing block: a list of GeoTIFF-style tags.
//!
//! Research containers code it as `GEOR`: each tag `u16 code, u8 kind, u32 count, data`
//! (kind 1: u16 values, 2: f64 values, 3: ASCII bytes), fixed widths (a GDAL-written
//! geographic grid's five tags in 196 bytes).
//!
//! Format 1 codes its `GEOZ` section by the tags' structure ([`encode_keyed`]): a known GeoTIFF tag
//! as one byte that implies its kind, doubles as version-7 numbers
//! ([`Writer::number7`]: decimals and ratios in a few bytes), and a GeoKeyDirectory as its
//! keys, each its id's step from the one before, its location and count in one LEB128 and
//! its value (or, for the directories GDAL writes for geographic and projected grids, a
//! template's number and the values that differ), and GDAL's WGS 84 double parameters as
//! one byte: the same five tags take 78 bytes without the templates, 44 with them. Two
//! sets of tags in a row are one entry each: GDAL's WGS 84 geographic set (directory,
//! ellipsoid, citation) and a grid's placement at a whole fraction of a unit (pixel scale
//! `1/Q`, tiepoint on the half-cell grid): the five tags in 12 bytes; and GDAL's WGS 84
//! / UTM directory and citation as one entry of 3 bytes.

use super::bytes::{Reader, Writer};
use crate::error::{Error, Result};
use crate::meta::{GeoTag, TagValue};

/// Known tags of the keyed coding, with their kinds (1 shorts, 2 doubles, 3 ASCII): a
/// tag of one of these codes and kinds is written as its index.
const KNOWN: [(u16, u8); 6] = [
    (33550, 2),
    (33922, 2),
    (34264, 2),
    (34735, 1),
    (34736, 2),
    (34737, 3),
];
/// The byte of GDAL's WGS 84 geographic set: its GeoKeyDirectory (template 0 with
/// geographic type 4326 and a citation of 7 characters; the raster type follows), its
/// GeoDoubleParams ([`WGS84_DOUBLES`]) and its GeoAsciiParams `WGS 84|`, three tags in a
/// row as one entry.
const WGS84_SET: u8 = 6;
/// The byte of a grid placed at a whole fraction of a unit: ModelPixelScale
/// `(1/Q, 1/Q, 0)` and ModelTiepoint `(0, 0, 0, x/(2Q), y/(2Q), 0)`, two tags in a row as
/// one entry of `Q`, `x` and `y` (the divisions giving back the values bit for bit), the
/// layout of SRTM and GEBCO grids in degrees.
const PLACEMENT: u8 = 7;
/// The byte of GDAL's WGS 84 / UTM set: its GeoKeyDirectory (template 1 with a UTM
/// zone's projected type, 32601 to 32660 north, 32701 to 32760 south; the raster type
/// and the type less 32600 follow) and its GeoAsciiParams `WGS 84 / UTM zone 11N|WGS
/// 84|` (for zone 11 north), two tags in a row as one entry.
const UTM_SET: u8 = 8;
/// GDAL's citation of WGS 84.
const WGS84_CITATION: &str = "WGS 84|";
/// ModelPixelScale and ModelTiepoint.
const PIXEL_SCALE: u16 = 33550;
const TIEPOINT: u16 = 33922;
/// GeoAsciiParams.
const ASCII_PARAMS: u16 = 34737;

/// The byte of a tag not in [`KNOWN`] (its code and kind follow).
const OTHER: u8 = 255;
/// GeoKeyDirectory.
const KEY_DIRECTORY: u16 = 34735;
/// Locations of a key's value other than the key itself, coded 1 and 2 (0: in the key).
const LOCATIONS: [u16; 2] = [34736, 34737];
/// GeoDoubleParams.
const DOUBLE_PARAMS: u16 = 34736;
/// The GeoDoubleParams GDAL writes for a WGS 84 grid: the ellipsoid's inverse flattening
/// and semi-major axis.
const WGS84_DOUBLES: [f64; 2] = [298.257223563, 6378137.0];
/// A hole of a [`TEMPLATES`] entry: the value is in the stream.
const HOLE: Option<u16> = None;
/// The GeoKey directories GDAL writes for a geographic grid (model type 2; raster type,
/// geographic type and citation length in the stream) and a projected one (model type
/// 1; raster type, citation lengths and projected type in the stream), key by key.
const TEMPLATES: [[[Option<u16>; 4]; 8]; 2] = {
    const fn k(v: [u16; 4]) -> [Option<u16>; 4] {
        [Some(v[0]), Some(v[1]), Some(v[2]), Some(v[3])]
    }
    [
        [
            k([1, 1, 0, 7]),
            k([1024, 0, 1, 2]),
            [Some(1025), Some(0), Some(1), HOLE],
            [Some(2048), Some(0), Some(1), HOLE],
            [Some(2049), Some(34737), HOLE, Some(0)],
            k([2054, 0, 1, 9102]),
            k([2057, 34736, 1, 1]),
            k([2059, 34736, 1, 0]),
        ],
        [
            k([1, 1, 0, 7]),
            k([1024, 0, 1, 1]),
            [Some(1025), Some(0), Some(1), HOLE],
            [Some(1026), Some(34737), HOLE, Some(0)],
            [Some(2049), Some(34737), HOLE, HOLE],
            k([2054, 0, 1, 9102]),
            [Some(3072), Some(0), Some(1), HOLE],
            k([3076, 0, 1, 9001]),
        ],
    ]
};

/// Template `t` with its holes filled by `holes` in order (the inverse of [`fill_of`]).
fn filled(t: &[[Option<u16>; 4]; 8], holes: &[u16]) -> Vec<u16> {
    let mut holes = holes.iter().copied();
    t.iter()
        .flatten()
        .map(|x| x.or_else(|| holes.next()).unwrap_or(0))
        .collect()
}

/// The holes of template `t` that `v` fills, if `v` is the template with its holes filled.
fn fill_of(t: &[[Option<u16>; 4]; 8], v: &[u16]) -> Option<Vec<u16>> {
    if v.len() != 32 {
        return None;
    }
    let mut holes = Vec::new();
    for (want, got) in t.iter().flatten().zip(v) {
        match want {
            Some(w) if w != got => return None,
            Some(_) => {}
            None => holes.push(*got),
        }
    }
    Some(holes)
}

/// Version 7's coding of `tags`.
pub(crate) fn encode_keyed(tags: &[GeoTag]) -> Vec<u8> {
    // The entries: a tag, or a set of tags in a row coded as one.
    let mut entries: Vec<(usize, Option<Set>)> = Vec::new();
    let mut i = 0;
    while i < tags.len() {
        let set = set_at(&tags[i..]);
        entries.push((i, set));
        i += set.map_or(1, Set::tags);
    }
    let mut w = Writer::default();
    w.varint(entries.len() as u64);
    for (i, set) in entries {
        match set {
            Some(Set::Wgs84 { raster_type }) => {
                w.u8(WGS84_SET);
                w.varint(raster_type.into());
                continue;
            }
            Some(Set::Utm {
                raster_type,
                projected,
            }) => {
                w.u8(UTM_SET);
                w.varint(raster_type.into());
                w.varint(u64::from(projected - 32600));
                continue;
            }
            Some(Set::Placement { q, x, y }) => {
                w.u8(PLACEMENT);
                w.varint(q);
                w.varint(super::bytes::zigzag(x));
                w.varint(super::bytes::zigzag(y));
                continue;
            }
            None => {}
        }
        let t = &tags[i];
        let kind = match &t.value {
            TagValue::Shorts(_) => 1,
            TagValue::Doubles(_) => 2,
            TagValue::Ascii(_) => 3,
        };
        match KNOWN.iter().position(|&k| k == (t.code, kind)) {
            Some(i) => w.u8(i as u8),
            None => {
                w.u8(OTHER);
                w.u16(t.code);
                w.u8(kind);
            }
        }
        match &t.value {
            TagValue::Shorts(v) => {
                w.varint(v.len() as u64);
                if t.code == KEY_DIRECTORY {
                    // 2 + t: template t with its holes; 1: the keys coded by their
                    // structure; 0: a plain list.
                    if let Some((i, holes)) = TEMPLATES
                        .iter()
                        .enumerate()
                        .find_map(|(i, t)| fill_of(t, v).map(|h| (i, h)))
                    {
                        w.u8(2 + i as u8);
                        for h in holes {
                            w.varint(h.into());
                        }
                        continue;
                    }
                    let keyed =
                        v.len() >= 4 && v.len() % 4 == 0 && usize::from(v[3]) == v.len() / 4 - 1;
                    w.u8(keyed.into());
                    if keyed {
                        for &x in &v[..3] {
                            w.varint(x.into());
                        }
                        let mut last = 0i64;
                        for key in v[4..].chunks_exact(4) {
                            let id = i64::from(key[0]);
                            let step = id - last;
                            w.varint(((step << 1) ^ (step >> 63)) as u64);
                            last = id;
                            let at = LOCATIONS.iter().position(|&l| l == key[1]);
                            let loc = at.map_or(3, |i| i as u64 + 1);
                            w.varint(u64::from(key[2]) << 2 | if key[1] == 0 { 0 } else { loc });
                            if loc == 3 && key[1] != 0 {
                                w.varint(key[1].into());
                            }
                            w.varint(key[3].into());
                        }
                        continue;
                    }
                }
                for &x in v {
                    w.varint(x.into());
                }
            }
            TagValue::Doubles(v) => {
                w.varint(v.len() as u64);
                if t.code == DOUBLE_PARAMS {
                    // 1: GDAL's WGS 84 ellipsoid; 0: the values follow.
                    let wgs84 = v.len() == 2
                        && v.iter()
                            .zip(WGS84_DOUBLES)
                            .all(|(a, b)| a.to_bits() == b.to_bits());
                    w.u8(wgs84.into());
                    if wgs84 {
                        continue;
                    }
                }
                for &x in v {
                    w.number7(x);
                }
            }
            TagValue::Ascii(a) => {
                w.varint(a.len() as u64);
                w.bytes(a.as_bytes());
            }
        }
    }
    w.buf
}

/// Tags in a row that the keyed coding writes as one entry.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Set {
    /// [`WGS84_SET`], with the raster type (GTRasterTypeGeoKey) of its directory.
    Wgs84 { raster_type: u16 },
    /// [`PLACEMENT`]: the unit's fraction `q` and the tiepoint's `x` and `y` in halves of
    /// a cell.
    Placement { q: u64, x: i64, y: i64 },
    /// [`UTM_SET`], with the raster type and the projected type of its directory.
    Utm { raster_type: u16, projected: u16 },
}

/// GDAL's citations of a WGS 84 / UTM projected type (`None` for another type): the
/// projection's (ending in `|`) and the whole.
fn utm_citation(projected: u16) -> Option<(String, String)> {
    let (zone, hemisphere) = match projected {
        32601..=32660 => (projected - 32600, 'N'),
        32701..=32760 => (projected - 32700, 'S'),
        _ => return None,
    };
    let first = format!("WGS 84 / UTM zone {zone}{hemisphere}|");
    let whole = format!("{first}{WGS84_CITATION}");
    Some((first, whole))
}

impl Set {
    /// The tags it holds.
    fn tags(self) -> usize {
        match self {
            Set::Wgs84 { .. } => 3,
            Set::Placement { .. } | Set::Utm { .. } => 2,
        }
    }

    /// Its tags, as [`set_at`] found them.
    fn expand(self) -> Vec<GeoTag> {
        match self {
            Set::Wgs84 { raster_type } => {
                vec![
                    GeoTag {
                        code: KEY_DIRECTORY,
                        value: TagValue::Shorts(filled(&TEMPLATES[0], &[raster_type, 4326, 7])),
                    },
                    GeoTag {
                        code: DOUBLE_PARAMS,
                        value: TagValue::Doubles(WGS84_DOUBLES.to_vec()),
                    },
                    GeoTag {
                        code: ASCII_PARAMS,
                        value: TagValue::Ascii(WGS84_CITATION.into()),
                    },
                ]
            }
            Set::Utm {
                raster_type,
                projected,
            } => {
                let (first, whole) = utm_citation(projected).unwrap_or_default();
                let n = first.len() as u16;
                let holes = [raster_type, n, WGS84_CITATION.len() as u16, n, projected];
                vec![
                    GeoTag {
                        code: KEY_DIRECTORY,
                        value: TagValue::Shorts(filled(&TEMPLATES[1], &holes)),
                    },
                    GeoTag {
                        code: ASCII_PARAMS,
                        value: TagValue::Ascii(whole),
                    },
                ]
            }
            Set::Placement { q, x, y } => {
                let (s, half) = (1.0 / q as f64, 2.0 * q as f64);
                vec![
                    GeoTag {
                        code: PIXEL_SCALE,
                        value: TagValue::Doubles(vec![s, s, 0.0]),
                    },
                    GeoTag {
                        code: TIEPOINT,
                        value: TagValue::Doubles(vec![
                            0.0,
                            0.0,
                            0.0,
                            x as f64 / half,
                            y as f64 / half,
                            0.0,
                        ]),
                    },
                ]
            }
        }
    }
}

/// The set that begins `tags`, if one does: the tags it would give back are these, bit
/// for bit.
fn set_at(tags: &[GeoTag]) -> Option<Set> {
    let same = |set: Set| {
        let back = set.expand();
        let n = back.len();
        (tags.len() >= n
            && back.iter().zip(&tags[..n]).all(|(a, b)| {
                a.code == b.code
                    && match (&a.value, &b.value) {
                        (TagValue::Doubles(x), TagValue::Doubles(y)) => {
                            x.len() == y.len()
                                && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())
                        }
                        (x, y) => x == y,
                    }
            }))
        .then_some(set)
    };
    match (&tags.first()?.code, &tags.first()?.value) {
        (&KEY_DIRECTORY, TagValue::Shorts(v)) => {
            if let Some(holes) = fill_of(&TEMPLATES[0], v) {
                return same(Set::Wgs84 {
                    raster_type: *holes.first()?,
                });
            }
            let holes = fill_of(&TEMPLATES[1], v)?;
            let projected = *holes.get(4)?;
            utm_citation(projected)?;
            same(Set::Utm {
                raster_type: holes[0],
                projected,
            })
        }
        (&PIXEL_SCALE, TagValue::Doubles(v)) => {
            let t = match &tags.get(1)?.value {
                TagValue::Doubles(t) if t.len() == 6 => t,
                _ => return None,
            };
            let s = *v.first()?;
            if !(s > 0.0 && s <= 1.0) {
                return None;
            }
            let q = (1.0 / s).round();
            let half = 2.0 * q;
            let whole = |v: f64| {
                let n = (v * half).round();
                (n.abs() < (1u64 << 52) as f64).then_some(n as i64)
            };
            if !(1.0..=(1u64 << 24) as f64).contains(&q) {
                return None;
            }
            same(Set::Placement {
                q: q as u64,
                x: whole(t[3])?,
                y: whole(t[4])?,
            })
        }
        _ => None,
    }
}

/// Decodes the keyed coding.
pub(crate) fn decode_keyed(data: &[u8]) -> Result<Vec<GeoTag>> {
    let mut r = Reader::new(data, "georeferencing");
    let count = r.varint()?;
    // Each tag takes at least 2 bytes.
    if count > (data.len() / 2) as u64 {
        return Err(Error::corrupt("georeferencing: more tags than bytes"));
    }
    let short = |r: &mut Reader| {
        u16::try_from(r.varint()?).map_err(|_| Error::corrupt("georeferencing value past u16"))
    };
    let mut tags = Vec::with_capacity(count as usize);
    for _ in 0..count {
        let (code, kind) = match r.u8()? {
            OTHER => (r.u16()?, r.u8()?),
            WGS84_SET => {
                let raster_type = short(&mut r)?;
                tags.extend(Set::Wgs84 { raster_type }.expand());
                continue;
            }
            UTM_SET => {
                let raster_type = short(&mut r)?;
                let projected = r
                    .varint()?
                    .checked_add(32600)
                    .and_then(|p| u16::try_from(p).ok())
                    .filter(|&p| utm_citation(p).is_some())
                    .ok_or_else(|| Error::corrupt("georeferencing: not a UTM zone"))?;
                tags.extend(
                    Set::Utm {
                        raster_type,
                        projected,
                    }
                    .expand(),
                );
                continue;
            }
            PLACEMENT => {
                let q = r.varint()?;
                if !(1..=1 << 24).contains(&q) {
                    return Err(Error::corrupt(format!("georeferencing: cell of 1/{q}")));
                }
                let mut half = || -> Result<i64> {
                    let v = super::bytes::unzigzag(r.varint()?);
                    if v.unsigned_abs() >= 1 << 52 {
                        return Err(Error::corrupt("georeferencing: tiepoint past 2^52"));
                    }
                    Ok(v)
                };
                let (x, y) = (half()?, half()?);
                tags.extend(Set::Placement { q, x, y }.expand());
                continue;
            }
            i => *KNOWN
                .get(usize::from(i))
                .ok_or_else(|| Error::corrupt(format!("georeferencing tag index {i} unknown")))?,
        };
        let n = r.varint()?;
        // The key directory's coding (0 plain, 1 keyed, 2 + t template t), the double
        // parameters' (0 plain, 1 WGS 84's).
        let coding = match (kind, code) {
            (1, KEY_DIRECTORY) | (2, DOUBLE_PARAMS) => r.u8()?,
            _ => 0,
        };
        let most = if kind == 1 {
            2 + TEMPLATES.len() as u8
        } else {
            2
        };
        if coding >= most {
            return Err(Error::corrupt(format!(
                "georeferencing: coding {coding} of tag {code}"
            )));
        }
        if coding >= 2 {
            let t = &TEMPLATES[usize::from(coding - 2)];
            if n != 32 {
                return Err(Error::corrupt("georeferencing: a template's length"));
            }
            let v = t
                .iter()
                .flatten()
                .map(|x| x.map_or_else(|| short(&mut r), Ok))
                .collect::<Result<_>>()?;
            tags.push(GeoTag {
                code,
                value: TagValue::Shorts(v),
            });
            continue;
        }
        if kind == 2 && coding == 1 {
            if n != 2 {
                return Err(Error::corrupt("georeferencing: WGS 84's doubles are two"));
            }
            tags.push(GeoTag {
                code,
                value: TagValue::Doubles(WGS84_DOUBLES.to_vec()),
            });
            continue;
        }
        let keyed = kind == 1 && coding == 1;
        // Every value takes at least a byte, every key of a keyed directory three.
        let least = if keyed { n / 4 * 3 } else { n };
        if least > r.remaining() as u64 {
            return Err(Error::corrupt("georeferencing tag too long"));
        }
        let n = n as usize;
        let value = match kind {
            1 => {
                if keyed {
                    if n < 4 || n % 4 != 0 {
                        return Err(Error::corrupt("georeferencing: key directory length"));
                    }
                    let mut v = Vec::with_capacity(n);
                    for _ in 0..3 {
                        v.push(short(&mut r)?);
                    }
                    v.push(
                        u16::try_from(n / 4 - 1)
                            .map_err(|_| Error::corrupt("georeferencing: key count"))?,
                    );
                    let mut last = 0i64;
                    for _ in 1..n / 4 {
                        let z = r.varint()?;
                        let id = last + ((z >> 1) as i64 ^ -((z & 1) as i64));
                        last = id;
                        let packed = r.varint()?;
                        let loc = match packed & 3 {
                            0 => 0,
                            3 => short(&mut r)?,
                            l => LOCATIONS[(l - 1) as usize],
                        };
                        let cnt = u16::try_from(packed >> 2)
                            .map_err(|_| Error::corrupt("georeferencing value past u16"))?;
                        let id = u16::try_from(id)
                            .map_err(|_| Error::corrupt("georeferencing key id past u16"))?;
                        v.extend([id, loc, cnt, short(&mut r)?]);
                    }
                    TagValue::Shorts(v)
                } else {
                    TagValue::Shorts((0..n).map(|_| short(&mut r)).collect::<Result<_>>()?)
                }
            }
            2 => TagValue::Doubles((0..n).map(|_| r.number7()).collect::<Result<_>>()?),
            3 => ascii(&mut r, n)?,
            k => return Err(unknown_kind(k)),
        };
        tags.push(GeoTag { code, value });
    }
    finished(&r, tags)
}

#[cfg(feature = "research")]
/// The `GEOR` coding of `tags` (refused past its 16-bit tag count and 32-bit lengths).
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

#[cfg(feature = "research")]
/// Decodes a `GEOR` section.
pub(crate) fn decode_georef(data: &[u8]) -> Result<Vec<GeoTag>> {
    let mut r = Reader::new(data, "georeferencing");
    let count: u64 = r.u16()?.into();
    // Each tag takes at least 7 bytes.
    if count > (data.len() / 7) as u64 {
        return Err(Error::corrupt("georeferencing: more tags than bytes"));
    }
    let mut tags = Vec::with_capacity(count as usize);
    for _ in 0..count {
        let code = r.u16()?;
        let kind = r.u8()?;
        let n: u64 = r.u32()?.into();
        // Every value takes at least a byte.
        if n > r.remaining() as u64 {
            return Err(Error::corrupt("georeferencing tag too long"));
        }
        let value = match kind {
            1 => TagValue::Shorts((0..n).map(|_| r.u16()).collect::<Result<_>>()?),
            2 => TagValue::Doubles((0..n).map(|_| r.f64()).collect::<Result<_>>()?),
            3 => ascii(&mut r, n as usize)?,
            k => return Err(unknown_kind(k)),
        };
        tags.push(GeoTag { code, value });
    }
    finished(&r, tags)
}

/// An ASCII tag's `n` bytes.
fn ascii(r: &mut Reader, n: usize) -> Result<TagValue> {
    String::from_utf8(r.take(n)?.to_vec())
        .map(TagValue::Ascii)
        .map_err(|_| Error::corrupt("georeferencing text is not UTF-8"))
}

fn unknown_kind(k: u8) -> Error {
    Error::corrupt(format!("georeferencing tag kind {k} unknown"))
}

/// `tags`, once `r` has nothing left.
fn finished(r: &Reader, tags: Vec<GeoTag>) -> Result<Vec<GeoTag>> {
    if r.remaining() != 0 {
        return Err(Error::corrupt("georeferencing: trailing bytes"));
    }
    Ok(tags)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(feature = "research")]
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
        for cut in 0..e.len() {
            assert!(decode_georef(&e[..cut]).is_err(), "cut at {cut}");
        }
        let k = encode_keyed(&tags);
        assert_eq!(decode_keyed(&k).unwrap(), tags);
        assert!(k.len() < e.len());
    }

    /// The five tags GDAL writes for a geographic grid (`tiles400/hill1.tif`'s).
    fn gdal_geographic() -> Vec<GeoTag> {
        vec![
            GeoTag {
                code: 33550,
                value: TagValue::Doubles(vec![0.0008333333333333334, 0.0008333333333333334, 0.0]),
            },
            GeoTag {
                code: 33922,
                value: TagValue::Doubles(vec![0.0, 0.0, 0.0, 9.11625, 50.66708333333333, 0.0]),
            },
            GeoTag {
                code: 34735,
                value: TagValue::Shorts(vec![
                    1, 1, 0, 7, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326, 2049, 34737, 7, 0,
                    2054, 0, 1, 9102, 2057, 34736, 1, 1, 2059, 34736, 1, 0,
                ]),
            },
            GeoTag {
                code: 34736,
                value: TagValue::Doubles(vec![298.257223563, 6378137.0]),
            },
            GeoTag {
                code: 34737,
                value: TagValue::Ascii("WGS 84|".into()),
            },
        ]
    }

    /// Bytes of [`gdal_geographic`] in the keyed coding: two sets (placement, WGS 84)
    /// of one entry each (44 bytes tag by tag).
    const KEYED_GDAL_GEOGRAPHIC: usize = 12;

    #[cfg(feature = "research")]
    #[test]
    fn keyed_tags_round_trip_in_fewer_bytes() {
        let tags = gdal_geographic();
        let k = encode_keyed(&tags);
        assert_eq!(decode_keyed(&k).unwrap(), tags);
        let e = encode_georef(&tags).unwrap();
        assert!(
            k.len() == KEYED_GDAL_GEOGRAPHIC && e.len() == 196,
            "{} against {}",
            k.len(),
            e.len()
        );
        // GDAL's projected directory (`tiles400/mtn3.tif`'s) fills the other template;
        // near misses of both (another model type, one key more) take the keyed coding.
        let utm = vec![
            1, 1, 0, 7, 1024, 0, 1, 1, 1025, 0, 1, 1, 1026, 34737, 22, 0, 2049, 34737, 7, 22, 2054,
            0, 1, 9102, 3072, 0, 1, 32611, 3076, 0, 1, 9001,
        ];
        let mut geo_as_projected = utm.clone();
        geo_as_projected[7] = 2;
        let mut longer = utm.clone();
        longer[3] = 8;
        longer.extend([4096, 0, 1, 5773]);
        for (v, flag) in [(utm, 3), (geo_as_projected, 1), (longer, 1)] {
            let t = vec![GeoTag {
                code: 34735,
                value: TagValue::Shorts(v),
            }];
            let k = encode_keyed(&t);
            assert_eq!((k[3], decode_keyed(&k).unwrap()), (flag, t));
        }
        for cut in 0..k.len() {
            assert!(decode_keyed(&k[..cut]).is_err(), "cut at {cut}");
        }
        // A directory that is not one (a key count that disagrees), keys out of order, a
        // location of its own, an unknown tag and kinds other than the usual: all kept.
        let odd = vec![
            GeoTag {
                code: 34735,
                value: TagValue::Shorts(vec![1, 1, 1, 5, 3072, 0, 1, 32611]),
            },
            GeoTag {
                code: 34735,
                value: TagValue::Shorts(vec![1, 1, 1, 2, 3072, 0, 1, 32611, 1024, 33000, 2, 7]),
            },
            GeoTag {
                code: 42113,
                value: TagValue::Ascii("-9999".into()),
            },
            GeoTag {
                code: 33550,
                value: TagValue::Shorts(vec![3, 65535]),
            },
            GeoTag {
                code: 34264,
                value: TagValue::Doubles(vec![-0.0, f64::NAN, 1e300, -120.25]),
            },
        ];
        round_trip(&odd);
        // A key coding past the templates, a template on a directory of another length,
        // a double coding other than 0 or 1, a tag index past the known ones.
        let mut bad = encode_keyed(&odd[1..2]);
        assert_eq!(bad[3], 1);
        bad[3] = 4;
        assert!(decode_keyed(&bad).is_err());
        bad[3] = 2;
        assert!(decode_keyed(&bad).is_err());
        let mut bad = encode_keyed(&tags[3..4]);
        assert_eq!(bad[3], 1);
        bad[3] = 2;
        assert!(decode_keyed(&bad).is_err());
        assert!(decode_keyed(&[1, 9, 0]).is_err());
        assert_eq!(decode_keyed(&[0]).unwrap(), vec![]);
    }

    /// `tags` back from the keyed coding bit for bit, and the coding's size.
    fn round_trip(tags: &[GeoTag]) -> usize {
        let k = encode_keyed(tags);
        let back = decode_keyed(&k).unwrap();
        assert_eq!(back.len(), tags.len());
        for (a, b) in back.iter().zip(tags) {
            assert_eq!(a.code, b.code);
            match (&a.value, &b.value) {
                (TagValue::Doubles(x), TagValue::Doubles(y)) => assert_eq!(
                    x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    y.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                ),
                (x, y) => assert_eq!(x, y),
            }
        }
        k.len()
    }

    #[test]
    fn sets_of_tags_come_back_bit_for_bit_or_are_coded_tag_by_tag() {
        let tags = gdal_geographic();
        // Each set alone, and in a row.
        assert_eq!(round_trip(&tags), KEYED_GDAL_GEOGRAPHIC);
        assert_eq!(round_trip(&tags[..2]), 10);
        assert_eq!(round_trip(&tags[2..]), 3);
        // West of Greenwich (`voids/N22W160.tif`'s, GDAL-written) and south of the
        // equator: negative halves of a cell; one arc second (1/3600) and 15 (1/240).
        for (s, x, y) in [
            (1.0 / 1200.0, -160.00041666666667, 23.000416666666666),
            (1.0 / 3600.0, -518_401.0 / 7200.0, -158_399.0 / 7200.0),
            (1.0 / 240.0, 69.0, 43.5),
        ] {
            let mut t = tags.clone();
            t[0].value = TagValue::Doubles(vec![s, s, 0.0]);
            t[1].value = TagValue::Doubles(vec![0.0, 0.0, 0.0, x, y, 0.0]);
            let n = round_trip(&t);
            assert!(n <= 14, "{s} {x} {y}: {n} bytes");
        }
        // Near misses keep every value: a tiepoint off the half-cell grid, unequal
        // scales, a -0.0, a scale past a unit, a tiepoint not at the raster's origin,
        // another citation, the sets' tags apart or out of order.
        let near: [fn(&mut Vec<GeoTag>); 8] = [
            |t| t[1].value = TagValue::Doubles(vec![0.0, 0.0, 0.0, 9.116251, 50.5, 0.0]),
            |t| {
                t[0].value = TagValue::Doubles(vec![1.0 / 1200.0, 1.0 / 1201.0, 0.0]);
            },
            |t| t[1].value = TagValue::Doubles(vec![0.0, 0.0, -0.0, 9.11625, 50.5, 0.0]),
            |t| t[0].value = TagValue::Doubles(vec![30.0, 30.0, 0.0]),
            |t| t[1].value = TagValue::Doubles(vec![0.5, 0.5, 0.0, 9.11625, 50.5, 0.0]),
            |t| t[4].value = TagValue::Ascii("WGS 84 / geographic|".into()),
            |t| t.swap(0, 1),
            |t| t.swap(2, 3),
        ];
        for (i, f) in near.iter().enumerate() {
            let mut t = tags.clone();
            f(&mut t);
            let n = round_trip(&t);
            assert!(n > KEYED_GDAL_GEOGRAPHIC, "near miss {i}: {n} bytes");
        }
        // A set's entry damaged: a cell of 1/0 or past 2^24, a tiepoint past 2^52, cut.
        let k = encode_keyed(&tags[..2]);
        assert_eq!(k[1], PLACEMENT);
        assert!(decode_keyed(&[1, PLACEMENT, 0, 0, 0]).is_err());
        let mut w = Writer::default();
        w.varint(1);
        w.u8(PLACEMENT);
        w.varint((1 << 24) + 1);
        w.varint(0);
        w.varint(0);
        assert!(decode_keyed(&w.buf).is_err());
        let mut w = Writer::default();
        w.varint(1);
        w.u8(PLACEMENT);
        w.varint(1200);
        w.varint(super::super::bytes::zigzag(1 << 52));
        w.varint(0);
        assert!(decode_keyed(&w.buf).is_err());
        for cut in 1..k.len() {
            assert!(decode_keyed(&k[..cut]).is_err(), "cut at {cut}");
        }
        assert!(decode_keyed(&[1, WGS84_SET]).is_err());
    }

    #[test]
    fn gdal_utm_citations_are_one_entry() {
        // `tiles400/mtn3.tif`'s directory and citation (zone 11 north), and a southern
        // zone of one digit.
        let utm = |p: u16, n: u16, text: &str| {
            vec![
                GeoTag {
                    code: 34735,
                    value: TagValue::Shorts(vec![
                        1, 1, 0, 7, 1024, 0, 1, 1, 1025, 0, 1, 1, 1026, 34737, n, 0, 2049, 34737,
                        7, n, 2054, 0, 1, 9102, 3072, 0, 1, p, 3076, 0, 1, 9001,
                    ]),
                },
                GeoTag {
                    code: 34737,
                    value: TagValue::Ascii(text.into()),
                },
            ]
        };
        let mtn3 = utm(32611, 22, "WGS 84 / UTM zone 11N|WGS 84|");
        assert_eq!(round_trip(&mtn3), 4);
        assert_eq!(
            round_trip(&utm(32707, 21, "WGS 84 / UTM zone 7S|WGS 84|")),
            4
        );
        // Another datum's zone, a citation GDAL would not write, lengths that disagree:
        // tag by tag.
        for t in [
            utm(26915, 22, "NAD83 / UTM zone 15N|NAD83|"),
            utm(32611, 22, "WGS 84 / UTM zone 11N|WGS84|"),
            utm(32611, 21, "WGS 84 / UTM zone 11N|WGS 84|"),
        ] {
            assert!(round_trip(&t) > 10);
        }
        // Not a zone: refused.
        assert!(decode_keyed(&[1, UTM_SET, 1, 61]).is_err());
        assert!(decode_keyed(&[1, UTM_SET, 1, 100]).is_err());
        assert!(decode_keyed(&[1, UTM_SET, 1, 11]).is_ok());
    }
}
