//! Pixel-level helpers of the renderer: interval coverage, the pixel range of a box, bilinear
//! texture sampling and a separable Gaussian blur.

use crate::imaging::Planar;
use ndarray::ArrayViewMut1;

/// Length of the overlap of `[a0, a1]` and `[b0, b1]`, clamped to `[0, 1]`.
pub(super) fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).clamp(0.0, 1.0)
}

/// Pixel index range `(j0, j1, i0, i1)` (inclusive) touching a continuous box, clipped to the
/// frame; `None` when the box misses the frame.
pub(super) fn pixel_range(
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    w: usize,
    h: usize,
) -> Option<(usize, usize, usize, usize)> {
    let lo = |v: f64| (v + 0.5).floor().max(0.0);
    let hi = |v: f64, n: usize| (v + 0.5).ceil().min(n as f64 - 1.0);
    let (j0, j1, i0, i1) = (lo(x0), hi(x1, w), lo(y0), hi(y1, h));
    if !(j0 <= j1 && i0 <= i1) {
        return None;
    }
    Some((j0 as usize, j1 as usize, i0 as usize, i1 as usize))
}

/// Bilinear sample of a 3-channel texture at texel coordinates, clamping at the borders.
pub(super) fn bilinear3(tex: &Planar, w: usize, h: usize, x: f64, y: f64) -> [f32; 3] {
    if w == 0 || h == 0 {
        return [0.0; 3];
    }
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let mut out = [0f32; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let top = tex[[k, y0, x0]] + ax * (tex[[k, y0, x1]] - tex[[k, y0, x0]]);
        let bot = tex[[k, y1, x0]] + ax * (tex[[k, y1, x1]] - tex[[k, y1, x0]]);
        *o = top + ay * (bot - top);
    }
    out
}

/// Separable Gaussian blur of every channel in place, replicated borders, radius `ceil(3σ)`.
pub(super) fn gaussian_blur(img: &mut Planar, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / sum).collect();
    let (_, h, w) = img.dim();
    let mut line = vec![0f32; w.max(h)];
    for mut plane in img.outer_iter_mut() {
        for row in plane.rows_mut() {
            blur_lane(row, &kernel, &mut line);
        }
        for column in plane.columns_mut() {
            blur_lane(column, &kernel, &mut line);
        }
    }
}

/// Convolves one row or column with the odd-length `kernel` in place, replicating its ends
/// (`scratch` holds the result until the lane is written back).
fn blur_lane(mut lane: ArrayViewMut1<f32>, kernel: &[f32], scratch: &mut [f32]) {
    let n = lane.len() as isize;
    let r = (kernel.len() / 2) as isize;
    for (j, l) in scratch.iter_mut().enumerate().take(lane.len()) {
        let mut acc = 0.0;
        for (t, kv) in kernel.iter().enumerate() {
            let jj = (j as isize + t as isize - r).clamp(0, n - 1) as usize;
            acc += kv * lane[jj];
        }
        *l = acc;
    }
    for (v, l) in lane.iter_mut().zip(scratch.iter()) {
        *v = *l;
    }
}
