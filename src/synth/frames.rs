//! What frame `t` of a [`SynthSequence`] shows: its exact ground truth (none while the target is
//! outside the frame), the occluder, the distractors and the rendered pixels (distractors, target
//! and occluder composited over the background in that order, then blur and noise).

use super::config::PathShape;
use super::pixels::{bilinear3, gaussian_blur, overlap, pixel_range};
use super::rng::SplitMix64;
use super::{SynthConfig, SynthSequence, TEXELS_PER_PIXEL};
use crate::geometry::RotatedRect;
use crate::imaging::Planar;
use std::f64::consts::PI;

impl SynthSequence {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.cfg.frames
    }

    /// True for a zero-frame sequence.
    pub fn is_empty(&self) -> bool {
        self.cfg.frames == 0
    }

    /// The configuration actually used (after clamping).
    pub fn config(&self) -> &SynthConfig {
        &self.cfg
    }

    /// The RGB background without target, occluder, blur or noise, `(3, H, W)`.
    pub fn background(&self) -> &Planar {
        &self.background
    }

    /// Target scale at frame `t` (1 = `target_w × target_h`).
    pub fn scale(&self, t: usize) -> f64 {
        1.0 + self.cfg.scale_amplitude * osc(t as f64, self.cfg.scale_period, 0.0)
    }

    /// Exact ground truth of frame `t` (any `t`: the motion continues past `len()`), also where
    /// the target is outside the frame.
    pub fn truth(&self, t: usize) -> RotatedRect {
        let c = &self.cfg;
        let tf = t as f64;
        let path = |period: f64, phase: f64| match c.path_shape {
            PathShape::Sine => osc(tf, period, phase),
            PathShape::Triangle => triangle(tf, period, phase),
        };
        let mut cx =
            c.width as f64 / 2.0 + c.amplitude_x * path(c.period_x, 0.0) + c.velocity_x * tf;
        let mut cy =
            c.height as f64 / 2.0 + c.amplitude_y * path(c.period_y, c.phase_y) + c.velocity_y * tf;
        if c.jitter_px > 0.0 {
            let mut rng = SplitMix64::new(c.seed).fork(JITTER_STREAM + t as u64);
            cx += rng.range(-c.jitter_px, c.jitter_px);
            cy += rng.range(-c.jitter_px, c.jitter_px);
        }
        let angle = (c.initial_angle_deg + c.rotation_deg_per_frame * tf).to_radians();
        let s = self.scale(t);
        RotatedRect::new(cx, cy, c.target_w * s, c.target_h * s, angle)
    }

    /// The annotation of frame `t`: [`SynthSequence::truth`], or `None` when the target's
    /// continuous extent lies entirely outside the frame.
    pub fn annotation(&self, t: usize) -> Option<RotatedRect> {
        let r = self.truth(t);
        let (w, h) = (self.cfg.width as f64, self.cfg.height as f64);
        meets_box(&r, (-0.5, -0.5, w - 0.5, h - 0.5)).then_some(r)
    }

    /// The distractors drawn in frame `t`, as rects of the target's size at scale 1.
    pub fn distractor_rects(&self, t: usize) -> Vec<RotatedRect> {
        let c = &self.cfg;
        let (tf, mid) = (t as f64, (c.width as f64 / 2.0, c.height as f64 / 2.0));
        c.distractors
            .iter()
            .filter(|d| (d.start..d.end).contains(&t))
            .map(|d| {
                let dt = tf - d.start as f64;
                RotatedRect::new(
                    mid.0 + d.offset_x + d.velocity_x * dt,
                    mid.1 + d.offset_y + d.velocity_y * dt,
                    c.target_w,
                    c.target_h,
                    d.angle_deg.to_radians(),
                )
            })
            .collect()
    }

    /// Colour of the target texture at target-local coordinates `(u, v)` in target pixels at scale
    /// 1, measured from the target centre along its own axes (`|u| ≤ target_w/2`).
    pub fn texture_at(&self, u: f64, v: f64) -> [f32; 3] {
        let (_, th, tw) = self.texture.dim();
        let tx = (u + self.cfg.target_w / 2.0) * TEXELS_PER_PIXEL - 0.5;
        let ty = (v + self.cfg.target_h / 2.0) * TEXELS_PER_PIXEL - 0.5;
        bilinear3(&self.texture, tw, th, tx, ty)
    }

    /// The axis-aligned occluder rectangle `(x0, y0, x1, y1)` (continuous extent) at frame `t`,
    /// if one is drawn in that frame.
    pub fn occluder_rect(&self, t: usize) -> Option<(f64, f64, f64, f64)> {
        let o = self.cfg.occlusion.as_ref()?;
        if t < o.start || t >= o.end {
            return None;
        }
        let r = self.truth(t);
        let reach = (r.w.hypot(r.h) + o.width) / 2.0;
        let frac = if o.end - o.start > 1 {
            (t - o.start) as f64 / (o.end - o.start - 1) as f64
        } else {
            0.5
        };
        let ocx = r.cx - reach + 2.0 * reach * frac;
        let ocy = r.cy + o.offset_y;
        Some((
            ocx - o.width / 2.0,
            ocy - o.height / 2.0,
            ocx + o.width / 2.0,
            ocy + o.height / 2.0,
        ))
    }

    /// Fraction of the target area hidden by the occluder at frame `t` (0 when none), estimated on
    /// a 32×32 grid over the target.
    pub fn occluded_fraction(&self, t: usize) -> f64 {
        let Some((x0, y0, x1, y1)) = self.occluder_rect(t) else {
            return 0.0;
        };
        let r = self.truth(t);
        let (s, c) = r.angle.sin_cos();
        let n = 32;
        let mut hidden = 0usize;
        for a in 0..n {
            for b in 0..n {
                let u = ((a as f64 + 0.5) / n as f64 - 0.5) * r.w;
                let v = ((b as f64 + 0.5) / n as f64 - 0.5) * r.h;
                let (x, y) = (r.cx + c * u - s * v, r.cy + s * u + c * v);
                if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                    hidden += 1;
                }
            }
        }
        hidden as f64 / (n * n) as f64
    }

    /// Renders frame `t`: `(3, H, W)` RGB or `(1, H, W)` grey, integer values in `0..=255` (so a
    /// lossless PNG of it decodes to the same array). Deterministic in the configuration and `t`.
    pub fn frame(&self, t: usize) -> Planar {
        let cfg = &self.cfg;
        let (w, h) = (cfg.width, cfg.height);
        let mut img = self.background.clone();
        for d in self.distractor_rects(t) {
            self.draw_copy(&mut img, &d, 1.0);
        }
        self.draw_copy(&mut img, &self.truth(t), self.scale(t));
        if let Some(rect) = self.occluder_rect(t) {
            self.draw_occluder(&mut img, rect);
        }
        if cfg.blur_sigma > 0.0 {
            gaussian_blur(&mut img, cfg.blur_sigma);
        }
        if cfg.noise_sigma > 0.0 {
            let mut rng = SplitMix64::new(cfg.seed).fork(0x1000 + t as u64);
            if let Some(s) = img.as_slice_mut() {
                for v in s.iter_mut() {
                    *v += (cfg.noise_sigma * rng.gaussian()) as f32;
                }
            }
        }
        let mut out = if cfg.grey {
            let mut g = Planar::zeros((1, h, w));
            if let (Some(src), Some(dst)) = (img.as_slice(), g.as_slice_mut()) {
                let n = w * h;
                let (r, rest) = src.split_at(n);
                let (gr, b) = rest.split_at(n);
                for (k, d) in dst.iter_mut().enumerate() {
                    *d = 0.299 * r[k] + 0.587 * gr[k] + 0.114 * b[k];
                }
            }
            g
        } else {
            img
        };
        out.mapv_inplace(|v| v.round().clamp(0.0, 255.0));
        out
    }

    /// Composites the target texture at scale `s` over `img` where `r` (centre and angle) says,
    /// with `supersample²` samples per pixel: the target itself or a distractor.
    fn draw_copy(&self, img: &mut Planar, r: &RotatedRect, s: f64) {
        let cfg = &self.cfg;
        let (sn, cs) = r.angle.sin_cos();
        let (hw, hh) = (cfg.target_w / 2.0, cfg.target_h / 2.0);
        // Bounding box of the continuous target extent.
        let ex = (cs.abs() * hw + sn.abs() * hh) * s;
        let ey = (sn.abs() * hw + cs.abs() * hh) * s;
        let Some((j0, j1, i0, i1)) = pixel_range(
            r.cx - ex,
            r.cx + ex,
            r.cy - ey,
            r.cy + ey,
            cfg.width,
            cfg.height,
        ) else {
            return;
        };
        let ss = cfg.supersample;
        let n = (ss * ss) as f32;
        let (_, th, tw) = self.texture.dim();
        for i in i0..=i1 {
            for j in j0..=j1 {
                let mut acc = [0f32; 3];
                let mut hits = 0usize;
                for a in 0..ss {
                    for b in 0..ss {
                        let px = j as f64 + (b as f64 + 0.5) / ss as f64 - 0.5;
                        let py = i as f64 + (a as f64 + 0.5) / ss as f64 - 0.5;
                        let (dx, dy) = (px - r.cx, py - r.cy);
                        let u = (cs * dx + sn * dy) / s;
                        let v = (-sn * dx + cs * dy) / s;
                        if u.abs() <= hw && v.abs() <= hh {
                            let tx = (u + hw) * TEXELS_PER_PIXEL - 0.5;
                            let ty = (v + hh) * TEXELS_PER_PIXEL - 0.5;
                            let c = bilinear3(&self.texture, tw, th, tx, ty);
                            for k in 0..3 {
                                acc[k] += c[k];
                            }
                            hits += 1;
                        }
                    }
                }
                if hits > 0 {
                    let miss = (ss * ss - hits) as f32;
                    for (k, a) in acc.iter().enumerate() {
                        let bg = img[[k, i, j]];
                        img[[k, i, j]] = (a + miss * bg) / n;
                    }
                }
            }
        }
    }

    /// Composites the occluder rectangle `(x0, y0, x1, y1)` over `img` with exact area coverage.
    fn draw_occluder(&self, img: &mut Planar, (x0, y0, x1, y1): (f64, f64, f64, f64)) {
        let Some((j0, j1, i0, i1)) = pixel_range(x0, x1, y0, y1, self.cfg.width, self.cfg.height)
        else {
            return;
        };
        let (_, oh, ow) = self.occluder.dim();
        for i in i0..=i1 {
            let cy = overlap(i as f64 - 0.5, i as f64 + 0.5, y0, y1);
            for j in j0..=j1 {
                let cover = (cy * overlap(j as f64 - 0.5, j as f64 + 0.5, x0, x1)) as f32;
                if cover <= 0.0 {
                    continue;
                }
                let c = bilinear3(
                    &self.occluder,
                    ow,
                    oh,
                    j as f64 - x0 - 0.5,
                    i as f64 - y0 - 0.5,
                );
                for (k, ck) in c.iter().enumerate() {
                    let bg = img[[k, i, j]];
                    img[[k, i, j]] = bg + cover * (ck - bg);
                }
            }
        }
    }
}

/// Stream of the per-frame jitter (`+ t`); far from the textures' (1..=3) and the noise's.
const JITTER_STREAM: u64 = 1 << 40;

/// True when the continuous extent of `r` (`w × h` around its centre) overlaps the box
/// `(x0, y0, x1, y1)`: no separating axis among the box's and the rect's.
fn meets_box(r: &RotatedRect, (x0, y0, x1, y1): (f64, f64, f64, f64)) -> bool {
    let (s, c) = r.angle.sin_cos();
    let (hw, hh) = (r.w / 2.0, r.h / 2.0);
    let ex = c.abs() * hw + s.abs() * hh;
    let ey = s.abs() * hw + c.abs() * hh;
    if r.cx + ex < x0 || r.cx - ex > x1 || r.cy + ey < y0 || r.cy - ey > y1 {
        return false;
    }
    let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)];
    [((c, s), hw), ((-s, c), hh)]
        .iter()
        .all(|&((ax, ay), half)| {
            let proj = corners.map(|(x, y)| (x - r.cx) * ax + (y - r.cy) * ay);
            let lo = proj.iter().copied().fold(f64::MAX, f64::min);
            let hi = proj.iter().copied().fold(f64::MIN, f64::max);
            hi >= -half && lo <= half
        })
}

/// The triangle wave with the peaks and zeros of `sin(2πt/period + phase)`, or 0 when the period
/// is not finite and positive.
fn triangle(t: f64, period: f64, phase: f64) -> f64 {
    osc(t, period, phase).asin() * 2.0 / PI
}

/// `sin(2πt/period + phase)`, or 0 when the period is not finite and positive.
fn osc(t: f64, period: f64, phase: f64) -> f64 {
    if period.is_finite() && period > 0.0 {
        (2.0 * PI * t / period + phase).sin()
    } else {
        0.0
    }
}
