//! Deterministic synthetic sequences: a textured target moving, rotating and scaling on a textured
//! background, with exact ground truth, rendered frame by frame on demand and written in VOT layout.
//!
//! The target is a seeded, non-symmetric texture (colour blobs, stripes and an off-centre disc)
//! mapped through the inverse rotation and scale with bilinear texture sampling and supersampled
//! edges. Its ground truth is a [`RotatedRect`](crate::geometry::RotatedRect) in pixel-index coordinates: the rendered target
//! covers the continuous area `|u| ≤ w/2, |v| ≤ h/2` around the centre (`w` pixels across), so its
//! VOT polygon ([`RotatedRect::corners`](crate::geometry::RotatedRect::corners)) passes through the centres of its outermost pixels.
//! Only the background and the textures are kept in memory; frame `i` is a pure function of the
//! configuration and `i`, so a 10 000-frame sequence costs no more to create than a 10-frame one.
//!
//! `config` holds the settings and the named kinds, `frames` the ground truth and the
//! rendering, `vot` the files; `textures`, `pixels` and `rng` are what they draw with. `roll` and
//! `rolled` turn a real sequence instead: camera roll of its frames and ground truth.

mod config;
mod frames;
mod pixels;
mod rng;
pub mod roll;
mod rolled;
mod textures;
mod vot;

pub use config::{
    Distractor, FrameFormat, MAX_SIDE, Occlusion, PathShape, SynthConfig, SynthError,
};
pub use rolled::{RollError, RollJob, roll_dataset, roll_sequence};
pub use vot::NO_REGION;

use crate::imaging::Planar;
use rng::SplitMix64;
use textures::{background_texture, occluder_texture, target_texture};

/// Texels per target pixel in the stored target texture (at scale 1).
const TEXELS_PER_PIXEL: f64 = 2.0;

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
