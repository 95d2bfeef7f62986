//! Depthwise convolution: one filter per channel, each channel one pass of register blocks over
//! a wide output plane.

use std::ops::Range;

use super::phases::{fill_phases, tap_offset};
use super::{BLOCK, ConvShape, Filter, Scratch, narrow};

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
    let (phases, wide, offsets) = scratch.buffers(g);
    phases.fill(0.0);
    offsets.clear();
    offsets.extend((0..taps).map(|t| tap_offset(g, t / g.kw, t % g.kw)));
    for (c, out) in channels.zip(y.chunks_exact_mut(plane_out)) {
        fill_phases(&x[c * plane_in..][..plane_in], g, phases);
        let wc = &f.weights[c * taps..][..taps];
        let acc = &mut wide[..wide_len];
        taps_into(phases, offsets, wc, f.bias[c], acc);
        narrow(acc, pw, g.ow, f.act, out);
    }
}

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
