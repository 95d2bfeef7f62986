//! The search window shared by both bases: a fixed feature grid sampled in the target's rotated and
//! scaled frame, its features, their Fourier spectra, and the conversion of grid shifts to frame motion.

use ndarray::{Array3, s};
use rayon::prelude::*;

use super::params::WindowParams;
use crate::features::FeatureExtractor;
use crate::fourier::{C32, Fft2, smooth_size};
use crate::geometry::Point;
use crate::imaging::Planar;
use crate::imaging::warp::{Warp, sample_rows_into};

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
    /// With two or more: the bands in which the window is sampled and its features extracted.
    bands: Vec<Band>,
}

/// One horizontal band of the window: its cell rows, the rows sampled around them, and its own
/// extractor and buffers.
struct Band {
    extractor: Box<dyn FeatureExtractor>,
    /// The band's cell rows `[first, end)` and the first cell row sampled (`first − margin`,
    /// clipped to the grid).
    first: usize,
    end: usize,
    from: usize,
    patch: Planar,
    feat: Array3<f32>,
}

impl Band {
    fn duplicate(&self) -> Self {
        Self {
            extractor: self.extractor.boxed_clone(),
            patch: self.patch.clone(),
            feat: self.feat.clone(),
            ..*self
        }
    }
}

/// `count` bands of the `gh` cell rows of a grid with `margin` rows of context, or none when the
/// extractor cannot work in bands or one band would do.
fn make_bands(extractor: &dyn FeatureExtractor, count: usize, gh: usize, gw: usize, cell: usize) -> Vec<Band> {
    let Some(margin) = extractor.band_margin() else { return Vec::new() };
    let count = count.min(gh);
    if count < 2 {
        return Vec::new();
    }
    (0..count)
        .map(|b| {
            let (first, end) = (b * gh / count, (b + 1) * gh / count);
            let from = first.saturating_sub(margin);
            let to = (end + margin).min(gh);
            Band {
                extractor: extractor.boxed_clone(),
                first,
                end,
                from,
                patch: Planar::zeros((3, (to - from) * cell, gw * cell)),
                feat: Array3::zeros((extractor.channels(), to - from, gw)),
            }
        })
        .collect()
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
            bands: make_bands(extractor.as_ref(), p.bands, gh, gw, cell),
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
            bands: self.bands.iter().map(Band::duplicate).collect(),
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
    pub fn features(&mut self, frame: &Planar, centre: Point, angle: f64, scale: f64) -> &Array3<f32> {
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
        let (cell, height) = (self.cell, self.gh * self.cell);
        if self.bands.is_empty() {
            sample_rows_into(frame.view(), &warp, height, 0, &mut self.patch);
            self.extractor.extract(self.patch.view(), &mut self.feat);
            return &self.feat;
        }
        self.bands.par_iter_mut().for_each(|b| {
            if b.patch.dim().0 != fc {
                b.patch = Planar::zeros((fc, b.patch.dim().1, b.patch.dim().2));
            }
            sample_rows_into(frame.view(), &warp, height, b.from * cell, &mut b.patch);
            b.extractor.extract(b.patch.view(), &mut b.feat);
        });
        // Each band's own rows into the whole window's patch and features.
        for b in &self.bands {
            let (skip, rows) = (b.first - b.from, b.end - b.first);
            self.patch
                .slice_mut(s![.., b.first * cell..b.end * cell, ..])
                .assign(&b.patch.slice(s![.., skip * cell..(skip + rows) * cell, ..]));
            self.feat.slice_mut(s![.., b.first..b.end, ..]).assign(&b.feat.slice(s![.., skip..skip + rows, ..]));
        }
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

    /// Spectra of the features extracted last, optionally windowed.
    pub fn transform_features(&mut self, window: Option<&[f32]>, out: &mut [Vec<C32>]) {
        let n = self.gh * self.gw;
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
            self.fft.forward(&self.real, spec);
        }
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
        return Err(super::TrackError::BadFrame(format!("empty frame {c}×{h}×{w}")));
    }
    Ok(())
}

/// Scale factors `step^k` for `k = −(n−1)/2 … (n−1)/2` (`n` made odd, at least 1).
pub fn scale_factors(count: usize, step: f64) -> Vec<f64> {
    let half = (count.max(1) - 1) / 2;
    (0..=2 * half).map(|k| step.powi(k as i32 - half as i32)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{FeatureConfig, HandCrafted};
    use crate::synth::{SynthConfig, generate};

    /// Features and patch of a rotated, scaled window, sampled in `bands` bands.
    fn sample(bands: usize, cfg: &FeatureConfig, frame: &Planar) -> (Array3<f32>, Planar) {
        let p = WindowParams { bands, ..WindowParams::default() };
        let extractor = Box::new(HandCrafted::new(cfg).expect("features"));
        let mut s = Sampler::new(extractor, 37.0, 23.0, &p);
        let feat = s.features(frame, Point::new(101.3, 87.6), 0.37, 1.07).clone();
        (feat, s.patch().clone())
    }

    #[test]
    fn bands_give_the_same_features_bit_for_bit() {
        let frame = generate(&SynthConfig::rotating()).frame(5);
        for cfg in [
            FeatureConfig::default(),
            FeatureConfig { fhog: false, ..FeatureConfig::default() },
            FeatureConfig { grey: false, colour: false, ..FeatureConfig::default() },
        ] {
            let (whole, patch) = sample(1, &cfg, &frame);
            for bands in [2, 3, 7] {
                let (feat, banded_patch) = sample(bands, &cfg, &frame);
                assert_eq!(feat, whole, "{bands} bands, {cfg:?}");
                assert_eq!(banded_patch, patch, "{bands} bands, {cfg:?}");
            }
        }
    }
}
