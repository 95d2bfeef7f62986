//! Running a tracker over a sequence: the one-pass experiment (initialise once, then update) and
//! the VOT2016-style supervised one (re-initialise `skip` frames after a frame with zero overlap).

use super::dataset::Sequence;
use super::overlap::overlap;
use super::region::Region;
use crate::imaging::decode::{self, DecodeError};
use crate::tracking::{Estimate, TrackError, Tracker};
use std::time::Instant;

/// Which experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// One pass, OTB-style: initialise on the first annotated frame and never again.
    Ope,
    /// VOT supervised (baseline): re-initialise after a failure.
    Supervised,
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Mode::Ope => "ope",
            Mode::Supervised => "supervised",
        })
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ope" | "unsupervised" => Ok(Mode::Ope),
            "supervised" | "baseline" => Ok(Mode::Supervised),
            _ => Err(format!("unknown mode '{s}' (ope or supervised)")),
        }
    }
}

/// Experiment settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExperimentConfig {
    pub mode: Mode,
    /// Supervised: frames from a failure to the re-initialisation (VOT stacks use 5).
    pub skip_initialize: usize,
    /// Supervised: a frame with overlap `<=` this is a failure (VOT default 0).
    pub failure_overlap: f64,
}

impl ExperimentConfig {
    /// The VOT2016 settings for `mode`: skip 5, failure at overlap 0.
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            skip_initialize: 5,
            failure_overlap: 0.0,
        }
    }
}

/// Per-frame output of a run, in VOT results terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// `Special(1)` on (re)initialisation, `Special(2)` on failure, `Special(0)` for frames not
    /// run, else the tracker's region.
    pub regions: Vec<Region>,
    /// Seconds spent in the tracker (initialize/update) per frame; `None` for frames not run.
    pub tracker_time: Vec<Option<f64>>,
    /// Seconds including decoding the frame.
    pub total_time: Vec<Option<f64>>,
    /// The tracker's confidence per frame.
    pub confidence: Vec<Option<f64>>,
}

impl Trajectory {
    /// A trajectory of `n` frames, none run yet.
    pub fn unknown(n: usize) -> Self {
        Self {
            regions: vec![Region::Special(Region::UNKNOWN); n],
            tracker_time: vec![None; n],
            total_time: vec![None; n],
            confidence: vec![None; n],
        }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.regions.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.regions.is_empty()
    }
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error("frame {frame}: {source}")]
    Track { frame: usize, source: TrackError },
    #[error("frame {frame}: the ground truth cannot initialise a tracker")]
    BadInit { frame: usize },
}

/// Runs `tracker` over `seq`. `frame_done` is called after each processed frame with its index.
/// Frames are decoded one at a time with [`decode::load`].
pub fn run(
    tracker: &mut dyn Tracker,
    seq: &Sequence,
    cfg: &ExperimentConfig,
    frame_done: &mut dyn FnMut(usize),
) -> Result<Trajectory, ExperimentError> {
    run_with_loader(
        tracker,
        seq,
        cfg,
        &mut |i| decode::load(&seq.frames[i]),
        frame_done,
    )
}

/// [`run`] with a custom frame source (frame index → image).
pub fn run_with_loader(
    tracker: &mut dyn Tracker,
    seq: &Sequence,
    cfg: &ExperimentConfig,
    load: &mut dyn FnMut(usize) -> Result<crate::imaging::Planar, DecodeError>,
    frame_done: &mut dyn FnMut(usize),
) -> Result<Trajectory, ExperimentError> {
    let n = seq.len().min(seq.groundtruth.len());
    let mut out = Trajectory::unknown(n);
    let mut frame = 0;
    while frame < n {
        // Initialise on the next annotated frame.
        while frame < n && !seq.groundtruth[frame].is_shape() {
            frame_done(frame);
            frame += 1;
        }
        if frame >= n {
            break;
        }
        let target = seq.groundtruth[frame]
            .to_rotated()
            .ok()
            .ok_or(ExperimentError::BadInit { frame })?;
        let t0 = Instant::now();
        let image = load(frame)?;
        let t1 = Instant::now();
        let est = tracker
            .initialize(&image, target)
            .map_err(|source| ExperimentError::Track { frame, source })?;
        record(
            &mut out,
            frame,
            Region::Special(Region::INITIALIZATION),
            &est,
            t0,
            t1,
        );
        frame_done(frame);
        frame += 1;
        while frame < n {
            let t0 = Instant::now();
            let image = load(frame)?;
            let t1 = Instant::now();
            let est = tracker
                .update(&image)
                .map_err(|source| ExperimentError::Track { frame, source })?;
            let region = super::region::from_estimate(&est.region);
            let gt = &seq.groundtruth[frame];
            let failed = cfg.mode == Mode::Supervised
                && gt.is_shape()
                && overlap(&region, gt, Some(seq.size)) <= cfg.failure_overlap;
            frame_done(frame);
            if failed {
                record(
                    &mut out,
                    frame,
                    Region::Special(Region::FAILURE),
                    &est,
                    t0,
                    t1,
                );
                for f in frame + 1..(frame + cfg.skip_initialize.max(1)).min(n) {
                    frame_done(f);
                }
                frame += cfg.skip_initialize.max(1);
                break;
            }
            record(&mut out, frame, region, &est, t0, t1);
            frame += 1;
        }
    }
    Ok(out)
}

fn record(
    out: &mut Trajectory,
    frame: usize,
    region: Region,
    est: &Estimate,
    t0: Instant,
    t1: Instant,
) {
    let t2 = Instant::now();
    out.regions[frame] = region;
    out.tracker_time[frame] = Some((t2 - t1).as_secs_f64());
    out.total_time[frame] = Some((t2 - t0).as_secs_f64());
    out.confidence[frame] = est.confidence.is_finite().then_some(est.confidence);
}
