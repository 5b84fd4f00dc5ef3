//! DCT-II and DCT-III of many lines of one length, two lines to a complex FFT.
//!
//! rustdct transforms one real line with one complex FFT of its length (Makhoul's
//! reordering), so half of every FFT's work is on zeros. Here two lines share one FFT:
//! the first is its real input and the second its imaginary one, and the two spectra
//! are parted by the FFT's symmetry (`A[k] = (Z[k] + Z̄[N−k])/2`, `B[k] = (Z[k] −
//! Z̄[N−k])/2i`); the inverse packs two half-spectra the same way. The transforms are
//! rustdct's own, unnormalised: DCT-II `X[k] = Σ x[n]·cos(πk(2n + 1)/2N)` and DCT-III
//! `x[n] = X[0]/2 + Σ_{k≥1} X[k]·cos(πk(2n + 1)/2N)` (tests compare them).

use std::sync::Arc;

use rayon::prelude::*;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftDirection, FftPlanner, FftPlannerScalar, FftPlannerSse};

/// Lines (their cells together) above which a batch runs on the rayon pool.
const PARALLEL_ABOVE: usize = 1 << 16;

/// Which of rustfft's code paths the lattice method's transforms run. The paths round
/// differently in the last bits (their sums are ordered differently), so a file decodes
/// to slightly different values on CPUs that take different paths: the max-error
/// guarantee keeps a margin for that (see `PORTABLE_MARGIN` in `docs/format.md`, *Conformance*), and
/// [`decompress_with_transforms`](crate::decompress_with_transforms) checks it (an
/// example there).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Transforms {
    /// The fastest path this CPU has (AVX with FMA, SSE4.1 or NEON), chosen at run time.
    #[default]
    Fastest,
    /// rustfft's SSE4.1 code (what an x86-64 CPU without AVX takes); the scalar code
    /// where the CPU lacks SSE4.1 or is not x86-64.
    Sse,
    /// rustfft's portable scalar code: what a CPU without any of those computes.
    Scalar,
}

/// An FFT planner of the path `Transforms` names.
pub(crate) enum Planner {
    Fastest(FftPlanner<f64>),
    Sse(FftPlannerSse<f64>),
    Scalar(FftPlannerScalar<f64>),
}

impl Planner {
    pub(crate) fn new(transforms: Transforms) -> Self {
        match transforms {
            Transforms::Fastest => Self::Fastest(FftPlanner::new()),
            Transforms::Sse => FftPlannerSse::new()
                .map(Self::Sse)
                .unwrap_or_else(|()| Self::Scalar(FftPlannerScalar::new())),
            Transforms::Scalar => Self::Scalar(FftPlannerScalar::new()),
        }
    }

    fn plan(&mut self, n: usize, direction: FftDirection) -> Arc<dyn Fft<f64>> {
        match self {
            Self::Fastest(p) => p.plan_fft(n, direction),
            Self::Sse(p) => p.plan_fft(n, direction),
            Self::Scalar(p) => p.plan_fft(n, direction),
        }
    }
}

/// The transforms of lines of one length.
pub(crate) struct Lines {
    n: usize,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    /// `e^(−iπk/2N)`, `k = 0..N`.
    twiddle: Vec<Complex<f64>>,
    scratch: usize,
}

impl Lines {
    /// The transforms of lines of `n > 0` cells, planned with `planner`.
    pub(crate) fn new(n: usize, planner: &mut Planner) -> Self {
        let forward = planner.plan(n, FftDirection::Forward);
        let inverse = planner.plan(n, FftDirection::Inverse);
        let scratch = forward
            .get_inplace_scratch_len()
            .max(inverse.get_inplace_scratch_len());
        let twiddle = (0..n)
            .map(|k| {
                let a = -std::f64::consts::PI * k as f64 / (2 * n) as f64;
                Complex::new(a.cos(), a.sin())
            })
            .collect();
        Self {
            n,
            forward,
            inverse,
            twiddle,
            scratch,
        }
    }

    /// DCT-II (`inverse` false) or DCT-III of every line of `data` (lines of `n`, in
    /// place), on the pool when there are many.
    pub(crate) fn run(&self, data: &mut [f64], inverse: bool) {
        let n = self.n;
        let work = |buf: &mut Vec<Complex<f64>>, pair: &mut [f64]| {
            let (a, b) = pair.split_at_mut(n);
            let b = if b.is_empty() { None } else { Some(b) };
            if inverse {
                self.dct3_pair(a, b, buf);
            } else {
                self.dct2_pair(a, b, buf);
            }
        };
        let buffers = || vec![Complex::new(0.0, 0.0); n + self.scratch];
        if data.len() > PARALLEL_ABOVE {
            data.par_chunks_mut(2 * n).for_each_init(buffers, work);
        } else {
            let mut buf = buffers();
            data.chunks_mut(2 * n).for_each(|pair| work(&mut buf, pair));
        }
    }

    /// DCT-II of `a` and of `b` (when given), in place; `buf` holds `n` plus the FFT's
    /// scratch.
    fn dct2_pair(&self, a: &mut [f64], b: Option<&mut [f64]>, buf: &mut [Complex<f64>]) {
        let n = self.n;
        let (z, scratch) = buf.split_at_mut(n);
        // Makhoul's order: the even cells ascending, then the odd ones descending.
        let (even, odd) = z.split_at_mut(n.div_ceil(2));
        match &b {
            None => {
                for (m, x) in even.iter_mut().enumerate() {
                    *x = Complex::new(a[2 * m], 0.0);
                }
                for (m, x) in odd.iter_mut().rev().enumerate() {
                    *x = Complex::new(a[2 * m + 1], 0.0);
                }
            }
            Some(b) => {
                for (m, x) in even.iter_mut().enumerate() {
                    *x = Complex::new(a[2 * m], b[2 * m]);
                }
                for (m, x) in odd.iter_mut().rev().enumerate() {
                    *x = Complex::new(a[2 * m + 1], b[2 * m + 1]);
                }
            }
        }
        self.forward.process_with_scratch(z, scratch);
        let tw = &self.twiddle;
        match b {
            None => {
                for k in 0..n {
                    a[k] = (z[k] * tw[k]).re;
                }
            }
            Some(b) => {
                for k in 0..n {
                    let zk = z[k];
                    let zc = z[if k == 0 { 0 } else { n - k }].conj();
                    let sa = (zk + zc) * 0.5;
                    // (zk − zc)/2i
                    let d = zk - zc;
                    let sb = Complex::new(d.im * 0.5, -d.re * 0.5);
                    a[k] = (sa * tw[k]).re;
                    b[k] = (sb * tw[k]).re;
                }
            }
        }
    }

    /// DCT-III of `a` and of `b` (when given), in place.
    fn dct3_pair(&self, a: &mut [f64], b: Option<&mut [f64]>, buf: &mut [Complex<f64>]) {
        let n = self.n;
        let (z, scratch) = buf.split_at_mut(n);
        // The half-spectrum of each line: V[k] = e^(iπk/2N)·(X[k] − i·X[N−k])/2, X[N] = 0.
        let half = |x: &[f64], k: usize| {
            let xr = if k == 0 { 0.0 } else { x[n - k] };
            Complex::new(x[k], -xr) * self.twiddle[k].conj() * 0.5
        };
        match &b {
            None => {
                for (k, zk) in z.iter_mut().enumerate() {
                    *zk = half(a, k);
                }
            }
            Some(b) => {
                for (k, zk) in z.iter_mut().enumerate() {
                    let (va, vb) = (half(a, k), half(b, k));
                    // va + i·vb: the inverse FFT gives the first line's reordered
                    // cells as its real part, the second's as its imaginary part.
                    *zk = Complex::new(va.re - vb.im, va.im + vb.re);
                }
            }
        }
        self.inverse.process_with_scratch(z, scratch);
        for m in 0..n.div_ceil(2) {
            a[2 * m] = z[m].re;
        }
        for m in 0..n / 2 {
            a[2 * m + 1] = z[n - 1 - m].re;
        }
        if let Some(b) = b {
            for m in 0..n.div_ceil(2) {
                b[2 * m] = z[m].im;
            }
            for m in 0..n / 2 {
                b[2 * m + 1] = z[n - 1 - m].im;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdct::DctPlanner;

    fn line(n: usize, seed: usize) -> Vec<f64> {
        (0..n)
            .map(|i| (((i * 7919 + seed * 104_729) % 1000) as f64 - 500.0) / 37.0)
            .collect()
    }

    #[test]
    fn paired_lines_match_rustdct() {
        let mut dct = DctPlanner::new();
        for (n, transforms) in [1, 2, 3, 5, 8, 27, 67, 402, 405].into_iter().flat_map(|n| {
            [Transforms::Fastest, Transforms::Sse, Transforms::Scalar].map(|t| (n, t))
        }) {
            let lines = Lines::new(n, &mut Planner::new(transforms));
            let plan = dct.plan_dct2(n);
            for count in [1, 2, 3] {
                let data: Vec<f64> = (0..count).flat_map(|s| line(n, s)).collect();
                let scale = data.iter().fold(1.0f64, |m, v| m.max(v.abs())) * n as f64;
                for inverse in [false, true] {
                    let mut ours = data.clone();
                    lines.run(&mut ours, inverse);
                    let mut theirs = data.clone();
                    for l in theirs.chunks_exact_mut(n) {
                        if inverse {
                            plan.process_dct3(l);
                        } else {
                            plan.process_dct2(l);
                        }
                    }
                    for (x, y) in ours.iter().zip(&theirs) {
                        assert!(
                            (x - y).abs() <= 1e-12 * scale,
                            "n {n} {transforms:?} lines {count} inverse {inverse}: {x} vs {y}"
                        );
                    }
                }
            }
        }
    }
}
