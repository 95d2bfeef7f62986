//! rotrack's inference of the NanoTrack v2 networks agrees with onnxruntime on a fixed input
//! (reference values from `scripts/backbone_reference.py`, stored in `tests/data/`).

mod backbone_common;

use backbone_common::model_dir;
use ndarray::Array3;
use rotrack::backbone::network::{BackboneError, Networks};
use serde_json::Value;

/// Same formula as `pattern()` in the script.
fn pattern(side: usize) -> Array3<f32> {
    Array3::from_shape_fn((3, side, side), |(c, i, j)| {
        ((i * 7 + j * 13 + c * 50 + (i * j) % 31) % 256) as f32
    })
}

fn reference() -> Value {
    let text = include_str!("data/backbone_reference.json");
    serde_json::from_str(text).expect("reference JSON parses")
}

/// Compares `got` with one summary of the reference; returns the largest relative-or-absolute error.
fn compare(name: &str, got: &Array3<f32>, r: &Value) -> f64 {
    let shape: Vec<usize> = r["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(got.shape(), shape.as_slice(), "{name} shape");
    let err = |a: f64, b: f64| (a - b).abs() / b.abs().max(1.0);
    let mut worst: f64 = 0.0;
    for (k, s) in r["channel_sums"].as_array().unwrap().iter().enumerate() {
        let sum: f64 = got
            .index_axis(ndarray::Axis(0), k)
            .iter()
            .map(|&v| v as f64)
            .sum();
        worst = worst.max(err(sum, s.as_f64().unwrap()));
    }
    let stride = r["sample_stride"].as_u64().unwrap() as usize;
    let flat: Vec<f32> = got.iter().copied().collect();
    let samples = r["samples"].as_array().unwrap();
    assert_eq!(
        samples.len(),
        flat.len().div_ceil(stride),
        "{name} sample count"
    );
    for (i, s) in samples.iter().enumerate() {
        worst = worst.max(err(flat[i * stride] as f64, s.as_f64().unwrap()));
    }
    eprintln!("{name}: worst relative-or-absolute error {worst:.2e}");
    worst
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn interpreter_matches_onnxruntime_on_fixed_input() {
    let mut nets = Networks::load(&model_dir()).expect("networks load");
    let r = reference();
    let z = nets
        .template_features(pattern(127).view())
        .expect("template runs");
    let x = nets
        .search_features(pattern(255).view())
        .expect("search runs");
    let out = nets.head(z.view(), x.view()).expect("head runs");
    for (name, got) in [
        ("template", &z),
        ("search", &x),
        ("cls", &out.cls),
        ("loc", &out.loc),
    ] {
        assert!(
            compare(name, got, &r[name]) < 1e-3,
            "{name} disagrees with onnxruntime"
        );
    }
}

#[test]
fn missing_model_dir_is_a_clear_error() {
    let err = Networks::load(std::path::Path::new("/nonexistent/rotrack-models")).unwrap_err();
    assert!(matches!(err, BackboneError::MissingDir(_)), "{err}");
    let tmp = tempfile::tempdir().unwrap();
    let err = Networks::load(tmp.path()).unwrap_err();
    assert!(matches!(err, BackboneError::MissingFile(_)), "{err}");
    assert!(err.to_string().contains("nanotrack_backbone_sim.onnx"));
    std::fs::write(
        tmp.path().join("nanotrack_backbone_sim.onnx"),
        b"not a model",
    )
    .unwrap();
    std::fs::write(tmp.path().join("nanotrack_head_sim.onnx"), b"not a model").unwrap();
    let err = Networks::load(tmp.path()).unwrap_err();
    assert!(matches!(err, BackboneError::Load { .. }), "{err}");
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn wrong_input_shape_is_an_error_not_a_panic() {
    let mut nets = Networks::load(&model_dir()).expect("networks load");
    let err = nets.template_features(pattern(100).view()).unwrap_err();
    assert!(matches!(err, BackboneError::Shape { .. }), "{err}");
}
