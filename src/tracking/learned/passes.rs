//! Network passes of one frame: search crops through the backbone, then head branches, spread
//! over the network lanes in a fixed job order (the results do not depend on the lane count).

use std::time::{Duration, Instant};

use ndarray::Array3;
use rayon::prelude::*;

use super::crop::{CropSpec, crop_into};
use super::params::ChannelOrder;
use super::target::Target;
use crate::backbone::network::{BackboneError, HeadOutput, INSTANCE, Lane, Networks};
use crate::geometry::Point;
use crate::imaging::Planar;
use crate::tracking::TrackError;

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
    /// [`super::params::LearnedRotationParams::shared_boxes`]).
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
pub(super) struct Worker<'a> {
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
pub(super) struct SearchPasses<'a> {
    pub frame: &'a Planar,
    pub target: &'a Target,
    /// Where the crops are centred (D's look-ahead from the target's centre).
    pub centre: Point,
    pub sides: &'a [f64],
    pub channels: ChannelOrder,
    /// Crop padding (RGB order).
    pub fill: [f32; 3],
}

/// A head pass: a template, and whether its box branch runs too (else only the classification
/// branch, see [`super::params::LearnedRotationParams::shared_boxes`]).
pub(super) struct HeadPass<'a> {
    pub z: &'a Array3<f32>,
    pub boxes: bool,
}

/// The head's outputs of one pass: class logits, and the boxes when they were computed.
pub(super) type Head = (Array3<f32>, Option<Array3<f32>>);

/// The network lanes with a search-crop buffer each, and the time spent per stage.
pub(super) struct Runner {
    pub nets: Networks,
    crops: Vec<Array3<f32>>,
    pub times: StageTimes,
}

impl Runner {
    /// Runs frames on `nets` over `lanes` lanes (splitting convolutions when above 1).
    pub fn new(mut nets: Networks, lanes: usize) -> Self {
        let lanes = lanes.max(1);
        nets.set_lanes(lanes);
        nets.set_split(lanes > 1);
        Self {
            nets,
            crops: (0..lanes)
                .map(|_| Array3::zeros((3, INSTANCE, INSTANCE)))
                .collect(),
            times: StageTimes::default(),
        }
    }

    /// Runs `jobs` on the lanes (see [`on_lanes`]).
    pub fn on_lanes<J: Sync, R: Send>(
        &mut self,
        jobs: &[J],
        f: impl Fn(&mut Worker, &J) -> Result<R, BackboneError> + Sync,
    ) -> Result<Vec<R>, TrackError> {
        on_lanes(
            self.nets.lanes_mut(),
            &mut self.crops,
            &mut self.times,
            jobs,
            f,
        )
    }

    /// Runs the search passes, then the head on each template of `zs` with the first pass's
    /// features: each template's classification branch and, if asked for, its box branch are
    /// jobs of their own (they share only the inputs, so two lanes run them at once). Returns the
    /// features per side and the head outputs per template, in order.
    pub fn search_then_heads(
        &mut self,
        passes: &SearchPasses,
        zs: &[HeadPass],
    ) -> Result<(Vec<Array3<f32>>, Vec<Head>), TrackError> {
        let features = self.on_lanes(passes.sides, |w, &side| search_job(w, passes, side))?;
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
        let outs = self.on_lanes(&branches, |w, &(k, branch)| {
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
}

/// Crops the search region (side `side` frame pixels around the target, at its angle) into the
/// worker's buffer and runs the search backbone on it.
fn search_job(
    w: &mut Worker,
    passes: &SearchPasses,
    side: f64,
) -> Result<Array3<f32>, BackboneError> {
    let t0 = Instant::now();
    let t = passes.target;
    let spec = CropSpec {
        cx: passes.centre.x,
        cy: passes.centre.y,
        side,
        angle: t.angle,
    };
    crop_into(
        passes.frame.view(),
        &spec,
        passes.fill,
        passes.channels,
        w.crop,
    );
    let t1 = Instant::now();
    let x = w.lane.search_features(w.crop.view())?;
    w.times.crop += t1 - t0;
    w.times.backbone += t1.elapsed();
    w.times.backbone_runs += 1;
    Ok(x)
}

/// Runs the whole head (both branches) on one template/search pair.
pub(super) fn head_job(
    w: &mut Worker,
    z: &Array3<f32>,
    x: &Array3<f32>,
) -> Result<HeadOutput, BackboneError> {
    Ok(HeadOutput {
        cls: branch_job(w, z, x, Branch::Classes)?,
        loc: branch_job(w, z, x, Branch::Boxes)?,
    })
}

/// One branch of the head: they share only the inputs (template and search features).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Branch {
    /// Class logits ([`HeadOutput::cls`]).
    Classes,
    /// Box distances ([`HeadOutput::loc`]).
    Boxes,
}

/// Runs one branch of the head on one template/search pair.
pub(super) fn branch_job(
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

/// Maps a backbone failure to the tracker's error.
pub(super) fn backbone_err(e: BackboneError) -> TrackError {
    TrackError::Unavailable(e.to_string())
}
