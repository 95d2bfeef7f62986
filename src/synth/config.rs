//! The settings of a synthetic sequence: [`SynthConfig`], its named kinds, resizing and
//! stretching, validation and the clamping that `generate` applies instead.

/// Largest frame side accepted by [`SynthConfig::validate`] (and enforced by [`generate`](super::generate)).
pub const MAX_SIDE: usize = 4096;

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

/// Shape of the periodic path along each axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PathShape {
    /// `sin(2πt/p + φ)`: smooth, slowing down at the turns.
    #[default]
    Sine,
    /// The triangle wave with the same peaks and zeros: constant speed, sharp turns.
    Triangle,
}

/// A look-alike of the target (same texture and size at scale 1) moving on a straight line,
/// drawn below the target. Not in the ground truth.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Distractor {
    /// First frame (0-based) in which it is drawn, and the frame after the last (`start..end`).
    pub start: usize,
    pub end: usize,
    /// Its centre at frame `start`, relative to the frame centre, pixels.
    pub offset_x: f64,
    pub offset_y: f64,
    /// Its velocity, pixels per frame.
    pub velocity_x: f64,
    pub velocity_y: f64,
    /// Its fixed angle, degrees (positive: +x towards +y).
    pub angle_deg: f64,
}

/// Everything that defines a synthetic sequence. Frame `t` (0-based) has the target at
/// `centre(t) = (W/2 + ax·sin(2πt/px) + vx·t, H/2 + ay·sin(2πt/py + φ) + vy·t)` (pixel-index
/// coordinates; `sin` becomes a triangle wave with [`PathShape::Triangle`], and a seeded jitter of
/// up to `jitter_px` per axis is added to every frame), angle `initial_angle_deg + rotation_deg_per_frame·t` and scale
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
    /// Shape of the periodic path (default: sine).
    pub path_shape: PathShape,
    /// Seeded per-frame offset of the centre, uniform in `±jitter_px` per axis (0: none).
    pub jitter_px: f64,
    /// Target angle at frame 0 and its change per frame, degrees (positive: +x towards +y).
    pub initial_angle_deg: f64,
    pub rotation_deg_per_frame: f64,
    /// Relative scale amplitude (0.3: the size goes 1 → 1.3 → 1 → 0.7 → 1 over one period).
    pub scale_amplitude: f64,
    /// Period of the scale oscillation, frames.
    pub scale_period: f64,
    /// Optional occluder crossing the target.
    pub occlusion: Option<Occlusion>,
    /// Look-alikes of the target drawn below it (default: none).
    pub distractors: Vec<Distractor>,
    /// Gaussian blur of the whole frame, sigma in pixels (0: none).
    pub blur_sigma: f64,
    /// Additive Gaussian noise, sigma in grey levels (0: none).
    pub noise_sigma: f64,
    /// Render 1-channel grey frames instead of RGB.
    pub grey: bool,
    /// Supersampling factor per axis for anti-aliased target and occluder edges (1..=8).
    pub supersample: usize,
    /// File format written by [`SynthSequence::write_vot`](super::SynthSequence::write_vot).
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
            path_shape: PathShape::Sine,
            jitter_px: 0.0,
            initial_angle_deg: 0.0,
            rotation_deg_per_frame: 0.0,
            scale_amplitude: 0.0,
            scale_period: 120.0,
            occlusion: None,
            distractors: Vec::new(),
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

    /// A 20×16 target on a 640×360, 10 fps frame, zigzagging at about 19 px/frame (triangle-wave
    /// path, sharp turns) with up to ±3 px of seeded jitter per axis and 0.3°/frame rotation, 150
    /// frames: drone footage of a small, fast object.
    pub fn small_fast() -> Self {
        Self {
            name: "small-fast".into(),
            width: 640,
            height: 360,
            frames: 150,
            target_w: 20.0,
            target_h: 16.0,
            amplitude_x: 250.0,
            amplitude_y: 130.0,
            period_x: 64.0,
            period_y: 52.0,
            path_shape: PathShape::Triangle,
            jitter_px: 3.0,
            rotation_deg_per_frame: 0.3,
            fps: 10,
            ..Self::default()
        }
    }

    /// A slow target crossed by two copies of itself (same texture and size, drawn below it): one
    /// from the left in frames 10..115 at the target's height, one from the top in frames
    /// 60..150 turned by 20°; 150 frames.
    pub fn distractors() -> Self {
        Self {
            name: "distractors".into(),
            frames: 150,
            amplitude_x: 30.0,
            amplitude_y: 20.0,
            period_x: 150.0,
            period_y: 150.0,
            distractors: vec![
                Distractor {
                    start: 10,
                    end: 115,
                    offset_x: -220.0,
                    offset_y: 8.0,
                    velocity_x: 4.0,
                    velocity_y: 0.0,
                    angle_deg: 0.0,
                },
                Distractor {
                    start: 60,
                    end: 150,
                    offset_x: -30.0,
                    offset_y: -190.0,
                    velocity_x: 0.0,
                    velocity_y: 3.5,
                    angle_deg: 20.0,
                },
            ],
            ..Self::default()
        }
    }

    /// A 48×32 target swinging 240 px to the right of the centre on a 320-px-wide frame: fully
    /// outside (ground truth not annotated) in frames 34..=86, back in view for the rest of the
    /// 140 frames.
    pub fn out_of_view() -> Self {
        Self {
            name: "out-of-view".into(),
            frames: 140,
            target_w: 48.0,
            target_h: 32.0,
            amplitude_x: 240.0,
            amplitude_y: 30.0,
            period_x: 240.0,
            period_y: 100.0,
            ..Self::default()
        }
    }

    /// Translation with an occluder 160×80 (wider and taller than the target) crossing it in
    /// frames 40..110: the target is fully hidden for about 28 frames in the middle; 150 frames.
    pub fn full_occlusion() -> Self {
        Self {
            name: "full-occlusion".into(),
            frames: 150,
            occlusion: Some(Occlusion {
                start: 40,
                end: 110,
                width: 160.0,
                height: 80.0,
                offset_y: 0.0,
            }),
            ..Self::default()
        }
    }

    /// Names accepted by [`SynthConfig::by_name`].
    pub const KINDS: &'static [&'static str] = &[
        "rotating",
        "scaling",
        "translating",
        "occluded",
        "combined",
        "small-fast",
        "distractors",
        "out-of-view",
        "full-occlusion",
    ];

    /// The named constructor of each of [`SynthConfig::KINDS`].
    pub fn by_name(kind: &str) -> Option<Self> {
        match kind {
            "rotating" => Some(Self::rotating()),
            "scaling" => Some(Self::scaling()),
            "translating" => Some(Self::translating()),
            "occluded" => Some(Self::occluded()),
            "combined" => Some(Self::combined()),
            "small-fast" => Some(Self::small_fast()),
            "distractors" => Some(Self::distractors()),
            "out-of-view" => Some(Self::out_of_view()),
            "full-occlusion" => Some(Self::full_occlusion()),
            _ => None,
        }
    }

    /// Changes the frame size and scales every spatial setting (target, path, jitter, occluder,
    /// distractors) by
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
        self.jitter_px *= f;
        if let Some(o) = self.occlusion.as_mut() {
            o.width *= f;
            o.height *= f;
            o.offset_y *= f;
        }
        for d in &mut self.distractors {
            d.offset_x *= f;
            d.offset_y *= f;
            d.velocity_x *= f;
            d.velocity_y *= f;
        }
        self
    }

    /// Changes the number of frames and stretches every period (and the occlusion and distractor
    /// ranges) with it,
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
        for d in &mut self.distractors {
            d.start = (d.start as f64 * f).round() as usize;
            d.end = (d.end as f64 * f).round() as usize;
            d.velocity_x /= f.max(1e-9);
            d.velocity_y /= f.max(1e-9);
        }
        self
    }

    /// Checks every field; [`generate`](super::generate) clamps the same fields silently instead.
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
        if !(self.jitter_px.is_finite() && (0.0..=MAX_SIDE as f64).contains(&self.jitter_px)) {
            return bad(
                "jitter_px",
                format!("{} is outside 0..={MAX_SIDE}", self.jitter_px),
            );
        }
        for d in &self.distractors {
            let fields = [
                d.offset_x,
                d.offset_y,
                d.velocity_x,
                d.velocity_y,
                d.angle_deg,
            ];
            if d.end < d.start || !fields.iter().all(|v| v.is_finite()) {
                return bad("distractors", format!("{d:?} is invalid"));
            }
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
    pub(super) fn sanitised(&self) -> Self {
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
        c.jitter_px = fin(c.jitter_px).clamp(0.0, MAX_SIDE as f64);
        for d in &mut c.distractors {
            d.end = d.end.max(d.start);
            d.offset_x = fin(d.offset_x);
            d.offset_y = fin(d.offset_y);
            d.velocity_x = fin(d.velocity_x);
            d.velocity_y = fin(d.velocity_y);
            d.angle_deg = fin(d.angle_deg);
        }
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
