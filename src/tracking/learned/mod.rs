//! The learned tracker: NanoTrack v2's pretrained Siamese networks ([`crate::backbone`]) with a
//! learned template and the paper's D, S and R consistencies as options.
//!
//! A frame is a fixed sequence of stages (`NanoTracker::track`): the crop geometry, the network
//! passes (search crops through the backbone, the head on the bank angles in use), the head's
//! maps decoded, R's angle pick, S's scale fusion, the decoded estimate, then D, the size update,
//! R's turn and the template update.

mod crop;
pub mod params;
mod passes;
mod rotation;
mod scoring;
mod target;

use std::path::{Path, PathBuf};
use std::time::Instant;

use ndarray::{Array2, Array3, ArrayView2};

pub use crop::{CropSpec, crop_into};
pub use params::{AngleScoring, ChannelOrder, LearnedParams};
pub use passes::StageTimes;

use passes::{Branch, HeadPass, Runner, SearchPasses, backbone_err, branch_job, head_job};
use rotation::{feature_turn, search_window};
use scoring::{Scored, argmax, grid_point, hanning, upright};
use target::Target;

use crate::backbone::network::{
    CHANNELS, EXEMPLAR, HeadOutput, INSTANCE, Networks, SCORE_CELLS, TEMPLATE_CELLS,
};
use crate::geometry::{Point, RotatedRect, wrap_angle};
use crate::imaging::{Planar, channel_mean};
use crate::tracking::consistency::{
    AngleCandidates, Displacement, fuse_maps, gaussian_weights, nearest_angles, search_centre,
};
use crate::tracking::sampling::{check_frame, clamp_to_frame};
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
}

/// The crop geometry of a frame: context and search sides, and the target in crop pixels.
struct Geometry {
    /// Search crop side (frame pixels).
    s_x: f64,
    /// Target size in template-crop pixels.
    tw: f64,
    th: f64,
    /// Frame pixels per search-crop pixel.
    crop_to_frame: f64,
    /// The target's centre and angle (crop offsets turn with it).
    centre: Point,
    angle: f64,
}

impl Geometry {
    /// The geometry of this frame's crops around `centre`.
    fn of(p: &LearnedParams, t: &Target, centre: Point) -> Self {
        let s_z = context_side(p, t.w, t.h);
        let s_x = s_z * INSTANCE as f64 / EXEMPLAR as f64;
        Self {
            s_x,
            tw: t.w * EXEMPLAR as f64 / s_z,
            th: t.h * EXEMPLAR as f64 / s_z,
            crop_to_frame: s_x / INSTANCE as f64,
            centre,
            angle: t.angle,
        }
    }

    /// Frame position of an offset `(dx, dy)` from the crop centre, in crop pixels times `scale`.
    fn to_frame(&self, dx: f64, dy: f64, scale: f64) -> Point {
        let (sa, ca) = self.angle.sin_cos();
        let (u, v) = (dx * scale, dy * scale);
        Point::new(
            self.centre.x + ca * u - sa * v,
            self.centre.y + sa * u + ca * v,
        )
    }
}

/// Context crop side `s_z = √(w_z·h_z)` for a target of size `w × h`.
fn context_side(p: &LearnedParams, w: f64, h: f64) -> f64 {
    let c = p.context * (w + h);
    ((w + c) * (h + c)).max(1.0).sqrt()
}

/// S's scales: index `i` searches (or hypothesises) a crop of side `s_x·step^(i − mid)`.
struct ScalePlan {
    count: usize,
    mid: f64,
    step: f64,
    /// The search crops' sides: the current size first, then S's other scales when they are
    /// passes of their own.
    sides: Vec<f64>,
}

impl ScalePlan {
    fn new(p: &LearnedParams, s_x: f64) -> Self {
        let s = &p.scale;
        let count = s.search.count.max(1);
        let mid = (count - 1) as f64 / 2.0;
        let mut plan = Self {
            count,
            mid,
            step: s.search.step,
            sides: vec![s_x],
        };
        if count > 1 && s.passes {
            let others: Vec<f64> = (0..count)
                .filter(|&i| !plan.is_mid(i))
                .map(|i| s_x * plan.factor(i))
                .collect();
            plan.sides.extend(others);
        }
        plan
    }

    fn factor(&self, i: usize) -> f64 {
        self.step.powf(i as f64 - self.mid)
    }

    fn is_mid(&self, i: usize) -> bool {
        (i as f64 - self.mid).abs() < 1e-9
    }
}

/// The bank angles the head runs on this frame.
struct HeadPlan {
    /// R may turn the target (R on, the initial region elongated enough).
    turning: bool,
    /// Bank indices, nearest the current angle first in angle order.
    angle_idx: Vec<usize>,
    /// Position of the upright template in `angle_idx`.
    upright: Option<usize>,
}

impl HeadPlan {
    fn new(p: &LearnedParams, t: &Target) -> Self {
        let r = &p.rotation;
        let turning = r.common.enabled && t.elongation >= r.min_elongation;
        // The nearest bank angles when the head ranks them, else the upright template alone.
        let n = if turning && r.scoring == AngleScoring::Head {
            r.common.per_frame
        } else {
            1
        };
        let angle_idx = nearest_angles(&t.bank_angles, 0.0, n.clamp(1, t.bank.len()));
        let upright = angle_idx
            .iter()
            .position(|&a| t.bank_angles[a].abs() < 1e-9);
        Self {
            turning,
            angle_idx,
            upright,
        }
    }

    /// The head passes: one per angle, with the box branch unless it borrows the upright one's.
    fn passes<'a>(&self, p: &LearnedParams, t: &'a Target) -> Vec<HeadPass<'a>> {
        self.angle_idx
            .iter()
            .enumerate()
            .map(|(i, &a)| HeadPass {
                z: t.template(a),
                boxes: !p.rotation.shared_boxes || self.upright.is_none_or(|u| u == i),
            })
            .collect()
    }
}

/// R's pick among the head-scored angles: the winning angle (index into the plan's angles), its
/// fused map, and the angles' updated evidence.
struct AnglePick {
    win: usize,
    map: Array2<f32>,
    evidence: Vec<f64>,
}

/// S's outcome: the fused map, the crop scale of the winning scale and its scored maps (None:
/// the winning angle's own).
struct ScalePick {
    map: Array2<f32>,
    factor: f64,
    scored: Option<Scored>,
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

/// The head outputs with a box branch each: borrowed from the upright template where the pass
/// ran only its classification branch. Also says which ones borrowed.
fn with_boxes(
    outs: Vec<passes::Head>,
    upright: Option<usize>,
) -> Result<(Vec<HeadOutput>, Vec<bool>), TrackError> {
    let shared = upright.and_then(|u| outs.get(u)).and_then(|h| h.1.clone());
    let mut borrowed = Vec::with_capacity(outs.len());
    let mut angle_outs = Vec::with_capacity(outs.len());
    for (cls, loc) in outs {
        borrowed.push(loc.is_none());
        let loc = loc
            .or_else(|| shared.clone())
            .ok_or_else(|| TrackError::Unavailable("missing box head output".into()))?;
        angle_outs.push(HeadOutput { cls, loc });
    }
    Ok((angle_outs, borrowed))
}

/// R with the head's maps: angles rank by their evidence (the moving average of their logit
/// margin over the upright template's at the windowed peaks, gated by the upright template's
/// confidence) less the rotation penalty; the candidates are fused around the best of them and
/// chosen by score per displacement, in score cells.
fn pick_angle(
    p: &LearnedParams,
    t: &Target,
    maps: &[Scored],
    plan: &HeadPlan,
    g: &Geometry,
) -> AnglePick {
    if maps.len() < 2 {
        return AnglePick {
            win: 0,
            map: maps[0].windowed.clone(),
            evidence: vec![0.0; maps.len()],
        };
    }
    let (peaks, evidence) = rotation::head_evidence(p, t, maps, &plan.angle_idx);
    let views: Vec<ArrayView2<f32>> = maps.iter().map(|m| m.windowed.view()).collect();
    // Candidate positions in score-map cells: `pick_candidate` floors the displacement at one
    // unit, so candidates on the previous cell or a neighbour compete on score alone.
    let cell = STRIDE * g.crop_to_frame;
    let cell = if cell.is_finite() && cell > 0.0 {
        cell
    } else {
        1.0
    };
    let mut fused_maps = Vec::new();
    let mut pick = AngleCandidates::with_capacity(maps.len());
    let previous = Point::new(g.centre.x / cell, g.centre.y / cell);
    let r = &p.rotation.common;
    let chosen = pick.choose(
        peaks.len(),
        |i| peaks[i],
        r.candidates,
        r.sigma,
        previous,
        |_, w| {
            let mut fused = Array2::zeros((SCORE_CELLS, SCORE_CELLS));
            fuse_maps(&views, w, &mut fused);
            let (row, col, v) = argmax(fused.view());
            let (dx, dy) = grid_point(row, col);
            let q = g.to_frame(dx, dy, g.crop_to_frame);
            fused_maps.push(fused);
            (Point::new(q.x / cell, q.y / cell), v as f64)
        },
    );
    let k = chosen.unwrap_or(0);
    AnglePick {
        win: pick.order[k],
        map: fused_maps.swap_remove(k),
        evidence,
    }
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
        Ok(Self {
            runner: Runner::new(nets, params.lanes),
            params,
            hann,
            target: None,
            template_crop: Array3::zeros((3, EXEMPLAR, EXEMPLAR)),
        })
    }

    /// Time spent per stage so far.
    pub fn stage_times(&self) -> StageTimes {
        self.runner.times
    }

    /// One update; `t` changes only after every network run succeeded.
    fn track(&mut self, frame: &Planar, t: &mut Target) -> Result<Estimate, TrackError> {
        let p = &self.params;
        let look = clamp_to_frame(search_centre(t.displacement.as_ref(), t.centre), frame);
        let g = Geometry::of(p, t, look);
        let scales = ScalePlan::new(p, g.s_x);
        let heads = HeadPlan::new(p, t);
        let fill = if p.fill_each_frame {
            channel_mean(frame.view())
        } else {
            t.fill
        };
        // Every backbone pass first (none depends on R's outcome), then the head passes.
        let passes = SearchPasses {
            frame,
            target: t,
            centre: look,
            sides: &scales.sides,
            channels: p.channels,
            fill,
        };
        let (mut features, outs) = self
            .runner
            .search_then_heads(&passes, &heads.passes(p, t))?;
        let x_scales = features.split_off(1);
        let tp = Instant::now();
        let (mut angle_outs, borrowed) = with_boxes(outs, heads.upright)?;
        let mut angle_maps: Vec<Scored> = angle_outs
            .iter()
            .map(|out| Scored::new(out, g.tw, g.th, p, &self.hann))
            .collect();
        self.runner.times.post += tp.elapsed();
        let tp = Instant::now();
        let mut angle = pick_angle(p, t, &angle_maps, &heads, &g);
        self.runner.times.post += tp.elapsed();
        let x = features
            .first()
            .ok_or_else(|| TrackError::Unavailable("missing search features".into()))?;
        if borrowed.get(angle.win) == Some(&true) {
            let z = t.template(heads.angle_idx[angle.win]);
            own_boxes(
                &mut self.runner,
                p,
                &self.hann,
                z,
                x,
                &g,
                &mut angle,
                &mut angle_outs,
                &mut angle_maps,
            )?;
        }
        let z = t.template(heads.angle_idx[angle.win]);
        let scale = fuse_scales(
            &mut self.runner,
            p,
            &self.hann,
            &scales,
            &g,
            z,
            &x_scales,
            &angle_outs[angle.win],
            std::mem::take(&mut angle.map),
        )?;
        let tp = Instant::now();
        let chosen = scale.scored.as_ref().unwrap_or(&angle_maps[angle.win]);
        let est = decode(p, &g, chosen, &scale.map, scale.factor);
        update_target(t, frame, &est);
        // The search features at the target, for R's feature scoring and the learned template.
        let by_features = heads.turning && p.rotation.scoring == AngleScoring::Features;
        let window = (by_features || p.template_lr > 0.0).then(|| search_window(x, est.at));
        if heads.turning {
            turn(p, t, window.as_ref(), &est, &g, &heads, &angle);
        }
        if let Some(w) = &window {
            learn_template(p, t, w, est.at);
        }
        self.runner.times.post += tp.elapsed();
        let region = RotatedRect::new(t.centre.x, t.centre.y, t.w, t.h, t.angle);
        Ok(Estimate {
            region,
            confidence: est.score,
            lost: false,
        })
    }
}

/// A winner scored with borrowed boxes gets its own, and its maps are made again with them.
#[allow(clippy::too_many_arguments)]
fn own_boxes(
    runner: &mut Runner,
    p: &LearnedParams,
    hann: &Array2<f32>,
    z: &Array3<f32>,
    x: &Array3<f32>,
    g: &Geometry,
    angle: &mut AnglePick,
    outs: &mut [HeadOutput],
    maps: &mut [Scored],
) -> Result<(), TrackError> {
    let loc = runner
        .on_lanes(&[Branch::Boxes], |w, &b| branch_job(w, z, x, b))?
        .pop()
        .ok_or_else(|| TrackError::Unavailable("missing box head output".into()))?;
    let tp = Instant::now();
    let win = angle.win;
    outs[win].loc = loc;
    maps[win] = Scored::new(&outs[win], g.tw, g.th, p, hann);
    let views: Vec<ArrayView2<f32>> = maps.iter().map(|m| m.windowed.view()).collect();
    let w = gaussian_weights(views.len(), win as f64, p.rotation.common.sigma);
    fuse_maps(&views, &w, &mut angle.map);
    runner.times.post += tp.elapsed();
    Ok(())
}

/// S: the other scales with the winning template (passes of their own, or size hypotheses on
/// the winning angle's head output), their maps fused with Gaussian weights centred on the best.
#[allow(clippy::too_many_arguments)]
fn fuse_scales(
    runner: &mut Runner,
    p: &LearnedParams,
    hann: &Array2<f32>,
    plan: &ScalePlan,
    g: &Geometry,
    z: &Array3<f32>,
    x_scales: &[Array3<f32>],
    angle_out: &HeadOutput,
    angle_map: Array2<f32>,
) -> Result<ScalePick, TrackError> {
    let n = plan.count;
    if n < 2 {
        return Ok(ScalePick {
            map: angle_map,
            factor: 1.0,
            scored: None,
        });
    }
    let s = &p.scale;
    let mut outs = if s.passes {
        runner.on_lanes(x_scales, |w, x| head_job(w, z, x))?
    } else {
        vec![angle_out.clone(); n - 1]
    }
    .into_iter();
    let tp = Instant::now();
    let mut maps: Vec<Array2<f32>> = Vec::with_capacity(n);
    let mut peaks = Vec::with_capacity(n);
    let mut scored: Vec<Option<Scored>> = Vec::with_capacity(n);
    for i in 0..n {
        if plan.is_mid(i) {
            maps.push(angle_map.clone());
            peaks.push(argmax(angle_map.view()).2 as f64);
            scored.push(None);
            continue;
        }
        let Some(out) = outs.next() else {
            return Err(TrackError::Unavailable("missing scale head output".into()));
        };
        let f = plan.factor(i);
        let sc = Scored::new(&out, g.tw / f, g.th / f, p, hann);
        peaks.push(argmax(sc.windowed.view()).2 as f64 * s.search.penalty);
        maps.push(sc.windowed.clone());
        scored.push(Some(sc));
    }
    let best = (0..n)
        .max_by(|&a, &b| peaks[a].total_cmp(&peaks[b]))
        .unwrap_or(0);
    let w = gaussian_weights(n, best as f64, s.search.sigma);
    let views: Vec<ArrayView2<f32>> = maps.iter().map(|m| m.view()).collect();
    let mut fused = Array2::zeros((SCORE_CELLS, SCORE_CELLS));
    fuse_maps(&views, &w, &mut fused);
    let mut pick = ScalePick {
        map: fused,
        factor: 1.0,
        scored: None,
    };
    if !plan.is_mid(best) {
        if s.passes {
            pick.factor = plan.step.powf(best as f64 - plan.mid);
        }
        pick.scored = scored.swap_remove(best);
    }
    runner.times.post += tp.elapsed();
    Ok(pick)
}

/// The estimate at the final map's peak, with the winning (scale, angle) boxes.
fn decode(
    p: &LearnedParams,
    g: &Geometry,
    sc: &Scored,
    map: &Array2<f32>,
    scale_factor: f64,
) -> Decoded {
    let (r, c, _) = argmax(map.view());
    let crop_scale = g.crop_to_frame * scale_factor;
    let (dx, dy) = (sc.boxes[[0, r, c]] as f64, sc.boxes[[1, r, c]] as f64);
    let score = sc.score[[r, c]] as f64;
    Decoded {
        centre: g.to_frame(dx, dy, crop_scale),
        w: sc.boxes[[2, r, c]] as f64 * crop_scale,
        h: sc.boxes[[3, r, c]] as f64 * crop_scale,
        score,
        lr: sc.penalty[[r, c]] as f64 * score * p.lr,
        at: (dx * scale_factor / STRIDE, dy * scale_factor / STRIDE),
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

/// R's turn: scored on the features at the new position (`window`), or the head-scored
/// winner's angle; damped, and the evidence of the angles in use kept.
fn turn(
    p: &LearnedParams,
    t: &mut Target,
    window: Option<&Array3<f32>>,
    est: &Decoded,
    g: &Geometry,
    heads: &HeadPlan,
    angle: &AnglePick,
) {
    let r = &p.rotation;
    let rel = match (r.scoring, window) {
        (AngleScoring::Features, Some(w)) if est.score >= r.min_score => {
            feature_turn(t, w, (g.tw / STRIDE, g.th / STRIDE), r)
        }
        (AngleScoring::Features, _) => 0.0,
        (AngleScoring::Head, _) => t.bank_angles[heads.angle_idx[angle.win]],
    };
    t.angle = wrap_angle(t.angle + r.common.damping * rel);
    for (i, &a) in heads.angle_idx.iter().enumerate() {
        t.angle_evidence[a] = angle.evidence[i];
    }
}

/// The learned template takes in `window`, the search features at the target's offset `at`.
fn learn_template(p: &LearnedParams, t: &mut Target, window: &Array3<f32>, at: (f64, f64)) {
    if p.template_lr > 0.0 && at.0.is_finite() && at.1.is_finite() {
        t.learn_template(window, p.template_lr, p.template_anchor);
    }
}

impl NanoTracker {
    /// The bank's relative angles: every `step_deg` within `±range_deg` (the upright one alone
    /// without R).
    fn bank_angles(&self) -> Vec<f64> {
        let r = &self.params.rotation.common;
        if !r.enabled {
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
        let bank_angles = self.bank_angles();
        let bank = self.template_bank(frame, &region, &bank_angles, fill)?;
        let centre = Point::new(region.cx, region.cy);
        let d = self.params.displacement;
        let displacement = d.enabled.then(|| {
            let mut d = Displacement::new(d);
            d.reset(centre);
            d
        });
        let z = bank[bank_angles.iter().position(|a| a.abs() < 1e-9).unwrap_or(0)].clone();
        self.target = Some(Target {
            z_average: z.clone(),
            z,
            centre,
            w: region.w,
            h: region.h,
            angle: region.angle,
            initial_angle: region.angle,
            elongation: region.w.max(region.h) / region.w.min(region.h).max(f64::MIN_POSITIVE),
            angle_evidence: vec![0.0; bank.len()],
            bank,
            bank_angles,
            fill,
            displacement,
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
