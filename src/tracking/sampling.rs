//! The search window shared by both bases: a fixed feature grid sampled in the target's rotated and
//! scaled frame, its features, their Fourier spectra, and the conversion of grid shifts to frame motion.

use ndarray::Array3;

use super::params::WindowParams;
use crate::features::{FeatureExtractor, OrientationBins};
use crate::fourier::{C32, Fft2, smooth_size};
use crate::geometry::Point;
use crate::imaging::Planar;
use crate::imaging::warp::{Border, Warp, sample_into};

/// Smallest feature grid side.
const MIN_CELLS: usize = 8;

/// A fixed-size sampler: patch and feature buffers, FFT plans and per-channel spectra, all reused.
pub struct Sampler {
    extractor: Box<dyn FeatureExtractor>,
    cell: usize,
    /// Feature grid height and width.
    pub gh: usize,
    pub gw: usize,
    /// Frame pixels per patch pixel at relative scale 1.
    base_scale: f64,
    patch: Planar,
    feat: Array3<f32>,
    fft: Fft2,
    real: Vec<f32>,
}

impl Sampler {
    /// A sampler for a `w × h` target (pixels), with the search window and grid of `p`.
    pub fn new(extractor: Box<dyn FeatureExtractor>, w: f64, h: f64, p: &WindowParams) -> Self {
        let cell = extractor.cell_size().max(1);
        let extra = (p.padding - 1.0).max(0.0) * (w + h) / 2.0;
        let (ww, wh) = (w + extra, h + extra);
        let cells = p.cells.max(MIN_CELLS) as f64;
        let mut base_scale = (ww * wh).sqrt() / (cells * cell as f64);
        let max_cells = p.max_cells.max(MIN_CELLS);
        // Cap the longer side at `max_cells` (coarser cells for very elongated windows).
        let longest = ww.max(wh) / (base_scale * cell as f64);
        if longest > max_cells as f64 {
            base_scale *= longest / max_cells as f64;
        }
        let side = |len: f64| {
            let n = (len / (base_scale * cell as f64)).round() as usize;
            let n = smooth_size(n.max(MIN_CELLS));
            if n > max_cells { max_cells } else { n }
        };
        let (gh, gw) = (side(wh), side(ww));
        let channels = extractor.channels();
        Self {
            cell,
            gh,
            gw,
            base_scale,
            patch: Planar::zeros((3, gh * cell, gw * cell)),
            feat: Array3::zeros((channels, gh, gw)),
            fft: Fft2::new(gh, gw),
            real: vec![0.0; gh * gw],
            extractor,
        }
    }

    /// An independent sampler with the same geometry and a copy of the feature extractor.
    pub fn duplicate(&self) -> Self {
        Self {
            extractor: self.extractor.boxed_clone(),
            cell: self.cell,
            gh: self.gh,
            gw: self.gw,
            base_scale: self.base_scale,
            patch: self.patch.clone(),
            feat: self.feat.clone(),
            fft: Fft2::new(self.gh, self.gw),
            real: self.real.clone(),
        }
    }

    /// A sampler with the same cells and a grid about `factor` times larger per side (at most
    /// `max_cells`), keeping each side's parity so that both grids share their centre cell.
    pub fn widened(&self, factor: f64, max_cells: usize) -> Self {
        let side = |n: usize| {
            let cap = max_cells.max(n);
            let want = ((n as f64 * factor.max(1.0)).round() as usize).clamp(n, cap);
            // The smallest 2,3-smooth size of n's parity from `want` up, else the largest below.
            let ok = |m: usize| m % 2 == n % 2 && smooth_size(m) == m;
            (want..=cap)
                .find(|&m| ok(m))
                .or_else(|| (n..want).rev().find(|&m| ok(m)))
                .unwrap_or(n)
        };
        let (gh, gw) = (side(self.gh), side(self.gw));
        Self {
            extractor: self.extractor.boxed_clone(),
            cell: self.cell,
            gh,
            gw,
            base_scale: self.base_scale,
            patch: Planar::zeros((3, gh * self.cell, gw * self.cell)),
            feat: Array3::zeros((self.channels(), gh, gw)),
            fft: Fft2::new(gh, gw),
            real: vec![0.0; gh * gw],
        }
    }

    /// The patch sampled last (`channels × gh·cell × gw·cell`).
    pub fn patch(&self) -> &Planar {
        &self.patch
    }

    /// Patch pixels per feature cell.
    pub fn cell(&self) -> usize {
        self.cell
    }

    /// Length of the grid's spectra.
    pub fn fft_len(&self) -> usize {
        self.fft.spectrum_len()
    }

    /// Gives the feature extractor back (to re-initialise on another target).
    pub fn into_extractor(self) -> Box<dyn FeatureExtractor> {
        self.extractor
    }

    /// The extractor's orientation histograms (see [`FeatureExtractor::orientation_bins`]).
    pub fn orientation_bins(&self) -> Vec<OrientationBins> {
        self.extractor.orientation_bins()
    }

    /// Feature channels.
    pub fn channels(&self) -> usize {
        self.feat.dim().0
    }

    /// Frame pixels per feature cell at relative scale 1.
    pub fn cell_pixels(&self) -> f64 {
        self.base_scale * self.cell as f64
    }

    /// The FFT plans of the grid.
    pub fn fft(&mut self) -> &mut Fft2 {
        &mut self.fft
    }

    /// Buffers for the spectra of every channel.
    pub fn new_spectra(&self) -> Vec<Vec<C32>> {
        vec![vec![C32::default(); self.fft.spectrum_len()]; self.channels()]
    }

    /// Samples the window centred at `centre`, rotated by `angle` and scaled by `scale` and
    /// extracts its features (`channels × gh × gw`).
    pub fn features(
        &mut self,
        frame: &Planar,
        centre: Point,
        angle: f64,
        scale: f64,
    ) -> &Array3<f32> {
        self.sample_patch(frame, centre, angle, scale);
        self.extract_patch()
    }

    /// Extracts the features of the patch sampled last (by [`sample_patch`](Self::sample_patch)).
    pub fn extract_patch(&mut self) -> &Array3<f32> {
        self.extractor.extract(self.patch.view(), &mut self.feat);
        &self.feat
    }

    /// The features extracted (or written through [`features_mut`](Self::features_mut)) last.
    pub fn last_features(&self) -> &Array3<f32> {
        &self.feat
    }

    /// The feature buffer, to fill from elsewhere (a feature pyramid) before
    /// [`transform_features`](Self::transform_features).
    pub fn features_mut(&mut self) -> &mut Array3<f32> {
        &mut self.feat
    }

    /// Samples the window's patch (see [`features`](Self::features)).
    pub fn sample_patch(&mut self, frame: &Planar, centre: Point, angle: f64, scale: f64) {
        let fc = frame.dim().0;
        if self.patch.dim().0 != fc {
            self.patch = Planar::zeros((fc, self.gh * self.cell, self.gw * self.cell));
        }
        let warp = Warp {
            cx: centre.x,
            cy: centre.y,
            angle,
            scale: self.base_scale * scale,
        };
        sample_into(frame.view(), &warp, Border::Replicate, &mut self.patch);
    }

    /// [`features`](Self::features), with `beside` run on the sampled patch in parallel with the
    /// feature extraction (on rayon's current pool).
    pub fn features_beside(
        &mut self,
        frame: &Planar,
        centre: Point,
        angle: f64,
        scale: f64,
        beside: impl FnOnce(&Planar) + Send,
    ) -> &Array3<f32> {
        self.sample_patch(frame, centre, angle, scale);
        let (extractor, patch, feat) = (&mut self.extractor, &self.patch, &mut self.feat);
        rayon::join(|| extractor.extract(patch.view(), feat), || beside(patch));
        &self.feat
    }

    /// Spectra of the features of a window (see [`features`](Self::features)), each channel first
    /// multiplied by `window` (row-major `gh × gw`) when one is given.
    pub fn spectra(
        &mut self,
        frame: &Planar,
        centre: Point,
        angle: f64,
        scale: f64,
        window: Option<&[f32]>,
        out: &mut [Vec<C32>],
    ) {
        self.features(frame, centre, angle, scale);
        self.transform_features(window, out);
    }

    /// Spectra of the features extracted last, optionally windowed; returns the (windowed)
    /// features' energy, their sum of squares.
    pub fn transform_features(&mut self, window: Option<&[f32]>, out: &mut [Vec<C32>]) -> f64 {
        let n = self.gh * self.gw;
        let mut energy = 0.0;
        // The features are owned, in standard layout: each channel is one slice of `n` values.
        let feat = self.feat.as_slice().unwrap_or(&[]);
        for (chan, spec) in feat.chunks_exact(n).zip(out.iter_mut()) {
            let real = &mut self.real[..n];
            match window {
                Some(win) => {
                    for ((v, &x), &w) in real.iter_mut().zip(chan).zip(win) {
                        *v = x * w;
                    }
                }
                None => real.copy_from_slice(chan),
            }
            energy += sum_of_squares(real);
            self.fft.forward(&self.real, spec);
        }
        energy
    }

    /// Inverse transform of a response spectrum into a real `gh × gw` map (the spectrum is scratch).
    pub fn response(&mut self, spec: &mut [C32], out: &mut [f32]) {
        self.fft.inverse(spec, out);
    }

    /// Frame displacement of a grid shift `(dy, dx)` cells in a window at `angle` and `scale`.
    pub fn to_frame(&self, dy: f64, dx: f64, angle: f64, scale: f64) -> (f64, f64) {
        let k = self.cell_pixels() * scale;
        let (u, v) = (dx * k, dy * k);
        let (s, c) = angle.sin_cos();
        (c * u - s * v, s * u + c * v)
    }
}

impl Sampler {
    /// Grid shift `(dy, dx)` cells of a frame displacement `(ox, oy)` in a window at `angle` and
    /// `scale` (inverse of [`to_frame`](Sampler::to_frame)).
    pub fn from_frame(&self, ox: f64, oy: f64, angle: f64, scale: f64) -> (f64, f64) {
        let k = (self.cell_pixels() * scale).max(1e-12);
        let (s, c) = angle.sin_cos();
        let (u, v) = (c * ox + s * oy, -s * ox + c * oy);
        (v / k, u / k)
    }
}

/// Bilinear resampling of a feature grid to the grid of another scale (an fDSST-style feature
/// pyramid, `scale.feature_pyramid`): cell `i` of a side reads position `c + (i − c)·ratio` of the
/// central grid (`c` the centre cell), clamped to the grid. The separable, unturned case of
/// [`FeatureTurn`]'s cell sampling (same values, fewer operations).
pub struct Resampler {
    /// Taps `(from, to, weight of to)` per row and per column.
    rows: Vec<(usize, usize, f32)>,
    cols: Vec<(usize, usize, f32)>,
    /// One channel's source rows resampled along the columns (scratch).
    across: Vec<f32>,
}

impl Resampler {
    /// Taps for a `gh × gw` grid at `ratio` times the central grid's scale.
    pub fn new(gh: usize, gw: usize, ratio: f64) -> Self {
        let taps = |n: usize| {
            let c = (n as f64 - 1.0) / 2.0;
            let last = n.saturating_sub(1);
            (0..n)
                .map(|i| {
                    let y = (c + (i as f64 - c) * ratio).clamp(0.0, last as f64);
                    let y0 = (y.floor() as usize).min(last);
                    (y0, (y0 + 1).min(last), (y - y0 as f64) as f32)
                })
                .collect()
        };
        Self {
            rows: taps(gh),
            cols: taps(gw),
            across: vec![0.0; gh * gw],
        }
    }

    /// Writes every channel of `central` resampled into `out` (same shape): each source row is
    /// resampled along the columns once, then each output row blends two of those rows.
    pub fn apply(&mut self, central: &Array3<f32>, out: &mut Array3<f32>) {
        let gw = self.cols.len();
        for (mut out, src) in out.outer_iter_mut().zip(central.outer_iter()) {
            let (Some(out), Some(src)) = (out.as_slice_mut(), src.as_slice()) else {
                continue;
            };
            for (across, row) in self.across.chunks_exact_mut(gw).zip(src.chunks_exact(gw)) {
                for (o, &(x0, x1, wx)) in across.iter_mut().zip(&self.cols) {
                    *o = row[x0] + wx * (row[x1] - row[x0]);
                }
            }
            for (row, &(y0, y1, wy)) in out.chunks_exact_mut(gw).zip(&self.rows) {
                let (top, bottom) = (
                    &self.across[y0 * gw..(y0 + 1) * gw],
                    &self.across[y1 * gw..(y1 + 1) * gw],
                );
                for ((o, &t), &b) in row.iter_mut().zip(top).zip(bottom) {
                    *o = t + wy * (b - t);
                }
            }
        }
    }
}

/// The features of a window turned by `angle` and scaled by `ratio`, derived from those of the
/// unturned window (`rotation.feature_turn`): each cell reads the turned position of the source
/// grid bilinearly (clamped to it), and orientation histograms move by `angle` (linearly between
/// neighbouring bins). An approximation: the turned cells blur and the histograms were binned in
/// the other frame.
pub struct FeatureTurn {
    /// Per output cell: the source cell above-left of its position, the offsets to the right and
    /// lower neighbours (0 at the grid's edge) and the weights of those neighbours.
    taps: Vec<(usize, usize, usize, f32, f32)>,
    /// Per orientation histogram: its channels and the source position of its bin 0, in bins.
    bins: Vec<(OrientationBins, f64)>,
    /// The turned histogram channels before their bins move (scratch).
    turned: Vec<f32>,
}

impl FeatureTurn {
    /// Taps for a `gh × gw` grid turned by `angle` (radians) at `ratio` times the source scale.
    pub fn new(gh: usize, gw: usize, ratio: f64, angle: f64, bins: &[OrientationBins]) -> Self {
        let (cy, cx) = ((gh as f64 - 1.0) / 2.0, (gw as f64 - 1.0) / 2.0);
        let (s, c) = angle.sin_cos();
        let (lx, ly) = (gw.saturating_sub(1) as f64, gh.saturating_sub(1) as f64);
        let mut taps = Vec::with_capacity(gh * gw);
        for i in 0..gh {
            for j in 0..gw {
                let (u, v) = ((j as f64 - cx) * ratio, (i as f64 - cy) * ratio);
                let x = (cx + c * u - s * v).clamp(0.0, lx);
                let y = (cy + s * u + c * v).clamp(0.0, ly);
                let (x0, y0) = (x as usize, y as usize);
                let dx = usize::from(x0 + 1 < gw);
                let dy = if y0 + 1 < gh { gw } else { 0 };
                let (wx, wy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
                taps.push((y0 * gw + x0, dx, dy, wx, wy));
            }
        }
        let most = bins.iter().map(|b| b.count).max().unwrap_or(0);
        Self {
            taps,
            bins: bins
                .iter()
                .map(|b| (*b, angle * b.count as f64 / b.period.max(1e-9)))
                .collect(),
            turned: vec![0.0; most * gh * gw],
        }
    }

    /// Writes `src` turned into `out` (same shape).
    pub fn apply(&mut self, src: &Array3<f32>, out: &mut Array3<f32>) {
        let (ch, gh, gw) = src.dim();
        let n = gh * gw;
        let (Some(src), Some(dst)) = (src.as_slice(), out.as_slice_mut()) else {
            return;
        };
        if dst.len() != src.len() || self.taps.len() != n {
            return;
        }
        let turn = |from: &[f32], to: &mut [f32]| {
            for (o, &(b, dx, dy, wx, wy)) in to.iter_mut().zip(&self.taps) {
                let top = from[b] + wx * (from[b + dx] - from[b]);
                let bottom = from[b + dy] + wx * (from[b + dy + dx] - from[b + dy]);
                *o = top + wy * (bottom - top);
            }
        };
        for c in 0..ch {
            turn(&src[c * n..(c + 1) * n], &mut dst[c * n..(c + 1) * n]);
        }
        for &(group, shift) in &self.bins {
            let (first, count) = (group.first, group.count);
            if first + count > ch || count == 0 {
                continue;
            }
            let turned = &mut self.turned[..count * n];
            turned.copy_from_slice(&dst[first * n..(first + count) * n]);
            for o in 0..count {
                let at = o as f64 + shift;
                let lower = at.floor();
                let t = (at - lower) as f32;
                let a = (lower as i64).rem_euclid(count as i64) as usize;
                let b = (a + 1) % count;
                let (pa, pb) = (&turned[a * n..(a + 1) * n], &turned[b * n..(b + 1) * n]);
                for ((d, &x), &y) in dst[(first + o) * n..(first + o + 1) * n]
                    .iter_mut()
                    .zip(pa)
                    .zip(pb)
                {
                    *d = x + t * (y - x);
                }
            }
        }
    }
}

/// `Σ v²` in eight independent partial sums (so that it vectorises), accumulated in `f64`.
fn sum_of_squares(v: &[f32]) -> f64 {
    let mut acc = [0f32; 8];
    let chunks = v.chunks_exact(8);
    let tail: f32 = chunks.remainder().iter().map(|x| x * x).sum();
    for c in chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += x * x;
        }
    }
    acc.iter().map(|&a| f64::from(a)).sum::<f64>() + f64::from(tail)
}

/// Keeps a centre inside the frame.
pub fn clamp_to_frame(p: Point, frame: &Planar) -> Point {
    let (_, h, w) = frame.dim();
    Point::new(
        p.x.clamp(0.0, (w.max(1) - 1) as f64),
        p.y.clamp(0.0, (h.max(1) - 1) as f64),
    )
}

/// Refuses empty frames and frames with values that cannot be sampled.
pub fn check_frame(frame: &Planar) -> Result<(), super::TrackError> {
    let (c, h, w) = frame.dim();
    if c == 0 || h == 0 || w == 0 {
        return Err(super::TrackError::BadFrame(format!(
            "empty frame {c}×{h}×{w}"
        )));
    }
    Ok(())
}

/// Scale factors `step^k` for `k = −(n−1)/2 … (n−1)/2` (`n` made odd, at least 1).
pub fn scale_factors(count: usize, step: f64) -> Vec<f64> {
    let half = (count.max(1) - 1) / 2;
    (0..=2 * half)
        .map(|k| step.powi(k as i32 - half as i32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{FeatureConfig, HandCrafted};

    fn bins() -> Vec<OrientationBins> {
        vec![OrientationBins {
            first: 0,
            count: 18,
            period: 2.0 * std::f64::consts::PI,
        }]
    }

    #[test]
    fn an_unturned_unscaled_turn_is_the_identity() {
        let src = Array3::from_shape_fn((19, 12, 10), |(c, i, j)| (c * 7 + i * 3 + j) as f32);
        let mut out = Array3::zeros(src.dim());
        FeatureTurn::new(12, 10, 1.0, 0.0, &bins()).apply(&src, &mut out);
        assert_eq!(out, src);
    }

    #[test]
    fn a_turn_moves_cells_and_orientation_bins() {
        // One bin width (20°): on a uniform grid, bin o takes what bin o + 1 held; channel 18 is
        // not a histogram and keeps its value.
        let src = Array3::from_shape_fn((19, 9, 9), |(c, _, _)| c as f32);
        let mut out = Array3::zeros(src.dim());
        FeatureTurn::new(9, 9, 1.0, 20f64.to_radians(), &bins()).apply(&src, &mut out);
        for c in 0..18 {
            assert!(
                (out[[c, 4, 4]] - ((c + 1) % 18) as f32).abs() < 1e-4,
                "bin {c}"
            );
        }
        assert!((out[[18, 4, 4]] - 18.0).abs() < 1e-4);
        // A quarter turn moves a marked cell by a quarter turn about the centre: output cell
        // (i, j) reads source (cy + (j − cx), cx − (i − cy)) in (row, column).
        let mut src = Array3::zeros((1, 9, 9));
        src[[0, 1, 4]] = 1.0;
        let mut out = Array3::zeros(src.dim());
        FeatureTurn::new(9, 9, 1.0, std::f64::consts::FRAC_PI_2, &[]).apply(&src, &mut out);
        let marked: Vec<_> = out
            .indexed_iter()
            .filter(|(_, v)| **v > 0.5)
            .map(|(i, _)| i)
            .collect();
        assert_eq!(marked, vec![(0, 4, 1)]);
    }

    #[test]
    fn turned_features_approach_those_of_the_turned_window() {
        use crate::synth::{SynthConfig, generate};
        let frame = generate(&SynthConfig::rotating()).frame(0);
        let mut sampler = Sampler::new(
            Box::new(HandCrafted::new(&FeatureConfig::default()).unwrap()),
            64.0,
            40.0,
            &WindowParams::default(),
        );
        let (cx, cy) = (frame.dim().2 as f64 / 2.0, frame.dim().1 as f64 / 2.0);
        let centre = Point::new(cx, cy);
        let zeta = 8f64.to_radians();
        let flat = sampler.features(&frame, centre, 0.0, 1.0).clone();
        let real = sampler.features(&frame, centre, zeta, 1.0).clone();
        let mut turned = Array3::zeros(flat.dim());
        FeatureTurn::new(
            sampler.gh,
            sampler.gw,
            1.0,
            zeta,
            &sampler.orientation_bins(),
        )
        .apply(&flat, &mut turned);
        let distance = |a: &Array3<f32>| (a - &real).mapv(|v| v * v).sum();
        let (d_flat, d_turned) = (distance(&flat), distance(&turned));
        assert!(
            d_turned < 0.6 * d_flat,
            "turned {d_turned} vs unturned {d_flat}"
        );
    }

    #[test]
    fn a_widened_grid_keeps_the_cells_and_the_centre_cell() {
        let extractor = HandCrafted::new(&FeatureConfig::default()).unwrap();
        let base = Sampler::new(Box::new(extractor), 60.0, 30.0, &WindowParams::default());
        for (factor, cap) in [(2.0, 128), (1.5, 128), (2.0, 40), (1.0, 128)] {
            let wide = base.widened(factor, cap);
            assert_eq!(wide.cell_pixels(), base.cell_pixels());
            for (n, m) in [(base.gh, wide.gh), (base.gw, wide.gw)] {
                assert_eq!(smooth_size(m), m, "{m} is not 2,3-smooth");
                assert_eq!(m % 2, n % 2, "{n} -> {m} changes parity");
                assert!(m >= n && m <= cap.max(n), "{n} -> {m} (cap {cap})");
                if factor == 1.0 {
                    assert_eq!(m, n);
                } else if cap == 128 {
                    assert!(
                        m as f64 >= n as f64 * factor - 1.0,
                        "{n} -> {m} for {factor}"
                    );
                }
            }
        }
    }
}
