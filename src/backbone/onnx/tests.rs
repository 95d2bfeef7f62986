//! Unit tests of the ONNX reader: hand-encoded protobuf messages, and the NanoTrack v2 files when
//! present.

use super::*;

/// A tiny protobuf encoder for hand-built test messages.
#[derive(Default, Clone)]
struct Enc(Vec<u8>);

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let b = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(b);
            return;
        }
        out.push(b | 0x80);
    }
}

impl Enc {
    fn key(mut self, field: u64, wire: u64) -> Self {
        put_varint(&mut self.0, (field << 3) | wire);
        self
    }
    fn varint(self, field: u64, v: u64) -> Self {
        let mut e = self.key(field, 0);
        put_varint(&mut e.0, v);
        e
    }
    fn int(self, field: u64, v: i64) -> Self {
        self.varint(field, v as u64)
    }
    fn bytes(self, field: u64, b: &[u8]) -> Self {
        let mut e = self.key(field, 2);
        put_varint(&mut e.0, b.len() as u64);
        e.0.extend_from_slice(b);
        e
    }
    fn str(self, field: u64, s: &str) -> Self {
        self.bytes(field, s.as_bytes())
    }
    fn msg(self, field: u64, m: Enc) -> Self {
        self.bytes(field, &m.0)
    }
    fn f32(self, field: u64, v: f32) -> Self {
        let mut e = self.key(field, 5);
        e.0.extend_from_slice(&v.to_le_bytes());
        e
    }
    fn fixed64(self, field: u64, v: u64) -> Self {
        let mut e = self.key(field, 1);
        e.0.extend_from_slice(&v.to_le_bytes());
        e
    }
    fn packed_ints(self, field: u64, vs: &[i64]) -> Self {
        let mut p = Vec::new();
        for &v in vs {
            put_varint(&mut p, v as u64);
        }
        self.bytes(field, &p)
    }
    fn unpacked_ints(self, field: u64, vs: &[i64]) -> Self {
        vs.iter().fold(self, |e, &v| e.int(field, v))
    }
    fn packed_f32(self, field: u64, vs: &[f32]) -> Self {
        let p: Vec<u8> = vs.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.bytes(field, &p)
    }
    fn unpacked_f32(self, field: u64, vs: &[f32]) -> Self {
        vs.iter().fold(self, |e, &v| e.f32(field, v))
    }
    /// Unknown fields of every skippable wire type.
    fn junk(self) -> Self {
        self.varint(1000, u64::MAX)
            .fixed64(1001, 7)
            .bytes(1002, &[0xff, 0x00, 0x80])
            .f32(1003, 1.5)
    }
}

fn e() -> Enc {
    Enc::default()
}

fn parse(bytes: &[u8]) -> Result<Graph> {
    parse_model(Bytes::copy_from_slice(bytes))
}

/// A model holding `graph`, after an `ir_version` and other top-level fields.
fn model(graph: Enc) -> Vec<u8> {
    e().varint(1, 8).str(2, "test").msg(7, graph).0
}

fn raw_f32_tensor(name: &str, dims: &[i64], vs: &[f32]) -> Enc {
    let raw: Vec<u8> = vs.iter().flat_map(|v| v.to_le_bytes()).collect();
    e().packed_ints(1, dims)
        .varint(2, DT_FLOAT as u64)
        .str(8, name)
        .bytes(9, &raw)
}

fn only_tensor(bytes: &[u8]) -> Result<TensorData> {
    let mut g = parse(bytes)?;
    assert_eq!(g.initializers.len(), 1);
    Ok(g.initializers.remove(0))
}

fn tensor_model(t: Enc) -> Vec<u8> {
    model(e().msg(5, t))
}

#[test]
fn node_with_every_attribute_kind() {
    let attr_t = raw_f32_tensor("k", &[2], &[0.5, -2.0]);
    let node = e()
        .str(1, "x")
        .str(1, "w")
        .str(1, "")
        .str(2, "y")
        .str(3, "conv0")
        .str(4, "Conv")
        .str(7, "")
        .msg(
            5,
            e().str(1, "alpha").f32(2, 0.25).varint(20, AT_FLOAT as u64),
        )
        .msg(5, e().str(1, "group").int(3, -3).varint(20, AT_INT as u64))
        .msg(
            5,
            e().str(1, "min").int(3, i64::MIN).varint(20, AT_INT as u64),
        )
        .msg(
            5,
            e().str(1, "mode")
                .bytes(4, b"SAME_UPPER")
                .varint(20, AT_STRING as u64),
        )
        .msg(
            5,
            e().str(1, "value")
                .msg(5, attr_t)
                .varint(20, AT_TENSOR as u64),
        )
        .msg(
            5,
            e().str(1, "scales")
                .packed_f32(7, &[1.0, 2.5])
                .varint(20, AT_FLOATS as u64),
        )
        .msg(
            5,
            e().str(1, "coeffs")
                .unpacked_f32(7, &[3.0, -1.0])
                .varint(20, AT_FLOATS as u64),
        )
        .msg(
            5,
            e().str(1, "strides")
                .packed_ints(8, &[2, 2])
                .varint(20, AT_INTS as u64),
        )
        .msg(
            5,
            e().str(1, "pads")
                .unpacked_ints(8, &[1, -1, 0, 1])
                .varint(20, AT_INTS as u64),
        )
        // proto3-style writers omit zero values: the type decides.
        .msg(5, e().str(1, "zero").varint(20, AT_INT as u64))
        .msg(5, e().str(1, "empty").varint(20, AT_INTS as u64))
        // IR 0.0.1 style: no type field.
        .msg(5, e().str(1, "untyped").int(3, 9));
    let g = parse(&model(e().msg(1, node).str(2, "g"))).unwrap();
    assert_eq!(g.nodes.len(), 1);
    let n = &g.nodes[0];
    assert_eq!(n.op, "Conv");
    assert_eq!(n.name, "conv0");
    assert_eq!(n.domain, "");
    assert_eq!(n.inputs, ["x", "w", ""]);
    assert_eq!(n.outputs, ["y"]);
    assert_eq!(n.float("alpha"), Some(0.25));
    assert_eq!(n.int("group"), Some(-3));
    assert_eq!(n.int("min"), Some(i64::MIN));
    assert_eq!(n.attr("mode"), Some(&Attr::Bytes(b"SAME_UPPER".to_vec())));
    assert_eq!(
        n.attr("value"),
        Some(&Attr::Tensor(TensorData {
            name: "k".into(),
            dims: vec![2],
            data: Data::F32(vec![0.5, -2.0]),
        }))
    );
    assert_eq!(n.attr("scales"), Some(&Attr::Floats(vec![1.0, 2.5])));
    assert_eq!(n.attr("coeffs"), Some(&Attr::Floats(vec![3.0, -1.0])));
    assert_eq!(n.ints("strides"), Some(&[2i64, 2][..]));
    assert_eq!(n.ints("pads"), Some(&[1i64, -1, 0, 1][..]));
    assert_eq!(n.int("zero"), Some(0));
    assert_eq!(n.ints("empty"), Some(&[][..]));
    assert_eq!(n.int("untyped"), Some(9));
    // Wrong kind or absent: None.
    assert_eq!(n.int("strides"), None);
    assert_eq!(n.float("missing"), None);
    assert_eq!(n.attrs.len(), 12);
}

#[test]
fn graph_lists_inputs_outputs_and_initializers() {
    let g = e()
        .msg(11, e().str(1, "input").msg(2, e().junk()))
        .msg(11, e().str(1, "w"))
        .msg(12, e().str(1, "output"))
        .msg(5, raw_f32_tensor("w", &[1], &[4.0]));
    let g = parse(&model(g)).unwrap();
    assert_eq!(g.inputs, ["input", "w"]);
    assert_eq!(g.outputs, ["output"]);
    assert_eq!(g.initializer("w").map(|t| t.data.len()), Some(1));
    assert!(g.initializer("x").is_none());
}

#[test]
fn raw_data_float_tensor() {
    let vs: Vec<f32> = (0..24).map(|i| i as f32 * 0.5 - 3.0).collect();
    let t = only_tensor(&tensor_model(raw_f32_tensor("w", &[2, 3, 2, 2], &vs))).unwrap();
    assert_eq!(t.name, "w");
    assert_eq!(t.dims, [2, 3, 2, 2]);
    assert_eq!(t.data, Data::F32(vs));
}

#[test]
fn float_data_packed_and_unpacked() {
    let packed = e()
        .unpacked_ints(1, &[2, 2])
        .varint(2, DT_FLOAT as u64)
        .packed_f32(4, &[1.0, 2.0, 3.0, f32::MIN_POSITIVE])
        .str(8, "p");
    let t = only_tensor(&tensor_model(packed)).unwrap();
    assert_eq!(t.dims, [2, 2]);
    assert_eq!(t.data, Data::F32(vec![1.0, 2.0, 3.0, f32::MIN_POSITIVE]));

    let unpacked = e()
        .int(1, 3)
        .varint(2, DT_FLOAT as u64)
        .unpacked_f32(4, &[-1.0, 0.0, 1.0]);
    let t = only_tensor(&tensor_model(unpacked)).unwrap();
    assert_eq!(t.name, "");
    assert_eq!(t.data, Data::F32(vec![-1.0, 0.0, 1.0]));
}

#[test]
fn int64_and_int32_tensors() {
    let shape = [1i64, -1, 256, i64::MIN];
    let raw: Vec<u8> = shape.iter().flat_map(|v| v.to_le_bytes()).collect();
    let t = e()
        .int(1, 4)
        .varint(2, DT_INT64 as u64)
        .str(8, "shape")
        .bytes(9, &raw);
    let t = only_tensor(&tensor_model(t)).unwrap();
    assert_eq!(t.dims, [4]);
    assert_eq!(t.data, Data::I64(shape.to_vec()));

    let t = e()
        .packed_ints(1, &[3])
        .varint(2, DT_INT64 as u64)
        .packed_ints(7, &[5, -6, 7]);
    assert_eq!(
        only_tensor(&tensor_model(t)).unwrap().data,
        Data::I64(vec![5, -6, 7])
    );

    // INT32 in int32_data (negative values are sign-extended 10-byte varints) and raw.
    let t = e()
        .packed_ints(1, &[2])
        .varint(2, DT_INT32 as u64)
        .unpacked_ints(5, &[-2, 70000]);
    assert_eq!(
        only_tensor(&tensor_model(t)).unwrap().data,
        Data::I64(vec![-2, 70000])
    );
    let raw: Vec<u8> = [-5i32, 9].iter().flat_map(|v| v.to_le_bytes()).collect();
    let t = e()
        .packed_ints(1, &[2])
        .varint(2, DT_INT32 as u64)
        .bytes(9, &raw);
    assert_eq!(
        only_tensor(&tensor_model(t)).unwrap().data,
        Data::I64(vec![-5, 9])
    );
}

#[test]
fn scalar_and_empty_tensors() {
    // No dims: a scalar with one element.
    let t = only_tensor(&tensor_model(raw_f32_tensor("s", &[], &[7.0]))).unwrap();
    assert!(t.dims.is_empty());
    assert_eq!(t.data, Data::F32(vec![7.0]));
    // A zero dimension: no elements, no data.
    let t = e().packed_ints(1, &[0, 3]).varint(2, DT_INT64 as u64);
    let t = only_tensor(&tensor_model(t)).unwrap();
    assert_eq!(t.dims, [0, 3]);
    assert!(t.data.is_empty());
}

#[test]
fn unknown_fields_are_skipped() {
    let attr = e()
        .junk()
        .str(1, "axis")
        .junk()
        .int(3, 1)
        .varint(20, AT_INT as u64);
    let node = e().junk().str(4, "Concat").msg(5, attr).junk().str(2, "y");
    let tensor = raw_f32_tensor("w", &[1], &[2.0]).junk().varint(12345, 1);
    let graph = e()
        .junk()
        .msg(1, node)
        .junk()
        .msg(5, tensor)
        .str(13, "doc")
        .junk();
    let bytes = e()
        .junk()
        .varint(1, 7)
        .msg(8, e().str(1, "").int(2, 14))
        .msg(7, graph)
        .junk()
        .0;
    let g = parse(&bytes).unwrap();
    assert_eq!(g.nodes[0].op, "Concat");
    assert_eq!(g.nodes[0].int("axis"), Some(1));
    assert_eq!(g.nodes[0].outputs, ["y"]);
    assert_eq!(g.initializers[0].data, Data::F32(vec![2.0]));
}

#[test]
fn repeated_graph_fields_merge() {
    let bytes = [
        model(e().msg(1, e().str(4, "A"))),
        e().msg(7, e().msg(1, e().str(4, "B"))).0,
    ]
    .concat();
    let g = parse(&bytes).unwrap();
    let ops: Vec<&str> = g.nodes.iter().map(|n| n.op.as_str()).collect();
    assert_eq!(ops, ["A", "B"]);
}

fn sample_model() -> Vec<u8> {
    let node = e()
        .str(1, "x")
        .str(2, "y")
        .str(4, "Conv")
        .msg(
            5,
            e().str(1, "strides")
                .packed_ints(8, &[2, 2])
                .varint(20, AT_INTS as u64),
        )
        .msg(
            5,
            e().str(1, "eps").f32(2, 1e-5).varint(20, AT_FLOAT as u64),
        );
    model(
        e().msg(1, node)
            .msg(5, raw_f32_tensor("w", &[2, 2], &[1.0, 2.0, 3.0, 4.0]))
            .msg(11, e().str(1, "x"))
            .msg(12, e().str(1, "y")),
    )
}

#[test]
fn truncated_input_errors() {
    let bytes = sample_model();
    assert!(parse(&bytes).is_ok());
    // The graph is the last top-level field: every strict prefix fails, none panics.
    for n in 0..bytes.len() {
        let err = parse(&bytes[..n]).unwrap_err();
        assert!(
            matches!(err, OnnxError::Decode(_) | OnnxError::MissingGraph),
            "prefix {n}: {err}"
        );
    }
    // A length prefix far past the end (and past usize) is reported, not allocated.
    let mut huge = vec![(7 << 3) | 2];
    put_varint(&mut huge, u64::MAX);
    let err = parse(&huge).unwrap_err();
    assert!(matches!(err, OnnxError::Decode(_)), "{err}");
    let err = parse(&bytes[..bytes.len() - 1]).unwrap_err();
    let text = err.to_string();
    assert!(text.starts_with("not a readable ONNX model: "), "{text}");
    // prost names the path of fields being decoded.
    assert!(text.contains("ModelProto.graph"), "{text}");
}

/// `bytes` fails to decode, with a message containing each of `words`.
fn assert_decode_error(bytes: &[u8], words: &[&str]) {
    match parse(bytes) {
        Err(err @ OnnxError::Decode(_)) => {
            let text = err.to_string();
            for w in words {
                assert!(text.contains(w), "{text} lacks {w}");
            }
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn overlong_varints_error() {
    // 11 bytes with the continuation bit.
    let mut bytes = vec![0x08];
    bytes.extend([0xff; 10]);
    bytes.push(0x01);
    assert_decode_error(&bytes, &["varint"]);
    // 10 bytes whose last one sets bits past 63.
    let mut bytes = vec![0x08];
    bytes.extend([0xff; 9]);
    bytes.push(0x02);
    assert_decode_error(&bytes, &["varint"]);
    // The same in a packed list inside a tensor.
    let mut packed = vec![0xffu8; 11];
    packed.push(0);
    let t = e().bytes(1, &packed).varint(2, DT_INT64 as u64);
    assert_decode_error(&tensor_model(t), &["TensorProto.dims", "varint"]);
}

#[test]
fn malformed_messages_error() {
    // An unterminated group, a stray end of group, invalid wire types, field number 0.
    for bytes in [&[0x0b][..], &[0x0c], &[0x0e], &[0x0f], &[0x00, 0x00]] {
        assert_decode_error(bytes, &[]);
    }
    // A known field with the wrong wire type.
    let bytes = model(e().msg(1, e().int(4, 3)));
    assert_decode_error(&bytes, &["NodeProto.op_type", "wire type"]);
    assert_decode_error(&e().int(7, 1).0, &["ModelProto.graph"]);
    // Bad UTF-8.
    let bytes = model(e().msg(1, e().bytes(4, &[0x43, 0xff])));
    assert_decode_error(&bytes, &["NodeProto.op_type", "UTF-8"]);
    // Packed floats not a multiple of 4.
    let t = e().varint(2, DT_FLOAT as u64).bytes(4, &[0, 0, 0]);
    assert_decode_error(&tensor_model(t), &["TensorProto.float_data"]);
    // No graph.
    assert!(matches!(parse(&[]), Err(OnnxError::MissingGraph)));
    assert!(matches!(
        parse(&e().varint(1, 8).0),
        Err(OnnxError::MissingGraph)
    ));
}

#[test]
fn non_onnx_files_error() {
    let text = b"ir_version: 8\ngraph { node { op_type: \"Relu\" } }\n";
    let png = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x02\0\0\0";
    let jpeg = b"\xff\xd8\xff\xe0\0\x10JFIF\0\x01\x01\0\0\x01\0\x01\0\0";
    for bytes in [&text[..], png, jpeg] {
        let err = parse(bytes).unwrap_err();
        assert!(
            matches!(err, OnnxError::Decode(_) | OnnxError::MissingGraph),
            "{err}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.onnx");
    std::fs::write(&path, text).unwrap();
    assert!(read_model(&path).is_err());
}

#[test]
fn bad_tensors_error() {
    let err = |t: Enc| parse(&tensor_model(t)).unwrap_err();
    // raw_data one float short.
    let e1 = err(raw_f32_tensor("w", &[2, 2], &[1.0, 2.0, 3.0]));
    assert!(
        matches!(
            e1,
            OnnxError::RawDataLength {
                expected: 16,
                got: 12,
                ..
            }
        ),
        "{e1}"
    );
    assert!(e1.to_string().contains("'w'"), "{e1}");
    let e2 = err(raw_f32_tensor("n", &[2, -1], &[]));
    assert!(matches!(e2, OnnxError::NegativeDim { dim: -1, .. }), "{e2}");
    let e3 = err(e().packed_ints(1, &[1]).varint(2, 11).str(8, "d"));
    assert!(
        matches!(e3, OnnxError::UnsupportedDataType { data_type: 11, .. }),
        "{e3}"
    );
    assert!(e3.to_string().contains("DOUBLE"), "{e3}");
    // Element count overflows usize.
    let e4 = err(raw_f32_tensor("big", &[i64::MAX, i64::MAX, 4], &[]));
    assert!(matches!(e4, OnnxError::TooManyElements { .. }), "{e4}");
    // Huge dims and no data: a count mismatch, no allocation.
    let e5 = err(e().packed_ints(1, &[1 << 40]).varint(2, DT_FLOAT as u64));
    assert!(matches!(e5, OnnxError::DataCount { got: 0, .. }), "{e5}");
    let e6 = err(e()
        .packed_ints(1, &[2])
        .varint(2, DT_INT64 as u64)
        .packed_ints(7, &[1]));
    assert!(
        matches!(
            e6,
            OnnxError::DataCount {
                expected: 2,
                got: 1,
                ..
            }
        ),
        "{e6}"
    );
    let e7 = err(raw_f32_tensor("c", &[1], &[1.0]).packed_f32(4, &[1.0]));
    assert!(matches!(e7, OnnxError::ConflictingData { .. }), "{e7}");
    let e8 = err(raw_f32_tensor("x", &[1], &[1.0]).varint(14, 1));
    assert!(matches!(e8, OnnxError::ExternalData { .. }), "{e8}");
}

#[test]
fn bad_attributes_error() {
    let err = |a: Enc| parse(&model(e().msg(1, e().msg(5, a)))).unwrap_err();
    let e1 = err(e().str(1, "body").msg(6, e()).varint(20, 5));
    assert!(
        matches!(e1, OnnxError::UnsupportedAttribute { attr_type: 5, .. }),
        "{e1}"
    );
    assert!(e1.to_string().contains("GRAPH"), "{e1}");
    let e2 = err(e().str(1, "value").varint(20, AT_TENSOR as u64));
    assert!(
        matches!(e2, OnnxError::MissingAttributeValue { .. }),
        "{e2}"
    );
    let e3 = err(e().str(1, "nothing"));
    assert!(matches!(
        e3,
        OnnxError::MissingAttributeValue { attr_type: 0, .. }
    ));
}

#[test]
fn corrupted_inputs_never_panic() {
    let bytes = sample_model();
    // xorshift: deterministic byte flips, insertions and cuts.
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    for _ in 0..20_000 {
        let mut b = bytes.clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() as usize) % b.len();
            match next() % 3 {
                0 => b[i] = next() as u8,
                1 => b.insert(i, next() as u8),
                _ => b.truncate(i.max(1)),
            }
        }
        let _ = parse(&b);
    }
}

/// The NanoTrack v2 file `name`, from `ROTRACK_MODELS` (the folder itself or a root holding
/// `nanotrackv2/`), else the shared default; `None`, with a message, when absent.
fn model_file(name: &str) -> Option<PathBuf> {
    let candidates: Vec<PathBuf> = match std::env::var_os("ROTRACK_MODELS") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            vec![dir.join(name), dir.join("nanotrackv2").join(name)]
        }
        None => vec![PathBuf::from("/work/shared/models/nanotrackv2").join(name)],
    };
    let found = candidates.iter().find(|p| p.is_file()).cloned();
    if found.is_none() {
        eprintln!(
            "SKIPPED: {} absent (set ROTRACK_MODELS)",
            candidates[0].display()
        );
    }
    found
}

fn f32_count(g: &Graph) -> usize {
    g.initializers
        .iter()
        .map(|t| match &t.data {
            Data::F32(v) => v.len(),
            Data::I64(_) => 0,
        })
        .sum()
}

fn i64_count(g: &Graph) -> usize {
    g.initializers
        .iter()
        .map(|t| match &t.data {
            Data::I64(v) => v.len(),
            Data::F32(_) => 0,
        })
        .sum()
}

#[test]
fn reads_nanotrack_backbone() {
    let Some(path) = model_file("nanotrack_backbone_sim.onnx") else {
        return;
    };
    let bytes = Bytes::from(std::fs::read(&path).unwrap());
    let len = bytes.len();
    let start = std::time::Instant::now();
    let g = parse_model(bytes).unwrap();
    eprintln!(
        "parsed {} ({len} bytes) in {:?}",
        path.display(),
        start.elapsed()
    );
    assert_eq!(g.nodes.len(), 92);
    let first = &g.nodes[0];
    assert_eq!(first.op, "Conv");
    let w = g.initializer(&first.inputs[1]).unwrap();
    assert_eq!(w.dims, [16, 3, 3, 3]);
    assert_eq!(w.data.len(), 16 * 3 * 3 * 3);
    assert_eq!(first.ints("strides"), Some(&[2i64, 2][..]));
    assert_eq!(first.int("group"), Some(1));
    // 188 238 elements in all: 188 208 f32 weights and 30 i64 in the 10 Reshape shapes.
    assert_eq!(f32_count(&g), 188_208);
    assert_eq!(i64_count(&g), 30);
    assert_eq!(g.initializers.len(), 82);
    let shape = g
        .initializer("/features/features.1/conv/conv.3/Constant_1_output_0")
        .unwrap();
    assert_eq!(shape.data, Data::I64(vec![1, 16, 1, 1]));
    assert!(g.inputs.iter().any(|i| i == "input"));
    assert_eq!(g.outputs, ["output"]);
    // Every node input is a graph input, an initializer or an earlier node's output.
    let mut known: std::collections::HashSet<&str> = g.inputs.iter().map(String::as_str).collect();
    known.extend(g.initializers.iter().map(|t| t.name.as_str()));
    for n in &g.nodes {
        for i in n.inputs.iter().filter(|i| !i.is_empty()) {
            assert!(known.contains(i.as_str()), "{} reads unknown {i}", n.name);
        }
        known.extend(n.outputs.iter().map(String::as_str));
    }
}

#[test]
fn reads_nanotrack_head() {
    let Some(path) = model_file("nanotrack_head_sim.onnx") else {
        return;
    };
    let g = read_model(&path).unwrap();
    assert_eq!(g.nodes.len(), 65);
    let inputs: Vec<&str> = g
        .inputs
        .iter()
        .map(String::as_str)
        .filter(|i| g.initializer(i).is_none())
        .collect();
    assert_eq!(inputs, ["input1", "input2"]);
    assert_eq!(g.outputs, ["output1", "output2"]);
    assert_eq!(f32_count(&g), 142_024);
    assert_eq!(i64_count(&g), 7);
    // Two scalar (dimensionless) f32 constants.
    let scalars = g.initializers.iter().filter(|t| t.dims.is_empty()).count();
    assert_eq!(scalars, 2);
}

#[test]
fn missing_file_names_the_path() {
    let err = read_model(Path::new("/nonexistent/dir/model.onnx")).unwrap_err();
    assert!(matches!(err, OnnxError::Io { .. }));
    assert!(
        err.to_string().contains("/nonexistent/dir/model.onnx"),
        "{err}"
    );
}
