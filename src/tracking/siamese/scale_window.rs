//! One scale of the SiamFC-style search: its sampler, features, normalised correlation with the
//! nearest exemplars and their windowed response maps.

use ndarray::Array3;

use crate::features::ensure_shape;
use crate::fourier::{C32, find_peak};
use crate::geometry::Point;
use crate::imaging::Planar;
use crate::tracking::ncc::{CrossSpectra, Ncc};
use crate::tracking::sampling::{Resampler, Sampler};

/// One scale of the search: its sampler (feature extractor, FFT plans) and buffers.
pub(super) struct ScaleWindow {
    pub sampler: Sampler,
    /// Scale factor relative to the current target scale.
    pub factor: f64,
    /// Copy of the search features (centred per channel).
    pub feat: Array3<f32>,
    /// The normalised correlation of the centred features with the exemplars.
    pub ncc: Ncc,
    /// Per nearest angle: the normalised, windowed response map, its peak value and the peak of
    /// the normalised correlation alone (a cosine similarity with the exemplar).
    pub maps: Vec<Vec<f32>>,
    pub peaks: Vec<f64>,
    pub similarity: Vec<f64>,
    /// Resamples the central scale's grid to this one's (`scale.feature_pyramid`).
    pub resampler: Resampler,
}

/// What every lane reads in a frame.
pub(super) struct Search<'a> {
    pub frame: &'a Planar,
    pub centre: Point,
    pub angle: f64,
    pub scale: f64,
    pub exemplars: &'a [Vec<Vec<f32>>],
    pub nearest: &'a [usize],
    pub masks: &'a [Vec<C32>],
    pub window: &'a [f32],
    pub window_influence: f32,
}

impl ScaleWindow {
    pub fn new(sampler: Sampler, factor: f64, k: usize) -> Self {
        let (gh, gw) = (sampler.gh, sampler.gw);
        let n = gh * gw;
        Self {
            feat: Array3::zeros((sampler.channels(), gh, gw)),
            ncc: Ncc::new(&sampler),
            maps: vec![vec![0.0; n]; k],
            peaks: vec![0.0; k],
            similarity: vec![0.0; k],
            resampler: Resampler::new(gh, gw, factor),
            sampler,
            factor,
        }
    }

    /// Samples this scale's window and extracts its features.
    pub fn sample(&mut self, s: &Search) {
        let sampled = self
            .sampler
            .features(s.frame, s.centre, s.angle, s.scale * self.factor);
        ensure_shape(&mut self.feat, sampled.dim());
        self.feat.assign(sampled);
    }

    /// [`sample`](Self::sample), with `beside` run on the sampled patch during the extraction.
    pub fn sample_beside(&mut self, s: &Search, beside: impl FnOnce(&Planar) + Send) {
        let sampled =
            self.sampler
                .features_beside(s.frame, s.centre, s.angle, s.scale * self.factor, beside);
        ensure_shape(&mut self.feat, sampled.dim());
        self.feat.assign(sampled);
    }

    /// This scale's features resampled (bilinear) from those of the central scale.
    pub fn resample(&mut self, central: &Array3<f32>) {
        self.resampler.apply(central, &mut self.feat);
    }

    /// Centres the features and loads their spectra for the correlation.
    pub fn load(&mut self) {
        self.ncc.load(self.sampler.fft(), &mut self.feat);
    }

    /// The responses to the exemplar of every nearest angle, from this lane's cross-spectra
    /// (search `index` of `cross`): normalised, windowed, and their peaks.
    pub fn respond(&mut self, s: &Search, cross: &CrossSpectra, index: usize) {
        let (gh, gw) = (self.sampler.gh, self.sampler.gw);
        let wi = s.window_influence;
        self.ncc.respond(
            self.sampler.fft(),
            cross,
            index,
            s.masks,
            s.nearest,
            &mut self.maps,
        );
        let per_angle = self
            .maps
            .iter_mut()
            .zip(self.peaks.iter_mut())
            .zip(self.similarity.iter_mut());
        for ((map, peak), similarity) in per_angle {
            let mut best = f32::NEG_INFINITY;
            for (v, w) in map.iter_mut().zip(s.window) {
                best = best.max(*v);
                *v = (1.0 - wi) * *v + wi * w;
            }
            *similarity = best as f64;
            *peak = find_peak(map, gh, gw).value as f64;
        }
    }
}
