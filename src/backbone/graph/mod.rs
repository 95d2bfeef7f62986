//! A small interpreter for the ONNX graphs of the NanoTrack networks: planned once for fixed
//! input shapes (shapes resolved, reshapes turned into views, an activation fused into the
//! convolution before it), then run any number of times on a reusable [`State`].
//!
//! `planner` turns a graph into a [`Plan`] (per operator in `planner::operators`), `run`
//! executes it.

mod planner;
mod run;
#[cfg(test)]
mod tests;

use super::kernels::{self, Act, ConvKind, ConvShape, Filter, Scratch};
use super::onnx::{Data, TensorData};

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
    /// Axes permuted: output axis `i` has extent `shape[i]` and steps `strides[i]` through the
    /// input (at most [`MAX_TRANSPOSE_RANK`] axes).
    Transpose {
        shape: Vec<usize>,
        strides: Vec<usize>,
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

/// Multiply-adds from which a convolution is split over two threads: smaller ones cost less than
/// the few microseconds a split takes with a polling partner ([`crate::pool::with_partner`]).
const SPLIT_MACS: usize = 1 << 18;

/// Most axes a Transpose may have (its running index lives on the stack).
const MAX_TRANSPOSE_RANK: usize = 8;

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
