//! Unit tests of the graph interpreter on small hand-built graphs.

use super::super::onnx::{Attr, Data, Graph, Node, TensorData};
use super::*;

fn node(op: &str, inputs: &[&str], output: &str, attrs: Vec<(&str, Attr)>) -> Node {
    Node {
        name: output.to_string(),
        op: op.to_string(),
        domain: String::new(),
        inputs: inputs.iter().map(|s| s.to_string()).collect(),
        outputs: vec![output.to_string()],
        attrs: attrs.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
    }
}

fn f32s(name: &str, dims: &[usize], v: Vec<f32>) -> TensorData {
    TensorData {
        name: name.into(),
        dims: dims.to_vec(),
        data: Data::F32(v),
    }
}

/// x (1, 2, 2, 2) → 1×1 conv (2 → 3) → Relu → [y: Reshape (1, 12)], and a second output
/// z = GlobalAveragePool(x) · s (per channel) that needs no convolution.
fn graph() -> Graph {
    Graph {
        nodes: vec![
            node("Conv", &["x", "w", "b"], "c", vec![]),
            node("Relu", &["c"], "r", vec![]),
            node("Reshape", &["r", "shape"], "y", vec![]),
            node("GlobalAveragePool", &["x"], "g", vec![]),
            node("Mul", &["g", "s"], "z", vec![]),
        ],
        initializers: vec![
            // Rows: channel 0, channel 1, their difference.
            f32s("w", &[3, 2, 1, 1], vec![1.0, 0.0, 0.0, 1.0, 1.0, -1.0]),
            f32s("b", &[3], vec![0.0, 0.0, 0.5]),
            TensorData {
                name: "shape".into(),
                dims: vec![2],
                data: Data::I64(vec![1, -1]),
            },
            f32s("s", &[1, 2, 1, 1], vec![10.0, 100.0]),
        ],
        inputs: vec!["x".into()],
        outputs: vec!["y".into(), "z".into()],
    }
}

const X: [f32; 8] = [1.0, 2.0, 3.0, 4.0, 2.0, 2.0, 2.0, 6.0];

#[test]
fn runs_a_small_graph_with_a_fused_activation_and_a_view() {
    let plan = Plan::new(&graph(), &[("x", &[1, 2, 2, 2])], &[]).unwrap();
    // The Relu is fused into the convolution and the Reshape is a view: three steps.
    assert_eq!(plan.steps.len(), 3);
    assert_eq!(plan.output_shape(0), Some(&[1, 12][..]));
    assert_eq!(plan.output_shape(1), Some(&[1, 2, 1, 1][..]));
    let mut state = plan.state();
    plan.run(&mut state, &[&X]).unwrap();
    let diff: Vec<f32> = (0..4).map(|i| (X[i] - X[4 + i] + 0.5).max(0.0)).collect();
    let mut want_y = X.to_vec();
    want_y.extend(diff);
    assert_eq!(plan.output(&state, 0).unwrap(), &want_y[..]);
    assert_eq!(plan.output(&state, 1).unwrap(), &[25.0, 300.0]);
}

#[test]
fn prunes_to_the_named_output() {
    let plan = Plan::new(&graph(), &[("x", &[1, 2, 2, 2])], &["z"]).unwrap();
    assert_eq!(plan.output_count(), 1);
    assert_eq!(plan.steps.len(), 2);
    let mut state = plan.state();
    plan.run(&mut state, &[&X]).unwrap();
    assert_eq!(plan.output(&state, 0).unwrap(), &[25.0, 300.0]);
    assert!(matches!(
        Plan::new(&graph(), &[("x", &[1, 2, 2, 2])], &["nope"]),
        Err(GraphError::Undefined(_))
    ));
}

#[test]
fn split_convolutions_give_the_same_values() {
    // 64 output channels of 32×32 from 16: 2^20 multiply-adds, so the split applies (on a
    // rayon worker).
    let (cin, cout, hw) = (16, 64, 32 * 32);
    let w: Vec<f32> = (0..cout * cin)
        .map(|i| ((i * 7) % 13) as f32 - 6.0)
        .collect();
    let g = Graph {
        nodes: vec![node("Conv", &["x", "w"], "y", vec![])],
        initializers: vec![f32s("w", &[cout, cin, 1, 1], w)],
        inputs: vec!["x".into()],
        outputs: vec!["y".into()],
    };
    let plan = Plan::new(&g, &[("x", &[1, cin, 32, 32])], &[]).unwrap();
    let x: Vec<f32> = (0..cin * hw)
        .map(|i| ((i * 5) % 17) as f32 / 17.0)
        .collect();
    let (mut one, mut two) = (plan.state(), plan.state());
    two.set_split(true);
    plan.run(&mut one, &[&x]).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| plan.run(&mut two, &[&x])).unwrap();
    assert_eq!(plan.output(&one, 0), plan.output(&two, 0));
}

#[test]
fn gemm_transpose_and_matmul_follow_onnx() {
    // a (1, 2, 3) → Transpose [0, 2, 1] → (1, 3, 2); MatMul with b (1, 2, 2) → (1, 3, 2);
    // v (1, 2) → Gemm with w (3, 2) transposed, alpha 2, bias beta 1 → (1, 3).
    let g = Graph {
        nodes: vec![
            node(
                "Transpose",
                &["a"],
                "t",
                vec![("perm", Attr::Ints(vec![0, 2, 1]))],
            ),
            node("MatMul", &["t", "b"], "m", vec![]),
            node(
                "Gemm",
                &["v", "w", "c"],
                "o",
                vec![("transB", Attr::Int(1)), ("alpha", Attr::Float(2.0))],
            ),
        ],
        initializers: vec![
            f32s("b", &[1, 2, 2], vec![1.0, 2.0, 3.0, 4.0]),
            f32s("w", &[3, 2], vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
            f32s("c", &[3], vec![0.5, 0.5, 0.5]),
        ],
        inputs: vec!["a".into(), "v".into()],
        outputs: vec!["m".into(), "o".into()],
    };
    let plan = Plan::new(&g, &[("a", &[1, 2, 3]), ("v", &[1, 2])], &[]).unwrap();
    let mut state = plan.state();
    let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    plan.run(&mut state, &[&a, &[1.0, 2.0]]).unwrap();
    // t = [[1, 4], [2, 5], [3, 6]]; t · [[1, 2], [3, 4]].
    let want_m = [13.0, 18.0, 17.0, 24.0, 21.0, 30.0];
    assert_eq!(plan.output(&state, 0).unwrap(), &want_m);
    // 2 · (v · wᵀ) + c = 2 · [1, 2, 3] + 0.5.
    assert_eq!(plan.output(&state, 1).unwrap(), &[2.5, 4.5, 6.5]);
}

#[test]
fn unsupported_graphs_and_wrong_inputs_are_errors() {
    let mut g = graph();
    g.nodes.push(node("Softmax", &["y"], "q", vec![]));
    g.outputs = vec!["q".into()];
    let err = Plan::new(&g, &[("x", &[1, 2, 2, 2])], &[]).unwrap_err();
    assert!(err.to_string().contains("Softmax"), "{err}");
    // A convolution with a dilation, and one whose weights do not match its input.
    let mut g = graph();
    g.nodes[0].attrs = vec![("dilations".into(), Attr::Ints(vec![2, 2]))];
    assert!(Plan::new(&g, &[("x", &[1, 2, 2, 2])], &[]).is_err());
    assert!(Plan::new(&graph(), &[("x", &[1, 3, 2, 2])], &[]).is_err());
    assert!(matches!(
        Plan::new(&graph(), &[], &[]),
        Err(GraphError::Input { .. })
    ));
    // Inputs of the wrong size at run time.
    let plan = Plan::new(&graph(), &[("x", &[1, 2, 2, 2])], &[]).unwrap();
    let mut state = plan.state();
    assert!(plan.run(&mut state, &[&X[..7]]).is_err());
    assert!(plan.run(&mut state, &[]).is_err());
}
