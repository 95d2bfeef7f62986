//! The SiamFC-style exemplar bank: the first frame's target sampled at each bank angle, masked to
//! the target plus context, centred, normalised and transformed when an angle is first searched
//! (a target that never turns far never pays for the rest of the circle).

use ndarray::{Array3, Axis};

use crate::fourier::{C32, split_into};
use crate::geometry::{Point, RotatedRect};
use crate::imaging::Planar;
use crate::tracking::ncc::centre_channels;
use crate::tracking::sampling::Sampler;

/// The exemplars of every bank angle.
pub(super) struct Exemplars {
    /// Bank angles relative to the initial angle.
    pub angles: Vec<f64>,
    /// Per bank angle, per channel: spectrum of the zero-mean, unit-norm, masked exemplar, in
    /// split layout (filled by [`build`](Self::build)).
    pub spectra: Vec<Vec<Vec<f32>>>,
    /// Per bank angle: its exemplar mask on the grid, and the mask's spectrum (for the local
    /// energy of the search features).
    pub mask_grids: Vec<Vec<f32>>,
    pub masks: Vec<Vec<C32>>,
    /// Which angles' spectra are built.
    built: Vec<bool>,
    /// What the unbuilt exemplars are sampled from; dropped once every angle is built.
    source: Option<Source>,
}

/// The first frame and the target in it, with a sampler and buffers for the exemplars still to
/// build.
struct Source {
    frame: Planar,
    centre: Point,
    angle: f64,
    sampler: Sampler,
    feat: Array3<f32>,
    real: Vec<f32>,
    spec: Vec<C32>,
}

impl Exemplars {
    /// The bank of `target` in `frame` at each of `angles` on `sampler`'s grid, the mask covering
    /// the target plus `context` of its mean side. The masks are made now, the exemplars by
    /// [`build`](Self::build).
    pub fn new(
        sampler: &Sampler,
        frame: &Planar,
        target: RotatedRect,
        context: f64,
        angles: Vec<f64>,
    ) -> Self {
        let (gh, gw) = (sampler.gh, sampler.gw);
        let ctx = context.max(0.0) * (target.w + target.h) / 2.0;
        let (mw, mh) = (
            (target.w + ctx) / sampler.cell_pixels(),
            (target.h + ctx) / sampler.cell_pixels(),
        );
        let mut sampler = sampler.duplicate();
        let (n, len) = (angles.len(), sampler.fft_len());
        let mut bank = Self {
            spectra: vec![vec![vec![0.0; 2 * len]; sampler.channels()]; n],
            masks: Vec::with_capacity(n),
            mask_grids: Vec::with_capacity(n),
            built: vec![false; n],
            source: None,
            angles: Vec::new(),
        };
        for &beta in &angles {
            let mask = exemplar_mask(gh, gw, mw, mh, beta);
            let mut spectrum = vec![C32::default(); len];
            sampler.fft().forward(&mask, &mut spectrum);
            bank.masks.push(spectrum);
            bank.mask_grids.push(mask);
        }
        bank.angles = angles;
        bank.source = Some(Source {
            frame: frame.clone(),
            centre: Point::new(target.cx, target.cy),
            angle: target.angle,
            feat: Array3::zeros((sampler.channels(), gh, gw)),
            real: vec![0.0; gh * gw],
            spec: vec![C32::default(); len],
            sampler,
        });
        bank
    }

    /// Builds the exemplars of the bank angles `indices` that are not built yet.
    pub fn build(&mut self, indices: &[usize]) {
        let Some(src) = self.source.as_mut() else {
            return;
        };
        let mut fresh = false;
        for &k in indices {
            if k >= self.built.len() || self.built[k] {
                continue;
            }
            // Sampling at −β shows the target turned by +β in the window's axes.
            let angle = src.angle - self.angles[k];
            src.exemplar_spectra(angle, &self.mask_grids[k], &mut self.spectra[k]);
            self.built[k] = true;
            fresh = true;
        }
        if fresh && self.built.iter().all(|&b| b) {
            self.source = None;
        }
    }
}

impl Source {
    /// The per-channel spectra of the exemplar sampled at `angle` into `out`: masked, zero-mean
    /// and of unit norm over the mask.
    fn exemplar_spectra(&mut self, angle: f64, mask: &[f32], out: &mut [Vec<f32>]) {
        self.feat
            .assign(self.sampler.features(&self.frame, self.centre, angle, 1.0));
        let feat = &mut self.feat;
        centre_channels(feat, Some(mask));
        let norm: f64 = feat
            .axis_iter(Axis(0))
            .map(|c| {
                c.iter()
                    .zip(mask)
                    .map(|(v, m)| ((v * m) as f64).powi(2))
                    .sum::<f64>()
            })
            .sum::<f64>()
            .sqrt();
        let inv = if norm > 1e-12 {
            (1.0 / norm) as f32
        } else {
            0.0
        };
        for (c, split) in out.iter_mut().enumerate() {
            for ((r, v), m) in self
                .real
                .iter_mut()
                .zip(feat.index_axis(Axis(0), c).iter())
                .zip(mask)
            {
                *r = v * m * inv;
            }
            self.sampler.fft().forward(&self.real, &mut self.spec);
            split_into(&self.spec, split);
        }
    }
}

/// The cells of a `gh × gw` grid covered by a `mw × mh`-cell box at its centre, turned by `beta`
/// as the exemplar sampled at `−beta` shows the target (each side at least one cell).
pub(super) fn exemplar_mask(gh: usize, gw: usize, mw: f64, mh: f64, beta: f64) -> Vec<f32> {
    let (cy, cx) = ((gh as f64 - 1.0) / 2.0, (gw as f64 - 1.0) / 2.0);
    let (s, c) = beta.sin_cos();
    let (hw, hh) = (mw.max(1.0) / 2.0, mh.max(1.0) / 2.0);
    let mut mask = vec![0.0f32; gh * gw];
    for i in 0..gh {
        for j in 0..gw {
            let (dx, dy) = (j as f64 - cx, i as f64 - cy);
            // Grid offset g shows the target at R(−β)·g.
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            if u.abs() <= hw + 1e-9 && v.abs() <= hh + 1e-9 {
                mask[i * gw + j] = 1.0;
            }
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{FeatureConfig, HandCrafted};
    use crate::tracking::params::WindowParams;

    fn bank() -> Exemplars {
        let frame = Planar::from_shape_fn((3, 96, 96), |(c, i, j)| {
            ((i * 7 + j * 3 + c * 11) % 23) as f32 * 10.0
        });
        let cfg = FeatureConfig {
            fhog: true,
            grey: true,
            colour: false,
            cell: 4,
        };
        let extractor = HandCrafted::new(&cfg).expect("features");
        let window = WindowParams {
            padding: 2.0,
            cells: 12,
            max_cells: 16,
        };
        let target = RotatedRect::new(48.0, 48.0, 24.0, 12.0, 0.1);
        let sampler = Sampler::new(Box::new(extractor), target.w, target.h, &window);
        Exemplars::new(
            &sampler,
            &frame,
            target,
            0.25,
            vec![-0.4, -0.2, 0.0, 0.2, 0.4],
        )
    }

    #[test]
    fn exemplars_are_built_on_first_use_alike_in_any_order() {
        let (mut early, mut late) = (bank(), bank());
        assert!(early.spectra.iter().flatten().flatten().all(|v| *v == 0.0));
        early.build(&[0, 1, 2, 3, 4]);
        assert!(
            early.source.is_none(),
            "the first frame is let go once all are built"
        );
        late.build(&[2, 3]);
        assert!(late.spectra[0].iter().flatten().all(|v| *v == 0.0));
        assert!(late.source.is_some());
        late.build(&[4, 0, 3, 1]);
        assert!(late.source.is_none());
        assert_eq!(early.spectra, late.spectra);
        // Unknown indices are skipped, and a complete bank builds nothing more.
        late.build(&[7]);
        assert_eq!(early.spectra, late.spectra);
        assert!(early.spectra[2].iter().flatten().any(|v| *v != 0.0));
    }

    fn cells(mask: &[f32], gw: usize) -> Vec<(usize, usize)> {
        mask.iter()
            .enumerate()
            .filter(|(_, v)| **v > 0.0)
            .map(|(k, _)| (k / gw, k % gw))
            .collect()
    }

    #[test]
    fn exemplar_mask_turns_with_the_exemplar() {
        let (gh, gw) = (9, 9);
        // A 5-wide, 3-high box: upright it spans columns 2..=6 and rows 3..=5.
        let upright = exemplar_mask(gh, gw, 5.0, 3.0, 0.0);
        let c = cells(&upright, gw);
        assert_eq!(c.len(), 15);
        assert!(
            c.iter()
                .all(|&(i, j)| (3..=5).contains(&i) && (2..=6).contains(&j))
        );
        // Turned a quarter turn either way it is the transposed box.
        for beta in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
            let turned = cells(&exemplar_mask(gh, gw, 5.0, 3.0, beta), gw);
            let transposed: Vec<_> = c
                .iter()
                .map(|&(i, j)| (j, i))
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect();
            assert_eq!(turned, transposed);
        }
        // An eighth of a turn keeps the area but leaves the upright box.
        let diag = cells(
            &exemplar_mask(gh, gw, 5.0, 3.0, std::f64::consts::FRAC_PI_4),
            gw,
        );
        assert!(diag.iter().any(|&(i, _)| !(3..=5).contains(&i)));
        assert!((diag.len() as i64 - 15).abs() <= 4, "{}", diag.len());
    }
}
