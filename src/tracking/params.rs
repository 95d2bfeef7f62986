//! Tracker parameters: one typed structure per tracker family behind [`Params`], the named
//! presets, and `key=value` overrides by dotted path (from the command line and TraX properties).
//! A key that the chosen family does not have is refused with the list of valid ones.

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::cf::CfParams;
use super::consistency::ScaleParams;
use super::learned::LearnedParams;
use super::siamese::SiamParams;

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

/// The parameters of one tracker: the family (`base`) and its own typed sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "base", rename_all = "lowercase")]
pub enum Params {
    /// SiamFC-style: fixed exemplar, normalised cross-correlation, scale pyramid.
    Siamfc(SiamParams),
    /// CFNet-style: correlation filter with a rolling-average update.
    Cfnet(CfParams),
    /// The learned NanoTrack v2 Siamese networks (needs the network files).
    Nano(LearnedParams),
}

impl Default for Params {
    /// The `default` preset.
    fn default() -> Self {
        Self::Siamfc(super::siamese::params::default_preset())
    }
}

/// The sampled search window and its feature grid (hand-crafted trackers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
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

/// S of the hand-crafted trackers: the shared scale search plus how the scale estimate moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HandScaleParams {
    /// Scales searched and their fusion.
    #[serde(flatten)]
    pub search: ScaleParams,
    /// S: the position comes from the Gaussian-weighted average of all scale maps (else from the
    /// winning scale's map alone).
    pub consistency: bool,
    /// Damping of the scale update, 0..=1: `s = (1−lr)·s + lr·s·winner`.
    pub learning_rate: f64,
    /// Smallest allowed size relative to the initial one.
    pub min: f64,
    /// Largest allowed size relative to the initial one.
    pub max: f64,
    /// The other scales' features are resampled from the central scale's (an fDSST-style feature
    /// pyramid; CFNet brings their responses to the central window's feature energy) instead of
    /// sampled and extracted from the frame.
    pub feature_pyramid: bool,
}

impl Default for HandScaleParams {
    fn default() -> Self {
        Self {
            search: ScaleParams::default(),
            consistency: true,
            learning_rate: 0.59,
            min: 0.2,
            max: 5.0,
            feature_pyramid: false,
        }
    }
}

/// Lost-target detection and the wider search while lost (hand-crafted trackers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LostParams {
    /// Below this confidence the target counts as lost and the model is frozen (CFNet: the peak of
    /// the response, which the filter is trained to make 1 at the target; SiamFC: the cosine
    /// similarity with the exemplar; 0 = never lost).
    pub threshold: f64,
    /// While lost, the template also searches a window this many times wider per side (same
    /// cells, at most twice `window.max_cells`; 1 = no wider search).
    pub search: f64,
    /// The wide search moves the estimate when its peak beats the estimate's own value in the wide
    /// map by more than this (SiamFC: in normalised correlation; CFNet: as a fraction of the
    /// estimate's response).
    pub margin: f64,
}

impl Default for LostParams {
    fn default() -> Self {
        Self {
            threshold: 0.0,
            search: 2.0,
            margin: 0.3,
        }
    }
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

impl Params {
    /// The parameters of a named preset.
    pub fn preset(name: &str) -> Result<Self, ParamError> {
        super::siamese::params::preset(name)
            .map(Self::Siamfc)
            .or_else(|| super::cf::params::preset(name).map(Self::Cfnet))
            .or_else(|| super::learned::params::preset(name).map(Self::Nano))
            .ok_or_else(|| unknown_preset(name))
    }

    /// The family's name, as `base` in the serialised form.
    pub fn base(&self) -> &'static str {
        match self {
            Self::Siamfc(_) => "siamfc",
            Self::Cfnet(_) => "cfnet",
            Self::Nano(_) => "nano",
        }
    }

    /// Where the learned family finds its networks (the hand-crafted families have none).
    pub fn set_model_dir(&mut self, dir: &std::path::Path) {
        if let Self::Nano(p) = self {
            p.model_dir = Some(dir.to_path_buf());
        }
    }

    /// Every settable parameter of this family as a dotted path (`section.field`), sorted.
    pub fn keys(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Ok(Value::Object(map)) = serde_json::to_value(self) {
            for (k, child) in map.iter().filter(|(k, _)| k.as_str() != "base") {
                collect_keys(child, k, &mut out);
            }
        }
        out.sort();
        out
    }

    /// Sets one parameter by dotted path. The value is read as JSON when it parses (numbers,
    /// booleans, arrays) and as a string otherwise. The family itself is chosen by the preset.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), ParamError> {
        let unknown = || ParamError::UnknownKey {
            key: key.to_string(),
            valid: self.keys(),
        };
        if key == "base" {
            return Err(unknown());
        }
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
                collect_keys(child, &format!("{prefix}.{k}"), out);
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
            ParamError::UnknownKey { valid, .. } => {
                assert!(valid.contains(&"rotation.step_deg".to_string()))
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(err.to_string().contains("rotation.step_deg"));
    }

    #[test]
    fn ill_typed_value_is_refused_and_leaves_params_unchanged() {
        let mut p = Params::default();
        let before = p.clone();
        assert!(matches!(
            p.set("rotation.step_deg", "sideways"),
            Err(ParamError::BadValue { .. })
        ));
        assert_eq!(p, before);
        assert!(matches!(
            p.set("base", "cfnet"),
            Err(ParamError::UnknownKey { .. })
        ));
        assert_eq!(p, before);
    }

    #[test]
    fn default_is_the_default_preset() {
        assert_eq!(Params::default(), Params::preset("default").unwrap());
    }

    #[test]
    fn every_preset_exists_and_nested_keys_are_settable() {
        for name in PRESETS.iter().chain(LEARNED_PRESETS) {
            assert!(Params::preset(name).is_ok(), "{name}");
        }
        let mut p = Params::preset("cfnet-dsr").unwrap();
        assert!(p.keys().contains(&"rotation.step_deg".to_string()));
        p.set("rotation.step_deg", "5").unwrap();
        let Params::Cfnet(cf) = &p else {
            panic!("cfnet-dsr is a CFNet preset")
        };
        assert_eq!(cf.rotation.step_deg, 5.0);
        let mut s = Params::preset("siamfc-ds").unwrap();
        s.set("colour.merge", "0.2").unwrap();
        s.set("scale.count", "5").unwrap();
        let Params::Siamfc(sp) = &s else {
            panic!("siamfc-ds is a SiamFC preset")
        };
        assert_eq!((sp.colour.merge, sp.scale.search.count), (0.2, 5));
        assert!(!sp.rotation.common.enabled && !sp.colour.enabled);
    }

    #[test]
    fn keys_of_another_family_are_refused() {
        let mut nano = Params::preset("nano-dsr").unwrap();
        assert!(nano.keys().contains(&"rotation.min_score".to_string()));
        for key in [
            "window.cells",
            "colour.merge",
            "filter.lambda",
            "lost.search",
        ] {
            assert!(
                matches!(nano.set(key, "1"), Err(ParamError::UnknownKey { .. })),
                "{key}"
            );
        }
        let mut cf = Params::preset("cfnet").unwrap();
        for key in [
            "colour.merge",
            "siamese.context",
            "rotation.sigma",
            "model_dir",
        ] {
            assert!(
                matches!(cf.set(key, "1"), Err(ParamError::UnknownKey { .. })),
                "{key}"
            );
        }
    }

    #[test]
    fn unknown_preset_is_an_error() {
        assert!(matches!(
            Params::preset("nope"),
            Err(ParamError::UnknownPreset { .. })
        ));
    }
}
