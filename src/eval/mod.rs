//! Evaluation: datasets, VOT-compatible overlap, one-pass and supervised experiments, metrics
//! (with box orientation for the angle error), reports, result files (rotrack's and the VOT
//! toolkit's).

pub mod angle;
pub mod dataset;
pub mod experiment;
pub mod metrics;
pub mod overlap;
pub mod region;
pub mod report;
pub mod results;
pub mod trajectory_bin;
pub mod video;

pub use dataset::{DatasetError, Sequence};
pub use experiment::{ExperimentConfig, Mode, Trajectory};
pub use overlap::overlap;
pub use region::{Region, RegionError};
pub use report::ResultSet;

use metrics::{OnePass, OnePassFrames, Supervised, SupervisedFrames};
use std::path::Path;

/// VOT2016's EAO range of sequence lengths.
pub const EAO_RANGE_VOT2016: (usize, usize) = (108, 371);

/// Scores of one results directory, plus the sequences it had no results for.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub set: ResultSet,
    pub missing: Vec<String>,
}

/// Why a results directory could not be scored.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error("{seq}: {found} result lines for {expected} frames")]
    Length {
        seq: String,
        found: usize,
        expected: usize,
    },
}

/// Scores every sequence of `seqs` that has results under `root` (a `rotrack track --out`
/// directory, or an experiment folder of a VOT toolkit workspace such as
/// `results/<tracker>/unsupervised`; shards written into the same directory merge naturally). One-pass trajectories give
/// the one-pass scores, supervised ones the supervised scores.
pub fn evaluate(
    root: &Path,
    name: &str,
    seqs: &[Sequence],
    eao_range: (usize, usize),
) -> Result<Evaluation, EvalError> {
    let mut ope: Vec<OnePassFrames> = Vec::new();
    let mut sup: Vec<SupervisedFrames> = Vec::new();
    let mut missing = Vec::new();
    let (mut frames_t, mut secs_t, mut frames_d, mut secs_d) = (0usize, 0.0, 0usize, 0.0);
    let mut scored = 0;
    for seq in seqs {
        let Some(run) = results::read(root, &seq.name)? else {
            missing.push(seq.name.clone());
            continue;
        };
        if run.regions.len() != seq.groundtruth.len() {
            return Err(EvalError::Length {
                seq: seq.name.clone(),
                found: run.regions.len(),
                expected: seq.groundtruth.len(),
            });
        }
        scored += 1;
        match run.mode() {
            Mode::Ope => ope.push(metrics::one_pass_frames(
                &run.regions,
                &seq.groundtruth,
                Some(seq.size),
            )),
            Mode::Supervised => sup.push(metrics::supervised_frames(
                &run.regions,
                &seq.groundtruth,
                Some(seq.size),
            )),
        }
        for t in run.tracker_time.iter().flatten() {
            frames_t += 1;
            secs_t += t;
        }
        for t in run.total_time.iter().flatten() {
            frames_d += 1;
            secs_d += t;
        }
    }
    let fps = |n: usize, s: f64| (n > 0 && s > 0.0).then(|| n as f64 / s);
    let set = ResultSet {
        name: name.to_string(),
        sequences: scored,
        one_pass: (!ope.is_empty()).then(|| OnePass::aggregate(&ope)),
        supervised: (!sup.is_empty()).then(|| Supervised::aggregate(&sup, eao_range)),
        fps_tracker: fps(frames_t, secs_t),
        fps_total: fps(frames_d, secs_d),
    };
    Ok(Evaluation { set, missing })
}
