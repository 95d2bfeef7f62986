//! The tracking core: the [`Tracker`] trait, its estimate type, parameters and presets, the
//! tracker families ([`siamese`] SiamFC-style, [`cf`] CFNet-style, [`learned`] NanoTrack v2) and
//! the D, S, R [`consistency`] pieces they share.

pub mod cf;
pub mod colour_model;
pub mod consistency;
pub mod learned;
pub mod ncc;
pub mod params;
pub mod redetect;
pub mod sampling;
pub mod siamese;
pub mod turn_probe;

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

impl Estimate {
    /// The estimate of an initialisation frame: the given region, fully confident.
    pub fn initial(region: RotatedRect) -> Self {
        Self {
            region,
            confidence: 1.0,
            lost: false,
        }
    }
}

/// The state of an initialised tracker, or the error of an update before `initialize`.
fn initialised<S>(state: &mut Option<S>) -> Result<&mut S, TrackError> {
    state
        .as_mut()
        .ok_or_else(|| TrackError::Unavailable("not initialised".into()))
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

/// Builds the tracker that `params` describe with the given feature extractor (the learned
/// family has its own networks and ignores it).
pub fn build_with(
    params: &Params,
    extractor: Box<dyn FeatureExtractor>,
) -> Result<Box<dyn Tracker>, TrackError> {
    match params {
        Params::Cfnet(p) => Ok(Box::new(cf::CfTracker::new(p, extractor))),
        Params::Siamfc(p) => Ok(Box::new(siamese::SiamTracker::new(p, extractor))),
        Params::Nano(p) => learned::build(p),
    }
}

/// Builds the tracker that `params` describe, with the hand-crafted features they name.
pub fn build(params: &Params) -> Result<Box<dyn Tracker>, TrackError> {
    let features = match params {
        Params::Cfnet(p) => &p.features,
        Params::Siamfc(p) => &p.features,
        Params::Nano(p) => return learned::build(p),
    };
    let extractor = crate::features::HandCrafted::new(features)
        .map_err(|e| TrackError::Unavailable(e.to_string()))?;
    build_with(params, Box::new(extractor))
}
