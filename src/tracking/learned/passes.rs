//! Network passes of one frame: search crops through the backbone, then head branches, spread
//! over the network lanes in a fixed job order (the results do not depend on the lane count),
//! each into a buffer the caller owns.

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

/// A lane with its own search-crop buffer and the time it spent in this call.
pub(super) struct Worker<'a> {
    lane: &'a mut Lane,
    crop: &'a mut Array3<f32>,
    times: &'a mut StageTimes,
}

/// A lane's share of one call: its lane, crop buffer and clock, and its jobs with their outputs.
type Share<'a, J, O> = (
    ((&'a mut Lane, &'a mut Array3<f32>), &'a mut StageTimes),
    (&'a [J], &'a mut [O]),
);

/// Runs `jobs` on the lanes, writing job `i`'s result into `outs[i]`: the jobs are cut into one
/// contiguous run per lane (in job order within a lane). Each job only reads its inputs and its
/// lane's reusable state, so the results are the same for any lane count and any rayon pool
/// size; nothing is allocated.
fn on_lanes<J: Sync, O: Send>(
    lanes: &mut [Lane],
    (crops, lane_times): (&mut [Array3<f32>], &mut [StageTimes]),
    times: &mut StageTimes,
    jobs: &[J],
    outs: &mut [O],
    f: impl Fn(&mut Worker, &J, &mut O) -> Result<(), BackboneError> + Sync,
) -> Result<(), TrackError> {
    let outs = outs
        .get_mut(..jobs.len())
        .ok_or_else(|| TrackError::Unavailable("too few network outputs".into()))?;
    let n = lanes.len().min(crops.len()).min(lane_times.len());
    let n = n.min(jobs.len()).max(1);
    let chunk = jobs.len().div_ceil(n).max(1);
    let run = |(((lane, crop), times), (jobs, outs)): Share<J, O>| {
        *times = StageTimes::default();
        let mut w = Worker { lane, crop, times };
        jobs.iter().zip(outs).try_for_each(|(j, o)| f(&mut w, j, o))
    };
    let lanes = &mut lanes[..n];
    let result = if n > 1 {
        let shares = jobs.par_chunks(chunk).zip(outs.par_chunks_mut(chunk));
        lanes
            .par_iter_mut()
            .zip(crops.par_iter_mut())
            .zip(lane_times.par_iter_mut())
            .zip(shares)
            .try_for_each(run)
    } else {
        let shares = jobs.chunks(chunk).zip(outs.chunks_mut(chunk));
        lanes
            .iter_mut()
            .zip(crops.iter_mut())
            .zip(lane_times.iter_mut())
            .zip(shares)
            .try_for_each(run)
    };
    for t in lane_times.iter().take(n) {
        times.add(t);
    }
    result.map_err(backbone_err)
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

/// The network lanes with a search-crop buffer and a clock each, and the time spent per stage.
pub(super) struct Runner {
    pub nets: Networks,
    crops: Vec<Array3<f32>>,
    lane_times: Vec<StageTimes>,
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
            lane_times: vec![StageTimes::default(); lanes],
            times: StageTimes::default(),
        }
    }

    /// Runs `jobs` on the lanes, job `i` into `outs[i]` (see [`on_lanes`]).
    pub fn on_lanes<J: Sync, O: Send>(
        &mut self,
        jobs: &[J],
        outs: &mut [O],
        f: impl Fn(&mut Worker, &J, &mut O) -> Result<(), BackboneError> + Sync,
    ) -> Result<(), TrackError> {
        on_lanes(
            self.nets.lanes_mut(),
            (&mut self.crops, &mut self.lane_times),
            &mut self.times,
            jobs,
            outs,
            f,
        )
    }

    /// Runs the search passes into `features` (one per side), then the head `branches` (bank
    /// entry, branch) of `t`'s templates on the first pass's features into `heads`: a template's
    /// classification and box branches are jobs of their own (they share only the inputs, so
    /// two lanes run them at once).
    pub fn search_then_heads(
        &mut self,
        passes: &SearchPasses,
        features: &mut [Array3<f32>],
        branches: &[(usize, Branch)],
        heads: &mut [Array3<f32>],
    ) -> Result<(), TrackError> {
        self.on_lanes(passes.sides, features, |w, &side, out| {
            search_job(w, passes, side, out)
        })?;
        let x = features
            .first()
            .ok_or_else(|| TrackError::Unavailable("no search pass".into()))?;
        let t = passes.target;
        self.on_lanes(branches, heads, |w, &(a, branch), out| {
            branch_job(w, t.template(a), x, branch, out)
        })
    }
}

/// Crops the search region (side `side` frame pixels around the target, at its angle) into the
/// worker's buffer and runs the search backbone on it, into `out`.
pub(super) fn search_job(
    w: &mut Worker,
    passes: &SearchPasses,
    side: f64,
    out: &mut Array3<f32>,
) -> Result<(), BackboneError> {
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
    w.lane.search_features(w.crop.view(), out)?;
    w.times.crop += t1 - t0;
    w.times.backbone += t1.elapsed();
    w.times.backbone_runs += 1;
    Ok(())
}

/// Runs the whole head (both branches) on one template/search pair, into `out`.
pub(super) fn head_job(
    w: &mut Worker,
    z: &Array3<f32>,
    x: &Array3<f32>,
    out: &mut HeadOutput,
) -> Result<(), BackboneError> {
    branch_job(w, z, x, Branch::Classes, &mut out.cls)?;
    branch_job(w, z, x, Branch::Boxes, &mut out.loc)
}

/// One branch of the head: they share only the inputs (template and search features).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Branch {
    /// Class logits ([`HeadOutput::cls`]).
    Classes,
    /// Box distances ([`HeadOutput::loc`]).
    Boxes,
}

/// Runs one branch of the head on one template/search pair, into `out`.
pub(super) fn branch_job(
    w: &mut Worker,
    z: &Array3<f32>,
    x: &Array3<f32>,
    branch: Branch,
    out: &mut Array3<f32>,
) -> Result<(), BackboneError> {
    let t0 = Instant::now();
    let result = match branch {
        Branch::Classes => {
            w.times.head_runs += 1;
            w.lane.classify(z.view(), x.view(), out)
        }
        Branch::Boxes => {
            w.times.box_runs += 1;
            w.lane.boxes(z.view(), x.view(), out)
        }
    };
    w.times.head += t0.elapsed();
    result
}

/// Maps a backbone failure to the tracker's error.
pub(super) fn backbone_err(e: BackboneError) -> TrackError {
    TrackError::Unavailable(e.to_string())
}
