//! Deterministic synthetic sequences: a textured target moving, rotating and scaling on a textured
//! background, with exact ground truth, rendered frame by frame on demand and written in VOT layout.
//!
//! The target is a seeded, non-symmetric texture (colour blobs, stripes and an off-centre disc)
//! mapped through the inverse rotation and scale with bilinear texture sampling and supersampled
//! edges. Its ground truth is a [`RotatedRect`] in pixel-index coordinates: the rendered target
//! covers the continuous area `|u| ≤ w/2, |v| ≤ h/2` around the centre (`w` pixels across), so its
//! VOT polygon ([`RotatedRect::corners`]) passes through the centres of its outermost pixels.
//! Only the background and the textures are kept in memory; frame `i` is a pure function of the
//! configuration and `i`, so a 10 000-frame sequence costs no more to create than a 10-frame one.

use crate::geometry::RotatedRect;
use crate::imaging::Planar;
use std::f64::consts::PI;
use std::io::Write;
use std::path::Path;

/// Largest frame side accepted by [`SynthConfig::validate`] (and enforced by [`generate`]).
pub const MAX_SIDE: usize = 4096;
/// Texels per target pixel in the stored target texture (at scale 1).
const TEXELS_PER_PIXEL: f64 = 2.0;

/// Image file format of the written frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameFormat {
    Jpg,
    Png,
}

impl FrameFormat {
    /// File extension without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            FrameFormat::Jpg => "jpg",
            FrameFormat::Png => "png",
        }
    }
}

/// An opaque textured occluder crossing the target from left to right.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Occlusion {
    /// First frame (0-based) in which the occluder is drawn.
    pub start: usize,
    /// Frame after the last one in which it is drawn (`start..end`).
    pub end: usize,
    /// Occluder size in pixels (axis-aligned).
    pub width: f64,
    pub height: f64,
    /// Vertical offset of the occluder centre from the target centre, pixels.
    pub offset_y: f64,
}

/// Everything that defines a synthetic sequence. Frame `t` (0-based) has the target at
/// `centre(t) = (W/2 + ax·sin(2πt/px) + vx·t, H/2 + ay·sin(2πt/py + φ) + vy·t)` (pixel-index
/// coordinates), angle `initial_angle_deg + rotation_deg_per_frame·t` and scale
/// `1 + scale_amplitude·sin(2πt/scale_period)`. A period that is not finite and positive means no
/// oscillation on that axis.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SynthConfig {
    /// Sequence name (the `name` field of the VOT `sequence` file).
    pub name: String,
    /// Frame size in pixels.
    pub width: usize,
    pub height: usize,
    /// Number of frames.
    pub frames: usize,
    /// Target size at scale 1, pixels along its own axes.
    pub target_w: f64,
    pub target_h: f64,
    /// Seed of every random choice (textures, clutter, noise).
    pub seed: u64,
    /// Sinusoidal path: amplitudes (pixels) and periods (frames) per axis, phase of y (radians).
    pub amplitude_x: f64,
    pub amplitude_y: f64,
    pub period_x: f64,
    pub period_y: f64,
    pub phase_y: f64,
    /// Linear drift added to the path, pixels per frame.
    pub velocity_x: f64,
    pub velocity_y: f64,
    /// Target angle at frame 0 and its change per frame, degrees (positive: +x towards +y).
    pub initial_angle_deg: f64,
    pub rotation_deg_per_frame: f64,
    /// Relative scale amplitude (0.3: the size goes 1 → 1.3 → 1 → 0.7 → 1 over one period).
    pub scale_amplitude: f64,
    /// Period of the scale oscillation, frames.
    pub scale_period: f64,
    /// Optional occluder crossing the target.
    pub occlusion: Option<Occlusion>,
    /// Gaussian blur of the whole frame, sigma in pixels (0: none).
    pub blur_sigma: f64,
    /// Additive Gaussian noise, sigma in grey levels (0: none).
    pub noise_sigma: f64,
    /// Render 1-channel grey frames instead of RGB.
    pub grey: bool,
    /// Supersampling factor per axis for anti-aliased target and occluder edges (1..=8).
    pub supersample: usize,
    /// File format written by [`SynthSequence::write_vot`].
    pub format: FrameFormat,
    /// JPEG quality (1..=100).
    pub jpeg_quality: u8,
    /// Frame rate written in the `sequence` file.
    pub fps: u32,
}

impl Default for SynthConfig {
    /// A 320×240, 120-frame sequence with a 64×40 target on a slow sinusoidal path, no rotation, no
    /// scale change, no blur, noise sigma 2, JPEG quality 90.
    fn default() -> Self {
        Self {
            name: "synth".into(),
            width: 320,
            height: 240,
            frames: 120,
            target_w: 64.0,
            target_h: 40.0,
            seed: 1,
            amplitude_x: 40.0,
            amplitude_y: 25.0,
            period_x: 120.0,
            period_y: 90.0,
            phase_y: 0.0,
            velocity_x: 0.0,
            velocity_y: 0.0,
            initial_angle_deg: 0.0,
            rotation_deg_per_frame: 0.0,
            scale_amplitude: 0.0,
            scale_period: 120.0,
            occlusion: None,
            blur_sigma: 0.0,
            noise_sigma: 2.0,
            grey: false,
            supersample: 3,
            format: FrameFormat::Jpg,
            jpeg_quality: 90,
            fps: 30,
        }
    }
}

/// Why a configuration was refused by [`SynthConfig::validate`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SynthError {
    #[error("invalid synthetic sequence setting {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
}

impl SynthConfig {
    /// Target rotating 2°/frame on a moderate sinusoidal path (max speed ≈ 2 px/frame), 120 frames.
    pub fn rotating() -> Self {
        Self {
            name: "rotating".into(),
            rotation_deg_per_frame: 2.0,
            ..Self::default()
        }
    }

    /// Target scale going 1.0 → 1.3 → 1.0 → 0.7 → 1.0 over the 120 frames, small translation.
    pub fn scaling() -> Self {
        Self {
            name: "scaling".into(),
            amplitude_x: 20.0,
            amplitude_y: 12.0,
            scale_amplitude: 0.3,
            scale_period: 120.0,
            ..Self::default()
        }
    }

    /// Pure translation on a wide path (up to ≈ 7 px/frame), no rotation or scale change.
    pub fn translating() -> Self {
        Self {
            name: "translating".into(),
            amplitude_x: 100.0,
            amplitude_y: 60.0,
            period_x: 120.0,
            period_y: 80.0,
            ..Self::default()
        }
    }

    /// Translation with 1°/frame rotation and an occluder crossing the target in frames 40..80
    /// (it hides up to about 60 % of the target at the middle of the range).
    pub fn occluded() -> Self {
        Self {
            name: "occluded".into(),
            rotation_deg_per_frame: 1.0,
            occlusion: Some(Occlusion {
                start: 40,
                end: 80,
                width: 40.0,
                height: 60.0,
                offset_y: 0.0,
            }),
            ..Self::default()
        }
    }

    /// Everything at once: rotation 1.5°/frame, ±20 % scale, translation, an occluder, blur 0.7.
    pub fn combined() -> Self {
        Self {
            name: "combined".into(),
            amplitude_x: 60.0,
            amplitude_y: 35.0,
            rotation_deg_per_frame: 1.5,
            scale_amplitude: 0.2,
            occlusion: Some(Occlusion {
                start: 70,
                end: 100,
                width: 36.0,
                height: 60.0,
                offset_y: 5.0,
            }),
            blur_sigma: 0.7,
            ..Self::default()
        }
    }

    /// Names accepted by [`SynthConfig::by_name`].
    pub const KINDS: &'static [&'static str] =
        &["rotating", "scaling", "translating", "occluded", "combined"];

    /// The named constructor (`rotating`, `scaling`, `translating`, `occluded`, `combined`).
    pub fn by_name(kind: &str) -> Option<Self> {
        match kind {
            "rotating" => Some(Self::rotating()),
            "scaling" => Some(Self::scaling()),
            "translating" => Some(Self::translating()),
            "occluded" => Some(Self::occluded()),
            "combined" => Some(Self::combined()),
            _ => None,
        }
    }

    /// Changes the frame size and scales every spatial setting (target, path, occluder) by
    /// `min(width/self.width, height/self.height)`.
    pub fn resized(mut self, width: usize, height: usize) -> Self {
        let f = (width as f64 / self.width.max(1) as f64)
            .min(height as f64 / self.height.max(1) as f64);
        self.width = width;
        self.height = height;
        self.target_w *= f;
        self.target_h *= f;
        self.amplitude_x *= f;
        self.amplitude_y *= f;
        self.velocity_x *= f;
        self.velocity_y *= f;
        if let Some(o) = self.occlusion.as_mut() {
            o.width *= f;
            o.height *= f;
            o.offset_y *= f;
        }
        self
    }

    /// Changes the number of frames and stretches every period (and the occlusion range) with it,
    /// so the sequence shows the same motion, only slower or faster.
    pub fn stretched(mut self, frames: usize) -> Self {
        let f = frames as f64 / self.frames.max(1) as f64;
        self.frames = frames;
        self.period_x *= f;
        self.period_y *= f;
        self.scale_period *= f;
        self.rotation_deg_per_frame /= f.max(1e-9);
        self.velocity_x /= f.max(1e-9);
        self.velocity_y /= f.max(1e-9);
        if let Some(o) = self.occlusion.as_mut() {
            o.start = (o.start as f64 * f).round() as usize;
            o.end = (o.end as f64 * f).round() as usize;
        }
        self
    }

    /// Checks every field; [`generate`] clamps the same fields silently instead.
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |field: &'static str, reason: String| Err(SynthError::Invalid { field, reason });
        if !(8..=MAX_SIDE).contains(&self.width) {
            return bad("width", format!("{} is outside 8..={MAX_SIDE}", self.width));
        }
        if !(8..=MAX_SIDE).contains(&self.height) {
            return bad(
                "height",
                format!("{} is outside 8..={MAX_SIDE}", self.height),
            );
        }
        let max_target = 4.0 * self.width.max(self.height) as f64;
        for (field, v) in [("target_w", self.target_w), ("target_h", self.target_h)] {
            if !(v.is_finite() && (2.0..=max_target).contains(&v)) {
                return bad(field, format!("{v} is outside 2..={max_target}"));
            }
        }
        let finite = [
            ("amplitude_x", self.amplitude_x),
            ("amplitude_y", self.amplitude_y),
            ("phase_y", self.phase_y),
            ("velocity_x", self.velocity_x),
            ("velocity_y", self.velocity_y),
            ("initial_angle_deg", self.initial_angle_deg),
            ("rotation_deg_per_frame", self.rotation_deg_per_frame),
        ];
        for (field, v) in finite {
            if !v.is_finite() {
                return bad(field, format!("{v} is not finite"));
            }
        }
        if !(self.scale_amplitude.is_finite() && (0.0..0.95).contains(&self.scale_amplitude.abs()))
        {
            return bad(
                "scale_amplitude",
                format!("{} is outside -0.95..0.95", self.scale_amplitude),
            );
        }
        if !(self.blur_sigma.is_finite() && (0.0..=20.0).contains(&self.blur_sigma)) {
            return bad(
                "blur_sigma",
                format!("{} is outside 0..=20", self.blur_sigma),
            );
        }
        if !(self.noise_sigma.is_finite() && (0.0..=255.0).contains(&self.noise_sigma)) {
            return bad(
                "noise_sigma",
                format!("{} is outside 0..=255", self.noise_sigma),
            );
        }
        if !(1..=8).contains(&self.supersample) {
            return bad(
                "supersample",
                format!("{} is outside 1..=8", self.supersample),
            );
        }
        if !(1..=100).contains(&self.jpeg_quality) {
            return bad(
                "jpeg_quality",
                format!("{} is outside 1..=100", self.jpeg_quality),
            );
        }
        if let Some(o) = &self.occlusion {
            if o.end < o.start {
                return bad(
                    "occlusion",
                    format!("end {} is before start {}", o.end, o.start),
                );
            }
            let ok = |v: f64| v.is_finite() && (1.0..=4.0 * MAX_SIDE as f64).contains(&v);
            if !ok(o.width) || !ok(o.height) || !o.offset_y.is_finite() {
                return bad(
                    "occlusion",
                    format!(
                        "size {}×{} / offset {} is invalid",
                        o.width, o.height, o.offset_y
                    ),
                );
            }
        }
        Ok(())
    }

    /// A copy with every field forced into the range [`SynthConfig::validate`] accepts.
    fn sanitised(&self) -> Self {
        let mut c = self.clone();
        let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
        c.width = c.width.clamp(8, MAX_SIDE);
        c.height = c.height.clamp(8, MAX_SIDE);
        let max_target = 4.0 * c.width.max(c.height) as f64;
        c.target_w = fin(c.target_w).clamp(2.0, max_target);
        c.target_h = fin(c.target_h).clamp(2.0, max_target);
        c.amplitude_x = fin(c.amplitude_x);
        c.amplitude_y = fin(c.amplitude_y);
        c.phase_y = fin(c.phase_y);
        c.velocity_x = fin(c.velocity_x);
        c.velocity_y = fin(c.velocity_y);
        c.initial_angle_deg = fin(c.initial_angle_deg);
        c.rotation_deg_per_frame = fin(c.rotation_deg_per_frame);
        c.scale_amplitude = fin(c.scale_amplitude).clamp(-0.94, 0.94);
        c.blur_sigma = fin(c.blur_sigma).clamp(0.0, 20.0);
        c.noise_sigma = fin(c.noise_sigma).clamp(0.0, 255.0);
        c.supersample = c.supersample.clamp(1, 8);
        c.jpeg_quality = c.jpeg_quality.clamp(1, 100);
        if let Some(o) = c.occlusion.as_mut() {
            o.end = o.end.max(o.start);
            o.width = fin(o.width).clamp(1.0, 4.0 * MAX_SIDE as f64);
            o.height = fin(o.height).clamp(1.0, 4.0 * MAX_SIDE as f64);
            o.offset_y = fin(o.offset_y);
        }
        c
    }
}

/// A generated sequence: its (sanitised) configuration, background and textures.
#[derive(Debug, Clone)]
pub struct SynthSequence {
    cfg: SynthConfig,
    /// RGB background, `(3, H, W)`.
    background: Planar,
    /// RGB target texture, `(3, th, tw)`, [`TEXELS_PER_PIXEL`] texels per target pixel.
    texture: Planar,
    /// RGB occluder texture, one texel per pixel (empty without occlusion).
    occluder: Planar,
}

/// Creates the sequence described by `cfg` (out-of-range fields are clamped, see
/// [`SynthConfig::validate`]). Renders the background and textures only; frames come from
/// [`SynthSequence::frame`].
pub fn generate(cfg: &SynthConfig) -> SynthSequence {
    let cfg = cfg.sanitised();
    let rng = SplitMix64::new(cfg.seed);
    let background = background_texture(cfg.width, cfg.height, &mut rng.fork(1));
    let texture = target_texture(cfg.target_w, cfg.target_h, &mut rng.fork(2));
    let occluder = match &cfg.occlusion {
        Some(o) => occluder_texture(o.width, o.height, &mut rng.fork(3)),
        None => Planar::zeros((3, 0, 0)),
    };
    SynthSequence {
        cfg,
        background,
        texture,
        occluder,
    }
}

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

    /// Writes the sequence in VOT layout into `dir` (created if missing):
    /// `color/00000001.<ext>` …, `groundtruth.txt` (one `x1,y1,…,x4,y4` polygon per frame, `%.4f`),
    /// `sequence` (channels, fps, format, name, width, height, length) and, with an occluder,
    /// `occlusion.tag` (`1` on frames where more than 10 % of the target is hidden, else `0`).
    pub fn write_vot(&self, dir: &Path) -> std::io::Result<()> {
        use rayon::prelude::*;
        let ext = self.cfg.format.extension();
        let colour = dir.join("color");
        std::fs::create_dir_all(&colour)?;
        (0..self.len())
            .into_par_iter()
            .try_for_each(|t| self.write_frame(&colour.join(format!("{:08}.{ext}", t + 1)), t))?;
        let mut gt = String::with_capacity(self.len() * 80);
        for t in 0..self.len() {
            let line: Vec<String> = self
                .truth(t)
                .corners()
                .iter()
                .flat_map(|p| [format!("{:.4}", p.x), format!("{:.4}", p.y)])
                .collect();
            gt.push_str(&line.join(","));
            gt.push('\n');
        }
        std::fs::write(dir.join("groundtruth.txt"), gt)?;
        let meta = format!(
            "channels.color=color/%08d.{ext}\nfps={}\nformat=default\nname={}\nwidth={}\nheight={}\nlength={}\n",
            self.cfg.fps,
            self.cfg.name,
            self.cfg.width,
            self.cfg.height,
            self.len()
        );
        std::fs::write(dir.join("sequence"), meta)?;
        if self.cfg.occlusion.is_some() {
            let tags: String = (0..self.len())
                .map(|t| {
                    if self.occluded_fraction(t) > 0.1 {
                        "1\n"
                    } else {
                        "0\n"
                    }
                })
                .collect();
            std::fs::write(dir.join("occlusion.tag"), tags)?;
        }
        Ok(())
    }

    /// Encodes frame `t` to `path` in the configured format.
    fn write_frame(&self, path: &Path, t: usize) -> std::io::Result<()> {
        use image::ImageEncoder;
        let f = self.frame(t);
        let (ch, h, w) = f.dim();
        let mut buf = vec![0u8; ch * h * w];
        for i in 0..h {
            for j in 0..w {
                for k in 0..ch {
                    buf[(i * w + j) * ch + k] = f[[k, i, j]] as u8;
                }
            }
        }
        let colour = if ch == 1 {
            image::ExtendedColorType::L8
        } else {
            image::ExtendedColorType::Rgb8
        };
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        let res = match self.cfg.format {
            FrameFormat::Jpg => {
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, self.cfg.jpeg_quality)
                    .write_image(&buf, w as u32, h as u32, colour)
            }
            FrameFormat::Png => image::codecs::png::PngEncoder::new(&mut out)
                .write_image(&buf, w as u32, h as u32, colour),
        };
        res.map_err(std::io::Error::other)?;
        out.flush()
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

/// Length of the overlap of `[a0, a1]` and `[b0, b1]`, clamped to `[0, 1]`.
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).clamp(0.0, 1.0)
}

/// Pixel index range `(j0, j1, i0, i1)` (inclusive) touching a continuous box, clipped to the
/// frame; `None` when the box misses the frame.
fn pixel_range(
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
fn bilinear3(tex: &Planar, w: usize, h: usize, x: f64, y: f64) -> [f32; 3] {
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

/// The target texture: a random base colour, 18 colour blobs, four sharp stripes, an off-centre
/// disc in the top-left quadrant and fine texel noise. Never symmetric under rotation.
fn target_texture(target_w: f64, target_h: f64, rng: &mut SplitMix64) -> Planar {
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
fn background_texture(w: usize, h: usize, rng: &mut SplitMix64) -> Planar {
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
fn occluder_texture(width: f64, height: f64, rng: &mut SplitMix64) -> Planar {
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

/// Separable Gaussian blur of every channel in place, replicated borders, radius `ceil(3σ)`.
fn gaussian_blur(img: &mut Planar, sigma: f64) {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / sum).collect();
    let (ch, h, w) = img.dim();
    let mut line = vec![0f32; w.max(h)];
    for k in 0..ch {
        for i in 0..h {
            for (j, l) in line.iter_mut().enumerate().take(w) {
                let mut acc = 0.0;
                for (t, kv) in kernel.iter().enumerate() {
                    let jj = (j as isize + t as isize - r).clamp(0, w as isize - 1) as usize;
                    acc += kv * img[[k, i, jj]];
                }
                *l = acc;
            }
            for j in 0..w {
                img[[k, i, j]] = line[j];
            }
        }
        for j in 0..w {
            for (i, l) in line.iter_mut().enumerate().take(h) {
                let mut acc = 0.0;
                for (t, kv) in kernel.iter().enumerate() {
                    let ii = (i as isize + t as isize - r).clamp(0, h as isize - 1) as usize;
                    acc += kv * img[[k, ii, j]];
                }
                *l = acc;
            }
            for i in 0..h {
                img[[k, i, j]] = line[i];
            }
        }
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small, fast, deterministic generator.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// An independent stream derived from this generator's seed and `stream`.
    fn fork(&self, stream: u64) -> Self {
        let mut g = Self(self.0 ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03));
        g.next_u64();
        g
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    fn colour(&mut self, lo: f64, hi: f64) -> [f64; 3] {
        [self.range(lo, hi), self.range(lo, hi), self.range(lo, hi)]
    }

    /// Standard normal sample (Box–Muller).
    fn gaussian(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}
