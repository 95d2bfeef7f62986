//! The tracking core: the [`Tracker`] trait, its estimate type, parameters and presets.

pub mod cf;
pub mod consistency;
pub mod params;
pub mod sampling;
pub mod siamese;

pub use params::{ParamError, Params};

use crate::features::FeatureExtractor;
use crate::geometry::RotatedRect;
use crate::imaging::Planar;

/// What a tracker reports for a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The target as a rotated rectangle (angle 0 for presets without rotation estimation).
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
pub fn build_with(params: &Params, extractor: Box<dyn FeatureExtractor>) -> Box<dyn Tracker> {
    match params.base {
        params::Base::Cfnet => Box::new(cf::CfTracker::new(params, extractor)),
        params::Base::Siamfc => Box::new(siamese::SiamTracker::new(params, extractor)),
    }
}

/// Builds the tracker that `params` describe, with the hand-crafted features they name.
pub fn build(params: &Params) -> Result<Box<dyn Tracker>, TrackError> {
    let f = &params.features;
    let cfg = crate::features::FeatureConfig { fhog: f.fhog, grey: f.grey, colour: f.colour, cell: f.cell };
    let extractor = crate::features::HandCrafted::new(&cfg).map_err(|e| TrackError::Unavailable(e.to_string()))?;
    Ok(build_with(params, Box::new(extractor)))
}
