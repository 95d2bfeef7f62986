//! The numeric kernels of the network interpreter ([`super::graph`]): convolutions (pointwise as
//! a matrix product, depthwise and general through per-stride column phases), activations and
//! pooling, on contiguous `f32` planes in CHW order.
//!
//! The shared types are here; `phases` lays out the column phases, `depthwise`, `dense` and
//! `pointwise` (with its x86-64 `panel` kernels) compute convolutions.

mod dense;
mod depthwise;
mod panel;
mod phases;
mod pointwise;
#[cfg(test)]
mod tests;

pub use dense::general;
pub use depthwise::depthwise;
pub use phases::{InputPhases, input_phases};
pub use pointwise::{pack_rows, pointwise};

use std::ops::Range;

/// An element-wise function, applied alone or fused into the convolution that feeds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Act {
    Identity,
    Relu,
    /// `min(max(x, lo), hi)`.
    Clip(f32, f32),
    /// `max(0, min(1, alpha·x + beta))`.
    HardSigmoid(f32, f32),
    /// `x · max(0, min(1, x/6 + 1/2))`.
    HardSwish,
    Sigmoid,
    Exp,
}

impl Act {
    /// The function at one value; [`Act::apply`] and [`Act::apply_into`] call it with a constant
    /// variant per loop, so the match folds away and the loops vectorise.
    #[inline(always)]
    fn eval(self, v: f32) -> f32 {
        match self {
            Act::Identity => v,
            Act::Relu => v.max(0.0),
            Act::Clip(lo, hi) => v.max(lo).min(hi),
            Act::HardSigmoid(a, b) => v.mul_add(a, b).clamp(0.0, 1.0),
            Act::HardSwish => v * v.mul_add(1.0 / 6.0, 0.5).clamp(0.0, 1.0),
            Act::Sigmoid => 1.0 / (1.0 + (-v).exp()),
            Act::Exp => v.exp(),
        }
    }

    /// Applies the function to every value of `xs` in place.
    pub fn apply(self, xs: &mut [f32]) {
        fn each(xs: &mut [f32], f: impl Fn(f32) -> f32) {
            xs.iter_mut().for_each(|v| *v = f(*v));
        }
        match self {
            Act::Identity => {}
            Act::Relu => each(xs, |v| Act::Relu.eval(v)),
            Act::Clip(lo, hi) => each(xs, |v| Act::Clip(lo, hi).eval(v)),
            Act::HardSigmoid(a, b) => each(xs, |v| Act::HardSigmoid(a, b).eval(v)),
            Act::HardSwish => each(xs, |v| Act::HardSwish.eval(v)),
            Act::Sigmoid => each(xs, |v| Act::Sigmoid.eval(v)),
            Act::Exp => each(xs, |v| Act::Exp.eval(v)),
        }
    }

    /// `dst[i] = f(src[i])` over the shorter of the two.
    pub fn apply_into(self, src: &[f32], dst: &mut [f32]) {
        fn each(src: &[f32], dst: &mut [f32], f: impl Fn(f32) -> f32) {
            dst.iter_mut().zip(src).for_each(|(d, &v)| *d = f(v));
        }
        match self {
            Act::Identity => each(src, dst, |v| v),
            Act::Relu => each(src, dst, |v| Act::Relu.eval(v)),
            Act::Clip(lo, hi) => each(src, dst, |v| Act::Clip(lo, hi).eval(v)),
            Act::HardSigmoid(a, b) => each(src, dst, |v| Act::HardSigmoid(a, b).eval(v)),
            Act::HardSwish => each(src, dst, |v| Act::HardSwish.eval(v)),
            Act::Sigmoid => each(src, dst, |v| Act::Sigmoid.eval(v)),
            Act::Exp => each(src, dst, |v| Act::Exp.eval(v)),
        }
    }
}

/// Geometry of a 2-D convolution on one image: input `cin × h × w`, output `cout × oh × ow`,
/// kernel `kh × kw`, one stride and the top/left padding (bottom/right padding is implied by
/// the output size).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvShape {
    pub cin: usize,
    pub h: usize,
    pub w: usize,
    pub cout: usize,
    pub oh: usize,
    pub ow: usize,
    pub kh: usize,
    pub kw: usize,
    pub stride: usize,
    pub pad_top: usize,
    pub pad_left: usize,
}

impl ConvShape {
    /// Columns of one phase plane, and of the "wide" output rows computed from it.
    fn phase_width(&self) -> usize {
        self.ow + (self.kw - 1) / self.stride
    }

    /// Rows of one phase plane.
    fn phase_rows(&self) -> usize {
        self.oh + (self.kh - 1) / self.stride
    }

    /// Floats of one phase plane.
    fn phase_len(&self) -> usize {
        self.phase_rows() * self.phase_width()
    }

    /// Floats after the phase planes that the rounded-up wide plane may read.
    fn slack(&self) -> usize {
        BLOCK + self.phase_width()
    }

    /// Values of a wide output plane: `oh` rows at the phase width, rounded up to a whole
    /// [`BLOCK`]. Only outputs outside the `oh × ow` result read past the last phase plane, into
    /// the phases' [`ConvShape::slack`].
    fn wide_len(&self) -> usize {
        (self.oh * self.phase_width()).div_ceil(BLOCK) * BLOCK
    }
}

/// How a convolution is computed (chosen when its plan is built).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvKind {
    /// 1×1, stride 1, no padding: [`fn@pointwise`].
    Pointwise,
    /// One filter per channel: [`fn@depthwise`].
    Depthwise,
    /// Dense, one group: [`general`].
    General,
}

/// A convolution's weights (`(cout, cin / groups, kh, kw)`, row-major), one bias per output
/// channel, and the activation fused after it.
#[derive(Debug, Clone, PartialEq)]
pub struct Filter {
    pub weights: Vec<f32>,
    /// A pointwise convolution's weights as [`pack_rows`] arranges them (else empty).
    pub packed: Vec<f32>,
    pub bias: Vec<f32>,
    pub act: Act,
}

/// Reusable scratch of one thread's convolutions: one input channel's phase planes, a wide
/// output plane, the tap offsets and a dense convolution's regrouped weights. Grows to the
/// largest convolution it has served.
#[derive(Debug, Default)]
pub struct Scratch {
    phases: Vec<f32>,
    wide: Vec<f32>,
    offsets: Vec<usize>,
    group_weights: Vec<[f32; dense::GROUP]>,
}

fn grown(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if v.len() < n {
        v.resize(n, 0.0);
    }
    &mut v[..n]
}

impl Scratch {
    /// The phases, the wide output plane for `g` and the tap offsets.
    fn buffers(&mut self, g: &ConvShape) -> (&mut [f32], &mut [f32], &mut Vec<usize>) {
        let phases = grown(
            &mut self.phases,
            g.stride * g.stride * g.phase_len() + g.slack(),
        );
        let wide = grown(&mut self.wide, g.wide_len());
        (phases, wide, &mut self.offsets)
    }
}

/// Outputs computed together by `depthwise::taps_into`; wide planes are rounded up to a multiple of it
/// (see [`ConvShape::slack`]).
const BLOCK: usize = 64;

/// `out` (rows of `ow`) = `act` of the first `ow` values of each `pw`-wide row of `wide`.
fn narrow(wide: &[f32], pw: usize, ow: usize, act: Act, out: &mut [f32]) {
    for (oy, row) in out.chunks_exact_mut(ow).enumerate() {
        act.apply_into(&wide[oy * pw..][..ow], row);
    }
}

/// Depth of one block of [`matmul`]'s sums (`matrixmultiply`'s `S_KC` for `f32`).
const MATMUL_KC: usize = 256;
/// Output columns [`matmul`] sums together, on the stack.
const MATMUL_TILE: usize = 64;

/// `y (m × n) = a (m × k) · b (k × n)`, all row-major and contiguous, summed as the f32 kernels
/// of `matrixmultiply` sum (so the networks' outputs are the same bits as with it, without its
/// packing buffers, which it allocates on every call): each value is a chain of multiply-adds
/// over `k` in order from 0, fused where the CPU has FMA (AVX2 + FMA or AVX-512F, as its kernels
/// choose), restarted every [`MATMUL_KC`] terms and the blocks' sums added in order.
pub fn matmul(a: &[f32], b: &[f32], y: &mut [f32], m: usize, k: usize, n: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f")
        || (std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("avx2"))
    {
        // SAFETY: the CPU has FMA (every AVX-512F CPU has it too).
        unsafe { matmul_fused(a, b, y, m, k, n) };
        return;
    }
    matmul_by(a, b, y, (m, k, n), |acc, x, w| acc + x * w);
}

/// [`matmul`] with fused multiply-adds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn matmul_fused(a: &[f32], b: &[f32], y: &mut [f32], m: usize, k: usize, n: usize) {
    matmul_by(a, b, y, (m, k, n), |acc, x, w| x.mul_add(w, acc));
}

/// [`matmul`]'s loops with the multiply-add `madd(acc, a, b)`.
#[inline(always)]
fn matmul_by(
    a: &[f32],
    b: &[f32],
    y: &mut [f32],
    (m, k, n): (usize, usize, usize),
    madd: impl Fn(f32, f32, f32) -> f32,
) {
    let y = &mut y[..m * n];
    if k == 0 || n == 0 {
        y.fill(0.0);
        return;
    }
    for (yi, ai) in y.chunks_exact_mut(n).zip(a.chunks_exact(k)) {
        for j0 in (0..n).step_by(MATMUL_TILE) {
            let w = MATMUL_TILE.min(n - j0);
            let out = &mut yi[j0..j0 + w];
            for k0 in (0..k).step_by(MATMUL_KC) {
                let mut acc = [0.0f32; MATMUL_TILE];
                for (kk, &aik) in ai.iter().enumerate().take((k0 + MATMUL_KC).min(k)).skip(k0) {
                    let bk = &b[kk * n + j0..][..w];
                    for (s, &v) in acc[..w].iter_mut().zip(bk) {
                        *s = madd(*s, aik, v);
                    }
                }
                if k0 == 0 {
                    out.copy_from_slice(&acc[..w]);
                } else {
                    out.iter_mut().zip(&acc[..w]).for_each(|(o, &v)| *o += v);
                }
            }
        }
    }
}

/// Mean of each of the `x.len() / plane` planes of `x`, into `y`.
pub fn global_average(x: &[f32], plane: usize, y: &mut [f32]) {
    for (chunk, out) in x.chunks_exact(plane).zip(y.iter_mut()) {
        let mut lanes = [0.0f32; 8];
        let mut groups = chunk.chunks_exact(8);
        for grp in &mut groups {
            lanes.iter_mut().zip(grp).for_each(|(l, &v)| *l += v);
        }
        let tail: f32 = groups.remainder().iter().sum();
        *out = (lanes.iter().sum::<f32>() + tail) / plane as f32;
    }
}
