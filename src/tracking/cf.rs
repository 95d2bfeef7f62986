//! CFNet-style base: a multi-channel correlation filter learnt by ridge regression on cosine-windowed
//! features in the target's rotated frame, updated by a rolling average, with S, D and the CFNet
//! variant of R (the current sampling rotated by `[−ζ, 0, +ζ]` each frame).

use ndarray::Array2;

use super::consistency::{Displacement, DisplacementParams, fuse_slices, gaussian_weights_into};
use super::params::Params;
use super::sampling::{Sampler, check_frame, clamp_to_frame, scale_factors};
use super::{Estimate, TrackError, Tracker};
use crate::features::FeatureExtractor;
use crate::fourier::{C32, CorrelationFilter, find_peak, gaussian_label, hann2, psr, shift_ramp};
use crate::geometry::{Point, RotatedRect, wrap_angle};
use crate::imaging::Planar;

/// Everything that depends on the target: buffers are sized once at initialisation.
struct State {
    sampler: Sampler,
    window: Vec<f32>,
    filter: CorrelationFilter,
    spectra: Vec<Vec<C32>>,
    /// Spectra of the best search sample so far (swapped with `spectra`).
    best_spectra: Vec<Vec<C32>>,
    /// Phase factors moving the best sample onto the new centre.
    ramp: Vec<C32>,
    resp: Vec<C32>,
    /// One response map per (rotation, scale), rotation-major.
    maps: Vec<Vec<f32>>,
    fused: Array2<f32>,
    centre: Point,
    angle: f64,
    scale: f64,
    size: (f64, f64),
    displacement: Option<Displacement>,
    /// Rotations and scale factors searched each frame, and the scale-fusion weights (reused).
    rotations: Vec<f64>,
    scales: Vec<f64>,
    weights: Vec<f64>,
}

/// The CFNet-style tracker (presets `cfnet*` and `default`).
pub struct CfTracker {
    params: Params,
    extractor: Option<Box<dyn FeatureExtractor>>,
    state: Option<State>,
}

impl CfTracker {
    /// A tracker with the given parameters and feature extractor.
    pub fn new(params: &Params, extractor: Box<dyn FeatureExtractor>) -> Self {
        Self { params: params.clone(), extractor: Some(extractor), state: None }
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

/// Peak-to-sidelobe exclusion half-width for a grid.
pub(crate) fn psr_exclude(gh: usize, gw: usize) -> usize {
    (gh.min(gw) / 8).max(1)
}

/// One search sample: the response of rotation `ri` at scale `si`; keeps the best penalised peak
/// (and its spectra in `best_spectra`).
fn evaluate(st: &mut State, p: &Params, frame: &Planar, ri: usize, si: usize, best: &mut Option<(usize, usize, f64)>) {
    let (rot, s) = (st.rotations[ri], st.scales[si]);
    let (ns, mid) = (st.scales.len(), st.scales.len() / 2);
    let (gh, gw) = (st.sampler.gh, st.sampler.gw);
    let k = ri * ns + si;
    st.sampler.spectra(frame, st.centre, st.angle + rot, st.scale * s, Some(&st.window), &mut st.spectra);
    st.filter.respond(&st.spectra, &mut st.resp);
    st.sampler.response(&mut st.resp, &mut st.maps[k]);
    let peak = find_peak(&st.maps[k], gh, gw);
    let mut score = peak.value as f64;
    if si != mid {
        score *= p.scale.penalty;
    }
    // Prefer the unrotated sampling on ties.
    if best.is_none_or(|b| score > b.2 || (score == b.2 && rot == 0.0)) {
        *best = Some((ri, si, score));
        std::mem::swap(&mut st.spectra, &mut st.best_spectra);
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
            (None, Some(s)) => s.sampler.into_extractor(),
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
        sampler.spectra(frame, centre, target.angle, 1.0, Some(&window), &mut spectra);
        filter.train(&spectra, 1.0);
        let rotations = self.rotations();
        let scales = scale_factors(p.scale.count, p.scale.step);
        let n_maps = rotations.len() * scales.len();
        let displacement = p.displacement.enabled.then(|| {
            let mut d = Displacement::new(DisplacementParams {
                w_angle: p.displacement.w_angle,
                w_dist: p.displacement.w_dist,
            });
            d.reset(centre);
            d
        });
        let resp = vec![C32::default(); spectra.first().map_or(0, |s| s.len())];
        self.state = Some(State {
            window,
            filter,
            best_spectra: spectra.clone(),
            ramp: resp.clone(),
            spectra,
            resp,
            maps: vec![vec![0.0; gh * gw]; n_maps],
            fused: Array2::zeros((gh, gw)),
            centre,
            angle: target.angle,
            scale: 1.0,
            size: (target.w, target.h),
            displacement,
            sampler,
            weights: Vec::with_capacity(scales.len()),
            rotations,
            scales,
        });
        Ok(Estimate { region: target, confidence: 1.0, lost: false })
    }

    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError> {
        check_frame(frame)?;
        let p = &self.params;
        let st = self.state.as_mut().ok_or_else(|| TrackError::Unavailable("not initialised".into()))?;
        let (nr, ns, mid) = (st.rotations.len(), st.scales.len(), st.scales.len() / 2);
        let (gh, gw) = (st.sampler.gh, st.sampler.gw);
        // Responses per (rotation, scale): every pair, or (fast) the rotations at the current scale and
        // then the scales at the winning rotation. The best penalised peak wins.
        let fast = p.rotation.scales_at_best_only && nr > 1;
        let mut best: Option<(usize, usize, f64)> = None;
        for ri in 0..nr {
            for si in (0..ns).filter(|&si| !fast || si == mid) {
                evaluate(st, p, frame, ri, si, &mut best);
            }
        }
        if fast {
            if let Some((ri, _, _)) = best {
                for si in (0..ns).filter(|&si| si != mid) {
                    evaluate(st, p, frame, ri, si, &mut best);
                }
            }
        }
        let (rotations, scales) = (&st.rotations, &st.scales);
        let Some((ri, si, _)) = best else {
            return Err(TrackError::Unavailable("no response".into()));
        };
        let rotation = rotations[ri];
        let map: &[f32] = if p.scale.consistency && ns > 1 {
            gaussian_weights_into(ns, si as f64, p.scale.sigma, &mut st.weights);
            fuse_slices(st.maps[ri * ns..(ri + 1) * ns].iter().map(|m| &m[..]), &st.weights, &mut st.fused);
            st.fused.as_slice().unwrap_or(&st.maps[ri * ns + si])
        } else {
            &st.maps[ri * ns + si]
        };
        let peak = find_peak(map, gh, gw);
        let confidence = psr(map, gh, gw, &peak, psr_exclude(gh, gw));
        let lost = confidence < p.lost.threshold;
        let (dy, dx) = peak.shift(gh, gw);
        let (ox, oy) = st.sampler.to_frame(dy, dx, st.angle + rotation, st.scale * scales[si]);
        let measured = Point::new(st.centre.x + ox, st.centre.y + oy);
        let centre = match (&mut st.displacement, lost) {
            (Some(d), false) => d.apply(measured),
            (Some(d), true) => {
                d.reset(measured);
                measured
            }
            (None, _) => measured,
        };
        let previous = st.centre;
        st.centre = clamp_to_frame(centre, frame);
        if !lost {
            // The new centre in the winning sample's grid cells.
            let (dy, dx) = st.sampler.from_frame(
                st.centre.x - previous.x,
                st.centre.y - previous.y,
                st.angle + rotation,
                st.scale * scales[si],
            );
            st.angle = wrap_angle(st.angle + rotation);
            let lr = p.scale.learning_rate;
            st.scale = (st.scale * ((1.0 - lr) + lr * scales[si])).clamp(p.scale.min, p.scale.max);
            if p.filter.reuse_search && dy.abs() <= (gh / 8) as f64 && dx.abs() <= (gw / 8) as f64 {
                shift_ramp(gh, gw, -dy, -dx, &mut st.ramp);
                for spec in st.best_spectra.iter_mut() {
                    for (v, r) in spec.iter_mut().zip(&st.ramp) {
                        *v *= r;
                    }
                }
                st.filter.train(&st.best_spectra, p.filter.learning_rate);
            } else {
                st.sampler.spectra(frame, st.centre, st.angle, st.scale, Some(&st.window), &mut st.spectra);
                st.filter.train(&st.spectra, p.filter.learning_rate);
            }
        }
        let region = RotatedRect::new(st.centre.x, st.centre.y, st.size.0 * st.scale, st.size.1 * st.scale, st.angle);
        Ok(Estimate { region, confidence, lost })
    }
}
