//! Rotated, scaled bilinear sampling of a patch into a fixed grid, with replicated borders.

use super::Planar;
use ndarray::ArrayView3;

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

/// Fills `out` (shape `(channels, H, W)`) so that `out[c, i, j]` is `frame[c]` sampled bilinearly at
/// `(cx, cy) + R(angle) · ((j - (W-1)/2) · scale, (i - (H-1)/2) · scale)`,
/// replicating the border pixels outside the frame. `out` normally has the frame's channel count;
/// extra output channels repeat the frame's last channel. An empty frame or a non-finite warp gives
/// zeros.
pub fn sample_into(frame: ArrayView3<f32>, warp: &Warp, out: &mut Planar) {
    let (ch, fh, fw) = frame.dim();
    let (oc, oh, ow) = out.dim();
    let finite = [warp.cx, warp.cy, warp.angle, warp.scale].iter().all(|v| v.is_finite());
    if !out.is_standard_layout() {
        *out = Planar::zeros((oc, oh, ow));
    }
    let Some(dst) = out.as_slice_mut() else { return };
    if dst.is_empty() {
        return;
    }
    if ch == 0 || fh == 0 || fw == 0 || !finite {
        dst.fill(0.0);
        return;
    }
    let frame = frame.as_standard_layout();
    let Some(src) = frame.as_slice() else { return };
    let (fplane, oplane) = (fh * fw, oh * ow);
    let (s, c) = warp.angle.sin_cos();
    let (ox, oy) = ((ow as f64 - 1.0) / 2.0, (oh as f64 - 1.0) / 2.0);
    let (maxx, maxy) = ((fw - 1) as f64, (fh - 1) as f64);
    // Frame displacement per output column.
    let (dxj, dyj) = (c * warp.scale, s * warp.scale);
    let used = oc.min(ch);
    for i in 0..oh {
        let v = (i as f64 - oy) * warp.scale;
        let u0 = -ox * warp.scale;
        // Frame coordinates of column 0 of this row; column j adds j·(dxj, dyj).
        let (x_row, y_row) = (warp.cx + c * u0 - s * v, warp.cy + s * u0 + c * v);
        for j in 0..ow {
            let x = (x_row + j as f64 * dxj).clamp(0.0, maxx);
            let y = (y_row + j as f64 * dyj).clamp(0.0, maxy);
            let (x0, y0) = (x as usize, y as usize);
            let (ax, ay) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
            // Offsets of the right and lower neighbours (0 on the last column / row: replicate).
            let step_x = usize::from(x0 + 1 < fw);
            let step_y = if y0 + 1 < fh { fw } else { 0 };
            let base = y0 * fw + x0;
            let o = i * ow + j;
            for k in 0..used {
                let p = &src[k * fplane..(k + 1) * fplane];
                let (a, b) = (p[base], p[base + step_x]);
                let (cc, d) = (p[base + step_y], p[base + step_y + step_x]);
                let top = a + ax * (b - a);
                let bot = cc + ax * (d - cc);
                dst[k * oplane + o] = top + ay * (bot - top);
            }
        }
    }
    if oc > used {
        let (filled, rest) = dst.split_at_mut(used * oplane);
        let last = &filled[(used - 1) * oplane..];
        for plane in rest.chunks_exact_mut(oplane) {
            plane.copy_from_slice(last);
        }
    }
}
