//! Cell-resolution intensity and colour channels: grey (`mean gray/255 − 0.5`) and CIE Lab.
//!
//! Both average the patch over each `cell × cell` block first (pixels past the last whole cell
//! are ignored), so their cost is one pass over the patch. Grey of a colour patch is the luma
//! `0.299 R + 0.587 G + 0.114 B`. Lab converts the cell's mean sRGB colour (D65 white) and
//! reports `L/100 − 0.5`, `a/200`, `b/200` (each roughly in `[−0.5, 0.5]`); a grey patch gives
//! `a = b = 0`.

use super::FeatureExtractor;
use ndarray::{Array3, ArrayView3};
use std::marker::PhantomData;
use std::sync::LazyLock;

/// The mean of each channel over `cell × cell` blocks, with its scratch row (reused).
#[derive(Debug, Clone, Default)]
pub(crate) struct CellMeans {
    /// `ch × ncy × ncx`, channel-major.
    values: Vec<f32>,
    /// One cell row's column sums.
    row: Vec<f32>,
}

impl CellMeans {
    /// Averages each of the `ch` planes of `src` (`h × w`) over `cell × cell` blocks: a cell row's
    /// pixel rows are summed first (contiguous adds), then each cell's columns.
    pub(crate) fn compute(
        &mut self,
        src: &[f32],
        ch: usize,
        h: usize,
        w: usize,
        cell: usize,
    ) -> &[f32] {
        let (ncy, ncx) = (h / cell, w / cell);
        let used = ncx * cell;
        self.values.clear();
        self.values.resize(ch * ncy * ncx, 0.0);
        self.row.resize(used, 0.0);
        let inv = 1.0 / (cell * cell) as f32;
        for k in 0..ch {
            let plane = &src[k * h * w..(k + 1) * h * w];
            let dst = &mut self.values[k * ncy * ncx..(k + 1) * ncy * ncx];
            for (cy, out) in dst.chunks_exact_mut(ncx).enumerate() {
                let row = &mut self.row[..];
                row.fill(0.0);
                for y in cy * cell..(cy + 1) * cell {
                    for (r, &v) in row.iter_mut().zip(&plane[y * w..y * w + used]) {
                        *r += v;
                    }
                }
                for (o, chunk) in out.iter_mut().zip(row.chunks_exact(cell)) {
                    *o = chunk.iter().sum::<f32>() * inv;
                }
            }
        }
        &self.values
    }
}

/// A colour space computed from cell means: how many channels it has and how to convert.
pub trait CellSpace: std::fmt::Debug + Clone + Send + Sync + 'static {
    /// Channels per cell.
    const CHANNELS: usize;
    /// Writes the channels (channel-major, `out.len() / CHANNELS` cells) from the cell means `m`
    /// of a `ch`-channel patch.
    fn from_means(m: &[f32], ch: usize, out: &mut [f32]);
}

/// The grey space: `mean(gray)/255 − 0.5`.
#[derive(Debug, Clone, Copy, Default)]
pub struct GreySpace;

impl CellSpace for GreySpace {
    const CHANNELS: usize = 1;
    fn from_means(m: &[f32], ch: usize, out: &mut [f32]) {
        grey_from_means(m, ch, out);
    }
}

/// The CIE Lab space: `L/100 − 0.5`, `a/200`, `b/200`.
#[derive(Debug, Clone, Copy, Default)]
pub struct LabSpace;

impl CellSpace for LabSpace {
    const CHANNELS: usize = 3;
    fn from_means(m: &[f32], ch: usize, out: &mut [f32]) {
        lab_from_means(m, ch, out);
    }
}

/// The channels of colour space `S` at cell resolution.
#[derive(Debug, Clone)]
pub struct CellChannels<S> {
    cell: usize,
    means: CellMeans,
    space: PhantomData<S>,
}

/// One grey channel at cell resolution: `mean(gray)/255 − 0.5`.
pub type Grey = CellChannels<GreySpace>;

/// Three CIE Lab channels at cell resolution: `L/100 − 0.5`, `a/200`, `b/200`.
pub type Lab = CellChannels<LabSpace>;

impl<S: CellSpace> CellChannels<S> {
    /// Channels over `cell × cell` cells (a cell of 0 is treated as 1).
    pub fn new(cell: usize) -> Self {
        Self {
            cell: cell.max(1),
            means: CellMeans::default(),
            space: PhantomData,
        }
    }

    /// Writes `CHANNELS × ncy × ncx` channel-major values into `out` (length must match;
    /// otherwise `out` is zeroed).
    pub(crate) fn extract_slice(&mut self, patch: ArrayView3<f32>, out: &mut [f32]) {
        let (ch, h, w) = patch.dim();
        let n = (h / self.cell) * (w / self.cell);
        out.fill(0.0);
        if ch == 0 || n == 0 || out.len() != S::CHANNELS * n {
            return;
        }
        let patch = patch.as_standard_layout();
        let Some(src) = patch.as_slice() else { return };
        let means = self.means.compute(src, ch, h, w, self.cell);
        S::from_means(means, ch, out);
    }
}

impl<S: CellSpace> FeatureExtractor for CellChannels<S> {
    fn channels(&self) -> usize {
        S::CHANNELS
    }

    fn cell_size(&self) -> usize {
        self.cell
    }

    /// See [`FeatureExtractor::extract`]; an `out` of the wrong shape is reallocated.
    fn extract(&mut self, patch: ArrayView3<f32>, out: &mut Array3<f32>) {
        let (_, h, w) = patch.dim();
        super::ensure_shape(out, (S::CHANNELS, h / self.cell, w / self.cell));
        if let Some(o) = out.as_slice_mut() {
            self.extract_slice(patch, o);
        }
    }
}

/// The grey channel from the cell means of [`CellMeans`] (`ch` channels of `out.len()` cells).
pub(crate) fn grey_from_means(m: &[f32], ch: usize, out: &mut [f32]) {
    let n = out.len();
    if ch >= 3 {
        for (c, o) in out.iter_mut().enumerate() {
            *o = (0.299 * m[c] + 0.587 * m[n + c] + 0.114 * m[2 * n + c]) / 255.0 - 0.5;
        }
    } else {
        for (o, v) in out.iter_mut().zip(m) {
            *o = v / 255.0 - 0.5;
        }
    }
}

/// The three Lab channels from the cell means of [`CellMeans`] (`ch` channels of
/// `out.len() / 3` cells), in passes over the cells: XYZ, the Lab curve (vectorised), then L, a, b.
pub(crate) fn lab_from_means(m: &[f32], ch: usize, out: &mut [f32]) {
    let n = out.len() / 3;
    let (l, rest) = out.split_at_mut(n);
    let (a, b) = rest.split_at_mut(n);
    for c in 0..n {
        let rgb = if ch >= 3 {
            [m[c], m[n + c], m[2 * n + c]]
        } else {
            [m[c]; 3]
        };
        [l[c], a[c], b[c]] = xyz_of_srgb(rgb);
    }
    let curves = l.iter_mut().chain(a.iter_mut()).chain(b.iter_mut());
    curves.for_each(|t| *t = lab_curve(*t));
    for ((l, a), b) in l.iter_mut().zip(a.iter_mut()).zip(b.iter_mut()) {
        let [ls, as_, bs] = lab_of_curves([*l, *a, *b]);
        (*l, *a, *b) = (ls / 100.0 - 0.5, as_ / 200.0, bs / 200.0);
    }
}

/// sRGB (`0..=255`, D65) to CIE L*a*b* (the transfer curve from a table, the cube root by Newton
/// steps: within 1e-4 of the exact conversion).
pub fn srgb_to_lab(rgb: [f32; 3]) -> [f32; 3] {
    lab_of_curves(xyz_of_srgb(rgb).map(lab_curve))
}

/// sRGB (`0..=255`) to CIE XYZ (D65), divided by the D65 white point.
fn xyz_of_srgb(rgb: [f32; 3]) -> [f32; 3] {
    let [r, g, b] = rgb.map(linear);
    [
        (0.412_456_4 * r + 0.357_576_1 * g + 0.180_437_5 * b) / 0.950_47,
        0.212_672_9 * r + 0.715_152_2 * g + 0.072_175 * b,
        (0.019_333_9 * r + 0.119_192 * g + 0.950_304_1 * b) / 1.088_83,
    ]
}

/// The Lab curve `f(t)`: the cube root above (6/29)³, linear below (branch-free, so that a loop
/// over it vectorises).
fn lab_curve(t: f32) -> f32 {
    const D: f32 = 6.0 / 29.0;
    let root = cube_root(t.max(D * D * D));
    let line = t / (3.0 * D * D) + 4.0 / 29.0;
    if t > D * D * D { root } else { line }
}

/// L*, a*, b* from the curves of X, Y, Z.
fn lab_of_curves([fx, fy, fz]: [f32; 3]) -> [f32; 3] {
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// Steps of the sRGB transfer table over `0..=1`.
const TRANSFER_STEPS: usize = 1024;

/// The sRGB transfer curve of a component in `0..=255` (clamped), interpolated linearly in a
/// table of [`TRANSFER_STEPS`] steps (error below 1e-6).
fn linear(v: f32) -> f32 {
    static TABLE: LazyLock<Vec<f32>> = LazyLock::new(|| {
        (0..=TRANSFER_STEPS)
            .map(|i| exact_linear(i as f32 / TRANSFER_STEPS as f32))
            .collect()
    });
    let c = (v / 255.0).clamp(0.0, 1.0) * TRANSFER_STEPS as f32;
    let i = (c as usize).min(TRANSFER_STEPS - 1);
    let (a, b) = (TABLE[i], TABLE[i + 1]);
    a + (c - i as f32) * (b - a)
}

/// The sRGB transfer curve of `c` in `0..=1`.
fn exact_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// `t^(1/3)` for `t > 0`: a first guess from the exponent bits, then three Newton steps
/// (relative error below 1e-6).
fn cube_root(t: f32) -> f32 {
    let mut y = f32::from_bits(t.to_bits() / 3 + 709_921_077);
    for _ in 0..3 {
        y -= (y * y * y - t) / (3.0 * y * y);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fast_transfer_curve_and_cube_root_match_the_exact_ones() {
        for i in 0..=2550 {
            let v = i as f32 / 10.0;
            let err = (linear(v) - exact_linear(v / 255.0)).abs();
            assert!(err < 1e-6, "linear({v}): {err}");
        }
        for i in 0..=2000 {
            let t = 0.008 + i as f32 * 1.1 / 2000.0;
            let err = (cube_root(t) / t.cbrt() - 1.0).abs();
            assert!(err < 1e-6, "cube_root({t}): {err}");
        }
    }

    #[test]
    fn lab_of_reference_colours() {
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 0.1);
        assert!(close(srgb_to_lab([255.0, 255.0, 255.0]), [100.0, 0.0, 0.0]));
        assert!(close(srgb_to_lab([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0]));
        // Published values for sRGB red: L 53.24, a 80.09, b 67.20.
        assert!(
            close(srgb_to_lab([255.0, 0.0, 0.0]), [53.24, 80.09, 67.20]),
            "{:?}",
            srgb_to_lab([255.0, 0.0, 0.0])
        );
    }
}
