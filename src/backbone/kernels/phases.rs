//! Per-stride column phases of zero-padded input planes, the layout from which the depthwise
//! and dense convolutions read every kernel tap as one contiguous run.

use super::ConvShape;

/// Splits one zero-padded input plane into its `s × s` phase planes (`phases`, `s²` planes of
/// [`ConvShape::phase_len`]), see [`fill_phase`].
pub(super) fn fill_phases(plane: &[f32], g: &ConvShape, phases: &mut [f32]) {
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
pub(super) fn tap_offset(g: &ConvShape, ky: usize, kx: usize) -> usize {
    let s = g.stride;
    let phase = (ky % s) * s + kx % s;
    phase * g.phase_len() + (ky / s) * g.phase_width() + kx / s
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

/// The phase planes of every input channel, for [`super::general`]: `cin · s²` planes of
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
