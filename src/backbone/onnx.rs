//! Reads the parts of an ONNX file the NanoTrack networks need: nodes, attributes, initializers
//! and the graph's input and output names, decoded with prost (`proto`) and checked here.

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
mod tests;
