//! Scores of trajectories against ground truth: one-pass success curve, AUC, precision at 20 px and
//! mean IoU; supervised accuracy (burn-in after each initialisation), failures and expected average
//! overlap (EAO). Frames whose ground truth is not annotated are skipped everywhere. Aggregates over
//! sequences are frame-weighted: per-frame values are pooled over all sequences.

use super::overlap::overlap;
use super::region::Region;
use serde::Serialize;

/// Success-curve thresholds: 0, 0.05, …, 1.
pub const SUCCESS_THRESHOLDS: usize = 21;
/// Precision threshold on the centre distance, pixels.
pub const PRECISION_PX: f64 = 20.0;
/// Frames left out of the supervised accuracy at each (re)initialisation, counting the
/// initialisation frame itself (the toolkit's `burnin`).
pub const BURNIN: usize = 10;

/// Threshold `i` of the success curve.
pub fn threshold(i: usize) -> f64 {
    i as f64 / (SUCCESS_THRESHOLDS - 1) as f64
}

/// Per-frame data of one sequence's one-pass run, pooled by [`OnePass::aggregate`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OnePassFrames {
    /// IoU of every scored frame.
    pub overlaps: Vec<f64>,
    /// Centre distance of every scored frame.
    pub distances: Vec<f64>,
}

/// Collects the scored frames of a one-pass trajectory: annotated frames where the tracker reported
/// a region (initialisation frames and other special entries are skipped). `bounds` is the image
/// size.
pub fn one_pass_frames(
    traj: &[Region],
    gt: &[Region],
    bounds: Option<(u32, u32)>,
) -> OnePassFrames {
    let mut out = OnePassFrames::default();
    for (p, g) in traj.iter().zip(gt) {
        if !g.is_shape() || !p.is_shape() {
            continue;
        }
        out.overlaps.push(overlap(p, g, bounds));
        let d = match (p.center(), g.center()) {
            (Some(a), Some(b)) => ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt(),
            _ => f64::INFINITY,
        };
        out.distances.push(d);
    }
    out
}

/// One-pass scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnePass {
    /// Frames scored.
    pub frames: usize,
    /// Fraction of frames with IoU > t for each threshold t < 1, and IoU ≥ 1 at t = 1
    /// (as the VOT toolkit's success plot).
    pub success: Vec<f64>,
    /// Mean of the success curve.
    pub auc: f64,
    /// Fraction of frames with centre distance ≤ 20 px.
    pub precision: f64,
    /// Mean IoU.
    pub mean_iou: f64,
}

impl OnePass {
    /// Scores the pooled frames of any number of sequences. With no scored frame every value is 0.
    pub fn aggregate<'a>(seqs: impl IntoIterator<Item = &'a OnePassFrames>) -> Self {
        let mut ov: Vec<f64> = Vec::new();
        let mut dist: Vec<f64> = Vec::new();
        for s in seqs {
            ov.extend(&s.overlaps);
            dist.extend(&s.distances);
        }
        let n = ov.len();
        let frac = |k: usize| if n == 0 { 0.0 } else { k as f64 / n as f64 };
        let success: Vec<f64> = (0..SUCCESS_THRESHOLDS)
            .map(|i| {
                let t = threshold(i);
                frac(
                    ov.iter()
                        .filter(|&&o| {
                            if i + 1 == SUCCESS_THRESHOLDS {
                                o >= t
                            } else {
                                o > t
                            }
                        })
                        .count(),
                )
            })
            .collect();
        let auc = success.iter().sum::<f64>() / SUCCESS_THRESHOLDS as f64;
        Self {
            frames: n,
            auc,
            success,
            precision: frac(dist.iter().filter(|&&d| d <= PRECISION_PX).count()),
            mean_iou: if n == 0 {
                0.0
            } else {
                ov.iter().sum::<f64>() / n as f64
            },
        }
    }
}

/// Per-sequence data of a supervised run, pooled by [`Supervised::aggregate`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SupervisedFrames {
    /// IoU of the frames counted in the accuracy.
    pub accuracy_overlaps: Vec<f64>,
    /// Number of failures.
    pub failures: usize,
    /// Frames in the sequence.
    pub length: usize,
    /// One overlap series per init→failure segment (and the final one), annotated frames only,
    /// starting with the initialisation frame; `true` when it ran to the end without failing.
    pub segments: Vec<(Vec<f64>, bool)>,
}

/// Collects a supervised trajectory. Accuracy leaves out frames not run, failure frames,
/// un-annotated frames and [`BURNIN`] frames from each initialisation (as `vot.analysis.supervised`,
/// plus the un-annotated frames).
pub fn supervised_frames(
    traj: &[Region],
    gt: &[Region],
    bounds: Option<(u32, u32)>,
) -> SupervisedFrames {
    let n = traj.len().min(gt.len());
    let ov: Vec<f64> = (0..n).map(|i| overlap(&traj[i], &gt[i], bounds)).collect();
    let mut mask = vec![true; n];
    for i in 0..n {
        if traj[i].is_special(Region::UNKNOWN)
            || traj[i].is_special(Region::FAILURE)
            || !gt[i].is_shape()
        {
            mask[i] = false;
        } else if traj[i].is_special(Region::INITIALIZATION) {
            mask[i..(i + BURNIN).min(n)]
                .iter_mut()
                .for_each(|m| *m = false);
        }
    }
    let accuracy_overlaps = (0..n).filter(|&i| mask[i]).map(|i| ov[i]).collect();
    let fails: Vec<usize> = (0..n)
        .filter(|&i| traj[i].is_special(Region::FAILURE))
        .collect();
    let inits: Vec<usize> = (0..n)
        .filter(|&i| traj[i].is_special(Region::INITIALIZATION))
        .collect();
    let series = |a: usize, b: usize| -> Vec<f64> {
        (a..b)
            .filter(|&i| gt[i].is_shape())
            .map(|i| ov[i])
            .collect()
    };
    let mut segments = Vec::new();
    for (k, &f) in fails.iter().enumerate() {
        if let Some(&s) = inits.get(k) {
            segments.push((series(s, f), false));
        }
    }
    if let Some(&s) = inits.last().filter(|_| inits.len() > fails.len()) {
        segments.push((series(s, n), true));
    }
    SupervisedFrames {
        accuracy_overlaps,
        failures: fails.len(),
        length: n,
        segments,
    }
}

/// Supervised scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Supervised {
    /// Frames in the accuracy.
    pub frames: usize,
    /// Mean IoU over the accuracy frames (0 when there are none).
    pub accuracy: f64,
    /// Total failures.
    pub failures: usize,
    /// Failures per 100 frames.
    pub failure_rate: f64,
    /// Expected average overlap over `eao_range`; `None` when no curve point falls in the range.
    pub eao: Option<f64>,
    /// The EAO range `[low, high]` (sequence lengths, inclusive).
    pub eao_range: (usize, usize),
}

impl Supervised {
    /// Scores the pooled sequences; EAO averages the curve over `[low, high]` (VOT2016: 108–371).
    pub fn aggregate<'a>(
        seqs: impl IntoIterator<Item = &'a SupervisedFrames>,
        eao_range: (usize, usize),
    ) -> Self {
        let mut ov: Vec<f64> = Vec::new();
        let (mut failures, mut length) = (0, 0);
        let mut segments: Vec<&(Vec<f64>, bool)> = Vec::new();
        for s in seqs {
            ov.extend(&s.accuracy_overlaps);
            failures += s.failures;
            length += s.length;
            segments.extend(&s.segments);
        }
        let curve = eao_curve(segments.iter().map(|s| (s.0.as_slice(), s.1)));
        Self {
            frames: ov.len(),
            accuracy: if ov.is_empty() {
                0.0
            } else {
                ov.iter().sum::<f64>() / ov.len() as f64
            },
            failures,
            failure_rate: if length == 0 {
                0.0
            } else {
                100.0 * failures as f64 / length as f64
            },
            eao: eao_score(&curve, eao_range),
            eao_range,
        }
    }
}

/// The EAO curve of `vot.analysis.supervised.compute_eao_curve`, all weights 1: at length `j ≥ 1`,
/// the mean over segments of the running mean of overlaps `1..=j` (the initialisation frame 0 is
/// left out); failed segments count with zeros up to the longest segment, successful ones only up
/// to their own length. Entry 0 is the mean initialisation-frame overlap.
pub fn eao_curve<'a>(segments: impl Iterator<Item = (&'a [f64], bool)> + Clone) -> Vec<f64> {
    let max_len = segments.clone().map(|s| s.0.len()).max().unwrap_or(0);
    let mut sum = vec![0.0; max_len];
    let mut weight = vec![0.0; max_len];
    for (o, success) in segments {
        let mut running = 0.0;
        for j in 0..max_len {
            let v = o.get(j).copied().unwrap_or(0.0);
            let avg = if j == 0 {
                v
            } else {
                running += v;
                running / j as f64
            };
            if !success || j < o.len() {
                sum[j] += avg;
                weight[j] += 1.0;
            }
        }
    }
    sum.iter()
        .zip(&weight)
        .map(|(s, w)| if *w > 0.0 { s / w } else { f64::NAN })
        .collect()
}

/// Mean of `curve[low..=high]` (clipped to the curve); `None` if that is empty or not finite.
pub fn eao_score(curve: &[f64], (low, high): (usize, usize)) -> Option<f64> {
    let hi = (high + 1).min(curve.len());
    if low >= hi {
        return None;
    }
    let v = curve[low..hi].iter().sum::<f64>() / (hi - low) as f64;
    v.is_finite().then_some(v)
}
