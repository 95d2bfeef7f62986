//! The seeded textures of a synthetic sequence: the target, the background with its clutter,
//! and the occluder.

use super::TEXELS_PER_PIXEL;
use super::pixels::{overlap, pixel_range};
use super::rng::SplitMix64;
use crate::imaging::Planar;
use std::f64::consts::PI;

/// The target texture: a random base colour, 18 colour blobs, four sharp stripes, an off-centre
/// disc in the top-left quadrant and fine texel noise. Never symmetric under rotation.
pub(super) fn target_texture(target_w: f64, target_h: f64, rng: &mut SplitMix64) -> Planar {
    let tw = (target_w * TEXELS_PER_PIXEL).ceil().max(1.0) as usize;
    let th = (target_h * TEXELS_PER_PIXEL).ceil().max(1.0) as usize;
    let (fw, fh) = (tw as f64, th as f64);
    let m = fw.min(fh);
    let base = rng.colour(60.0, 200.0);
    let blobs: Vec<([f64; 2], f64, [f64; 3])> = (0..18)
        .map(|_| {
            let c = [rng.uniform() * fw, rng.uniform() * fh];
            let sigma = (0.05 + 0.11 * rng.uniform()) * m;
            let col = [
                rng.range(-110.0, 110.0),
                rng.range(-110.0, 110.0),
                rng.range(-110.0, 110.0),
            ];
            (c, sigma, col)
        })
        .collect();
    // Stripes: a line through a point, its unit normal, its half-width and its colour.
    type Stripe = ([f64; 2], [f64; 2], f64, [f64; 3]);
    let stripes: Vec<Stripe> = (0..4)
        .map(|_| {
            let p = [rng.range(0.2, 0.8) * fw, rng.range(0.2, 0.8) * fh];
            let a = rng.uniform() * PI;
            let half = rng.range(0.03, 0.07) * m;
            (p, [-a.sin(), a.cos()], half, rng.colour(0.0, 255.0))
        })
        .collect();
    let disc = ([0.25 * fw, 0.28 * fh], 0.14 * m, rng.colour(0.0, 255.0));
    let mut tex = Planar::zeros((3, th, tw));
    for i in 0..th {
        for j in 0..tw {
            let (x, y) = (j as f64 + 0.5, i as f64 + 0.5);
            let mut col = base;
            for (c, sigma, bc) in &blobs {
                let g = (-((x - c[0]).powi(2) + (y - c[1]).powi(2)) / (2.0 * sigma * sigma)).exp();
                for k in 0..3 {
                    col[k] += g * bc[k];
                }
            }
            for (p, nrm, half, sc) in &stripes {
                let d = ((x - p[0]) * nrm[0] + (y - p[1]) * nrm[1]).abs();
                let cover = (half - d + 0.5).clamp(0.0, 1.0);
                for k in 0..3 {
                    col[k] += cover * (sc[k] - col[k]);
                }
            }
            let d = ((x - disc.0[0]).powi(2) + (y - disc.0[1]).powi(2)).sqrt();
            let cover = (disc.1 - d + 0.5).clamp(0.0, 1.0);
            let grain = rng.range(-6.0, 6.0);
            for k in 0..3 {
                col[k] += cover * (disc.2[k] - col[k]) + grain;
                tex[[k, i, j]] = col[k].clamp(0.0, 255.0) as f32;
            }
        }
    }
    tex
}

/// The background: four octaves of smooth value noise per channel around a greyish colour, plus
/// random clutter (ellipses and rectangles) about one per 3000 pixels.
pub(super) fn background_texture(w: usize, h: usize, rng: &mut SplitMix64) -> Planar {
    let base = rng.colour(90.0, 150.0);
    let mut img = Planar::zeros((3, h, w));
    for (k, b) in base.iter().enumerate() {
        img.index_axis_mut(ndarray::Axis(0), k).fill(*b as f32);
    }
    for (cell, amp) in [(64usize, 45.0f64), (32, 28.0), (16, 16.0), (8, 9.0)] {
        let gw = w / cell + 2;
        let gh = h / cell + 2;
        for k in 0..3 {
            let grid: Vec<f64> = (0..gw * gh).map(|_| rng.range(-amp, amp)).collect();
            for i in 0..h {
                let gy = i as f64 / cell as f64;
                let (y0, fy) = (gy.floor() as usize, smooth(gy.fract()));
                for j in 0..w {
                    let gx = j as f64 / cell as f64;
                    let (x0, fx) = (gx.floor() as usize, smooth(gx.fract()));
                    let g = |a: usize, b: usize| grid[(y0 + a) * gw + x0 + b];
                    let top = g(0, 0) + fx * (g(0, 1) - g(0, 0));
                    let bot = g(1, 0) + fx * (g(1, 1) - g(1, 0));
                    img[[k, i, j]] += (top + fy * (bot - top)) as f32;
                }
            }
        }
    }
    let count = (w * h) / 3000 + 4;
    for _ in 0..count {
        let (cx, cy) = (rng.uniform() * w as f64, rng.uniform() * h as f64);
        let (rx, ry) = (rng.range(3.0, 14.0), rng.range(3.0, 14.0));
        let ellipse = rng.uniform() < 0.5;
        let col = rng.colour(20.0, 235.0);
        let alpha = rng.range(0.5, 0.9);
        let Some((j0, j1, i0, i1)) = pixel_range(
            cx - rx - 1.0,
            cx + rx + 1.0,
            cy - ry - 1.0,
            cy + ry + 1.0,
            w,
            h,
        ) else {
            continue;
        };
        for i in i0..=i1 {
            for j in j0..=j1 {
                let (dx, dy) = (j as f64 - cx, i as f64 - cy);
                let cover = if ellipse {
                    // Approximate signed distance to the ellipse boundary, in pixels.
                    let q = ((dx / rx).powi(2) + (dy / ry).powi(2)).sqrt();
                    ((1.0 - q) * rx.min(ry) + 0.5).clamp(0.0, 1.0)
                } else {
                    overlap(dx - 0.5, dx + 0.5, -rx, rx) * overlap(dy - 0.5, dy + 0.5, -ry, ry)
                };
                let a = (cover * alpha) as f32;
                for (k, c) in col.iter().enumerate() {
                    let v = img[[k, i, j]];
                    img[[k, i, j]] = v + a * (*c as f32 - v);
                }
            }
        }
    }
    img.mapv_inplace(|v| v.clamp(0.0, 255.0));
    img
}

/// The occluder: diagonal grey stripes with a random tint and texel noise, one texel per pixel.
pub(super) fn occluder_texture(width: f64, height: f64, rng: &mut SplitMix64) -> Planar {
    let ow = width.ceil().max(1.0) as usize;
    let oh = height.ceil().max(1.0) as usize;
    let tint = rng.colour(-25.0, 25.0);
    let mut tex = Planar::zeros((3, oh, ow));
    for i in 0..oh {
        for j in 0..ow {
            let stripe = if ((i + j) / 6) % 2 == 0 { 70.0 } else { 170.0 };
            let grain = rng.range(-10.0, 10.0);
            for (k, t) in tint.iter().enumerate() {
                tex[[k, i, j]] = (stripe + t + grain).clamp(0.0, 255.0) as f32;
            }
        }
    }
    tex
}

/// Smoothstep weight for value-noise interpolation.
fn smooth(t: f64) -> f64 {
    t * t * (3.0 - 2.0 * t)
}
