//! Logistic mixing of several context models for one binary decision (the
//! correction layer's model 2 and up), in integer arithmetic so every machine codes the same bits.
//!
//! Each decision of an integer's binarisation has one adaptive model per *input* (each
//! input selects its model by its own context). Their probabilities are taken to the
//! logistic domain (`stretch`), summed with weights learnt online (one weight set per
//! kind of decision), and brought back (`squash`): the mix is as sharp as the sharpest
//! context where it knows, without the dilution of one model per combination of contexts.

use super::entropy::{code_nonzero, BitModel, Decoder, Encoder, IntModel, Slot};
use crate::error::Result;

/// `4096 / (1 + e^(−x))` at `x = (i − 16) / 2`, `i = 0..=32`, rounded.
const SQUASH: [i32; 33] = [
    1, 2, 4, 6, 10, 17, 27, 45, 74, 120, 194, 311, 488, 747, 1102, 1546, 2048, 2550, 2994, 3349,
    3608, 3785, 3902, 3976, 4022, 4051, 4069, 4079, 4086, 4090, 4092, 4094, 4095,
];

/// The logistic function of `d` (units of 1/256), as a probability in units of 1/4096:
/// linear between the points of [`SQUASH`].
const fn squash(d: i32) -> i32 {
    if d >= 2047 {
        return 4095;
    }
    if d <= -2047 {
        return 1;
    }
    let w = d & 127;
    let i = ((d >> 7) + 16) as usize;
    (SQUASH[i] * (128 - w) + SQUASH[i + 1] * w + 64) >> 7
}

/// The inverse of [`squash`] on `0..4096`: the smallest `d` whose squash reaches `p`.
static STRETCH: [i16; 4096] = {
    let mut t = [2047i16; 4096];
    let mut pi = 0usize;
    let mut d = -2047;
    while d <= 2047 {
        let v = squash(d) as usize;
        while pi <= v {
            t[pi] = d as i16;
            pi += 1;
        }
        d += 1;
    }
    t
};

/// Kinds of decision with their own weights: zero, sign, the first three prefix bits,
/// the rest.
const SETS: usize = 6;

fn set_of(slot: Slot) -> usize {
    match slot {
        Slot::Zero => 0,
        Slot::Sign => 1,
        Slot::Prefix(k) => 2 + k.min(2),
        _ => 5,
    }
}

/// Learning rate of the weights (a weight of 1 is 2¹⁶).
const RATE: i64 = 10;

/// The weights of `N` inputs, one set per kind of decision.
pub(crate) struct Mixer<const N: usize> {
    weights: [[i32; N]; SETS],
}

impl<const N: usize> Mixer<N> {
    /// A mixer of `N` inputs, every weight 19,660 (0.3).
    pub(crate) fn new() -> Self {
        Self {
            weights: [[19_660; N]; SETS],
        }
    }

    /// The inputs' probabilities of a 1 in the logistic domain and their mix (units of
    /// 1/4096) for a decision of `slot`, at the weights as they stand.
    #[inline]
    fn mix(&self, slot: Slot, inputs: &[&mut BitModel; N]) -> ([i32; N], i32) {
        let weights = &self.weights[set_of(slot)];
        let mut st = [0i32; N];
        let mut dot = 0i64;
        for i in 0..N {
            let p = (inputs[i].p1() >> 4).min(4095) as usize;
            st[i] = i32::from(STRETCH[p]);
            dot += i64::from(st[i]) * i64::from(weights[i]);
        }
        (st, squash((dot >> 16).clamp(-2047, 2047) as i32))
    }

    /// Codes one decision of kind `slot`: `code(p)` codes (or decodes) it at the mixed
    /// probability `p` of a 1 (units of 2⁻¹⁶) from the inputs' models; then the weights
    /// and the models adapt to it.
    #[inline]
    fn bit(
        &mut self,
        slot: Slot,
        models: &mut [&mut IntModel; N],
        code: impl FnOnce(u32) -> Result<bool>,
    ) -> Result<bool> {
        let inputs = models.each_mut().map(|m| m.slot(slot));
        let (st, p12) = self.mix(slot, &inputs);
        let bit = code((p12 as u32) << 4)?;
        let err = ((bit as i64) << 12) - p12 as i64;
        let weights = &mut self.weights[set_of(slot)];
        for i in 0..N {
            let w = &mut weights[i];
            *w = (i64::from(*w) + ((i64::from(st[i]) * err * RATE) >> 16))
                .clamp(-(1 << 22), 1 << 22) as i32;
            inputs[i].update(bit);
        }
        Ok(bit)
    }

    /// The probability of a 1 (units of 1/4096) at which [`Self::bit`] would code a
    /// decision of `slot` now; nothing adapts.
    fn peek(&self, slot: Slot, models: &mut [&mut IntModel; N]) -> i32 {
        let inputs = models.each_mut().map(|m| m.slot(slot));
        self.mix(slot, &inputs).1
    }
}

/// The bits [`encode_int_with_sign`] would spend now on 0 and on 1 or −1 (`negative`)
/// with these models and the sign model `sign`, estimated from their probabilities;
/// nothing adapts. What the encoder weighs when it may code a 0 instead.
pub(crate) fn bits_of_zero_and_one<const N: usize>(
    mixer: &Mixer<N>,
    models: &mut [&mut IntModel; N],
    sign: &BitModel,
    negative: bool,
) -> (f64, f64) {
    let bits = |p1: f64, bit: bool| -(if bit { p1 } else { 1.0 - p1 }).max(1e-6).log2();
    let zero = f64::from(mixer.peek(Slot::Zero, models)) / 4096.0;
    // A magnitude of 1: the Exp-Golomb prefix ends at once.
    let end = f64::from(mixer.peek(Slot::Prefix(0), models)) / 4096.0;
    let s = f64::from(sign.p1()) / 65536.0;
    (
        bits(zero, true),
        bits(zero, false) + bits(s, negative) + bits(end, false),
    )
}

/// Codes `v` with the mixed models of `models` (one per input).
pub(crate) fn encode_int<const N: usize>(
    enc: &mut Encoder,
    mixer: &mut Mixer<N>,
    models: &mut [&mut IntModel; N],
    v: i64,
) {
    encode_int_with_sign(enc, mixer, models, None, v);
}

/// [`encode_int`], the sign coded with the model `sign` instead of the mix when one is
/// given.
pub(crate) fn encode_int_with_sign<const N: usize>(
    enc: &mut Encoder,
    mixer: &mut Mixer<N>,
    models: &mut [&mut IntModel; N],
    mut sign: Option<&mut BitModel>,
    v: i64,
) {
    // The zero flag first, outside the binarisation's closure (most
    // integers coded are zeros).
    let _ = mixer.bit(Slot::Zero, models, |p| {
        enc.bit_at(p, v == 0);
        Ok(v == 0)
    });
    if v == 0 {
        return;
    }
    let _ = code_nonzero(Some(v), &mut |slot, b| {
        let b = b.expect("the encoder knows its bits");
        match (slot, sign.as_deref_mut()) {
            (Slot::Raw, _) => enc.bit_at(1 << 15, b),
            (Slot::Sign, Some(model)) => enc.bit(model, b),
            _ => {
                return mixer.bit(slot, models, |p| {
                    enc.bit_at(p, b);
                    Ok(b)
                })
            }
        }
        Ok(b)
    });
}

/// Codes one binary decision with the mixed models (their zero slots): a run coder's
/// flag.
pub(crate) fn encode_flag<const N: usize>(
    enc: &mut Encoder,
    mixer: &mut Mixer<N>,
    models: &mut [&mut IntModel; N],
    bit: bool,
) {
    let _ = mixer.bit(Slot::Zero, models, |p| {
        enc.bit_at(p, bit);
        Ok(bit)
    });
}

/// Decodes a decision coded by [`encode_flag`].
pub(crate) fn decode_flag<const N: usize>(
    dec: &mut Decoder,
    mixer: &mut Mixer<N>,
    models: &mut [&mut IntModel; N],
) -> Result<bool> {
    mixer.bit(Slot::Zero, models, |p| dec.bit_at(p))
}

/// Decodes an integer coded by [`encode_int`] with the same models and mixer.
pub(crate) fn decode_int<const N: usize>(
    dec: &mut Decoder,
    mixer: &mut Mixer<N>,
    models: &mut [&mut IntModel; N],
) -> Result<i64> {
    decode_int_with_sign(dec, mixer, models, None)
}

/// Decodes an integer coded by [`encode_int_with_sign`] with the same models.
pub(crate) fn decode_int_with_sign<const N: usize>(
    dec: &mut Decoder,
    mixer: &mut Mixer<N>,
    models: &mut [&mut IntModel; N],
    mut sign: Option<&mut BitModel>,
) -> Result<i64> {
    if mixer.bit(Slot::Zero, models, |p| dec.bit_at(p))? {
        return Ok(0);
    }
    code_nonzero(None, &mut |slot, _| match (slot, sign.as_deref_mut()) {
        (Slot::Raw, _) => dec.bit_at(1 << 15),
        (Slot::Sign, Some(model)) => dec.bit(model),
        _ => mixer.bit(slot, models, |p| dec.bit_at(p)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squash_and_stretch_are_monotone_inverses() {
        let t = &STRETCH;
        assert!(t.windows(2).all(|w| w[0] <= w[1]));
        for p in [1usize, 100, 2048, 4000, 4095] {
            assert!((squash(t[p] as i32) - p as i32).abs() <= 2, "{p}");
        }
        assert_eq!(squash(0), 2048);
    }

    /// Two inputs (contexts `i mod 3` and `i mod 5`) and their mixer, fresh.
    struct Inputs {
        mixer: Mixer<2>,
        a: Vec<IntModel>,
        b: Vec<IntModel>,
    }

    impl Inputs {
        fn new() -> Self {
            Self {
                mixer: Mixer::new(),
                a: vec![IntModel::default(); 3],
                b: vec![IntModel::default(); 5],
            }
        }

        /// `f` on the mixer and the models of value `i`.
        fn at<T>(
            &mut self,
            i: usize,
            f: impl FnOnce(&mut Mixer<2>, &mut [&mut IntModel; 2]) -> T,
        ) -> T {
            let (ma, mb) = (&mut self.a[i % 3], &mut self.b[i % 5]);
            f(&mut self.mixer, &mut [ma, mb])
        }
    }

    #[test]
    fn mixed_integers_round_trip() {
        let values: Vec<i64> = (0..3000i64)
            .map(|i| ((i * 31) % 7) - 3 + if i % 101 == 0 { 5000 } else { 0 })
            .collect();
        let mut enc = Encoder::default();
        let mut inputs = Inputs::new();
        for (i, &v) in values.iter().enumerate() {
            inputs.at(i, |mixer, models| encode_int(&mut enc, mixer, models, v));
        }
        let bytes = enc.finish();
        let mut dec = Decoder::new(&bytes, "test").unwrap();
        let mut inputs = Inputs::new();
        for (i, &v) in values.iter().enumerate() {
            let got = inputs.at(i, |mixer, models| decode_int(&mut dec, mixer, models));
            assert_eq!(got.unwrap(), v);
        }
    }
}
