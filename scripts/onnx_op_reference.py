#!/usr/bin/env python3
"""Reference vectors for tests/backbone_ops.rs: one tiny ONNX model per operator and attribute
case that rotrack's interpreter (src/backbone/graph.rs) supports, run with onnxruntime on seeded
random inputs. Writes the models and a manifest with the inputs and onnxruntime's outputs.

Pinned versions (Python 3.11): onnx==1.23.2 onnxruntime==1.31.1 numpy==2.4.6

Usage (throwaway venv, from the repository root):
    python3 -m venv /tmp/ortvenv
    /tmp/ortvenv/bin/pip install onnx==1.23.2 onnxruntime==1.31.1 numpy==2.4.6
    /tmp/ortvenv/bin/python scripts/onnx_op_reference.py tests/data/onnx_ops

The models use opset 14 and IR version 7, as the NanoTrack v2 files do. Initializers are stored
both ways ONNX allows (raw_data and the typed lists) to exercise both readers. Every case has a
group (the operator, or e.g. "Conv+act" for a fused pair) that the Rust test checks with its own
error bound. Re-running gives identical files.
"""
import json
import os
import sys

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

OPSET = 14
IR_VERSION = 7
SEED = 20261222


class Case:
    """One model under construction: its nodes, initializers, inputs and outputs."""

    def __init__(self, name, group, rng):
        self.name, self.group, self.rng = name, group, rng
        self.nodes, self.inits, self.inputs, self.feeds, self.outputs = [], [], [], {}, []
        self.inits_as_inputs = False

    def input(self, name, shape, low=None, high=None):
        """A graph input fed with N(0, 1) values, or uniform ones in [low, high)."""
        if low is None:
            data = self.rng.standard_normal(shape)
        else:
            data = self.rng.uniform(low, high, shape)
        self.feeds[name] = data.astype(np.float32)
        self.inputs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, list(shape)))
        return name

    def const(self, name, array, raw=True):
        """An initializer, stored in raw_data or in float_data / int64_data."""
        array = np.asarray(array)
        if raw:
            self.inits.append(numpy_helper.from_array(array, name))
        else:
            dtype = TensorProto.INT64 if array.dtype == np.int64 else TensorProto.FLOAT
            self.inits.append(helper.make_tensor(name, dtype, array.shape, array.ravel().tolist()))
        return name

    def weights(self, name, shape, raw=True):
        return self.const(name, self.rng.standard_normal(shape).astype(np.float32), raw)

    def node(self, op, inputs, output, **attrs):
        self.nodes.append(helper.make_node(op, inputs, [output], name=f"{op}_{len(self.nodes)}", **attrs))
        return output

    def output(self, name):
        self.outputs.append(name)

    def model(self, output_shapes=None):
        """The model; outputs are declared without shapes until `output_shapes` are known
        (onnxruntime runs it either way; the checker wants the shapes)."""
        inputs = list(self.inputs)
        if self.inits_as_inputs:
            inputs += [helper.make_tensor_value_info(t.name, t.data_type, list(t.dims))
                       for t in self.inits]
        shapes = output_shapes or [None] * len(self.outputs)
        outputs = [helper.make_tensor_value_info(n, TensorProto.FLOAT, s)
                   for n, s in zip(self.outputs, shapes)]
        graph = helper.make_graph(self.nodes, self.name, inputs, outputs, self.inits)
        m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
        m.ir_version = IR_VERSION
        m.producer_name = "rotrack scripts/onnx_op_reference.py"
        if output_shapes:
            onnx.checker.check_model(m, full_check=True)
        return m


def conv_cases(add):
    """Every Conv kind of the planner (pointwise, depthwise, general) and its attributes."""
    def conv(name, x, w, bias=True, raw_bias=False, **attrs):
        c = add(name, "Conv")
        ins = [c.input("x", x), c.weights("w", w)]
        if bias:
            ins.append(c.weights("b", [w[0]], raw=raw_bias))
        c.output(c.node("Conv", ins, "y", **attrs))

    conv("conv_pointwise", [1, 12, 5, 7], [10, 12, 1, 1], strides=[1, 1], pads=[0, 0, 0, 0])
    conv("conv_pointwise_no_bias_no_attrs", [1, 16, 4, 4], [24, 16, 1, 1], bias=False)
    conv("conv_pointwise_raw_bias", [1, 3, 6, 6], [5, 3, 1, 1], raw_bias=True, group=1)
    conv("conv_1x1_stride2", [1, 6, 7, 9], [4, 6, 1, 1], strides=[2, 2])
    conv("conv_1x1_padded", [1, 4, 3, 5], [3, 4, 1, 1], pads=[1, 0, 0, 2])
    conv("conv_3x3_s1_p1", [1, 3, 8, 8], [6, 3, 3, 3], pads=[1, 1, 1, 1])
    conv("conv_3x3_s2_p1", [1, 3, 11, 9], [16, 3, 3, 3], strides=[2, 2], pads=[1, 1, 1, 1])
    conv("conv_2x3_asymmetric_pads", [1, 5, 6, 7], [7, 5, 2, 3], pads=[0, 1, 2, 0])
    conv("conv_5x5_s2_p2_no_bias", [1, 2, 9, 10], [3, 2, 5, 5], bias=False, strides=[2, 2],
         pads=[2, 2, 2, 2])
    conv("conv_3x3_auto_pad_notset", [1, 2, 5, 5], [2, 2, 3, 3], auto_pad="NOTSET",
         dilations=[1, 1])
    conv("conv_depthwise_3x3_s1_p1", [1, 8, 7, 7], [8, 1, 3, 3], group=8, pads=[1, 1, 1, 1])
    conv("conv_depthwise_3x3_s2_p1", [1, 16, 9, 11], [16, 1, 3, 3], group=16, strides=[2, 2],
         pads=[1, 1, 1, 1])
    conv("conv_depthwise_5x5_s1_p2", [1, 12, 8, 6], [12, 1, 5, 5], group=12, pads=[2, 2, 2, 2])
    conv("conv_depthwise_5x5_s2_p2", [1, 6, 10, 9], [6, 1, 5, 5], group=6, strides=[2, 2],
         pads=[2, 2, 2, 2])
    conv("conv_depthwise_3x3_no_bias", [1, 5, 6, 6], [5, 1, 3, 3], bias=False, group=5,
         pads=[1, 1, 1, 1])


def fused_cases(add):
    """An activation right after a Conv, Add or Mul is fused into it by the planner."""
    acts = [
        ("relu", "Relu", {}, []),
        ("hardswish", "HardSwish", {}, []),
        ("hardsigmoid", "HardSigmoid", {"alpha": 1.0 / 6.0}, []),
        ("clip", "Clip", {}, [0.0, 6.0]),
        ("sigmoid", "Sigmoid", {}, []),
        ("exp", "Exp", {}, []),
    ]
    for i, (label, op, attrs, bounds) in enumerate(acts):
        c = add(f"conv_{label}", "Conv+act")
        pointwise = i % 2 == 0
        w = [9, 6, 1, 1] if pointwise else [6, 1, 3, 3]
        extra = {} if pointwise else {"group": 6, "pads": [1, 1, 1, 1]}
        t = c.node("Conv", [c.input("x", [1, 6, 5, 6]), c.weights("w", w), c.weights("b", [w[0]])],
                   "t", **extra)
        ins = [t] + [c.const(f"bound{k}", np.array(v, np.float32)) for k, v in enumerate(bounds)]
        c.output(c.node(op, ins, "y", **attrs))
    # The Conv's output is also a graph output: the activation must not be fused.
    c = add("conv_relu_both_outputs", "Conv+act")
    t = c.node("Conv", [c.input("x", [1, 4, 4, 4]), c.weights("w", [5, 4, 1, 1])], "t")
    c.output(c.node("Relu", [t], "y"))
    c.output(t)
    # The Conv's output has a second consumer: not fused either.
    c = add("conv_hardswish_shared", "Conv+act")
    t = c.node("Conv", [c.input("x", [1, 4, 4, 4]), c.weights("w", [4, 4, 1, 1])], "t")
    c.output(c.node("Add", [c.node("HardSwish", [t], "h"), t], "y"))
    for op in ["Add", "Mul"]:
        c = add(f"{op.lower()}_relu", "Binary+act")
        s = c.node(op, [c.input("a", [1, 3, 4, 5]), c.input("b", [1, 3, 4, 5])], "s")
        c.output(c.node("Relu", [s], "y"))
    c = add("mul_channel_hardsigmoid", "Binary+act")
    s = c.node("Mul", [c.input("a", [1, 6, 3, 3]), c.weights("g", [1, 6, 1, 1])], "s")
    c.output(c.node("HardSigmoid", [s], "y", alpha=0.25, beta=0.4))


def activation_cases(add):
    """Element-wise activations on a graph input (not fused)."""
    def act(name, op, ins=(), low=-4.0, high=4.0, **attrs):
        c = add(name, op)
        names = [c.input("x", [1, 3, 5, 7], low, high)]
        for k, v in enumerate(ins):
            names.append("" if v is None else c.const(f"bound{k}", np.array(v, np.float32),
                                                      raw=k == 0))
        c.output(c.node(op, names, "y", **attrs))

    act("relu", "Relu")
    act("hardswish", "HardSwish", low=-5.0, high=5.0)
    act("sigmoid", "Sigmoid", low=-8.0, high=8.0)
    act("exp", "Exp", low=-6.0, high=3.0)
    act("hardsigmoid_defaults", "HardSigmoid", low=-5.0, high=5.0)
    act("hardsigmoid_alpha_beta", "HardSigmoid", low=-5.0, high=5.0, alpha=0.3, beta=0.6)
    act("clip_min_max", "Clip", ins=[-0.5, 1.5])
    act("clip_min_only", "Clip", ins=[0.25])
    act("clip_max_only", "Clip", ins=[None, 0.75])
    act("clip_no_bounds", "Clip")


def binary_cases(add):
    """Add and Mul with every broadcast the planner turns into blocks."""
    for op in ["Add", "Mul"]:
        lo = op.lower()

        def case(suffix, a, b, const_b=False, raw=True, b_first=False):
            c = add(f"{lo}_{suffix}", op)
            na = c.input("a", a)
            nb = c.weights("b", b, raw) if const_b else c.input("b", b)
            c.output(c.node(op, [nb, na] if b_first else [na, nb], "y"))

        case("same_shape", [1, 4, 3, 5], [1, 4, 3, 5])
        case("channel_input", [1, 6, 4, 4], [1, 6, 1, 1])
        case("channel_const", [1, 5, 3, 4], [1, 5, 1, 1], const_b=True, raw=False)
        case("channel_lower_rank", [1, 5, 3, 4], [5, 1, 1], const_b=True)
        case("rows", [1, 3, 4, 5], [1, 3, 4, 1])
        case("scalar", [1, 2, 3, 4], [], const_b=True)
        case("one", [1, 2, 3, 4], [1], const_b=True, raw=False)
        case("smaller_first", [1, 4, 2, 3], [1, 4, 1, 1], b_first=True)


def shape_cases(add):
    """GlobalAveragePool, Reshape, Transpose."""
    c = add("global_average_pool", "GlobalAveragePool")
    c.output(c.node("GlobalAveragePool", [c.input("x", [1, 6, 5, 7])], "y"))
    c = add("global_average_pool_3d", "GlobalAveragePool")
    c.output(c.node("GlobalAveragePool", [c.input("x", [1, 4, 9])], "y"))
    for name, target, raw in [
        ("reshape_infer", [1, -1], True),
        ("reshape_zero_copies", [0, 0, 9], False),
        ("reshape_explicit", [2, 2, 3, 3], True),
        ("reshape_infer_middle", [1, -1, 3], False),
    ]:
        c = add(name, "Reshape")
        shape = c.const("shape", np.array(target, np.int64), raw)
        c.output(c.node("Reshape", [c.input("x", [1, 4, 3, 3]), shape], "y"))
    # A reshape between two computing nodes (a view of the Conv's buffer).
    c = add("reshape_between", "Reshape")
    t = c.node("Conv", [c.input("x", [1, 3, 4, 4]), c.weights("w", [8, 3, 1, 1])], "t")
    r = c.node("Reshape", [t, c.const("shape", np.array([1, 8, 16], np.int64))], "r")
    c.output(c.node("Transpose", [r], "y", perm=[0, 2, 1]))
    for name, shape, perm in [
        ("transpose_nhwc", [1, 2, 3, 4], [0, 2, 3, 1]),
        ("transpose_021", [2, 3, 4], [0, 2, 1]),
        ("transpose_default_reverse", [2, 3, 4], None),
        ("transpose_2d", [3, 5], [1, 0]),
    ]:
        c = add(name, "Transpose")
        attrs = {} if perm is None else {"perm": perm}
        c.output(c.node("Transpose", [c.input("x", shape)], "y", **attrs))


def matrix_cases(add):
    """Gemm (constant B and C) and MatMul."""
    def gemm(name, m, k, n, trans_b=0, bias="n", raw=True, **attrs):
        """Gemm of an (m, k) input; bias "n" is an (n,) C, a list its shape, None no C."""
        c = add(name, "Gemm")
        ins = [c.input("x", [m, k]), c.weights("w", [n, k] if trans_b else [k, n], raw)]
        if bias is not None:
            ins.append(c.weights("c", [n] if bias == "n" else bias, raw))
        c.output(c.node("Gemm", ins, "y", transB=trans_b, **attrs))
        return c

    gemm("gemm_trans_b", 1, 24, 6, trans_b=1, alpha=1.0, beta=1.0)
    # Initializers also listed as graph inputs, as older exporters (and the NanoTrack files) do.
    gemm("gemm_plain_inits_as_inputs", 3, 5, 4, raw=False).inits_as_inputs = True
    gemm("gemm_alpha_beta_scalar_bias", 2, 7, 3, bias=[1], alpha=0.5, beta=2.0)
    gemm("gemm_row_bias_trans_b", 2, 6, 5, trans_b=1, bias=[1, 5], beta=-1.5)
    gemm("gemm_no_bias", 4, 3, 2, bias=None, alpha=-2.0)

    def matmul(name, a, b, const_b=False):
        c = add(name, "MatMul")
        nb = c.weights("b", b) if const_b else c.input("b", b)
        c.output(c.node("MatMul", [c.input("a", a), nb], "y"))

    matmul("matmul_2d", [3, 4], [4, 5])
    matmul("matmul_batched", [2, 3, 4], [2, 4, 5])
    matmul("matmul_broadcast_a", [1, 3, 4], [3, 4, 2])
    matmul("matmul_broadcast_b", [2, 5, 3], [3, 4], const_b=True)
    matmul("matmul_head_shape", [1, 16, 8], [1, 8, 12])


def values(a):
    """Shortest decimal strings that give back each float32 when parsed as a double and cast."""
    flat = np.asarray(a, np.float32).ravel()
    out = [np.format_float_positional(v, unique=True, trim="-") for v in flat]
    back = np.array([float(s) for s in out]).astype(np.float32)
    assert np.array_equal(back.view(np.uint32), flat.view(np.uint32)), "decimal round trip"
    return [float(s) for s in out]


def tensor_entry(name, a):
    return {"name": name, "shape": list(a.shape), "data": values(a)}


def build(out_dir):
    cases = []

    def add(name, group):
        c = Case(name, group, np.random.default_rng([SEED, len(cases)]))
        cases.append(c)
        return c

    for make in [conv_cases, fused_cases, activation_cases, binary_cases, shape_cases,
                 matrix_cases]:
        make(add)
    os.makedirs(out_dir, exist_ok=True)
    so = ort.SessionOptions()
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    so.log_severity_level = 3  # the initializers-as-inputs case warns by design
    manifest = []
    def run(model, names, feeds):
        sess = ort.InferenceSession(model.SerializeToString(), so, providers=["CPUExecutionProvider"])
        return sess.run(names, feeds)

    for c in cases:
        names = c.outputs
        shapes = [list(r.shape) for r in run(c.model(), names, c.feeds)]
        model = c.model(shapes)
        path = f"{c.name}.onnx"
        onnx.save(model, os.path.join(out_dir, path))
        results = run(model, names, c.feeds)
        manifest.append({
            "name": c.name,
            "group": c.group,
            "model": path,
            "ops": [n.op_type for n in c.nodes],
            "inputs": [tensor_entry(i.name, c.feeds[i.name]) for i in c.inputs],
            "outputs": [tensor_entry(n, r) for n, r in zip(names, results)],
        })
    info = {
        "generator": "scripts/onnx_op_reference.py",
        "onnx": onnx.__version__,
        "onnxruntime": ort.__version__,
        "numpy": np.__version__,
        "seed": SEED,
        "cases": manifest,
    }
    with open(os.path.join(out_dir, "cases.json"), "w") as f:
        json.dump(info, f, separators=(",", ":"))
        f.write("\n")
    print(f"{len(cases)} cases written to {out_dir}", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: onnx_op_reference.py OUT_DIR")
    build(sys.argv[1])
