//! The NanoTrack v2 Siamese tracker on the learned networks, with the paper's D, S and R
//! consistencies as options (its parameters and presets: [`crate::tracking::nano`]).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ndarray::{Array2, Array3, ArrayView2};
use rayon::prelude::*;

use super::crop::{CropSpec, channel_mean, crop_into};
use super::network::{
    BackboneError, EXEMPLAR, HeadOutput, INSTANCE, Lane, Networks, SCORE_CELLS, TEMPLATE_CELLS,
};
use crate::geometry::{Point, RotatedRect};
use crate::imaging::Planar;
use crate::imaging::warp::{self, Border, Warp};
use crate::tracking::consistency::{
    Displacement, fuse_maps, gaussian_weights, nearest_angles, pick_candidate,
};
use crate::tracking::nano::{AngleScoring, ChannelOrder, NanoParams, RotationParams};
use crate::tracking::{Estimate, TrackError, Tracker};

/// Pixels of the search crop per score-map cell (the backbone's total stride).
pub const STRIDE: f64 = 16.0;
/// Environment variable naming the model directory when [`NanoParams::model_dir`] is unset.
pub const MODELS_ENV: &str = "ROTRACK_MODELS";
/// Sub-directory of a models root that holds the NanoTrack v2 files.
pub const NANO_SUBDIR: &str = "nanotrackv2";
/// Smallest target side kept by the size update (pixels).
const MIN_SIDE: f64 = 10.0;

/// Builds a [`NanoTracker`] (loads and optimises the networks).
pub fn build(params: &NanoParams) -> Result<Box<dyn Tracker>, TrackError> {
    Ok(Box::new(NanoTracker::new(params.clone())?))
}

/// Resolves the model directory: the parameter, else `ROTRACK_MODELS`, else the user cache (see
/// [`crate::models`]); an error says how to get files that are missing.
pub fn resolve_model_dir(param: Option<&Path>) -> Result<PathBuf, TrackError> {
    crate::models::resolve(&crate::models::nanotrack_v2(), param)
        .map_err(|e| TrackError::Unavailable(e.to_string()))
}

/// Accumulated time per stage since construction (for profiling). With several lanes the crop,
/// backbone and head times are summed over the lanes (work, not wall-clock); `update` is the
/// wall-clock time of the updates.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    pub frames: u64,
    pub crop: Duration,
    pub backbone: Duration,
    pub head: Duration,
    pub post: Duration,
    pub update: Duration,
    pub backbone_runs: u64,
    /// Head passes (classification branch runs: one per template and search pass evaluated).
    pub head_runs: u64,
    /// Box branch runs (fewer than `head_runs` with
    /// [`crate::tracking::nano::RotationParams::shared_boxes`]).
    pub box_runs: u64,
}

impl StageTimes {
    /// Adds `other` field by field.
    pub fn add(&mut self, other: &StageTimes) {
        self.frames += other.frames;
        self.crop += other.crop;
        self.backbone += other.backbone;
        self.head += other.head;
        self.post += other.post;
        self.update += other.update;
        self.backbone_runs += other.backbone_runs;
        self.head_runs += other.head_runs;
        self.box_runs += other.box_runs;
    }
}

/// A lane with its own search-crop buffer and the time it spent.
struct Worker<'a> {
    lane: &'a mut Lane,
    crop: &'a mut Array3<f32>,
    times: StageTimes,
}

/// One worker per lane, at most `jobs` of them (and at least one).
fn workers<'a>(
    lanes: &'a mut [Lane],
    crops: &'a mut [Array3<f32>],
    jobs: usize,
) -> Vec<Worker<'a>> {
    let mut workers: Vec<Worker> = lanes
        .iter_mut()
        .zip(crops.iter_mut())
        .map(|(lane, crop)| Worker {
            lane,
            crop,
            times: StageTimes::default(),
        })
        .collect();
    workers.truncate(jobs.max(1));
    workers
}

/// Runs `jobs` on the lanes, job `i` on lane `i mod L` (in job order within a lane), and returns
/// the results in job order. Each job only reads its inputs and its lane's reusable state, so the
/// results are the same for any lane count and any rayon pool size.
fn on_lanes<J: Sync, R: Send>(
    lanes: &mut [Lane],
    crops: &mut [Array3<f32>],
    times: &mut StageTimes,
    jobs: &[J],
    f: impl Fn(&mut Worker, &J) -> Result<R, BackboneError> + Sync,
) -> Result<Vec<R>, TrackError> {
    let mut workers = workers(lanes, crops, jobs.len());
    let n = workers.len();
    let run = |(l, w): (usize, &mut Worker)| -> Vec<(usize, Result<R, BackboneError>)> {
        (l..jobs.len())
            .step_by(n)
            .map(|i| (i, f(w, &jobs[i])))
            .collect()
    };
    let per_lane: Vec<Vec<(usize, Result<R, BackboneError>)>> = if n > 1 {
        workers.par_iter_mut().enumerate().map(run).collect()
    } else {
        workers.iter_mut().enumerate().map(run).collect()
    };
    for w in &workers {
        times.add(&w.times);
    }
    let mut out: Vec<Option<R>> = (0..jobs.len()).map(|_| None).collect();
    for (i, r) in per_lane.into_iter().flatten() {
        out[i] = Some(r.map_err(backbone_err)?);
    }
    out.into_iter()
        .map(|r| r.ok_or_else(|| TrackError::Unavailable("a network pass did not run".into())))
        .collect()
}

/// The search passes of one frame: crops of side `sides[i]` around the target, at its angle.
struct SearchPasses<'a> {
    frame: &'a Planar,
    target: &'a Target,
    sides: &'a [f64],
    channels: ChannelOrder,
    /// Crop padding (RGB order).
    fill: [f32; 3],
}

/// A head pass: a template, and whether its box branch runs too (else only the classification
/// branch, see [`crate::tracking::nano::RotationParams::shared_boxes`]).
struct HeadPass<'a> {
    z: &'a Array3<f32>,
    boxes: bool,
}

/// The head's outputs of one pass: class logits, and the boxes when they were computed.
type Head = (Array3<f32>, Option<Array3<f32>>);

/// Runs the search passes, then the head on each template of `zs` with the first pass's
/// features, on the lanes (see [`on_lanes`]): each template's classification branch and, if
/// asked for, its box branch are jobs of their own (they share only the inputs, so two lanes
/// run them at once). Returns the features per side and the head outputs per template, in order.
fn search_then_heads(
    lanes: &mut [Lane],
    crops: &mut [Array3<f32>],
    times: &mut StageTimes,
    passes: &SearchPasses,
    zs: &[HeadPass],
) -> Result<(Vec<Array3<f32>>, Vec<Head>), TrackError> {
    let features = on_lanes(lanes, crops, times, passes.sides, |w, &side| {
        search_job(
            w,
            passes.frame,
            passes.target,
            side,
            passes.channels,
            passes.fill,
        )
    })?;
    let x = features
        .first()
        .ok_or_else(|| TrackError::Unavailable("no search pass".into()))?;
    let branches: Vec<(usize, Branch)> = zs
        .iter()
        .enumerate()
        .flat_map(|(k, pass)| {
            let boxes = pass.boxes.then_some((k, Branch::Boxes));
            std::iter::once((k, Branch::Classes)).chain(boxes)
        })
        .collect();
    let outs = on_lanes(lanes, crops, times, &branches, |w, &(k, branch)| {
        branch_job(w, zs[k].z, x, branch)
    })?;
    let mut heads: Vec<Head> = Vec::with_capacity(zs.len());
    for ((_, branch), out) in branches.iter().zip(outs) {
        match branch {
            Branch::Classes => heads.push((out, None)),
            Branch::Boxes => {
                if let Some(h) = heads.last_mut() {
                    h.1 = Some(out);
                }
            }
        }
    }
    Ok((features, heads))
}

/// Crops the search region (side `side` frame pixels around the target, at its angle) into the
/// worker's buffer and runs the search backbone on it.
fn search_job(
    w: &mut Worker,
    frame: &Planar,
    t: &Target,
    side: f64,
    channels: ChannelOrder,
    fill: [f32; 3],
) -> Result<Array3<f32>, BackboneError> {
    let t0 = Instant::now();
    let spec = CropSpec {
        cx: t.centre.x,
        cy: t.centre.y,
        side,
        angle: t.angle,
    };
    crop_into(frame.view(), &spec, fill, channels, w.crop);
    let t1 = Instant::now();
    let x = w.lane.search_features(w.crop.view())?;
    w.times.crop += t1 - t0;
    w.times.backbone += t1.elapsed();
    w.times.backbone_runs += 1;
    Ok(x)
}

/// Runs the whole head (both branches) on one template/search pair.
fn head_job(w: &mut Worker, z: &Array3<f32>, x: &Array3<f32>) -> Result<HeadOutput, BackboneError> {
    Ok(HeadOutput {
        cls: branch_job(w, z, x, Branch::Classes)?,
        loc: branch_job(w, z, x, Branch::Boxes)?,
    })
}

/// One branch of the head: they share only the inputs (template and search features).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Branch {
    /// Class logits ([`HeadOutput::cls`]).
    Classes,
    /// Box distances ([`HeadOutput::loc`]).
    Boxes,
}

/// Runs one branch of the head on one template/search pair.
fn branch_job(
    w: &mut Worker,
    z: &Array3<f32>,
    x: &Array3<f32>,
    branch: Branch,
) -> Result<Array3<f32>, BackboneError> {
    let t0 = Instant::now();
    let out = match branch {
        Branch::Classes => {
            w.times.head_runs += 1;
            w.lane.classify(z.view(), x.view())
        }
        Branch::Boxes => {
            w.times.box_runs += 1;
            w.lane.boxes(z.view(), x.view())
        }
    };
    w.times.head += t0.elapsed();
    out
}

/// One evaluated (scale, angle) pair: the windowed score map and what decoding needs.
struct Scored {
    /// `penalty·score·(1−wi) + hann·wi`.
    windowed: Array2<f32>,
    /// Foreground probability.
    score: Array2<f32>,
    /// Foreground minus background logit (unlike the probability, not saturated near 1).
    margin: Array2<f32>,
    /// Scale/aspect penalty.
    penalty: Array2<f32>,
    /// Box per cell in search-crop pixels relative to the crop centre: (dx, dy, w, h).
    boxes: Array3<f32>,
}

/// The tracker state after initialisation.
struct Target {
    centre: Point,
    /// Size along the target's own axes (frame pixels).
    w: f64,
    h: f64,
    /// Current angle (radians; stays 0 without R).
    angle: f64,
    /// The angle at initialisation (radians).
    initial_angle: f64,
    /// Template features per bank angle (one entry without R).
    bank: Vec<Array3<f32>>,
    /// The upright template the head runs with: the bank's upright entry, or with
    /// [`NanoParams::template_lr`] its blend with `z_average`.
    z: Array3<f32>,
    /// Moving average of the search features at the estimates, on the template's grid.
    z_average: Array3<f32>,
    /// Relative angle of each bank entry (radians).
    bank_angles: Vec<f64>,
    /// R's accumulated margin of each bank entry over the upright one (see
    /// [`crate::tracking::nano::RotationParams::evidence_decay`]).
    angle_evidence: Vec<f64>,
    /// Per-channel mean of the first frame (crop padding).
    fill: [f32; 3],
    displacement: Option<Displacement>,
}

impl Target {
    /// The template the head runs with for bank entry `a` (the upright one is [`Target::z`]).
    fn template(&self, a: usize) -> &Array3<f32> {
        if self.bank_angles[a].abs() < 1e-9 {
            &self.z
        } else {
            &self.bank[a]
        }
    }

    /// Moves `z_average` towards this frame's features at the target, `window` (rate `lr`), and
    /// makes the head's template `anchor·z_0 + (1 − anchor)·z_average` (see
    /// [`NanoParams::template_lr`]).
    fn learn_template(&mut self, window: &Array3<f32>, lr: f64, anchor: f64) {
        if window.dim() != self.z.dim() || window.iter().any(|v| !v.is_finite()) {
            return;
        }
        let (lr, anchor) = (lr.clamp(0.0, 1.0) as f32, anchor.clamp(0.0, 1.0) as f32);
        self.z_average
            .zip_mut_with(window, |m, &w| *m = (1.0 - lr) * *m + lr * w);
        let up = self.bank_angles.iter().position(|a| a.abs() < 1e-9);
        let z0 = &self.bank[up.unwrap_or(0)];
        ndarray::Zip::from(&mut self.z)
            .and(z0)
            .and(&self.z_average)
            .for_each(|z, &z0, &m| *z = anchor * z0 + (1.0 - anchor) * m);
    }
}

/// NanoTrack v2 with optional D, S, R. See [`NanoParams`].
pub struct NanoTracker {
    params: NanoParams,
    nets: Networks,
    hann: Array2<f32>,
    target: Option<Target>,
    template_crop: Array3<f32>,
    /// One search-crop buffer per lane.
    search_crops: Vec<Array3<f32>>,
    times: StageTimes,
}

fn hanning(n: usize) -> Vec<f32> {
    if n < 2 {
        return vec![1.0; n];
    }
    (0..n)
        .map(|i| {
            (0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos()) as f32
        })
        .collect()
}

/// Offset `(x, y)` of score cell (row `r`, column `c`) from the search-crop centre, in crop pixels:
/// `((c − 8)·16, (r − 8)·16)`, so cell (8, 8) sits on the centre and the grid runs −128..=112.
fn grid_point(r: usize, c: usize) -> (f64, f64) {
    let half = (SCORE_CELLS / 2) as f64;
    ((c as f64 - half) * STRIDE, (r as f64 - half) * STRIDE)
}

/// Box `(cx, cy, w, h)` in crop pixels relative to the crop centre from the head's distances
/// `(l, t, r, b)` at cell (`row`, `col`): corners `(px − l, py − t)` and `(px + r, py + b)`.
fn decode_cell(row: usize, col: usize, ltrb: [f64; 4]) -> (f64, f64, f64, f64) {
    let (px, py) = grid_point(row, col);
    let (x1, y1, x2, y2) = (px - ltrb[0], py - ltrb[1], px + ltrb[2], py + ltrb[3]);
    ((x1 + x2) / 2.0, (y1 + y2) / 2.0, x2 - x1, y2 - y1)
}

/// `max(r, 1/r)`.
fn change(r: f64) -> f64 {
    if r > 0.0 && r.is_finite() {
        r.max(1.0 / r)
    } else {
        f64::INFINITY
    }
}

/// `√((w+p)(h+p))`, `p = (w+h)/2`.
fn padded_size(w: f64, h: f64) -> f64 {
    let p = (w + h) / 2.0;
    ((w + p) * (h + p)).max(0.0).sqrt()
}

fn argmax(map: ArrayView2<f32>) -> (usize, usize, f32) {
    let mut best = (0, 0, f32::NEG_INFINITY);
    for ((r, c), &v) in map.indexed_iter() {
        if v > best.2 {
            best = (r, c, v);
        }
    }
    best
}

/// The same box with the angle in `[−45°, 45°]`: a quarter turn more or less swaps `w` and `h`.
/// The networks were trained on upright images, and a VOT polygon of an axis-aligned box may
/// start at any corner (angle −90°, 180°, ...), which would show them the scene on its side.
fn upright(r: RotatedRect) -> RotatedRect {
    let quarter = std::f64::consts::FRAC_PI_2;
    let k = (r.angle / quarter).round();
    if !k.is_finite() {
        return r;
    }
    let (w, h) = if (k as i64) % 2 == 0 {
        (r.w, r.h)
    } else {
        (r.h, r.w)
    };
    RotatedRect::new(r.cx, r.cy, w, h, r.angle - k * quarter)
}

/// The search features `x` sampled on the template's grid around `at` (the target's offset from
/// the crop centre, in cells); taps outside the map read 0, and all of it when `at` is not finite.
fn search_window(x: &Array3<f32>, at: (f64, f64)) -> Array3<f32> {
    let n = TEMPLATE_CELLS;
    // Template cell (i, j) sits (j − n/2, i − n/2) cells from the target, which sits `at` from
    // search cell (SCORE_CELLS/2, SCORE_CELLS/2).
    let centre = (SCORE_CELLS / 2) as f64 - (n / 2) as f64 + (n as f64 - 1.0) / 2.0;
    let grid = Warp {
        cx: centre + at.0,
        cy: centre + at.1,
        angle: 0.0,
        scale: 1.0,
    };
    let mut window = Array3::<f32>::zeros((x.dim().0, n, n));
    warp::sample_into(x.view(), &grid, Border::Constant([0.0; 3]), &mut window);
    window
}

/// Cosine similarity of each bank template's features with `window`, the search features at the
/// target ([`search_window`]), cells weighted by a Gaussian of σ `focus` times the target's half
/// sides `size` (cells; 0: uniform).
fn feature_similarity(
    bank: &[Array3<f32>],
    window: &Array3<f32>,
    size: (f64, f64),
    focus: f64,
) -> Vec<f64> {
    let n = TEMPLATE_CELLS;
    let tmpl_half = (n / 2) as f64;
    let ch = window.dim().0;
    let weight = Array2::from_shape_fn((n, n), |(i, j)| {
        if focus <= 0.0 {
            return 1.0f64;
        }
        let (sx, sy) = (
            (focus * size.0 / 2.0).max(1e-3),
            (focus * size.1 / 2.0).max(1e-3),
        );
        let (dx, dy) = (j as f64 - tmpl_half, i as f64 - tmpl_half);
        (-0.5 * (dx * dx / (sx * sx) + dy * dy / (sy * sy))).exp()
    });
    let cosine = |z: &Array3<f32>| -> f64 {
        if z.dim() != window.dim() {
            return 0.0;
        }
        let (mut zw, mut zz, mut ww) = (0.0f64, 0.0f64, 0.0f64);
        for c in 0..ch {
            for i in 0..n {
                for j in 0..n {
                    let (a, b, g) = (
                        z[[c, i, j]] as f64,
                        window[[c, i, j]] as f64,
                        weight[[i, j]],
                    );
                    zw += g * a * b;
                    zz += g * a * a;
                    ww += g * b * b;
                }
            }
        }
        let d = (zz * ww).sqrt();
        if d > 0.0 && d.is_finite() {
            zw / d
        } else {
            0.0
        }
    };
    bank.iter().map(cosine).collect()
}

/// A rotated bank entry's R evidence after this frame: the moving average (memory `decay`,
/// clamped to 0..=1; 0 keeps this frame alone) of its lead over the upright template (a
/// non-finite lead counts as none). See [`crate::tracking::nano::RotationParams::evidence_decay`].
fn updated_evidence(previous: f64, lead: f64, decay: f64) -> f64 {
    let decay = decay.clamp(0.0, 1.0);
    let lead = if lead.is_finite() { lead } else { 0.0 };
    decay * previous + (1.0 - decay) * lead
}

/// R's turn scored on the features ([`AngleScoring::Features`]): the bank's similarities at the
/// target's offset `at` (cells, size `size` in cells) ranked by [`evidence_turn`], the margin held
/// against turns away from the initial angle when `free_return` is set.
fn feature_turn(t: &mut Target, window: &Array3<f32>, size: (f64, f64), r: &RotationParams) -> f64 {
    let sim = feature_similarity(&t.bank, window, size, r.feature_focus);
    let (now, a0) = (t.angle, t.initial_angle);
    let off = |a: f64| crate::geometry::wrap_angle(a - a0).abs();
    let away = |rel: f64| !r.free_return || off(now + rel) > off(now);
    let (margin, decay) = (r.feature_margin, r.evidence_decay);
    evidence_turn(
        &sim,
        &t.bank_angles,
        &mut t.angle_evidence,
        margin,
        decay,
        away,
    )
}

/// R's turn from the bank's similarities `sim` (upright entry: relative angle 0): each rotated
/// entry's evidence is the moving average (memory `decay`) of its lead over the upright one, and
/// the entry with the most evidence beyond `margin` wins (0 when none has).
fn evidence_turn(
    sim: &[f64],
    angles: &[f64],
    evidence: &mut [f64],
    margin: f64,
    decay: f64,
    away: impl Fn(f64) -> bool,
) -> f64 {
    let Some(up) = angles.iter().position(|a| a.abs() < 1e-9) else {
        return 0.0;
    };
    let mut best = (0.0, 0.0);
    for ((&s, &a), e) in sim.iter().zip(angles).zip(evidence.iter_mut()) {
        if a.abs() < 1e-9 {
            *e = 0.0;
            continue;
        }
        *e = updated_evidence(*e, s - sim[up], decay);
        let m = if away(a) { margin } else { 0.0 };
        if *e - m > best.1 {
            best = (a, *e - m);
        }
    }
    best.0
}

fn backbone_err(e: super::network::BackboneError) -> TrackError {
    TrackError::Unavailable(e.to_string())
}

impl NanoTracker {
    /// Loads the networks named by `params` (see [`resolve_model_dir`]).
    pub fn new(params: NanoParams) -> Result<Self, TrackError> {
        let dir = resolve_model_dir(params.model_dir.as_deref())?;
        let mut nets = Networks::load(&dir).map_err(backbone_err)?;
        let lanes = params.lanes.max(1);
        nets.set_lanes(lanes);
        nets.set_split(lanes > 1);
        let h = hanning(SCORE_CELLS);
        let power = params.window_power as f32;
        let hann = Array2::from_shape_fn((SCORE_CELLS, SCORE_CELLS), |(i, j)| {
            let v = (h[i] * h[j]).powf(power);
            if v.is_finite() { v } else { 0.0 }
        });
        Ok(Self {
            params,
            nets,
            hann,
            target: None,
            template_crop: Array3::zeros((3, EXEMPLAR, EXEMPLAR)),
            search_crops: (0..lanes)
                .map(|_| Array3::zeros((3, INSTANCE, INSTANCE)))
                .collect(),
            times: StageTimes::default(),
        })
    }

    /// Time spent per stage so far.
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    /// Context crop side `s_z = √(w_z·h_z)` for a target of size `w × h`.
    fn context_side(&self, w: f64, h: f64) -> f64 {
        let c = self.params.context * (w + h);
        ((w + c) * (h + c)).max(1.0).sqrt()
    }

    /// Decodes one head output into scores, penalties and boxes for a target of crop size `tw × th`.
    fn score(&self, out: &HeadOutput, tw: f64, th: f64) -> Scored {
        let n = SCORE_CELLS;
        let mut scored = Scored {
            windowed: Array2::zeros((n, n)),
            score: Array2::zeros((n, n)),
            margin: Array2::zeros((n, n)),
            penalty: Array2::zeros((n, n)),
            boxes: Array3::zeros((4, n, n)),
        };
        let target_sz = padded_size(tw, th);
        let target_ratio = tw / th.max(1e-9);
        let (k, wi) = (self.params.penalty_k, self.params.window_influence as f32);
        for r in 0..n {
            for c in 0..n {
                let s = 1.0 / (1.0 + (out.cls[[0, r, c]] - out.cls[[1, r, c]]).exp());
                let ltrb = [0, 1, 2, 3].map(|k| out.loc[[k, r, c]] as f64);
                let (bx, by, w, h) = decode_cell(r, c, ltrb);
                let sc = change(padded_size(w, h) / target_sz);
                let rc = change(target_ratio / (w / h));
                let pen = if (sc * rc).is_finite() {
                    (-(sc * rc - 1.0) * k).exp()
                } else {
                    0.0
                } as f32;
                let s = if s.is_finite() { s } else { 0.0 };
                scored.score[[r, c]] = s;
                let m = out.cls[[1, r, c]] - out.cls[[0, r, c]];
                scored.margin[[r, c]] = if m.is_finite() { m } else { f32::NEG_INFINITY };
                scored.penalty[[r, c]] = pen;
                scored.windowed[[r, c]] = pen * s * (1.0 - wi) + self.hann[[r, c]] * wi;
                scored.boxes[[0, r, c]] = bx as f32;
                scored.boxes[[1, r, c]] = by as f32;
                scored.boxes[[2, r, c]] = w as f32;
                scored.boxes[[3, r, c]] = h as f32;
            }
        }
        scored
    }

    /// Runs `jobs` on the lanes (see [`on_lanes`]).
    fn on_lanes<J: Sync, R: Send>(
        &mut self,
        jobs: &[J],
        f: impl Fn(&mut Worker, &J) -> Result<R, BackboneError> + Sync,
    ) -> Result<Vec<R>, TrackError> {
        on_lanes(
            self.nets.lanes_mut(),
            &mut self.search_crops,
            &mut self.times,
            jobs,
            f,
        )
    }

    /// One update; `t` changes only after every network run succeeded.
    fn track(&mut self, frame: &Planar, t: &mut Target) -> Result<Estimate, TrackError> {
        let p = self.params.clone();
        let s_z = self.context_side(t.w, t.h);
        let s_x = s_z * INSTANCE as f64 / EXEMPLAR as f64;
        let (tw, th) = (t.w * EXEMPLAR as f64 / s_z, t.h * EXEMPLAR as f64 / s_z);

        // Every backbone pass first (none depends on R's outcome): the current size, then S's other
        // scales. Scale index i searches a crop of side s_x·step^(i − mid).
        let n_scales = p.scales.count.max(1);
        let mid = (n_scales - 1) as f64 / 2.0;
        let other_scales: Vec<usize> = if n_scales > 1 && p.scales.passes {
            (0..n_scales)
                .filter(|&i| (i as f64 - mid).abs() >= 1e-9)
                .collect()
        } else {
            Vec::new()
        };
        let factor = |i: usize| p.scales.step.powf(i as f64 - mid);
        let sides: Vec<f64> = std::iter::once(s_x)
            .chain(other_scales.iter().map(|&i| s_x * factor(i)))
            .collect();
        let channels = p.channels;
        let fill = if p.fill_each_frame {
            channel_mean(frame.view())
        } else {
            t.fill
        };
        let target: &Target = t;
        // Middle scale: every angle of the bank in use. Its head passes start as soon as the middle
        // search pass is done, while other lanes may still run S's backbone passes.
        // Head passes per frame: the nearest bank angles when the head ranks them, else (no R, or
        // R scored on the features) the upright template alone.
        let turning =
            p.rotation.enabled && t.w.max(t.h) >= p.rotation.min_elongation * t.w.min(t.h);
        let head_angles = if turning && p.rotation.scoring == AngleScoring::Head {
            p.rotation.per_frame
        } else {
            1
        };
        let angle_idx = nearest_angles(&t.bank_angles, 0.0, head_angles.clamp(1, t.bank.len()));
        let upright = angle_idx
            .iter()
            .position(|&a| target.bank_angles[a].abs() < 1e-9);
        let zs: Vec<HeadPass> = angle_idx
            .iter()
            .enumerate()
            .map(|(i, &a)| HeadPass {
                z: target.template(a),
                boxes: !p.rotation.shared_boxes || upright.is_none_or(|u| u == i),
            })
            .collect();
        let (mut features, outs) = search_then_heads(
            self.nets.lanes_mut(),
            &mut self.search_crops,
            &mut self.times,
            &SearchPasses {
                frame,
                target,
                sides: &sides,
                channels,
                fill,
            },
            &zs,
        )?;
        let x_scales = features.split_off(1);
        let tp = Instant::now();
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
        let mut angle_maps: Vec<Scored> = angle_outs
            .iter()
            .map(|out| self.score(out, tw, th))
            .collect();
        self.times.post += tp.elapsed();

        // R: candidates from Gaussian-averaged angle maps centred on the best few maps.
        let tp = Instant::now();
        let crop_to_frame = s_x / INSTANCE as f64;
        let (sa, ca) = t.angle.sin_cos();
        let to_frame = |dx: f64, dy: f64, scale: f64| {
            let (u, v) = (dx * scale, dy * scale);
            Point::new(t.centre.x + ca * u - sa * v, t.centre.y + sa * u + ca * v)
        };
        let (mut win_angle, mut win_map) = (0usize, angle_maps[0].windowed.clone());
        let mut angle_evidence = vec![0.0; angle_maps.len()];
        if angle_maps.len() > 1 {
            // Angles rank by the logit margin at their windowed peak (the probabilities saturate and
            // tie), the rotated templates' lowered by `rotation.penalty`.
            let rotated = |i: usize| t.bank_angles[angle_idx[i]].abs() > 1e-9;
            let angle_penalty = |i: usize| {
                if rotated(i) { p.rotation.penalty } else { 0.0 }
            };
            let windowed_peaks: Vec<(usize, usize)> = angle_maps
                .iter()
                .map(|m| {
                    let (r, c, _) = argmax(m.windowed.view());
                    (r, c)
                })
                .collect();
            let margins: Vec<f64> = angle_maps
                .iter()
                .zip(&windowed_peaks)
                .map(|(m, &at)| m.margin[at] as f64)
                .collect();
            // Evidence per bank angle: an exponential moving average (memory
            // `rotation.evidence_decay`, 0: this frame alone) of its margin over the upright
            // template's. The upright entry stays 0.
            let upright = (0..angle_maps.len()).find(|&i| !rotated(i));
            let upright_margin = upright.map_or(0.0, |i| margins[i]);
            // Below `rotation.min_score` (the upright template's probability at its windowed
            // peak) the angle holds and its evidence is left as it was.
            let confident = upright.is_none_or(|i| {
                angle_maps[i].score[windowed_peaks[i]] as f64 >= p.rotation.min_score
            });
            let decay = p.rotation.evidence_decay;
            let mut evidence = vec![0.0; angle_maps.len()];
            for (i, &a) in angle_idx.iter().enumerate() {
                if !confident {
                    evidence[i] = t.angle_evidence[a];
                } else if rotated(i) {
                    let lead = margins[i] - upright_margin;
                    evidence[i] = updated_evidence(t.angle_evidence[a], lead, decay);
                }
            }
            let peaks: Vec<f64> = (0..angle_maps.len())
                .map(|i| match (confident, rotated(i)) {
                    (false, true) => f64::NEG_INFINITY,
                    (false, false) => 0.0,
                    _ => evidence[i] - angle_penalty(i),
                })
                .collect();
            angle_evidence = evidence;
            let mut order: Vec<usize> = (0..angle_maps.len()).collect();
            order.sort_by(|&a, &b| peaks[b].total_cmp(&peaks[a]));
            order.truncate(p.rotation.candidates.max(1));
            let views: Vec<ArrayView2<f32>> =
                angle_maps.iter().map(|m| m.windowed.view()).collect();
            // Candidate positions in score-map cells: `pick_candidate` floors the displacement at one
            // unit, so candidates on the previous cell or a neighbour compete on score alone (in
            // pixels, the one whose grid point happens to sit on the previous centre wins ~16-fold).
            let cell = STRIDE * crop_to_frame;
            let cell = if cell.is_finite() && cell > 0.0 {
                cell
            } else {
                1.0
            };
            let mut candidates = Vec::with_capacity(order.len());
            let mut fused_maps = Vec::with_capacity(order.len());
            for &m in &order {
                let w = gaussian_weights(views.len(), m as f64, p.rotation.sigma);
                let mut fused = Array2::zeros((SCORE_CELLS, SCORE_CELLS));
                fuse_maps(&views, &w, &mut fused);
                let (r, c, v) = argmax(fused.view());
                let (dx, dy) = grid_point(r, c);
                let q = to_frame(dx, dy, crop_to_frame);
                candidates.push((Point::new(q.x / cell, q.y / cell), v as f64));
                fused_maps.push(fused);
            }
            let previous = Point::new(t.centre.x / cell, t.centre.y / cell);
            let k = pick_candidate(&candidates, previous).min(order.len() - 1);
            win_angle = order[k];
            win_map = fused_maps.swap_remove(k);
        }
        self.times.post += tp.elapsed();
        // A winner scored with borrowed boxes gets its own, and its maps are made again with them.
        if borrowed.get(win_angle) == Some(&true) {
            let z = t.template(angle_idx[win_angle]);
            let x = features
                .first()
                .ok_or_else(|| TrackError::Unavailable("missing search features".into()))?;
            let loc = self
                .on_lanes(&[Branch::Boxes], |w, &b| branch_job(w, z, x, b))?
                .pop()
                .ok_or_else(|| TrackError::Unavailable("missing box head output".into()))?;
            let tp = Instant::now();
            angle_outs[win_angle].loc = loc;
            angle_maps[win_angle] = self.score(&angle_outs[win_angle], tw, th);
            let views: Vec<ArrayView2<f32>> =
                angle_maps.iter().map(|m| m.windowed.view()).collect();
            let w = gaussian_weights(views.len(), win_angle as f64, p.rotation.sigma);
            fuse_maps(&views, &w, &mut win_map);
            self.times.post += tp.elapsed();
        }

        // S: other scales with the winning template; Gaussian fusion centred on the best scale.
        // With `scales.passes` off, the scales are size hypotheses: the winning angle's head output
        // rescored (penalty) for a target `step^k` times the current size; boxes stay in the one crop.
        let mut scale_factor = 1.0;
        let mut win_scored_idx: Option<usize> = None;
        let mut scale_scored: Vec<Option<Scored>> = Vec::new();
        if n_scales > 1 {
            let n = n_scales;
            let z = t.template(angle_idx[win_angle]);
            let mut outs = if p.scales.passes {
                self.on_lanes(&x_scales, |w, x| head_job(w, z, x))?
            } else {
                let out = angle_outs
                    .get(win_angle)
                    .ok_or_else(|| TrackError::Unavailable("missing angle head output".into()))?;
                vec![out.clone(); n - 1]
            }
            .into_iter();
            let tp = Instant::now();
            let mut maps: Vec<Array2<f32>> = Vec::with_capacity(n);
            let mut peaks = Vec::with_capacity(n);
            for i in 0..n {
                let f = factor(i);
                if (i as f64 - mid).abs() < 1e-9 {
                    maps.push(win_map.clone());
                    peaks.push(argmax(win_map.view()).2 as f64);
                    scale_scored.push(None);
                    continue;
                }
                let Some(out) = outs.next() else {
                    return Err(TrackError::Unavailable("missing scale head output".into()));
                };
                let sc = self.score(&out, tw / f, th / f);
                peaks.push(argmax(sc.windowed.view()).2 as f64 * p.scales.penalty);
                maps.push(sc.windowed.clone());
                scale_scored.push(Some(sc));
            }
            let best = (0..n)
                .max_by(|&a, &b| peaks[a].total_cmp(&peaks[b]))
                .unwrap_or(0);
            let w = gaussian_weights(n, best as f64, p.scales.sigma);
            let views: Vec<ArrayView2<f32>> = maps.iter().map(|m| m.view()).collect();
            let mut fused = Array2::zeros((SCORE_CELLS, SCORE_CELLS));
            fuse_maps(&views, &w, &mut fused);
            win_map = fused;
            if (best as f64 - mid).abs() > 1e-9 {
                if p.scales.passes {
                    scale_factor = p.scales.step.powf(best as f64 - mid);
                }
                win_scored_idx = Some(best);
            }
            self.times.post += tp.elapsed();
        }

        // Decode at the winning cell of the final map, with the winning (scale, angle) boxes.
        let tp = Instant::now();
        let (r, c, _) = argmax(win_map.view());
        let sc = win_scored_idx
            .and_then(|i| scale_scored[i].as_ref())
            .unwrap_or(&angle_maps[win_angle]);
        let crop_scale = crop_to_frame * scale_factor;
        let (dx, dy) = (sc.boxes[[0, r, c]] as f64, sc.boxes[[1, r, c]] as f64);
        let (bw, bh) = (
            sc.boxes[[2, r, c]] as f64 * crop_scale,
            sc.boxes[[3, r, c]] as f64 * crop_scale,
        );
        let score = sc.score[[r, c]] as f64;
        let lr = sc.penalty[[r, c]] as f64 * score * p.lr;
        let mut centre = to_frame(dx, dy, crop_scale);
        if let Some(d) = t.displacement.as_mut() {
            centre = d.apply(centre);
        }
        let (fh, fw) = (frame.dim().1 as f64, frame.dim().2 as f64);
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
        // The search features at the target's offset in the middle pass's map (cells from its
        // centre), for R's feature scoring and the learned template.
        let x = features
            .first()
            .ok_or_else(|| TrackError::Unavailable("missing search features".into()))?;
        let at = (dx * scale_factor / STRIDE, dy * scale_factor / STRIDE);
        let by_features = turning && p.rotation.scoring == AngleScoring::Features;
        let window = (by_features || p.template_lr > 0.0).then(|| search_window(x, at));
        if turning {
            let rel = match (p.rotation.scoring, &window) {
                (AngleScoring::Features, Some(w)) if score >= p.rotation.min_score => {
                    feature_turn(t, w, (tw / STRIDE, th / STRIDE), &p.rotation)
                }
                (AngleScoring::Features, _) => 0.0,
                (AngleScoring::Head, _) => t.bank_angles[angle_idx[win_angle]],
            };
            t.angle = crate::geometry::wrap_angle(t.angle + p.rotation.angle_lr * rel);
            for (i, &a) in angle_idx.iter().enumerate() {
                t.angle_evidence[a] = angle_evidence[i];
            }
        }
        if let Some(w) =
            window.filter(|_| p.template_lr > 0.0 && at.0.is_finite() && at.1.is_finite())
        {
            t.learn_template(&w, p.template_lr, p.template_anchor);
        }
        self.times.post += tp.elapsed();
        let region = RotatedRect::new(t.centre.x, t.centre.y, t.w, t.h, t.angle);
        Ok(Estimate {
            region,
            confidence: score,
            lost: false,
        })
    }
}

impl Tracker for NanoTracker {
    fn initialize(&mut self, frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        if !target.is_valid() {
            return Err(TrackError::BadRegion(format!("{target:?}")));
        }
        let (c, h, w) = frame.dim();
        if c == 0 || h == 0 || w == 0 {
            return Err(TrackError::BadFrame(format!("empty frame {c}×{h}×{w}")));
        }
        // Without R the tracker is axis-aligned: start from the bounding box of the region.
        let region = if self.params.rotation.enabled {
            upright(target)
        } else {
            RotatedRect::from_rect(&target.bounding_rect())
        };
        let fill = channel_mean(frame.view());
        let s_z = self.context_side(region.w, region.h).round().max(1.0);
        let r = &self.params.rotation;
        let step = r.step_deg.to_radians();
        let bank_angles: Vec<f64> = if r.enabled {
            (-(r.half_bank as i64)..=r.half_bank as i64)
                .map(|k| k as f64 * step)
                .collect()
        } else {
            vec![0.0]
        };
        let mut bank = Vec::with_capacity(bank_angles.len());
        for &rel in &bank_angles {
            // A crop at angle a0 − rel shows the target rotated by +rel.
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
                .nets
                .template_features(self.template_crop.view())
                .map_err(backbone_err)?;
            debug_assert_eq!(
                z.dim(),
                (super::network::CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS)
            );
            bank.push(z);
        }
        let centre = Point::new(region.cx, region.cy);
        let displacement = self.params.displacement.map(|dp| {
            let mut d = Displacement::new(dp);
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
            angle_evidence: vec![0.0; bank.len()],
            bank,
            bank_angles,
            fill,
            displacement,
        });
        Ok(Estimate {
            region,
            confidence: 1.0,
            lost: false,
        })
    }

    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError> {
        let t = self
            .target
            .take()
            .ok_or_else(|| TrackError::BadFrame("update before initialize".into()))?;
        let (c, h, w) = frame.dim();
        if c == 0 || h == 0 || w == 0 {
            self.target = Some(t);
            return Err(TrackError::BadFrame(format!("empty frame {c}×{h}×{w}")));
        }
        let mut t = t;
        let t0 = Instant::now();
        let result = self.track(frame, &mut t);
        self.times.update += t0.elapsed();
        self.target = Some(t);
        self.times.frames += 1;
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A target whose bank holds `z0` upright and `rotated` at +10°.
    fn bank_target(z0: Array3<f32>, rotated: Array3<f32>) -> Target {
        Target {
            z: z0.clone(),
            z_average: z0.clone(),
            centre: Point::new(0.0, 0.0),
            w: 10.0,
            h: 10.0,
            angle: 0.0,
            initial_angle: 0.0,
            bank: vec![z0, rotated],
            bank_angles: vec![0.0, 10f64.to_radians()],
            angle_evidence: vec![0.0; 2],
            fill: [0.0; 3],
            displacement: None,
        }
    }

    #[test]
    fn learned_template_blends_the_first_template_with_the_moving_average() {
        let dim = (2, TEMPLATE_CELLS, TEMPLATE_CELLS);
        let mut t = bank_target(Array3::from_elem(dim, 1.0), Array3::from_elem(dim, 7.0));
        let seen = Array3::from_elem(dim, 3.0);
        // Rate 0.5: the average moves 1 -> 2 -> 2.5; anchor 0.25 keeps a quarter of z_0 = 1.
        t.learn_template(&seen, 0.5, 0.25);
        assert!(t.z.iter().all(|&v| (v - (0.25 + 0.75 * 2.0)).abs() < 1e-6));
        t.learn_template(&seen, 0.5, 0.25);
        assert!(t.z.iter().all(|&v| (v - (0.25 + 0.75 * 2.5)).abs() < 1e-6));
        // The head runs with the learned template upright, the bank's own entry otherwise.
        assert_eq!(t.template(0), &t.z);
        assert!(t.template(1).iter().all(|&v| v == 7.0));
        assert!(t.bank[0].iter().all(|&v| v == 1.0), "z_0 itself stays");
        // A window with a non-finite value or of the wrong shape is ignored.
        let before = t.z.clone();
        let mut bad = seen.clone();
        bad[[1, 2, 3]] = f32::NAN;
        t.learn_template(&bad, 0.5, 0.25);
        t.learn_template(&Array3::from_elem((2, 3, 3), 3.0), 0.5, 0.25);
        assert_eq!(t.z, before);
    }

    #[test]
    fn feature_similarity_samples_the_template_grid_at_fractional_offsets() {
        // Search features linear in the column: bilinear sampling is exact, so the template
        // equal to the window half a cell right of the centre scores 1.
        let x = Array3::from_shape_fn((2, SCORE_CELLS, SCORE_CELLS), |(c, _, q)| {
            (q + 1) as f32 * (c + 1) as f32
        });
        let n = TEMPLATE_CELLS;
        let half = (SCORE_CELLS / 2) as f64;
        let aligned = Array3::from_shape_fn((2, n, n), |(c, _, j)| {
            ((half + 0.5 + j as f64 - (n / 2) as f64) + 1.0) as f32 * (c + 1) as f32
        });
        let other = Array3::from_shape_fn((2, n, n), |(c, i, _)| (i + 1) as f32 * (2 - c) as f32);
        let window = search_window(&x, (0.5, 0.0));
        assert!(
            window
                .iter()
                .zip(&aligned)
                .all(|(a, b)| (a - b).abs() < 1e-4)
        );
        let bank = [other, aligned];
        for focus in [0.0, 1.0] {
            let sim = feature_similarity(&bank, &window, (4.0, 3.0), focus);
            assert!((sim[1] - 1.0).abs() < 1e-6, "{sim:?}");
            assert!(sim[0] < 0.99, "{sim:?}");
        }
        let nowhere = search_window(&x, (f64::NAN, 0.0));
        let sim = feature_similarity(&bank, &nowhere, (4.0, 3.0), 1.0);
        assert_eq!(sim, vec![0.0, 0.0]);
    }

    #[test]
    fn evidence_turn_needs_a_lead_beyond_the_margin_unless_turning_back() {
        let angles = [-0.2, 0.0, 0.2];
        let away = |_: f64| true;
        let back = |rel: f64| rel > 0.0;
        // (similarities per frame, memory, turns count as away unless `back`, expected turns).
        type Case<'a> = (&'a [[f64; 3]], f64, bool, &'a [f64]);
        let cases: [Case; 4] = [
            (&[[0.5, 0.5, 0.54]], 0.0, false, &[0.0]),
            (&[[0.5, 0.5, 0.56]], 0.0, false, &[0.2]),
            // With memory 0.5 a lead of 0.08 must last two frames: 0.04, then 0.06.
            (
                &[[0.58, 0.5, 0.5], [0.58, 0.5, 0.5]],
                0.5,
                false,
                &[0.0, -0.2],
            ),
            // A turn that is not "away" needs no margin.
            (
                &[[0.51, 0.5, 0.5], [0.5, 0.5, 0.5]],
                0.0,
                true,
                &[-0.2, 0.0],
            ),
        ];
        for (frames, decay, free, expected) in cases {
            let mut ev = [0.0; 3];
            for (sim, &want) in frames.iter().zip(expected) {
                let turn = if free {
                    evidence_turn(sim, &angles, &mut ev, 0.05, decay, back)
                } else {
                    evidence_turn(sim, &angles, &mut ev, 0.05, decay, away)
                };
                assert_eq!(turn, want, "{frames:?}, memory {decay}");
                assert_eq!(ev[1], 0.0);
            }
        }
    }

    #[test]
    fn grid_and_box_decoding_follow_the_centre_offset_convention() {
        assert_eq!(grid_point(8, 8), (0.0, 0.0));
        assert_eq!(grid_point(0, 0), (-128.0, -128.0));
        assert_eq!(grid_point(15, 15), (112.0, 112.0));
        // Row 2, column 10: grid point (32, −96); l, t, r, b = 10, 20, 30, 40 give corners
        // (22, −116) and (62, −56).
        assert_eq!(
            decode_cell(2, 10, [10.0, 20.0, 30.0, 40.0]),
            (42.0, -86.0, 40.0, 60.0)
        );
    }

    #[test]
    fn upright_turns_quarter_turned_boxes_back_and_swaps_sides() {
        let d = std::f64::consts::PI / 180.0;
        for (angle, w, h, want_angle) in [
            (-90.0, 20.0, 50.0, 0.0),
            (90.0, 20.0, 50.0, 0.0),
            (180.0, 20.0, 50.0, 0.0),
            (-100.0, 20.0, 50.0, -10.0),
            (30.0, 20.0, 50.0, 30.0),
            (60.0, 20.0, 50.0, -30.0),
        ] {
            let r = upright(RotatedRect::new(100.0, 80.0, w, h, angle * d));
            assert!(
                (r.angle - want_angle * d).abs() < 1e-9,
                "{angle}: got {}",
                r.angle / d
            );
            assert_eq!((r.cx, r.cy), (100.0, 80.0));
            // Same box: the corner set is unchanged (up to order).
            let before = RotatedRect::new(100.0, 80.0, w, h, angle * d).corners();
            for p in r.corners() {
                assert!(
                    before.iter().any(|q| (q.x - p.x).hypot(q.y - p.y) < 1e-9),
                    "{angle}: corner {p:?}"
                );
            }
        }
    }
}
