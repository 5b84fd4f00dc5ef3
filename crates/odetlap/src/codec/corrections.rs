//! The correction layer: the step and one multiple per valid cell,
//! range coded with contexts that the decoder knows before the cell.
//!
//! Payload: the step (f64), then one range-coded stream of the multiples in row-major
//! order over the valid cells. The context of a cell combines
//! - the decoded multiples west and north, each clipped to `−2..=2`, and north-west and
//!   north-east, each clipped to `−1..=1` (0 past the grid's edge and on voids); the
//!   corrections are spatially correlated in sign as well as in size, which a count of
//!   non-zero neighbours (an earlier draft's context) does not see;
//! - the sum of the multiples two cells west, two north, and one north and two east or
//!   two west, clipped to `−2..=2`;
//! - the steepness bucket of the cell's lattice block (see [`steepness`]), from the
//!   stored integers alone, so every decoder computes the same context bit for bit.
//!
//! On the 2014x2199 GEBCO DEM within 20 m the near contexts code the layer 17% smaller
//! than that draft's (measured as empirical conditional entropies, 748 KB to 618 KB); the
//! farther sum took the file from 807,816 to 779,936 bytes (its sign alone: 784,528; a
//! further bucket of the farther magnitudes: 777,800, but larger files on 400x400 tiles).

use super::bytes::{Reader, Writer};
use super::entropy::{BitModel, Decoder, Encoder, IntModel};
use super::lattice::LatticeValues;
use super::mixing;
use crate::error::{Error, Result};

/// Steepness buckets of a lattice block.
const STEEP: usize = 3;
/// Contexts: 5 (west) x 5 (north) x 3 (north-west) x 3 (north-east) x [`STEEP`] x
/// [`FAR`].
const CONTEXTS: usize = 5 * 5 * 3 * 3 * STEEP * FAR;
/// Buckets of the farther neighbours' sum.
const FAR: usize = 5;

/// Per lattice node: the steepness bucket of its block, from the node's neighbours'
/// quantised values (central differences across the lattice, one-sided at its edges):
/// 0 below 0.4 correction steps a cell, 1 below 1.2, else 2.
pub(crate) fn steepness(lattice: &LatticeValues, step: f64) -> Vec<u8> {
    let s = lattice.shape;
    let v = |i: usize, j: usize| lattice.values[i * s.mc + j] as f64;
    let mut out = vec![0u8; s.nodes()];
    for i in 0..s.mr {
        for j in 0..s.mc {
            let (j0, j1) = (j.saturating_sub(1), (j + 1).min(s.mc - 1));
            let (i0, i1) = (i.saturating_sub(1), (i + 1).min(s.mr - 1));
            let gx = if j1 > j0 {
                (v(i, j1) - v(i, j0)) / ((j1 - j0) * s.sc) as f64
            } else {
                0.0
            };
            let gy = if i1 > i0 {
                (v(i1, j) - v(i0, j)) / ((i1 - i0) * s.sr) as f64
            } else {
                0.0
            };
            let g = (gx * gx + gy * gy).sqrt() * lattice.step / step;
            out[i * s.mc + j] = if g < 0.4 {
                0
            } else if g < 1.2 {
                1
            } else {
                2
            };
        }
    }
    out
}

/// The context of cell `(r, c)`: decoded multiples `k` so far, `steep` its block's bucket.
fn context(k: &[i64], cols: usize, r: usize, c: usize, steep: u8, model: Model) -> usize {
    let at = |rr: usize, cc: usize, m: i64| k[rr * cols + cc].clamp(-m, m) + m;
    let w = if c > 0 { at(r, c - 1, 2) } else { 2 };
    let (n, nw, ne) = if r > 0 {
        (
            at(r - 1, c, 2),
            if c > 0 { at(r - 1, c - 1, 1) } else { 1 },
            if c + 1 < cols { at(r - 1, c + 1, 1) } else { 1 },
        )
    } else {
        (2, 1, 1)
    };
    let near = (((steep as i64 * 5 + w) * 5 + n) * 3 + nw) * 3 + ne;
    if model == Model::Near {
        return near as usize;
    }
    // Two west, two north, and one north two east and two west: their sum, clipped.
    let raw = |rr: usize, cc: usize| k[rr * cols + cc];
    let mut far = 0i64;
    if c > 1 {
        far += raw(r, c - 2);
    }
    if r > 1 {
        far += raw(r - 2, c);
    }
    if r > 0 && c + 2 < cols {
        far += raw(r - 1, c + 2);
    }
    if r > 0 && c > 1 {
        far += raw(r - 1, c - 2);
    }
    let far = far.clamp(-2, 2) + 2;
    (near * FAR as i64 + far) as usize
}

/// Which contexts a layer is coded with (the byte after the step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Model {
    /// The near neighbours and the steepness (675 models): learns fastest, for small
    /// grids.
    Near,
    /// Those and the farther sum (3,375 models): 3.5% smaller on the GEBCO DEM within
    /// 20 m, 1% larger on a 400x400 tile within 1 m.
    NearFar,
    /// Three context models mixed (see [`mixing`](super::mixing)): the near and far one
    /// of [`Model::NearFar`], the farther sum with west and north, and the count of
    /// non-zero neighbours within two cells with the sign of the nearest.
    Mixed,
    /// [`Model::Mixed`] with a flag per block of [`BLOCK`] x [`BLOCK`] cells, coded at
    /// the first row of each band of blocks: a block whose flag is clear holds no
    /// correction and its cells are not coded (see [`Blocks`]).
    Blocks,
    /// [`Model::Blocks`]' multiples, each a multiple of the step away from a prediction
    /// from the decoded neighbours (models 4 to 6; see [`offsets`]).
    Predicted(Prediction),
}

/// How a layer of [`Model::Predicted`] predicts a cell's offset (what the layer adds to
/// the surface) from the decoded offsets west `W`, north `N`, north-west `NW` and
/// north-east `NE` ([`predict`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Prediction {
    /// `((2W + N) − NW + NE) / 3`, the lattice values' predictor.
    Weighted,
    /// The median edge detector of LOCO-I: `min(W, N)` when `NW ≥ max(W, N)`, `max(W, N)`
    /// when `NW ≤ min(W, N)`, else `(W + N) − NW`.
    Median,
    /// `Σ c_j·x_j` over the [`TAPS`] taps `W, N, NW, NE, WW, NN, NWW, NNE, NEE` (`NWW`:
    /// one row up, two columns west; `NNE`: two up, one east; `NEE`: one up, two east)
    /// in that order, each
    /// `c_j` a multiple of 1/4096 (the layer's own, fitted by least squares to the cells
    /// it codes): where a tap lies past the grid's edge, [`Prediction::Weighted`].
    Linear([f64; TAPS]),
}

/// Taps of [`Prediction::Linear`].
pub(crate) const TAPS: usize = 9;
/// The unit of [`Prediction::Linear`]'s coefficients.
pub(crate) const TAP_UNIT: f64 = 4096.0;

/// The prediction `p` of the offset of cell `i` of a `cols`-wide layer from the offsets
/// decoded before it (0 on voids): 0 at the first cell, `W` along the first row, `N` down
/// the first column, and `NE` taken as `N` in the last column.
#[inline]
pub(crate) fn predict(p: Prediction, offsets: &[f64], cols: usize, i: usize) -> f64 {
    let (r, c) = (i / cols, i % cols);
    if r == 0 {
        return if c == 0 { 0.0 } else { offsets[i - 1] };
    }
    let n = offsets[i - cols];
    if c == 0 {
        return n;
    }
    let w = offsets[i - 1];
    let nw = offsets[i - cols - 1];
    let ne = if c + 1 < cols {
        offsets[i - cols + 1]
    } else {
        n
    };
    match p {
        Prediction::Linear(t) if r >= 2 && c >= 2 && c + 2 < cols => {
            let x = [
                w,
                n,
                nw,
                ne,
                offsets[i - 2],
                offsets[i - 2 * cols],
                offsets[i - cols - 2],
                offsets[i - 2 * cols + 1],
                offsets[i - cols + 2],
            ];
            x.iter().zip(&t).fold(0.0, |s, (x, c)| s + c * x)
        }
        Prediction::Weighted | Prediction::Linear(_) => ((2.0 * w + n) - nw + ne) / 3.0,
        Prediction::Median => {
            if nw >= w.max(n) {
                w.min(n)
            } else if nw <= w.min(n) {
                w.max(n)
            } else {
                (w + n) - nw
            }
        }
    }
}

/// What a layer of multiples `k` of `step` adds to each cell of a `cols`-wide grid: `step·k`
/// without a prediction; with one, in row-major order, `predict(..) + step·k` (0 on
/// voids).
pub(crate) fn offsets(
    prediction: Option<Prediction>,
    step: f64,
    k: &[i64],
    cols: usize,
    void: Option<&[bool]>,
) -> Vec<f64> {
    let Some(p) = prediction else {
        return k.iter().map(|&k| step * k as f64).collect();
    };
    let mut out = vec![0.0; k.len()];
    for i in 0..k.len() {
        if void.is_some_and(|m| m[i]) {
            continue;
        }
        out[i] = predict(p, &out, cols, i) + step * k[i] as f64;
    }
    out
}

/// The context model byte of a layer's payload, if it has one.
pub(crate) fn model_code(payload: &[u8]) -> Option<u8> {
    payload.get(8).copied()
}

/// Side of the blocks of [`Model::Blocks`].
pub(crate) const BLOCK: usize = 32;

/// The flags of [`Model::Blocks`]: one per block of [`BLOCK`] x [`BLOCK`] cells (true:
/// the block holds a non-zero correction), each coded with the flags west and north of
/// it as context (4 bit models; false past the grid's edge).
struct Blocks {
    cols: usize,
    flags: Vec<bool>,
    models: [BitModel; 4],
}

impl Blocks {
    fn new(rows: usize, cols: usize) -> Self {
        Self {
            cols: cols.div_ceil(BLOCK),
            flags: vec![false; rows.div_ceil(BLOCK) * cols.div_ceil(BLOCK)],
            models: Default::default(),
        }
    }

    /// The context of block `(br, bc)`.
    fn context(&self, br: usize, bc: usize) -> usize {
        let w = bc > 0 && self.flags[br * self.cols + bc - 1];
        let n = br > 0 && self.flags[(br - 1) * self.cols + bc];
        usize::from(w) + 2 * usize::from(n)
    }

    /// Whether cell `(r, c)`'s block holds a correction.
    fn holds(&self, r: usize, c: usize) -> bool {
        self.flags[(r / BLOCK) * self.cols + c / BLOCK]
    }
}

impl Model {
    fn code(self) -> u8 {
        match self {
            Model::Near => 0,
            Model::NearFar => 1,
            Model::Mixed => 2,
            Model::Blocks => 3,
            Model::Predicted(Prediction::Weighted) => 4,
            Model::Predicted(Prediction::Median) => 5,
            Model::Predicted(Prediction::Linear(_)) => 6,
        }
    }

    /// The model its multiples are coded with.
    fn coder(self) -> Model {
        match self {
            Model::Predicted(_) => Model::Blocks,
            m => m,
        }
    }

    /// Its prediction, if any.
    pub(crate) fn prediction(self) -> Option<Prediction> {
        match self {
            Model::Predicted(p) => Some(p),
            _ => None,
        }
    }
    fn contexts(self) -> usize {
        match self {
            Model::Near => CONTEXTS / FAR,
            _ => CONTEXTS,
        }
    }
}

/// The steepness bucket of every cell's block.
fn block_of(lattice: &LatticeValues, steep: &[u8], r: usize, c: usize) -> u8 {
    let s = lattice.shape;
    steep[(r / s.sr).min(s.mr - 1) * s.mc + (c / s.sc).min(s.mc - 1)]
}

/// Encodes the layer: `step` and one multiple per cell of a `cols`-wide grid (`k` holds
/// 0 on voids, which are skipped).
pub(crate) fn encode(
    step: f64,
    k: &[i64],
    cols: usize,
    void: Option<&[bool]>,
    lattice: &LatticeValues,
    model: Model,
) -> Vec<u8> {
    let steep = steepness(lattice, step);
    let code = model.code();
    let prediction = model.prediction().map(|p| (p, step));
    let model = model.coder();
    let mut out = if matches!(model, Model::Mixed | Model::Blocks) {
        let mut w = Writer::default();
        w.f64(step);
        let mut enc = Encoder::default();
        let rows = k.len() / cols;
        let mut plane = Plane::new(rows, cols);
        for (r, line) in k.chunks_exact(cols).enumerate() {
            plane.row_mut(r).copy_from_slice(line);
        }
        let mut coder = Writing {
            enc: &mut enc,
            k,
            cols,
        };
        code_mixed(
            &mut plane, void, lattice, &steep, model, prediction, &mut coder,
        )
        .expect("the encoder knows every value");
        w.bytes(&enc.finish());
        w.buf
    } else {
        encode_with(step, k, cols, void, model.contexts(), |k, r, c| {
            context(k, cols, r, c, block_of(lattice, &steep, r, c), model)
        })
    };
    out.insert(8, code);
    if let Some((Prediction::Linear(t), _)) = prediction {
        let taps: Vec<u8> = t
            .iter()
            .flat_map(|c| ((c * TAP_UNIT) as i16).to_le_bytes())
            .collect();
        out.splice(9..9, taps);
    }
    out
}

/// The multiples of a layer with a border of zeros, two rows above and two columns on
/// either side, so the contexts read their neighbours without tests at the edges.
struct Plane {
    width: usize,
    data: Vec<i64>,
}

impl Plane {
    fn new(rows: usize, cols: usize) -> Self {
        Self {
            width: cols + 4,
            data: vec![0; (rows + 2) * (cols + 4)],
        }
    }
    /// Rows of its grid.
    fn rows(&self) -> usize {
        self.data.len() / self.width - 2
    }
    /// Where cell `(r, 0)` is.
    fn start(&self, r: usize) -> usize {
        (r + 2) * self.width + 2
    }
    fn row(&self, r: usize) -> &[i64] {
        let s = self.start(r);
        &self.data[s..s + self.width - 4]
    }
    fn row_mut(&mut self, r: usize) -> &mut [i64] {
        let s = self.start(r);
        let n = self.width - 4;
        &mut self.data[s..s + n]
    }
}

/// The two sides of [`code_mixed`].
trait MixedCoder {
    /// Codes the flag of block `(block row, block column)`.
    fn flag(&mut self, model: &mut BitModel, block: (usize, usize)) -> Result<bool>;
    /// Codes a cell's multiple (`known`: the plane's value, the encoder's to code).
    fn value(
        &mut self,
        mixer: &mut mixing::Mixer<3>,
        models: &mut [&mut IntModel; 3],
        known: i64,
    ) -> Result<i64>;
}

/// The encoder's side: the multiples `k` of a `cols`-wide grid.
struct Writing<'a> {
    enc: &'a mut Encoder,
    k: &'a [i64],
    cols: usize,
}

impl MixedCoder for Writing<'_> {
    fn flag(&mut self, model: &mut BitModel, (br, bc): (usize, usize)) -> Result<bool> {
        let rows = self.k.len() / self.cols;
        let cols = self.cols;
        let any = (br * BLOCK..((br + 1) * BLOCK).min(rows)).any(|r| {
            self.k[r * cols + bc * BLOCK..r * cols + ((bc + 1) * BLOCK).min(cols)]
                .iter()
                .any(|&x| x != 0)
        });
        self.enc.bit(model, any);
        Ok(any)
    }
    fn value(
        &mut self,
        mixer: &mut mixing::Mixer<3>,
        models: &mut [&mut IntModel; 3],
        known: i64,
    ) -> Result<i64> {
        mixing::encode_int(self.enc, mixer, models, known);
        Ok(known)
    }
}

/// The decoder's side.
struct Reading<'a>(&'a mut Decoder);

impl MixedCoder for Reading<'_> {
    fn flag(&mut self, model: &mut BitModel, _: (usize, usize)) -> Result<bool> {
        self.0.bit(model)
    }
    fn value(
        &mut self,
        mixer: &mut mixing::Mixer<3>,
        models: &mut [&mut IntModel; 3],
        _: i64,
    ) -> Result<i64> {
        let v = mixing::decode_int(self.0, mixer, models)?;
        if v.unsigned_abs() > 1 << 40 {
            return Err(Error::corrupt("CORR: a correction is out of range"));
        }
        Ok(v)
    }
}

/// The walk of [`Model::Mixed`] and [`Model::Blocks`] over `plane`, shared by the
/// encoder and the decoder (`coder`): the block flags at the first row of each band of
/// blocks, then each coded cell's multiple, which the plane then holds. With a
/// `prediction` (and the layer's step), the steepness contexts are the offsets' activity
/// ([`activity_row`]) and the offsets ([`offsets`]) are returned.
fn code_mixed(
    plane: &mut Plane,
    void: Option<&[bool]>,
    lattice: &LatticeValues,
    steep: &[u8],
    model: Model,
    prediction: Option<(Prediction, f64)>,
    coder: &mut impl MixedCoder,
) -> Result<Option<Vec<f64>>> {
    let cols = plane.width - 4;
    let rows = plane.rows();
    let s = lattice.shape;
    let block_col: Vec<usize> = (0..cols).map(|c| (c / s.sc).min(s.mc - 1)).collect();
    let mut m = MixedModels::new();
    let mut above = Above::new(cols);
    let mut blocks = (model == Model::Blocks).then(|| Blocks::new(rows, cols));
    let mut offsets = prediction.map(|_| vec![0.0; rows * cols]);
    let mut activity = vec![0u8; if prediction.is_some() { cols } else { 0 }];
    for r in 0..rows {
        if let Some(b) = blocks.as_mut() {
            if r % BLOCK == 0 {
                let br = r / BLOCK;
                for bc in 0..b.cols {
                    let ctx = b.context(br, bc);
                    b.flags[br * b.cols + bc] = coder.flag(&mut b.models[ctx], (br, bc))?;
                }
            }
        }
        let steep_row = &steep[(r / s.sr).min(s.mr - 1) * s.mc..][..s.mc];
        // A predicted layer's steepness is the activity of the offsets of the row above.
        if let (Some((_, step)), Some(o)) = (prediction, offsets.as_ref()) {
            activity_row(o, r, cols, step, &mut activity);
        }
        let start = plane.start(r);
        // The runs of columns whose blocks are coded (all of them without blocks).
        let runs: Vec<(usize, usize)> = match &blocks {
            None => vec![(0, cols)],
            Some(b) => (0..b.cols)
                .filter(|&bc| b.holds(r, bc * BLOCK))
                .map(|bc| (bc * BLOCK, ((bc + 1) * BLOCK).min(cols)))
                .collect(),
        };
        for (c0, c1) in runs {
            if prediction.is_some() {
                above.fill(plane, r, c0, c1, |c| activity[c]);
            } else {
                above.fill(plane, r, c0, c1, |c| steep_row[block_col[c]]);
            }
            for c in c0..c1 {
                if void.is_some_and(|v| v[r * cols + c]) {
                    continue;
                }
                let at = start + c;
                let ctx = above.contexts(c - c0, plane.data[at - 2], plane.data[at - 1]);
                let (mixer, [a, b, cm]) = m.models(ctx);
                plane.data[at] = coder.value(mixer, &mut [a, b, cm], plane.data[at])?;
            }
        }
        if let (Some((p, step)), Some(o)) = (prediction, offsets.as_mut()) {
            for (c, &k) in plane.row(r).iter().enumerate() {
                let i = r * cols + c;
                if !void.is_some_and(|v| v[i]) {
                    o[i] = predict(p, o, cols, i) + step * k as f64;
                }
            }
        }
    }
    Ok(offsets)
}

/// Activity buckets of a predicted layer's row `r` (its steepness contexts), from the
/// offsets of the row above (none for the first row): `|N − NW| + |N − NE|` in steps,
/// bucket 0 below [`ACTIVE`]`[0]`, 1 below [`ACTIVE`]`[1]`, else 2 (`NW` and `NE` taken
/// as `N` past the edges).
fn activity_row(offsets: &[f64], r: usize, cols: usize, step: f64, out: &mut [u8]) {
    if r == 0 {
        out.fill(0);
        return;
    }
    let above = &offsets[(r - 1) * cols..r * cols];
    let (t0, t1) = (ACTIVE[0] * step, ACTIVE[1] * step);
    for (c, b) in out.iter_mut().enumerate() {
        let n = above[c];
        let nw = if c > 0 { above[c - 1] } else { n };
        let ne = if c + 1 < cols { above[c + 1] } else { n };
        let a = (n - nw).abs() + (n - ne).abs();
        *b = if a < t0 {
            0
        } else if a < t1 {
            1
        } else {
            2
        };
    }
}

/// The activity thresholds of [`activity_row`], in steps.
/// (On the topobathy DEM within 5 m: 7,020 bytes without them; with thresholds 1 and 3,
/// 6,988; 2 and 6, 6,968; 3 and 10, 6,952; 4 and 12, 6,944. On a rugged 512x512 GEBCO
/// window within 50 m, 50,083 to 49,995 for all of them.)
const ACTIVE: [f64; 2] = [3.0, 10.0];

/// Clipped to `−2..=2` and shifted to `0..=4`.
fn c2(v: i64) -> i64 {
    v.clamp(-2, 2) + 2
}

/// Clipped to `−1..=1` and shifted to `0..=2`.
fn c1(v: i64) -> i64 {
    v.clamp(-1, 1) + 1
}

/// The three contexts of [`Model::Mixed`] for the cells of one row: the near and far
/// context of [`Model::NearFar`] (see [`context`]), the far sum with west and north, and
/// the count of non-zero cells within two (west, and the two rows above) with the sign of
/// the nearest four's sum. The plane's zero border stands for cells past the grid's edge,
/// as in [`context`]. What the rows above give is gathered for each run of coded columns
/// before it is coded ([`Above::fill`]); each cell then adds its two western neighbours.
struct Above {
    /// One per column of the run being coded.
    cells: Vec<Up>,
    /// Non-zero cells of a column of the two rows above (the border's included).
    column: Vec<u8>,
}

/// What a cell's contexts take from the two rows above it.
#[derive(Debug, Clone, Copy, Default)]
struct Up {
    /// `steep·225 + c2(n)·9 + c1(nw)·3 + c1(ne)`: the near context without west.
    near: i64,
    /// Two north, and one north and two east and two west: their sum.
    far: i64,
    /// North-west, north and north-east: their sum.
    sign: i64,
    /// `c2(n)·3 + steep`: the far-with-west-and-north context without the far sum and west.
    far_north: u16,
    /// Non-zero cells among the five (two west to two east) of each of the two rows above.
    busy: u8,
    steep: u8,
}

impl Above {
    fn new(cols: usize) -> Self {
        Self {
            cells: Vec::with_capacity(cols),
            column: Vec::with_capacity(cols + 4),
        }
    }

    /// Gathers the part of columns `from..to` of row `r` from the two rows above it in
    /// `plane`; `steep(c)` is the bucket of column `c`'s block.
    fn fill(
        &mut self,
        plane: &Plane,
        r: usize,
        from: usize,
        to: usize,
        steep: impl Fn(usize) -> u8,
    ) {
        let wd = plane.width;
        let at = plane.start(r) + from;
        let row2 = &plane.data[at - 2 * wd - 2..][..to - from + 4];
        let row1 = &plane.data[at - wd - 2..][..to - from + 4];
        self.column.clear();
        self.column.extend(
            row2.iter()
                .zip(row1)
                .map(|(&a, &b)| u8::from(a != 0) + u8::from(b != 0)),
        );
        self.cells.clear();
        self.cells.extend(
            row1.windows(5)
                .zip(&row2[2..])
                .zip(self.column.windows(5))
                .zip(from..to)
                .map(|(((w1, &n2), nz), c)| {
                    let (nww, nw, n, ne, nee) = (w1[0], w1[1], w1[2], w1[3], w1[4]);
                    let st = steep(c);
                    Up {
                        near: i64::from(st) * 225 + c2(n) * 9 + c1(nw) * 3 + c1(ne),
                        far: n2 + nee + nww,
                        sign: nw + n + ne,
                        far_north: (c2(n) * STEEP as i64) as u16 + u16::from(st),
                        busy: nz.iter().sum(),
                        steep: st,
                    }
                }),
        );
    }

    /// The three contexts of the run's column `i`, `ww` and `w` its decoded neighbours
    /// two and one west.
    #[inline]
    fn contexts(&self, i: usize, ww: i64, w: i64) -> [usize; 3] {
        let u = self.cells[i];
        let cw = c2(w);
        let near = u.near + cw * 45;
        let far = c2(ww + u.far);
        let full = near * FAR as i64 + far;
        let far = far * 75 + cw * 15 + i64::from(u.far_north);
        let busy = usize::from(u.busy) + usize::from(w != 0) + usize::from(ww != 0);
        let sign = c2(w + u.sign) as usize;
        let busy = (BUSY[busy] * 5 + sign) * STEEP + usize::from(u.steep);
        [full as usize, far as usize, busy]
    }
}

/// The three inputs of [`Model::Mixed`]: their models and the mixer.
struct MixedModels {
    near: Vec<IntModel>,
    far: Vec<IntModel>,
    busy: Vec<IntModel>,
    mixer: mixing::Mixer<3>,
}

/// Buckets of the count of non-zero neighbours of [`MixedModels`].
const BUSY: [usize; 13] = [0, 1, 2, 3, 4, 4, 5, 5, 5, 6, 6, 6, 6];

impl MixedModels {
    fn new() -> Self {
        Self {
            near: vec![IntModel::default(); CONTEXTS],
            far: vec![IntModel::default(); FAR * 5 * 5 * STEEP],
            busy: vec![IntModel::default(); 7 * 5 * STEEP],
            mixer: mixing::Mixer::new(),
        }
    }

    /// The mixer and the three models of `ctx`.
    fn models(&mut self, ctx: [usize; 3]) -> (&mut mixing::Mixer<3>, [&mut IntModel; 3]) {
        (
            &mut self.mixer,
            [
                &mut self.near[ctx[0]],
                &mut self.far[ctx[1]],
                &mut self.busy[ctx[2]],
            ],
        )
    }
}

/// Decodes the layer of a `rows` x `cols` grid: the step, one multiple per cell (0 on
/// voids) and the model's prediction.
#[cfg(any(test, feature = "bench"))]
pub(crate) fn decode(
    payload: &[u8],
    rows: usize,
    cols: usize,
    void: Option<&[bool]>,
    lattice: &LatticeValues,
) -> Result<(f64, Vec<i64>, Option<Prediction>)> {
    let (step, k, prediction, _) = decode_all(payload, rows, cols, void, lattice, true)?;
    Ok((step, k, prediction))
}

/// What a correction layer adds to each cell of its grid (0 on voids), row by row:
/// the offsets themselves, or (a layer that predicts nothing) its step and the plane of
/// multiples it decoded into, each offset `step · multiple` made as it is read (a grid
/// of `f64` fewer in memory).
pub(crate) struct Offsets(Held);

enum Held {
    Cells(Vec<f64>, usize),
    Plane(f64, Plane),
}

impl Offsets {
    /// `add(r, offsets of row r)` for every row in order.
    pub(crate) fn rows(&self, mut add: impl FnMut(usize, &[f64])) {
        match &self.0 {
            Held::Cells(o, cols) => o
                .chunks_exact(*cols)
                .enumerate()
                .for_each(|(r, o)| add(r, o)),
            Held::Plane(step, plane) => {
                let mut row = vec![0.0; plane.width - 4];
                for r in 0..plane.rows() {
                    for (o, &k) in row.iter_mut().zip(plane.row(r)) {
                        *o = step * k as f64;
                    }
                    add(r, &row);
                }
            }
        }
    }

    /// Every cell's offset, row-major.
    #[cfg(test)]
    fn to_vec(&self) -> Vec<f64> {
        let mut v = Vec::new();
        self.rows(|_, o| v.extend_from_slice(o));
        v
    }
}

/// What the layer of a `rows` x `cols` grid adds to each cell (0 on voids):
/// [`offsets`] of what [`decode`] gives, those of a predicted layer made as it decodes.
pub(crate) fn decode_offsets(
    payload: &[u8],
    rows: usize,
    cols: usize,
    void: Option<&[bool]>,
    lattice: &LatticeValues,
) -> Result<Offsets> {
    let (step, k, prediction, offsets) = decode_all(payload, rows, cols, void, lattice, false)?;
    Ok(Offsets(match offsets {
        Some(o) => o,
        None => Held::Cells(self::offsets(prediction, step, &k, cols, void), cols),
    }))
}

/// [`decode`], with a predicted layer's offsets; without `multiples`, the multiples of
/// a layer of mixed contexts are not gathered (empty) and its offsets are given.
#[allow(clippy::type_complexity)]
fn decode_all(
    payload: &[u8],
    rows: usize,
    cols: usize,
    void: Option<&[bool]>,
    lattice: &LatticeValues,
    multiples: bool,
) -> Result<(f64, Vec<i64>, Option<Prediction>, Option<Held>)> {
    let (step, rest) = read_step(payload)?;
    let (&code, stream) = rest
        .split_first()
        .ok_or_else(|| Error::Truncated("CORR: no context model".into()))?;
    let model = match code {
        0 => Model::Near,
        1 => Model::NearFar,
        2 => Model::Mixed,
        3 => Model::Blocks,
        4 => Model::Predicted(Prediction::Weighted),
        5 => Model::Predicted(Prediction::Median),
        6 => Model::Predicted(Prediction::Linear([0.0; TAPS])),
        _ => return Err(Error::corrupt(format!("CORR: context model {code}"))),
    };
    let (model, stream) = match model {
        Model::Predicted(Prediction::Linear(_)) => {
            if stream.len() < 2 * TAPS {
                return Err(Error::Truncated("CORR: the predictor's taps".into()));
            }
            let (taps, rest) = stream.split_at(2 * TAPS);
            let mut t = [0.0; TAPS];
            for (c, b) in t.iter_mut().zip(taps.chunks_exact(2)) {
                *c = f64::from(i16::from_le_bytes([b[0], b[1]])) / TAP_UNIT;
            }
            (Model::Predicted(Prediction::Linear(t)), rest)
        }
        m => (m, stream),
    };
    let prediction = model.prediction();
    let model = model.coder();
    let steep = steepness(lattice, step);
    if matches!(model, Model::Mixed | Model::Blocks) {
        let mut dec = Decoder::new(stream, "CORR stream")?;
        let mut plane = Plane::new(rows, cols);
        let offsets = code_mixed(
            &mut plane,
            void,
            lattice,
            &steep,
            model,
            prediction.map(|p| (p, step)),
            &mut Reading(&mut dec),
        )?;
        let mut k = Vec::new();
        if multiples {
            k = vec![0i64; rows * cols];
            for (r, line) in k.chunks_exact_mut(cols).enumerate() {
                line.copy_from_slice(plane.row(r));
            }
        }
        // `code_mixed` gives offsets exactly when the layer predicts.
        let held = match offsets {
            Some(o) => Held::Cells(o, cols),
            // What `offsets` gives without a prediction: the plane's multiples by step.
            None => Held::Plane(step, plane),
        };
        return Ok((step, k, prediction, Some(held)));
    }
    let k = decode_with(stream, rows, cols, void, model.contexts(), |k, r, c| {
        context(k, cols, r, c, block_of(lattice, &steep, r, c), model)
    })?;
    Ok((step, k, prediction, None))
}

/// A layer's payload: the step, then the multiples of the valid cells in row-major order,
/// each with the integer model `ctx(k so far, row, column)` of `contexts` (every
/// version's layer; only the contexts differ).
pub(crate) fn encode_with(
    step: f64,
    k: &[i64],
    cols: usize,
    void: Option<&[bool]>,
    contexts: usize,
    ctx: impl Fn(&[i64], usize, usize) -> usize,
) -> Vec<u8> {
    let mut w = Writer::default();
    w.f64(step);
    let mut enc = Encoder::default();
    let mut models = vec![IntModel::default(); contexts];
    for (i, &v) in k.iter().enumerate() {
        if void.is_some_and(|m| m[i]) {
            continue;
        }
        enc.int(&mut models[ctx(k, i / cols, i % cols)], v);
    }
    w.bytes(&enc.finish());
    w.buf
}

/// The step of a layer's payload (finite and > 0) and the stream after it.
pub(crate) fn read_step(payload: &[u8]) -> Result<(f64, &[u8])> {
    let mut r = Reader::new(payload, "CORR section");
    let step = r.f64()?;
    if !(step.is_finite() && step > 0.0) {
        return Err(Error::corrupt(format!("CORR: step {step}")));
    }
    Ok((step, r.take(r.remaining())?))
}

/// The multiples of a layer's stream (see [`encode_with`]), 0 on voids.
pub(crate) fn decode_with(
    stream: &[u8],
    rows: usize,
    cols: usize,
    void: Option<&[bool]>,
    contexts: usize,
    ctx: impl Fn(&[i64], usize, usize) -> usize,
) -> Result<Vec<i64>> {
    let mut dec = Decoder::new(stream, "CORR stream")?;
    let mut models = vec![IntModel::default(); contexts];
    let mut k = vec![0i64; rows * cols];
    for i in 0..rows * cols {
        if void.is_some_and(|m| m[i]) {
            continue;
        }
        let v = dec.int(&mut models[ctx(&k, i / cols, i % cols)])?;
        if v.unsigned_abs() > 1 << 40 {
            return Err(Error::corrupt("CORR: a correction is out of range"));
        }
        k[i] = v;
    }
    Ok(k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::LatticeShape;

    /// The mixed contexts of the cell at `at` of `plane`'s data read cell by cell, as
    /// the format defines them: the reference [`Above`] must agree with.
    fn reference_contexts(plane: &Plane, at: usize, steep: u8) -> [usize; 3] {
        let d = &plane.data;
        let wd = plane.width;
        let (row2, row1) = (
            &d[at - 2 * wd - 2..at - 2 * wd + 3],
            &d[at - wd - 2..at - wd + 3],
        );
        let (ww, w) = (d[at - 2], d[at - 1]);
        let (nww, nw, n, ne, nee) = (row1[0], row1[1], row1[2], row1[3], row1[4]);
        let steep = steep as i64;
        let near = (((steep * 5 + c2(w)) * 5 + c2(n)) * 3 + c1(nw)) * 3 + c1(ne);
        let far = c2(ww + row2[2] + nee + nww);
        let full = near * FAR as i64 + far;
        let far = ((far * 5 + c2(w)) * 5 + c2(n)) * STEEP as i64 + steep;
        let busy = row2.iter().chain(row1).filter(|&&v| v != 0).count()
            + usize::from(w != 0)
            + usize::from(ww != 0);
        let sign = w + nw + n + ne;
        let busy = (BUSY[busy] * 5 + c2(sign) as usize) * STEEP + steep as usize;
        [full as usize, far as usize, busy]
    }

    #[test]
    fn row_contexts_equal_the_cell_by_cell_definition() {
        let (rows, cols) = (23, 17);
        let mut plane = Plane::new(rows, cols);
        let mut x = 12_345u64;
        for r in 0..rows {
            for v in plane.row_mut(r) {
                x = x
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                // Mostly zeros, some small, a few far past the clips.
                *v = match (x >> 33) % 10 {
                    0..=5 => 0,
                    6 | 7 => ((x >> 40) % 5) as i64 - 2,
                    _ => ((x >> 40) % 41) as i64 - 20,
                };
            }
        }
        let mut above = Above::new(cols);
        let mut seen = std::collections::HashSet::new();
        for r in 0..rows {
            let steep = |c: usize| ((r + c / 4) % STEEP) as u8;
            // The whole row, and runs of it (as blocks cut it).
            for (c0, c1) in [(0, cols), (0, 5), (5, 6), (6, cols)] {
                above.fill(&plane, r, c0, c1, steep);
                for c in c0..c1 {
                    let at = plane.start(r) + c;
                    let want = reference_contexts(&plane, at, steep(c));
                    let got = above.contexts(c - c0, plane.data[at - 2], plane.data[at - 1]);
                    assert_eq!(got, want, "row {r}, column {c}");
                    seen.insert(want);
                }
            }
        }
        assert!(seen.len() > 200, "{} distinct contexts", seen.len());
    }

    #[test]
    fn corrections_round_trip_with_voids() {
        let (rows, cols) = (29, 34);
        let shape = LatticeShape::covering(rows, cols, 5, 3).unwrap();
        let lattice = LatticeValues {
            shape,
            step: 3.0,
            values: (0..shape.nodes())
                .map(|n| ((n * 13) % 29) as i64 * (n % 3) as i64)
                .collect(),
        };
        let void: Vec<bool> = (0..rows * cols).map(|i| i % 17 == 3).collect();
        let k: Vec<i64> = (0..rows * cols)
            .map(|i| {
                if void[i] {
                    0
                } else {
                    ((i * 7) % 9) as i64 - 4 + if i % 5 == 0 { 300 } else { 0 }
                }
            })
            .collect();
        for model in [
            Model::Near,
            Model::NearFar,
            Model::Mixed,
            Model::Blocks,
            Model::Predicted(Prediction::Weighted),
            Model::Predicted(Prediction::Median),
            Model::Predicted(Prediction::Linear([
                1.25,
                0.5,
                -0.75,
                0.125,
                -0.25,
                0.0,
                4095.0 / 4096.0,
                -7.5,
                1.0 / 4096.0,
            ])),
        ] {
            let bytes = encode(2.5, &k, cols, Some(&void), &lattice, model);
            assert_eq!(model_code(&bytes), Some(model.code()));
            assert_eq!(
                decode(&bytes, rows, cols, Some(&void), &lattice).unwrap(),
                (2.5, k.clone(), model.prediction())
            );
            // What the decoder adds: the offsets of those multiples, bit for bit.
            assert_eq!(
                decode_offsets(&bytes, rows, cols, Some(&void), &lattice)
                    .unwrap()
                    .to_vec(),
                offsets(model.prediction(), 2.5, &k, cols, Some(&void))
            );
            for n in 0..bytes.len() {
                let _ = decode(&bytes[..n], rows, cols, Some(&void), &lattice);
            }
            let mut bad = bytes.clone();
            bad[8] = 7;
            assert!(decode(&bad, rows, cols, Some(&void), &lattice).is_err());
        }
    }

    #[test]
    fn blocks_without_corrections_are_skipped_and_the_rest_round_trip() {
        // 3 x 3 blocks (the last row and column of blocks partial); corrections in two
        // blocks only, one of them a single cell on a void-free block's last cell.
        let (rows, cols) = (2 * BLOCK + 7, 2 * BLOCK + 11);
        let shape = LatticeShape::covering(rows, cols, 3, 3).unwrap();
        let lattice = LatticeValues {
            shape,
            step: 1.0,
            values: vec![0; shape.nodes()],
        };
        let void: Vec<bool> = (0..rows * cols).map(|i| i % 23 == 0).collect();
        let mut k = vec![0i64; rows * cols];
        for r in BLOCK..BLOCK + 5 {
            for c in 3..9 {
                if !void[r * cols + c] {
                    k[r * cols + c] = (r as i64 - c as i64) % 4;
                }
            }
        }
        let last = (2 * BLOCK - 1) * cols + 2 * BLOCK - 1;
        assert!(!void[last]);
        k[last] = -7;
        let blocks = encode(1.5, &k, cols, Some(&void), &lattice, Model::Blocks);
        let mixed = encode(1.5, &k, cols, Some(&void), &lattice, Model::Mixed);
        assert_eq!(blocks[8], 3);
        assert_eq!(
            decode(&blocks, rows, cols, Some(&void), &lattice).unwrap(),
            (1.5, k.clone(), None)
        );
        assert!(
            blocks.len() <= mixed.len(),
            "{} {}",
            blocks.len(),
            mixed.len()
        );
        // No corrections at all: nine clear flags.
        let none = vec![0i64; rows * cols];
        let bytes = encode(1.5, &none, cols, None, &lattice, Model::Blocks);
        assert_eq!(decode(&bytes, rows, cols, None, &lattice).unwrap().1, none);
        assert!(bytes.len() <= 8 + 1 + 4, "{}", bytes.len());
    }

    #[test]
    fn steepness_sees_slopes_from_the_integers() {
        let shape = LatticeShape::covering(9, 9, 3, 3).unwrap();
        // A ramp of 3 grid units a cell along the columns, at value step 1.
        let lattice = LatticeValues {
            shape,
            step: 1.0,
            values: (0..9).map(|n| (n % 3) as i64 * 9).collect(),
        };
        assert_eq!(steepness(&lattice, 10.0), vec![0; 9]);
        assert_eq!(steepness(&lattice, 5.0), vec![1; 9]);
        assert_eq!(steepness(&lattice, 2.0), vec![2; 9]);
    }
}
