//! Little-endian byte writer and bounds-checked reader, LEB128 varints, and the
//! bzip2 wrappers. Every read checks the remaining length first; nothing read sizes an
//! allocation that the input has not paid for.

use crate::error::{Error, Result};
#[cfg(feature = "research")]
use std::io::{Read, Write};

#[cfg(feature = "research")]
/// `v` in a field of `bits` bits, or an error naming `what` when it does not fit (a
/// file that cannot hold it is refused, never written wrong).
fn fixed<T: TryFrom<usize>>(v: usize, what: &str, bits: u32) -> Result<T> {
    T::try_from(v).map_err(|_| {
        Error::input(format!(
            "{what} ({v}) does not fit the format's {bits}-bit field"
        ))
    })
}

/// Appends little-endian values to a byte vector.
#[derive(Default)]
pub(crate) struct Writer {
    pub(crate) buf: Vec<u8>,
}

impl Writer {
    pub(crate) fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    #[cfg(feature = "research")]
    /// `v` as a `u16`, refused past its range.
    pub(crate) fn u16_of(&mut self, v: usize, what: &str) -> Result<()> {
        self.u16(fixed(v, what, 16)?);
        Ok(())
    }
    #[cfg(feature = "research")]
    /// `v` as a `u32`, refused past its range.
    pub(crate) fn u32_of(&mut self, v: usize, what: &str) -> Result<()> {
        self.u32(fixed(v, what, 32)?);
        Ok(())
    }
    #[cfg(feature = "research")]
    pub(crate) fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }
    /// An f64 in as few bytes as its value allows: one that holds an integer below 2^52
    /// in size (and is not −0) as the LEB128 of twice its zigzag, any other as the byte 1
    /// and its 8 bytes. Bit-exact for every value, NaN payloads included.
    pub(crate) fn number(&mut self, x: f64) {
        if x.fract() == 0.0 && x.abs() < EXACT && !(x == 0.0 && x.is_sign_negative()) {
            let i = x as i64;
            self.varint(((i << 1) ^ (i >> 63)) as u64 * 2);
        } else {
            self.u8(1);
            self.f64(x);
        }
    }
    /// An f64 in the format's number coding, a superset of [`Self::number`]'s: an integer as
    /// there, else the shortest of a decimal `m / 10^k` (`k` 1 to 15), a ratio `p / q`
    /// (`q` 2 to 2²⁴) and the byte 1 with the value's 8 bytes, the first two only when the
    /// IEEE division gives back the value bit for bit (so every machine decodes it so).
    pub(crate) fn number7(&mut self, x: f64) {
        if x.fract() == 0.0 && x.abs() < EXACT && !(x == 0.0 && x.is_sign_negative()) {
            self.number(x);
            return;
        }
        let mut best: Option<Writer> = None;
        let mut offer = |w: Writer| {
            if best.as_ref().is_none_or(|b| w.buf.len() < b.buf.len()) {
                best = Some(w);
            }
        };
        if let Some((m, k)) = decimal(x) {
            let mut w = Writer::default();
            w.varint(((zigzag(m) << 4 | k) << 2) | 3);
            offer(w);
        }
        if let Some((p, q)) = ratio(x) {
            let mut w = Writer::default();
            w.varint(((zigzag(p) + 1) << 2) | 1);
            w.varint(q);
            offer(w);
        }
        match best {
            Some(w) if w.buf.len() < 9 => self.bytes(&w.buf),
            _ => {
                self.u8(1);
                self.f64(x);
            }
        }
    }
    /// A step code: one LEB128 `u = zigzag(e)·2^12 + m` for `x = m · 2^e` with `m`
    /// from 1 to 4,095 (the smallest such `u`: an integer step below 128 takes a byte,
    /// one of [`short`] at most 3 at any magnitude), or `u = 0` and the value's 8 bytes
    /// for any other `x`. Bit-exact for every value.
    pub(crate) fn step(&mut self, x: f64) {
        match step_parts(x) {
            Some((m, e)) => self.varint((zigzag(e) << STEP_BITS) | m),
            None => {
                self.varint(0);
                self.f64(x);
            }
        }
    }
    /// Unsigned LEB128.
    pub(crate) fn varint(&mut self, mut v: u64) {
        loop {
            let byte = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                self.buf.push(byte);
                return;
            }
            self.buf.push(byte | 0x80);
        }
    }
}

/// Integers below this size are held exactly by an f64 and coded as integers by
/// [`Writer::number`].
const EXACT: f64 = (1u64 << 52) as f64;

/// Largest denominator of a [`Writer::number7`] ratio.
const MAX_DENOMINATOR: u64 = 1 << 24;

pub(crate) fn zigzag(i: i64) -> u64 {
    ((i << 1) ^ (i >> 63)) as u64
}

pub(crate) fn unzigzag(z: u64) -> i64 {
    (z >> 1) as i64 ^ -((z & 1) as i64)
}

/// Powers of ten exact in f64, 10⁰ to 10¹⁵.
const TENS: [f64; 16] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];

/// Significant bits of a short step ([`short`], [`Writer::step`]).
const STEP_BITS: u32 = 12;
/// The bits of an f64's fraction past a short step's [`STEP_BITS`].
const STEP_CUT: u32 = 52 - (STEP_BITS - 1);

/// `x` to [`STEP_BITS`] significant bits (a relative change below 2⁻¹², 0.025%; with
/// `down`, below 2⁻¹¹ and never up: a correction step that must not grow), a value
/// [`Writer::step`] writes in at most 3 bytes at any magnitude from 2⁻²⁴⁴ to 2²⁵⁶ (a
/// grid scaled by a power of two scales its steps exactly). `x` itself when it is not
/// finite, positive and normal. What the encoders store as step codes.
pub(crate) fn short(x: f64, down: bool) -> f64 {
    if !(x.is_normal() && x > 0.0) {
        return x;
    }
    // The bits past the twelfth significant one, cleared (rounded half up unless down;
    // a carry moves into the exponent).
    let bits = x.to_bits();
    let bits = if down {
        bits
    } else {
        bits + (1 << (STEP_CUT - 1))
    };
    let v = f64::from_bits(bits & !((1u64 << STEP_CUT) - 1));
    if v.is_finite() {
        v
    } else {
        x
    }
}

/// The `(m, e)` with `x = m · 2^e`, `m` below 2^[`STEP_BITS`], of the smallest
/// [`Writer::step`] code, if any.
fn step_parts(x: f64) -> Option<(u64, i64)> {
    let bits = x.to_bits();
    if !(x.is_normal() && x > 0.0) || bits & ((1u64 << STEP_CUT) - 1) != 0 {
        return None;
    }
    let exp = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let m = ((bits & ((1u64 << 52) - 1)) | (1u64 << 52)) >> STEP_CUT;
    // Odd, then every shift that keeps it below 2^STEP_BITS: the smallest code wins.
    let (mut m, mut e) = (m, exp - i64::from(STEP_BITS - 1));
    while m % 2 == 0 {
        m /= 2;
        e += 1;
    }
    let code = |m: u64, e: i64| (zigzag(e) << STEP_BITS) | m;
    let mut best = (m, e);
    while m << 1 < 1 << STEP_BITS {
        m <<= 1;
        e -= 1;
        if code(m, e) < code(best.0, best.1) {
            best = (m, e);
        }
    }
    Some(best)
}

/// `2^e` for an `e` of a normal f64, exactly.
fn pow2(e: i64) -> Option<f64> {
    (-1022..=1023)
        .contains(&e)
        .then(|| f64::from_bits(((e + 1023) as u64) << 52))
}

/// The `(m, k)` of the smallest `k` in 1..=15 with `m / 10^k == x` bit for bit (`|m|`
/// below 2⁵²), if any.
fn decimal(x: f64) -> Option<(i64, u64)> {
    // Zeros are integers (−0 is coded raw).
    if !x.is_finite() || x == 0.0 {
        return None;
    }
    (1..16).find_map(|k| {
        let m = (x * TENS[k]).round();
        (m.abs() < EXACT && (m / TENS[k]).to_bits() == x.to_bits()).then_some((m as i64, k as u64))
    })
}

/// The `(p, q)` of the first convergent of `x`'s continued fraction with `q` in
/// 2..=2²⁴ and `p / q == x` bit for bit (`|p|` below 2⁵²), if any.
fn ratio(x: f64) -> Option<(i64, u64)> {
    if !x.is_finite() || x == 0.0 || x.abs() >= EXACT {
        return None;
    }
    // Convergents h/k of x = a0 + 1/(a1 + 1/(a2 + ...)), in f64: the candidates need only
    // be tried, the check is exact.
    let (mut h0, mut h1, mut k0, mut k1) = (1.0f64, x.floor(), 0.0f64, 1.0f64);
    let mut frac = x - x.floor();
    for _ in 0..40 {
        if frac == 0.0 {
            return None;
        }
        let y = 1.0 / frac;
        let a = y.floor();
        frac = y - a;
        let (h2, k2) = (a * h1 + h0, a * k1 + k0);
        if k2 > MAX_DENOMINATOR as f64 || h2.abs() >= EXACT {
            return None;
        }
        (h0, h1, k0, k1) = (h1, h2, k1, k2);
        if k1 >= 2.0 && (h1 / k1).to_bits() == x.to_bits() {
            return Some((h1 as i64, k1 as u64));
        }
    }
    None
}

/// Reads little-endian values from a slice; every read fails cleanly past the end.
pub(crate) struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(data: &'a [u8], what: &'static str) -> Self {
        Self { data, pos: 0, what }
    }
    /// Bytes read so far.
    pub(crate) fn position(&self) -> usize {
        self.pos
    }
    /// Reads what [`Writer::step`] wrote.
    pub(crate) fn step(&mut self) -> Result<f64> {
        let u = self.varint()?;
        if u == 0 {
            return self.f64();
        }
        let m = u & ((1 << STEP_BITS) - 1);
        let e = unzigzag(u >> STEP_BITS);
        // m · 2^e as 2^e's exponent allows (m below 2^12: exact).
        match (m, pow2(e.clamp(-1023, 1024))) {
            (1.., Some(p)) if (m as f64 * p).is_normal() => Ok(m as f64 * p),
            _ => Err(Error::corrupt(format!("{}: step malformed", self.what))),
        }
    }
    /// Reads what [`Writer::number7`] wrote.
    pub(crate) fn number7(&mut self) -> Result<f64> {
        let bad = |what: &str| Error::corrupt(format!("{}: number malformed", what));
        match self.varint()? {
            1 => self.f64(),
            v if v % 2 == 0 && v / 2 < (EXACT as u64) * 2 => Ok(unzigzag(v / 2) as f64),
            v if v % 4 == 3 => {
                let t = v >> 2;
                let (m, k) = (unzigzag(t >> 4), (t & 15) as usize);
                if k == 0 || m.unsigned_abs() >= EXACT as u64 {
                    return Err(bad(self.what));
                }
                Ok(m as f64 / TENS[k])
            }
            v if v % 4 == 1 => {
                let p = unzigzag((v >> 2) - 1);
                let q = self.varint()?;
                if p.unsigned_abs() >= EXACT as u64 || !(2..=MAX_DENOMINATOR).contains(&q) {
                    return Err(bad(self.what));
                }
                Ok(p as f64 / q as f64)
            }
            _ => Err(bad(self.what)),
        }
    }
    pub(crate) fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.remaining() < n {
            return Err(Error::Truncated(format!(
                "{} needs {n} more bytes at offset {}, {} left",
                self.what,
                self.pos,
                self.remaining()
            )));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub(crate) fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    pub(crate) fn u16(&mut self) -> Result<u16> {
        Ok(u16::from_le_bytes(self.take(2)?.try_into().unwrap()))
    }
    #[cfg(feature = "research")]
    pub(crate) fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    #[cfg(feature = "research")]
    pub(crate) fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub(crate) fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub(crate) fn varint(&mut self) -> Result<u64> {
        let mut v: u64 = 0;
        for shift in (0..64).step_by(7) {
            let b = self.u8()?;
            if shift == 63 && b > 1 {
                break;
            }
            v |= ((b & 0x7f) as u64) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(Error::corrupt(format!(
            "{}: varint longer than 64 bits",
            self.what
        )))
    }
}

/// bzip2 at level 9.
#[cfg(feature = "research")]
pub(crate) fn bzip2(data: &[u8]) -> Vec<u8> {
    let mut enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::best());
    enc.write_all(data).expect("writing to a Vec cannot fail");
    enc.finish().expect("writing to a Vec cannot fail")
}

/// Inflates a bzip2 stream, refusing output longer than `max_len` bytes.
#[cfg(feature = "research")]
pub(crate) fn bunzip2(data: &[u8], max_len: usize, what: &str) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let dec = bzip2::read::BzDecoder::new(data);
    dec.take(max_len as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| Error::corrupt(format!("{what}: bad bzip2 stream ({e})")))?;
    if out.len() > max_len {
        return Err(Error::corrupt(format!(
            "{what}: bzip2 stream inflates beyond the {max_len} bytes it can hold"
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_7_numbers_round_trip_bit_for_bit_in_few_bytes() {
        let len = |x: f64| {
            let mut w = Writer::default();
            w.number7(x);
            let mut r = Reader::new(&w.buf, "test");
            let y = r.number7().unwrap();
            assert_eq!(y.to_bits(), x.to_bits(), "{x:e}");
            assert_eq!(r.remaining(), 0);
            w.buf.len()
        };
        // GDAL's georeferencing and this release's header values.
        for (x, most) in [
            (0.01, 2),
            (1.0 / 1200.0, 3),
            (0.0008333333333333334, 3),
            (50.66708333333333, 5),
            (9.11625, 4),
            (298.257223563, 7),
            (6378137.0, 4),
            (30.0, 1),
            (-32768.0, 3),
            (0.1, 2),
            (-120.25, 3),
        ] {
            assert!(len(x) <= most, "{x}: {} bytes", len(x));
        }
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut values = vec![-0.0, f64::NAN, f64::INFINITY, -f64::INFINITY, 5e-324, 1e300];
        for _ in 0..5000 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            values.push(f64::from_bits(state));
            values.push((state >> 40) as f64 / 1000.0);
            values.push((state >> 44) as f64 / 3600.0 - 180.0);
        }
        for x in values {
            assert!(len(x) <= 9);
        }
    }

    #[test]
    fn short_steps_round_trip_in_three_bytes_at_any_magnitude() {
        let code = |x: f64| {
            let mut w = Writer::default();
            w.step(x);
            let mut r = Reader::new(&w.buf, "test");
            assert_eq!(r.step().unwrap().to_bits(), x.to_bits(), "{x:e}");
            assert_eq!(r.remaining(), 0);
            w.buf.len()
        };
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for i in 0..20_000 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            // Steps from 2^-240 to 2^250, log-uniform, and a few of the searches' own.
            let x = if i % 10 == 0 {
                [
                    0.2,
                    17.0,
                    1000.0,
                    43.907_814_801_778_42,
                    0.001_25,
                    1.0,
                    127.0,
                    4095.0,
                    5e-324,
                    88.9,
                ][i / 10 % 10]
            } else {
                2f64.powf((state >> 11) as f64 / (1u64 << 53) as f64 * 490.0 - 240.0)
            };
            if !x.is_normal() {
                assert_eq!(short(x, false).to_bits(), x.to_bits());
                assert_eq!(code(x), 9);
                continue;
            }
            for down in [false, true] {
                let y = short(x, down);
                assert!(code(y) <= 3, "{x:e} -> {y:e}: {} bytes", code(y));
                let rel = (y - x).abs() / x;
                assert!(
                    rel < if down { 2.0 } else { 1.0 } / 4096.0,
                    "{x:e} -> {y:e}"
                );
                assert!(!down || y <= x, "{x:e} -> {y:e}");
                assert_eq!(short(y, down), y, "{x:e} -> {y:e} is not a fixed point");
                // A power-of-two scale moves the step by the same power exactly.
                let z = short(x * 1024.0, down);
                assert!(z == y * 1024.0 && code(z) <= 3, "{x:e}");
            }
            // Any other value: 9 bytes, bit for bit.
            assert!(code(x) <= 9);
        }
        // Small integer steps take one byte.
        for k in 1..128 {
            assert_eq!(code(k as f64), 1, "{k}");
        }
        // Refused: m = 0 with an exponent, exponents past the f64 range, a raw value cut
        // short.
        let refused = |u: u64| {
            let mut w = Writer::default();
            w.varint(u);
            Reader::new(&w.buf, "test").step().is_err()
        };
        assert!(refused(zigzag(3) << STEP_BITS));
        assert!(refused((zigzag(2000) << STEP_BITS) | 1));
        assert!(refused((zigzag(-1100) << STEP_BITS) | 1));
        assert!(Reader::new(&[0, 1, 2], "test").step().is_err());
    }

    #[test]
    fn malformed_version_7_numbers_are_refused() {
        // A decimal with k = 0, a ratio with q = 1 or past 2^24, a decimal past 2^52.
        let mut w = Writer::default();
        w.varint(3);
        assert!(Reader::new(&w.buf, "t").number7().is_err());
        for q in [0u64, 1, (1 << 24) + 1] {
            let mut w = Writer::default();
            w.varint(5 + 4);
            w.varint(q);
            assert!(Reader::new(&w.buf, "t").number7().is_err(), "{q}");
        }
        let mut w = Writer::default();
        w.varint(((zigzag(1 << 53) << 4 | 1) << 2) | 3);
        assert!(Reader::new(&w.buf, "t").number7().is_err());
        assert!(Reader::new(&[0x81], "t").number7().is_err());
    }

    #[cfg(feature = "research")]
    #[test]
    fn fixed_width_fields_refuse_what_they_cannot_hold() {
        let mut w = Writer::default();
        w.u16_of(65_535, "n").unwrap();
        w.u32_of(u32::MAX as usize, "n").unwrap();
        assert_eq!(w.buf, [0xff, 0xff, 0xff, 0xff, 0xff, 0xff]);
        let err = w.u16_of(65_536, "the number of sections").unwrap_err();
        assert!(
            err.to_string()
                .contains("the number of sections (65536) does not fit the format's 16-bit field"),
            "{err}"
        );
        assert!(w.u32_of(u32::MAX as usize + 1, "a length").is_err());
        // Nothing is written for a refused field.
        assert_eq!(w.buf.len(), 6);
    }

    #[test]
    fn varints_round_trip() {
        let vals = [
            0u64,
            1,
            127,
            128,
            300,
            16_383,
            16_384,
            u32::MAX as u64,
            u64::MAX,
        ];
        let mut w = Writer::default();
        for &v in &vals {
            w.varint(v);
        }
        let mut r = Reader::new(&w.buf, "test");
        for &v in &vals {
            assert_eq!(r.varint().unwrap(), v);
        }
        assert!(matches!(r.u8(), Err(Error::Truncated(_))));
    }

    #[test]
    fn overlong_varint_is_corrupt() {
        let bytes = [0xffu8; 11];
        assert!(matches!(
            Reader::new(&bytes, "t").varint(),
            Err(Error::Corrupt(_))
        ));
    }

    #[cfg(feature = "research")]
    #[test]
    fn bzip2_round_trip_and_limit() {
        let data: Vec<u8> = (0..5000u32).map(|i| (i % 7) as u8).collect();
        let z = bzip2(&data);
        assert_eq!(bunzip2(&z, 5000, "t").unwrap(), data);
        assert!(bunzip2(&z, 4999, "t").is_err());
        assert!(bunzip2(&z[..z.len() / 2], 5000, "t").is_err());
    }
}
