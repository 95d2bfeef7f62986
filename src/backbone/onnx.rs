//! Reads the parts of an ONNX file the NanoTrack networks need: nodes, attributes, initializers
//! and the graph's input and output names, decoded with prost ([`proto`]) and checked here.

mod proto;

use std::path::{Path, PathBuf};

use bytes::Bytes;
use prost::Message;

/// `TensorProto.DataType` values this reader decodes.
const DT_FLOAT: i32 = 1;
const DT_INT32: i32 = 6;
const DT_INT64: i32 = 7;

/// `TensorProto.DataLocation` of data kept in another file.
const DL_EXTERNAL: i32 = 1;

/// `AttributeProto.AttributeType` values this reader decodes.
const AT_UNDEFINED: i32 = 0;
const AT_FLOAT: i32 = 1;
const AT_INT: i32 = 2;
const AT_STRING: i32 = 3;
const AT_TENSOR: i32 = 4;
const AT_FLOATS: i32 = 6;
const AT_INTS: i32 = 7;

/// The element values of a tensor, in row-major order.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    /// `FLOAT` elements.
    F32(Vec<f32>),
    /// `INT64` elements, and `INT32` ones widened to 64 bits.
    I64(Vec<i64>),
}

impl Data {
    /// Number of elements.
    pub fn len(&self) -> usize {
        match self {
            Data::F32(v) => v.len(),
            Data::I64(v) => v.len(),
        }
    }

    /// Whether there are no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A tensor value: a graph initializer or the value of a tensor attribute.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorData {
    /// The tensor's name (may be empty for an attribute's tensor).
    pub name: String,
    /// The shape, outermost first; empty for a scalar.
    pub dims: Vec<usize>,
    /// The elements; always as many as the product of `dims` (1 for a scalar).
    pub data: Data,
}

/// The value of a node attribute.
#[derive(Debug, Clone, PartialEq)]
pub enum Attr {
    /// A single float (`f`).
    Float(f32),
    /// A single integer (`i`).
    Int(i64),
    /// A list of floats (`floats`).
    Floats(Vec<f32>),
    /// A list of integers (`ints`).
    Ints(Vec<i64>),
    /// A byte string (`s`), usually UTF-8 text such as an `auto_pad` mode.
    Bytes(Vec<u8>),
    /// A tensor (`t`), e.g. a `Constant` node's value.
    Tensor(TensorData),
}

/// One operator of the graph.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The node's name (may be empty).
    pub name: String,
    /// The operator type, e.g. `Conv`.
    pub op: String,
    /// The operator's domain; empty for the default `ai.onnx` domain.
    pub domain: String,
    /// Names of the input values, in order; an empty name marks an omitted optional input.
    pub inputs: Vec<String>,
    /// Names of the output values, in order.
    pub outputs: Vec<String>,
    /// Attributes in file order, as `(name, value)`.
    pub attrs: Vec<(String, Attr)>,
}

impl Node {
    /// The first attribute called `name`, if any.
    pub fn attr(&self, name: &str) -> Option<&Attr> {
        self.attrs.iter().find(|(n, _)| n == name).map(|(_, a)| a)
    }

    /// The attribute `name` if it is a single integer.
    pub fn int(&self, name: &str) -> Option<i64> {
        match self.attr(name) {
            Some(Attr::Int(v)) => Some(*v),
            _ => None,
        }
    }

    /// The attribute `name` if it is a list of integers.
    pub fn ints(&self, name: &str) -> Option<&[i64]> {
        match self.attr(name) {
            Some(Attr::Ints(v)) => Some(v),
            _ => None,
        }
    }

    /// The attribute `name` if it is a single float.
    pub fn float(&self, name: &str) -> Option<f32> {
        match self.attr(name) {
            Some(Attr::Float(v)) => Some(*v),
            _ => None,
        }
    }
}

/// The model's main graph.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Graph {
    /// The nodes in file order (topologically sorted in a valid model).
    pub nodes: Vec<Node>,
    /// The constant tensors (weights, shapes).
    pub initializers: Vec<TensorData>,
    /// Names of the graph inputs, as listed; older files also list initializers here.
    pub inputs: Vec<String>,
    /// Names of the graph outputs.
    pub outputs: Vec<String>,
}

impl Graph {
    /// The initializer called `name`, if any.
    pub fn initializer(&self, name: &str) -> Option<&TensorData> {
        self.initializers.iter().find(|t| t.name == name)
    }
}

/// Why an ONNX file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    /// The file could not be read.
    #[error("cannot read ONNX file {}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The bytes are not a well-formed protobuf `ModelProto` (truncated, corrupted, not ONNX):
    /// prost's message names the field being decoded and what was wrong.
    #[error("not a readable ONNX model: {0}")]
    Decode(#[from] prost::DecodeError),
    /// A tensor's element type is not FLOAT, INT32 or INT64.
    #[error("tensor '{tensor}' has unsupported data type {data_type} ({})", data_type_name(*.data_type))]
    UnsupportedDataType {
        /// The tensor's name.
        tensor: String,
        /// The `TensorProto.DataType` value.
        data_type: i64,
    },
    /// A tensor's data lives in a separate file.
    #[error("tensor '{tensor}' keeps its data in an external file, which is not supported")]
    ExternalData {
        /// The tensor's name.
        tensor: String,
    },
    /// A tensor has a negative dimension.
    #[error("tensor '{tensor}' has negative dimension {dim}")]
    NegativeDim {
        /// The tensor's name.
        tensor: String,
        /// The dimension.
        dim: i64,
    },
    /// A tensor's element count or byte size does not fit in `usize`.
    #[error("tensor '{tensor}' has dims {dims:?} whose size overflows")]
    TooManyElements {
        /// The tensor's name.
        tensor: String,
        /// The dimensions as stored.
        dims: Vec<i64>,
    },
    /// A tensor's `raw_data` is not exactly the size its dims and type need.
    #[error("tensor '{tensor}' has {got} bytes of raw_data, its dims {dims:?} need {expected}")]
    RawDataLength {
        /// The tensor's name.
        tensor: String,
        /// The dimensions.
        dims: Vec<usize>,
        /// Bytes needed.
        expected: usize,
        /// Bytes found.
        got: usize,
    },
    /// A tensor's typed data list does not hold as many values as its dims need.
    #[error("tensor '{tensor}' holds {got} values in {field}, its dims {dims:?} need {expected}")]
    DataCount {
        /// The tensor's name.
        tensor: String,
        /// The field holding the values, e.g. `float_data`.
        field: &'static str,
        /// The dimensions.
        dims: Vec<usize>,
        /// Values needed.
        expected: usize,
        /// Values found.
        got: usize,
    },
    /// A tensor has both non-empty `raw_data` and a non-empty typed data list.
    #[error("tensor '{tensor}' has both raw_data and {field}")]
    ConflictingData {
        /// The tensor's name.
        tensor: String,
        /// The typed field, e.g. `float_data`.
        field: &'static str,
    },
    /// An attribute's type is one this reader does not decode (graphs, strings lists, ...).
    #[error("attribute '{name}' has unsupported type {attr_type} ({})", attr_type_name(*.attr_type))]
    UnsupportedAttribute {
        /// The attribute's name.
        name: String,
        /// The `AttributeProto.AttributeType` value.
        attr_type: i64,
    },
    /// An attribute has no value of its type (or, untyped, no value at all).
    #[error("attribute '{name}' of type {attr_type} ({}) has no value", attr_type_name(*.attr_type))]
    MissingAttributeValue {
        /// The attribute's name.
        name: String,
        /// The `AttributeProto.AttributeType` value (0 when absent).
        attr_type: i64,
    },
    /// The model has no graph.
    #[error("the model has no graph (ModelProto field 7)")]
    MissingGraph,
}

type Result<T> = std::result::Result<T, OnnxError>;

/// Reads the ONNX model in `path` (see [`parse_model`]).
pub fn read_model(path: &Path) -> Result<Graph> {
    let bytes = std::fs::read(path).map_err(|source| OnnxError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_model(Bytes::from(bytes))
}

/// Decodes a serialized `ModelProto` and returns its graph's nodes, initializers, inputs and
/// outputs; other fields are skipped, and tensors' `raw_data` is borrowed from `bytes` until it
/// is converted. Never panics: malformed input gives an error.
pub fn parse_model(bytes: Bytes) -> Result<Graph> {
    let graph = proto::ModelProto::decode(bytes)?
        .graph
        .ok_or(OnnxError::MissingGraph)?;
    let names = |values: Vec<proto::ValueInfoProto>| -> Vec<String> {
        values
            .into_iter()
            .map(|v| v.name.unwrap_or_default())
            .collect()
    };
    Ok(Graph {
        nodes: graph.node.into_iter().map(node).collect::<Result<_>>()?,
        initializers: graph
            .initializer
            .into_iter()
            .map(tensor)
            .collect::<Result<_>>()?,
        inputs: names(graph.input),
        outputs: names(graph.output),
    })
}

fn node(n: proto::NodeProto) -> Result<Node> {
    Ok(Node {
        name: n.name.unwrap_or_default(),
        op: n.op_type.unwrap_or_default(),
        domain: n.domain.unwrap_or_default(),
        inputs: n.input,
        outputs: n.output,
        attrs: n.attribute.into_iter().map(attr).collect::<Result<_>>()?,
    })
}

/// The attribute type of an IR 0.0.1 attribute, which has no `type`: that of whichever value
/// field is present.
fn untyped_kind(a: &proto::AttributeProto) -> Option<i32> {
    [
        (a.f.is_some(), AT_FLOAT),
        (a.i.is_some(), AT_INT),
        (a.s.is_some(), AT_STRING),
        (a.t.is_some(), AT_TENSOR),
        (!a.floats.is_empty(), AT_FLOATS),
        (!a.ints.is_empty(), AT_INTS),
    ]
    .into_iter()
    .find_map(|(present, kind)| present.then_some(kind))
}

fn attr(a: proto::AttributeProto) -> Result<(String, Attr)> {
    let kind = match a.r#type {
        Some(k) if k != AT_UNDEFINED => Some(k),
        _ => untyped_kind(&a),
    };
    let name = a.name.unwrap_or_default();
    let Some(kind) = kind else {
        return Err(OnnxError::MissingAttributeValue {
            name,
            attr_type: AT_UNDEFINED.into(),
        });
    };
    // Absent scalar and list fields take their protobuf defaults (0, empty).
    let value = match kind {
        AT_FLOAT => Attr::Float(a.f.unwrap_or(0.0)),
        AT_INT => Attr::Int(a.i.unwrap_or(0)),
        AT_STRING => Attr::Bytes(a.s.unwrap_or_default()),
        AT_FLOATS => Attr::Floats(a.floats),
        AT_INTS => Attr::Ints(a.ints),
        AT_TENSOR => match a.t {
            Some(t) => Attr::Tensor(tensor(t)?),
            None => {
                return Err(OnnxError::MissingAttributeValue {
                    name,
                    attr_type: kind.into(),
                });
            }
        },
        _ => {
            return Err(OnnxError::UnsupportedAttribute {
                name,
                attr_type: kind.into(),
            });
        }
    };
    Ok((name, value))
}

fn tensor(t: proto::TensorProto) -> Result<TensorData> {
    let name = t.name.unwrap_or_default();
    if !t.external_data.is_empty() || t.data_location == Some(DL_EXTERNAL) {
        return Err(OnnxError::ExternalData { tensor: name });
    }
    let (dims, count) = shape(&name, &t.dims)?;
    let data_type = t.data_type.unwrap_or(0);
    let (elem_size, field, typed_len) = match data_type {
        DT_FLOAT => (4, "float_data", t.float_data.len()),
        DT_INT32 => (4, "int32_data", t.int32_data.len()),
        DT_INT64 => (8, "int64_data", t.int64_data.len()),
        _ => {
            return Err(OnnxError::UnsupportedDataType {
                tensor: name,
                data_type: data_type.into(),
            });
        }
    };
    // An empty raw_data beside typed values is an unset field written out.
    let data = match t.raw_data.filter(|b| !b.is_empty() || typed_len == 0) {
        Some(_) if typed_len != 0 => {
            return Err(OnnxError::ConflictingData {
                tensor: name,
                field,
            });
        }
        Some(raw) => {
            let expected = count
                .checked_mul(elem_size)
                .ok_or_else(|| overflow(&name, &t.dims))?;
            if raw.len() != expected {
                return Err(OnnxError::RawDataLength {
                    tensor: name,
                    dims,
                    expected,
                    got: raw.len(),
                });
            }
            raw_values(data_type, &raw)
        }
        None if typed_len != count => {
            return Err(OnnxError::DataCount {
                tensor: name,
                field,
                dims,
                expected: count,
                got: typed_len,
            });
        }
        None => match data_type {
            DT_FLOAT => Data::F32(t.float_data),
            DT_INT32 => Data::I64(t.int32_data.into_iter().map(i64::from).collect()),
            _ => Data::I64(t.int64_data),
        },
    };
    Ok(TensorData { name, dims, data })
}

/// The dims of tensor `name` as `usize`, and their product.
fn shape(name: &str, raw: &[i64]) -> Result<(Vec<usize>, usize)> {
    let mut dims = Vec::with_capacity(raw.len());
    for &d in raw {
        if d < 0 {
            return Err(OnnxError::NegativeDim {
                tensor: name.to_string(),
                dim: d,
            });
        }
        dims.push(usize::try_from(d).map_err(|_| overflow(name, raw))?);
    }
    let count = dims
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| overflow(name, raw))?;
    Ok((dims, count))
}

fn overflow(name: &str, dims: &[i64]) -> OnnxError {
    OnnxError::TooManyElements {
        tensor: name.to_string(),
        dims: dims.to_vec(),
    }
}

/// The little-endian elements of `raw` (whose length is a multiple of the element size).
fn raw_values(data_type: i32, raw: &[u8]) -> Data {
    match data_type {
        DT_FLOAT => Data::F32(
            raw.as_chunks::<4>()
                .0
                .iter()
                .map(|c| f32::from_le_bytes(*c))
                .collect(),
        ),
        DT_INT32 => Data::I64(
            raw.as_chunks::<4>()
                .0
                .iter()
                .map(|c| i64::from(i32::from_le_bytes(*c)))
                .collect(),
        ),
        _ => Data::I64(
            raw.as_chunks::<8>()
                .0
                .iter()
                .map(|c| i64::from_le_bytes(*c))
                .collect(),
        ),
    }
}

fn data_type_name(data_type: i64) -> &'static str {
    match data_type {
        0 => "UNDEFINED",
        1 => "FLOAT",
        2 => "UINT8",
        3 => "INT8",
        4 => "UINT16",
        5 => "INT16",
        6 => "INT32",
        7 => "INT64",
        8 => "STRING",
        9 => "BOOL",
        10 => "FLOAT16",
        11 => "DOUBLE",
        12 => "UINT32",
        13 => "UINT64",
        14 => "COMPLEX64",
        15 => "COMPLEX128",
        16 => "BFLOAT16",
        _ => "unknown",
    }
}

fn attr_type_name(attr_type: i64) -> &'static str {
    match attr_type {
        0 => "UNDEFINED",
        1 => "FLOAT",
        2 => "INT",
        3 => "STRING",
        4 => "TENSOR",
        5 => "GRAPH",
        6 => "FLOATS",
        7 => "INTS",
        8 => "STRINGS",
        9 => "TENSORS",
        10 => "GRAPHS",
        11 => "SPARSE_TENSOR",
        12 => "SPARSE_TENSORS",
        13 => "TYPE_PROTO",
        14 => "TYPE_PROTOS",
        _ => "unknown",
    }
}

#[cfg(test)]
mod tests {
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
        let mut known: std::collections::HashSet<&str> =
            g.inputs.iter().map(String::as_str).collect();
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
}
