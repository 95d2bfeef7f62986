//! Synthetic tracking accuracy: every paper variant on a rotating and a scaling textured target,
//! scored with the exact IoU of rotated rectangles (polygon clipping).

use ndarray::{Array3, ArrayView3};
use rotrack::features::FeatureExtractor;
use rotrack::geometry::{Point, RotatedRect, wrap_angle};
use rotrack::imaging::Planar;
use rotrack::tracking::{Params, build_with};

/// Value noise: a hashed lattice, bilinearly interpolated, summed over three octaves.
fn noise(x: f64, y: f64, seed: u64) -> f64 {
    let hash = |i: i64, j: i64, o: u64| {
        let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        h ^= seed.wrapping_add(o).wrapping_mul(0x1656_67B1_9E37_79F9);
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 32;
        (h % 1000) as f64 / 1000.0
    };
    let mut total = 0.0;
    for (o, period) in [(0u64, 16.0), (1, 7.0), (2, 3.0)] {
        let (u, v) = (x / period, y / period);
        let (i, j) = (u.floor() as i64, v.floor() as i64);
        let (fu, fv) = (u - i as f64, v - j as f64);
        let top = hash(i, j, o) * (1.0 - fu) + hash(i + 1, j, o) * fu;
        let bot = hash(i, j + 1, o) * (1.0 - fu) + hash(i + 1, j + 1, o) * fu;
        total += (top * (1.0 - fv) + bot * fv) / (1.0 + o as f64);
    }
    total / 1.83
}

/// A textured target (its own texture, a dark border) moving, rotating and scaling over a
/// textured background. Returns the frames and the truth.
fn sequence(frames: usize, spin_deg: f64, scale_end: f64) -> Vec<(Planar, RotatedRect)> {
    let (fw, fh) = (240usize, 200usize);
    (0..frames)
        .map(|t| {
            let f = t as f64;
            let s = 1.0 + (scale_end - 1.0) * f / (frames - 1) as f64;
            let truth = RotatedRect::new(
                100.0 + 40.0 * (f / 40.0).sin(),
                100.0 + 25.0 * (f / 55.0).sin(),
                56.0 * s,
                34.0 * s,
                (20.0 + spin_deg * f).to_radians(),
            );
            let (sn, cs) = truth.angle.sin_cos();
            let mut img = Array3::<f32>::zeros((3, fh, fw));
            for i in 0..fh {
                for j in 0..fw {
                    let (dx, dy) = (j as f64 - truth.cx, i as f64 - truth.cy);
                    let (u, v) = ((cs * dx + sn * dy) / s, (-sn * dx + cs * dy) / s);
                    let (hw, hh) = (28.0, 17.0);
                    let rgb = if u.abs() <= hw && v.abs() <= hh {
                        let edge = (hw - u.abs()).min(hh - v.abs()) < 2.5;
                        let n = noise(u * 1.3 + 500.0, v * 1.3 + 500.0, 7);
                        if edge { [30.0, 30.0, 40.0] } else { [60.0 + 190.0 * n, 200.0 - 120.0 * n, 90.0] }
                    } else {
                        let n = noise(j as f64, i as f64, 1);
                        [90.0 + 100.0 * n, 100.0 + 90.0 * n, 110.0 + 80.0 * n]
                    };
                    for c in 0..3 {
                        img[[c, i, j]] = rgb[c] as f32;
                    }
                }
            }
            (img, truth)
        })
        .collect()
}

/// Test-only features: per cell the mean grey and four unsigned gradient-orientation bins.
struct GreyHog {
    cell: usize,
}

impl FeatureExtractor for GreyHog {
    fn channels(&self) -> usize {
        5
    }
    fn cell_size(&self) -> usize {
        self.cell
    }
    fn extract(&mut self, patch: ArrayView3<f32>, out: &mut Array3<f32>) {
        let (c, h, w) = patch.dim();
        let grey = |i: usize, j: usize| (0..c).map(|k| patch[[k, i, j]]).sum::<f32>() / (255.0 * c as f32);
        out.fill(0.0);
        let (_, oh, ow) = out.dim();
        let norm = 1.0 / (self.cell * self.cell) as f32;
        for i in 0..h {
            for j in 0..w {
                let (ci, cj) = ((i / self.cell).min(oh - 1), (j / self.cell).min(ow - 1));
                out[[0, ci, cj]] += (grey(i, j) - 0.5) * norm;
                let gx = grey(i, (j + 1).min(w - 1)) - grey(i, j.saturating_sub(1));
                let gy = grey((i + 1).min(h - 1), j) - grey(i.saturating_sub(1), j);
                let mag = (gx * gx + gy * gy).sqrt();
                let ang = gy.atan2(gx).rem_euclid(std::f32::consts::PI);
                let bin = ((ang / std::f32::consts::PI * 4.0) as usize).min(3);
                out[[1 + bin, ci, cj]] += 2.0 * mag * norm;
            }
        }
    }
}

/// Area of a convex polygon (shoelace, absolute).
fn area(p: &[Point]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y).sum::<f64>().abs() / 2.0
}

/// Sutherland–Hodgman: `subject` clipped by the convex `clip` (both counter-clockwise or both clockwise).
fn clip(subject: &[Point], clip: &[Point]) -> Vec<Point> {
    let orient = {
        let a = clip;
        (a[1].x - a[0].x) * (a[2].y - a[0].y) - (a[1].y - a[0].y) * (a[2].x - a[0].x)
    };
    let mut out = subject.to_vec();
    for k in 0..clip.len() {
        let (a, b) = (clip[k], clip[(k + 1) % clip.len()]);
        let side = |p: Point| ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)) * orient.signum();
        let input = std::mem::take(&mut out);
        for i in 0..input.len() {
            let (p, q) = (input[i], input[(i + 1) % input.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push(Point::new(p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)));
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

fn iou(a: &RotatedRect, b: &RotatedRect) -> f64 {
    let (pa, pb) = (a.corners(), b.corners());
    let inter = clip(&pa, &pb);
    let i = if inter.len() >= 3 { area(&inter) } else { 0.0 };
    let u = area(&pa) + area(&pb) - i;
    if u > 0.0 { i / u } else { 0.0 }
}

#[test]
fn rotated_rectangle_iou_is_exact() {
    let a = RotatedRect::new(0.0, 0.0, 11.0, 11.0, 0.0);
    assert!((iou(&a, &a) - 1.0).abs() < 1e-12);
    let b = RotatedRect::new(5.0, 0.0, 11.0, 11.0, 0.0);
    assert!((iou(&a, &b) - 50.0 / 150.0).abs() < 1e-12);
    let c = RotatedRect::new(0.0, 0.0, 11.0, 11.0, std::f64::consts::FRAC_PI_4);
    // Square and its 45° rotation: octagon of area 2·(√2−1)·100.
    let oct = 200.0 * (2f64.sqrt() - 1.0);
    assert!((iou(&a, &c) - oct / (200.0 - oct)).abs() < 1e-9);
}

struct Score {
    iou: f64,
    angle_err_deg: f64,
    final_size_ratio: f64,
}

fn run(preset: &str, seq: &[(Planar, RotatedRect)]) -> Score {
    let params = Params::preset(preset).unwrap();
    let mut tracker = build_with(&params, Box::new(GreyHog { cell: 4 }));
    tracker.initialize(&seq[0].0, seq[0].1).unwrap();
    let (mut ious, mut angs) = (0.0, 0.0);
    let mut last = seq[0].1;
    for (frame, truth) in &seq[1..] {
        let e = tracker.update(frame).unwrap();
        ious += iou(&e.region, truth);
        // Rectangles are symmetric under a half turn.
        let d = wrap_angle(e.region.angle - truth.angle).abs();
        angs += d.min(std::f64::consts::PI - d).to_degrees();
        last = e.region;
    }
    let n = (seq.len() - 1) as f64;
    let truth = seq[seq.len() - 1].1;
    let s = Score { iou: ious / n, angle_err_deg: angs / n, final_size_ratio: (last.w * last.h / (truth.w * truth.h)).sqrt() };
    eprintln!("{preset}: mean IoU {:.3}, angle error {:.2}°, final size ratio {:.3}", s.iou, s.angle_err_deg, s.final_size_ratio);
    s
}

#[test]
fn rotation_presets_follow_a_spinning_target_and_beat_their_base() {
    let seq = sequence(110, 2.0, 1.0);
    for (dsr, ds) in [("cfnet-dsr", "cfnet-ds"), ("siamfc-dsr", "siamfc-ds")] {
        let r = run(dsr, &seq);
        let b = run(ds, &seq);
        assert!(r.iou >= 0.7, "{dsr}: mean IoU {}", r.iou);
        assert!(r.angle_err_deg <= 5.0, "{dsr}: mean angle error {}", r.angle_err_deg);
        assert!(r.iou > b.iou, "{dsr} {} vs {ds} {}", r.iou, b.iou);
    }
}

#[test]
fn scale_change_is_followed() {
    let seq = sequence(100, 0.0, 1.3);
    for preset in ["cfnet-ds", "cfnet-dsr", "siamfc-ds"] {
        let s = run(preset, &seq);
        assert!(s.iou >= 0.6, "{preset}: mean IoU {}", s.iou);
        assert!((s.final_size_ratio - 1.0).abs() < 0.1, "{preset}: final size ratio {}", s.final_size_ratio);
    }
}
