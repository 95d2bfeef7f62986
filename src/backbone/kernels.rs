//! The numeric kernels of the network interpreter ([`super::graph`]): convolutions (pointwise as
//! a matrix product, depthwise and general through per-stride column phases), activations and
//! pooling, on contiguous `f32` planes in CHW order.

use std::ops::Range;

use ndarray::linalg::general_mat_mul;
use ndarray::{ArrayView2, ArrayViewMut2};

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

/// Splits one zero-padded input plane into its `s × s` phase planes (`phases`, `s²` planes of
/// [`ConvShape::phase_len`]), see [`fill_phase`].
fn fill_phases(plane: &[f32], g: &ConvShape, phases: &mut [f32]) {
    let s = g.stride;
    for (q, phase) in phases
        .chunks_exact_mut(g.phase_len())
        .take(s * s)
        .enumerate()
    {
        fill_phase(plane, g, (q / s, q % s), phase);
    }
}

/// Phase (`qy`, `qx`) of one zero-padded input plane: the padded plane's values at rows
/// `qy, qy + s, ...` and columns `qx, qx + s, ...`. Output (`oy`, `ox`) of kernel tap (`ky`,
/// `kx`) then reads phase (`ky mod s`, `kx mod s`) at (`oy + ky div s`, `ox + kx div s`): for a
/// fixed tap, the whole output plane reads one contiguous run of a phase plane.
///
/// Only the values that come from the plane are written: the padding is the same for every
/// channel of a convolution, so the caller zeroes the buffer once per convolution shape.
fn fill_phase(plane: &[f32], g: &ConvShape, (qy, qx): (usize, usize), phase: &mut [f32]) {
    let (s, pw) = (g.stride, g.phase_width());
    let (pt, pl) = (g.pad_top as isize, g.pad_left as isize);
    // Columns j with 0 <= s·j + qx − pl < w.
    let first = (pl - qx as isize).max(0) as usize;
    let j0 = first.div_ceil(s).min(pw);
    let end = g.w as isize + pl - qx as isize;
    let j1 = if end <= 0 {
        0
    } else {
        (end as usize).div_ceil(s).clamp(j0, pw)
    };
    if j0 >= j1 {
        return;
    }
    let from = ((s * j0 + qx) as isize - pl) as usize;
    for (i, dst) in phase.chunks_exact_mut(pw).take(g.phase_rows()).enumerate() {
        let y = (s * i + qy) as isize - pt;
        if y < 0 || y as usize >= g.h {
            continue;
        }
        let src = &plane[y as usize * g.w + from..(y as usize + 1) * g.w];
        gather(src, s, &mut dst[j0..j1]);
    }
}

/// `dst[k] = src[s·k]` for every `k` of `dst` (`src` long enough); strides 1 and 2 as
/// straight or pairwise copies that vectorise.
fn gather(src: &[f32], s: usize, dst: &mut [f32]) {
    match s {
        1 => copy(&src[..dst.len()], dst),
        2 => {
            let pairs = src.chunks_exact(2);
            let m = pairs.len().min(dst.len());
            for (d, pair) in dst[..m].iter_mut().zip(pairs) {
                *d = pair[0];
            }
            if let Some(d) = dst.get_mut(m) {
                *d = src[2 * m];
            }
        }
        _ => {
            for (d, &v) in dst.iter_mut().zip(src.iter().step_by(s)) {
                *d = v;
            }
        }
    }
}

/// Start, in the phases buffer, of the run that tap (`ky`, `kx`) reads for output (0, 0).
fn tap_offset(g: &ConvShape, ky: usize, kx: usize) -> usize {
    let s = g.stride;
    let phase = (ky % s) * s + kx % s;
    phase * g.phase_len() + (ky / s) * g.phase_width() + kx / s
}

/// How a convolution is computed (chosen when its plan is built).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvKind {
    /// 1×1, stride 1, no padding: [`pointwise`].
    Pointwise,
    /// One filter per channel: [`depthwise`].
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

/// Reusable scratch of one thread's convolutions: one input channel's phase planes and a wide
/// output plane. Grows to the largest convolution it has served.
#[derive(Debug, Default)]
pub struct Scratch {
    phases: Vec<f32>,
    wide: Vec<f32>,
}

fn grown(v: &mut Vec<f32>, n: usize) -> &mut [f32] {
    if v.len() < n {
        v.resize(n, 0.0);
    }
    &mut v[..n]
}

impl Scratch {
    /// The phases and the wide output plane for `g`.
    fn buffers(&mut self, g: &ConvShape) -> (&mut [f32], &mut [f32]) {
        let phases = grown(
            &mut self.phases,
            g.stride * g.stride * g.phase_len() + g.slack(),
        );
        let wide = grown(&mut self.wide, g.wide_len());
        (phases, wide)
    }
}

/// Depthwise convolution (one `kh × kw` filter per channel, `cin == cout`) of the channels in
/// `channels`, into `y` (their planes), then the filter's activation. Each channel is one pass
/// over a wide output plane (rows at the phase width), then narrowed to the output width.
pub fn depthwise(
    x: &[f32],
    g: &ConvShape,
    f: &Filter,
    channels: Range<usize>,
    y: &mut [f32],
    scratch: &mut Scratch,
) {
    let (plane_in, plane_out, taps) = (g.h * g.w, g.oh * g.ow, g.kh * g.kw);
    let (pw, wide_len) = (g.phase_width(), g.wide_len());
    let (phases, wide) = scratch.buffers(g);
    phases.fill(0.0);
    let offsets: Vec<usize> = (0..taps)
        .map(|t| tap_offset(g, t / g.kw, t % g.kw))
        .collect();
    for (c, out) in channels.zip(y.chunks_exact_mut(plane_out)) {
        fill_phases(&x[c * plane_in..][..plane_in], g, phases);
        let wc = &f.weights[c * taps..][..taps];
        let acc = &mut wide[..wide_len];
        taps_into(phases, &offsets, wc, f.bias[c], acc);
        narrow(acc, pw, g.ow, f.act, out);
    }
}

/// Outputs computed together by [`taps_into`]; wide planes are rounded up to a multiple of it
/// (see [`ConvShape::slack`]).
const BLOCK: usize = 64;

/// `acc[i] = bias + Σ_t weights[t] · src[offsets[t] + i]` for every `i` of `acc` (a multiple
/// of [`BLOCK`] long): blocks of
/// output values held in registers across all taps (one store per value instead of one per tap;
/// the block's independent vector chains, four of 16 lanes with AVX-512 or eight of 8 with AVX2,
/// hide the multiply-add latency).
fn taps_into(src: &[f32], offsets: &[usize], weights: &[f32], bias: f32, acc: &mut [f32]) {
    for (k, out) in acc.chunks_exact_mut(BLOCK).enumerate() {
        out.copy_from_slice(&taps_block::<BLOCK>(src, offsets, weights, bias, k * BLOCK));
    }
}

/// One block of [`taps_into`]: `N` consecutive outputs from `start`.
#[inline(always)]
fn taps_block<const N: usize>(
    src: &[f32],
    offsets: &[usize],
    weights: &[f32],
    bias: f32,
    start: usize,
) -> [f32; N] {
    let mut acc = [bias; N];
    for (&off, &w) in offsets.iter().zip(weights) {
        let Some(values) = src.get(off + start..off + start + N) else {
            continue;
        };
        for (a, &v) in acc.iter_mut().zip(values) {
            *a = v.mul_add(w, *a);
        }
    }
    acc
}

/// `out` (rows of `ow`) = `act` of the first `ow` values of each `pw`-wide row of `wide`.
fn narrow(wide: &[f32], pw: usize, ow: usize, act: Act, out: &mut [f32]) {
    for (oy, row) in out.chunks_exact_mut(ow).enumerate() {
        act.apply_into(&wide[oy * pw..][..ow], row);
    }
}

/// `dst = src` for short rows: eight values at a time as fixed-size copies, which compile to
/// vector moves instead of a `memcpy` call per row.
fn copy(src: &[f32], dst: &mut [f32]) {
    let mut d8 = dst.chunks_exact_mut(8);
    let mut s8 = src.chunks_exact(8);
    for (d, s) in (&mut d8).zip(&mut s8) {
        let s: &[f32; 8] = s.try_into().unwrap_or(&[0.0; 8]);
        d.copy_from_slice(s);
    }
    for (d, &v) in d8.into_remainder().iter_mut().zip(s8.remainder()) {
        *d = v;
    }
}

/// `y (m × n) = a (m × k) · b (k × n)`, all row-major and contiguous.
pub fn matmul(a: &[f32], b: &[f32], y: &mut [f32], m: usize, k: usize, n: usize) {
    // The shapes were checked when the plan was built; a mismatch here is a bug in the plan.
    let a = ArrayView2::from_shape((m, k), &a[..m * k]).expect("matmul: a matches (m, k)");
    let b = ArrayView2::from_shape((k, n), &b[..k * n]).expect("matmul: b matches (k, n)");
    let mut y = ArrayViewMut2::from_shape((m, n), &mut y[..m * n]).expect("matmul: y matches");
    general_mat_mul(1.0, &a, &b, 0.0, &mut y);
}

/// Adds one bias per channel to `y` (`bias.len()` planes of `plane` values) and applies `act`.
fn bias_act(y: &mut [f32], plane: usize, bias: &[f32], act: Act) {
    for (chunk, &b) in y.chunks_exact_mut(plane).zip(bias) {
        chunk.iter_mut().for_each(|v| *v += b);
        act.apply(chunk);
    }
}

/// Pointwise (1×1, stride 1, no padding) convolution of the output channels in `channels`, into
/// `y` (their planes): `weights (cout × cin) · x (cin × hw)` for those rows, plus bias, then the
/// activation. The product runs in the AVX2 panel kernel when the CPU has it and `hw` is a
/// multiple of 16 (every map of the networks but the 1×1 channel attention), with the bias and
/// (all but sigmoid and exp) the activation applied in registers before the one store, and in
/// its AVX-512 form (the same operations per value, twice the columns per instruction) when the
/// CPU has AVX-512F and `hw` is a multiple of 32; else through `matrixmultiply`, which sums in
/// another order, so results depend on the CPU having AVX2.
pub fn pointwise(x: &[f32], g: &ConvShape, f: &Filter, channels: Range<usize>, y: &mut [f32]) {
    let hw = g.h * g.w;
    #[cfg(target_arch = "x86_64")]
    if hw.is_multiple_of(panel::COLS)
        && f.packed.len() == g.cout.div_ceil(panel::ROWS) * panel::ROWS * g.cin
        && x.len() >= g.cin * hw
        && y.len() >= channels.len() * hw
        && channels.end <= g.cout
        && f.bias.len() >= g.cout
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
    {
        // SAFETY: the CPU has AVX2 and FMA (checked above), AVX-512F where the wide kernel runs,
        // and the lengths checked above are the ones `panel::pointwise*` read and write.
        let fused = if hw.is_multiple_of(panel::WIDE_COLS)
            && std::arch::is_x86_feature_detected!("avx512f")
        {
            unsafe { panel::pointwise_wide(x, g.cin, hw, f, channels.clone(), y) }
        } else {
            unsafe { panel::pointwise(x, g.cin, hw, f, channels.clone(), y) }
        };
        if !fused {
            f.act.apply(&mut y[..channels.len() * hw]);
        }
        return;
    }
    let rows = &f.weights[channels.start * g.cin..channels.end * g.cin];
    matmul(rows, x, y, channels.len(), g.cin, hw);
    bias_act(y, hw, &f.bias[channels], f.act);
}

/// Weights `(cout, cin)` of a pointwise convolution rearranged for the AVX2 kernel: panels of
/// [`panel::ROWS`] output rows stored input channel by input channel (`panel[k·ROWS + r]` is the
/// weight of row `ROWS·p + r` for input `k`), the last panel padded with zero rows.
pub fn pack_rows(weights: &[f32], cout: usize, cin: usize) -> Vec<f32> {
    let rows = panel::ROWS;
    let mut out = vec![0.0; cout.div_ceil(rows) * rows * cin];
    for (row, w) in weights.chunks_exact(cin.max(1)).enumerate().take(cout) {
        let (p, r) = (row / rows, row % rows);
        for (k, &v) in w.iter().enumerate() {
            out[(p * cin + k) * rows + r] = v;
        }
    }
    out
}

/// The pointwise kernels for x86-64: blocks of 6 output rows × 16 columns (AVX2 and FMA) or × 32
/// columns (AVX-512F), held in twelve vector registers across the whole input depth, reading `x`
/// in place (one column strip of it stays in the L1 cache across the row panels) and storing each
/// value once, with bias and activation. `matrixmultiply` packs both operands on every call
/// instead. Both kernels come from one body (`panel_kernel!`), so every output value goes through
/// the same multiply-adds, bias and activation in the same order: their results are identical.
mod panel {
    #[cfg(target_arch = "x86_64")]
    use super::{Act, Filter, Range};

    /// Output rows of one panel.
    pub const ROWS: usize = 6;
    /// Output columns of one block of [`pointwise`].
    pub const COLS: usize = 16;
    /// Output columns of one block of [`pointwise_wide`].
    pub const WIDE_COLS: usize = 32;

    /// Defines a panel kernel on one vector type: `$cols` columns a block, two vectors of
    /// `$cols / 2` lanes, and that type's intrinsics.
    macro_rules! panel_kernel {
        (
            $(#[$doc:meta])*
            $name:ident, $feature:literal, $cols:expr, $v:ty,
            $setzero:ident, $set1:ident, $min:ident, $max:ident, $fmadd:ident, $mul:ident,
            $add:ident, $loadu:ident, $storeu:ident
        ) => {
            $(#[$doc])*
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = $feature)]
            pub unsafe fn $name(
                x: &[f32],
                cin: usize,
                hw: usize,
                f: &Filter,
                channels: Range<usize>,
                y: &mut [f32],
            ) -> bool {
                use std::arch::x86_64::*;
                const HALF: usize = $cols / 2;
                let (zero, one) = ($setzero(), $set1(1.0));
                let clamp01 = |v: $v| $min($max(v, zero), one);
                // Sigmoid and exp have no vector form here.
                let fused = !matches!(f.act, Act::Sigmoid | Act::Exp);
                let activate = |v: $v| match f.act {
                    Act::Relu => $max(v, zero),
                    Act::Clip(lo, hi) => $min($max(v, $set1(lo)), $set1(hi)),
                    Act::HardSigmoid(a, b) => clamp01($fmadd(v, $set1(a), $set1(b))),
                    Act::HardSwish => $mul(v, clamp01($fmadd(v, $set1(1.0 / 6.0), $set1(0.5)))),
                    Act::Identity | Act::Sigmoid | Act::Exp => v,
                };
                let first = channels.start / ROWS;
                let last = channels.end.div_ceil(ROWS);
                for col in (0..hw).step_by($cols) {
                    for p in first..last {
                        let panel = f.packed[p * cin * ROWS..][..cin * ROWS].as_ptr();
                        let mut acc = [[$setzero(); 2]; ROWS];
                        for k in 0..cin {
                            // SAFETY (caller): row k of x has hw ≥ col + $cols values; the panel
                            // has cin · ROWS weights.
                            let (b0, b1, w) = unsafe {
                                let xs = x.as_ptr().add(k * hw + col);
                                ($loadu(xs), $loadu(xs.add(HALF)), panel.add(k * ROWS))
                            };
                            for (r, a) in acc.iter_mut().enumerate() {
                                // SAFETY: r < ROWS, inside this input channel's weights.
                                let wr = $set1(unsafe { *w.add(r) });
                                a[0] = $fmadd(wr, b0, a[0]);
                                a[1] = $fmadd(wr, b1, a[1]);
                            }
                        }
                        for (r, a) in acc.iter().enumerate() {
                            let row = p * ROWS + r;
                            if !channels.contains(&row) {
                                continue;
                            }
                            let bias = $set1(f.bias[row]);
                            let out = &mut y[(row - channels.start) * hw + col..][..$cols];
                            // SAFETY: `out` holds $cols = 2 × HALF values.
                            unsafe {
                                $storeu(out.as_mut_ptr(), activate($add(a[0], bias)));
                                $storeu(out.as_mut_ptr().add(HALF), activate($add(a[1], bias)));
                            }
                        }
                    }
                }
                fused
            }
        };
    }

    panel_kernel!(
        /// [`super::pointwise`] with weights packed by [`super::pack_rows`]: the product, the
        /// bias, and the activation when it has a vector form here (returns whether it did; else
        /// the caller applies it). Each value is rounded as the scalar [`Act::apply`] rounds it.
        ///
        /// # Safety
        /// The CPU must have AVX2 and FMA; `hw` a multiple of [`COLS`]; `x` at least `cin · hw`
        /// long; `f.packed` holding the panels of every row up to `channels.end`, `f.bias` a
        /// value per row; `y` at least `channels.len() · hw` long.
        pointwise, "avx2,fma", COLS, __m256,
        _mm256_setzero_ps, _mm256_set1_ps, _mm256_min_ps, _mm256_max_ps, _mm256_fmadd_ps,
        _mm256_mul_ps, _mm256_add_ps, _mm256_loadu_ps, _mm256_storeu_ps
    );

    panel_kernel!(
        /// [`pointwise`] with blocks of [`ROWS`] × [`WIDE_COLS`] in AVX-512 registers, with the
        /// same results.
        ///
        /// # Safety
        /// As [`pointwise`], with AVX-512F and `hw` a multiple of [`WIDE_COLS`].
        pointwise_wide, "avx512f,fma", WIDE_COLS, __m512,
        _mm512_setzero_ps, _mm512_set1_ps, _mm512_min_ps, _mm512_max_ps, _mm512_fmadd_ps,
        _mm512_mul_ps, _mm512_add_ps, _mm512_loadu_ps, _mm512_storeu_ps
    );
}

/// The phase planes of every input channel, for [`general`]: `cin · s²` planes of
/// [`ConvShape::phase_len`] and the slack, each plane filled on its own (with `split`, the planes
/// in two halves on two threads through `rayon::join`). The padding is zeroed only when the
/// buffer last held another shape (values are only ever written inside the planes).
pub fn input_phases(x: &[f32], g: &ConvShape, phases: &mut InputPhases, split: bool) {
    let (plane_in, len, s) = (g.h * g.w, g.phase_len(), g.stride);
    let total = g.cin * s * s * len + g.slack();
    if phases.shape.as_ref() != Some(g) {
        phases.data.clear();
        phases.data.resize(total, 0.0);
        phases.shape = Some(*g);
    }
    let planes = &mut phases.data[..g.cin * s * s * len];
    let fill = |first: usize, planes: &mut [f32]| {
        for (k, ph) in planes.chunks_exact_mut(len).enumerate() {
            let (ci, q) = ((first + k) / (s * s), (first + k) % (s * s));
            fill_phase(&x[ci * plane_in..][..plane_in], g, (q / s, q % s), ph);
        }
    };
    let count = g.cin * s * s;
    if split && count >= 2 {
        let mid = count / 2;
        let (a, b) = planes.split_at_mut(mid * len);
        rayon::join(|| fill(0, a), || fill(mid, b));
    } else {
        fill(0, planes);
    }
}

/// The input phases of a dense convolution ([`input_phases`]) and the shape they were laid out
/// for.
#[derive(Debug, Default)]
pub struct InputPhases {
    data: Vec<f32>,
    shape: Option<ConvShape>,
}

impl InputPhases {
    /// The planes and their slack.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }
}

/// Output channels that one pass of [`general`] computes together (they share every load of the
/// input phases).
const GROUP: usize = 8;

/// Outputs per channel of one block of [`general`]: with [`GROUP`] channels, 128 accumulators in
/// registers.
const GENERAL_BLOCK: usize = 16;

/// Dense convolution (one group) of the output channels in `channels`, into `y` (their planes),
/// computed like [`depthwise`] from every input channel's phase planes ([`input_phases`]): for
/// [`GROUP`] output channels at a time, one pass over blocks of outputs, each block summed over
/// (input channel, tap) in that order from the bias. Suits few input channels (the networks'
/// first layer: 3).
pub fn general(
    phases: &[f32],
    g: &ConvShape,
    f: &Filter,
    channels: Range<usize>,
    y: &mut [f32],
    scratch: &mut Scratch,
) {
    let (plane_out, taps) = (g.oh * g.ow, g.kh * g.kw);
    let (pw, wide_len) = (g.phase_width(), g.wide_len());
    let per_channel = g.stride * g.stride * g.phase_len();
    let depth = g.cin * taps;
    let wide = grown(&mut scratch.wide, GROUP * wide_len);
    // Taps over (input channel, ky, kx), the weights' order within an output channel.
    let offsets: Vec<usize> = (0..depth)
        .map(|t| (t / taps) * per_channel + tap_offset(g, (t % taps) / g.kw, t % g.kw))
        .collect();
    let outs = y[..channels.len() * plane_out].chunks_mut(GROUP * plane_out);
    let mut weights = vec![[0.0f32; GROUP]; depth];
    for (c0, out) in channels.clone().step_by(GROUP).zip(outs) {
        let n = GROUP.min(channels.end - c0);
        let mut bias = [0.0f32; GROUP];
        for k in 0..n {
            bias[k] = f.bias[c0 + k];
            for (t, w) in weights.iter_mut().enumerate() {
                w[k] = f.weights[(c0 + k) * depth + t];
            }
        }
        for start in (0..wide_len).step_by(GENERAL_BLOCK) {
            let acc = group_block(phases, &offsets, &weights, bias, start);
            for (k, a) in acc.iter().enumerate().take(n) {
                wide[k * wide_len + start..][..GENERAL_BLOCK].copy_from_slice(a);
            }
        }
        for (k, out) in out.chunks_exact_mut(plane_out).enumerate() {
            narrow(&wide[k * wide_len..][..wide_len], pw, g.ow, f.act, out);
        }
    }
}

/// One block of [`general`]: [`GENERAL_BLOCK`] consecutive outputs from `start` of [`GROUP`]
/// output channels, each `bias + Σ_t weights[t] · src[offsets[t] + i]` summed in tap order (as
/// [`taps_block`] sums one channel), every source value loaded once for the group.
#[inline(always)]
fn group_block(
    src: &[f32],
    offsets: &[usize],
    weights: &[[f32; GROUP]],
    bias: [f32; GROUP],
    start: usize,
) -> [[f32; GENERAL_BLOCK]; GROUP] {
    let mut acc = bias.map(|b| [b; GENERAL_BLOCK]);
    for (&off, w) in offsets.iter().zip(weights) {
        let Some(values) = src.get(off + start..off + start + GENERAL_BLOCK) else {
            continue;
        };
        for (a, &wk) in acc.iter_mut().zip(w) {
            for (o, &v) in a.iter_mut().zip(values) {
                *o = v.mul_add(wk, *o);
            }
        }
    }
    acc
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Direct (textbook) convolution with `groups` groups, for checking the fast kernels.
    fn reference(
        x: &[f32],
        g: &ConvShape,
        weights: &[f32],
        bias: &[f32],
        groups: usize,
    ) -> Vec<f32> {
        let (cin_g, cout_g) = (g.cin / groups, g.cout / groups);
        let mut y = vec![0.0f32; g.cout * g.oh * g.ow];
        for co in 0..g.cout {
            let grp = co / cout_g;
            for oy in 0..g.oh {
                for ox in 0..g.ow {
                    let mut acc = bias[co] as f64;
                    for cg in 0..cin_g {
                        let ci = grp * cin_g + cg;
                        for ky in 0..g.kh {
                            for kx in 0..g.kw {
                                let iy = (oy * g.stride + ky) as isize - g.pad_top as isize;
                                let ix = (ox * g.stride + kx) as isize - g.pad_left as isize;
                                if iy < 0 || ix < 0 || iy as usize >= g.h || ix as usize >= g.w {
                                    continue;
                                }
                                let xv = x[(ci * g.h + iy as usize) * g.w + ix as usize];
                                let wv = weights[((co * cin_g + cg) * g.kh + ky) * g.kw + kx];
                                acc += xv as f64 * wv as f64;
                            }
                        }
                    }
                    y[(co * g.oh + oy) * g.ow + ox] = acc as f32;
                }
            }
        }
        y
    }

    /// Deterministic values in [−1, 1).
    fn values(n: usize, seed: u32) -> Vec<f32> {
        let mut s = seed.wrapping_mul(2654435761).wrapping_add(12345);
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 17;
                s ^= s << 5;
                (s as f32 / u32::MAX as f32) * 2.0 - 1.0
            })
            .collect()
    }

    fn shape(c: (usize, usize), hw: (usize, usize), k: usize, s: usize, p: usize) -> ConvShape {
        let oh = (hw.0 + 2 * p - k) / s + 1;
        let ow = (hw.1 + 2 * p - k) / s + 1;
        ConvShape {
            cin: c.0,
            h: hw.0,
            w: hw.1,
            cout: c.1,
            oh,
            ow,
            kh: k,
            kw: k,
            stride: s,
            pad_top: p,
            pad_left: p,
        }
    }

    fn filter(weights: Vec<f32>, bias: Vec<f32>) -> Filter {
        Filter {
            packed: Vec::new(),
            weights,
            bias,
            act: Act::Identity,
        }
    }

    fn assert_close(got: &[f32], want: &[f32]) {
        assert_eq!(got.len(), want.len());
        for (i, (a, b)) in got.iter().zip(want).enumerate() {
            assert!(
                (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
                "at {i}: {a} vs {b}"
            );
        }
    }

    #[test]
    fn depthwise_matches_direct_convolution_for_each_stride_kernel_and_odd_size() {
        for (k, s, p, h, w) in [
            (3, 1, 1, 9, 7),
            (3, 2, 1, 9, 8),
            (5, 1, 2, 6, 11),
            (5, 2, 2, 13, 10),
            (3, 3, 0, 10, 10),
        ] {
            let g = shape((4, 4), (h, w), k, s, p);
            let x = values(4 * h * w, 1);
            let f = filter(values(4 * k * k, 2), values(4, 3));
            let want = reference(&x, &g, &f.weights, &f.bias, 4);
            let mut y = vec![0.0; 4 * g.oh * g.ow];
            depthwise(&x, &g, &f, 0..4, &mut y, &mut Scratch::default());
            assert_close(&y, &want);
            // Channels 1..3 alone land on the same values.
            let plane = g.oh * g.ow;
            let mut part = vec![0.0; 2 * plane];
            depthwise(&x, &g, &f, 1..3, &mut part, &mut Scratch::default());
            assert_eq!(part, y[plane..3 * plane]);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx512_pointwise_kernel_gives_the_avx2_kernels_bits() {
        if !(std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("avx512f"))
        {
            eprintln!("SKIPPED: this CPU lacks AVX2, FMA or AVX-512F");
            return;
        }
        let (cin, cout, hw) = (10, 13, 96);
        let g = shape((cin, cout), (8, 12), 1, 1, 0);
        let x = values(cin * hw, 21);
        for act in [Act::Identity, Act::HardSwish, Act::Relu, Act::Sigmoid] {
            let mut f = filter(values(cout * cin, 22), values(cout, 23));
            f.act = act;
            f.packed = pack_rows(&f.weights, cout, cin);
            for channels in [0..cout, 4..11] {
                let n = channels.len();
                let mut wide = vec![0.0; n * hw];
                pointwise(&x, &g, &f, channels.clone(), &mut wide);
                let mut narrow = vec![0.0; n * hw];
                // SAFETY: the features were checked above; the buffers have the sizes required.
                let fused =
                    unsafe { panel::pointwise(&x, cin, hw, &f, channels.clone(), &mut narrow) };
                if !fused {
                    f.act.apply(&mut narrow);
                }
                assert_eq!(wide, narrow, "{act:?} {channels:?}");
                let want = reference(&x, &g, &f.weights, &f.bias, 1);
                let mut want = want[channels.start * hw..channels.end * hw].to_vec();
                act.apply(&mut want);
                assert_close(&wide, &want);
            }
        }
    }

    #[test]
    fn general_and_pointwise_match_direct_convolution() {
        let g = shape((3, 5), (11, 9), 3, 2, 1);
        let (x, f) = (values(3 * 99, 4), filter(values(5 * 27, 5), values(5, 6)));
        let mut y = vec![0.0; 5 * g.oh * g.ow];
        let (mut scratch, mut phases) = (Scratch::default(), InputPhases::default());
        input_phases(&x, &g, &mut phases, false);
        let phases_once = phases.as_slice().to_vec();
        // Filled again for the same shape (padding kept, not re-zeroed) and on two threads.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| input_phases(&x, &g, &mut phases, true));
        assert_eq!(phases.as_slice(), phases_once);
        let phases = phases_once;
        general(&phases, &g, &f, 0..5, &mut y, &mut scratch);
        assert_close(&y, &reference(&x, &g, &f.weights, &f.bias, 1));
        let plane = g.oh * g.ow;
        let mut part = vec![0.0; 2 * plane];
        general(&phases, &g, &f, 3..5, &mut part, &mut scratch);
        assert_eq!(part, y[3 * plane..]);
        // The same scratch serves a second, smaller convolution.
        let g2 = shape((3, 2), (6, 6), 3, 1, 1);
        let (x2, f2) = (
            values(3 * 36, 10),
            filter(values(2 * 27, 11), values(2, 12)),
        );
        let mut y2 = vec![0.0; 2 * 36];
        let mut phases = InputPhases::default();
        input_phases(&values(3 * 99, 13), &g, &mut phases, false);
        input_phases(&x2, &g2, &mut phases, false);
        general(phases.as_slice(), &g2, &f2, 0..2, &mut y2, &mut scratch);
        assert_close(&y2, &reference(&x2, &g2, &f2.weights, &f2.bias, 1));

        let g = shape((6, 7), (5, 4), 1, 1, 0);
        let (x, f) = (values(6 * 20, 7), filter(values(7 * 6, 8), values(7, 9)));
        let mut y = vec![0.0; 7 * 20];
        pointwise(&x, &g, &f, 0..7, &mut y);
        assert_close(&y, &reference(&x, &g, &f.weights, &f.bias, 1));
        let mut part = vec![0.0; 3 * 20];
        pointwise(&x, &g, &f, 4..7, &mut part);
        assert_eq!(part, y[4 * 20..]);
    }

    #[test]
    fn packed_pointwise_matches_direct_convolution_on_any_row_range() {
        // 13 rows: two full panels of 6 and one padded; 48 columns: three blocks of 16.
        let g = shape((10, 13), (6, 8), 1, 1, 0);
        let (x, w, b) = (values(10 * 48, 13), values(13 * 10, 14), values(13, 15));
        let want = reference(&x, &g, &w, &b, 1);
        let mut f = filter(w, b);
        f.packed = pack_rows(&f.weights, 13, 10);
        let mut y = vec![0.0; 13 * 48];
        pointwise(&x, &g, &f, 0..13, &mut y);
        assert_close(&y, &want);
        // A range that starts and ends inside panels gives the same values for its rows.
        let mut part = vec![0.0; 6 * 48];
        pointwise(&x, &g, &f, 4..10, &mut part);
        assert_eq!(part, y[4 * 48..10 * 48]);
    }

    #[test]
    fn activations_follow_their_onnx_definitions() {
        let xs = [-4.0f32, -1.0, 0.0, 0.5, 2.0, 4.0];
        let run = |a: Act| {
            let mut v = xs;
            a.apply(&mut v);
            v
        };
        assert_eq!(run(Act::Relu), [0.0, 0.0, 0.0, 0.5, 2.0, 4.0]);
        assert_eq!(run(Act::Clip(0.0, 1.0)), [0.0, 0.0, 0.0, 0.5, 1.0, 1.0]);
        let hs = run(Act::HardSwish);
        for (h, x) in hs.iter().zip(xs) {
            let want = x * ((x + 3.0).clamp(0.0, 6.0) / 6.0);
            assert!((h - want).abs() < 1e-6, "{x}: {h} vs {want}");
        }
        let hsig = run(Act::HardSigmoid(1.0 / 6.0, 0.5));
        assert!((hsig[2] - 0.5).abs() < 1e-7 && hsig[0] == 0.0 && hsig[5] == 1.0);
        let s = run(Act::Sigmoid);
        assert!((s[2] - 0.5).abs() < 1e-7 && (s[4] - 0.880797).abs() < 1e-6);
        assert!((run(Act::Exp)[4] - 2.0f32.exp()).abs() < 1e-5);
    }

    #[test]
    fn global_average_takes_the_mean_of_each_plane() {
        let x = [1.0, 2.0, 3.0, 4.0, 10.0, 20.0, 30.0, 40.0];
        let mut y = [0.0; 2];
        global_average(&x, 4, &mut y);
        assert_eq!(y, [2.5, 25.0]);
    }
}
