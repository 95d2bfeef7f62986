//! Running a [`Plan`] on a [`State`]: input checks, the steps in order (a large convolution
//! split over two threads) and reading the outputs.

use super::{BinOp, ConvKind, ConvShape, Filter, GraphError, Op, Plan, SPLIT_MACS, Scratch, Slot};
use super::{MAX_TRANSPOSE_RANK, State, Step, Work, kernels, numel};

impl Plan {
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
            Op::Transpose { shape, strides } => transpose(x, shape, strides, y),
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

/// `y` = `x` read along the permuted axes: output axis `i` has extent `shape[i]` and steps
/// `strides[i]` through `x` (no allocation: the index lives on the stack).
fn transpose(x: &[f32], shape: &[usize], strides: &[usize], y: &mut [f32]) {
    let rank = shape.len().min(MAX_TRANSPOSE_RANK);
    let mut idx = [0usize; MAX_TRANSPOSE_RANK];
    for out in y.iter_mut() {
        let offset: usize = idx[..rank].iter().zip(strides).map(|(i, s)| i * s).sum();
        *out = x[offset];
        for a in (0..rank).rev() {
            idx[a] += 1;
            if idx[a] < shape[a] {
                break;
            }
            idx[a] = 0;
        }
    }
}
