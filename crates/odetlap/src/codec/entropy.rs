//! Context-adaptive binary range coding (`docs/format.md`, *Binary range coding*).
//!
//! Integers are binarised (a zero flag, a sign, an Exp-Golomb magnitude) and every binary
//! decision is coded with an adaptive probability by constriction's range coder (and
//! decoded by its decoder's arithmetic specialised to binary symbols, [`BinaryDecoder`]).
//! Each [`IntModel`] learns its own statistics, so callers pick one per context.

use crate::error::{Error, Result};
use constriction::stream::model::{EncoderModel, EntropyModel};
use constriction::stream::queue::DefaultRangeEncoder;
use constriction::stream::Encode;
use std::borrow::Borrow;
use std::num::NonZeroU32;

/// Bits of probability precision of the binary models.
const PRECISION: usize = 16;
const ONE: u32 = 1 << PRECISION;
/// Adaptation: the k-th coded bit moves the probability 1/(k + 1) of the way to it (a
/// running mean) until that rate falls to 1/2^SHIFT, which it keeps.
const SHIFT: u32 = 7;
/// Largest Exp-Golomb prefix: magnitudes below 2^40 (far beyond any grid or value).
const MAX_PREFIX: usize = 40;
/// Suffix bits (from the top) that get adaptive models; lower ones are coded at 1/2.
const MODELLED_SUFFIX: usize = 2;

/// An adaptive probability of a 1 bit, in four bytes (the coders keep thousands of
/// them, and the time goes into fetching them): the probability within
/// `[FLOOR, ONE − FLOOR]` fits 16 bits, and the count of bits seen matters only up to
/// the one from which the rate stays `1/2^SHIFT`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BitModel {
    p1: u16,
    seen: u16,
}

impl Default for BitModel {
    fn default() -> Self {
        Self {
            p1: (ONE / 2) as u16,
            seen: 0,
        }
    }
}

/// Smallest probability a model gives either bit, in units of 2^-PRECISION.
const FLOOR: u32 = 16;

impl BitModel {
    /// A model starting at probability `p1` of a 1 (units of 2⁻¹⁶, clamped to the
    /// floor) as if it had seen `seen` bits: a starting state learned elsewhere.
    pub(crate) fn primed(p1: u16, seen: u16) -> Self {
        Self {
            p1: u32::from(p1).clamp(FLOOR, ONE - FLOOR) as u16,
            seen,
        }
    }

    /// Its probability of a 1 (units of 2⁻¹⁶) and the bits it has seen.
    #[cfg(any(test, feature = "bench"))]
    pub(crate) fn state(&self) -> (u16, u16) {
        (self.p1, self.seen)
    }

    /// The probability of a 1, in units of 2⁻¹⁶.
    #[inline]
    pub(crate) fn p1(&self) -> u32 {
        u32::from(self.p1)
    }

    /// Adapts to a coded `bit`.
    #[inline]
    pub(crate) fn update(&mut self, bit: bool) {
        let rate = (u32::from(self.seen) + 2).min(1 << SHIFT);
        self.seen = self.seen.saturating_add(1);
        let p = self.p1();
        let p = if bit {
            p + div(ONE - p, rate)
        } else {
            p - div(p, rate)
        };
        self.p1 = p.clamp(FLOOR, ONE - FLOOR) as u16;
    }
}

/// `⌈2⁴⁰/d⌉` for the adaptation rates `d = 0..=2^SHIFT` (0 and 1 unused).
const RECIPROCALS: [u64; (1 << SHIFT) + 1] = {
    let mut t = [0u64; (1 << SHIFT) + 1];
    let mut d = 2;
    while d <= 1 << SHIFT {
        t[d] = (1u64 << 40).div_ceil(d as u64);
        d += 1;
    }
    t
};

/// `n / d` for `n ≤ 2^16` and `2 ≤ d ≤ 2^SHIFT` by a multiplication: the reciprocal's
/// error, below `n/2⁴⁰ < 2⁻²³`, never reaches the `1/d` that would change the quotient
/// (a test checks every pair). Each coded bit adapts up to four models, and a division
/// is several times a multiplication's latency.
#[inline]
fn div(n: u32, d: u32) -> u32 {
    ((n as u64 * RECIPROCALS[d as usize]) >> 40) as u32
}

/// The frozen distribution of one [`BitModel`] for one coding step.
#[derive(Debug, Clone, Copy)]
struct Binary(u32);

impl EntropyModel<PRECISION> for Binary {
    type Symbol = bool;
    type Probability = u32;
}

impl EncoderModel<PRECISION> for Binary {
    fn left_cumulative_and_probability(
        &self,
        symbol: impl Borrow<bool>,
    ) -> Option<(u32, NonZeroU32)> {
        let p0 = ONE - self.0;
        if *symbol.borrow() {
            Some((p0, NonZeroU32::new(self.0)?))
        } else {
            Some((0, NonZeroU32::new(p0)?))
        }
    }
}

/// constriction's own decoding, what [`BinaryDecoder`] is tested against.
#[cfg(test)]
impl constriction::stream::model::DecoderModel<PRECISION> for Binary {
    fn quantile_function(&self, quantile: u32) -> (bool, u32, NonZeroU32) {
        let p0 = ONE - self.0;
        // Both probabilities are kept within [FLOOR, ONE - FLOOR], never zero.
        if quantile < p0 {
            (false, 0, NonZeroU32::new(p0).expect("p0 > 0"))
        } else {
            (true, p0, NonZeroU32::new(self.0).expect("p1 > 0"))
        }
    }
}

/// Adaptive models of one kind of non-negative integer (an Exp-Golomb code whose prefix
/// and top suffix bits are modelled).
#[derive(Debug, Clone)]
pub(crate) struct UintModel {
    prefix: [BitModel; MAX_PREFIX + 1],
    suffix: [[BitModel; 1 << MODELLED_SUFFIX]; MAX_PREFIX + 1],
}

impl Default for UintModel {
    fn default() -> Self {
        Self {
            prefix: [BitModel::default(); MAX_PREFIX + 1],
            suffix: [[BitModel::default(); 1 << MODELLED_SUFFIX]; MAX_PREFIX + 1],
        }
    }
}

/// Prefix lengths whose models an [`IntModel`] keeps inline.
const HEAD: usize = 4;

/// Adaptive models of one kind of signed integer. The models of the short prefixes
/// (magnitudes below 2^HEAD) sit beside the zero flag and the sign, where one cache
/// line or two holds what most integers need; the rest (1.6 KB) is made when the first
/// longer prefix is coded: most contexts never see one, and thousands of them are set up
/// for every layer coded.
#[derive(Debug, Clone, Default)]
pub(crate) struct IntModel {
    zero: BitModel,
    sign: BitModel,
    prefix: [BitModel; HEAD],
    suffix: [[BitModel; 1 << MODELLED_SUFFIX]; HEAD],
    rest: Option<Box<UintModel>>,
}

/// Which binary decision of an integer's binarisation is coded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Slot {
    Zero,
    Sign,
    Prefix(usize),
    Suffix(usize, usize),
    /// A low suffix bit, coded at probability 1/2.
    Raw,
}

impl IntModel {
    /// Its models of the zero flag, the sign and the binarisation's first
    /// [`HEAD`] prefix and suffix decisions, in a fixed order (the long prefixes' models,
    /// made on first use, are not among them).
    pub(crate) fn bits_mut(&mut self) -> impl Iterator<Item = &mut BitModel> {
        [&mut self.zero, &mut self.sign]
            .into_iter()
            .chain(self.prefix.iter_mut())
            .chain(self.suffix.iter_mut().flatten())
    }

    /// The adaptive model of `slot` (not [`Slot::Raw`]). Inlined, so that a caller's
    /// constant slot (the zero flag, most of them) is one field.
    #[inline]
    pub(crate) fn slot(&mut self, slot: Slot) -> &mut BitModel {
        match slot {
            Slot::Zero => &mut self.zero,
            Slot::Sign => &mut self.sign,
            Slot::Prefix(k) if k < HEAD => &mut self.prefix[k],
            Slot::Suffix(k, ctx) if k < HEAD => &mut self.suffix[k][ctx],
            _ => self.long_slot(slot),
        }
    }

    /// The model of a long prefix's slot, its models made on first use.
    #[cold]
    #[inline(never)]
    fn long_slot(&mut self, slot: Slot) -> &mut BitModel {
        let rest = self.rest.get_or_insert_with(Default::default);
        match slot {
            Slot::Prefix(k) => &mut rest.prefix[k],
            Slot::Suffix(k, ctx) => &mut rest.suffix[k][ctx],
            _ => unreachable!("raw bits have no model; the others sit inline"),
        }
    }
}

/// The binarisation of a signed integer after its zero flag (a [`Slot::Zero`] decision,
/// true for 0, that the coders code first themselves: most integers coded are zeros):
/// the sign and the magnitude of a nonzero one, shared by the encoder (`v` given: each
/// decision is `bit(slot, Some(b))`, which codes `b` and returns it) and the decoder (`v`
/// `None`: `bit(slot, None)` returns the decoded decision).
pub(crate) fn code_nonzero(
    v: Option<i64>,
    bit: &mut impl FnMut(Slot, Option<bool>) -> Result<bool>,
) -> Result<i64> {
    let negative = bit(Slot::Sign, v.map(|v| v < 0))?;
    let m = code_uint(v.map(|v| v.unsigned_abs() - 1), bit)? as i64 + 1;
    Ok(if negative { -m } else { m })
}

/// The binarisation of an unsigned integer (see [`code_nonzero`]): Exp-Golomb prefix and
/// suffix.
fn code_uint(
    u: Option<u64>,
    bit: &mut impl FnMut(Slot, Option<bool>) -> Result<bool>,
) -> Result<u64> {
    let x = u.map(|u| u + 1);
    let len = x.map(|x| (63 - x.leading_zeros()) as usize);
    if let Some(len) = len {
        assert!(len <= MAX_PREFIX, "integer {u:?} is too large to code");
    }
    let mut k = 0;
    while k < MAX_PREFIX && bit(Slot::Prefix(k), len.map(|len| k < len))? {
        k += 1;
    }
    let mut value = 1u64;
    let mut ctx = 1usize;
    for j in (0..k).rev() {
        let want = x.map(|x| (x >> j) & 1 == 1);
        let b = if ctx < 1 << MODELLED_SUFFIX {
            let b = bit(Slot::Suffix(k, ctx), want)?;
            ctx = ctx * 2 + b as usize;
            b
        } else {
            bit(Slot::Raw, want)?
        };
        value = value * 2 + b as u64;
    }
    Ok(value - 1)
}

/// The bucket of `t` among buckets whose largest members are `upper` (ascending), with
/// one more bucket past the last: the context classes of the coders' neighbourhood sums.
pub(crate) fn bucket(t: u64, upper: &[u64]) -> usize {
    upper.iter().position(|&u| t <= u).unwrap_or(upper.len())
}

/// [`bucket`] as a table for [`bucket_of`]: entry `t` is `bucket(t, upper)`, for `t` up
/// to one past the last bound (`N` is the last bound plus 2), whose bucket every larger
/// `t` shares. (A walk's contexts look up two buckets a coefficient; the scan's exit is
/// a branch the processor cannot predict.)
pub(crate) const fn bucket_table<const N: usize>(upper: &[u64]) -> [u8; N] {
    assert!(
        N as u64 == upper[upper.len() - 1] + 2,
        "one entry per sum to one past the last bound"
    );
    let mut t = [0u8; N];
    let mut m = 0;
    while m < N {
        let mut k = 0;
        while k < upper.len() && m as u64 > upper[k] {
            k += 1;
        }
        t[m] = k as u8;
        m += 1;
    }
    t
}

/// The bucket of `t` in a [`bucket_table`].
#[inline]
pub(crate) fn bucket_of<const N: usize>(t: u64, table: &[u8; N]) -> usize {
    usize::from(table[t.min(N as u64 - 1) as usize])
}

/// Writes binary decisions and integers.
pub(crate) struct Encoder {
    coder: DefaultRangeEncoder,
}

impl Default for Encoder {
    fn default() -> Self {
        Self {
            coder: DefaultRangeEncoder::new(),
        }
    }
}

impl Encoder {
    /// Codes `bit` with `model` and adapts it.
    pub(crate) fn bit(&mut self, model: &mut BitModel, bit: bool) {
        self.coder
            .encode_symbol(bit, Binary(model.p1()))
            .expect("a binary model never gives a symbol zero probability");
        model.update(bit);
    }

    fn raw_bit(&mut self, bit: bool) {
        self.coder
            .encode_symbol(bit, Binary(ONE / 2))
            .expect("probability 1/2 is never zero");
    }

    /// Codes `v` with `model` (every decision with its adaptive model).
    pub(crate) fn int(&mut self, model: &mut IntModel, v: i64) {
        // The zero flag first, outside the binarisation's closure:
        // most integers coded are zeros.
        self.bit(&mut model.zero, v == 0);
        if v == 0 {
            return;
        }
        let _ = code_nonzero(Some(v), &mut |slot, b| {
            let b = b.expect("the encoder knows its bits");
            match slot {
                Slot::Raw => self.raw_bit(b),
                s => self.bit(model.slot(s), b),
            }
            Ok(b)
        });
    }

    /// Codes `bit` at probability `p1` of a 1 (units of 2⁻¹⁶, within the models' floor).
    pub(crate) fn bit_at(&mut self, p1: u32, bit: bool) {
        self.coder
            .encode_symbol(bit, Binary(p1.clamp(FLOOR, ONE - FLOOR)))
            .expect("a clamped probability is never zero");
    }

    /// The coded bytes.
    pub(crate) fn finish(self) -> Vec<u8> {
        let words = self
            .coder
            .into_compressed()
            .expect("writing to a Vec cannot fail");
        words.iter().flat_map(|w| w.to_le_bytes()).collect()
    }
}

/// Reads what an [`Encoder`] wrote, with the same models in the same order.
pub(crate) struct Decoder {
    coder: BinaryDecoder,
    what: &'static str,
}

impl Decoder {
    /// A decoder of `bytes` (a whole number of 32-bit words); `what` names the stream in
    /// errors.
    pub(crate) fn new(bytes: &[u8], what: &'static str) -> Result<Self> {
        if bytes.len() % 4 != 0 {
            return Err(Error::corrupt(format!(
                "{what}: {} bytes is not a whole number of words",
                bytes.len()
            )));
        }
        let words: Vec<u32> = bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("chunks of 4")))
            .collect();
        Ok(Self {
            coder: BinaryDecoder::new(words),
            what,
        })
    }

    fn corrupt(&self) -> Error {
        Error::corrupt(format!("{}: invalid entropy-coded data", self.what))
    }

    /// Decodes one bit with `model` and adapts it.
    pub(crate) fn bit(&mut self, model: &mut BitModel) -> Result<bool> {
        let b = self.coder.bit(model.p1()).ok_or_else(|| self.corrupt())?;
        model.update(b);
        Ok(b)
    }

    fn raw_bit(&mut self) -> Result<bool> {
        self.coder.bit(ONE / 2).ok_or_else(|| self.corrupt())
    }

    /// Decodes an integer coded by [`Encoder::int`] with the same models.
    pub(crate) fn int(&mut self, model: &mut IntModel) -> Result<i64> {
        // A zero first, as the encoder codes it.
        if self.bit(&mut model.zero)? {
            return Ok(0);
        }
        code_nonzero(None, &mut |slot, _| match slot {
            Slot::Raw => self.raw_bit(),
            s => self.bit(model.slot(s)),
        })
    }

    /// Decodes a decision coded by [`Encoder::bit_at`] at the same probability.
    pub(crate) fn bit_at(&mut self, p1: u32) -> Result<bool> {
        self.coder
            .bit(p1.clamp(FLOOR, ONE - FLOOR))
            .ok_or_else(|| self.corrupt())
    }
}

/// constriction's range decoder (`DefaultRangeDecoder`: 32-bit words, a 64-bit state) for
/// binary symbols only, without its division: where it takes the quantile
/// `⌊(point − lower)/scale⌋` and compares it with the probability of a 0, this compares
/// `point − lower` with `scale` times that probability, the same decision for integers;
/// the state moves as there. Each decoded bit waited on a 64-bit division before, on
/// the chain from one decision to the next: 2,000,000 bits whose probabilities each
/// depend on the bit before decode in 13.6-14.0 ms instead of 18.9-19.5 (this machine,
/// one thread). A test decodes random streams, valid and not, with both.
struct BinaryDecoder {
    words: std::vec::IntoIter<u32>,
    lower: u64,
    range: u64,
    point: u64,
}

impl BinaryDecoder {
    fn new(words: Vec<u32>) -> Self {
        let mut words = words.into_iter();
        // The first two words, the first on top (a missing one is zeros).
        let point =
            (u64::from(words.next().unwrap_or(0)) << 32) | u64::from(words.next().unwrap_or(0));
        Self {
            words,
            lower: 0,
            range: u64::MAX,
            point,
        }
    }

    /// The next bit at probability `p1` of a 1 (units of 2⁻¹⁶, in `1..2¹⁶`); `None` where
    /// the stream cannot have been written so (constriction's `InvalidData`).
    #[inline]
    fn bit(&mut self, p1: u32) -> Option<bool> {
        let scale = self.range >> PRECISION;
        let offset = self.point.wrapping_sub(self.lower);
        if offset >= scale << PRECISION {
            return None;
        }
        let split = scale * u64::from(ONE - p1);
        let bit = offset >= split;
        if bit {
            self.lower = self.lower.wrapping_add(split);
            self.range = scale * u64::from(p1);
        } else {
            self.range = split;
        }
        if self.range < 1 << 32 {
            self.lower <<= 32;
            self.range <<= 32;
            self.point = (self.point << 32) | u64::from(self.words.next().unwrap_or(0));
        }
        Some(bit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use constriction::stream::queue::DefaultRangeDecoder;
    use constriction::stream::Decode;
    use proptest::prelude::*;

    proptest! {
        /// [`BinaryDecoder`] decodes what constriction's decoder does, bit for bit, and
        /// refuses where it does: on streams an encoder wrote (with the probabilities it
        /// wrote them at) and on arbitrary words.
        #[test]
        fn the_binary_decoder_is_constrictions(
            bits in proptest::collection::vec((any::<bool>(), 1u32..ONE), 0..400),
            noise in proptest::collection::vec(any::<u32>(), 0..40),
            written in any::<bool>(),
        ) {
            let words: Vec<u32> = if written {
                let mut enc = Encoder::default();
                for &(b, p) in &bits {
                    enc.bit_at(p, b);
                }
                enc.finish()
                    .chunks_exact(4)
                    .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
                    .collect()
            } else {
                noise
            };
            let mut theirs = DefaultRangeDecoder::from_compressed(words.clone()).unwrap();
            let mut mine = BinaryDecoder::new(words);
            for &(b, p) in &bits {
                let p = p.clamp(FLOOR, ONE - FLOOR);
                let want = theirs.decode_symbol(Binary(p)).ok();
                prop_assert_eq!(mine.bit(p), want);
                if written {
                    prop_assert_eq!(want, Some(b));
                }
                if want.is_none() {
                    break;
                }
            }
        }
    }

    #[test]
    fn reciprocal_division_is_exact() {
        for d in 2..=1u32 << SHIFT {
            for n in 0..=ONE {
                assert_eq!(div(n, d), n / d, "{n} / {d}");
            }
        }
    }

    #[test]
    fn buckets_split_at_their_upper_ends() {
        let upper = [0, 2, 5];
        let got: Vec<usize> = (0..8).map(|t| bucket(t, &upper)).collect();
        assert_eq!(got, [0, 1, 1, 2, 2, 2, 3, 3]);
    }

    #[test]
    fn integers_round_trip_and_skewed_bits_cost_little() {
        let values: Vec<i64> = (0..5000i64)
            .map(|i| ((i * 7919) % 23) - 11 + if i % 97 == 0 { 1 << 30 } else { 0 })
            .collect();
        let mut enc = Encoder::default();
        let mut models = [IntModel::default(), IntModel::default()];
        let mut flags = BitModel::default();
        for (i, &v) in values.iter().enumerate() {
            enc.int(&mut models[i % 2], v);
            enc.bit(&mut flags, i % 50 == 0);
        }
        // The longest prefix: 40 one-decisions and no terminating zero.
        let mut u = IntModel::default();
        enc.int(&mut u, (1 << 41) - 1);
        enc.int(&mut u, -(1 << 40));
        let bytes = enc.finish();
        let mut dec = Decoder::new(&bytes, "test").unwrap();
        let mut models = [IntModel::default(), IntModel::default()];
        let mut flags = BitModel::default();
        for (i, &v) in values.iter().enumerate() {
            assert_eq!(dec.int(&mut models[i % 2]).unwrap(), v);
            assert_eq!(dec.bit(&mut flags).unwrap(), i % 50 == 0);
        }
        let mut u = IntModel::default();
        assert_eq!(dec.int(&mut u).unwrap(), (1 << 41) - 1);
        assert_eq!(dec.int(&mut u).unwrap(), -(1 << 40));
    }

    #[test]
    fn adaptive_coding_comes_close_to_the_entropy() {
        // 23 equally likely values: log2(23) = 4.52 bits; flags at 2%: H = 0.14 bits.
        let mut enc = Encoder::default();
        let mut m = IntModel::default();
        let mut flags = BitModel::default();
        let n = 20_000i64;
        for i in 0..n {
            enc.int(&mut m, ((i * 7919) % 23) - 11);
            enc.bit(&mut flags, i % 50 == 0);
        }
        let bits = enc.finish().len() as f64 * 8.0 / n as f64;
        assert!(bits < (4.52 + 0.14) * 1.06, "{bits} bits per value");
    }

    #[test]
    fn a_long_run_of_zeros_costs_almost_nothing() {
        let mut enc = Encoder::default();
        let mut m = IntModel::default();
        for _ in 0..100_000 {
            enc.int(&mut m, 0);
        }
        let bytes = enc.finish();
        assert!(bytes.len() < 40, "{} bytes", bytes.len());
        let mut dec = Decoder::new(&bytes, "zeros").unwrap();
        let mut m = IntModel::default();
        assert!((0..100_000).all(|_| dec.int(&mut m).unwrap() == 0));
    }

    #[test]
    fn garbage_decodes_to_errors_or_values_without_panicking() {
        let junk: Vec<u8> = (0..64u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 7) as u8)
            .collect();
        let mut dec = Decoder::new(&junk, "junk").unwrap();
        let mut m = IntModel::default();
        for _ in 0..1000 {
            if dec.int(&mut m).is_err() {
                break;
            }
        }
        assert!(Decoder::new(&junk[..7], "short").is_err());
    }
}

/// The test vector of `docs/format.md` ("Binary range coding"): a few integers coded with
/// one integer model, as this coder writes them, and back.
#[cfg(test)]
mod vectors {
    use super::*;

    const VALUES: [i64; 10] = [0, 0, 3, -1, 0, 7, -12, 0, 1, 100];
    const STREAM: [u8; 8] = [0x50, 0x9f, 0x4b, 0xa5, 0x6b, 0x0a, 0x5b, 0xee];

    #[test]
    fn the_format_test_vector_codes_and_decodes() {
        let mut enc = Encoder::default();
        let mut m = IntModel::default();
        for v in VALUES {
            enc.int(&mut m, v);
        }
        assert_eq!(enc.finish(), STREAM);
        let mut dec = Decoder::new(&STREAM, "vector").unwrap();
        let mut m = IntModel::default();
        for v in VALUES {
            assert_eq!(dec.int(&mut m).unwrap(), v);
        }
    }
}
