//! Parameters and presets of the SiamFC-style tracker (`siamfc*` and `default`).

use serde::{Deserialize, Serialize};

use crate::features::FeatureConfig;
use crate::tracking::colour_model::ColourParams;
use crate::tracking::consistency::{DisplacementParams, RotationParams};
use crate::tracking::params::{HandScaleParams, LostParams, WindowParams};

/// Exemplar cross-correlation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SiameseParams {
    /// Context added to each exemplar side, as a fraction of `(w + h)/2` (SiamFC: 1.0).
    pub context: f64,
    /// Weight of the cosine window mixed into the normalised response, 0..=1 (SiamFC: 0.176–0.2).
    pub window_influence: f64,
}

impl Default for SiameseParams {
    fn default() -> Self {
        Self {
            context: 0.5,
            window_influence: 0.2,
        }
    }
}

/// R of the SiamFC-style tracker: the shared bank and candidate step, plus how the angle scores
/// are weighed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SiamRotationParams {
    /// The bank, the angles evaluated per frame, the candidates and the damping.
    #[serde(flatten)]
    pub common: RotationParams,
    /// Multiplier of an angle map's score per bank step away from the current angle, 0..=1 (the
    /// rotation analogue of `scale.penalty`; 1 = none, as in the paper).
    pub penalty: f64,
    /// Sharpness of the angle scores' peak (its relative curvature over the neighbouring bank
    /// angles, `(2c − l − r) / c`) at which the angle update takes its full `damping` weight;
    /// flatter peaks (round or symmetric targets) move the angle proportionally less. 0 = always
    /// the full weight.
    pub sharpness: f64,
}

impl Default for SiamRotationParams {
    fn default() -> Self {
        Self {
            common: RotationParams::default(),
            penalty: 1.0,
            sharpness: 0.0,
        }
    }
}

/// Every parameter of the SiamFC-style tracker.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct SiamParams {
    /// Feature channels.
    pub features: FeatureConfig,
    /// Search window and feature grid.
    pub window: WindowParams,
    /// Exemplar correlation.
    pub siamese: SiameseParams,
    /// S: scale search, fusion and update.
    pub scale: HandScaleParams,
    /// D.
    pub displacement: DisplacementParams,
    /// R: the rotated exemplar bank.
    pub rotation: SiamRotationParams,
    /// Lost state.
    pub lost: LostParams,
    /// Staple-style colour histogram model merged into the exemplar response.
    pub colour: ColourParams,
}

/// A paper variant: the SiamFC base with D, S, R on or off.
fn variant(d: bool, s: bool, r: bool) -> SiamParams {
    let mut p = SiamParams::default();
    p.window.padding = 3.0;
    p.displacement.enabled = d;
    p.scale.consistency = s;
    let rot = &mut p.rotation;
    rot.common.enabled = r;
    // The paper's full-circle bank (the authors' code: ±60° every 10°).
    rot.common.range_deg = 180.0;
    rot.common.damping = 0.5;
    rot.sharpness = 0.2;
    p
}

/// `default`: `siamfc-dsr` with a tighter exemplar, a Staple-style colour model merged into the
/// response, a rotation penalty instead of the sharpness weighting, a 12° bank, a lost state
/// (below a cosine similarity of 0.12 the models freeze and a window twice as wide is searched),
/// the scales' features from one extraction, and the search centred half the last motion ahead.
pub fn default_preset() -> SiamParams {
    let mut p = variant(true, true, true);
    p.siamese.context = 0.25;
    p.colour.enabled = true;
    p.colour.bins = 16;
    p.colour.merge = 0.45;
    p.colour.learning_rate = 0.06;
    p.rotation.penalty = 0.9;
    p.rotation.sharpness = 0.0;
    p.rotation.common.step_deg = 12.0;
    p.lost.threshold = 0.12;
    p.scale.feature_pyramid = true;
    p.displacement.lead = 0.5;
    p
}

/// The SiamFC-style preset of that name, if it is one.
pub fn preset(name: &str) -> Option<SiamParams> {
    Some(match name {
        "default" => default_preset(),
        "siamfc" => variant(false, false, false),
        "siamfc-d" => variant(true, false, false),
        "siamfc-ds" => variant(true, true, false),
        "siamfc-dsr" => variant(true, true, true),
        _ => return None,
    })
}
