//! Pointwise (1×1) convolution as a matrix product: the x86-64 panel kernels when they apply,
//! else [`matmul`], and the weight packing the panel kernels read.

use std::ops::Range;

use super::{Act, ConvShape, Filter, matmul, panel};

/// Adds one bias per channel to `y` (`bias.len()` planes of `plane` values) and applies `act`.
fn bias_act(y: &mut [f32], plane: usize, bias: &[f32], act: Act) {
    for (chunk, &b) in y.chunks_exact_mut(plane).zip(bias) {
        chunk.iter_mut().for_each(|v| *v += b);
        act.apply(chunk);
    }
}

/// Pointwise (1×1, stride 1, no padding) convolution of the output channels in `channels`, into
/// `y` (their planes): `weights (cout × cin) · x (cin × hw)` for those rows, plus bias, then the
/// activation. The product runs in the AVX2 panel kernel when the CPU has it and `hw` is a
/// multiple of 16 (every map of the networks but the 1×1 channel attention), with the bias and
/// (all but sigmoid and exp) the activation applied in registers before the one store, and in
/// its AVX-512 form (the same operations per value, twice the columns per instruction) when the
/// CPU has AVX-512F and `hw` is a multiple of 32; else through [`matmul`], which sums in
/// another order, so results depend on the CPU having AVX2.
pub fn pointwise(x: &[f32], g: &ConvShape, f: &Filter, channels: Range<usize>, y: &mut [f32]) {
    let hw = g.h * g.w;
    #[cfg(target_arch = "x86_64")]
    if hw.is_multiple_of(panel::COLS)
        && f.packed.len() == g.cout.div_ceil(panel::ROWS) * panel::ROWS * g.cin
        && x.len() >= g.cin * hw
        && y.len() >= channels.len() * hw
        && channels.end <= g.cout
        && f.bias.len() >= g.cout
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
    {
        // SAFETY: the CPU has AVX2 and FMA (checked above), AVX-512F where the wide kernel runs,
        // and the lengths checked above are the ones `panel::pointwise*` read and write.
        let fused = if hw.is_multiple_of(panel::WIDE_COLS)
            && std::arch::is_x86_feature_detected!("avx512f")
        {
            unsafe { panel::pointwise_wide(x, g.cin, hw, f, channels.clone(), y) }
        } else {
            unsafe { panel::pointwise(x, g.cin, hw, f, channels.clone(), y) }
        };
        if !fused {
            f.act.apply(&mut y[..channels.len() * hw]);
        }
        return;
    }
    let rows = &f.weights[channels.start * g.cin..channels.end * g.cin];
    matmul(rows, x, y, channels.len(), g.cin, hw);
    bias_act(y, hw, &f.bias[channels], f.act);
}

/// Weights `(cout, cin)` of a pointwise convolution rearranged for the AVX2 kernel: panels of
/// [`panel::ROWS`] output rows stored input channel by input channel (`panel[k·ROWS + r]` is the
/// weight of row `ROWS·p + r` for input `k`), the last panel padded with zero rows.
pub fn pack_rows(weights: &[f32], cout: usize, cin: usize) -> Vec<f32> {
    let rows = panel::ROWS;
    let mut out = vec![0.0; cout.div_ceil(rows) * rows * cin];
    for (row, w) in weights.chunks_exact(cin.max(1)).enumerate().take(cout) {
        let (p, r) = (row / rows, row % rows);
        for (k, &v) in w.iter().enumerate() {
            out[(p * cin + k) * rows + r] = v;
        }
    }
    out
}
