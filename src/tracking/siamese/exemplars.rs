//! The SiamFC-style exemplar bank: the first frame's target sampled at each bank angle, masked to
//! the target plus context, centred, normalised and transformed once at initialisation.

use ndarray::Axis;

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
    /// split layout.
    pub spectra: Vec<Vec<Vec<f32>>>,
    /// Per bank angle: its exemplar mask on the grid, and the mask's spectrum (for the local
    /// energy of the search features).
    pub mask_grids: Vec<Vec<f32>>,
    pub masks: Vec<Vec<C32>>,
}

impl Exemplars {
    /// Samples `target` in `frame` at each of `angles` on `sampler`'s grid, the mask covering the
    /// target plus `context` of its mean side.
    pub fn new(
        sampler: &mut Sampler,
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
        let centre = Point::new(target.cx, target.cy);
        let mut bank = Self {
            spectra: Vec::with_capacity(angles.len()),
            masks: Vec::with_capacity(angles.len()),
            mask_grids: Vec::with_capacity(angles.len()),
            angles: Vec::new(),
        };
        for &beta in &angles {
            let mask = exemplar_mask(gh, gw, mw, mh, beta);
            // Sampling at −β shows the target turned by +β in the window's axes.
            let spectra = exemplar_spectra(sampler, frame, centre, target.angle - beta, &mask);
            bank.spectra.push(spectra);
            let mut spectrum = vec![C32::default(); sampler.fft_len()];
            sampler.fft().forward(&mask, &mut spectrum);
            bank.masks.push(spectrum);
            bank.mask_grids.push(mask);
        }
        bank.angles = angles;
        bank
    }
}

/// The per-channel spectra of the exemplar sampled at `angle`: masked, zero-mean and of unit
/// norm over the mask.
fn exemplar_spectra(
    sampler: &mut Sampler,
    frame: &Planar,
    centre: Point,
    angle: f64,
    mask: &[f32],
) -> Vec<Vec<f32>> {
    let n = sampler.gh * sampler.gw;
    let mut feat = sampler.features(frame, centre, angle, 1.0).clone();
    centre_channels(&mut feat, Some(mask));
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
    let mut real = vec![0.0f32; n];
    let mut spec = vec![C32::default(); sampler.fft_len()];
    let mut spectra = vec![vec![0.0; 2 * sampler.fft_len()]; sampler.channels()];
    for (c, split) in spectra.iter_mut().enumerate() {
        for ((r, v), m) in real
            .iter_mut()
            .zip(feat.index_axis(Axis(0), c).iter())
            .zip(mask)
        {
            *r = v * m * inv;
        }
        sampler.fft().forward(&real, &mut spec);
        split_into(&spec, split);
    }
    spectra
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
