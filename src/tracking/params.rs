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
    BadValue { key: String, value: String, reason: String },
}

/// Which base tracker runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Base {
    /// Fixed exemplar, cross-correlation, scale pyramid.
    Siamfc,
    /// Correlation filter with rolling-average update.
    Cfnet,
}

/// All tracker parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Base tracker.
    pub base: Base,
}

impl Default for Params {
    fn default() -> Self {
        Self { base: Base::Cfnet }
    }
}

/// Names of the built-in presets.
pub const PRESETS: &[&str] = &["default"];

impl Params {
    /// The parameters of a named preset.
    pub fn preset(name: &str) -> Result<Self, ParamError> {
        match name {
            "default" => Ok(Self::default()),
            _ => Err(ParamError::UnknownPreset {
                name: name.to_string(),
                valid: PRESETS.iter().map(|s| s.to_string()).collect(),
            }),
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
        let unknown = || ParamError::UnknownKey { key: key.to_string(), valid: self.keys() };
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

fn collect_keys(v: &Value, prefix: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(map) => {
            for (k, child) in map {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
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
        assert!(matches!(p.set("base", "sideways"), Err(ParamError::BadValue { .. })));
        assert_eq!(p, before);
        p.set("base", "siamfc").unwrap();
        assert_eq!(p.base, Base::Siamfc);
    }

    #[test]
    fn unknown_preset_is_an_error() {
        assert!(matches!(Params::preset("nope"), Err(ParamError::UnknownPreset { .. })));
    }
}
