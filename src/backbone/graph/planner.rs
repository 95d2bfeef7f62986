//! Planning a graph for fixed input shapes: the [`Planner`] that walks the nodes, the pruning
//! to the requested outputs and [`Plan::new`].

mod operators;

use std::collections::HashMap;

use super::super::onnx::{Graph, Node, TensorData};
use super::{Act, BinOp, GraphError, Op, Plan, Slot, Step, Value, f32_data, numel};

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
}
