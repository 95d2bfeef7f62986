#!/usr/bin/env python3
"""Reference test vector for tests/backbone_reference.rs: runs the NanoTrack v2 ONNX networks with
onnxruntime on a formula-generated input and stores a few output values and per-channel sums.

Usage (throwaway venv):
    python3 -m venv /tmp/ortvenv && /tmp/ortvenv/bin/pip install onnxruntime onnx numpy
    /tmp/ortvenv/bin/python scripts/backbone_reference.py ../shared/models/nanotrackv2 \
        > tests/data/backbone_reference.json
"""
import json
import sys

import numpy as np
import onnx
import onnxruntime as ort


def pattern(side):
    """The deterministic input image: integer formula, identical in Rust (see the test)."""
    c, i, j = np.meshgrid(np.arange(3), np.arange(side), np.arange(side), indexing="ij")
    return (((i * 7 + j * 13 + c * 50 + (i * j) % 31) % 256).astype(np.float32))[None]


def summary(a, sample_stride):
    a = a[0]
    flat = a.reshape(-1)
    return {
        "shape": list(a.shape),
        "channel_sums": [float(x) for x in a.reshape(a.shape[0], -1).astype(np.float64).sum(axis=1)],
        "sample_stride": sample_stride,
        "samples": [float(x) for x in flat[::sample_stride]],
    }


def main():
    d = sys.argv[1]
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    # The file declares a 255x255 input and fixed intermediate shapes; the 127 template goes through
    # the same weights, so drop the declared shapes (as tract's with_ignore_value_info does).
    model = onnx.load(f"{d}/nanotrack_backbone_sim.onnx")
    for dim in model.graph.input[0].type.tensor_type.shape.dim[2:]:
        dim.dim_param = "side"
    del model.graph.value_info[:]
    for o in model.graph.output:
        for dim in o.type.tensor_type.shape.dim[2:]:
            dim.dim_param = "cells"
    bb = ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])
    hd = ort.InferenceSession(f"{d}/nanotrack_head_sim.onnx", opts, providers=["CPUExecutionProvider"])
    z = bb.run(None, {"input": pattern(127)})[0]
    x = bb.run(None, {"input": pattern(255)})[0]
    cls, loc = hd.run(None, {"input1": z, "input2": x})
    out = {
        "generator": "scripts/backbone_reference.py, onnxruntime " + ort.__version__,
        "input": "v[c,i,j] = (7i + 13j + 50c + (i*j mod 31)) mod 256",
        "template": summary(z, 12),
        "search": summary(x, 48),
        "cls": summary(cls, 1),
        "loc": summary(loc, 2),
    }
    json.dump(out, sys.stdout, indent=0)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
