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

/// Fills `out` (shape `(channels, H, W)`, same channel count as `frame`) so that
/// `out[c, i, j]` is `frame[c]` sampled bilinearly at
/// `(cx, cy) + R(angle) · ((j - (W-1)/2) · scale, (i - (H-1)/2) · scale)`,
/// replicating the border pixels outside the frame.
pub fn sample_into(frame: ArrayView3<f32>, warp: &Warp, out: &mut Planar) {
    let (ch, fh, fw) = frame.dim();
    let (oc, oh, ow) = out.dim();
    debug_assert_eq!(ch, oc);
    if fh == 0 || fw == 0 {
        out.fill(0.0);
        return;
    }
    let (s, c) = warp.angle.sin_cos();
    let (ox, oy) = ((ow as f64 - 1.0) / 2.0, (oh as f64 - 1.0) / 2.0);
    let (maxx, maxy) = ((fw - 1) as f64, (fh - 1) as f64);
    for i in 0..oh {
        for j in 0..ow {
            let u = (j as f64 - ox) * warp.scale;
            let v = (i as f64 - oy) * warp.scale;
            let x = (warp.cx + c * u - s * v).clamp(0.0, maxx);
            let y = (warp.cy + s * u + c * v).clamp(0.0, maxy);
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(fw - 1), (y0 + 1).min(fh - 1));
            let (ax, ay) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
            for k in 0..oc.min(ch) {
                let top = frame[[k, y0, x0]] * (1.0 - ax) + frame[[k, y0, x1]] * ax;
                let bot = frame[[k, y1, x0]] * (1.0 - ax) + frame[[k, y1, x1]] * ax;
                out[[k, i, j]] = top * (1.0 - ay) + bot * ay;
            }
        }
    }
}
