//! Each operator and attribute case rotrack's ONNX interpreter supports agrees with onnxruntime:
//! tiny one- or two-node models read by `backbone::onnx`, planned and run by `backbone::graph`,
//! against the outputs in `tests/data/onnx_ops/` (written by `scripts/onnx_op_reference.py`).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use rotrack::backbone::graph::Plan;
use rotrack::backbone::onnx;
use serde_json::Value;

/// Each case group of the manifest and its bound on `|got − want| / max(1, |want|)`.
/// The exact ones copy, compare, permute or round once as onnxruntime does; the others sum in
/// another order (Conv, Gemm, MatMul, GlobalAveragePool, fused pairs; Reshape's cases include a
/// Conv) or use another `exp`. Measured worst (2026-12-22, Zen 4): Conv 1.03e-6, Conv+act
/// 9.3e-7, Gemm 4.6e-7, Sigmoid and Exp 1.2e-7, HardSwish and HardSigmoid 6e-8, the rest 0.
const BOUNDS: [(&str, f64); 16] = [
    ("Conv", 1e-5),
    ("Conv+act", 1e-5),
    ("Binary+act", 1e-6),
    ("Relu", 0.0),
    ("HardSwish", 1e-6),
    ("HardSigmoid", 1e-6),
    ("Clip", 0.0),
    ("Sigmoid", 1e-6),
    ("Exp", 1e-6),
    ("Add", 0.0),
    ("Mul", 0.0),
    ("GlobalAveragePool", 1e-6),
    ("Reshape", 1e-5),
    ("Transpose", 0.0),
    ("Gemm", 1e-5),
    ("MatMul", 1e-5),
];

fn bound(group: &str) -> Option<f64> {
    BOUNDS.iter().find(|(g, _)| *g == group).map(|&(_, b)| b)
}

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/onnx_ops")
}

fn manifest() -> Value {
    let path = data_dir().join("cases.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (run scripts/onnx_op_reference.py)", path.display()));
    serde_json::from_str(&text).expect("cases.json parses")
}

/// A named tensor of the manifest.
struct Tensor {
    name: String,
    shape: Vec<usize>,
    data: Vec<f32>,
}

fn tensors(v: &Value) -> Vec<Tensor> {
    v.as_array()
        .expect("a list of tensors")
        .iter()
        .map(|t| Tensor {
            name: t["name"].as_str().expect("name").to_string(),
            shape: t["shape"]
                .as_array()
                .expect("shape")
                .iter()
                .map(|d| d.as_u64().expect("dim") as usize)
                .collect(),
            data: t["data"]
                .as_array()
                .expect("data")
                .iter()
                .map(|x| x.as_f64().expect("a number") as f32)
                .collect(),
        })
        .collect()
}

/// Largest `|got − want| / max(1, |want|)`.
fn worst_error(got: &[f32], want: &[f32]) -> f64 {
    got.iter()
        .zip(want)
        .map(|(&g, &w)| (f64::from(g) - f64::from(w)).abs() / f64::from(w).abs().max(1.0))
        .fold(0.0, f64::max)
}

/// Reads, plans and runs one case; returns its worst error over all outputs.
fn run_case(case: &Value) -> f64 {
    let name = case["name"].as_str().expect("case name");
    let graph = onnx::read_model(&data_dir().join(case["model"].as_str().expect("model")))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let ops: Vec<&str> = graph.nodes.iter().map(|n| n.op.as_str()).collect();
    let want_ops: Vec<&str> = case["ops"]
        .as_array()
        .expect("ops")
        .iter()
        .map(|o| o.as_str().expect("op"))
        .collect();
    assert_eq!(ops, want_ops, "{name}: nodes read");
    let inputs = tensors(&case["inputs"]);
    let shapes: Vec<(&str, &[usize])> = inputs
        .iter()
        .map(|t| (t.name.as_str(), t.shape.as_slice()))
        .collect();
    let plan = Plan::new(&graph, &shapes, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
    // The plan takes its inputs in the graph's order, initializers left out.
    let feeds: Vec<&[f32]> = graph
        .inputs
        .iter()
        .filter(|i| graph.initializer(i).is_none())
        .map(|i| {
            let t = inputs.iter().find(|t| &t.name == i);
            t.unwrap_or_else(|| panic!("{name}: no data for input {i}"))
                .data
                .as_slice()
        })
        .collect();
    let mut state = plan.state();
    plan.run(&mut state, &feeds)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let outputs = tensors(&case["outputs"]);
    assert_eq!(plan.output_count(), outputs.len(), "{name}: output count");
    let mut worst: f64 = 0.0;
    for (k, want) in outputs.iter().enumerate() {
        assert_eq!(
            plan.output_shape(k),
            Some(want.shape.as_slice()),
            "{name}: shape of {}",
            want.name
        );
        let got = plan.output(&state, k).expect("output computed");
        assert_eq!(
            got.len(),
            want.data.len(),
            "{name}: length of {}",
            want.name
        );
        worst = worst.max(worst_error(got, &want.data));
    }
    worst
}

/// Runs every case of `group` (there must be some) within the group's bound.
fn check(group: &str) {
    let bound = bound(group).expect("a bound for the group");
    let m = manifest();
    let cases: Vec<&Value> = m["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .filter(|c| c["group"] == group)
        .collect();
    assert!(!cases.is_empty(), "no {group} cases in cases.json");
    let mut failed = Vec::new();
    for case in cases {
        let err = run_case(case);
        let name = case["name"].as_str().unwrap_or("?");
        eprintln!("{name}: worst error {err:.2e} (bound {bound:.0e})");
        if err > bound {
            failed.push(format!("{name} {err:.2e}"));
        }
    }
    assert!(failed.is_empty(), "over {bound:.0e}: {failed:?}");
}

#[test]
fn every_group_has_a_bound_and_a_test() {
    let m = manifest();
    let groups: BTreeSet<&str> = m["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .map(|c| c["group"].as_str().expect("group"))
        .collect();
    let known: BTreeSet<&str> = BOUNDS.iter().map(|(g, _)| *g).collect();
    assert_eq!(groups, known);
}

#[test]
fn conv() {
    check("Conv");
}

#[test]
fn conv_with_activation() {
    check("Conv+act");
}

#[test]
fn add_or_mul_with_activation() {
    check("Binary+act");
}

#[test]
fn relu() {
    check("Relu");
}

#[test]
fn hard_swish() {
    check("HardSwish");
}

#[test]
fn hard_sigmoid() {
    check("HardSigmoid");
}

#[test]
fn clip() {
    check("Clip");
}

#[test]
fn sigmoid() {
    check("Sigmoid");
}

#[test]
fn exp() {
    check("Exp");
}

#[test]
fn add() {
    check("Add");
}

#[test]
fn mul() {
    check("Mul");
}

#[test]
fn global_average_pool() {
    check("GlobalAveragePool");
}

#[test]
fn reshape() {
    check("Reshape");
}

#[test]
fn transpose() {
    check("Transpose");
}

#[test]
fn gemm() {
    check("Gemm");
}

#[test]
fn matmul() {
    check("MatMul");
}
