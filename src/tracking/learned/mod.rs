//! The learned tracker: NanoTrack v2's pretrained Siamese networks ([`crate::backbone`]) with a
//! learned template, a lost state with a whole-frame scan, and the paper's D, S and R
//! consistencies as options.
//!
//! A frame is a fixed sequence of stages (`NanoTracker::track`): the crop geometry, the network
//! passes (search crops through the backbone, the head on the bank angles in use), the head's
//! maps decoded, R's angle pick, S's scale fusion, the decoded estimate, then D, the size update,
//! R's turn and the template update, and while lost one tile of the scan.

mod buffers;
mod crop;
mod lost;
pub mod params;
mod passes;
mod plan;
mod rotation;
mod scales;
mod scoring;
mod target;

use std::path::{Path, PathBuf};
use std::time::Instant;

use ndarray::{Array2, Array3};

pub use crop::{CropSpec, crop_into};
pub use params::{AngleScoring, ChannelOrder, LearnedParams};
pub use passes::StageTimes;

use buffers::{AngleBuffers, Buffers};
use passes::{Runner, SearchPasses, backbone_err};
use plan::{Geometry, HeadPlan, ScalePlan, context_side};
use rotation::{AnglePick, feature_turn, own_boxes, pick_angle, search_window};
use scales::{ScalePick, Winner, chosen, fuse_scales};
use scoring::{argmax, hanning, upright};
use target::Target;

use crate::backbone::network::{CHANNELS, EXEMPLAR, Networks, SCORE_CELLS, TEMPLATE_CELLS};
use crate::geometry::{Point, RotatedRect};
use crate::imaging::{Planar, channel_mean};
use crate::tracking::consistency::{Displacement, elongation, search_centre};
use crate::tracking::sampling::{check_frame, clamp_to_frame};
use crate::tracking::turn_probe::TurnProbe;
use crate::tracking::{Estimate, TrackError, Tracker};

/// Pixels of the search crop per score-map cell (the backbone's total stride).
pub const STRIDE: f64 = 16.0;
/// Smallest target side kept by the size update (pixels).
const MIN_SIDE: f64 = 10.0;

/// Builds a [`NanoTracker`] (loads and optimises the networks).
pub fn build(params: &LearnedParams) -> Result<Box<dyn Tracker>, TrackError> {
    Ok(Box::new(NanoTracker::new(params.clone())?))
}

/// Resolves the model directory: the parameter, else `ROTRACK_MODELS`, else the user cache (see
/// [`crate::models`]); an error says how to get files that are missing.
pub fn resolve_model_dir(param: Option<&Path>) -> Result<PathBuf, TrackError> {
    crate::models::resolve(&crate::models::nanotrack_v2(), param)
        .map_err(|e| TrackError::Unavailable(e.to_string()))
}

/// NanoTrack v2 with optional D, S, R. See [`LearnedParams`].
pub struct NanoTracker {
    params: LearnedParams,
    runner: Runner,
    hann: Array2<f32>,
    target: Option<Target>,
    template_crop: Array3<f32>,
    buffers: Buffers,
}

/// The estimate decoded at the final map's peak.
struct Decoded {
    centre: Point,
    /// Box size in frame pixels.
    w: f64,
    h: f64,
    /// Foreground probability at the peak (the confidence).
    score: f64,
    /// Size learning rate at the peak.
    lr: f64,
    /// The target's offset from the middle search pass's centre, in score cells.
    at: (f64, f64),
}

impl NanoTracker {
    /// Loads the networks named by `params` (see [`resolve_model_dir`]).
    pub fn new(params: LearnedParams) -> Result<Self, TrackError> {
        let dir = resolve_model_dir(params.model_dir.as_deref())?;
        let nets = Networks::load(&dir).map_err(backbone_err)?;
        let h = hanning(SCORE_CELLS);
        let power = params.window_power as f32;
        let hann = Array2::from_shape_fn((SCORE_CELLS, SCORE_CELLS), |(i, j)| {
            let v = (h[i] * h[j]).powf(power);
            if v.is_finite() { v } else { 0.0 }
        });
        let buffers = Buffers::new(&params, bank_angles(&params).len());
        Ok(Self {
            runner: Runner::new(nets, params.lanes),
            params,
            hann,
            target: None,
            template_crop: Array3::zeros((3, EXEMPLAR, EXEMPLAR)),
            buffers,
        })
    }

    /// Time spent per stage so far.
    pub fn stage_times(&self) -> StageTimes {
        self.runner.times
    }

    /// One update; `t` changes only after every network run succeeded.
    fn track(&mut self, frame: &Planar, t: &mut Target) -> Result<Estimate, TrackError> {
        let (p, hann, b) = (&self.params, &self.hann, &mut self.buffers);
        let runner = &mut self.runner;
        let look = clamp_to_frame(search_centre(t.displacement.as_ref(), t.centre), frame);
        t.turn_ahead();
        let g = Geometry::of(p, t, look);
        let scales = ScalePlan::new(p);
        scales.sides(g.s_x, &mut b.sides);
        let heads = HeadPlan::new(p, t, &mut b.angles);
        network_passes(runner, p, frame, t, look, b)?;
        heads.slots(&mut b.angles)?;
        let tp = Instant::now();
        score_angles(p, hann, &g, &mut b.angles);
        let angle = pick_angle(p, t, &g, &mut b.angles);
        runner.times.post += tp.elapsed();
        let x = &b.features[0];
        let z = t.template(b.angles.idx[angle.win]);
        if b.angles.borrowed[angle.win] {
            own_boxes(runner, p, hann, (z, x), &g, &angle, &mut b.angles)?;
        }
        let (cls, loc) = b.angles.head(angle.win);
        let win = Winner {
            z,
            cls,
            loc,
            map: &b.angles.fused[angle.fused],
        };
        let x_scales = &b.features[1..b.sides.len()];
        let scale = fuse_scales(runner, p, hann, &scales, &g, win, x_scales, &mut b.scales)?;
        let tp = Instant::now();
        let est = decode(p, &g, &scale, b, angle.win);
        let lost = est.score < p.lost.threshold;
        t.lost_frames = if lost { t.lost_frames + 1 } else { 0 };
        update_target(t, frame, &est);
        learn(p, t, frame, &g, &heads, &angle, &est, b);
        runner.times.post += tp.elapsed();
        if t.lost_frames > p.lost.patience {
            let estimate = (crop_fill(p, t, frame), est.score);
            if lost::scan(runner, p, hann, frame, t, &g, estimate, &mut b.scan)? {
                t.lost_frames = 0;
            }
        }
        let region = RotatedRect::new(t.centre.x, t.centre.y, t.w, t.h, t.angle);
        Ok(Estimate {
            region,
            confidence: est.score,
            lost: t.lost_frames > 0,
        })
    }
}

/// The network passes: every backbone pass first (none depends on R's outcome), then the head
/// branches of the plan's angles, into `b`.
fn network_passes(
    runner: &mut Runner,
    p: &LearnedParams,
    frame: &Planar,
    t: &Target,
    centre: Point,
    b: &mut Buffers,
) -> Result<(), TrackError> {
    let passes = SearchPasses {
        frame,
        target: t,
        centre,
        sides: &b.sides,
        channels: p.channels,
        fill: crop_fill(p, t, frame),
    };
    let features = &mut b.features[..b.sides.len()];
    let a = &mut b.angles;
    runner.search_then_heads(&passes, features, &a.branches, &mut a.outputs)
}

/// The search crops' padding: the frame's per-channel mean, or the first frame's.
fn crop_fill(p: &LearnedParams, t: &Target, frame: &Planar) -> [f32; 3] {
    if p.fill_each_frame {
        channel_mean(frame.view())
    } else {
        t.fill
    }
}

/// Decodes each angle's head output into its maps.
fn score_angles(p: &LearnedParams, hann: &Array2<f32>, g: &Geometry, a: &mut AngleBuffers) {
    let AngleBuffers {
        outputs,
        slots,
        maps,
        ..
    } = a;
    for (m, &(cls, loc)) in maps.iter_mut().zip(slots.iter()) {
        m.fill((&outputs[cls], &outputs[loc]), g.tw, g.th, p, hann);
    }
}

/// R's turn and the template update, from the search features (or the frame) at the new
/// position.
#[allow(clippy::too_many_arguments)]
fn learn(
    p: &LearnedParams,
    t: &mut Target,
    frame: &Planar,
    g: &Geometry,
    heads: &HeadPlan,
    angle: &AnglePick,
    est: &Decoded,
    b: &mut Buffers,
) {
    let by_features = heads.turning && p.rotation.scoring == AngleScoring::Features;
    let window = (by_features || p.template_lr > 0.0).then(|| {
        search_window(&b.features[0], est.at, &mut b.window);
        &b.window
    });
    if heads.turning {
        let rel = match p.rotation.scoring {
            AngleScoring::Probe => probe_turn(p, t, frame, est, &mut b.probe),
            _ => turn_by(p, t, window, est, g, &b.angles, angle, &mut b.similarity),
        };
        t.correct_turn(p.rotation.common.damping * rel, p.rotation.rate_gain);
        for (i, &a) in b.angles.idx.iter().enumerate() {
            t.angle_evidence[a] = b.angles.evidence[i];
        }
    }
    if let Some(w) = window {
        learn_template(p, t, w, est.at);
    }
}

/// The estimate at the final map's peak, with the winning (scale, angle) boxes.
fn decode(p: &LearnedParams, g: &Geometry, scale: &ScalePick, b: &Buffers, win: usize) -> Decoded {
    let sc = chosen(scale, &b.scales, &b.angles.maps[win]);
    let (r, c, _) = argmax(b.scales.fused.view());
    let crop_scale = g.crop_to_frame * scale.factor;
    let (dx, dy) = (sc.boxes[[0, r, c]] as f64, sc.boxes[[1, r, c]] as f64);
    let score = sc.score[[r, c]] as f64;
    Decoded {
        centre: g.to_frame(dx, dy, crop_scale),
        w: sc.boxes[[2, r, c]] as f64 * crop_scale,
        h: sc.boxes[[3, r, c]] as f64 * crop_scale,
        score,
        lr: sc.penalty[[r, c]] as f64 * score * p.lr,
        at: (dx * scale.factor / STRIDE, dy * scale.factor / STRIDE),
    }
}

/// D on the decoded centre, then the size and position updates (kept inside the frame).
fn update_target(t: &mut Target, frame: &Planar, est: &Decoded) {
    let mut centre = est.centre;
    if let Some(d) = t.displacement.as_mut() {
        centre = d.apply(centre);
    }
    let (fh, fw) = (frame.dim().1 as f64, frame.dim().2 as f64);
    let (lr, bw, bh) = (est.lr, est.w, est.h);
    if bw.is_finite() && bh.is_finite() && lr.is_finite() {
        t.w = ((1.0 - lr) * t.w + lr * bw).clamp(MIN_SIDE, fw.max(MIN_SIDE));
        t.h = ((1.0 - lr) * t.h + lr * bh).clamp(MIN_SIDE, fh.max(MIN_SIDE));
    }
    if centre.x.is_finite() && centre.y.is_finite() {
        t.centre = Point::new(
            centre.x.clamp(0.0, (fw - 1.0).max(0.0)),
            centre.y.clamp(0.0, (fh - 1.0).max(0.0)),
        );
    }
}

/// R's relative turn: scored on the features at the new position (`window`), or the
/// head-scored winner's angle.
#[allow(clippy::too_many_arguments)]
fn turn_by(
    p: &LearnedParams,
    t: &mut Target,
    window: Option<&Array3<f32>>,
    est: &Decoded,
    g: &Geometry,
    a: &AngleBuffers,
    angle: &AnglePick,
    similarity: &mut Vec<f64>,
) -> f64 {
    let r = &p.rotation;
    match (r.scoring, window) {
        (AngleScoring::Features, Some(w)) if est.score >= r.min_score => {
            feature_turn(t, w, (g.tw / STRIDE, g.th / STRIDE), r, similarity)
        }
        (AngleScoring::Features | AngleScoring::Probe, _) => 0.0,
        (AngleScoring::Head, _) => t.bank_angles[a.idx[angle.win]],
    }
}

/// R's relative turn read by the turn probe at the new position ([`AngleScoring::Probe`]); 0
/// under the confidence gate or without a reading.
fn probe_turn(
    p: &LearnedParams,
    t: &Target,
    frame: &Planar,
    est: &Decoded,
    probe: &mut TurnProbe,
) -> f64 {
    if est.score < p.rotation.min_score {
        return 0.0;
    }
    probe
        .read(frame, t.centre, t.w, t.h, t.angle)
        .unwrap_or(0.0)
}

/// The learned template takes in `window`, the search features at the target's offset `at`.
fn learn_template(p: &LearnedParams, t: &mut Target, window: &Array3<f32>, at: (f64, f64)) {
    if p.template_lr > 0.0 && at.0.is_finite() && at.1.is_finite() {
        t.learn_template(window, p.template_lr, p.template_anchor);
    }
}

/// The bank's relative angles: every `step_deg` within `±range_deg` (the upright one alone
/// without R or when the turn probe reads the angle).
fn bank_angles(p: &LearnedParams) -> Vec<f64> {
    let r = &p.rotation.common;
    if !r.enabled || p.rotation.scoring == AngleScoring::Probe {
        return vec![0.0];
    }
    let half = if r.step_deg > 0.0 {
        (r.range_deg / r.step_deg).floor().max(0.0) as i64
    } else {
        0
    };
    let step = r.step_deg.to_radians();
    (-half..=half).map(|k| k as f64 * step).collect()
}

impl NanoTracker {
    /// Template features at each bank angle: a crop at `a0 − rel` shows the target turned by `rel`.
    fn template_bank(
        &mut self,
        frame: &Planar,
        region: &RotatedRect,
        angles: &[f64],
        fill: [f32; 3],
    ) -> Result<Vec<Array3<f32>>, TrackError> {
        let s_z = context_side(&self.params, region.w, region.h)
            .round()
            .max(1.0);
        let mut bank = Vec::with_capacity(angles.len());
        for &rel in angles {
            let spec = CropSpec {
                cx: region.cx,
                cy: region.cy,
                side: s_z,
                angle: region.angle - rel,
            };
            crop_into(
                frame.view(),
                &spec,
                fill,
                self.params.channels,
                &mut self.template_crop,
            );
            let z = self
                .runner
                .nets
                .template_features(self.template_crop.view())
                .map_err(backbone_err)?;
            debug_assert_eq!(z.dim(), (CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS));
            bank.push(z);
        }
        Ok(bank)
    }
}

impl Tracker for NanoTracker {
    fn initialize(&mut self, frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        if !target.is_valid() {
            return Err(TrackError::BadRegion(format!("{target:?}")));
        }
        check_frame(frame)?;
        // Without R the tracker is axis-aligned: start from the bounding box of the region.
        let region = if self.params.rotation.common.enabled {
            upright(target)
        } else {
            RotatedRect::from_rect(&target.bounding_rect())
        };
        let fill = channel_mean(frame.view());
        let bank_angles = bank_angles(&self.params);
        let bank = self.template_bank(frame, &region, &bank_angles, fill)?;
        let centre = Point::new(region.cx, region.cy);
        let d = self.params.displacement;
        let displacement = d.enabled.then(|| {
            let mut d = Displacement::new(d);
            d.reset(centre);
            d
        });
        if self.params.rotation.scoring == AngleScoring::Probe {
            self.buffers
                .probe
                .learn(frame, centre, region.w, region.h, region.angle);
        }
        let z = bank[bank_angles.iter().position(|a| a.abs() < 1e-9).unwrap_or(0)].clone();
        self.target = Some(Target {
            z_average: z.clone(),
            z,
            centre,
            w: region.w,
            h: region.h,
            angle: region.angle,
            turn_rate: 0.0,
            gate: rotation::TurnGate::default(),
            initial_angle: region.angle,
            elongation: elongation(region.w, region.h),
            angle_evidence: vec![0.0; bank.len()],
            bank,
            bank_angles,
            fill,
            displacement,
            lost_frames: 0,
        });
        Ok(Estimate::initial(region))
    }

    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError> {
        let mut t = self
            .target
            .take()
            .ok_or_else(|| TrackError::BadFrame("update before initialize".into()))?;
        if let Err(e) = check_frame(frame) {
            self.target = Some(t);
            return Err(e);
        }
        let t0 = Instant::now();
        let result = self.track(frame, &mut t);
        self.runner.times.update += t0.elapsed();
        self.target = Some(t);
        self.runner.times.frames += 1;
        result
    }
}
