//! Tracker parameters: one serde structure with documented defaults, named presets, and
//! `key=value` overrides by dotted path (from the command line and from TraX properties).

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// A parameter that could not be set, or a preset that does not exist.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamError {
    #[error("unknown preset '{name}'; valid presets: {}", valid.join(", "))]
    UnknownPreset { name: String, valid: Vec<String> },
    #[error("unknown parameter '{key}'; valid parameters: {}", valid.join(", "))]
    UnknownKey { key: String, valid: Vec<String> },
    #[error("bad value '{value}' for parameter '{key}': {reason}")]
    BadValue {
        key: String,
        value: String,
        reason: String,
    },
}

/// Which base tracker runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Base {
    /// Fixed exemplar, cross-correlation, scale pyramid.
    Siamfc,
    /// Correlation filter with rolling-average update.
    #[default]
    Cfnet,
    /// The learned NanoTrack v2 Siamese networks (`nano` section; needs the network files).
    Nano,
}

/// The sampled search window and its feature grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowParams {
    /// Search window size over target size: each side is `side + (padding − 1)·(w + h)/2`.
    pub padding: f64,
    /// Feature cells along the side of a square window of the same area (sets the per-frame cost).
    pub cells: usize,
    /// Upper bound on the feature grid along either axis (FFT size).
    pub max_cells: usize,
}

impl Default for WindowParams {
    fn default() -> Self {
        Self {
            padding: 2.5,
            cells: 36,
            max_cells: 64,
        }
    }
}

/// Correlation filter learnt by ridge regression (CFNet base).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterParams {
    /// Ridge regulariser λ.
    pub lambda: f64,
    /// Label σ as a fraction of √(w·h) (in cells).
    pub sigma: f64,
    /// Rolling-average learning rate η: `model = (1−η)·model + η·new`.
    pub learning_rate: f64,
    /// Train on the winning search window's features instead of sampling and extracting the
    /// window again: they are moved onto the new centre by whole cells (circularly), windowed,
    /// transformed, and moved by the sub-cell rest in the Fourier domain (re-samples when the
    /// shift is more than an eighth of the grid). On by default: it saves one of a frame's ten
    /// extractions (`cfnet-dsr` tracker time, medians of three interleaved rounds: 1 thread
    /// 7.29 → 6.49 ms, 2 threads 4.12 → 3.79 ms) at the same accuracy (`rotrack bench DATA --presets cfnet-dsr --mode
    /// both --set window.cells=C`, C = 33…39, mean AUC / failures 0.609 / 23.3 resampled, 0.608 /
    /// 23.8 reused; rotated 7 mean IoU 0.651 / 0.655). An earlier form that shifted the
    /// windowed spectra (keeping the old centre's cosine window) lost AUC: 0.406 vs 0.468 on 9
    /// sequences.
    #[serde(default = "yes")]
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

/// Exemplar cross-correlation (SiamFC base).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiameseParams {
    /// Context added to each exemplar side, as a fraction of `(w + h)/2` (SiamFC: 1.0).
    pub context: f64,
    /// Weight of the cosine window mixed into the normalised response (SiamFC: 0.2 … 0.176).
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

/// Scale search and scale consistency (S).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScaleParams {
    /// Number of scales searched each frame (odd; 1 disables scale estimation).
    pub count: usize,
    /// Ratio between neighbouring scales.
    pub step: f64,
    /// Multiplier of the peaks of the non-central scales.
    pub penalty: f64,
    /// Damping of the scale update: `s = (1−lr)·s + lr·s·winner`.
    pub learning_rate: f64,
    /// S: position from the Gaussian-weighted average of all scale maps (else the winner's map).
    pub consistency: bool,
    /// σ of the scale fusion, in scale-index units.
    pub sigma: f64,
    /// Smallest allowed size relative to the initial one.
    pub min: f64,
    /// Largest allowed size relative to the initial one.
    pub max: f64,
    /// The other scales' features are resampled from the central scale's (CFNet: at each
    /// rotation, their responses brought to the central window's feature energy) instead of
    /// sampled and extracted from the frame (an fDSST-style feature pyramid).
    #[serde(default)]
    pub feature_pyramid: bool,
}

impl Default for ScaleParams {
    fn default() -> Self {
        Self {
            count: 3,
            step: 1.0375,
            penalty: 0.9745,
            learning_rate: 0.59,
            consistency: true,
            sigma: 0.4,
            min: 0.2,
            max: 5.0,
            feature_pyramid: false,
        }
    }
}

/// Displacement consistency (D).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisplacementStage {
    /// Apply D to the measured centre.
    pub enabled: bool,
    /// Weight of the previous motion direction (paper 0.01, authors' code 0.105).
    pub w_angle: f64,
    /// Weight of the previous motion length (paper 0.01, authors' code 0.202).
    pub w_dist: f64,
}

impl Default for DisplacementStage {
    fn default() -> Self {
        Self {
            enabled: true,
            w_angle: 0.105,
            w_dist: 0.202,
        }
    }
}

/// Rotation estimation (R).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationParams {
    /// Estimate the angle. Without R the initial angle is kept for the whole sequence.
    pub enabled: bool,
    /// CFNet: rotations `[−step, 0, +step]` tried each frame; SiamFC: spacing of the exemplar bank (degrees).
    pub step_deg: f64,
    /// SiamFC: the bank covers `−range … +range` around the initial angle (degrees, 180 = full circle).
    pub range_deg: f64,
    /// SiamFC: bank angles nearest the current angle evaluated each frame.
    pub nearest: usize,
    /// SiamFC: best angle maps around which candidates are fused.
    pub top: usize,
    /// SiamFC: σ of the angle-map fusion, in bank steps.
    pub sigma: f64,
    /// Weight of the new angle: `angle = w·winner + (1−w)·previous`.
    pub damping: f64,
    /// SiamFC: multiplier of an angle map's score per bank step away from the current angle (the
    /// rotation analogue of `scale.penalty`; 1 = none, as in the paper).
    #[serde(default = "one")]
    pub penalty: f64,
    /// SiamFC: sharpness of the angle scores' peak at which the angle update takes its full
    /// `damping` weight; flatter peaks (a round or symmetric target, whose turned exemplars score
    /// alike) move the angle proportionally less. The sharpness is the peak's relative curvature
    /// over the neighbouring bank angles, `(2c − l − r) / c`. 0 = always the full weight.
    #[serde(default)]
    pub sharpness: f64,
    /// CFNet: try the rotations at the current scale only, then the scales at the winning rotation
    /// (5 samples a frame instead of 9; the paper evaluates every pair).
    #[serde(default)]
    pub scales_at_best_only: bool,
    /// CFNet with `scale.feature_pyramid`: the turned windows' features are derived from the
    /// unturned window's (cells read at the turned positions, orientation bins moved by the
    /// angle) instead of sampled and extracted, so a frame extracts one search window.
    #[serde(default)]
    pub feature_turn: bool,
}

impl Default for RotationParams {
    fn default() -> Self {
        Self {
            enabled: true,
            step_deg: 8.0,
            range_deg: 60.0,
            nearest: 5,
            top: 3,
            sigma: 1.27,
            damping: 0.3,
            penalty: 1.0,
            sharpness: 0.0,
            scales_at_best_only: false,
            feature_turn: false,
        }
    }
}

fn yes() -> bool {
    true
}

fn one() -> f64 {
    1.0
}

/// Lost-target detection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LostParams {
    /// Below this confidence the target counts as lost and the model is frozen (CFNet: the peak of
    /// the response, which the filter is trained to make 1 at the target; SiamFC: the cosine
    /// similarity with the exemplar; 0 = never lost). The paper presets leave it off. For CFNet it
    /// cost accuracy on the 20 dev sequences (`rotrack bench DATA --presets cfnet-dsr,cfnet-ds
    /// --mode both --set lost.threshold=T [--set lost.search=1]`, AUC / failures): off 0.610 / 24
    /// and 0.604 / 23; T = 0.1 0.597 / 25 and 0.589 / 23; T = 0.2 0.596 / 33 and 0.600 / 36
    /// (frozen only, no wide search: 0.597 / 25 and 0.587 / 30); T = 0.25 0.587 / 41 and
    /// 0.598 / 42. A correlation filter that stops adapting on low-peak frames drifts.
    pub threshold: f64,
    /// While lost, the template (SiamFC: the exemplar of the current angle; CFNet: the frozen
    /// filter) also searches a window this many times wider per side (same cells, at most twice
    /// `window.max_cells`; 1 = no wider search).
    #[serde(default = "two")]
    pub search: f64,
    /// The wide search moves the estimate when its peak beats the estimate's own value in the wide
    /// map by more than this (SiamFC: in normalised correlation; CFNet: as a fraction of the
    /// estimate's response).
    #[serde(default = "margin")]
    pub margin: f64,
}

impl Default for LostParams {
    fn default() -> Self {
        Self {
            threshold: 0.0,
            search: two(),
            margin: margin(),
        }
    }
}

fn two() -> f64 {
    2.0
}

fn margin() -> f64 {
    0.3
}

/// All tracker parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Base tracker.
    pub base: Base,
    /// Feature channels.
    #[serde(default)]
    pub features: crate::features::FeatureConfig,
    /// Search window and feature grid.
    #[serde(default)]
    pub window: WindowParams,
    /// Correlation filter (CFNet base).
    #[serde(default)]
    pub filter: FilterParams,
    /// Exemplar correlation (SiamFC base).
    #[serde(default)]
    pub siamese: SiameseParams,
    /// Scale search and S.
    #[serde(default)]
    pub scale: ScaleParams,
    /// D.
    #[serde(default)]
    pub displacement: DisplacementStage,
    /// R.
    #[serde(default)]
    pub rotation: RotationParams,
    /// Lost state.
    #[serde(default)]
    pub lost: LostParams,
    /// The learned tracker (`base = nano`); the sections above do not apply to it.
    #[serde(default)]
    pub nano: super::nano::NanoParams,
    /// Staple-style colour histogram model merged into the template response (off by default).
    #[serde(default)]
    pub colour: super::colour_model::ColourParams,
}

/// Names of the built-in hand-crafted presets (they run in every build).
pub const PRESETS: &[&str] = &[
    "default",
    "siamfc",
    "siamfc-d",
    "siamfc-ds",
    "siamfc-dsr",
    "cfnet",
    "cfnet-d",
    "cfnet-ds",
    "cfnet-dsr",
];

/// Names of the learned presets (`base = nano`): they need the NanoTrack v2 network files.
pub const LEARNED_PRESETS: &[&str] = &[
    "nano", "nano-t", "nano-d", "nano-ds", "nano-r", "nano-dr", "nano-dsr",
];

/// A paper variant: base plus which of D, S, R are on.
fn variant(base: Base, d: bool, s: bool, r: bool) -> Params {
    let mut p = Params {
        base,
        ..Params::default()
    };
    p.displacement.enabled = d;
    p.scale.consistency = s;
    p.rotation.enabled = r;
    match base {
        Base::Siamfc => {
            p.window.padding = 3.0;
            // The full circle (the paper's bank); the authors' code uses ±60° every 10°.
            p.rotation.step_deg = 10.0;
            p.rotation.range_deg = 180.0;
            // The code's 0.3 lags 2·0.7/0.3 ≈ 4.7° behind a target turning 2°/frame; 0.5 lags 2°.
            p.rotation.damping = 0.5;
            // Flat angle scores move the angle less: on the 4 of the 7 polygon-annotated sequences
            // whose ground truth stays upright (ball, bicycle, car, tir_horse) the angle otherwise
            // random-walks by up to 30°. `siamfc-dsr` on the 7, mean IoU at window padding 2.96 /
            // 2.98 / 3.0 / 3.02: 0.639 / 0.633 / 0.637 / 0.632 without, 0.634 / 0.651 / 0.649 /
            // 0.653 with 0.2 (0.1: 0.646 at 2.98, 0.633 at 3.0; 0.3: mean 0.639; 0.4: 0.638 /
            // 0.644); `siamfc-ds` 0.628 / 0.655 / 0.642 / 0.633.
            p.rotation.sharpness = 0.2;
        }
        Base::Cfnet => {
            p.rotation.step_deg = 8.0;
        }
        Base::Nano => {}
    }
    p
}

/// `default`: siamfc-dsr plus a Staple-style colour model merged into its response, with a
/// tighter exemplar (context 0.25: less background in a fixed template drifts less when the
/// background moves) and a heavier colour share (see the README's preset table for the
/// measurements behind each value), and a lost state: below a cosine similarity of 0.12 with the
/// exemplar the models freeze and a window twice as wide is searched; the scales' features come
/// from one extraction (`scale.feature_pyramid`), 1.6× faster and as accurate here.
fn default_preset() -> Params {
    let mut p = variant(Base::Siamfc, true, true, true);
    p.siamese.context = 0.25;
    p.colour.enabled = true;
    p.colour.bins = 16;
    p.colour.merge = 0.45;
    p.colour.learning_rate = 0.06;
    p.rotation.penalty = 0.9;
    // The colour-merged map's angle scores are another matter: with `rotation.sharpness` 0.2 the
    // 20 sequences (`rotrack bench --mode both`, AUC / failures at window padding 2.98, 3.0, 3.02)
    // scored 0.673 / 14, 0.682 / 16, 0.675 / 16 against 0.678 / 12, 0.680 / 14, 0.673 / 14.
    p.rotation.sharpness = 0.0;
    // Bank angles every 12° (the 5 nearest span ±24°): the 20 sequences (AUC / failures at window
    // padding 2.96, 2.98, 3.0, 3.02) 0.678 / 12, 0.682 / 10, 0.678 / 9, 0.669 / 11 against
    // 0.676 / 16, 0.678 / 12, 0.680 / 14, 0.673 / 14 every 10°, at the same cost (15°: 0.664–0.676
    // / 12–13; the 7 nearest of every 10°: 0.677–0.686 / 12–15, 7 % slower). On the 7
    // polygon-annotated sequences the mean IoU goes 0.689 → 0.680.
    p.rotation.step_deg = 12.0;
    p.lost.threshold = 0.12;
    p.scale.feature_pyramid = true;
    p
}

impl Params {
    /// The parameters of a named preset.
    pub fn preset(name: &str) -> Result<Self, ParamError> {
        match name {
            "default" => Ok(default_preset()),
            "siamfc" => Ok(variant(Base::Siamfc, false, false, false)),
            "siamfc-d" => Ok(variant(Base::Siamfc, true, false, false)),
            "siamfc-ds" => Ok(variant(Base::Siamfc, true, true, false)),
            "siamfc-dsr" => Ok(variant(Base::Siamfc, true, true, true)),
            "cfnet" => Ok(variant(Base::Cfnet, false, false, false)),
            "cfnet-d" => Ok(variant(Base::Cfnet, true, false, false)),
            "cfnet-ds" => Ok(variant(Base::Cfnet, true, true, false)),
            "cfnet-dsr" => Ok(variant(Base::Cfnet, true, true, true)),
            learned if learned.starts_with("nano") => match super::nano::preset(learned) {
                Some(nano) => Ok(Self {
                    base: Base::Nano,
                    nano,
                    ..Self::default()
                }),
                None => Err(unknown_preset(name)),
            },
            _ => Err(unknown_preset(name)),
        }
    }

    /// Every settable parameter as a dotted path (`section.field`), sorted.
    pub fn keys(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Ok(v) = serde_json::to_value(self) {
            collect_keys(&v, "", &mut out);
        }
        out.sort();
        out
    }

    /// Sets one parameter by dotted path. The value is read as JSON when it parses (numbers,
    /// booleans, arrays) and as a string otherwise.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), ParamError> {
        let unknown = || ParamError::UnknownKey {
            key: key.to_string(),
            valid: self.keys(),
        };
        let mut tree = serde_json::to_value(&*self).map_err(|_| unknown())?;
        let mut slot = &mut tree;
        for part in key.split('.') {
            slot = match slot {
                Value::Object(map) => map.get_mut(part).ok_or_else(unknown)?,
                _ => return Err(unknown()),
            };
        }
        if slot.is_object() {
            return Err(unknown());
        }
        *slot = serde_json::from_str(value).unwrap_or_else(|_| Value::String(value.to_string()));
        *self = serde_json::from_value(tree).map_err(|e| ParamError::BadValue {
            key: key.to_string(),
            value: value.to_string(),
            reason: e.to_string(),
        })?;
        Ok(())
    }
}

fn unknown_preset(name: &str) -> ParamError {
    ParamError::UnknownPreset {
        name: name.to_string(),
        valid: PRESETS
            .iter()
            .chain(LEARNED_PRESETS)
            .map(|s| s.to_string())
            .collect(),
    }
}

fn collect_keys(v: &Value, prefix: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                collect_keys(child, &path, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_names_the_valid_ones() {
        let mut p = Params::default();
        let err = p.set("no.such", "1").unwrap_err();
        match &err {
            ParamError::UnknownKey { valid, .. } => assert!(valid.contains(&"base".to_string())),
            other => panic!("unexpected {other:?}"),
        }
        assert!(err.to_string().contains("base"));
    }

    #[test]
    fn ill_typed_value_is_refused_and_leaves_params_unchanged() {
        let mut p = Params::default();
        let before = p.clone();
        assert!(matches!(
            p.set("base", "sideways"),
            Err(ParamError::BadValue { .. })
        ));
        assert_eq!(p, before);
        p.set("base", "siamfc").unwrap();
        assert_eq!(p.base, Base::Siamfc);
    }

    #[test]
    fn every_preset_exists_and_nested_keys_are_settable() {
        for name in PRESETS {
            assert!(Params::preset(name).is_ok(), "{name}");
        }
        let mut p = Params::preset("cfnet-dsr").unwrap();
        assert!(p.keys().contains(&"rotation.step_deg".to_string()));
        p.set("rotation.step_deg", "5").unwrap();
        assert_eq!(p.rotation.step_deg, 5.0);
        assert!(!Params::preset("cfnet-ds").unwrap().rotation.enabled);
        assert!(!Params::preset("siamfc").unwrap().displacement.enabled);
        assert!(p.keys().contains(&"colour.merge".to_string()));
        p.set("colour.merge", "0.2").unwrap();
        assert_eq!(p.colour.merge, 0.2);
        assert!(!p.colour.enabled);
    }

    #[test]
    fn unknown_preset_is_an_error() {
        assert!(matches!(
            Params::preset("nope"),
            Err(ParamError::UnknownPreset { .. })
        ));
    }
}
