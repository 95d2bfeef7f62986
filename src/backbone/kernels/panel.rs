//! The pointwise kernels for x86-64: blocks of 6 output rows × 16 columns (AVX2 and FMA) or × 32
//! columns (AVX-512F), held in twelve vector registers across the whole input depth, reading `x`
//! in place (one column strip of it stays in the L1 cache across the row panels) and storing each
//! value once, with bias and activation. Both kernels come from one body (`panel_kernel!`), so every output value goes through
//! the same multiply-adds, bias and activation in the same order: their results are identical.

#[cfg(target_arch = "x86_64")]
use super::{Act, Filter, Range};

/// Output rows of one panel.
pub const ROWS: usize = 6;
/// Output columns of one block of [`pointwise`].
pub const COLS: usize = 16;
/// Output columns of one block of [`pointwise_wide`].
pub const WIDE_COLS: usize = 32;

/// Defines a panel kernel on one vector type: `$cols` columns a block, two vectors of
/// `$cols / 2` lanes, and that type's intrinsics.
macro_rules! panel_kernel {
    (
        $(#[$doc:meta])*
        $name:ident, $feature:literal, $cols:expr, $v:ty,
        $setzero:ident, $set1:ident, $min:ident, $max:ident, $fmadd:ident, $mul:ident,
        $add:ident, $loadu:ident, $storeu:ident
    ) => {
        $(#[$doc])*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        pub unsafe fn $name(
            x: &[f32],
            cin: usize,
            hw: usize,
            f: &Filter,
            channels: Range<usize>,
            y: &mut [f32],
        ) -> bool {
            use std::arch::x86_64::*;
            const HALF: usize = $cols / 2;
            let (zero, one) = ($setzero(), $set1(1.0));
            let clamp01 = |v: $v| $min($max(v, zero), one);
            // Sigmoid and exp have no vector form here.
            let fused = !matches!(f.act, Act::Sigmoid | Act::Exp);
            let activate = |v: $v| match f.act {
                Act::Relu => $max(v, zero),
                Act::Clip(lo, hi) => $min($max(v, $set1(lo)), $set1(hi)),
                Act::HardSigmoid(a, b) => clamp01($fmadd(v, $set1(a), $set1(b))),
                Act::HardSwish => $mul(v, clamp01($fmadd(v, $set1(1.0 / 6.0), $set1(0.5)))),
                Act::Identity | Act::Sigmoid | Act::Exp => v,
            };
            let first = channels.start / ROWS;
            let last = channels.end.div_ceil(ROWS);
            for col in (0..hw).step_by($cols) {
                for p in first..last {
                    let panel = f.packed[p * cin * ROWS..][..cin * ROWS].as_ptr();
                    let mut acc = [[$setzero(); 2]; ROWS];
                    for k in 0..cin {
                        // SAFETY (caller): row k of x has hw ≥ col + $cols values; the panel
                        // has cin · ROWS weights.
                        let (b0, b1, w) = unsafe {
                            let xs = x.as_ptr().add(k * hw + col);
                            ($loadu(xs), $loadu(xs.add(HALF)), panel.add(k * ROWS))
                        };
                        for (r, a) in acc.iter_mut().enumerate() {
                            // SAFETY: r < ROWS, inside this input channel's weights.
                            let wr = $set1(unsafe { *w.add(r) });
                            a[0] = $fmadd(wr, b0, a[0]);
                            a[1] = $fmadd(wr, b1, a[1]);
                        }
                    }
                    for (r, a) in acc.iter().enumerate() {
                        let row = p * ROWS + r;
                        if !channels.contains(&row) {
                            continue;
                        }
                        let bias = $set1(f.bias[row]);
                        let out = &mut y[(row - channels.start) * hw + col..][..$cols];
                        // SAFETY: `out` holds $cols = 2 × HALF values.
                        unsafe {
                            $storeu(out.as_mut_ptr(), activate($add(a[0], bias)));
                            $storeu(out.as_mut_ptr().add(HALF), activate($add(a[1], bias)));
                        }
                    }
                }
            }
            fused
        }
    };
}

panel_kernel!(
    /// [`fn@super::pointwise`] with weights packed by [`super::pack_rows`]: the product, the
    /// bias, and the activation when it has a vector form here (returns whether it did; else
    /// the caller applies it). Each value is rounded as the scalar [`Act::apply`] rounds it.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA; `hw` a multiple of [`COLS`]; `x` at least `cin · hw`
    /// long; `f.packed` holding the panels of every row up to `channels.end`, `f.bias` a
    /// value per row; `y` at least `channels.len() · hw` long.
    pointwise, "avx2,fma", COLS, __m256,
    _mm256_setzero_ps, _mm256_set1_ps, _mm256_min_ps, _mm256_max_ps, _mm256_fmadd_ps,
    _mm256_mul_ps, _mm256_add_ps, _mm256_loadu_ps, _mm256_storeu_ps
);

panel_kernel!(
    /// [`pointwise`] with blocks of [`ROWS`] × [`WIDE_COLS`] in AVX-512 registers, with the
    /// same results.
    ///
    /// # Safety
    /// As [`pointwise`], with AVX-512F and `hw` a multiple of [`WIDE_COLS`].
    pointwise_wide, "avx512f,fma", WIDE_COLS, __m512,
    _mm512_setzero_ps, _mm512_set1_ps, _mm512_min_ps, _mm512_max_ps, _mm512_fmadd_ps,
    _mm512_mul_ps, _mm512_add_ps, _mm512_loadu_ps, _mm512_storeu_ps
);
