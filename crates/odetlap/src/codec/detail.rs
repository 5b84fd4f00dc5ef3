//! The detail layer of a version-5 tile (payload kind 3): what the tile's lattice surface
//! leaves, as CDF 9/7 wavelet coefficients ([`wavelet`](crate::wavelet)) quantised with one
//! step per band and range-coded with contexts from the coefficients already coded.
//!
//! Payload: the base step `Δ` (f64), the levels `L` (u8), the reconstruction offset `θ`
//! (u8, in 64ths) and the range-coded stream. Band `b` is quantised with step
//! `Δ / (nᵥ · nₕ)`, its synthesis norms across and along the rows ([`wavelet::LOW`] and
//! [`wavelet::HIGH`]), so that every band's quantisation error weighs the same in the
//! grid; a coefficient coded as `q ≠ 0` is rebuilt as `sign(q)·(|q| − θ)·step`.
//!
//! Bands are coded coarse to fine (`LL` of level `L`, then `HL`, `LH`, `HH` of each level
//! from `L` down to 1), each in raster order. An `LL` value is coded as its difference
//! from the median predictor (of its west and north neighbours and their planar
//! combination), with a context from the local gradient; a detail coefficient is coded
//! with a context from its band (orientation, level) and the magnitudes of its coded
//! neighbours (west, north, north-west, north-east) and its parent (the coefficient at
//! half its position in the same orientation one level up).
//!
//! Two coders of the stream exist; the tile's payload kind says which
//! ([`Coder`]). The first (payload kind 3) is the one above. The second (kind 4) codes
//! the `LL` band the same way and each detail coefficient with three context models
//! mixed in the logistic domain ([`Mixer`]), chosen by (a) the magnitudes of its
//! neighbours within two cells in the band (14 classes), (b) its parent and the parent's
//! four neighbours (8 classes) with the magnitude of the co-located coefficients of the
//! level's bands coded before it (0, 1, 2 or more), and (c) the first coder's context;
//! each by its band class too. Its sign is coded apart, with a context of the signs of
//! its west and north neighbours and its band's orientation.

use super::bytes::{Reader, Writer};
use super::entropy::{bucket_of, bucket_table, BitModel, Decoder, Encoder, IntModel};
use super::mixing::{bits_of_zero_and_one, decode_int_with_sign, encode_int_with_sign, Mixer};
use super::mixing::{decode_flag, encode_flag};
use crate::error::{Error, Result};
use crate::wavelet::{self, HIGH, LOW, MAX_LEVELS};

/// Rounding offset of the encoder's quantiser: `|q| = ⌊|c|/step + τ⌋` (0.5 rounds to the
/// nearest; lower widens the zero bin and keeps the rebuilt values nearer zero). On
/// `N44W072.hgt` at 148 KB: RMS 2.185 with 0.5, 2.049 with 0.4, 2.074 with 0.35 and
/// 2.077 with 0.3 (offset 0).
const TAU: f64 = 0.4;
/// Reconstruction offset written, in 64ths of a step: 0, the bin's lower end plus τ (with τ 0.4, offsets of 2, 4 and 8 gave RMS 2.058, 2.073 and 2.111).
const THETA_64THS: u8 = 0;

/// The weight of bits against distortion when the mixed coder's encoder may code a 0 for
/// a coefficient quantised to ±1: it does when what the ±1 saves in squared error (in
/// squared base steps, `2u − 1` for `|c| = u` steps of its band) is less than this times
/// the bits it costs over a 0, as the coder's models stand (an isolated ±1 in a quiet
/// neighbourhood costs many bits; one among others, few). The decoder is the same.
/// Measured on the six 400x400 tiles under budgets of 1,500 to 20,000 bytes (the
/// search choosing the steps), geometric means of the RMS over the best peer's: 1.013,
/// 0.978, 0.967, 0.963, 0.951 with none, 1.012, 0.981, 0.966, 0.963, 0.951 at 0.03, 1.007,
/// 0.973, 0.954, 0.959, 0.952 at 0.05, 1.004, 0.970, 0.955, 0.951, 0.947 at 0.08, 1.014,
/// 0.970, 0.956, 0.962, 0.943 at 0.12 with the slope RMS up 1-2% and the max past 0.9 of
/// the best peer's on four files, 1.050 to 1.012 at 0.3; on `N44W072.hgt` at 16,424
/// bytes RMS 10.10 with none, 10.02 at 0.05, 9.88 at 0.08. (The high-rate slope of a
/// uniform quantiser's distortion, `2 ln 2 · Δ²/12` a bit, is 0.12.)
const RDO_WEIGHT: f64 = 0.08;

/// Magnitude classes of the neighbourhood sums.
const CLASSES: usize = 8;
/// Band classes of detail coefficients: (`HL`/`LH` or `HH`) x (level 1, 2, 3 and up).
const BAND_CLASSES: usize = 6;

/// The largest sums of each class but the last.
const CLASS_UPPER: [u64; CLASSES - 1] = [0, 2, 4, 7, 11, 19, 39];

/// The class of each sum (the buckets of [`CLASS_UPPER`]).
const CLASS_OF: [u8; 41] = bucket_table(&CLASS_UPPER);

fn class(m: u64) -> usize {
    bucket_of(m, &CLASS_OF)
}

/// One band: level (1-based; the `LL` band has its level `L`), whether it is `LL`,
/// whether it is `HH`, its rectangle in the Mallat layout, and its step's divisor.
#[derive(Debug, Clone, Copy)]
struct Band {
    level: usize,
    ll: bool,
    hh: bool,
    /// 0 `HL`, 1 `LH`, 2 `HH` (0 for `LL`).
    orient: usize,
    r0: usize,
    c0: usize,
    h: usize,
    w: usize,
    norm: f64,
}

/// The bands of a `rows` x `cols` grid at `levels`, in coding order.
fn bands(rows: usize, cols: usize, levels: usize) -> Vec<Band> {
    let (rs, cs) = (wavelet::sides(rows, levels), wavelet::sides(cols, levels));
    let l = levels;
    let ll_norm = if l == 0 { 1.0 } else { LOW[l - 1] * LOW[l - 1] };
    let mut v = vec![Band {
        level: l,
        ll: true,
        hh: false,
        orient: 0,
        r0: 0,
        c0: 0,
        h: rs[l],
        w: cs[l],
        norm: ll_norm,
    }];
    for l in (1..=levels).rev() {
        let (lo, hi) = (LOW[l - 1], HIGH[l - 1]);
        let (hr, hc) = (rs[l - 1] - rs[l], cs[l - 1] - cs[l]);
        for (orient, r0, c0, h, w, norm) in [
            (0, 0, cs[l], rs[l], hc, lo * hi),
            (1, rs[l], 0, hr, cs[l], hi * lo),
            (2, rs[l], cs[l], hr, hc, hi * hi),
        ] {
            v.push(Band {
                level: l,
                ll: false,
                hh: orient == 2,
                orient,
                r0,
                c0,
                h,
                w,
                norm,
            });
        }
    }
    v
}

/// Largest magnitude of a coefficient in a stream.
const MAX_MAGNITUDE: u64 = 1 << 40;

/// Walks the `LL` band `b` of `q`: each value coded by `code(model, prediction, held)`
/// against the median predictor of its west and north neighbours and their planar
/// combination, with the model of the class of its local gradient (one of `models`).
fn ll_band(
    q: &mut [i64],
    cols: usize,
    b: &Band,
    models: &mut [IntModel],
    mut code: impl FnMut(&mut IntModel, i64, i64) -> Result<i64>,
) -> Result<()> {
    let at = |q: &[i64], r: usize, c: usize| q[r * cols + c];
    for i in 0..b.h {
        for j in 0..b.w {
            let (r, c) = (b.r0 + i, b.c0 + j);
            let w = (j > 0).then(|| at(q, r, c - 1));
            let n = (i > 0).then(|| at(q, r - 1, c));
            let nw = (i > 0 && j > 0).then(|| at(q, r - 1, c - 1));
            let ne = (i > 0 && j + 1 < b.w).then(|| at(q, r - 1, c + 1));
            let (pw, pn, pnw) = (
                w.or(n).unwrap_or(0),
                n.or(w).unwrap_or(0),
                nw.or(n).or(w).unwrap_or(0),
            );
            let pred = median(pw, pn, pw + pn - pnw);
            let g = pw.abs_diff(pnw) + pn.abs_diff(pnw) + ne.map_or(0, |e| pn.abs_diff(e));
            let v = code(&mut models[class(g)], pred, q[r * cols + c])?;
            if v.unsigned_abs() > MAX_MAGNITUDE {
                return Err(Error::corrupt(format!("detail layer: coefficient {v}")));
            }
            q[r * cols + c] = v;
        }
    }
    Ok(())
}

fn median(a: i64, b: i64, c: i64) -> i64 {
    a.max(b).min(a.min(b).max(c))
}

/// Upper ends of the classes of the mixed coder's neighbourhood sum (a).
const LOCAL_UPPER: [u64; 13] = [0, 1, 2, 3, 4, 6, 8, 11, 15, 20, 28, 40, 60];
const LOCAL: usize = LOCAL_UPPER.len() + 1;
const LOCAL_OF: [u8; 62] = bucket_table(&LOCAL_UPPER);
/// Upper ends of the classes of its parent sum (b).
const TREE_UPPER: [u64; 7] = [0, 1, 2, 4, 7, 12, 20];
const TREE: usize = TREE_UPPER.len() + 1;
const TREE_OF: [u8; 22] = bucket_table(&TREE_UPPER);
/// Sign contexts: orientation x west's sign x north's sign (each −, 0 or +).
const SIGNS: usize = 27;

/// The mixed coder's models.
struct MixedModels {
    ll: Vec<IntModel>,
    local: Vec<IntModel>,
    tree: Vec<IntModel>,
    near: Vec<IntModel>,
    signs: Vec<BitModel>,
    mixer: Mixer<3>,
}

impl MixedModels {
    fn new() -> Self {
        Self {
            ll: vec![IntModel::default(); CLASSES],
            local: vec![IntModel::default(); LOCAL * BAND_CLASSES],
            tree: vec![IntModel::default(); TREE * 3 * BAND_CLASSES],
            near: vec![IntModel::default(); CLASSES * BAND_CLASSES],
            signs: vec![BitModel::default(); SIGNS],
            mixer: Mixer::new(),
        }
    }
}

/// What [`walk_mixed`] asks its coder to code: an `LL` value against its prediction with
/// one model, a detail coefficient with three mixed models and a sign model, or a run's
/// flag.
enum Site<'a> {
    Ll(&'a mut IntModel, i64),
    Detail([&'a mut IntModel; 3], &'a mut BitModel, &'a mut Mixer<3>),
    /// A run's flag (1: some coefficient of it is not zero), three mixed models.
    Flag([&'a mut IntModel; 3], &'a mut Mixer<3>),
}

/// Length of the runs of a band row that the run coder may flag as all zero
/// ([`walk_mixed`] with runs). Measured on the six 400x400 tiles under budgets of 1,500
/// to 20,000 bytes (geometric means of the RMS over the best peer's at each budget; the
/// mixed coder 0.9881, 0.9580, 0.9578, 0.9568, 0.9603): runs of 16 0.9865, 0.9531,
/// 0.9560, 0.9571, 0.9575; of 8 0.9888, 0.9540, 0.9551, 0.9620, 0.9572; of 4 0.9902 at
/// 1,500 and 0.9598 at 10,000; of 32 the same files as 16. Decoding `hill1` under 2,750
/// bytes takes about half the time of the mixed coder.
const RUN: usize = 16;
/// Run-flag contexts (each by band class): the row two above, the parent's neighbours,
/// the previous run of the row.
const FLAG_NN: usize = 2;
const FLAG_AROUND: usize = 3;
const FLAG_PREV: usize = 3;

/// The run coder's flag models.
struct FlagModels {
    nn: Vec<IntModel>,
    around: Vec<IntModel>,
    prev: Vec<IntModel>,
    mixer: Mixer<3>,
}

/// Everything [`walk_mixed`] adapts as it walks: the mixed coder's models and the run
/// coder's flag models.
pub(crate) struct WalkModels {
    mixed: MixedModels,
    flags: FlagModels,
}

/// The starting states of the run coder in a file: for every model of
/// [`WalkModels::bits_mut`] in order, its probability of a 1 (units of 2⁻¹⁶, little-endian)
/// and its confidence (bits seen, a byte; 0 for a model that starts at ½).
/// Learned from terrains made in code (`bench::detail_priors`; `examples/train_priors.rs`
/// writes it).
pub(crate) const PRIMED: &[u8] = include_bytes!("detail_priors.bin");

impl WalkModels {
    /// Every model at ½, no confidence.
    pub(crate) fn fresh() -> Self {
        Self {
            mixed: MixedModels::new(),
            flags: FlagModels {
                nn: vec![IntModel::default(); FLAG_NN * BAND_CLASSES],
                around: vec![IntModel::default(); FLAG_AROUND * BAND_CLASSES],
                prev: vec![IntModel::default(); FLAG_PREV * BAND_CLASSES],
                mixer: Mixer::new(),
            },
        }
    }

    /// Every model at its starting state of `table` ([`PRIMED`]'s layout).
    pub(crate) fn primed_from(table: &[u8]) -> Self {
        let mut m = Self::fresh();
        for (b, e) in m.bits_mut().zip(table.chunks_exact(3)) {
            if e[2] > 0 {
                *b = BitModel::primed(u16::from_le_bytes([e[0], e[1]]), u16::from(e[2]));
            }
        }
        m
    }

    /// The models a layer of a file starts from: [`PRIMED`]'s states.
    fn primed() -> Self {
        Self::primed_from(PRIMED)
    }

    /// Every binary model but the long prefixes', in a fixed order.
    fn bits_mut(&mut self) -> impl Iterator<Item = &mut BitModel> {
        let m = &mut self.mixed;
        let f = &mut self.flags;
        m.ll.iter_mut()
            .chain(m.local.iter_mut())
            .chain(m.tree.iter_mut())
            .chain(m.near.iter_mut())
            .chain(f.nn.iter_mut())
            .chain(f.around.iter_mut())
            .chain(f.prev.iter_mut())
            .flat_map(IntModel::bits_mut)
            .chain(m.signs.iter_mut())
    }

    /// Their states in [`PRIMED`]'s layout, each confidence capped at `cap` (≤ 255).
    #[cfg(any(test, feature = "bench"))]
    pub(crate) fn table(&mut self, cap: u16) -> Vec<u8> {
        let mut t = Vec::new();
        for b in self.bits_mut() {
            let (p1, seen) = b.state();
            t.extend_from_slice(&p1.to_le_bytes());
            t.push(seen.min(cap).min(255) as u8);
        }
        t
    }
}

/// Walks every coefficient of `q` in coding order, the run coder: `code(site, k, held)`
/// codes (or decodes) each coefficient at its [`Site`] (`held`: what `q` holds there, the
/// encoder's value) and returns it; the walk stores it for the contexts of those after
/// it, which read only coefficients already walked. Where
/// a run of [`RUN`] coefficients of a band row starts and everything around it already
/// walked is zero (the row above from one west of it to one past its east end, the two
/// west of it, its parents, the co-located coefficients of the bands of its level walked
/// before), one flag says whether any of it is not zero; a run flagged zero is not walked
/// further. Everything else is walked the same either way, with the same contexts.
fn walk_mixed<C: FnMut(Site<'_>, usize, i64) -> Result<i64>>(
    q: &mut [i64],
    rows: usize,
    cols: usize,
    levels: usize,
    models: &mut WalkModels,
    code: C,
) -> Result<()> {
    walk_mixed_above(q, rows, cols, levels, 0, models, code)
}

/// [`walk_mixed`] of the bands above level `skip` alone (the `LL` band and the detail
/// bands of levels `levels` down to `skip + 1`): bands are coded coarse to fine, so the
/// walk stops where the bands of level `skip` begin, their coefficients left 0.
fn walk_mixed_above<C: FnMut(Site<'_>, usize, i64) -> Result<i64>>(
    q: &mut [i64],
    rows: usize,
    cols: usize,
    levels: usize,
    skip: usize,
    models: &mut WalkModels,
    mut code: C,
) -> Result<()> {
    let all = bands(rows, cols, levels);
    let WalkModels { mixed: m, flags: f } = models;
    for (bi, b) in all.iter().enumerate() {
        if !b.ll && b.level <= skip {
            break;
        }
        if b.ll {
            ll_band(q, cols, b, &mut m.ll, |model, pred, held| {
                code(Site::Ll(model, pred), usize::MAX, held)
            })?;
            continue;
        }
        let parent = (b.level < levels).then(|| all[bi - 3]);
        // The bands of this level coded before this one, co-located.
        let siblings = &all[bi - b.orient..bi];
        let bc = if b.hh { 3 } else { 0 } + (b.level - 1).min(2);
        for i in 0..b.h {
            // The previous run's flag in this row: none, zero, not zero.
            let mut prev = 0usize;
            // The parent place whose sums ([`parent_sums`]) were last taken, and they.
            let mut held_parent = (usize::MAX, (0, 0));
            let row0 = (b.r0 + i) * cols + b.c0;
            let mut j = 0;
            while j < b.w {
                let k = row0 + j;
                let a = |k: usize| q[k].unsigned_abs();
                if j % RUN == 0 && j + RUN <= b.w {
                    let row = k;
                    let west = (j > 0 && a(row - 1) != 0) || (j > 1 && a(row - 2) != 0);
                    let above = || {
                        i > 0 && {
                            let u = row - cols;
                            let lo = if j > 0 { u - 1 } else { u };
                            let hi = (u + RUN + 1).min(u - j + b.w);
                            nonzero(&q[lo..hi])
                        }
                    };
                    let sib = || {
                        siblings.iter().any(|sb| {
                            i < sb.h && {
                                let s0 = (sb.r0 + i) * cols + sb.c0 + j;
                                let s1 = (sb.r0 + i) * cols + sb.c0 + (j + RUN).min(sb.w);
                                s0 < s1 && nonzero(&q[s0..s1])
                            }
                        })
                    };
                    // The parents of the run, and the sum of their neighbours (taken only
                    // where nothing nearer rules the flag out).
                    let quiet = !(west || above() || sib());
                    let parents = quiet.then(|| {
                        parent.map_or((0, 0), |pb| {
                            let pi = (i / 2).min(pb.h - 1);
                            let c1 = ((j + RUN - 1) / 2).min(pb.w - 1);
                            parents(q, cols, &pb, pi, (j / 2).min(pb.w - 1), c1)
                        })
                    });
                    if let Some((0, around)) = parents {
                        let nn = i > 1 && {
                            let u = row - 2 * cols;
                            nonzero(&q[u..u + RUN])
                        };
                        let held = nonzero(&q[row..row + RUN]);
                        let site = Site::Flag(
                            [
                                &mut f.nn[bc * FLAG_NN + usize::from(nn)],
                                &mut f.around[bc * FLAG_AROUND + around.min(2) as usize],
                                &mut f.prev[bc * FLAG_PREV + prev],
                            ],
                            &mut f.mixer,
                        );
                        let set = code(site, usize::MAX, i64::from(held))? != 0;
                        prev = 1 + usize::from(set);
                        if !set {
                            q[k..k + RUN].fill(0);
                            j += RUN;
                            continue;
                        }
                    }
                }
                let sign = |k: usize| (q[k].signum() + 1) as usize;
                let (w, ww, sw) = match j {
                    0 => (0, 0, 1),
                    1 => (a(k - 1), 0, sign(k - 1)),
                    _ => (a(k - 1), a(k - 2), sign(k - 1)),
                };
                let (n, nw, ne, nn, sn) = if i > 0 {
                    let u = k - cols;
                    (
                        a(u),
                        if j > 0 { a(u - 1) } else { 0 },
                        if j + 1 < b.w { a(u + 1) } else { 0 },
                        if i > 1 { a(u - cols) } else { 0 },
                        sign(u),
                    )
                } else {
                    (0, 0, 0, 0, 1)
                };
                // Two neighbours along the row share a parent (its band is walked).
                let (p, around) = match &parent {
                    None => (0, 0),
                    Some(pb) => {
                        let pj = (j / 2).min(pb.w - 1);
                        if pj != held_parent.0 {
                            let pi = (i / 2).min(pb.h - 1);
                            held_parent = (pj, parent_sums(q, cols, pb, pi, pj));
                        }
                        held_parent.1
                    }
                };
                let sib: u64 = siblings
                    .iter()
                    .filter(|sb| i < sb.h && j < sb.w)
                    .map(|sb| a((sb.r0 + i) * cols + sb.c0 + j))
                    .sum();
                let local = bc * LOCAL + bucket_of(2 * (w + n) + nw + ne + ww + nn, &LOCAL_OF);
                let tree =
                    (bc * 3 + sib.min(2) as usize) * TREE + bucket_of(2 * p + around, &TREE_OF);
                let near = bc * CLASSES + class(2 * (w + n) + nw + ne + 2 * p);
                let site = Site::Detail(
                    [&mut m.local[local], &mut m.tree[tree], &mut m.near[near]],
                    &mut m.signs[b.orient * 9 + sw * 3 + sn],
                    &mut m.mixer,
                );
                let v = code(site, k, q[k])?;
                if v.unsigned_abs() > MAX_MAGNITUDE {
                    return Err(Error::corrupt(format!("detail layer: coefficient {v}")));
                }
                q[k] = v;
                j += 1;
            }
        }
    }
    Ok(())
}

/// [`parents`] of the one place `(pi, pj)`: its `|q|` and the sum over its neighbours in
/// the band. (Once for every other coefficient walked: `parents` with `c0 = c1` takes
/// 1.9 M more instructions to decode `hill3` under 2,750 bytes, 2% of the decode.)
#[inline]
fn parent_sums(q: &[i64], cols: usize, pb: &Band, pi: usize, pj: usize) -> (u64, u64) {
    let k = (pb.r0 + pi) * cols + pb.c0 + pj;
    let a = |k: usize| q[k].unsigned_abs();
    let mut around = 0;
    if pi > 0 {
        around += a(k - cols);
    }
    if pi + 1 < pb.h {
        around += a(k + cols);
    }
    if pj > 0 {
        around += a(k - 1);
    }
    if pj + 1 < pb.w {
        around += a(k + 1);
    }
    (a(k), around)
}

/// The sum of `|q|` over the places `c0..=c1` of row `pi` of band `pb`, and over their
/// neighbours in the band (north and south of each, west of the first, east of the last).
fn parents(q: &[i64], cols: usize, pb: &Band, pi: usize, c0: usize, c1: usize) -> (u64, u64) {
    let row = |r: usize| {
        let s = (pb.r0 + r) * cols + pb.c0;
        &q[s..s + pb.w]
    };
    let here = row(pi);
    let mut around = 0;
    if pi > 0 {
        around += magnitude(&row(pi - 1)[c0..=c1]);
    }
    if pi + 1 < pb.h {
        around += magnitude(&row(pi + 1)[c0..=c1]);
    }
    if c0 > 0 {
        around += here[c0 - 1].unsigned_abs();
    }
    if c1 + 1 < pb.w {
        around += here[c1 + 1].unsigned_abs();
    }
    (magnitude(&here[c0..=c1]), around)
}

/// Whether any of `q` is not zero: every value looked at (an early exit is a branch
/// mispredicted once a run).
fn nonzero(q: &[i64]) -> bool {
    q.iter().fold(0, |acc, &v| acc | v) != 0
}

/// The sum of `|q|`.
fn magnitude(q: &[i64]) -> u64 {
    q.iter().map(|v| v.unsigned_abs()).sum()
}

/// The grid that quantised coefficients `q` (Mallat layout) rebuild, in `q`'s own
/// memory (a decoder's coefficients are not needed after).
fn rebuild(
    q: Vec<i64>,
    rows: usize,
    cols: usize,
    levels: usize,
    delta: f64,
    theta: u8,
) -> Vec<f64> {
    let mut x = dequantise_above(q, rows, cols, levels, 0, delta, theta);
    wavelet::inverse(&mut x, rows, cols, levels);
    x
}

/// The wavelet coefficients that the multiples `q` stand for (before the inverse), in
/// the bands above level `skip` (all of them for 0; `q` may hold only the rows those
/// bands lie in).
fn dequantise_above(
    q: Vec<i64>,
    rows: usize,
    cols: usize,
    levels: usize,
    skip: usize,
    delta: f64,
    theta: u8,
) -> Vec<f64> {
    // Every |q| is at most MAX_MAGNITUDE < 2^53: exact as f64, so the values below are
    // those of the integers.
    let mut x: Vec<f64> = q.into_iter().map(|v| v as f64).collect();
    let off = f64::from(theta) / 64.0;
    for b in bands(rows, cols, levels) {
        if !b.ll && b.level <= skip {
            break;
        }
        let step = delta / b.norm;
        for i in 0..b.h {
            let k = (b.r0 + i) * cols + b.c0;
            for v in &mut x[k..k + b.w] {
                if *v == 0.0 {
                    continue;
                }
                *v = if b.ll {
                    *v * step
                } else {
                    v.signum() * (v.abs() - off) * step
                };
            }
        }
    }
    x
}

/// The wavelet coefficients of a residual, what every detail layer of it shares whatever
/// its step.
pub(crate) struct Transform {
    x: Vec<f64>,
    rows: usize,
    cols: usize,
    levels: usize,
}

impl Transform {
    /// The transform of `residual` (`rows` x `cols`, finite).
    pub(crate) fn new(residual: &[f64], rows: usize, cols: usize) -> Self {
        let levels = wavelet::levels_for(rows, cols);
        let mut x = residual.to_vec();
        wavelet::forward(&mut x, rows, cols, levels);
        Self {
            x,
            rows,
            cols,
            levels,
        }
    }

    /// The detail layer at base step `delta`, coded by the run coder (what this release
    /// writes): its payload and its quantised coefficients (for [`Self::rebuild`]).
    ///
    /// # Errors
    /// [`Error::InvalidConfig`] for a step that is not finite and positive or a
    /// coefficient too large to code at it.
    pub(crate) fn encode(&self, delta: f64) -> Result<(Vec<u8>, Vec<i64>)> {
        self.encode_weighted(delta, RDO_WEIGHT)
    }

    /// [`Self::encode`], its ±1s weighed against 0s at `kappa` (0: never coded as 0).
    fn encode_weighted(&self, delta: f64, kappa: f64) -> Result<(Vec<u8>, Vec<i64>)> {
        self.encode_from(delta, kappa, &mut WalkModels::primed())
    }

    /// Codes the layer by the run coder at step `delta` from `models` as they stand,
    /// leaving them as the walk left them (how [`PRIMED`]'s states are learned).
    ///
    /// # Errors
    /// As [`Self::encode`].
    #[cfg(any(test, feature = "bench"))]
    pub(crate) fn learn(&self, delta: f64, models: &mut WalkModels) -> Result<usize> {
        Ok(self.encode_from(delta, RDO_WEIGHT, models)?.0.len())
    }

    /// [`Self::encode_weighted`] from `models`.
    fn encode_from(
        &self,
        delta: f64,
        kappa: f64,
        models: &mut WalkModels,
    ) -> Result<(Vec<u8>, Vec<i64>)> {
        if !(delta.is_finite() && delta > 0.0) {
            return Err(Error::config(format!("detail step {delta}")));
        }
        let (rows, cols, levels, x) = (self.rows, self.cols, self.levels, &self.x);
        let mut q = vec![0i64; rows * cols];
        // |c| / step of each coefficient quantised to 1 or -1 (else 0): what coding it
        // saves in distortion, `2u - 1` squared base steps, against zero.
        let mut unit = vec![0f32; rows * cols];
        for b in bands(rows, cols, levels) {
            let step = delta / b.norm;
            let tau = if b.ll { 0.5 } else { TAU };
            for i in 0..b.h {
                for j in 0..b.w {
                    let k = (b.r0 + i) * cols + b.c0 + j;
                    // Not negative: its floor is its whole part (no library call).
                    let a = x[k].abs() / step + tau;
                    if a.is_nan() || a >= MAX_MAGNITUDE as f64 {
                        return Err(Error::config(format!(
                            "detail step {delta} is too fine for a coefficient of {}",
                            x[k]
                        )));
                    }
                    q[k] = if x[k] < 0.0 { -(a as i64) } else { a as i64 };
                    if !b.ll && q[k].abs() == 1 {
                        unit[k] = (a - tau) as f32;
                    }
                }
            }
        }
        let mut enc = Encoder::default();
        // The walk's contexts read only coefficients already walked, which the encoder
        // knows: it walks `q` itself, each coefficient left as it is.
        walk_mixed(
            &mut q,
            rows,
            cols,
            levels,
            models,
            |site, k, x| match site {
                Site::Ll(model, pred) => {
                    enc.int(model, x - pred);
                    Ok(x)
                }
                Site::Flag(mut models, mixer) => {
                    encode_flag(&mut enc, mixer, &mut models, x != 0);
                    Ok(x)
                }
                Site::Detail(mut models, sign, mixer) => {
                    let x = if x.abs() == 1 && kappa > 0.0 {
                        let (b0, b1) = bits_of_zero_and_one(mixer, &mut models, sign, x < 0);
                        let gain = 2.0 * f64::from(unit[k]) - 1.0;
                        if gain < kappa * (b1 - b0) {
                            0
                        } else {
                            x
                        }
                    } else {
                        x
                    };
                    encode_int_with_sign(&mut enc, mixer, &mut models, Some(sign), x);
                    Ok(x)
                }
            },
        )?;
        let mut w = Writer::default();
        w.f64(delta);
        w.u8(levels as u8);
        w.u8(THETA_64THS);
        w.bytes(&enc.finish());
        Ok((w.buf, q))
    }

    /// The grid that the layer of quantised coefficients `q` at step `delta` decodes to.
    pub(crate) fn rebuild(&self, q: &[i64], delta: f64) -> Vec<f64> {
        rebuild(
            q.to_vec(),
            self.rows,
            self.cols,
            self.levels,
            delta,
            THETA_64THS,
        )
    }
}

/// The detail layer of `residual` (`rows` x `cols`, finite) at base step `delta`: its
/// payload and the grid it decodes to.
///
/// # Errors
/// [`Error::InvalidConfig`] for a step that is not finite and positive or a coefficient
/// too large to code at it.
#[cfg(test)]
pub(crate) fn encode(
    residual: &[f64],
    rows: usize,
    cols: usize,
    delta: f64,
) -> Result<(Vec<u8>, Vec<f64>)> {
    let t = Transform::new(residual, rows, cols);
    let (bytes, q) = t.encode(delta)?;
    let decoded = t.rebuild(&q, delta);
    Ok((bytes, decoded))
}

/// The grid a detail payload decodes to (`rows` x `cols`).
///
/// # Errors
/// [`Error::Corrupt`] for a payload that is not one.
pub(crate) fn decode(payload: &[u8], rows: usize, cols: usize) -> Result<Vec<f64>> {
    decode_from(payload, rows, cols, &mut WalkModels::primed())
}

/// The detail layer seen through a low-pass of `2^skip` cells, at a fraction of
/// [`decode`]'s cost (the bands of the `skip` finest levels, three quarters of the
/// coefficients each, are neither decoded nor inverted): `(values, cols, skip)` where
/// the cell `(r, c)` of the tile has the value `values[(r >> s) * cols + (c >> s)]`
/// for the `s` (at most `skip`: the layer's levels) returned.
pub(crate) fn decode_coarse(
    payload: &[u8],
    rows: usize,
    cols: usize,
    skip: usize,
) -> Result<(Vec<f64>, usize, usize)> {
    let (q, levels, delta, theta) =
        walk_above(payload, rows, cols, skip, &mut WalkModels::primed())?;
    let s = skip.min(levels);
    let mut x = dequantise_above(q, rows, cols, levels, s, delta, theta);
    wavelet::inverse_above(&mut x, rows, cols, levels, s);
    let (rs, cs) = (wavelet::sides(rows, s)[s], wavelet::sides(cols, s)[s]);
    let scale = wavelet::low_gain().powi(2 * s as i32);
    let mut low = Vec::with_capacity(rs * cs);
    for i in 0..rs {
        low.extend(x[i * cols..i * cols + cs].iter().map(|v| v / scale));
    }
    finite(&low, delta)?;
    Ok((low, cs, s))
}

/// [`decode`] with the models starting from `models`.
fn decode_from(
    payload: &[u8],
    rows: usize,
    cols: usize,
    models: &mut WalkModels,
) -> Result<Vec<f64>> {
    decode_above(payload, rows, cols, 0, models)
}

/// The quantised coefficients of the bands above level `skip` ([`walk_mixed_above`]),
/// with the layer's levels, base step and reconstruction offset.
fn walk_above(
    payload: &[u8],
    rows: usize,
    cols: usize,
    skip: usize,
    models: &mut WalkModels,
) -> Result<(Vec<i64>, usize, f64, u8)> {
    let mut r = Reader::new(payload, "detail layer");
    let delta = r.f64()?;
    let levels = usize::from(r.u8()?);
    let theta = r.u8()?;
    // Any finite positive step (grids of any magnitude take one); what it rebuilds is
    // checked below.
    if !(delta.is_finite() && delta > 0.0) {
        return Err(Error::corrupt(format!("detail layer: step {delta}")));
    }
    if levels > MAX_LEVELS || levels > wavelet::levels_for(rows, cols) || theta > 32 {
        return Err(Error::corrupt(format!(
            "detail layer: {levels} levels, offset {theta}/64 on a {rows}x{cols} tile"
        )));
    }
    let mut dec = Decoder::new(r.take(r.remaining())?, "detail layer")?;
    // The bands above level `skip` lie in the first `sides(rows)[skip]` rows.
    let reach = if skip == 0 {
        rows
    } else {
        wavelet::sides(rows, levels)[skip.min(levels)]
    };
    let mut q = vec![0i64; reach * cols];
    walk_mixed_above(
        &mut q,
        rows,
        cols,
        levels,
        skip,
        models,
        |site, _, _| match site {
            Site::Ll(model, pred) => Ok(pred.saturating_add(dec.int(model)?)),
            Site::Flag(mut models, mixer) => {
                Ok(i64::from(decode_flag(&mut dec, mixer, &mut models)?))
            }
            Site::Detail(mut models, sign, mixer) => {
                decode_int_with_sign(&mut dec, mixer, &mut models, Some(sign))
            }
        },
    )?;
    Ok((q, levels, delta, theta))
}

/// Refuses rebuilt values past the range of `f64` (a damaged step `delta`).
fn finite(x: &[f64], delta: f64) -> Result<()> {
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::corrupt(format!(
            "detail layer: step {delta} rebuilds values past the range of f64"
        )));
    }
    Ok(())
}

/// [`decode_from`] of the bands above level `skip` ([`walk_mixed_above`]).
fn decode_above(
    payload: &[u8],
    rows: usize,
    cols: usize,
    skip: usize,
    models: &mut WalkModels,
) -> Result<Vec<f64>> {
    let (q, levels, delta, theta) = walk_above(payload, rows, cols, skip, models)?;
    let x = rebuild(q, rows, cols, levels, delta, theta);
    finite(&x, delta)?;
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn residual(rows: usize, cols: usize) -> Vec<f64> {
        let g = crate::synthetic::fractal_terrain(rows, cols, 40.0, 5);
        let smooth = crate::synthetic::fractal_terrain(rows, cols, 40.0, 6);
        (0..rows * cols)
            .map(|i| g.values()[i] - smooth.values()[i] + ((i * 7919) % 13) as f64 - 6.0)
            .collect()
    }

    #[test]
    fn the_bucket_tables_are_the_buckets() {
        use crate::codec::entropy::bucket;
        for m in (0..200u64).chain([1 << 40, u64::MAX]) {
            assert_eq!(class(m), bucket(m, &CLASS_UPPER), "{m}");
            assert_eq!(bucket_of(m, &LOCAL_OF), bucket(m, &LOCAL_UPPER), "{m}");
            assert_eq!(bucket_of(m, &TREE_OF), bucket(m, &TREE_UPPER), "{m}");
        }
    }

    #[test]
    fn the_decoder_rebuilds_the_encoders_grid_bit_for_bit() {
        for (rows, cols) in [(1, 1), (1, 9), (7, 5), (16, 16), (40, 33), (70, 129)] {
            let x = residual(rows, cols);
            for delta in [0.5, 3.0, 40.0] {
                let (bytes, mine) = encode(&x, rows, cols, delta).unwrap();
                let theirs = decode(&bytes, rows, cols).unwrap();
                assert!(
                    mine.iter()
                        .zip(&theirs)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{rows}x{cols} at {delta}"
                );
            }
        }
    }

    #[test]
    fn weighing_ones_against_zeros_lowers_the_rate_distortion_cost() {
        // Terrain-like residual with scattered single-cell bumps: many isolated ±1s at
        // the finest level, each dear to code. Weighed, the layer is smaller and its
        // cost D/Δ² + κ·bits (what the weighing minimises, decision by decision) lower.
        let (rows, cols) = (64, 80);
        for delta in [2.0, 4.0] {
            let mut x: Vec<f64> = residual(rows, cols).iter().map(|v| v * 0.2).collect();
            for k in (0..x.len()).step_by(37) {
                x[k] += 1.2 * delta * if k % 2 == 0 { 1.0 } else { -1.0 };
            }
            let t = Transform::new(&x, rows, cols);
            let cost = |kappa: f64| {
                let (bytes, q) = t.encode_weighted(delta, kappa).unwrap();
                let y = t.rebuild(&q, delta);
                let d: f64 = x.iter().zip(&y).map(|(a, b)| (a - b) * (a - b)).sum();
                // The decoder rebuilds what the encoder kept.
                let back = decode(&bytes, rows, cols).unwrap();
                assert!(back.iter().zip(&y).all(|(a, b)| a.to_bits() == b.to_bits()));
                (
                    bytes.len(),
                    d / (delta * delta),
                    q.iter().filter(|&&v| v != 0).count(),
                )
            };
            let (plain_bytes, plain_d, plain_nonzero) = cost(0.0);
            let (bytes, d, nonzero) = cost(RDO_WEIGHT);
            assert!(
                bytes < plain_bytes,
                "{delta}: {bytes} B against {plain_bytes}"
            );
            assert!(nonzero < plain_nonzero && d > plain_d, "{delta}");
            let j = |b: usize, d: f64| d + RDO_WEIGHT * 8.0 * b as f64;
            assert!(
                j(bytes, d) < j(plain_bytes, plain_d),
                "{delta}: {} against {}",
                j(bytes, d),
                j(plain_bytes, plain_d)
            );
        }
    }

    #[test]
    fn finer_steps_cost_more_and_err_less() {
        let (rows, cols) = (64, 80);
        let x = residual(rows, cols);
        let mut last: Option<(usize, f64)> = None;
        for delta in [16.0, 8.0, 4.0, 2.0, 1.0, 0.5] {
            let (bytes, y) = encode(&x, rows, cols, delta).unwrap();
            let rms = (x
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                / x.len() as f64)
                .sqrt();
            // A uniform quantiser of an orthogonal-like transform: RMS near step/√12.
            assert!(rms < 0.6 * delta, "{delta}: {rms}");
            if let Some((n, r)) = last {
                assert!(
                    bytes.len() > n && rms < r,
                    "{delta}: {} B {rms}",
                    bytes.len()
                );
            }
            last = Some((bytes.len(), rms));
        }
        // Nothing to code costs a few bytes: from the learned states, which expect
        // terrain's nonzero coefficients, under 40 (34; an empty layer is never the
        // file: the search takes the lattice alone instead).
        let (bytes, y) = encode(&vec![0.0; rows * cols], rows, cols, 1.0).unwrap();
        let few = 24 + 16;
        assert!(
            bytes.len() < few && y.iter().all(|&v| v == 0.0),
            "{}",
            bytes.len()
        );
    }

    #[test]
    fn damaged_payloads_are_refused_or_decode_finite() {
        let (rows, cols) = (33, 47);
        let (bytes, _) = encode(&residual(rows, cols), rows, cols, 2.0).unwrap();
        assert!(encode(&residual(rows, cols), rows, cols, 0.0).is_err());
        assert!(encode(&residual(rows, cols), rows, cols, f64::NAN).is_err());
        // A header cut short (the stream's own damage is the container's CRC's to find).
        for cut in [0, 5, 9, 13] {
            assert!(decode(&bytes[..cut], rows, cols).is_err(), "cut at {cut}");
        }
        let mut bad = bytes.clone();
        bad[8] = 9; // levels past the tile's
        assert!(decode(&bad, rows, cols).is_err());
        let mut bad = bytes.clone();
        bad[9] = 33; // reconstruction offset past half a step
        assert!(decode(&bad, rows, cols).is_err());
        let mut bad = bytes.clone();
        bad[..8].copy_from_slice(&f64::INFINITY.to_le_bytes());
        assert!(decode(&bad, rows, cols).is_err());
        // A step so large that its coefficients rebuild past the range of f64: refused,
        // where a step as large whose values stay finite decodes.
        let mut bad = bytes.clone();
        bad[..8].copy_from_slice(&f64::MAX.to_le_bytes());
        let err = decode(&bad, rows, cols).map(|x| x.len()).unwrap_err();
        assert!(err.to_string().contains("past the range"), "{err}");
        let mut big = bytes.clone();
        big[..8].copy_from_slice(&1e290f64.to_le_bytes());
        assert!(decode(&big, rows, cols)
            .unwrap()
            .iter()
            .all(|v| v.is_finite()));
        // Flipped stream bytes: an error or a grid of finite values, never a panic.
        for i in 10..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x5a;
            if let Ok(g) = decode(&b, rows, cols) {
                assert!(g.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn the_included_starting_states_fit_the_models_and_are_learned() {
        // One entry (probability, confidence) per model, in the models' order.
        let mut fresh = WalkModels::fresh();
        assert_eq!(fresh.bits_mut().count() * 3, PRIMED.len());
        assert!(fresh.table(255).chunks_exact(3).all(|e| e == [0, 128, 0]));
        let mut primed = WalkModels::primed_from(PRIMED);
        assert_eq!(
            primed.table(255),
            PRIMED,
            "the states read back as included"
        );
        let learned = PRIMED.chunks_exact(3).filter(|e| e[2] > 0).count();
        assert!(learned > 1000, "{learned} models with a learned state");
    }

    #[test]
    fn a_layer_from_the_learned_states_is_smaller_at_low_rates() {
        // A terrain-like residual: starting from states learned on terrain costs fewer
        // bytes than learning from ½ where the layer is short.
        let t = residual_transform(256, 256);
        for delta in [40.0, 20.0] {
            let (fresh, q) = t
                .encode_from(delta, RDO_WEIGHT, &mut WalkModels::fresh())
                .unwrap();
            let (primed, qp) = t.encode(delta).unwrap();
            assert!(
                primed.len() < fresh.len(),
                "at {delta}: {} against {}",
                primed.len(),
                fresh.len()
            );
            assert_eq!(decode(&primed, 256, 256).unwrap(), t.rebuild(&qp, delta));
            assert_eq!(
                decode_from(&fresh, 256, 256, &mut WalkModels::fresh()).unwrap(),
                t.rebuild(&q, delta)
            );
        }
    }

    /// The transform of a fractal terrain's residual (`rows` x `cols`): one smooth
    /// terrain less another.
    fn residual_transform(rows: usize, cols: usize) -> Transform {
        let g = crate::synthetic::fractal_terrain(rows, cols, 40.0, 5);
        let smooth = crate::synthetic::fractal_terrain(rows, cols, 40.0, 2);
        let x: Vec<f64> = (0..rows * cols)
            .map(|i| g.values()[i] - smooth.values()[i])
            .collect();
        Transform::new(&x, rows, cols)
    }
}
