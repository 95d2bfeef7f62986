//! Dense (one-group) convolution from every input channel's phase planes, a group of output
//! channels at a time.

use std::ops::Range;

use super::phases::tap_offset;
use super::{ConvShape, Filter, Scratch, grown, narrow};

/// Output channels that one pass of [`general`] computes together (they share every load of the
/// input phases).
pub(super) const GROUP: usize = 8;

/// Outputs per channel of one block of [`general`]: with [`GROUP`] channels, 128 accumulators in
/// registers.
const GENERAL_BLOCK: usize = 16;

/// Dense convolution (one group) of the output channels in `channels`, into `y` (their planes),
/// computed like [`fn@super::depthwise`] from every input channel's phase planes ([`super::input_phases`]): for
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
    let offsets = &mut scratch.offsets;
    offsets.clear();
    offsets.extend(
        (0..depth).map(|t| (t / taps) * per_channel + tap_offset(g, (t % taps) / g.kw, t % g.kw)),
    );
    let outs = y[..channels.len() * plane_out].chunks_mut(GROUP * plane_out);
    let weights = &mut scratch.group_weights;
    weights.clear();
    weights.resize(depth, [0.0f32; GROUP]);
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
            let acc = group_block(phases, offsets, weights, bias, start);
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
/// `depthwise::taps_block` sums one channel), every source value loaded once for the group.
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
