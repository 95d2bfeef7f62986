//! Square, optionally rotated context crops for the networks: bilinear sampling, a constant
//! per-channel fill outside the frame, and the channel order the networks expect.

use crate::tracking::nano::ChannelOrder;
use ndarray::{Array3, ArrayView3};

impl ChannelOrder {
    /// Source frame channel for each of the 3 network channels, given the frame's channel count.
    fn sources(self, frame_channels: usize) -> [usize; 3] {
        match (frame_channels, self) {
            (0..=2, _) => [0, 0, 0],
            (_, ChannelOrder::Rgb) => [0, 1, 2],
            (_, ChannelOrder::Bgr) => [2, 1, 0],
        }
    }
}

/// Per-channel mean of a frame (RGB order; a grey frame gives its mean three times).
pub fn channel_mean(frame: ArrayView3<f32>) -> [f32; 3] {
    let c = frame.dim().0;
    let mut m = [0.0f32; 3];
    for (k, v) in m.iter_mut().enumerate() {
        if c == 0 {
            break;
        }
        let ch = frame.index_axis(ndarray::Axis(0), k.min(c - 1));
        let n = ch.len().max(1) as f64;
        *v = (ch.iter().map(|&x| x as f64).sum::<f64>() / n) as f32;
    }
    m
}

/// Where a square crop comes from: centre, side length in frame pixels, rotation (radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropSpec {
    pub cx: f64,
    pub cy: f64,
    pub side: f64,
    pub angle: f64,
}

/// Fills `out` (shape `(3, N, N)`) with the crop: `out[k, i, j]` is channel `order[k]` of `frame`
/// bilinearly sampled at `(cx, cy) + R(angle)·((j − (N−1)/2)·s, (i − (N−1)/2)·s)`, `s = side / N`,
/// where pixels outside the frame take the value `fill` (given in RGB order).
///
/// Works on the raw slices (a frame not in standard layout is copied once): samples whose four
/// taps are inside the frame skip the per-tap bounds test; the arithmetic and its order are the
/// same on both paths, so the result does not depend on which path a sample takes.
pub fn crop_into(
    frame: ArrayView3<f32>,
    spec: &CropSpec,
    fill: [f32; 3],
    order: ChannelOrder,
    out: &mut Array3<f32>,
) {
    let (fc, fh, fw) = frame.dim();
    let (_, oh, ow) = out.dim();
    let src = order.sources(fc);
    let fill_net = match order {
        ChannelOrder::Rgb => fill,
        ChannelOrder::Bgr => [fill[2], fill[1], fill[0]],
    };
    if fc == 0
        || fh == 0
        || fw == 0
        || !(spec.side.is_finite() && spec.cx.is_finite() && spec.cy.is_finite())
    {
        for (k, mut plane) in out.outer_iter_mut().enumerate() {
            plane.fill(fill_net[k.min(2)]);
        }
        return;
    }
    let contiguous = frame.as_standard_layout();
    let Some(pixels) = contiguous.as_slice() else {
        return;
    };
    let plane_len = fh * fw;
    let planes = src.map(|c| &pixels[c * plane_len..(c + 1) * plane_len]);
    let out_plane = oh * ow;
    // `out` is always an owned standard-layout array here (the tracker's buffers).
    let Some(dst) = out.as_slice_mut() else {
        return;
    };
    if dst.len() < 3 * out_plane {
        return;
    }
    let (d0, rest) = dst.split_at_mut(out_plane);
    let (d1, d2) = rest.split_at_mut(out_plane);
    let dsts = [d0, d1, &mut d2[..out_plane]];
    let scale = spec.side / ow.max(1) as f64;
    let (s, c) = spec.angle.sin_cos();
    let (ox, oy) = ((ow as f64 - 1.0) / 2.0, (oh as f64 - 1.0) / 2.0);
    let (w, h) = (fw as i64, fh as i64);
    for i in 0..oh {
        let v = (i as f64 - oy) * scale;
        for j in 0..ow {
            let u = (j as f64 - ox) * scale;
            let x = spec.cx + c * u - s * v;
            let y = spec.cy + s * u + c * v;
            let (xf, yf) = (x.floor(), y.floor());
            let (ax, ay) = ((x - xf) as f32, (y - yf) as f32);
            let o = i * ow + j;
            // Far outside the frame (also guards the integer conversion).
            if xf < -1.0 || yf < -1.0 || xf > fw as f64 || yf > fh as f64 {
                for k in 0..3 {
                    dsts[k][o] = fill_net[k];
                }
                continue;
            }
            let (x0, y0) = (xf as i64, yf as i64);
            let weights = [
                (1.0 - ax) * (1.0 - ay),
                ax * (1.0 - ay),
                (1.0 - ax) * ay,
                ax * ay,
            ];
            if x0 >= 0 && y0 >= 0 && x0 + 1 < w && y0 + 1 < h {
                let base = y0 as usize * fw + x0 as usize;
                let taps = [base, base + 1, base + fw, base + fw + 1];
                for k in 0..3 {
                    let p = planes[k];
                    let mut acc = 0.0f32;
                    for (&t, &wt) in taps.iter().zip(&weights) {
                        acc += wt * p[t];
                    }
                    dsts[k][o] = acc;
                }
                continue;
            }
            let inside = |xx: i64, yy: i64| xx >= 0 && yy >= 0 && xx < w && yy < h;
            let corners = [(x0, y0), (x0 + 1, y0), (x0, y0 + 1), (x0 + 1, y0 + 1)];
            for k in 0..3 {
                let mut acc = 0.0f32;
                for (&(xx, yy), &wt) in corners.iter().zip(&weights) {
                    let val = if inside(xx, yy) {
                        planes[k][yy as usize * fw + xx as usize]
                    } else {
                        fill_net[k]
                    };
                    acc += wt * val;
                }
                dsts[k][o] = acc;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unrotated_crop_at_unit_scale_copies_pixels_and_fills_outside() {
        let frame = Array3::from_shape_fn((3, 6, 8), |(k, i, j)| (k * 100 + i * 10 + j) as f32);
        let mut out = Array3::zeros((3, 4, 4));
        // Centre (1.5, 1.5), side 4: samples x, y in {0, 1, 2, 3}.
        crop_into(
            frame.view(),
            &CropSpec {
                cx: 1.5,
                cy: 1.5,
                side: 4.0,
                angle: 0.0,
            },
            [0.0; 3],
            ChannelOrder::Bgr,
            &mut out,
        );
        assert_eq!(out[[0, 2, 3]], frame[[2, 2, 3]]);
        assert_eq!(out[[2, 1, 0]], frame[[0, 1, 0]]);
        let mut out = Array3::zeros((3, 3, 3));
        crop_into(
            frame.view(),
            &CropSpec {
                cx: 0.0,
                cy: 0.0,
                side: 3.0,
                angle: 0.0,
            },
            [7.0, 8.0, 9.0],
            ChannelOrder::Rgb,
            &mut out,
        );
        assert_eq!(out[[0, 0, 0]], 7.0);
        assert_eq!(out[[2, 0, 2]], 9.0);
        assert_eq!(out[[1, 1, 1]], frame[[1, 0, 0]]);
    }

    #[test]
    fn quarter_turn_maps_columns_to_rows() {
        let frame = Array3::from_shape_fn((1, 5, 5), |(_, i, j)| (i * 5 + j) as f32);
        let mut out = Array3::zeros((3, 5, 5));
        let spec = CropSpec {
            cx: 2.0,
            cy: 2.0,
            side: 5.0,
            angle: std::f64::consts::FRAC_PI_2,
        };
        crop_into(frame.view(), &spec, [0.0; 3], ChannelOrder::Rgb, &mut out);
        // u = +2 (j = 4), v = 0 maps to (x, y) = (2, 4).
        assert!((out[[0, 2, 4]] - frame[[0, 4, 2]]).abs() < 1e-4);
        assert!((out[[1, 0, 2]] - frame[[0, 2, 4]]).abs() < 1e-4);
    }

    /// The crop written the plain way (ndarray indexing, a bounds test per tap).
    fn crop_reference(
        frame: ArrayView3<f32>,
        spec: &CropSpec,
        fill: [f32; 3],
        order: ChannelOrder,
        out: &mut Array3<f32>,
    ) {
        let (fc, fh, fw) = frame.dim();
        let (_, oh, ow) = out.dim();
        let src = order.sources(fc);
        let fill_net = match order {
            ChannelOrder::Rgb => fill,
            ChannelOrder::Bgr => [fill[2], fill[1], fill[0]],
        };
        let scale = spec.side / ow as f64;
        let (s, c) = spec.angle.sin_cos();
        let (ox, oy) = ((ow as f64 - 1.0) / 2.0, (oh as f64 - 1.0) / 2.0);
        for i in 0..oh {
            for j in 0..ow {
                let (u, v) = ((j as f64 - ox) * scale, (i as f64 - oy) * scale);
                let (x, y) = (spec.cx + c * u - s * v, spec.cy + s * u + c * v);
                let (xf, yf) = (x.floor(), y.floor());
                let (ax, ay) = ((x - xf) as f32, (y - yf) as f32);
                let weights = [
                    (1.0 - ax) * (1.0 - ay),
                    ax * (1.0 - ay),
                    (1.0 - ax) * ay,
                    ax * ay,
                ];
                let corners = [
                    (xf, yf),
                    (xf + 1.0, yf),
                    (xf, yf + 1.0),
                    (xf + 1.0, yf + 1.0),
                ];
                for k in 0..3 {
                    let mut acc = 0.0f32;
                    for (&(xx, yy), &wt) in corners.iter().zip(&weights) {
                        let inside = xx >= 0.0 && yy >= 0.0 && xx < fw as f64 && yy < fh as f64;
                        acc += wt
                            * if inside {
                                frame[[src[k], yy as usize, xx as usize]]
                            } else {
                                fill_net[k]
                            };
                    }
                    out[[k, i, j]] = if xf < -1.0 || yf < -1.0 || xf > fw as f64 || yf > fh as f64 {
                        fill_net[k]
                    } else {
                        acc
                    };
                }
            }
        }
    }

    #[test]
    fn fast_crop_equals_the_plain_formula_inside_across_and_outside_the_border() {
        let frame = Array3::from_shape_fn((3, 37, 53), |(k, i, j)| {
            ((k * 71 + i * 13 + j * 7 + i * j) % 256) as f32
        });
        let grey = Array3::from_shape_fn((1, 37, 53), |(_, i, j)| ((i * 3 + j * 5) % 256) as f32);
        for (cx, cy, side, angle) in [
            (26.0, 18.0, 20.0, 0.0),
            (26.3, 18.7, 31.0, 0.4),
            (2.0, 3.0, 40.0, -1.1),
            (50.0, 35.0, 90.0, 2.5),
            (-30.0, 10.0, 25.0, 0.2),
        ] {
            let spec = CropSpec {
                cx,
                cy,
                side,
                angle,
            };
            for (f, order) in [
                (&frame, ChannelOrder::Bgr),
                (&frame, ChannelOrder::Rgb),
                (&grey, ChannelOrder::Bgr),
            ] {
                let (mut fast, mut plain) =
                    (Array3::zeros((3, 17, 17)), Array3::zeros((3, 17, 17)));
                crop_into(f.view(), &spec, [1.0, 2.0, 3.0], order, &mut fast);
                crop_reference(f.view(), &spec, [1.0, 2.0, 3.0], order, &mut plain);
                assert_eq!(fast, plain, "{spec:?} {order:?}");
            }
        }
        // A frame view not in standard layout gives the same crop as its contiguous copy.
        let t = frame.view().permuted_axes([0, 2, 1]);
        let spec = CropSpec {
            cx: 10.0,
            cy: 20.0,
            side: 30.0,
            angle: 0.3,
        };
        let (mut a, mut b) = (Array3::zeros((3, 9, 9)), Array3::zeros((3, 9, 9)));
        crop_into(t, &spec, [0.0; 3], ChannelOrder::Rgb, &mut a);
        crop_into(
            t.as_standard_layout().view(),
            &spec,
            [0.0; 3],
            ChannelOrder::Rgb,
            &mut b,
        );
        assert_eq!(a, b);
    }

    #[test]
    fn mean_of_grey_frame_repeats() {
        let frame = Array3::from_elem((1, 2, 2), 4.0f32);
        assert_eq!(channel_mean(frame.view()), [4.0; 3]);
    }
}
