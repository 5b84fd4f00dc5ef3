//! The metadata section (`META`) of a format-1 file: keyed entries a decoder may skip
//! (`docs/format.md`, *META*). None of them changes the decoded grid.

use super::bytes::{Reader, Writer};
use crate::error::{Error, Result};

/// Key: the encoder's release, three LEB128s (major, minor, patch) of odetlap's version.
const KEY_ENCODER: u64 = 1;
/// Key: the effort level the encoder ran at, one byte.
const KEY_EFFORT: u64 = 2;
/// Key: the error bound asked, a number 7.
const KEY_MAX_ERROR_ASKED: u64 = 3;
/// Key: the RMS target asked, a number 7.
const KEY_MAX_RMS_ASKED: u64 = 4;
/// Key: the largest error the encoder measured on the decoded grid, an `f32` rounded up.
const KEY_MAX_ERROR: u64 = 5;
/// Key: the RMS error the encoder measured on the decoded grid, an `f32`.
const KEY_RMS: u64 = 6;
/// Key: a tag of the caller's: LEB128 length of the key, the key and the value, UTF-8.
const KEY_TAG: u64 = 7;

/// What a file's metadata section holds. Every field is optional; a decoder that meets a
/// key it does not know skips it.
///
/// ```
/// use odetlap::{compress, inspect, Config, Grid, Target};
///
/// let grid = Grid::from_fn(40, 40, |r, c| ((r * r + c) % 17) as f64);
/// let file = compress(&grid, &Config::new(Target::MaxError(1.5))?)?;
/// let m = inspect(&file)?.metadata;
/// assert_eq!(m.max_error_asked, Some(1.5));
/// assert!(m.max_error.unwrap() <= 1.5 && m.rms.unwrap() <= m.max_error.unwrap());
/// assert!(m.encoder.is_some() && !m.is_empty());
/// assert!(odetlap::Metadata::default().is_empty());
/// # Ok::<(), odetlap::Error>(())
/// ```
#[non_exhaustive]
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Metadata {
    /// The release of odetlap that wrote the file (major, minor, patch).
    pub encoder: Option<(u64, u64, u64)>,
    /// The effort level the encoder ran at.
    pub effort: Option<u8>,
    /// The error bound asked (every valid cell within it), if one was.
    pub max_error_asked: Option<f64>,
    /// The RMS target asked, if one was.
    pub max_rms_asked: Option<f64>,
    /// The largest error over the valid cells of the decoded grid, as the encoder
    /// measured it, rounded up to an `f32` (never below the true one).
    pub max_error: Option<f64>,
    /// The RMS error over the valid cells of the decoded grid, as the encoder measured
    /// it, rounded to an `f32`.
    pub rms: Option<f64>,
    /// The caller's own tags (key, value), in the order given.
    pub tags: Vec<(String, String)>,
}

/// This release's version as the encoder entry holds it.
pub(crate) fn this_release() -> (u64, u64, u64) {
    let mut parts = env!("CARGO_PKG_VERSION")
        .split(['.', '-', '+'])
        .map(|p| p.parse::<u64>().unwrap_or(0));
    let mut next = || parts.next().unwrap_or(0);
    (next(), next(), next())
}

/// `x` as an `f32` never below it (errors are not negative).
fn f32_up(x: f64) -> f32 {
    let mut v = x as f32;
    if f64::from(v) < x {
        // The next f32 up (`f32::next_up` needs Rust 1.86).
        v = f32::from_bits(v.to_bits() + 1);
    }
    v
}

impl Metadata {
    /// Whether it holds nothing (no section is written for it).
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// These entries with `more`'s over them: each field `more` holds replaces this
    /// one's; its tags are added after these.
    pub(crate) fn merged(mut self, more: &Metadata) -> Self {
        self.encoder = more.encoder.or(self.encoder);
        self.effort = more.effort.or(self.effort);
        self.max_error_asked = more.max_error_asked.or(self.max_error_asked);
        self.max_rms_asked = more.max_rms_asked.or(self.max_rms_asked);
        self.max_error = more.max_error.or(self.max_error);
        self.rms = more.rms.or(self.rms);
        self.tags.extend(more.tags.iter().cloned());
        self
    }

    /// The section's payload: per entry the LEB128 key, the LEB128 length of its value
    /// and the value, in key order, tags last, to the section's end.
    pub(crate) fn encode(&self) -> Vec<u8> {
        let mut entries: Vec<(u64, Vec<u8>)> = Vec::new();
        let mut entry = |key: u64, f: &dyn Fn(&mut Writer)| {
            let mut w = Writer::default();
            f(&mut w);
            entries.push((key, w.buf));
        };
        if let Some((a, b, c)) = self.encoder {
            entry(KEY_ENCODER, &|w| {
                w.varint(a);
                w.varint(b);
                w.varint(c);
            });
        }
        if let Some(e) = self.effort {
            entry(KEY_EFFORT, &|w| w.u8(e));
        }
        if let Some(e) = self.max_error_asked {
            entry(KEY_MAX_ERROR_ASKED, &|w| w.number7(e));
        }
        if let Some(e) = self.max_rms_asked {
            entry(KEY_MAX_RMS_ASKED, &|w| w.number7(e));
        }
        if let Some(e) = self.max_error {
            entry(KEY_MAX_ERROR, &|w| w.bytes(&f32_up(e).to_le_bytes()));
        }
        if let Some(e) = self.rms {
            entry(KEY_RMS, &|w| w.bytes(&(e as f32).to_le_bytes()));
        }
        for (k, v) in &self.tags {
            entry(KEY_TAG, &|w| {
                w.varint(k.len() as u64);
                w.bytes(k.as_bytes());
                w.bytes(v.as_bytes());
            });
        }
        let mut w = Writer::default();
        for (key, value) in entries {
            w.varint(key);
            w.varint(value.len() as u64);
            w.bytes(&value);
        }
        w.buf
    }

    /// Reads a section's payload; keys it does not know are skipped.
    ///
    /// # Errors
    /// [`Error::Corrupt`] for an entry that runs past the section, a known key twice
    /// (tags may repeat) or a value its key cannot hold.
    pub(crate) fn decode(payload: &[u8]) -> Result<Self> {
        let mut r = Reader::new(payload, "metadata");
        let mut m = Metadata::default();
        let mut seen: Vec<u64> = Vec::new();
        while r.remaining() > 0 {
            let key = r.varint()?;
            let len = usize::try_from(r.varint()?).unwrap_or(usize::MAX);
            let value = r.take(len)?;
            if key != KEY_TAG {
                if seen.contains(&key) {
                    return Err(Error::corrupt(format!("metadata: key {key} twice")));
                }
                seen.push(key);
            }
            let mut v = Reader::new(value, "metadata entry");
            let f32_of = |v: &mut Reader| -> Result<f64> {
                Ok(f64::from(f32::from_le_bytes(
                    v.take(4)?.try_into().expect("4 bytes"),
                )))
            };
            match key {
                KEY_ENCODER => m.encoder = Some((v.varint()?, v.varint()?, v.varint()?)),
                KEY_EFFORT => m.effort = Some(v.u8()?),
                KEY_MAX_ERROR_ASKED => m.max_error_asked = Some(v.number7()?),
                KEY_MAX_RMS_ASKED => m.max_rms_asked = Some(v.number7()?),
                KEY_MAX_ERROR => m.max_error = Some(f32_of(&mut v)?),
                KEY_RMS => m.rms = Some(f32_of(&mut v)?),
                KEY_TAG => {
                    let n = usize::try_from(v.varint()?).unwrap_or(usize::MAX);
                    let k = v.take(n)?;
                    let rest = v.take(v.remaining())?;
                    let text = |b: &[u8]| {
                        String::from_utf8(b.to_vec())
                            .map_err(|_| Error::corrupt("metadata: a tag that is not UTF-8"))
                    };
                    m.tags.push((text(k)?, text(rest)?));
                }
                // A key of a later revision: skipped.
                _ => continue,
            }
            if v.remaining() != 0 {
                return Err(Error::corrupt(format!(
                    "metadata: {} bytes after the value of key {key}",
                    v.remaining()
                )));
            }
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_round_trip_and_unknown_keys_are_skipped() {
        let m = Metadata {
            encoder: Some((0, 1, 0)),
            effort: Some(5),
            max_error_asked: Some(0.5),
            max_rms_asked: Some(2.25),
            max_error: Some(0.49),
            rms: Some(0.2),
            tags: vec![
                ("source".into(), "SRTM 3″".into()),
                ("source".into(), String::new()),
            ],
        };
        let back = Metadata::decode(&m.encode()).unwrap();
        assert_eq!(back.tags, m.tags);
        assert_eq!((back.encoder, back.effort), (m.encoder, m.effort));
        assert_eq!(back.max_error_asked, Some(0.5));
        // The largest error is never understated; the RMS within an f32's rounding.
        assert!(back.max_error.unwrap() >= 0.49 && back.max_error.unwrap() < 0.49 + 1e-7);
        assert!((back.rms.unwrap() - 0.2).abs() < 1e-8);
        // An entry of a key this release does not know, before the others: skipped.
        let mut w = Writer::default();
        w.varint(99);
        w.varint(3);
        w.bytes(&[1, 2, 3]);
        w.varint(KEY_EFFORT);
        w.varint(1);
        w.u8(9);
        assert_eq!(Metadata::decode(&w.buf).unwrap().effort, Some(9));
        assert!(Metadata::default().is_empty());
        assert_eq!(
            Metadata::decode(&Metadata::default().encode()).unwrap(),
            Metadata::default()
        );
    }

    #[test]
    fn damaged_entries_are_corrupt() {
        let m = Metadata {
            encoder: Some((0, 1, 0)),
            max_error_asked: Some(1.0),
            tags: vec![("k".into(), "v".into())],
            ..Metadata::default()
        }
        .encode();
        // Cut inside an entry: an error; between entries: the entries before the cut (the
        // container's length and checksum say where the section ends).
        let ends = [5, 8, m.len()];
        for cut in 0..m.len() {
            let r = Metadata::decode(&m[..cut]);
            if cut == 0 || ends.contains(&cut) {
                assert!(r.is_ok(), "cut at {cut}");
            } else {
                assert!(r.is_err(), "cut at {cut}");
            }
        }
        // A key with no length after it.
        assert!(Metadata::decode(&[m.as_slice(), &[9]].concat()).is_err());
        // A known key twice.
        let mut w = Writer::default();
        for _ in 0..2 {
            w.varint(KEY_EFFORT);
            w.varint(1);
            w.u8(1);
        }
        assert!(Metadata::decode(&w.buf).is_err());
        // A value longer than its key holds.
        let mut w = Writer::default();
        w.varint(KEY_EFFORT);
        w.varint(2);
        w.bytes(&[1, 1]);
        assert!(Metadata::decode(&w.buf).is_err());
        // A tag that is not UTF-8.
        let mut w = Writer::default();
        w.varint(KEY_TAG);
        w.varint(3);
        w.bytes(&[1, 0xff, b'v']);
        assert!(Metadata::decode(&w.buf).is_err());
    }
}
