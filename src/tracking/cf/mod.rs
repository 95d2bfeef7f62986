//! CFNet-style base: a multi-channel correlation filter learnt by ridge regression on cosine-windowed
//! features in the target's rotated frame, updated by a rolling average, with S, D and the CFNet
//! variant of R (the current sampling rotated by `[−ζ, 0, +ζ]` each frame).
//!
//! Each (rotation, scale) sample is a `Sample` with its own sampler and buffers; the samples of a
//! round run in parallel on rayon's current pool and the best one is picked afterwards in a fixed
//! order, so the result does not depend on the number of threads. The training sample (the winning
//! window's features moved onto the new estimate, or with `filter.reuse_search` off a window
//! sampled there) is learnt at the start of the next update, beside the extraction of the search
//! windows (the filter that answers is the same as with immediate training). With
//! `scale.feature_pyramid` only the central scale of each rotation is extracted and the other
//! scales resample its features, their responses brought to the energy of the central window.
pub mod params;

use ndarray::{Array2, Array3};
use rayon::prelude::*;

use super::consistency::{
    Displacement, displace, fuse_slices, gaussian_weights_into, search_centre,
};
use super::redetect::WideSearch;
use super::sampling::{
    FeatureTurn, Resampler, Sampler, check_frame, clamp_to_frame, scale_factors,
};
use super::{Estimate, TrackError, Tracker};
use crate::features::FeatureExtractor;
use crate::fourier::{C32, CorrelationFilter, find_peak, gaussian_label, hann2, shift_ramp};
use crate::geometry::{Point, RotatedRect, wrap_angle};
use crate::imaging::Planar;
pub use params::CfParams;

/// Everything that depends on the target: buffers are sized once at initialisation.
struct State {
    /// One lane per (rotation, scale), rotation-major.
    samples: Vec<Sample>,
    window: Vec<f32>,
    filter: CorrelationFilter,
    /// Samples the training window; `pending` says what it holds of the last frame's training
    /// sample, which is learnt at the start of the next update, beside the search windows'
    /// extraction.
    trainer: Sampler,
    pending: Pending,
    /// Spectra of the training sample.
    spectra: Vec<Vec<C32>>,
    /// Phase factors moving a training sample by the sub-cell rest of its shift
    /// (`filter.reuse_search`).
    ramp: Vec<C32>,
    fused: Array2<f32>,
    centre: Point,
    /// Where this frame's windows are centred (D's look-ahead from `centre`).
    look: Point,
    angle: f64,
    scale: f64,
    size: (f64, f64),
    displacement: Option<Displacement>,
    /// Rotations and scale factors searched each frame, and the scale-fusion weights (reused).
    rotations: Vec<f64>,
    scales: Vec<f64>,
    weights: Vec<f64>,
    /// The wider search run while lost (`lost.threshold > 0` and `lost.search > 1`), and the
    /// frames lost in a row.
    wide: Option<WideSearch>,
    lost_frames: usize,
    /// Per rotation: the central scale's features of this frame (`scale.feature_pyramid`).
    central: Vec<Array3<f32>>,
    /// The unturned rotation's index, the source of turned lanes (`rotation.feature_turn`).
    zero_row: usize,
}

/// What the trainer holds of the last frame's training sample.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pending {
    Nothing,
    /// The patch sampled at the new estimate.
    Patch,
    /// The winning search window's features, moved onto the new centre by whole cells; the
    /// sub-cell rest `(dy, dx)` is applied to their spectra (`filter.reuse_search`).
    Features(f64, f64),
}

/// One search sample: its sampler, spectra, response map and penalised peak.
struct Sample {
    sampler: Sampler,
    /// Index of the lane's rotation, the rotation itself and the lane's scale factor.
    row: usize,
    rotation: f64,
    factor: f64,
    /// Whether the lane is off the central scale (its peak is multiplied by `scale.penalty`).
    penalised: bool,
    /// Resamples the central scale's features to this lane's scale (`scale.feature_pyramid`).
    resampler: Resampler,
    /// Turns the unturned window's features to this lane's rotation and scale
    /// (`rotation.feature_turn`, turned lanes only).
    turn: Option<FeatureTurn>,
    spectra: Vec<Vec<C32>>,
    /// Energy of the lane's windowed features (see [`Sampler::transform_features`]).
    energy: f64,
    resp: Vec<C32>,
    map: Vec<f32>,
    score: f64,
}

/// Where a frame is searched: each lane turns and scales this window by its own rotation and factor.
struct Search<'a> {
    frame: &'a Planar,
    centre: Point,
    angle: f64,
    scale: f64,
}

impl Sample {
    fn new(
        sampler: Sampler,
        (row, rotation): (usize, f64),
        factor: f64,
        penalised: bool,
        turned: bool,
    ) -> Self {
        Self {
            resampler: Resampler::new(sampler.gh, sampler.gw, factor),
            turn: (turned && rotation != 0.0).then(|| {
                let bins = sampler.orientation_bins();
                FeatureTurn::new(sampler.gh, sampler.gw, factor, rotation, &bins)
            }),
            row,
            spectra: sampler.new_spectra(),
            energy: 0.0,
            resp: vec![C32::default(); sampler.fft_len()],
            map: vec![0.0; sampler.gh * sampler.gw],
            score: f64::NEG_INFINITY,
            sampler,
            rotation,
            factor,
            penalised,
        }
    }

    /// Samples this lane's window and extracts its features.
    fn extract(&mut self, s: &Search) {
        let (angle, scale) = (s.angle + self.rotation, s.scale * self.factor);
        self.sampler.features(s.frame, s.centre, angle, scale);
    }

    /// Transforms the lane's features, multiplied by `window`, keeping their energy.
    fn transform(&mut self, window: &[f32]) {
        self.energy = self
            .sampler
            .transform_features(Some(window), &mut self.spectra);
    }

    /// Correlates the transformed features with the filter; off the central scale the peak is
    /// multiplied by `penalty`.
    fn respond(&mut self, filter: &CorrelationFilter, penalty: f64) {
        let (gh, gw) = (self.sampler.gh, self.sampler.gw);
        filter.respond(&self.spectra, &mut self.resp);
        self.sampler.response(&mut self.resp, &mut self.map);
        let peak = find_peak(&self.map, gh, gw).value as f64;
        self.score = if self.penalised { peak * penalty } else { peak };
    }

    /// Whether the lane derives its features from another lane's (feature pyramid or turn)
    /// instead of sampling the frame.
    fn derived(&self, pyramid: bool) -> bool {
        self.turn.is_some() || (pyramid && self.penalised)
    }

    /// Multiplies the response (map and score) by `k`.
    fn rescale(&mut self, k: f64) {
        self.map.iter_mut().for_each(|v| *v *= k as f32);
        self.score *= k;
    }
}

/// The CFNet-style tracker (presets `cfnet*` and `default`).
pub struct CfTracker {
    params: CfParams,
    extractor: Option<Box<dyn FeatureExtractor>>,
    state: Option<State>,
}

impl CfTracker {
    /// A tracker with the given parameters and feature extractor.
    pub fn new(params: &CfParams, extractor: Box<dyn FeatureExtractor>) -> Self {
        Self {
            params: params.clone(),
            extractor: Some(extractor),
            state: None,
        }
    }

    fn rotations(&self) -> Vec<f64> {
        let r = &self.params.rotation;
        if r.enabled && r.step_deg != 0.0 {
            let z = r.step_deg.to_radians();
            vec![-z, 0.0, z]
        } else {
            vec![0.0]
        }
    }
}

/// Runs the samples `k` with `pick(k)` (in parallel), then keeps the best penalised peak among
/// them in sample order, preferring the unrotated sampling on ties. A training sample left by the
/// last frame is learnt first, beside the extraction of the search windows.
fn evaluate(
    st: &mut State,
    p: &CfParams,
    frame: &Planar,
    pick: impl Fn(usize) -> bool + Sync,
    best: &mut Option<(usize, f64)>,
) {
    train_and_extract(st, p, frame, &pick);
    derive_and_respond(st, p, &pick);
    if p.scale.feature_pyramid {
        match_derived_energy(st, &pick);
    }
    for (k, s) in st.samples.iter().enumerate().filter(|(k, _)| pick(*k)) {
        if best.is_none_or(|b| s.score > b.1 || (s.score == b.1 && s.rotation == 0.0)) {
            *best = Some((k, s.score));
        }
    }
}

/// Learns the last frame's training sample beside the extraction of the picked search windows.
/// With the feature pyramid only the central scale of each rotation samples the frame (of the
/// unturned rotation only, when the others are turned from it).
fn train_and_extract(
    st: &mut State,
    p: &CfParams,
    frame: &Planar,
    pick: &(impl Fn(usize) -> bool + Sync),
) {
    let search = Search {
        frame,
        centre: st.look,
        angle: st.angle,
        scale: st.scale,
    };
    let pyramid = p.scale.feature_pyramid;
    let samples = |k: usize, s: &Sample| pick(k) && !s.derived(pyramid);
    let pending = std::mem::replace(&mut st.pending, Pending::Nothing);
    let (trainer, spectra, filter, window, ramp) = (
        &mut st.trainer,
        &mut st.spectra,
        &mut st.filter,
        &st.window,
        &mut st.ramp,
    );
    rayon::join(
        || {
            if pending == Pending::Nothing {
                return;
            }
            if pending == Pending::Patch {
                trainer.extract_patch();
            }
            trainer.transform_features(Some(window), spectra);
            if let Pending::Features(dy, dx) = pending {
                shift_ramp(trainer.gh, trainer.gw, dy, dx, ramp);
                for spec in spectra.iter_mut() {
                    for (v, r) in spec.iter_mut().zip(ramp.iter()) {
                        *v *= r;
                    }
                }
            }
            filter.train(spectra, p.filter.learning_rate);
        },
        || {
            st.samples
                .par_iter_mut()
                .enumerate()
                .filter(|(k, s)| samples(*k, s))
                .for_each(|(_, s)| {
                    s.extract(&search);
                    s.transform(window);
                })
        },
    );
    if pyramid {
        for (_, s) in st
            .samples
            .iter()
            .enumerate()
            .filter(|(k, s)| samples(*k, s))
        {
            st.central[s.row].assign(s.sampler.last_features());
        }
    }
}

/// The picked samples' responses; derived ones (turned, or resampled from their rotation's
/// central scale) get their features first.
fn derive_and_respond(st: &mut State, p: &CfParams, pick: &(impl Fn(usize) -> bool + Sync)) {
    let pyramid = p.scale.feature_pyramid;
    let (central, filter, window) = (&st.central, &st.filter, &st.window);
    let (penalty, zero) = (p.scale.search.penalty, st.zero_row);
    st.samples
        .par_iter_mut()
        .enumerate()
        .filter(|(k, _)| pick(*k))
        .for_each(|(_, s)| {
            if let Some(turn) = &mut s.turn {
                turn.apply(&central[zero], s.sampler.features_mut());
            } else if pyramid && s.penalised {
                s.resampler.apply(&central[s.row], s.sampler.features_mut());
            }
            // Sampled ones were transformed in the extraction round.
            if s.derived(pyramid) {
                s.transform(window);
            }
            s.respond(filter, penalty)
        });
}

/// Resampling blurs the grid, which lowers a linear filter's response: a derived sample's
/// response is brought to the energy of the features it was derived from.
fn match_derived_energy(st: &mut State, pick: &impl Fn(usize) -> bool) {
    let ns = st.scales.len();
    for k in 0..st.samples.len() {
        let s = &st.samples[k];
        let from = if s.turn.is_some() { st.zero_row } else { s.row };
        let (source, own) = (st.samples[from * ns + ns / 2].energy, s.energy);
        if pick(k) && s.derived(true) && own > 0.0 {
            st.samples[k].rescale((source / own).sqrt());
        }
    }
}

impl Tracker for CfTracker {
    fn initialize(&mut self, frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        check_frame(frame)?;
        if !target.is_valid() {
            return Err(TrackError::BadRegion(format!("{target:?}")));
        }
        let extractor = match (self.extractor.take(), self.state.take()) {
            (Some(e), _) => e,
            (None, Some(s)) => s.trainer.into_extractor(),
            (None, None) => return Err(TrackError::Unavailable("no feature extractor".into())),
        };
        let p = &self.params;
        let mut sampler = Sampler::new(extractor, target.w, target.h, &p.window);
        let (gh, gw) = (sampler.gh, sampler.gw);
        let window = hann2(gh, gw);
        let target_cells = (target.w * target.h).sqrt() / sampler.cell_pixels();
        let label = gaussian_label(gh, gw, p.filter.sigma * target_cells);
        let channels = sampler.channels();
        let mut filter = CorrelationFilter::new(sampler.fft(), channels, &label, p.filter.lambda);
        let mut spectra = sampler.new_spectra();
        let centre = Point::new(target.cx, target.cy);
        sampler.spectra(
            frame,
            centre,
            target.angle,
            1.0,
            Some(&window),
            &mut spectra,
        );
        filter.train(&spectra, 1.0);
        let wide = (p.lost.threshold > 0.0)
            .then(|| WideSearch::new(&sampler, p.lost.search, 2 * p.window.max_cells))
            .flatten();
        let rotations = self.rotations();
        let turned = p.scale.feature_pyramid && p.rotation.feature_turn;
        let zero_row = rotations.iter().position(|&r| r == 0.0).unwrap_or(0);
        let scales = scale_factors(p.scale.search.count, p.scale.search.step);
        let mid = scales.len() / 2;
        let samplers: Vec<Sampler> = (0..rotations.len() * scales.len())
            .map(|_| sampler.duplicate())
            .collect();
        let pairs = rotations.iter().enumerate().flat_map(|(ri, &r)| {
            scales
                .iter()
                .enumerate()
                .map(move |(si, &f)| ((ri, r), si, f))
        });
        let samples = samplers
            .into_iter()
            .zip(pairs)
            .map(|(s, (r, si, f))| Sample::new(s, r, f, si != mid, turned))
            .collect();
        let displacement = p.displacement.enabled.then(|| {
            let mut d = Displacement::new(p.displacement);
            d.reset(centre);
            d
        });
        self.state = Some(State {
            samples,
            window,
            filter,
            trainer: sampler,
            pending: Pending::Nothing,
            ramp: vec![C32::default(); spectra.first().map_or(0, |s| s.len())],
            spectra,
            fused: Array2::zeros((gh, gw)),
            centre,
            look: centre,
            angle: target.angle,
            scale: 1.0,
            size: (target.w, target.h),
            displacement,
            weights: Vec::with_capacity(scales.len()),
            central: vec![Array3::zeros((channels, gh, gw)); rotations.len()],
            zero_row,
            rotations,
            scales,
            wide,
            lost_frames: 0,
        });
        Ok(Estimate::initial(target))
    }

    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError> {
        check_frame(frame)?;
        let p = &self.params;
        let st = super::initialised(&mut self.state)?;
        st.look = clamp_to_frame(search_centre(st.displacement.as_ref(), st.centre), frame);
        let k = search(st, p, frame)?;
        let (measured, confidence) = locate(st, p, k)?;
        let lost = confidence < p.lost.threshold;
        st.lost_frames = if lost { st.lost_frames + 1 } else { 0 };
        let measured = match (lost, &mut st.wide) {
            (true, Some(wide)) => {
                wide.load_filter(&mut st.samples[0].sampler, &st.filter);
                let window = (st.centre, st.angle, st.scale);
                let estimate = (measured, confidence);
                wide.redetect(frame, window, estimate, st.lost_frames, p.lost.margin)
                    .unwrap_or(measured)
            }
            _ => measured,
        };
        let centre = displace(st.displacement.as_mut(), measured, lost);
        st.centre = clamp_to_frame(centre, frame);
        if !lost {
            learn(st, p, frame, k);
        }
        let region = RotatedRect::new(
            st.centre.x,
            st.centre.y,
            st.size.0 * st.scale,
            st.size.1 * st.scale,
            st.angle,
        );
        Ok(Estimate {
            region,
            confidence,
            lost,
        })
    }
}

/// The responses per (rotation, scale): every pair, or (`rotation.scales_at_best_only`) the
/// rotations at the current scale and then the scales at the winning rotation. Returns the
/// sample with the best penalised peak.
fn search(st: &mut State, p: &CfParams, frame: &Planar) -> Result<usize, TrackError> {
    let (nr, ns) = (st.rotations.len(), st.scales.len());
    let mid = ns / 2;
    let fast = p.rotation.scales_at_best_only && nr > 1;
    let mut best: Option<(usize, f64)> = None;
    evaluate(st, p, frame, |k| !fast || k % ns == mid, &mut best);
    if let (true, Some((k, _))) = (fast, best) {
        let row = k / ns;
        evaluate(st, p, frame, |j| j / ns == row && j % ns != mid, &mut best);
    }
    best.map(|(k, _)| k)
        .ok_or_else(|| TrackError::Unavailable("no response".into()))
}

/// The measured centre from the winning sample `k`'s map (S: fused over its rotation's scales)
/// and the confidence, the map's peak: the filter is trained towards a response of 1 at the
/// target (the peak-to-sidelobe ratio stays high on a background without the target: the learnt
/// context still answers).
fn locate(st: &mut State, p: &CfParams, k: usize) -> Result<(Point, f64), TrackError> {
    let Some((gh, gw)) = st.samples.first().map(|s| (s.sampler.gh, s.sampler.gw)) else {
        return Err(TrackError::Unavailable("no search sample".into()));
    };
    let ns = st.scales.len();
    let (ri, si) = (k / ns, k % ns);
    let row = &st.samples[ri * ns..(ri + 1) * ns];
    let map: &[f32] = if p.scale.consistency && ns > 1 {
        gaussian_weights_into(ns, si as f64, p.scale.search.sigma, &mut st.weights);
        fuse_slices(row.iter().map(|s| &s.map[..]), &st.weights, &mut st.fused);
        st.fused.as_slice().unwrap_or(&row[si].map)
    } else {
        &row[si].map
    };
    let peak = find_peak(map, gh, gw);
    let (dy, dx) = peak.shift(gh, gw);
    let (ox, oy) = st.samples[k].sampler.to_frame(
        dy,
        dx,
        st.angle + st.rotations[ri],
        st.scale * st.scales[si],
    );
    let measured = Point::new(st.look.x + ox, st.look.y + oy);
    Ok((measured, f64::from(peak.value)))
}

/// The angle and scale follow the winning sample `k`; the next training sample is its features
/// moved onto the new centre (`filter.reuse_search`, small moves) or a patch sampled there.
fn learn(st: &mut State, p: &CfParams, frame: &Planar, k: usize) {
    let ns = st.scales.len();
    let (ri, si) = (k / ns, k % ns);
    let (rotation, factor) = (st.rotations[ri], st.scales[si]);
    let (gh, gw) = (st.trainer.gh, st.trainer.gw);
    // The new centre in the winning sample's grid cells.
    let (dy, dx) = st.samples[k].sampler.from_frame(
        st.centre.x - st.look.x,
        st.centre.y - st.look.y,
        st.angle + rotation,
        st.scale * factor,
    );
    st.angle = wrap_angle(st.angle + rotation);
    let lr = p.scale.learning_rate;
    st.scale = (st.scale * ((1.0 - lr) + lr * factor)).clamp(p.scale.min, p.scale.max);
    if p.filter.reuse_search && dy.abs() <= (gh / 8) as f64 && dx.abs() <= (gw / 8) as f64 {
        let (ry, rx) = (dy.round(), dx.round());
        roll(
            st.samples[k].sampler.last_features(),
            (ry as isize, rx as isize),
            st.trainer.features_mut(),
        );
        st.pending = Pending::Features(ry - dy, rx - dx);
    } else {
        st.trainer
            .sample_patch(frame, st.centre, st.angle, st.scale);
        st.pending = Pending::Patch;
    }
}

/// `out[c, i, j] = src[c, i + dy, j + dx]`, circularly: the content moves by `(−dy, −dx)` cells.
fn roll(src: &Array3<f32>, (dy, dx): (isize, isize), out: &mut Array3<f32>) {
    let (_, h, w) = src.dim();
    let (Some(src), Some(out)) = (src.as_slice(), out.as_slice_mut()) else {
        return;
    };
    if h == 0 || w == 0 || src.len() != out.len() {
        return;
    }
    let (sy, sx) = (
        dy.rem_euclid(h as isize) as usize,
        dx.rem_euclid(w as isize) as usize,
    );
    for (src, out) in src.chunks_exact(h * w).zip(out.chunks_exact_mut(h * w)) {
        for (i, to) in out.chunks_exact_mut(w).enumerate() {
            let from = &src[(i + sy) % h * w..][..w];
            to[..w - sx].copy_from_slice(&from[sx..]);
            to[w - sx..].copy_from_slice(&from[..sx]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roll_moves_the_content_circularly_by_whole_cells() {
        let src = Array3::from_shape_fn((2, 5, 7), |(c, i, j)| (100 * c + 10 * i + j) as f32);
        let mut out = Array3::zeros((2, 5, 7));
        for (dy, dx) in [(0, 0), (1, 2), (-2, -3), (6, -8), (5, 7)] {
            roll(&src, (dy, dx), &mut out);
            for ((c, i, j), v) in out.indexed_iter() {
                let (y, x) = (
                    (i as isize + dy).rem_euclid(5),
                    (j as isize + dx).rem_euclid(7),
                );
                assert_eq!(*v, src[[c, y as usize, x as usize]], "shift ({dy}, {dx})");
            }
        }
    }
}
