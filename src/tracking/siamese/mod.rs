//! SiamFC-style base: a fixed exemplar from the first frame cross-correlated (normalised) with the
//! search features over a scale pyramid, with S, D and the SiamFC variant of R (an exemplar bank
//! rotated once at initialisation; each frame the nearest angles compete, fused around the best).
//!
//! Each scale of the pyramid is a `ScaleWindow` with its own sampler and buffers. Either every
//! window samples and extracts its own patch (the image pyramid of the paper), or the central one
//! extracts once and the others resample its feature grid (`scale.feature_pyramid`); the colour
//! response runs beside the central window. The windows run in parallel on rayon's current pool
//! and the fusion after them is sequential, so the result does not depend on the number of
//! threads (`RAYON_NUM_THREADS=1` is the single-thread mode).
//!
//! With `colour.enabled`, a Staple-style colour model ([`ColourModel`]), learnt on the central
//! search window every confident frame, is merged into every candidate map: the exemplar is
//! fixed, the colour model adapts.

mod exemplars;
pub mod params;
mod scale_window;

use ndarray::Array2;
use rayon::prelude::*;

pub use params::SiamParams;

use super::colour_model::ColourModel;
use super::consistency::{
    AngleCandidates, Displacement, angle_weight, blend_angle, displace, fuse_slices,
    gaussian_weights_into, nearest_angles_into, search_centre,
};
use super::ncc::CrossSpectra;
use super::redetect::WideSearch;
use super::sampling::{Sampler, check_frame, clamp_to_frame, scale_factors};
use super::{Estimate, TrackError, Tracker};
use crate::features::FeatureExtractor;
use crate::fourier::{find_peak, hann2, vertex_offset};
use crate::geometry::{Point, RotatedRect, wrap_angle};
use crate::imaging::Planar;
use exemplars::Exemplars;
use scale_window::{ScaleWindow, Search};

/// Everything that depends on the target.
struct State {
    /// One window per scale, in scale order, and their cross-spectra with the nearest exemplars.
    windows: Vec<ScaleWindow>,
    cross: CrossSpectra,
    /// The rotated exemplar bank.
    bank: Exemplars,
    /// The wider search run while lost (`lost.threshold > 0` and `lost.search > 1`), and the
    /// frames lost in a row.
    wide: Option<WideSearch>,
    lost_frames: usize,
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
    /// the central window's extraction: the model is the same, bit for bit, when it is next used.
    colour_pending: Option<(RotatedRect, f32)>,
    centre: Point,
    /// Where this frame's windows are centred (D's look-ahead from `centre`).
    look: Point,
    base_angle: f64,
    angle: f64,
    scale: f64,
    size: (f64, f64),
    displacement: Option<Displacement>,
    /// Per-frame scratch, sized at initialisation: scale factors, fusion weights, the nearest bank
    /// angles (and their sort buffer), per nearest angle its winning scale and score, and R's
    /// candidates.
    scales: Vec<f64>,
    weights: Vec<f64>,
    nearest: Vec<usize>,
    nearest_scratch: Vec<(usize, f64)>,
    per_angle: Vec<(usize, f64)>,
    pick: AngleCandidates,
}

/// The SiamFC-style tracker (presets `siamfc*`).
pub struct SiamTracker {
    params: SiamParams,
    extractor: Option<Box<dyn FeatureExtractor>>,
    state: Option<State>,
}

impl SiamTracker {
    /// A tracker with the given parameters and feature extractor.
    pub fn new(params: &SiamParams, extractor: Box<dyn FeatureExtractor>) -> Self {
        Self {
            params: params.clone(),
            extractor: Some(extractor),
            state: None,
        }
    }

    /// The exemplar bank's angles relative to the initial angle: every `step_deg` within
    /// `±range_deg` (one angle without R, or for a `target` R does not turn).
    fn bank_angles(&self, target: &RotatedRect) -> Vec<f64> {
        let r = &self.params.rotation.common;
        if !r.turns(target.w, target.h) || r.step_deg <= 0.0 {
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

/// The winning bank angle refined between its neighbours by a parabola through their scores
/// (`nearest` is ordered by angle; the ends keep the bank angle).
fn refine_angle(bank: &[f64], nearest: &[usize], per_angle: &[(usize, f64)], t: usize) -> f64 {
    let angle = bank[nearest[t]];
    if t == 0 || t + 1 >= nearest.len() {
        return angle;
    }
    let (l, c, r) = (per_angle[t - 1].1, per_angle[t].1, per_angle[t + 1].1);
    // Not a maximum (or NaN): keep the bin's angle.
    let delta = vertex_offset(l, c, r);
    if delta == 0.0 {
        return angle;
    }
    let step = if delta >= 0.0 {
        wrap_angle(bank[nearest[t + 1]] - angle)
    } else {
        wrap_angle(angle - bank[nearest[t - 1]])
    };
    wrap_angle(angle + delta * step)
}

/// The cosine window rolled so that its maximum sits at shift 0, row-major.
fn centred_window(gh: usize, gw: usize) -> Vec<f32> {
    let hann = hann2(gh, gw);
    let mut window = vec![0.0f32; gh * gw];
    for i in 0..gh {
        for j in 0..gw {
            window[i * gw + j] = hann[((i + gh / 2) % gh) * gw + (j + gw / 2) % gw];
        }
    }
    window
}

/// One window per scale factor, the central one from `sampler`, the others from duplicates.
fn scale_windows(sampler: Sampler, scales: &[f64], k: usize) -> Vec<ScaleWindow> {
    let mid = scales.len() / 2;
    let mut samplers: Vec<Sampler> = (1..scales.len()).map(|_| sampler.duplicate()).collect();
    samplers.insert(mid, sampler);
    samplers
        .into_iter()
        .zip(scales)
        .map(|(s, &f)| ScaleWindow::new(s, f, k))
        .collect()
}

/// The colour model learnt on the central window at the target, its response buffers sized so
/// that updates allocate nothing.
fn colour_model(
    p: &SiamParams,
    window: &mut ScaleWindow,
    frame: &Planar,
    target: RotatedRect,
    colour_map: &mut [f32],
) -> ColourModel {
    let mut model = ColourModel::new(&p.colour);
    let s = &mut window.sampler;
    let (gh, gw) = (s.gh, s.gw);
    s.features(frame, Point::new(target.cx, target.cy), target.angle, 1.0);
    let k = s.cell() as f64 / s.cell_pixels();
    let (pw, ph) = (s.patch().dim().2, s.patch().dim().1);
    let (cx, cy) = ((pw as f64 - 1.0) / 2.0, (ph as f64 - 1.0) / 2.0);
    let (bw, bh) = (target.w * k, target.h * k);
    model.learn(s.patch().view(), RotatedRect::new(cx, cy, bw, bh, 0.0), 1.0);
    model.respond(s.patch().view(), bw, bh, s.cell(), gh, gw, colour_map);
    model
}

impl SiamTracker {
    /// The feature extractor: the one given at construction, or the last target's.
    fn take_extractor(&mut self) -> Result<Box<dyn FeatureExtractor>, TrackError> {
        match (self.extractor.take(), self.state.take()) {
            (Some(e), _) => Ok(e),
            (None, Some(s)) => match s.windows.into_iter().next() {
                Some(w) => Ok(w.sampler.into_extractor()),
                None => Err(TrackError::Unavailable("no feature extractor".into())),
            },
            (None, None) => Err(TrackError::Unavailable("no feature extractor".into())),
        }
    }
}

impl Tracker for SiamTracker {
    fn initialize(&mut self, frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        check_frame(frame)?;
        if !target.is_valid() {
            return Err(TrackError::BadRegion(format!("{target:?}")));
        }
        let extractor = self.take_extractor()?;
        let angles = self.bank_angles(&target);
        let p = &self.params;
        let sampler = Sampler::new(extractor, target.w, target.h, &p.window);
        let (gh, gw) = (sampler.gh, sampler.gw);
        let bank = Exemplars::new(&sampler, frame, target, p.siamese.context, angles);
        let wide = (p.lost.threshold > 0.0)
            .then(|| WideSearch::new(&sampler, p.lost.search, 2 * p.window.max_cells))
            .flatten();
        let scales = scale_factors(p.scale.search.count, p.scale.search.step);
        let (ns, n_bank) = (scales.len(), bank.angles.len());
        let k = p.rotation.common.per_frame.clamp(1, n_bank);
        let spectrum_len = sampler.fft_len();
        let mut windows = scale_windows(sampler, &scales, k);
        let mut colour_map = vec![0.0f32; gh * gw];
        let colour = match (p.colour.enabled, windows.get_mut(ns / 2)) {
            (true, Some(w)) => Some(colour_model(p, w, frame, target, &mut colour_map)),
            _ => None,
        };
        let centre = Point::new(target.cx, target.cy);
        let displacement = p.displacement.enabled.then(|| {
            let mut d = Displacement::new(p.displacement);
            d.reset(centre);
            d
        });
        self.state = Some(State {
            cross: CrossSpectra::new(spectrum_len, windows.len(), k),
            windows,
            angle_maps: vec![Array2::zeros((gh, gw)); k],
            fused: Array2::zeros((gh, gw)),
            colour,
            colour_map,
            colour_pending: None,
            bank,
            wide,
            lost_frames: 0,
            window: centred_window(gh, gw),
            centre,
            look: centre,
            base_angle: target.angle,
            angle: 0.0,
            scale: 1.0,
            size: (target.w, target.h),
            displacement,
            weights: Vec::with_capacity(ns.max(k)),
            nearest: Vec::with_capacity(n_bank),
            nearest_scratch: Vec::with_capacity(n_bank),
            per_angle: Vec::with_capacity(k),
            pick: AngleCandidates::with_capacity(k),
            scales,
        });
        Ok(Estimate::initial(target))
    }

    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError> {
        check_frame(frame)?;
        let p = &self.params;
        let st = super::initialised(&mut self.state)?;
        let k = p.rotation.common.per_frame.clamp(1, st.bank.angles.len());
        nearest_angles_into(
            &st.bank.angles,
            st.angle,
            k,
            &mut st.nearest_scratch,
            &mut st.nearest,
        );
        st.bank.build(&st.nearest);
        st.look = clamp_to_frame(search_centre(st.displacement.as_ref(), st.centre), frame);
        st.search(p, frame)?;
        st.score_angles(p);
        let (t, measured) = st.candidates(p)?;
        // Confidence: the chosen angle's cosine similarity with the exemplar at its winning scale
        // (the windowed, colour-merged map keeps a peak on an empty background).
        let confidence = st.windows[st.per_angle[t].0].similarity[t];
        let lost = confidence < p.lost.threshold;
        st.lost_frames = if lost { st.lost_frames + 1 } else { 0 };
        let measured = if lost {
            st.redetect(p, frame, measured, confidence)
        } else {
            measured
        };
        let old_scale = st.scale;
        let centre = displace(st.displacement.as_mut(), measured, lost);
        st.centre = clamp_to_frame(centre, frame);
        if !lost {
            st.turn(p, t);
            let lr = p.scale.learning_rate;
            let win = st.scales[st.per_angle[t].0];
            st.scale = (st.scale * ((1.0 - lr) + lr * win)).clamp(p.scale.min, p.scale.max);
            st.schedule_colour(p, old_scale);
        }
        Ok(Estimate {
            region: RotatedRect::new(
                st.centre.x,
                st.centre.y,
                st.size.0 * st.scale,
                st.size.1 * st.scale,
                wrap_angle(st.base_angle + st.angle),
            ),
            confidence,
            lost,
        })
    }
}

impl State {
    /// Samples every scale's window, extracts its features (and the colour response on the
    /// central one) and correlates them with the nearest exemplars.
    fn search(&mut self, p: &SiamParams, frame: &Planar) -> Result<(), TrackError> {
        let search = Search {
            frame,
            centre: self.look,
            angle: self.base_angle,
            scale: self.scale,
            exemplars: &self.bank.spectra,
            nearest: &self.nearest,
            masks: &self.bank.masks,
            window: &self.window,
            window_influence: p.siamese.window_influence.clamp(0.0, 1.0) as f32,
        };
        let Some((gh, gw)) = self.windows.first().map(|w| (w.sampler.gh, w.sampler.gw)) else {
            return Err(TrackError::Unavailable("no search window".into()));
        };
        let mid = self.windows.len() / 2;
        let (below, rest) = self.windows.split_at_mut(mid);
        let Some((central, above)) = rest.split_first_mut() else {
            return Err(TrackError::Unavailable("no search window".into()));
        };
        let (colour, colour_map, size) = (&mut self.colour, &mut self.colour_map, self.size);
        let pending = self.colour_pending.take();
        let (cell, k) = {
            let s = &central.sampler;
            (s.cell(), s.cell() as f64 / s.cell_pixels())
        };
        // The colour response on the central window, in the maps' layout.
        let respond = move |patch: &Planar| {
            if let Some(model) = colour.as_mut() {
                if let Some((target, rate)) = pending {
                    model.learn_last(target, rate);
                }
                let (w, h) = (size.0 * k, size.1 * k);
                model.respond(patch.view(), w, h, cell, gh, gw, colour_map);
            }
        };
        if p.scale.feature_pyramid {
            // One extraction (beside the colour response on its patch), resampled to the other
            // scales in parallel, then every window loads its spectra.
            central.sample_beside(&search, respond);
            let features = &central.feat;
            below
                .par_iter_mut()
                .chain(above.par_iter_mut())
                .for_each(|w| w.resample(features));
            self.windows.par_iter_mut().for_each(ScaleWindow::load);
        } else {
            // Every window samples its own patch; the colour response follows the central one
            // while the other thread runs the extra windows.
            rayon::join(
                || {
                    central.sample(&search);
                    central.load();
                    let mut respond = respond;
                    respond(central.sampler.patch());
                },
                || {
                    below
                        .par_iter_mut()
                        .chain(above.par_iter_mut())
                        .for_each(|w| {
                            w.sample(&search);
                            w.load()
                        })
                },
            );
        }
        // The exemplar bank, read once for all windows; then each window's maps.
        let cross = &mut self.cross;
        cross.compute(&self.windows, |w| &w.ncc, search.exemplars, search.nearest);
        self.windows
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, w)| w.respond(&search, cross, i));
        Ok(())
    }

    /// Per nearest angle: the winning scale and its score (with the scale and rotation
    /// penalties), and S: the angle's map fused over the scales around the winner.
    fn score_angles(&mut self, p: &SiamParams) {
        let (ns, mid) = (self.scales.len(), self.scales.len() / 2);
        let n = self.angle_maps.first().map_or(0, |m| m.len());
        self.per_angle.clear();
        let step = p.rotation.common.step_deg.to_radians().max(1e-9);
        for (ni, &b) in self.nearest.iter().enumerate() {
            let turn = p
                .rotation
                .penalty
                .powf(wrap_angle(self.bank.angles[b] - self.angle).abs() / step);
            let mut win = (mid, f64::NEG_INFINITY);
            for (si, w) in self.windows.iter().enumerate() {
                let mut score = w.peaks[ni];
                if si != mid {
                    score *= p.scale.search.penalty;
                }
                if score > win.1 {
                    win = (si, score);
                }
            }
            win.1 *= turn;
            let (si, _) = win;
            let slot = &mut self.angle_maps[ni];
            if p.scale.consistency && ns > 1 {
                gaussian_weights_into(ns, si as f64, p.scale.search.sigma, &mut self.weights);
                fuse_slices(
                    self.windows.iter().map(|w| &w.maps[ni][..]),
                    &self.weights,
                    slot,
                );
            } else if let Some(dst) = slot.as_slice_mut() {
                dst.copy_from_slice(&self.windows[si].maps[ni][..n]);
            }
            self.per_angle.push(win);
        }
    }

    /// R: candidates fused around the top angle maps (colour merged), the best score per
    /// displacement wins. Returns the winner's nearest-angle index and its measured centre.
    fn candidates(&mut self, p: &SiamParams) -> Result<(usize, Point), TrackError> {
        let mid = self.windows.len() / 2;
        let sampler = &self.windows[mid].sampler;
        let (gh, gw) = (sampler.gh, sampler.gw);
        let alpha = p.colour.merge.clamp(0.0, 1.0) as f32;
        let r = &p.rotation.common;
        let per_angle = &self.per_angle;
        let (maps, fused, colour) = (&self.angle_maps, &mut self.fused, &self.colour);
        let (colour_map, scales) = (&self.colour_map, &self.scales);
        let (centre, base_angle, scale) = (self.look, self.base_angle, self.scale);
        let chosen = self.pick.choose(
            per_angle.len(),
            |i| per_angle[i].1,
            r.candidates,
            r.sigma,
            centre,
            |t, weights| {
                fuse_slices(
                    maps.iter().map(|m| m.as_slice().unwrap_or(&[])),
                    weights,
                    fused,
                );
                if colour.is_some() {
                    for (v, c) in fused.iter_mut().zip(colour_map) {
                        *v = (1.0 - alpha) * *v + alpha * c;
                    }
                }
                let peak = find_peak(fused.as_slice().unwrap_or(&[]), gh, gw);
                let (dy, dx) = peak.shift(gh, gw);
                let s = scale * scales[per_angle[t].0];
                let (ox, oy) = sampler.to_frame(dy, dx, base_angle, s);
                (Point::new(centre.x + ox, centre.y + oy), peak.value as f64)
            },
        );
        let c = chosen.unwrap_or(0);
        match (self.pick.order.get(c), self.pick.candidates.get(c)) {
            (Some(&t), Some(&(measured, _))) => Ok((t, measured)),
            _ => Err(TrackError::Unavailable("no response".into())),
        }
    }

    /// While lost: the exemplar nearest the current angle searches a wider window (around the
    /// target, or the next one of a whole-frame scan: [`WideSearch::redetect`]); its peak replaces
    /// `measured` when it beats the estimate (of similarity `confidence`) by the margin.
    fn redetect(
        &mut self,
        p: &SiamParams,
        frame: &Planar,
        measured: Point,
        confidence: f64,
    ) -> Point {
        let Some(wide) = &mut self.wide else {
            return measured;
        };
        let angles = &self.bank.angles;
        let b = (0..angles.len())
            .min_by(|a, b| {
                let da = wrap_angle(angles[*a] - self.angle).abs();
                da.total_cmp(&wrap_angle(angles[*b] - self.angle).abs())
            })
            .unwrap_or(0);
        self.bank.build(&[b]);
        let mid = self.windows.len() / 2;
        let sampler = &mut self.windows[mid].sampler;
        wide.load(sampler, b, &self.bank.spectra[b], &self.bank.mask_grids[b]);
        let window = (self.centre, self.base_angle, self.scale);
        wide.redetect(
            frame,
            window,
            (measured, confidence),
            self.lost_frames,
            p.lost.margin,
        )
        .unwrap_or(measured)
    }

    /// R's angle update: towards the best-scoring angle map (refined between its neighbours;
    /// the paper takes the chosen candidate's angle, which locks onto a neighbour bin when the
    /// candidates' positions differ by a pixel or two), damped and weighted by the peak's
    /// sharpness.
    fn turn(&mut self, p: &SiamParams, t: usize) {
        if self.bank.angles.len() < 2 {
            return;
        }
        let best = self.pick.order.first().copied().unwrap_or(t);
        let winner = refine_angle(&self.bank.angles, &self.nearest, &self.per_angle, best);
        let w = angle_weight(&self.per_angle, best, p.rotation.sharpness);
        self.angle = blend_angle(winner, self.angle, p.rotation.common.damping * w);
    }

    /// The colour model's learning on the new estimate, in the last central window's pixels
    /// (run at the start of the next colour response).
    fn schedule_colour(&mut self, p: &SiamParams, old_scale: f64) {
        if self.colour.is_none() {
            return;
        }
        let s = &self.windows[self.windows.len() / 2].sampler;
        let box_k = s.cell() as f64 / s.cell_pixels();
        let (dy, dx) = s.from_frame(
            self.centre.x - self.look.x,
            self.centre.y - self.look.y,
            self.base_angle,
            old_scale,
        );
        let (pw, ph) = (s.patch().dim().2, s.patch().dim().1);
        let cell = s.cell() as f64;
        let (cx, cy) = (
            (pw as f64 - 1.0) / 2.0 + dx * cell,
            (ph as f64 - 1.0) / 2.0 + dy * cell,
        );
        let k = box_k * self.scale / old_scale;
        let (w, h) = (self.size.0 * k, self.size.1 * k);
        let target = RotatedRect::new(cx, cy, w, h, self.angle);
        self.colour_pending = Some((target, p.colour.learning_rate as f32));
    }
}
