//! Parameters and presets of the CFNet-style tracker (`cfnet*`).

use serde::{Deserialize, Serialize};

use crate::features::FeatureConfig;
use crate::tracking::consistency::DisplacementParams;
use crate::tracking::params::{HandScaleParams, LostParams, WindowParams};

/// Correlation filter learnt by ridge regression.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterParams {
    /// Ridge regulariser λ.
    pub lambda: f64,
    /// Label σ as a fraction of √(w·h) (in cells).
    pub sigma: f64,
    /// Rolling-average learning rate η, 0..=1: `model = (1−η)·model + η·new`.
    pub learning_rate: f64,
    /// Train on the winning search window's features moved onto the new centre (whole cells
    /// circularly, the sub-cell rest in the Fourier domain; re-sampled when the shift is more than
    /// an eighth of the grid) instead of sampling and extracting the window again.
    pub reuse_search: bool,
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            lambda: 1e-3,
            sigma: 0.1,
            learning_rate: 0.015,
            reuse_search: true,
        }
    }
}

/// R of the CFNet-style tracker: the current sampling turned by `[−step, 0, +step]` each frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CfRotationParams {
    /// Estimate the angle. Without R the initial angle is kept for the whole sequence.
    pub enabled: bool,
    /// The turn tried either way each frame, degrees.
    pub step_deg: f64,
    /// Try the rotations at the current scale only, then the scales at the winning rotation
    /// (5 samples a frame instead of 9; the paper evaluates every pair).
    pub scales_at_best_only: bool,
    /// With `scale.feature_pyramid`: the turned windows' features are derived from the unturned
    /// window's (cells read at the turned positions, orientation bins moved by the angle) instead
    /// of sampled and extracted, so a frame extracts one search window.
    pub feature_turn: bool,
}

impl Default for CfRotationParams {
    fn default() -> Self {
        Self {
            enabled: true,
            step_deg: 8.0,
            scales_at_best_only: false,
            feature_turn: false,
        }
    }
}

/// Every parameter of the CFNet-style tracker.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CfParams {
    /// Feature channels.
    pub features: FeatureConfig,
    /// Search window and feature grid.
    pub window: WindowParams,
    /// The correlation filter.
    pub filter: FilterParams,
    /// S: scale search, fusion and update.
    pub scale: HandScaleParams,
    /// D.
    pub displacement: DisplacementParams,
    /// R: turned samplings.
    pub rotation: CfRotationParams,
    /// Lost state.
    pub lost: LostParams,
}

/// The CFNet-style preset of that name, if it is one: the base with D, S, R on or off.
pub fn preset(name: &str) -> Option<CfParams> {
    let (d, s, r) = match name {
        "cfnet" => (false, false, false),
        "cfnet-d" => (true, false, false),
        "cfnet-ds" => (true, true, false),
        "cfnet-dsr" => (true, true, true),
        _ => return None,
    };
    let mut p = CfParams::default();
    p.displacement.enabled = d;
    p.scale.consistency = s;
    p.rotation.enabled = r;
    Some(p)
}
