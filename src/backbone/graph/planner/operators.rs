//! How each supported ONNX operator becomes plan steps: convolutions (with fused activations),
//! activations, element-wise ops, reshapes as views, Gemm, MatMul and Transpose.

use super::super::super::onnx::{Attr, Data, Node};
use super::super::{
    Act, BinOp, ConvKind, ConvShape, Filter, GraphError, MAX_TRANSPOSE_RANK, Op, Slot, Value,
    kernels, numel,
};
use super::{Planner, f32_data};

impl<'g> Planner<'g> {
    pub(super) fn conv(&mut self, node: &Node) -> Result<(), GraphError> {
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
            .is_some_and(|a| !matches!(a, Attr::Bytes(b) if b == b"NOTSET"))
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

    pub(super) fn act(&mut self, node: &Node, act: Act) -> Result<(), GraphError> {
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

    pub(super) fn binary(&mut self, node: &Node, op: BinOp) -> Result<(), GraphError> {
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

    pub(super) fn reshape(&mut self, node: &Node) -> Result<(), GraphError> {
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

    pub(super) fn gemm(&mut self, node: &Node) -> Result<(), GraphError> {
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

    pub(super) fn matmul(&mut self, node: &Node) -> Result<(), GraphError> {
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

    pub(super) fn transpose(&mut self, node: &Node) -> Result<(), GraphError> {
        let x = self.input(node, 0)?;
        let rank = x.shape.len();
        let perm: Vec<usize> = match node.ints("perm") {
            Some(p) => p.iter().map(|&d| d as usize).collect(),
            None => (0..rank).rev().collect(),
        };
        let mut seen = vec![false; rank];
        if perm.len() != rank
            || rank > MAX_TRANSPOSE_RANK
            || perm
                .iter()
                .any(|&d| d >= rank || std::mem::replace(&mut seen[d], true))
        {
            return Err(Self::unsupported(
                node,
                format!("perm {perm:?} of rank {rank}"),
            ));
        }
        let mut in_strides = vec![1; rank];
        for i in (0..rank.saturating_sub(1)).rev() {
            in_strides[i] = in_strides[i + 1] * x.shape[i + 1];
        }
        let shape: Vec<usize> = perm.iter().map(|&d| x.shape[d]).collect();
        let op = Op::Transpose {
            shape: shape.clone(),
            strides: perm.iter().map(|&d| in_strides[d]).collect(),
        };
        self.push(node, op, vec![x.slot], shape)
    }
}
