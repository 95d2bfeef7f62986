//! What frame `t` of a [`SynthSequence`] shows: its exact ground truth, the occluder and the
//! rendered pixels (target composited over the background, then blur and noise).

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

    /// Exact ground truth of frame `t` (any `t`: the motion continues past `len()`).
    pub fn truth(&self, t: usize) -> RotatedRect {
        let c = &self.cfg;
        let tf = t as f64;
        let cx =
            c.width as f64 / 2.0 + c.amplitude_x * osc(tf, c.period_x, 0.0) + c.velocity_x * tf;
        let cy = c.height as f64 / 2.0
            + c.amplitude_y * osc(tf, c.period_y, c.phase_y)
            + c.velocity_y * tf;
        let angle = (c.initial_angle_deg + c.rotation_deg_per_frame * tf).to_radians();
        let s = self.scale(t);
        RotatedRect::new(cx, cy, c.target_w * s, c.target_h * s, angle)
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
        self.draw_target(&mut img, t);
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

    /// Composites the target of frame `t` over `img` with `supersample²` samples per pixel.
    fn draw_target(&self, img: &mut Planar, t: usize) {
        let cfg = &self.cfg;
        let r = self.truth(t);
        let s = self.scale(t);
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

/// `sin(2πt/period + phase)`, or 0 when the period is not finite and positive.
fn osc(t: f64, period: f64, phase: f64) -> f64 {
    if period.is_finite() && period > 0.0 {
        (2.0 * PI * t / period + phase).sin()
    } else {
        0.0
    }
}
