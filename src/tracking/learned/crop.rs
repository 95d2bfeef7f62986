//! Square, optionally rotated context crops for the networks: bilinear sampling, a constant
//! per-channel fill outside the frame, and the channel order the networks expect.

use super::params::ChannelOrder;
use crate::imaging::warp::{self, Border, Warp};
use ndarray::{Array3, ArrayView3};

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
/// where taps outside the frame read `fill` (given in RGB order): [`warp::sample_planes`] with a
/// constant border, into the planes of `out` in the network's order.
pub fn crop_into(
    frame: ArrayView3<f32>,
    spec: &CropSpec,
    fill: [f32; 3],
    order: ChannelOrder,
    out: &mut Array3<f32>,
) {
    let (oc, oh, ow) = out.dim();
    let w = Warp {
        cx: spec.cx,
        cy: spec.cy,
        angle: spec.angle,
        scale: spec.side / ow.max(1) as f64,
    };
    if !out.is_standard_layout() {
        *out = Array3::zeros((oc, oh, ow));
    }
    let Some(dst) = out.as_slice_mut().filter(|d| !d.is_empty()) else {
        return;
    };
    warp::with_planes(dst, oh * ow, |planes| {
        if order == ChannelOrder::Bgr && planes.len() >= 3 {
            planes.swap(0, 2);
        }
        warp::sample_planes(frame, &w, Border::Constant(fill), ow, planes)
    });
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

    /// The crop written the plain way (ndarray indexing, a bounds test per tap, the sampler's
    /// lerp arithmetic).
    fn crop_reference(
        frame: ArrayView3<f32>,
        spec: &CropSpec,
        fill: [f32; 3],
        order: ChannelOrder,
        out: &mut Array3<f32>,
    ) {
        let (fc, fh, fw) = frame.dim();
        let (_, oh, ow) = out.dim();
        let src = match (fc, order) {
            (1, _) => [0, 0, 0],
            (_, ChannelOrder::Rgb) => [0, 1, 2],
            (_, ChannelOrder::Bgr) => [2, 1, 0],
        };
        let fill_net = match (fc, order) {
            (1, _) => [fill[0]; 3],
            (_, ChannelOrder::Rgb) => fill,
            (_, ChannelOrder::Bgr) => [fill[2], fill[1], fill[0]],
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
                for k in 0..3 {
                    let at = |xx: f64, yy: f64| {
                        let inside = xx >= 0.0 && yy >= 0.0 && xx < fw as f64 && yy < fh as f64;
                        if inside {
                            frame[[src[k], yy as usize, xx as usize]]
                        } else {
                            fill_net[k]
                        }
                    };
                    let (a, b) = (at(xf, yf), at(xf + 1.0, yf));
                    let (cc, d) = (at(xf, yf + 1.0), at(xf + 1.0, yf + 1.0));
                    let top = ax.mul_add(b - a, a);
                    let bot = ax.mul_add(d - cc, cc);
                    out[[k, i, j]] = ay.mul_add(bot - top, top);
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
}
