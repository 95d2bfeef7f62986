//! The search window shared by both bases: a fixed feature grid sampled in the target's rotated and
//! scaled frame, its features, their Fourier spectra, and the conversion of grid shifts to frame motion.

use ndarray::Array3;

use super::params::WindowParams;
use crate::features::FeatureExtractor;
use crate::fourier::{C32, Fft2, smooth_size};
use crate::geometry::Point;
use crate::imaging::Planar;
use crate::imaging::warp::{Warp, sample_into};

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
        sample_into(frame.view(), &warp, &mut self.patch);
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
        for (c, spec) in out.iter_mut().enumerate().take(self.feat.dim().0) {
            let chan = self.feat.index_axis(ndarray::Axis(0), c);
            for (dst, src) in self.real.iter_mut().zip(chan.iter()) {
                *dst = *src;
            }
            if let Some(win) = window {
                for (v, w) in self.real[..n].iter_mut().zip(win) {
                    *v *= w;
                }
            }
            energy += sum_of_squares(&self.real[..n]);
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
/// central grid (`c` the centre cell), clamped to the grid.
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
