//! A small interpreter for the ONNX graphs of the NanoTrack networks: planned once for fixed
//! input shapes (shapes resolved, reshapes turned into views, an activation fused into the
//! convolution before it), then run any number of times on a reusable [`State`].

use std::collections::HashMap;

use super::kernels::{self, Act, ConvKind, ConvShape, Filter, Scratch};
use super::onnx::{Data, Graph, Node, TensorData};

/// Why a graph cannot be planned or run.
#[derive(Debug, thiserror::Error)]
pub enum GraphError {
    #[error("node {node} ({op}): {why}")]
    Unsupported {
        node: String,
        op: String,
        why: String,
    },
    #[error("input {name}: {why}")]
    Input { name: String, why: String },
    #[error("value {0} is used before it is computed")]
    Undefined(String),
}

/// Where a value's data lives: a buffer of the [`State`] or a constant of the [`Plan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Buffer(usize),
    Const(usize),
}

#[derive(Debug, Clone)]
struct Value {
    shape: Vec<usize>,
    slot: Slot,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BinOp {
    Add,
    Mul,
}

/// One step of a plan; its inputs and output are in [`Step`].
#[derive(Debug, Clone)]
enum Op {
    Conv {
        g: ConvShape,
        filter: Filter,
        kind: ConvKind,
    },
    Act(Act),
    /// `a ∘ b` where each value of `b` applies to `block` consecutive values of `a`
    /// (`block = 1`: same shapes).
    Binary {
        op: BinOp,
        block: usize,
        act: Act,
    },
    GlobalAverage {
        plane: usize,
    },
    /// `y (m × n) = alpha · x (m × k) · wᵀ + beta · bias`, `w` stored `(n, k)`.
    Gemm {
        w: Vec<f32>,
        bias: Vec<f32>,
        m: usize,
        k: usize,
        n: usize,
    },
    /// Batched `(m × k) · (k × n)`; a batch of 1 on either side is broadcast.
    MatMul {
        batch: usize,
        a_batch: usize,
        b_batch: usize,
        m: usize,
        k: usize,
        n: usize,
    },
    Transpose {
        shape: Vec<usize>,
        perm: Vec<usize>,
    },
}

#[derive(Debug, Clone)]
struct Step {
    op: Op,
    inputs: Vec<Slot>,
    output: usize,
}

/// A graph planned for fixed input shapes.
#[derive(Debug, Clone)]
pub struct Plan {
    steps: Vec<Step>,
    consts: Vec<Vec<f32>>,
    buffer_lens: Vec<usize>,
    inputs: Vec<(String, Vec<usize>, usize)>,
    outputs: Vec<(String, Vec<usize>, Slot)>,
}

/// The reusable buffers of one run of a [`Plan`] (one per thread that runs it).
#[derive(Debug)]
pub struct State {
    buffers: Vec<Vec<f32>>,
    work: Work,
}

/// The convolutions' scratch: one per half of a split convolution, and the input phases of a
/// dense one.
#[derive(Debug, Default)]
struct Work {
    scratch: [Scratch; 2],
    phases: kernels::InputPhases,
    /// Whether large convolutions split their output channels over two threads.
    split: bool,
}

/// Multiply-adds from which a convolution is split over two threads (a split costs a few
/// microseconds with a polling partner, [`crate::pool::with_partner`]). Harness, three sequences,
/// three interleaved rounds on a 2-core Zen 4, `nano-dsr` FPS: 2^20 199 / 189 / 197, 2^18
/// 227 / 219 / 238.
const SPLIT_MACS: usize = 1 << 18;

impl State {
    /// Makes every large convolution of later runs split its output channels in two halves
    /// computed with `rayon::join` (on the current rayon pool), or stops it. Each output value
    /// is computed the same way either way, so the results are identical.
    pub fn set_split(&mut self, split: bool) {
        self.work.split = split;
    }
}

fn numel(shape: &[usize]) -> usize {
    shape.iter().product()
}

fn f32_data(t: &TensorData) -> Option<&[f32]> {
    match &t.data {
        Data::F32(v) => Some(v),
        Data::I64(_) => None,
    }
}

/// Builds a plan node by node (the graph's nodes are in topological order).
struct Planner<'g> {
    graph: &'g Graph,
    inits: HashMap<&'g str, &'g TensorData>,
    values: HashMap<String, Value>,
    consts: Vec<Vec<f32>>,
    buffer_lens: Vec<usize>,
    steps: Vec<Step>,
    /// Consumers of each value name, over the whole graph (a fused value must have one).
    uses: HashMap<&'g str, usize>,
    /// Step that produced each buffer, if a convolution or an element-wise product or sum (an
    /// activation that follows may be fused into it).
    producer: HashMap<usize, usize>,
}

impl<'g> Planner<'g> {
    fn unsupported(node: &Node, why: impl Into<String>) -> GraphError {
        GraphError::Unsupported {
            node: node.name.clone(),
            op: node.op.clone(),
            why: why.into(),
        }
    }

    fn buffer(&mut self, len: usize) -> usize {
        self.buffer_lens.push(len);
        self.buffer_lens.len() - 1
    }

    /// The value named `name`: computed, or an f32 initializer (made a constant on first use).
    fn value(&mut self, name: &str) -> Result<Value, GraphError> {
        if let Some(v) = self.values.get(name) {
            return Ok(v.clone());
        }
        let t = self
            .inits
            .get(name)
            .ok_or_else(|| GraphError::Undefined(name.to_string()))?;
        let data = f32_data(t).ok_or_else(|| GraphError::Undefined(name.to_string()))?;
        self.consts.push(data.to_vec());
        let v = Value {
            shape: t.dims.clone(),
            slot: Slot::Const(self.consts.len() - 1),
        };
        self.values.insert(name.to_string(), v.clone());
        Ok(v)
    }

    fn init(&self, node: &Node, k: usize) -> Result<&'g TensorData, GraphError> {
        let name = node
            .inputs
            .get(k)
            .filter(|n| !n.is_empty())
            .ok_or_else(|| Self::unsupported(node, format!("input {k} is missing")))?;
        self.inits
            .get(name.as_str())
            .copied()
            .ok_or_else(|| Self::unsupported(node, format!("input {k} ({name}) is not constant")))
    }

    fn input(&mut self, node: &Node, k: usize) -> Result<Value, GraphError> {
        let name = node
            .inputs
            .get(k)
            .ok_or_else(|| Self::unsupported(node, format!("input {k} is missing")))?;
        self.value(name)
    }

    fn output_name(node: &Node) -> Result<&str, GraphError> {
        node.outputs
            .first()
            .map(String::as_str)
            .ok_or_else(|| Self::unsupported(node, "no output"))
    }

    /// Adds a step writing a new buffer of `shape` as the node's output.
    fn push(
        &mut self,
        node: &Node,
        op: Op,
        inputs: Vec<Slot>,
        shape: Vec<usize>,
    ) -> Result<(), GraphError> {
        let out = self.buffer(numel(&shape));
        if matches!(op, Op::Conv { .. } | Op::Binary { .. }) {
            self.producer.insert(out, self.steps.len());
        }
        self.steps.push(Step {
            op,
            inputs,
            output: out,
        });
        let name = Self::output_name(node)?.to_string();
        self.values.insert(
            name,
            Value {
                shape,
                slot: Slot::Buffer(out),
            },
        );
        Ok(())
    }

    fn plan_node(&mut self, node: &Node) -> Result<(), GraphError> {
        match node.op.as_str() {
            "Conv" => self.conv(node),
            "Relu" => self.act(node, Act::Relu),
            "HardSwish" => self.act(node, Act::HardSwish),
            "Sigmoid" => self.act(node, Act::Sigmoid),
            "Exp" => self.act(node, Act::Exp),
            "HardSigmoid" => {
                let a = node.float("alpha").unwrap_or(0.2);
                let b = node.float("beta").unwrap_or(0.5);
                self.act(node, Act::HardSigmoid(a, b))
            }
            "Clip" => {
                let bound = |k: usize, default: f32| -> Result<f32, GraphError> {
                    match node.inputs.get(k).filter(|n| !n.is_empty()) {
                        None => Ok(default),
                        Some(_) => {
                            let t = self.init(node, k)?;
                            f32_data(t).and_then(|d| d.first().copied()).ok_or_else(|| {
                                Self::unsupported(node, "bound is not an f32 scalar")
                            })
                        }
                    }
                };
                let (lo, hi) = (bound(1, f32::NEG_INFINITY)?, bound(2, f32::INFINITY)?);
                self.act(node, Act::Clip(lo, hi))
            }
            "Add" => self.binary(node, BinOp::Add),
            "Mul" => self.binary(node, BinOp::Mul),
            "GlobalAveragePool" => {
                let x = self.input(node, 0)?;
                if x.shape.len() < 3 {
                    return Err(Self::unsupported(
                        node,
                        format!("input shape {:?}", x.shape),
                    ));
                }
                let plane = numel(&x.shape[2..]);
                let mut shape = x.shape[..2].to_vec();
                shape.extend(std::iter::repeat_n(1, x.shape.len() - 2));
                self.push(node, Op::GlobalAverage { plane }, vec![x.slot], shape)
            }
            "Reshape" => self.reshape(node),
            "Gemm" => self.gemm(node),
            "MatMul" => self.matmul(node),
            "Transpose" => self.transpose(node),
            _ => Err(Self::unsupported(node, "operator not supported")),
        }
    }

    fn conv(&mut self, node: &Node) -> Result<(), GraphError> {
        let x = self.input(node, 0)?;
        let w = self.init(node, 1)?;
        let weights = f32_data(w).ok_or_else(|| Self::unsupported(node, "weights are not f32"))?;
        let [n, cin, h, wd] = x.shape[..] else {
            return Err(Self::unsupported(
                node,
                format!("input shape {:?}", x.shape),
            ));
        };
        let [cout, cin_g, kh, kw] = w.dims[..] else {
            return Err(Self::unsupported(
                node,
                format!("weight shape {:?}", w.dims),
            ));
        };
        let group = node.int("group").unwrap_or(1).max(1) as usize;
        let ints = |name: &str, default: Vec<i64>| -> Vec<i64> {
            node.ints(name).map(<[i64]>::to_vec).unwrap_or(default)
        };
        let strides = ints("strides", vec![1, 1]);
        let pads = ints("pads", vec![0; 4]);
        let dilations = ints("dilations", vec![1, 1]);
        if n != 1 || group == 0 || cin != cin_g * group || cout % group != 0 || kh == 0 || kw == 0 {
            return Err(Self::unsupported(
                node,
                format!("input {:?}, weights {:?}, group {group}", x.shape, w.dims),
            ));
        }
        if strides.len() != 2 || strides[0] != strides[1] || strides[0] < 1 {
            return Err(Self::unsupported(node, format!("strides {strides:?}")));
        }
        if dilations.iter().any(|&d| d != 1) || pads.len() != 4 || pads.iter().any(|&p| p < 0) {
            return Err(Self::unsupported(
                node,
                format!("pads {pads:?}, dilations {dilations:?}"),
            ));
        }
        if node
            .attr("auto_pad")
            .is_some_and(|a| !matches!(a, super::onnx::Attr::Bytes(b) if b == b"NOTSET"))
        {
            return Err(Self::unsupported(node, "auto_pad"));
        }
        let s = strides[0] as usize;
        let (pt, pl, pb, pr) = (
            pads[0] as usize,
            pads[1] as usize,
            pads[2] as usize,
            pads[3] as usize,
        );
        if h + pt + pb < kh || wd + pl + pr < kw {
            return Err(Self::unsupported(
                node,
                "kernel larger than the padded input",
            ));
        }
        let g = ConvShape {
            cin,
            h,
            w: wd,
            cout,
            oh: (h + pt + pb - kh) / s + 1,
            ow: (wd + pl + pr - kw) / s + 1,
            kh,
            kw,
            stride: s,
            pad_top: pt,
            pad_left: pl,
        };
        let kind = if group == 1 && kh == 1 && kw == 1 && s == 1 && pads.iter().all(|&p| p == 0) {
            ConvKind::Pointwise
        } else if group == cin && group == cout {
            ConvKind::Depthwise
        } else if group == 1 {
            ConvKind::General
        } else {
            return Err(Self::unsupported(
                node,
                format!("group {group} of {cin} channels"),
            ));
        };
        let bias = match node.inputs.get(2).filter(|n| !n.is_empty()) {
            Some(_) => f32_data(self.init(node, 2)?)
                .filter(|b| b.len() == cout)
                .ok_or_else(|| Self::unsupported(node, "bias"))?
                .to_vec(),
            None => vec![0.0; cout],
        };
        if weights.len() != cout * cin_g * kh * kw {
            return Err(Self::unsupported(node, "weight count"));
        }
        let packed = if kind == ConvKind::Pointwise {
            kernels::pack_rows(weights, cout, cin)
        } else {
            Vec::new()
        };
        let filter = Filter {
            packed,
            weights: weights.to_vec(),
            bias,
            act: Act::Identity,
        };
        let shape = vec![1, cout, g.oh, g.ow];
        self.push(node, Op::Conv { g, filter, kind }, vec![x.slot], shape)
    }

    fn act(&mut self, node: &Node, act: Act) -> Result<(), GraphError> {
        let x = self.input(node, 0)?;
        let name = node.inputs.first().map(String::as_str).unwrap_or("");
        let single_use = self.uses.get(name).copied() == Some(1)
            && !self.graph.outputs.iter().any(|o| o == name);
        if let (Slot::Buffer(b), true) = (x.slot, single_use)
            && let Some(&i) = self.producer.get(&b)
            && let Some(fused) = match &mut self.steps[i].op {
                Op::Conv { filter, .. } => Some(&mut filter.act),
                Op::Binary { act, .. } => Some(act),
                _ => None,
            }
            && *fused == Act::Identity
        {
            *fused = act;
            self.producer.remove(&b);
            let out = Self::output_name(node)?.to_string();
            self.values.insert(out, x);
            return Ok(());
        }
        self.push(node, Op::Act(act), vec![x.slot], x.shape.clone())
    }

    fn binary(&mut self, node: &Node, op: BinOp) -> Result<(), GraphError> {
        let (mut a, mut b) = (self.input(node, 0)?, self.input(node, 1)?);
        if numel(&b.shape) > numel(&a.shape) {
            std::mem::swap(&mut a, &mut b);
        }
        // b, left-padded with ones to a's rank, must equal a's leading dims then ones.
        let rank = a.shape.len();
        if b.shape.len() > rank {
            return Err(Self::unsupported(
                node,
                format!("shapes {:?}, {:?}", a.shape, b.shape),
            ));
        }
        let mut padded = vec![1; rank - b.shape.len()];
        padded.extend_from_slice(&b.shape);
        let lead = padded
            .iter()
            .zip(&a.shape)
            .position(|(p, q)| p != q)
            .unwrap_or(rank);
        let numel_b = numel(&b.shape);
        let ok = padded[lead..].iter().all(|&d| d == 1) || numel_b == 1;
        if !ok || numel_b == 0 {
            return Err(Self::unsupported(
                node,
                format!("broadcast of {:?} to {:?}", b.shape, a.shape),
            ));
        }
        let block = numel(&a.shape) / numel_b;
        let op = Op::Binary {
            op,
            block,
            act: Act::Identity,
        };
        self.push(node, op, vec![a.slot, b.slot], a.shape.clone())
    }

    fn reshape(&mut self, node: &Node) -> Result<(), GraphError> {
        let x = self.input(node, 0)?;
        let target = match &self.init(node, 1)?.data {
            Data::I64(v) => v.clone(),
            Data::F32(_) => return Err(Self::unsupported(node, "shape is not int64")),
        };
        let mut shape = Vec::with_capacity(target.len());
        let mut infer = None;
        for (i, &d) in target.iter().enumerate() {
            match d {
                0 => shape.push(
                    *x.shape
                        .get(i)
                        .ok_or_else(|| Self::unsupported(node, "0 past the input rank"))?,
                ),
                -1 if infer.is_none() => {
                    infer = Some(i);
                    shape.push(1);
                }
                d if d > 0 => shape.push(d as usize),
                _ => return Err(Self::unsupported(node, format!("target {target:?}"))),
            }
        }
        let total = numel(&x.shape);
        if let Some(i) = infer {
            let rest = numel(&shape);
            if rest == 0 || !total.is_multiple_of(rest) {
                return Err(Self::unsupported(
                    node,
                    format!("{:?} to {target:?}", x.shape),
                ));
            }
            shape[i] = total / rest;
        }
        if numel(&shape) != total {
            return Err(Self::unsupported(
                node,
                format!("{:?} to {target:?}", x.shape),
            ));
        }
        let out = Self::output_name(node)?.to_string();
        self.values.insert(
            out,
            Value {
                shape,
                slot: x.slot,
            },
        );
        Ok(())
    }

    fn gemm(&mut self, node: &Node) -> Result<(), GraphError> {
        let x = self.input(node, 0)?;
        let w = self.init(node, 1)?;
        let wd = f32_data(w).ok_or_else(|| Self::unsupported(node, "weights are not f32"))?;
        let alpha = node.float("alpha").unwrap_or(1.0);
        let beta = node.float("beta").unwrap_or(1.0);
        let trans_b = node.int("transB").unwrap_or(0) != 0;
        let [m, k] = x.shape[..] else {
            return Err(Self::unsupported(
                node,
                format!("input shape {:?}", x.shape),
            ));
        };
        if node.int("transA").unwrap_or(0) != 0 {
            return Err(Self::unsupported(node, "transA"));
        }
        let [r, c] = w.dims[..] else {
            return Err(Self::unsupported(
                node,
                format!("weight shape {:?}", w.dims),
            ));
        };
        let (kw, n) = if trans_b { (c, r) } else { (r, c) };
        if kw != k {
            return Err(Self::unsupported(
                node,
                format!("{:?} × {:?}", x.shape, w.dims),
            ));
        }
        // Stored (n, k), scaled by alpha.
        let wt: Vec<f32> = (0..n)
            .flat_map(|j| (0..k).map(move |i| (j, i)))
            .map(|(j, i)| {
                alpha
                    * if trans_b {
                        wd[j * k + i]
                    } else {
                        wd[i * n + j]
                    }
            })
            .collect();
        let bias = match node.inputs.get(2).filter(|s| !s.is_empty()) {
            None => vec![0.0; n],
            Some(_) => {
                let b =
                    f32_data(self.init(node, 2)?).ok_or_else(|| Self::unsupported(node, "bias"))?;
                match b.len() {
                    1 => vec![beta * b[0]; n],
                    l if l == n => b.iter().map(|v| beta * v).collect(),
                    _ => return Err(Self::unsupported(node, "bias shape")),
                }
            }
        };
        let op = Op::Gemm {
            w: wt,
            bias,
            m,
            k,
            n,
        };
        self.push(node, op, vec![x.slot], vec![m, n])
    }

    fn matmul(&mut self, node: &Node) -> Result<(), GraphError> {
        let (a, b) = (self.input(node, 0)?, self.input(node, 1)?);
        let split = |s: &[usize]| -> Option<(usize, usize, usize)> {
            match *s {
                [m, k] => Some((1, m, k)),
                [bt, m, k] => Some((bt, m, k)),
                _ => None,
            }
        };
        let (Some((ab, m, k)), Some((bb, k2, n))) = (split(&a.shape), split(&b.shape)) else {
            return Err(Self::unsupported(
                node,
                format!("shapes {:?}, {:?}", a.shape, b.shape),
            ));
        };
        if k != k2 || (ab != bb && ab != 1 && bb != 1) {
            return Err(Self::unsupported(
                node,
                format!("shapes {:?}, {:?}", a.shape, b.shape),
            ));
        }
        let batch = ab.max(bb);
        let shape = if a.shape.len() == 2 && b.shape.len() == 2 {
            vec![m, n]
        } else {
            vec![batch, m, n]
        };
        let op = Op::MatMul {
            batch,
            a_batch: ab,
            b_batch: bb,
            m,
            k,
            n,
        };
        self.push(node, op, vec![a.slot, b.slot], shape)
    }

    fn transpose(&mut self, node: &Node) -> Result<(), GraphError> {
        let x = self.input(node, 0)?;
        let rank = x.shape.len();
        let perm: Vec<usize> = match node.ints("perm") {
            Some(p) => p.iter().map(|&d| d as usize).collect(),
            None => (0..rank).rev().collect(),
        };
        let mut seen = vec![false; rank];
        if perm.len() != rank
            || perm
                .iter()
                .any(|&d| d >= rank || std::mem::replace(&mut seen[d], true))
        {
            return Err(Self::unsupported(
                node,
                format!("perm {perm:?} of rank {rank}"),
            ));
        }
        let shape = perm.iter().map(|&d| x.shape[d]).collect();
        let op = Op::Transpose {
            shape: x.shape.clone(),
            perm,
        };
        self.push(node, op, vec![x.slot], shape)
    }
}

/// `graph` reduced to the nodes that the named outputs need (every output when `outputs` is
/// empty), in their order.
fn pruned(graph: &Graph, outputs: &[&str]) -> Result<Graph, GraphError> {
    if outputs.is_empty() {
        return Ok(graph.clone());
    }
    for o in outputs {
        if !graph.outputs.iter().any(|g| g == o) {
            return Err(GraphError::Undefined((*o).to_string()));
        }
    }
    let mut needed: std::collections::HashSet<&str> = outputs.iter().copied().collect();
    let mut keep = vec![false; graph.nodes.len()];
    for (i, n) in graph.nodes.iter().enumerate().rev() {
        if n.outputs.iter().any(|o| needed.contains(o.as_str())) {
            keep[i] = true;
            needed.extend(n.inputs.iter().map(String::as_str));
        }
    }
    let mut g = graph.clone();
    g.nodes = graph
        .nodes
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(n, _)| n.clone())
        .collect();
    g.outputs = outputs.iter().map(|o| (*o).to_string()).collect();
    g.inputs.retain(|i| needed.contains(i.as_str()));
    Ok(g)
}

impl Plan {
    /// Plans `graph` for the given input shapes (one per graph input that is not an
    /// initializer, by name), computing only the named outputs (all when `outputs` is empty).
    pub fn new(
        graph: &Graph,
        inputs: &[(&str, &[usize])],
        outputs: &[&str],
    ) -> Result<Self, GraphError> {
        let graph = &pruned(graph, outputs)?;
        let inits: HashMap<&str, &TensorData> = graph
            .initializers
            .iter()
            .map(|t| (t.name.as_str(), t))
            .collect();
        let mut uses: HashMap<&str, usize> = HashMap::new();
        for n in &graph.nodes {
            for i in &n.inputs {
                *uses.entry(i.as_str()).or_default() += 1;
            }
        }
        let mut p = Planner {
            graph,
            inits,
            values: HashMap::new(),
            consts: Vec::new(),
            buffer_lens: Vec::new(),
            steps: Vec::new(),
            uses,
            producer: HashMap::new(),
        };
        let mut planned_inputs = Vec::new();
        let fed: Vec<&String> = graph
            .inputs
            .iter()
            .filter(|n| !p.inits.contains_key(n.as_str()))
            .collect();
        for name in fed {
            let shape = inputs
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, s)| s.to_vec())
                .ok_or_else(|| GraphError::Input {
                    name: name.clone(),
                    why: "no shape given".into(),
                })?;
            let b = p.buffer(numel(&shape));
            p.values.insert(
                name.clone(),
                Value {
                    shape: shape.clone(),
                    slot: Slot::Buffer(b),
                },
            );
            planned_inputs.push((name.clone(), shape, b));
        }
        for node in &graph.nodes {
            p.plan_node(node)?;
        }
        let mut outputs = Vec::new();
        for name in &graph.outputs {
            let v = p
                .values
                .get(name)
                .ok_or_else(|| GraphError::Undefined(name.clone()))?;
            outputs.push((name.clone(), v.shape.clone(), v.slot));
        }
        Ok(Self {
            steps: p.steps,
            consts: p.consts,
            buffer_lens: p.buffer_lens,
            inputs: planned_inputs,
            outputs,
        })
    }

    /// Fresh buffers for running this plan.
    pub fn state(&self) -> State {
        State {
            buffers: self.buffer_lens.iter().map(|&n| vec![0.0; n]).collect(),
            work: Work::default(),
        }
    }

    /// Shape of output `k`.
    pub fn output_shape(&self, k: usize) -> Option<&[usize]> {
        self.outputs.get(k).map(|(_, s, _)| s.as_slice())
    }

    /// Number of outputs.
    pub fn output_count(&self) -> usize {
        self.outputs.len()
    }

    /// Runs the plan on `inputs` (in the order of the graph's inputs, each of the planned size);
    /// read the results with [`Plan::output`].
    pub fn run(&self, state: &mut State, inputs: &[&[f32]]) -> Result<(), GraphError> {
        if inputs.len() != self.inputs.len() || state.buffers.len() != self.buffer_lens.len() {
            return Err(GraphError::Input {
                name: "(all)".into(),
                why: format!(
                    "{} inputs given, {} expected",
                    inputs.len(),
                    self.inputs.len()
                ),
            });
        }
        for ((name, shape, b), data) in self.inputs.iter().zip(inputs) {
            if data.len() != numel(shape) {
                return Err(GraphError::Input {
                    name: name.clone(),
                    why: format!(
                        "{} values, expected {} for {shape:?}",
                        data.len(),
                        numel(shape)
                    ),
                });
            }
            state.buffers[*b].copy_from_slice(data);
        }
        for step in &self.steps {
            let mut y = std::mem::take(&mut state.buffers[step.output]);
            self.run_step(step, &state.buffers, &mut state.work, &mut y);
            state.buffers[step.output] = y;
        }
        Ok(())
    }

    /// Output `k` of the last run.
    pub fn output<'s>(&self, state: &'s State, k: usize) -> Option<&'s [f32]> {
        let (_, _, slot) = self.outputs.get(k)?;
        match *slot {
            Slot::Buffer(b) => state.buffers.get(b).map(Vec::as_slice),
            Slot::Const(_) => None,
        }
    }

    fn data<'a>(&'a self, buffers: &'a [Vec<f32>], slot: Slot) -> &'a [f32] {
        match slot {
            Slot::Buffer(b) => &buffers[b],
            Slot::Const(c) => &self.consts[c],
        }
    }

    fn run_step(&self, step: &Step, buffers: &[Vec<f32>], work: &mut Work, y: &mut [f32]) {
        let x = self.data(buffers, step.inputs[0]);
        match &step.op {
            Op::Conv { g, filter, kind } => conv(x, g, filter, *kind, work, y),
            Op::Act(act) => {
                y.copy_from_slice(x);
                act.apply(y);
            }
            Op::Binary { op, block, act } => {
                let b = self.data(buffers, step.inputs[1]);
                if *block == 1 {
                    let pairs = y.iter_mut().zip(x).zip(b);
                    match op {
                        BinOp::Add => pairs.for_each(|((o, &p), &q)| *o = p + q),
                        BinOp::Mul => pairs.for_each(|((o, &p), &q)| *o = p * q),
                    }
                    act.apply(y);
                } else {
                    let blocks = y.chunks_exact_mut(*block).zip(x.chunks_exact(*block));
                    for ((ys, xs), &q) in blocks.zip(b) {
                        let pairs = ys.iter_mut().zip(xs);
                        match op {
                            BinOp::Add => pairs.for_each(|(o, &p)| *o = p + q),
                            BinOp::Mul => pairs.for_each(|(o, &p)| *o = p * q),
                        }
                        act.apply(ys);
                    }
                }
            }
            Op::GlobalAverage { plane } => kernels::global_average(x, *plane, y),
            Op::Gemm { w, bias, m, k, n } => {
                for i in 0..*m {
                    let xi = &x[i * k..][..*k];
                    for j in 0..*n {
                        let wj = &w[j * k..][..*k];
                        y[i * n + j] = bias[j] + xi.iter().zip(wj).map(|(a, b)| a * b).sum::<f32>();
                    }
                }
            }
            Op::MatMul {
                batch,
                a_batch,
                b_batch,
                m,
                k,
                n,
            } => {
                let b = self.data(buffers, step.inputs[1]);
                for t in 0..*batch {
                    let at = &x[(t % a_batch) * m * k..][..m * k];
                    let bt = &b[(t % b_batch) * k * n..][..k * n];
                    kernels::matmul(at, bt, &mut y[t * m * n..][..m * n], *m, *k, *n);
                }
            }
            Op::Transpose { shape, perm } => transpose(x, shape, perm, y),
        }
    }
}

/// Runs one convolution, its output channels in two halves on two threads when `work.split`,
/// the layer is large enough and this thread is a rayon worker (from any other thread a join
/// hands both halves to the pool and sleeps until they are done).
fn conv(x: &[f32], g: &ConvShape, f: &Filter, kind: ConvKind, work: &mut Work, y: &mut [f32]) {
    let taps = match kind {
        ConvKind::Depthwise => g.kh * g.kw,
        _ => g.cin * g.kh * g.kw,
    };
    let halves = if work.split
        && g.cout >= 2
        && g.cout * g.oh * g.ow * taps >= SPLIT_MACS
        && rayon::current_thread_index().is_some()
    {
        2
    } else {
        1
    };
    if kind == ConvKind::General {
        kernels::input_phases(x, g, &mut work.phases, halves == 2);
    }
    let Work {
        scratch, phases, ..
    } = work;
    let phases: &[f32] = phases.as_slice();
    let run = |channels: std::ops::Range<usize>, y: &mut [f32], scratch: &mut Scratch| match kind {
        ConvKind::Pointwise => kernels::pointwise(x, g, f, channels, y),
        ConvKind::Depthwise => kernels::depthwise(x, g, f, channels, y, scratch),
        ConvKind::General => kernels::general(phases, g, f, channels, y, scratch),
    };
    let [s0, s1] = scratch;
    if halves == 1 {
        run(0..g.cout, y, s0);
    } else {
        let mid = g.cout / 2;
        let (y0, y1) = y.split_at_mut(mid * g.oh * g.ow);
        rayon::join(|| run(0..mid, y0, s0), || run(mid..g.cout, y1, s1));
    }
}

/// `y` = `x` (of `shape`) with its axes permuted: output axis `i` is input axis `perm[i]`.
fn transpose(x: &[f32], shape: &[usize], perm: &[usize], y: &mut [f32]) {
    let rank = shape.len();
    let mut in_strides = vec![1; rank];
    for i in (0..rank.saturating_sub(1)).rev() {
        in_strides[i] = in_strides[i + 1] * shape[i + 1];
    }
    let out_shape: Vec<usize> = perm.iter().map(|&d| shape[d]).collect();
    let strides: Vec<usize> = perm.iter().map(|&d| in_strides[d]).collect();
    let mut idx = vec![0usize; rank];
    for out in y.iter_mut() {
        let offset: usize = idx.iter().zip(&strides).map(|(i, s)| i * s).sum();
        *out = x[offset];
        for a in (0..rank).rev() {
            idx[a] += 1;
            if idx[a] < out_shape[a] {
                break;
            }
            idx[a] = 0;
        }
    }
}

#[cfg(test)]
mod tests {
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
}
