//! FHOG: Felzenszwalb's 31-channel histogram of oriented gradients (18 contrast-sensitive + 9
//! contrast-insensitive orientations + 4 texture channels) at cell resolution.
//!
//! Following Felzenszwalb et al., "Object Detection with Discriminatively Trained Part Based
//! Models" (PAMI 2010), §6, with the soft orientation binning used by hand-crafted trackers:
//! 1. per pixel, centred differences `(I(x+1) − I(x−1))/2` on intensities scaled to `0..1`
//!    (replicated border); for colour, the channel with the largest gradient magnitude wins;
//! 2. the magnitude is split between the two nearest of 18 orientation bins over 360° (bin `o`
//!    centred at `o·20°`, angle from +x towards +y) and bilinearly between the four nearest cells
//!    (cells of `cell × cell` pixels; contributions falling outside the grid go to the border
//!    cell), then divided by `cell²`;
//! 3. each cell is normalised by the gradient energy of each of the four 2×2-cell blocks that
//!    contain it (`N = 1/√(Σ_block Σ_{o<9}(h_o + h_{o+9})² + ε)`, ε = 1e-4, the energy grid
//!    replicated past its border), and each normalised value clipped at 0.2;
//! 4. channels `0..18`: `½ Σ_blocks min(h_o N, 0.2)`; `18..27`: the same on the insensitive
//!    histogram `h_o + h_{o+9}`; `27..31`: `0.2357 Σ_{o<18} min(h_o N_b, 0.2)` for the blocks
//!    towards (+x,+y), (+x,−y), (−x,+y), (−x,−y).
//!
//! Bounds: orientation channels lie in `[0, 0.4]` (four clipped terms of 0.2, halved); texture
//! channels in `[0, 0.2357·3 ≈ 0.7071]`, since `Σ_o h_o ≤ 3·√(cell energy)` (Cauchy–Schwarz over
//! the 9 insensitive sums) and `N_b ≤ 1/√(cell energy)`.

use super::{FeatureExtractor, OrientationBins};
use ndarray::{Array3, ArrayView3};
use std::f32::consts::PI;

/// Number of FHOG channels.
pub const FHOG_CHANNELS: usize = 31;
const SENSITIVE: usize = 18;
const INSENSITIVE: usize = 9;
/// Clipping threshold of normalised histogram values (Felzenszwalb's 0.2).
pub const CLIP: f32 = 0.2;
const EPS: f32 = 1e-4;
const TEXTURE_WEIGHT: f32 = 0.2357;

/// The FHOG extractor; keeps its scratch buffers between calls.
#[derive(Debug, Clone)]
pub struct Fhog {
    cell: usize,
    clip: f32,
    /// Orientation histograms, `[18][cell_y][cell_x]`, and one pixel row's, `[18][cell_x]`.
    hist: Vec<f32>,
    row: Vec<f32>,
    /// Gradient energy per cell on a grid padded by one cell, and the blocks' inverse norms.
    energy: Vec<f32>,
    norm: Vec<f32>,
    /// Per column / row: the two cells a pixel contributes to and the weight of the first.
    xtab: Vec<(usize, usize, f32)>,
    ytab: Vec<(usize, usize, f32)>,
    /// One row of the strongest gradient of the channels so far, and the row being written.
    grad: Gradient,
    next: Gradient,
    /// One row's first orientation bin and the magnitude shares of its two bins.
    bins: Vec<i32>,
    m0: Vec<f32>,
    m1: Vec<f32>,
}

impl Fhog {
    /// FHOG with `cell × cell` pixel cells (a cell of 0 is treated as 1).
    pub fn new(cell: usize) -> Self {
        Self::with_clip(cell, CLIP)
    }

    /// FHOG with another clipping threshold (`f32::INFINITY`: no clipping; the bounds in the
    /// module doc hold for the default [`CLIP`] only). A NaN threshold is treated as [`CLIP`].
    pub fn with_clip(cell: usize, clip: f32) -> Self {
        let clip = if clip.is_nan() { CLIP } else { clip };
        Self {
            cell: cell.max(1),
            clip,
            hist: Vec::new(),
            row: Vec::new(),
            energy: Vec::new(),
            norm: Vec::new(),
            xtab: Vec::new(),
            ytab: Vec::new(),
            grad: Gradient::default(),
            next: Gradient::default(),
            bins: Vec::new(),
            m0: Vec::new(),
            m1: Vec::new(),
        }
    }

    /// Writes the features of `patch` as `31 × ncy × ncx` channel-major values into `out`
    /// (`ncy = H / cell`, `ncx = W / cell`; `out.len()` must be `31 · ncy · ncx`).
    pub(crate) fn extract_slice(&mut self, patch: ArrayView3<f32>, out: &mut [f32]) {
        let (ch, h, w) = patch.dim();
        let cell = self.cell;
        let (ncy, ncx) = (h / cell, w / cell);
        let ncells = ncy * ncx;
        let patch = patch.as_standard_layout();
        let src = patch.as_slice().unwrap_or(&[]);
        if ncells == 0 || ch == 0 || out.len() != FHOG_CHANNELS * ncells || src.is_empty() {
            out.fill(0.0);
            return;
        }
        self.histograms(src, ch, h, w, ncy, ncx);
        self.normalise(ncy, ncx, out);
    }

    /// Step 1–2: gradients and soft-binned orientation histograms. Each row runs in three passes:
    /// the strongest gradient per pixel, its magnitude and orientation bins (both branch-free, so
    /// that they vectorise), then the scatter into the four nearest cells.
    fn histograms(&mut self, src: &[f32], ch: usize, h: usize, w: usize, ncy: usize, ncx: usize) {
        let cell = self.cell;
        let ncells = ncy * ncx;
        self.hist.clear();
        self.hist.resize(ncy * ncx * SENSITIVE, 0.0);
        self.row.resize(ncx * SENSITIVE, 0.0);
        fill_table(&mut self.xtab, w, cell, ncx);
        fill_table(&mut self.ytab, h, cell, ncy);
        let plane = h * w;
        // Centred difference /2, intensities /255, histogram averaged over the cell's pixels.
        let scale = 0.5 / 255.0 / (cell * cell) as f32;
        let bins_per_radian = SENSITIVE as f32 / (2.0 * PI);
        self.grad.resize(w);
        self.next.resize(w);
        let (bins, m0s, m1s) = (&mut self.bins, &mut self.m0, &mut self.m1);
        for buf in [&mut *m0s, &mut *m1s] {
            buf.clear();
            buf.resize(w, 0.0);
        }
        bins.clear();
        bins.resize(w, 0);
        for y in 0..h {
            let (ym, yp) = (y.saturating_sub(1), (y + 1).min(h - 1));
            // Pass 1: centred differences of every channel, keeping the strongest per pixel (a
            // magnitude of −1 before the first channel, so that it always wins).
            self.grad.m.fill(-1.0);
            for k in 0..ch {
                let p = &src[k * plane..(k + 1) * plane];
                let (up, mid, down) = (
                    &p[ym * w..(ym + 1) * w],
                    &p[y * w..(y + 1) * w],
                    &p[yp * w..(yp + 1) * w],
                );
                row_gradient(up, mid, down, &self.grad, &mut self.next);
                std::mem::swap(&mut self.grad, &mut self.next);
            }
            let (gx, gy, gm) = (&self.grad.x, &self.grad.y, &self.grad.m);
            // Pass 2: magnitude, the two orientation bins and their shares.
            let shares = m0s.iter_mut().zip(m1s.iter_mut()).zip(bins.iter_mut());
            for (((m0, m1), bin), (&g2, (&dy, &dx))) in
                shares.zip(gm.iter().zip(gy.iter().zip(gx.iter())))
            {
                let mag = g2.sqrt() * scale;
                // In [0, 18] (a NaN gradient counts as 0): truncation is the floor, bin 18 is bin 0.
                // Not `clamp`, which keeps NaN; a select instead of `max` stops the vectorisation
                // (per_patch/fhog_144x144 167 → 255 µs).
                #[allow(clippy::manual_clamp)]
                let b = (atan2_positive(dy, dx) * bins_per_radian)
                    .max(0.0)
                    .min(18.0);
                // SAFETY: `b` is finite and in i32's range. The unchecked conversion is one vector
                // instruction; `as` (saturating) is a scalar compare-and-convert per lane.
                let b0 = unsafe { b.to_int_unchecked::<i32>() };
                let f = b - b0 as f32;
                *bin = if b0 >= SENSITIVE as i32 { 0 } else { b0 };
                (*m0, *m1) = (mag * (1.0 - f), mag * f);
            }
            // Pass 3: the scatter, split between the row's two nearest cell columns, then the
            // row's histograms split between its two nearest cell rows.
            let row = &mut self.row[..];
            row.fill(0.0);
            // Every pixel, without a branch: a flat one (magnitude 0) adds zeros, which leaves
            // the sums unchanged.
            let pixels = bins.iter().zip(m0s.iter().zip(m1s.iter()));
            for ((&bin, (&m0, &m1)), &(cx0, cx1, wx0)) in pixels.zip(&self.xtab) {
                let o0 = bin as usize;
                let o1 = if o0 + 1 == SENSITIVE { 0 } else { o0 + 1 };
                for (cx, wx) in [(cx0, wx0), (cx1, 1.0 - wx0)] {
                    // SAFETY: bins lie in 0..18 (pass 2) and the table's cells in 0..ncx, so
                    // both indices are below `row.len() = 18 · ncx`.
                    unsafe {
                        *row.get_unchecked_mut(o0 * ncx + cx) += wx * m0;
                        *row.get_unchecked_mut(o1 * ncx + cx) += wx * m1;
                    }
                }
            }
            let (cy0, cy1, wy0) = self.ytab[y];
            for (cy, wy) in [(cy0, wy0), (cy1, 1.0 - wy0)] {
                let planes = self
                    .hist
                    .chunks_exact_mut(ncells)
                    .zip(row.chunks_exact(ncx));
                for (plane, r) in planes {
                    let dst = &mut plane[cy * ncx..(cy + 1) * ncx];
                    for (h, &v) in dst.iter_mut().zip(r) {
                        *h += wy * v;
                    }
                }
            }
        }
    }

    /// Steps 3–4: block normalisation, clipping and the 31 output channels, each a loop over a row
    /// of cells.
    fn normalise(&mut self, ncy: usize, ncx: usize, out: &mut [f32]) {
        let ncells = ncy * ncx;
        let hist = &self.hist;
        // Where channel `o`'s row `cy` of cells lies in `hist` (and in `out`).
        let cells = |o: usize, cy: usize| o * ncells + cy * ncx..o * ncells + (cy + 1) * ncx;
        // Gradient energy per cell, on a grid padded by one replicated cell on every side.
        let (pw, ph) = (ncx + 2, ncy + 2);
        let energy = &mut self.energy;
        energy.clear();
        energy.resize(ph * pw, 0.0);
        for cy in 0..ncy {
            let e = &mut energy[(cy + 1) * pw + 1..(cy + 1) * pw + 1 + ncx];
            for o in 0..INSENSITIVE {
                let (a, b) = (&hist[cells(o, cy)], &hist[cells(o + INSENSITIVE, cy)]);
                for ((e, &a), &b) in e.iter_mut().zip(a).zip(b) {
                    *e += (a + b) * (a + b);
                }
            }
        }
        for y in 1..=ncy {
            energy[y * pw] = energy[y * pw + 1];
            energy[y * pw + ncx + 1] = energy[y * pw + ncx];
        }
        energy.copy_within(pw..2 * pw, 0);
        energy.copy_within(ncy * pw..(ncy + 1) * pw, (ncy + 1) * pw);
        // The inverse norm of each 2×2 block of the padded grid, by its top-left cell: a cell at
        // (cy, cx) lies in the blocks starting at (cy + a, cx + b), a, b ∈ {0, 1}.
        let nw = ncx + 1;
        let norm = &mut self.norm;
        norm.clear();
        norm.extend((0..=ncy).flat_map(|y| {
            let (top, bottom) = (
                &energy[y * pw..(y + 1) * pw],
                &energy[(y + 1) * pw..(y + 2) * pw],
            );
            (0..nw)
                .map(move |x| 1.0 / (top[x] + top[x + 1] + bottom[x] + bottom[x + 1] + EPS).sqrt())
        }));
        let clip = self.clip;
        // The orientation channels are written once each; the texture ones accumulate.
        let (orient, texture) = out.split_at_mut((SENSITIVE + INSENSITIVE) * ncells);
        texture.fill(0.0);
        let (sensitive, insensitive) = orient.split_at_mut(SENSITIVE * ncells);
        for cy in 0..ncy {
            let (up, down) = (
                &norm[cy * nw..(cy + 1) * nw],
                &norm[(cy + 1) * nw..(cy + 2) * nw],
            );
            // Towards (+x,+y), (+x,−y), (−x,+y), (−x,−y).
            let n = [&down[1..], &up[1..], &down[..ncx], &up[..ncx]];
            let clipped = |v: f32, x: usize| n.map(|n| (v * n[x]).min(clip));
            let (t01, t23) = texture.split_at_mut(2 * ncells);
            let (t0, t1) = t01.split_at_mut(ncells);
            let (t2, t3) = t23.split_at_mut(ncells);
            let row = cells(0, cy);
            let mut tex = [t0, t1, t2, t3].map(|t| &mut t[row.clone()]);
            for o in 0..SENSITIVE {
                let h = &hist[cells(o, cy)];
                let dst = &mut sensitive[cells(o, cy)];
                for (x, (d, &v)) in dst.iter_mut().zip(h).enumerate() {
                    let c = clipped(v, x);
                    *d = 0.5 * (c[0] + c[1] + c[2] + c[3]);
                    for (t, c) in tex.iter_mut().zip(c) {
                        t[x] += c;
                    }
                }
            }
            for o in 0..INSENSITIVE {
                let (a, b) = (&hist[cells(o, cy)], &hist[cells(o + INSENSITIVE, cy)]);
                let dst = &mut insensitive[cells(o, cy)];
                for (x, ((d, &a), &b)) in dst.iter_mut().zip(a).zip(b).enumerate() {
                    let c = clipped(a + b, x);
                    *d = 0.5 * (c[0] + c[1] + c[2] + c[3]);
                }
            }
        }
        texture.iter_mut().for_each(|t| *t *= TEXTURE_WEIGHT);
    }
}

impl FeatureExtractor for Fhog {
    fn channels(&self) -> usize {
        FHOG_CHANNELS
    }

    /// The 18 contrast-sensitive bins over 360° and the 9 insensitive ones over 180°.
    fn orientation_bins(&self) -> Vec<OrientationBins> {
        vec![
            OrientationBins {
                first: 0,
                count: SENSITIVE,
                period: 2.0 * std::f64::consts::PI,
            },
            OrientationBins {
                first: SENSITIVE,
                count: INSENSITIVE,
                period: std::f64::consts::PI,
            },
        ]
    }

    fn cell_size(&self) -> usize {
        self.cell
    }

    /// See [`FeatureExtractor::extract`]; an `out` of the wrong shape is reallocated.
    fn extract(&mut self, patch: ArrayView3<f32>, out: &mut Array3<f32>) {
        let dim = (
            FHOG_CHANNELS,
            patch.dim().1 / self.cell,
            patch.dim().2 / self.cell,
        );
        super::ensure_shape(out, dim);
        if let Some(o) = out.as_slice_mut() {
            self.extract_slice(patch, o);
        }
    }
}

/// For each pixel along an axis of `n` pixels: the two cells it feeds (clamped to the grid of
/// `cells` cells of `cell` pixels) and the weight of the first, from its centre at `(p + ½)/cell − ½`
/// in cell units.
fn fill_table(tab: &mut Vec<(usize, usize, f32)>, n: usize, cell: usize, cells: usize) {
    tab.clear();
    let last = cells.saturating_sub(1) as f32;
    tab.extend((0..n).map(|p| {
        let pos = (p as f32 + 0.5) / cell as f32 - 0.5;
        let f = pos.floor();
        let a = pos - f;
        let c0 = f.clamp(0.0, last) as usize;
        let c1 = (f + 1.0).clamp(0.0, last) as usize;
        (c0, c1, 1.0 - a)
    }));
}

/// One row of the strongest gradient over channels: x, y components and squared magnitude.
#[derive(Debug, Clone, Default)]
struct Gradient {
    x: Vec<f32>,
    y: Vec<f32>,
    m: Vec<f32>,
}

impl Gradient {
    fn resize(&mut self, w: usize) {
        for v in [&mut self.x, &mut self.y, &mut self.m] {
            v.clear();
            v.resize(w, 0.0);
        }
    }
}

/// One row of centred differences (`up`/`down` are the rows above and below, replicated at the
/// border) into `out`, where their squared magnitude beats `prev`'s (else `prev`'s gradient).
/// Reading one buffer and writing another keeps the choice a blend in registers: a choice stored
/// back where it was read becomes a masked store, which is microcoded and slow on AMD cores.
fn row_gradient(up: &[f32], mid: &[f32], down: &[f32], prev: &Gradient, out: &mut Gradient) {
    let w = mid.len();
    let (px, py, pm) = (&prev.x[..w], &prev.y[..w], &prev.m[..w]);
    let (ox, oy, om) = (&mut out.x[..w], &mut out.y[..w], &mut out.m[..w]);
    let keep = |i: usize, dx: f32, dy: f32| {
        let (m, old) = (dx * dx + dy * dy, (px[i], py[i], pm[i]));
        if m > old.2 { (dx, dy, m) } else { old }
    };
    // The two border columns replicate; the interior runs without clamping.
    (ox[0], oy[0], om[0]) = keep(0, mid[1.min(w - 1)] - mid[0], down[0] - up[0]);
    if w > 2 {
        let n = w - 2;
        let (right, left, below, above) = (&mid[2..], &mid[..n], &down[1..=n], &up[1..=n]);
        for i in 0..n {
            (ox[i + 1], oy[i + 1], om[i + 1]) =
                keep(i + 1, right[i] - left[i], below[i] - above[i]);
        }
    }
    if w > 1 {
        let x = w - 1;
        (ox[x], oy[x], om[x]) = keep(x, mid[x] - mid[x - 1], down[x] - up[x]);
    }
}

/// `atan2(y, x)` mapped to `[0, 2π)`, by a minimax polynomial (max error about 1e-5 rad); built
/// from `|x|, |y|` so that negating the vector shifts the result by exactly π up to rounding.
/// Branch-free (selects only), so that a loop over it vectorises; `(0, 0)` gives 0.
fn atan2_positive(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ax < ay { (ax, ay) } else { (ay, ax) };
    let z = if hi > 0.0 { lo / hi } else { 0.0 };
    let z2 = z * z;
    let mut a = z
        * (0.999_977_26
            + z2 * (-0.332_623_47
                + z2 * (0.193_543_46
                    + z2 * (-0.116_432_87 + z2 * (0.052_653_32 - z2 * 0.011_721_2)))));
    a = if ay > ax { PI / 2.0 - a } else { a };
    a = if x < 0.0 { PI - a } else { a };
    a = if y < 0.0 { 2.0 * PI - a } else { a };
    if a >= 2.0 * PI { 0.0 } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_matches_the_library_over_the_circle() {
        for k in 0..3600 {
            let t = k as f32 * 2.0 * PI / 3600.0 + 1e-3;
            let (s, c) = t.sin_cos();
            let want = s.atan2(c).rem_euclid(2.0 * PI);
            let got = atan2_positive(3.0 * s, 3.0 * c);
            let d = (got - want).abs().min(2.0 * PI - (got - want).abs());
            assert!(d < 3e-5, "angle {t}: {got} vs {want}");
        }
        assert_eq!(atan2_positive(0.0, 0.0), 0.0);
        assert!((atan2_positive(0.0, -1.0) - PI).abs() < 1e-6);
        assert!((atan2_positive(1.0, 0.0) - PI / 2.0).abs() < 1e-6);
    }

    #[test]
    fn spatial_table_weights_sum_to_one_and_clamp_at_the_border() {
        let mut tab = Vec::new();
        fill_table(&mut tab, 8, 4, 2);
        // Pixel 0 at -0.375 cells: entirely in cell 0 (its outer share is clamped onto it).
        assert_eq!((tab[0].0, tab[0].1), (0, 0));
        // Pixel 5 at 0.875 cells: 1/8 in cell 0, 7/8 in cell 1.
        assert_eq!((tab[5].0, tab[5].1), (0, 1));
        assert!((tab[5].2 - 0.125).abs() < 1e-6);
    }
}
