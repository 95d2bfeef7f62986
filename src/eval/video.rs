//! Tracking a video file: a sequence annotated on one frame ([`Sequence::from_video`]) run as an
//! experiment with its frames piped from FFmpeg ([`VideoReader`]), timed end to end.

use super::dataset::{DatasetError, Sequence};
use super::experiment::{self, ExperimentConfig, ExperimentError, Trajectory};
use super::region::Region;
use crate::imaging::decode::DecodeError;
use crate::imaging::video::{VideoError, VideoInfo, VideoReader};
use crate::tracking::Tracker;
use std::path::Path;
use std::time::Instant;

/// Why a video could not be tracked.
#[derive(Debug, thiserror::Error)]
pub enum VideoRunError {
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
}

/// A tracked video.
#[derive(Debug, Clone)]
pub struct VideoRun {
    pub info: VideoInfo,
    /// The sequence the run used (ground truth: the initial region only).
    pub seq: Sequence,
    pub traj: Trajectory,
    /// Wall time from probing the file to the last frame, decoding included.
    pub seconds: f64,
}

impl VideoRun {
    /// Frames run (from the initial frame on) per second of [`VideoRun::seconds`].
    pub fn fps_end_to_end(&self) -> f64 {
        let run = self.traj.tracker_time.iter().flatten().count();
        if self.seconds > 0.0 {
            run as f64 / self.seconds
        } else {
            0.0
        }
    }
}

/// Tracks `path` from `init` on frame `init_frame` (0-based) to the last frame.
pub fn track(
    tracker: &mut dyn Tracker,
    path: &Path,
    init: Region,
    init_frame: usize,
    cfg: &ExperimentConfig,
    frame_done: &mut dyn FnMut(usize),
) -> Result<VideoRun, VideoRunError> {
    let t0 = Instant::now();
    let mut reader = VideoReader::open(path)?;
    let info = reader.info().clone();
    let seq = Sequence::from_video(&info, init, init_frame)?;
    // The experiment speaks DecodeError; the reader's own error is kept to report it as it is.
    let mut failure: Option<VideoError> = None;
    let traj = experiment::run_with_loader(
        tracker,
        &seq,
        cfg,
        &mut |i| {
            reader.frame(i).map_err(|e| {
                let err = DecodeError::Format {
                    path: seq.frames[i].display().to_string(),
                    reason: e.to_string(),
                };
                failure = Some(e);
                err
            })
        },
        frame_done,
    );
    let traj = match (traj, failure) {
        (Ok(t), _) => t,
        (Err(_), Some(video)) => return Err(video.into()),
        (Err(e), None) => return Err(e.into()),
    };
    Ok(VideoRun {
        info,
        seq,
        traj,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
