//! The tracking core: the [`Tracker`] trait, its estimate type, parameters and presets, the two
//! bases ([`cf`] CFNet-style, [`siamese`] SiamFC-style) and the D, S, R [`consistency`] pieces.

pub mod cf;
pub mod colour_model;
pub mod consistency;
pub mod nano;
pub mod ncc;
pub mod params;
pub mod redetect;
pub mod sampling;
pub mod siamese;

pub use params::{ParamError, Params};

use crate::features::FeatureExtractor;
use crate::geometry::RotatedRect;
use crate::imaging::Planar;

/// What a tracker reports for a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The target as a rotated rectangle. Presets without rotation estimation keep the angle the
    /// tracker was initialised with (0 for an axis-aligned initial box): on VOT polygons that are
    /// already rotated this overlaps better than an angle-0 box of the same size.
    pub region: RotatedRect,
    /// Confidence of this estimate, higher is better (the TraX `confidence` property).
    pub confidence: f64,
    /// True while the tracker considers the target lost (model frozen, wider search).
    pub lost: bool,
}

/// Why a tracker could not initialise or update.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    #[error("cannot track this region: {0}")]
    BadRegion(String),
    #[error("cannot use this frame: {0}")]
    BadFrame(String),
    #[error("{0}")]
    Unavailable(String),
}

/// A single-object tracker. One instance follows one target.
pub trait Tracker: Send {
    /// Starts tracking `target` in `frame`; returns the estimate for that frame.
    fn initialize(&mut self, frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError>;
    /// Follows the target into the next frame.
    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError>;
}

/// Builds the tracker that `params` describe with the given feature extractor.
pub fn build_with(
    params: &Params,
    extractor: Box<dyn FeatureExtractor>,
) -> Result<Box<dyn Tracker>, TrackError> {
    match params.base {
        params::Base::Cfnet => Ok(Box::new(cf::CfTracker::new(params, extractor))),
        params::Base::Siamfc => Ok(Box::new(siamese::SiamTracker::new(params, extractor))),
        params::Base::Nano => build_nano(params),
    }
}

/// The learned NanoTrack v2 tracker (`base = nano`).
fn build_nano(params: &Params) -> Result<Box<dyn Tracker>, TrackError> {
    crate::backbone::nano::build(&params.nano)
}

/// Builds the tracker that `params` describe, with the hand-crafted features they name.
pub fn build(params: &Params) -> Result<Box<dyn Tracker>, TrackError> {
    if params.base == params::Base::Nano {
        return build_nano(params);
    }
    let extractor = crate::features::HandCrafted::new(&params.features)
        .map_err(|e| TrackError::Unavailable(e.to_string()))?;
    build_with(params, Box::new(extractor))
}
