//! SiamFC-style base: a fixed exemplar from the first frame cross-correlated (normalised) with the
//! search features over a scale pyramid, with S, D and the SiamFC variant of R (an exemplar bank
//! rotated once at initialisation; each frame the nearest angles compete, fused around the best).
//!
//! Each scale of the pyramid is a [`Lane`] with its own sampler and buffers. Either every lane
//! samples and extracts its own window (the image pyramid of the paper), or the central lane
//! extracts once and the others resample its feature grid (`scale.feature_pyramid`); the colour
//! response runs beside the central lane. The lanes run in parallel on rayon's current pool and
//! the fusion after them is sequential, so the result does not depend on the number of threads
//! (`RAYON_NUM_THREADS=1` is the single-thread mode).
//!
//! With `colour.enabled`, a Staple-style colour model ([`ColourModel`]), learnt on the central
//! search window every confident frame, is merged into every candidate map: the exemplar is
//! fixed, the colour model adapts.

use ndarray::{Array2, Array3, Axis};
use rayon::prelude::*;

use super::colour_model::ColourModel;
use super::consistency::{
    Displacement, DisplacementParams, angle_weight, blend_angle, fuse_slices,
    gaussian_weights_into, nearest_angles_into, pick_candidate,
};
use super::ncc::{CrossSpectra, Ncc, centre_channels};
use super::params::Params;
use super::redetect::WideSearch;
use super::sampling::{Resampler, Sampler, check_frame, clamp_to_frame, scale_factors};
use super::{Estimate, TrackError, Tracker};
use crate::features::{FeatureExtractor, ensure_shape};
use crate::fourier::{C32, find_peak, hann2, split_into};
use crate::geometry::{Point, RotatedRect, wrap_angle};
use crate::imaging::Planar;

/// Everything that depends on the target.
struct State {
    /// One lane per scale, in scale order, and their cross-spectra with the nearest exemplars.
    lanes: Vec<Lane>,
    cross: CrossSpectra,
    /// Exemplar angles relative to the initial angle.
    bank: Vec<f64>,
    /// Per bank angle, per channel: spectrum of the zero-mean, unit-norm, masked exemplar, in
    /// split layout.
    exemplars: Vec<Vec<Vec<f32>>>,
    /// Per bank angle: its exemplar mask on the grid, and the mask's spectrum (for the local
    /// energy of the search features).
    mask_grids: Vec<Vec<f32>>,
    masks: Vec<Vec<C32>>,
    /// The wider search run while lost (`lost.threshold > 0` and `lost.search > 1`).
    wide: Option<WideSearch>,
    /// Cosine window centred at shift 0, row-major.
    window: Vec<f32>,
    /// Per nearest angle: its scale-fused (or winning-scale) map.
    angle_maps: Vec<Array2<f32>>,
    fused: Array2<f32>,
    /// The colour model and its response on the central window (`colour.enabled`).
    colour: Option<ColourModel>,
    colour_map: Vec<f32>,
    /// The colour model's learning on the last estimate (target in the last central window, rate),
    /// deferred to the start of the next colour response, which runs on the other thread beside
    /// the central lane's extraction: the model is the same, bit for bit, when it is next used.
    colour_pending: Option<(RotatedRect, f32)>,
    centre: Point,
    base_angle: f64,
    angle: f64,
    scale: f64,
    size: (f64, f64),
    displacement: Option<Displacement>,
    /// Per-frame scratch, sized at initialisation: scale factors, fusion weights, the nearest bank angles (and their sort buffer), per-angle winners, the
    /// candidate order and the candidates.
    scales: Vec<f64>,
    weights: Vec<f64>,
    nearest: Vec<usize>,
    nearest_scratch: Vec<(usize, f64)>,
    per_angle: Vec<(usize, f64)>,
    order: Vec<usize>,
    candidates: Vec<(Point, f64)>,
}

/// One scale of the search: its sampler (feature extractor, FFT plans) and buffers.
struct Lane {
    sampler: Sampler,
    /// Scale factor relative to the current target scale.
    factor: f64,
    /// Copy of the search features (centred per channel).
    feat: Array3<f32>,
    /// The normalised correlation of the centred features with the exemplars.
    ncc: Ncc,
    /// Per nearest angle: the normalised, windowed response map, its peak value and the peak of
    /// the normalised correlation alone (a cosine similarity with the exemplar).
    maps: Vec<Vec<f32>>,
    peaks: Vec<f64>,
    similarity: Vec<f64>,
    /// Resamples the central scale's grid to this one's (`scale.feature_pyramid`).
    resampler: Resampler,
}

/// What every lane reads in a frame.
struct Search<'a> {
    frame: &'a Planar,
    centre: Point,
    angle: f64,
    scale: f64,
    exemplars: &'a [Vec<Vec<f32>>],
    nearest: &'a [usize],
    masks: &'a [Vec<C32>],
    window: &'a [f32],
    window_influence: f32,
}

impl Lane {
    fn new(sampler: Sampler, factor: f64, k: usize) -> Self {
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
    fn sample(&mut self, s: &Search) {
        let sampled = self
            .sampler
            .features(s.frame, s.centre, s.angle, s.scale * self.factor);
        ensure_shape(&mut self.feat, sampled.dim());
        self.feat.assign(sampled);
    }

    /// [`sample`](Self::sample), with `beside` run on the sampled patch during the extraction.
    fn sample_beside(&mut self, s: &Search, beside: impl FnOnce(&Planar) + Send) {
        let sampled =
            self.sampler
                .features_beside(s.frame, s.centre, s.angle, s.scale * self.factor, beside);
        ensure_shape(&mut self.feat, sampled.dim());
        self.feat.assign(sampled);
    }

    /// This scale's features resampled (bilinear) from those of the central scale.
    fn resample(&mut self, central: &Array3<f32>) {
        self.resampler.apply(central, &mut self.feat);
    }

    /// Centres the features and loads their spectra for the correlation.
    fn load(&mut self) {
        self.ncc.load(self.sampler.fft(), &mut self.feat);
    }

    /// The responses to the exemplar of every nearest angle, from this lane's cross-spectra
    /// (search `index` of `cross`): normalised, windowed, and their peaks.
    fn respond(&mut self, s: &Search, cross: &CrossSpectra, index: usize) {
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

/// The SiamFC-style tracker (presets `siamfc*`).
pub struct SiamTracker {
    params: Params,
    extractor: Option<Box<dyn FeatureExtractor>>,
    state: Option<State>,
}

impl SiamTracker {
    /// A tracker with the given parameters and feature extractor.
    pub fn new(params: &Params, extractor: Box<dyn FeatureExtractor>) -> Self {
        Self {
            params: params.clone(),
            extractor: Some(extractor),
            state: None,
        }
    }

    fn bank(&self) -> Vec<f64> {
        let r = &self.params.rotation;
        if !r.enabled || r.step_deg <= 0.0 {
            return vec![0.0];
        }
        let range = r.range_deg.clamp(0.0, 180.0);
        let n = (range / r.step_deg).floor() as i64;
        let full = range >= 180.0;
        (-n..=n)
            .map(|k| (k as f64 * r.step_deg).to_radians())
            .filter(|a| !(full && *a <= -std::f64::consts::PI + 1e-9))
            .collect()
    }
}

/// The cells of a `gh × gw` grid covered by a `mw × mh`-cell box at its centre, turned by `beta`
/// as the exemplar sampled at `−beta` shows the target (each side at least one cell).
fn exemplar_mask(gh: usize, gw: usize, mw: f64, mh: f64, beta: f64) -> Vec<f32> {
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

/// The winning bank angle refined between its neighbours by a parabola through their scores
/// (`nearest` is ordered by angle; the ends keep the bank angle).
fn refine_angle(bank: &[f64], nearest: &[usize], per_angle: &[(usize, f64)], t: usize) -> f64 {
    let angle = bank[nearest[t]];
    if t == 0 || t + 1 >= nearest.len() {
        return angle;
    }
    let (l, c, r) = (per_angle[t - 1].1, per_angle[t].1, per_angle[t + 1].1);
    let den = l - 2.0 * c + r;
    // Not a maximum (or NaN): keep the bin's angle.
    if den.partial_cmp(&0.0) != Some(std::cmp::Ordering::Less) {
        return angle;
    }
    let delta = (0.5 * (l - r) / den).clamp(-0.5, 0.5);
    let step = if delta >= 0.0 {
        wrap_angle(bank[nearest[t + 1]] - angle)
    } else {
        wrap_angle(angle - bank[nearest[t - 1]])
    };
    wrap_angle(angle + delta * step)
}

impl Tracker for SiamTracker {
    fn initialize(&mut self, frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        check_frame(frame)?;
        if !target.is_valid() {
            return Err(TrackError::BadRegion(format!("{target:?}")));
        }
        let extractor = match (self.extractor.take(), self.state.take()) {
            (Some(e), _) => e,
            (None, Some(s)) => match s.lanes.into_iter().next() {
                Some(lane) => lane.sampler.into_extractor(),
                None => return Err(TrackError::Unavailable("no feature extractor".into())),
            },
            (None, None) => return Err(TrackError::Unavailable("no feature extractor".into())),
        };
        let bank = self.bank();
        let p = &self.params;
        let mut sampler = Sampler::new(extractor, target.w, target.h, &p.window);
        let (gh, gw) = (sampler.gh, sampler.gw);
        let n = gh * gw;
        // Exemplar masks: target plus context, centred in the grid and turned with each exemplar.
        let ctx = p.siamese.context.max(0.0) * (target.w + target.h) / 2.0;
        let (mw, mh) = (
            (target.w + ctx) / sampler.cell_pixels(),
            (target.h + ctx) / sampler.cell_pixels(),
        );
        let centre = Point::new(target.cx, target.cy);
        let mut real = vec![0.0f32; n];
        let mut spec = vec![C32::default(); sampler.fft_len()];
        let mut exemplars = Vec::with_capacity(bank.len());
        let mut masks = Vec::with_capacity(bank.len());
        let mut mask_grids = Vec::with_capacity(bank.len());
        for &beta in &bank {
            let mask_real = exemplar_mask(gh, gw, mw, mh, beta);
            // Sampling at −β shows the target turned by +β in the window's axes.
            let mut feat = sampler
                .features(frame, centre, target.angle - beta, 1.0)
                .clone();
            centre_channels(&mut feat, Some(&mask_real));
            let norm: f64 = feat
                .axis_iter(Axis(0))
                .map(|c| {
                    c.iter()
                        .zip(&mask_real)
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
            let mut spectra = vec![vec![0.0; 2 * sampler.fft_len()]; sampler.channels()];
            for (c, split) in spectra.iter_mut().enumerate() {
                for ((r, v), m) in real
                    .iter_mut()
                    .zip(feat.index_axis(Axis(0), c).iter())
                    .zip(&mask_real)
                {
                    *r = v * m * inv;
                }
                sampler.fft().forward(&real, &mut spec);
                split_into(&spec, split);
            }
            exemplars.push(spectra);
            let mut mask = vec![C32::default(); sampler.fft_len()];
            sampler.fft().forward(&mask_real, &mut mask);
            masks.push(mask);
            mask_grids.push(mask_real);
        }
        // Cosine window rolled so that its maximum sits at shift 0.
        let hann = hann2(gh, gw);
        let mut window = vec![0.0f32; n];
        for i in 0..gh {
            for j in 0..gw {
                window[i * gw + j] = hann[((i + gh / 2) % gh) * gw + (j + gw / 2) % gw];
            }
        }
        let wide = (p.lost.threshold > 0.0)
            .then(|| WideSearch::new(&sampler, p.lost.search, 2 * p.window.max_cells))
            .flatten();
        let scales = scale_factors(p.scale.count, p.scale.step);
        let (ns, n_bank) = (scales.len(), bank.len());
        let k = p.rotation.nearest.clamp(1, n_bank);
        let mid = ns / 2;
        let spectrum_len = sampler.fft_len();
        let mut samplers: Vec<Sampler> = (1..ns).map(|_| sampler.duplicate()).collect();
        samplers.insert(mid, sampler);
        let mut lanes: Vec<Lane> = samplers
            .into_iter()
            .zip(&scales)
            .map(|(s, &f)| Lane::new(s, f, k))
            .collect();
        let mut colour_map = vec![0.0f32; n];
        let colour = match (p.colour.enabled, lanes.get_mut(mid)) {
            (true, Some(lane)) => {
                let mut model = ColourModel::new(&p.colour);
                let s = &mut lane.sampler;
                s.features(frame, centre, target.angle, 1.0);
                let k = s.cell() as f64 / s.cell_pixels();
                let (pw, ph) = (s.patch().dim().2, s.patch().dim().1);
                let (cx, cy) = ((pw as f64 - 1.0) / 2.0, (ph as f64 - 1.0) / 2.0);
                let (bw, bh) = (target.w * k, target.h * k);
                model.learn(s.patch().view(), RotatedRect::new(cx, cy, bw, bh, 0.0), 1.0);
                // Sizes the response buffers now, so that updates allocate nothing.
                model.respond(s.patch().view(), bw, bh, s.cell(), gh, gw, &mut colour_map);
                Some(model)
            }
            _ => None,
        };
        let displacement = p.displacement.enabled.then(|| {
            let mut d = Displacement::new(DisplacementParams {
                w_angle: p.displacement.w_angle,
                w_dist: p.displacement.w_dist,
            });
            d.reset(centre);
            d
        });
        let cross = CrossSpectra::new(spectrum_len, lanes.len(), k);
        self.state = Some(State {
            lanes,
            cross,
            angle_maps: vec![Array2::zeros((gh, gw)); k],
            fused: Array2::zeros((gh, gw)),
            colour,
            colour_map,
            colour_pending: None,
            bank,
            exemplars,
            mask_grids,
            masks,
            wide,
            window,
            centre,
            base_angle: target.angle,
            angle: 0.0,
            scale: 1.0,
            size: (target.w, target.h),
            displacement,
            weights: Vec::with_capacity(ns.max(k)),
            nearest: Vec::with_capacity(n_bank),
            nearest_scratch: Vec::with_capacity(n_bank),
            per_angle: Vec::with_capacity(k),
            order: Vec::with_capacity(k),
            candidates: Vec::with_capacity(k),
            scales,
        });
        Ok(Estimate {
            region: target,
            confidence: 1.0,
            lost: false,
        })
    }

    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError> {
        check_frame(frame)?;
        let p = &self.params;
        let st = self
            .state
            .as_mut()
            .ok_or_else(|| TrackError::Unavailable("not initialised".into()))?;
        let scales = &st.scales;
        let (ns, mid) = (scales.len(), scales.len() / 2);
        let n = st.angle_maps.first().map_or(0, |m| m.len());
        let k = p.rotation.nearest.clamp(1, st.bank.len());
        nearest_angles_into(
            &st.bank,
            st.angle,
            k,
            &mut st.nearest_scratch,
            &mut st.nearest,
        );
        let nearest = &st.nearest;
        let search = Search {
            frame,
            centre: st.centre,
            angle: st.base_angle,
            scale: st.scale,
            exemplars: &st.exemplars,
            nearest,
            masks: &st.masks,
            window: &st.window,
            window_influence: p.siamese.window_influence.clamp(0.0, 1.0) as f32,
        };
        let Some((gh, gw)) = st.lanes.first().map(|l| (l.sampler.gh, l.sampler.gw)) else {
            return Err(TrackError::Unavailable("no search lane".into()));
        };
        // The central lane runs beside the others, followed by the colour response on its window
        // (in the maps' layout): the colour model then uses the time the other thread spends on
        // the extra lane.
        let (below, rest) = st.lanes.split_at_mut(mid);
        let Some((centre_lane, above)) = rest.split_first_mut() else {
            return Err(TrackError::Unavailable("no search lane".into()));
        };
        let (colour, colour_map, size) = (&mut st.colour, &mut st.colour_map, st.size);
        let pending = st.colour_pending.take();
        let (cell, k) = {
            let s = &centre_lane.sampler;
            (s.cell(), s.cell() as f64 / s.cell_pixels())
        };
        // The colour response on the central window, in the maps' layout.
        let mut respond = move |patch: &Planar| {
            if let Some(model) = colour.as_mut() {
                if let Some((target, rate)) = pending {
                    model.learn_last(target, rate);
                }
                model.respond(
                    patch.view(),
                    size.0 * k,
                    size.1 * k,
                    cell,
                    gh,
                    gw,
                    colour_map,
                );
            }
        };
        if p.scale.feature_pyramid {
            // One extraction (beside the colour response on its patch), resampled to the other
            // scales in parallel, then every lane loads its spectra.
            centre_lane.sample_beside(&search, respond);
            let central = &centre_lane.feat;
            below
                .par_iter_mut()
                .chain(above.par_iter_mut())
                .for_each(|lane| lane.resample(central));
            st.lanes.par_iter_mut().for_each(Lane::load);
        } else {
            // Every lane samples its own window; the colour response follows the central lane
            // while the other thread runs the extra lane.
            rayon::join(
                || {
                    centre_lane.sample(&search);
                    centre_lane.load();
                    respond(centre_lane.sampler.patch());
                },
                || {
                    below
                        .par_iter_mut()
                        .chain(above.par_iter_mut())
                        .for_each(|lane| {
                            lane.sample(&search);
                            lane.load()
                        })
                },
            );
        }
        // The exemplar bank, read once for all lanes; then each lane's maps.
        let cross = &mut st.cross;
        cross.compute(&st.lanes, |l| &l.ncc, search.exemplars, nearest);
        st.lanes
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, lane)| lane.respond(&search, cross, i));
        // Per nearest angle: the winning scale and its penalised score (scale and angle penalties).
        let per_angle = &mut st.per_angle;
        per_angle.clear();
        let step = p.rotation.step_deg.to_radians().max(1e-9);
        for (ni, &b) in nearest.iter().enumerate() {
            let turn = p
                .rotation
                .penalty
                .powf(wrap_angle(st.bank[b] - st.angle).abs() / step);
            let mut win = (mid, f64::NEG_INFINITY);
            for (si, lane) in st.lanes.iter().enumerate() {
                let mut score = lane.peaks[ni];
                if si != mid {
                    score *= p.scale.penalty;
                }
                if score > win.1 {
                    win = (si, score);
                }
            }
            win.1 *= turn;
            let (si, _) = win;
            let slot = &mut st.angle_maps[ni];
            if p.scale.consistency && ns > 1 {
                gaussian_weights_into(ns, si as f64, p.scale.sigma, &mut st.weights);
                fuse_slices(st.lanes.iter().map(|l| &l.maps[ni][..]), &st.weights, slot);
            } else if let Some(dst) = slot.as_slice_mut() {
                dst.copy_from_slice(&st.lanes[si].maps[ni][..n]);
            }
            per_angle.push(win);
        }
        let box_k = st.lanes[mid].sampler.cell() as f64 / st.lanes[mid].sampler.cell_pixels();
        let alpha = p.colour.merge.clamp(0.0, 1.0) as f32;
        // R: candidates fused around the top angle maps; the best score per displacement wins.
        let order = &mut st.order;
        order.clear();
        order.extend(0..nearest.len());
        // Ties keep the angle order, as a stable sort would.
        order.sort_unstable_by(|a, b| per_angle[*b].1.total_cmp(&per_angle[*a].1).then(a.cmp(b)));
        order.truncate(p.rotation.top.max(1));
        let candidates = &mut st.candidates;
        candidates.clear();
        for &t in order.iter() {
            gaussian_weights_into(nearest.len(), t as f64, p.rotation.sigma, &mut st.weights);
            fuse_slices(
                st.angle_maps.iter().map(|m| m.as_slice().unwrap_or(&[])),
                &st.weights,
                &mut st.fused,
            );
            if st.colour.is_some() {
                for (v, c) in st.fused.iter_mut().zip(&st.colour_map) {
                    *v = (1.0 - alpha) * *v + alpha * c;
                }
            }
            let map = st.fused.as_slice().unwrap_or(&[]);
            let peak = find_peak(map, gh, gw);
            let (dy, dx) = peak.shift(gh, gw);
            let s = st.scale * scales[per_angle[t].0];
            let (ox, oy) = st.lanes[mid].sampler.to_frame(dy, dx, st.base_angle, s);
            candidates.push((
                Point::new(st.centre.x + ox, st.centre.y + oy),
                peak.value as f64,
            ));
        }
        let c = if candidates.len() > 1 {
            pick_candidate(candidates, st.centre)
        } else {
            0
        };
        let (Some(&t), Some(&(measured, _))) = (order.get(c), candidates.get(c)) else {
            return Err(TrackError::Unavailable("no response".into()));
        };
        // Confidence: the chosen angle's cosine similarity with the exemplar at its winning scale
        // (the windowed, colour-merged map keeps a peak on an empty background).
        let confidence = st.lanes[per_angle[t].0].similarity[t];
        let lost = confidence < p.lost.threshold;
        let mut measured = measured;
        if let (true, Some(wide)) = (lost, &mut st.wide) {
            let b = (0..st.bank.len())
                .min_by(|a, b| {
                    let da = wrap_angle(st.bank[*a] - st.angle).abs();
                    da.total_cmp(&wrap_angle(st.bank[*b] - st.angle).abs())
                })
                .unwrap_or(0);
            wide.load(
                &mut st.lanes[mid].sampler,
                b,
                &st.exemplars[b],
                &st.mask_grids[b],
            );
            if let Some(found) = wide.search(
                frame,
                st.centre,
                st.base_angle,
                st.scale,
                measured,
                p.lost.margin,
            ) {
                measured = found;
            }
        }
        let centre = match (&mut st.displacement, lost) {
            (Some(d), false) => d.apply(measured),
            (Some(d), true) => {
                d.reset(measured);
                measured
            }
            (None, _) => measured,
        };
        let (old_centre, old_scale) = (st.centre, st.scale);
        st.centre = clamp_to_frame(centre, frame);
        if !lost {
            if st.bank.len() > 1 {
                // The angle follows the best-scoring angle map (refined); the paper takes the angle of
                // the candidate chosen by score/displacement, which locks onto a neighbour bin when the
                // candidates' positions differ by a pixel or two.
                let best = order.first().copied().unwrap_or(t);
                let winner = refine_angle(&st.bank, nearest, per_angle, best);
                let w = angle_weight(per_angle, best, p.rotation.sharpness);
                st.angle = blend_angle(winner, st.angle, p.rotation.damping * w);
            }
            let lr = p.scale.learning_rate;
            let win = scales[per_angle[t].0];
            st.scale = (st.scale * ((1.0 - lr) + lr * win)).clamp(p.scale.min, p.scale.max);
            if st.colour.is_some() {
                // The new estimate in the central window's pixels.
                let s = &st.lanes[mid].sampler;
                let (dy, dx) = s.from_frame(
                    st.centre.x - old_centre.x,
                    st.centre.y - old_centre.y,
                    st.base_angle,
                    old_scale,
                );
                let (pw, ph) = (s.patch().dim().2, s.patch().dim().1);
                let cell = s.cell() as f64;
                let (cx, cy) = (
                    (pw as f64 - 1.0) / 2.0 + dx * cell,
                    (ph as f64 - 1.0) / 2.0 + dy * cell,
                );
                let k = box_k * st.scale / old_scale;
                let target = RotatedRect::new(cx, cy, st.size.0 * k, st.size.1 * k, st.angle);
                st.colour_pending = Some((target, p.colour.learning_rate as f32));
            }
        }
        let region = RotatedRect::new(
            st.centre.x,
            st.centre.y,
            st.size.0 * st.scale,
            st.size.1 * st.scale,
            wrap_angle(st.base_angle + st.angle),
        );
        Ok(Estimate {
            region,
            confidence,
            lost,
        })
    }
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
