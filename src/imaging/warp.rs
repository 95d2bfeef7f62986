//! Rotated, scaled bilinear sampling of a patch into a fixed grid, with replicated borders or a
//! constant colour outside the frame.

use super::Planar;
use ndarray::ArrayView3;
use std::ops::Range;

/// Where a patch is taken from: its centre in the frame, its rotation and its scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Warp {
    /// Patch centre in frame pixel-index coordinates.
    pub cx: f64,
    pub cy: f64,
    /// Rotation of the patch axes, radians (see [`crate::geometry`]).
    pub angle: f64,
    /// Frame pixels per patch pixel.
    pub scale: f64,
}

/// What a sample takes where its bilinear taps fall outside the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Border {
    /// The nearest border pixel (the hand-crafted trackers' windows).
    Replicate,
    /// A constant per output channel (the learned tracker's crops: a mean colour); taps outside
    /// the frame read it, so a sample straddling the border blends pixels and the constant.
    Constant([f32; 3]),
}

/// Output columns whose bilinear taps are computed together.
const BLOCK: usize = 32;

/// A block's bilinear taps: per output column, the index of its top-left frame pixel, the offsets
/// of its right and lower neighbours, and its fractional position between them.
type Taps<'a> = (&'a [usize], &'a [(usize, usize)], &'a [(f32, f32)]);

/// Output values (rows × columns × sampled channels) from which [`sample_planes`] splits its rows
/// over two threads when it runs on a rayon worker (the learned tracker's 255 × 255 crops; the
/// hand-crafted trackers' windows are smaller). Each value is computed the same way either way.
const SPLIT_VALUES: usize = 1 << 16;

/// Fills `out` (shape `(channels, H, W)`) so that `out[c, i, j]` is `frame[c]` sampled bilinearly at
/// `(cx, cy) + R(angle) · ((j - (W-1)/2) · scale, (i - (H-1)/2) · scale)`,
/// with taps outside the frame as `border` says: [`sample_planes`] on the planes of `out`.
pub fn sample_into(frame: ArrayView3<f32>, warp: &Warp, border: Border, out: &mut Planar) {
    let (oc, oh, ow) = out.dim();
    if !out.is_standard_layout() {
        *out = Planar::zeros((oc, oh, ow));
    }
    let Some(dst) = out.as_slice_mut() else {
        return;
    };
    if dst.is_empty() {
        return;
    }
    with_planes(dst, oh * ow, |planes| {
        sample_planes(frame, warp, border, ow, planes)
    });
}

/// The most planes whose rows [`sample_planes`] splits over two threads.
const STACK_PLANES: usize = 4;

/// Planes [`with_planes`] hands out without allocating (more go through a `Vec`): a backbone
/// feature map's 48 channels fit.
const ARRAY_PLANES: usize = 64;

/// Runs `f` on `data` cut into its planes of `plane` values (a whole number of them, `plane > 0`).
pub fn with_planes<R>(data: &mut [f32], plane: usize, f: impl FnOnce(&mut [&mut [f32]]) -> R) -> R {
    let n = data.len() / plane.max(1);
    let mut chunks = data.chunks_exact_mut(plane.max(1));
    if n <= ARRAY_PLANES {
        let mut planes: [&mut [f32]; ARRAY_PLANES] = std::array::from_fn(|_| Default::default());
        for (slot, chunk) in planes.iter_mut().zip(&mut chunks) {
            *slot = chunk;
        }
        f(&mut planes[..n])
    } else {
        f(&mut chunks.collect::<Vec<_>>())
    }
}

/// [`sample_into`] into separate output planes of `W = width` columns (all of one length, a
/// whole number of rows): `planes[c]` gets `frame[c]`. There are normally as many planes as frame
/// channels; extra planes repeat the last sampled one. An empty frame or a non-finite warp gives
/// zeros with [`Border::Replicate`] and the constant with [`Border::Constant`]. Large outputs
/// sampled on a rayon worker split their rows in two halves run with `rayon::join`.
///
/// Every sample is computed with replicated borders first; with [`Border::Constant`] the columns
/// of a row whose taps may leave the frame (an interval found per row, widened by a column on
/// each side against rounding) are then recomputed with the constant, and those whose point lies
/// more than a pixel outside the frame (all four taps out) are set to it without sampling. Inside
/// the frame both give the same bits.
pub fn sample_planes(
    frame: ArrayView3<f32>,
    warp: &Warp,
    border: Border,
    width: usize,
    planes: &mut [&mut [f32]],
) {
    let (ch, fh, fw) = frame.dim();
    let oplane = planes.first().map_or(0, |p| p.len());
    if width == 0 || oplane == 0 || planes.iter().any(|p| p.len() != oplane) {
        return;
    }
    let oh = oplane / width;
    let finite = [warp.cx, warp.cy, warp.angle, warp.scale]
        .iter()
        .all(|v| v.is_finite());
    if ch == 0 || fh == 0 || fw == 0 || !finite {
        for (k, plane) in planes.iter_mut().enumerate() {
            plane.fill(match border {
                Border::Replicate => 0.0,
                Border::Constant(fill) => fill[k.min(2)],
            });
        }
        return;
    }
    let frame = frame.as_standard_layout();
    let Some(src) = frame.as_slice() else { return };
    let used = planes.len().min(ch);
    let source = Source {
        src,
        fh,
        fw,
        oh,
        ow: width,
        used,
    };
    let (sampled, rest) = planes.split_at_mut(used);
    if oh >= 2
        && used <= STACK_PLANES
        && oplane * used >= SPLIT_VALUES
        && rayon::current_thread_index().is_some()
    {
        let mid = oh / 2;
        let mut top: [&mut [f32]; STACK_PLANES] = Default::default();
        let mut bottom: [&mut [f32]; STACK_PLANES] = Default::default();
        for ((t, b), p) in top
            .iter_mut()
            .zip(bottom.iter_mut())
            .zip(sampled.iter_mut())
        {
            (*t, *b) = p.split_at_mut(mid * width);
        }
        rayon::join(
            || source.rows(warp, border, 0..mid, &mut top[..used]),
            || source.rows(warp, border, mid..oh, &mut bottom[..used]),
        );
    } else {
        source.rows(warp, border, 0..oh, sampled);
    }
    if let Some(last) = sampled.last() {
        for plane in rest.iter_mut() {
            plane.copy_from_slice(last);
        }
    }
}

/// The frame being sampled (its first `used` channels, contiguous planes of `fh × fw`) and the
/// output's height and width.
struct Source<'a> {
    src: &'a [f32],
    fh: usize,
    fw: usize,
    oh: usize,
    ow: usize,
    used: usize,
}

impl Source<'_> {
    /// Output rows `rows` of [`sample_planes`] into `dst`: one slice per sampled channel, holding
    /// those rows only.
    fn rows(&self, warp: &Warp, border: Border, rows: Range<usize>, dst: &mut [&mut [f32]]) {
        let Source {
            src,
            fh,
            fw,
            oh,
            ow,
            used,
        } = *self;
        let fplane = fh * fw;
        let (s, c) = warp.angle.sin_cos();
        let (ox, oy) = ((ow as f64 - 1.0) / 2.0, (oh as f64 - 1.0) / 2.0);
        let (maxx, maxy) = ((fw - 1) as f64, (fh - 1) as f64);
        let fwf = fw as f64;
        // Frame displacement per output column.
        let (dxj, dyj) = (c * warp.scale, s * warp.scale);
        // Columns go in blocks: their bilinear taps first, then the values of every channel at
        // them (the three planes of a colour frame together, reading each tap once).
        let mut base = [0usize; BLOCK];
        let mut step = [(0usize, 0usize); BLOCK];
        let mut frac = [(0f32, 0f32); BLOCK];
        for (r, i) in rows.enumerate() {
            let v = (i as f64 - oy) * warp.scale;
            let u0 = -ox * warp.scale;
            // Frame coordinates of column 0 of this row; column j adds j·(dxj, dyj).
            let (x_row, y_row) = (warp.cx + c * u0 - s * v, warp.cy + s * u0 + c * v);
            let (row, step_j) = ((x_row, y_row), (dxj, dyj));
            // With a constant border, columns whose point lies beyond a pixel outside the frame
            // are the constant alone: only `near` columns are sampled.
            let near = match border {
                Border::Replicate => (0, ow),
                Border::Constant(_) => columns_within(
                    row,
                    step_j,
                    (-1.0, maxx + 1.0),
                    (-1.0, maxy + 1.0),
                    ow,
                    Fit::Cover,
                ),
            };
            for j0 in (near.0..near.1).step_by(BLOCK) {
                let n = BLOCK.min(near.1 - j0);
                for t in 0..n {
                    let j = (j0 + t) as f64;
                    let x = (x_row + j * dxj).clamp(0.0, maxx);
                    let y = (y_row + j * dyj).clamp(0.0, maxy);
                    // Whole pixels stay in f64 (exact below 2^53), which keeps the loop
                    // vectorised; f64 → i64 is one instruction, f64 → usize is not.
                    let (x0, y0) = (x.floor(), y.floor());
                    frac[t] = ((x - x0) as f32, (y - y0) as f32);
                    // Offsets of the right and lower neighbours (0 on the last column / row:
                    // replicate).
                    step[t] = (usize::from(x0 < maxx), if y0 < maxy { fw } else { 0 });
                    base[t] = (y0 * fwf + x0) as i64 as usize;
                }
                let o = r * ow + j0;
                let taps = (&base[..n], &step[..n], &frac[..n]);
                let mut outs = dst.iter_mut().map(|d| &mut d[o..o + n]);
                // SAFETY: each plane holds `fh · fw` values. The clamps put x0 in 0..=fw−1 and y0
                // in 0..=fh−1 (a NaN coordinate gives x0 = y0 = 0 and both steps 0), so
                // b = y0·fw + x0 ≤ fh·fw − 1, and a step is non-zero only when its neighbour
                // exists: b + sy + sx ≤ fh·fw − 1.
                unsafe {
                    if used == 3 {
                        let planes = [0, 1, 2].map(|k| &src[k * fplane..(k + 1) * fplane]);
                        lerp(
                            planes,
                            [(); 3].map(|_| outs.next().unwrap_or_default()),
                            taps,
                        );
                    } else {
                        for (p, out) in src.chunks_exact(fplane).zip(outs).take(used) {
                            lerp([p], [out], taps);
                        }
                    }
                }
            }
            if let Border::Constant(fill) = border {
                let (lo, hi) =
                    columns_within(row, step_j, (0.0, maxx), (0.0, maxy), ow, Fit::Inside);
                let (lo, hi) = if lo < hi { (lo, hi) } else { (near.1, near.1) };
                for (k, (p, d)) in src
                    .chunks_exact(fplane)
                    .zip(dst.iter_mut())
                    .take(used)
                    .enumerate()
                {
                    let (fill, d) = (fill[k.min(2)], &mut d[r * ow..][..ow]);
                    d[..near.0].fill(fill);
                    d[near.1..].fill(fill);
                    for j in (near.0..lo.max(near.0)).chain(hi..near.1) {
                        let (x, y) = (x_row + j as f64 * dxj, y_row + j as f64 * dyj);
                        d[j] = constant_sample(p, fw, (x, y), (maxx, maxy), fill);
                    }
                }
            }
        }
    }
}

/// How [`columns_within`] rounds.
#[derive(Clone, Copy, PartialEq)]
enum Fit {
    /// Only columns certainly inside (the exact interval shrunk by one column on each side).
    Inside,
    /// Every column that may be inside (the exact interval grown by one column on each side).
    Cover,
}

/// The columns `lo..hi` of a row starting at `(x, y)` and stepping `(dx, dy)` whose sample point
/// lies in `[x_lo, x_hi] × [y_lo, y_hi]`, rounded as `fit` says so that rounding can only move a
/// column to the slower, exact path (where it gets the same value). `(0, 0)` when empty.
fn columns_within(
    (x, y): (f64, f64),
    (dx, dy): (f64, f64),
    xs: (f64, f64),
    ys: (f64, f64),
    ow: usize,
    fit: Fit,
) -> (usize, usize) {
    let mut range = (f64::NEG_INFINITY, f64::INFINITY);
    for (p, d, (lo, hi)) in [(x, dx, xs), (y, dy, ys)] {
        if d == 0.0 {
            if !(lo..=hi).contains(&p) {
                return (0, 0);
            }
        } else {
            let (a, b) = ((lo - p) / d, (hi - p) / d);
            range = (range.0.max(a.min(b)), range.1.min(a.max(b)));
        }
    }
    let (lo, hi) = match fit {
        Fit::Inside => (range.0.ceil() + 1.0, range.1.floor()),
        Fit::Cover => (range.0.floor() - 1.0, range.1.ceil() + 2.0),
    };
    let (lo, hi) = (
        lo.clamp(0.0, ow as f64) as usize,
        hi.clamp(0.0, ow as f64) as usize,
    );
    if lo < hi { (lo, hi) } else { (0, 0) }
}

/// One plane's bilinear value at `(x, y)` with every tap outside `[0, maxx] × [0, maxy]` reading
/// `fill`; the same arithmetic as [`lerp`].
fn constant_sample(
    p: &[f32],
    fw: usize,
    (x, y): (f64, f64),
    (maxx, maxy): (f64, f64),
    fill: f32,
) -> f32 {
    let (x0, y0) = (x.floor(), y.floor());
    // Both columns (or both rows) of taps outside; also keeps huge values from the conversion.
    if !(x0 >= -1.0 && y0 >= -1.0 && x0 <= maxx && y0 <= maxy) {
        return fill;
    }
    let (ax, ay) = ((x - x0) as f32, (y - y0) as f32);
    let at = |xx: f64, yy: f64| {
        if xx >= 0.0 && yy >= 0.0 && xx <= maxx && yy <= maxy {
            p[yy as usize * fw + xx as usize]
        } else {
            fill
        }
    };
    let (a, b) = (at(x0, y0), at(x0 + 1.0, y0));
    let (c, d) = (at(x0, y0 + 1.0), at(x0 + 1.0, y0 + 1.0));
    let top = ax.mul_add(b - a, a);
    let bot = ax.mul_add(d - c, c);
    ay.mul_add(bot - top, top)
}

/// Bilinear values of `C` planes of one frame at a block's taps (`base`, `step`, `frac` as in
/// [`sample_into`]) into one output slice per plane (as many taps as the shortest holds).
///
/// # Safety
/// Every tap `b + sy + sx` (the largest of its four reads) is below every plane's length.
unsafe fn lerp<const C: usize>(
    planes: [&[f32]; C],
    outs: [&mut [f32]; C],
    (base, step, frac): Taps,
) {
    let n = outs.iter().map(|o| o.len()).fold(base.len(), usize::min);
    let mut outs = outs.map(|o| &mut o[..n]);
    let taps = base[..n].iter().zip(step).zip(frac).enumerate();
    for (t, ((&b, &(sx, sy)), &(ax, ay))) in taps {
        for (p, out) in planes.iter().zip(outs.iter_mut()) {
            // SAFETY: the caller's guarantee.
            let (a, bb, cc, dd) = unsafe {
                (
                    *p.get_unchecked(b),
                    *p.get_unchecked(b + sx),
                    *p.get_unchecked(b + sy),
                    *p.get_unchecked(b + sy + sx),
                )
            };
            let top = ax.mul_add(bb - a, a);
            let bot = ax.mul_add(dd - cc, cc);
            out[t] = ay.mul_add(bot - top, top);
        }
    }
}
