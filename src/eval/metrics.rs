//! Scores of trajectories against ground truth: one-pass success curve, AUC, precision at 20 px,
//! mean IoU, mean angle error on elongated polygon ground truth ([`super::angle`]) and the upright
//! ceiling (what the ground truth's own axis-aligned box scores); supervised accuracy (burn-in
//! after each initialisation), failures and expected average overlap (EAO). Frames whose ground
//! truth is not annotated are skipped everywhere. Aggregates over sequences are frame-weighted:
//! per-frame values are pooled over all sequences.

use super::angle::angle_error;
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
    /// IoU of the ground truth's axis-aligned bounding box against the ground truth, every scored
    /// frame.
    pub upright: Vec<f64>,
    /// Angle error in degrees of the scored frames where it is defined ([`angle_error`]).
    pub angle_errors: Vec<f64>,
}

/// Collects the scored frames of a one-pass trajectory: annotated frames where the tracker reported
/// a region (initialisation frames and other special entries are skipped). `bounds` is the image
/// size. Every scored frame also gets its [`upright_overlap`]; those where [`angle_error`] is
/// defined (elongated 4-corner polygon ground truth, a usable predicted shape) get an angle error.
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
        out.upright.push(upright_overlap(g, bounds));
        out.angle_errors.extend(angle_error(p, g));
    }
    out
}

/// IoU of a ground-truth region's own axis-aligned bounding box against it, with the overlap and
/// image bounds of the mean IoU: 1 for a rectangle, less for a turned polygon; 0 when the region
/// has no bounding box.
pub fn upright_overlap(gt: &Region, bounds: Option<(u32, u32)>) -> f64 {
    gt.bounding_box()
        .map(|b| overlap(&Region::Rect(b), gt, bounds))
        .unwrap_or(0.0)
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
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
    /// Mean absolute angle error in degrees (modulo 180°) over the frames with elongated
    /// 4-corner polygon ground truth and a usable predicted shape ([`angle_error`]); `None`
    /// when there is no such frame.
    pub angle_error_deg: Option<f64>,
    /// Frames in the angle error.
    pub angle_frames: usize,
    /// Upright ceiling: mean IoU of the ground truth's axis-aligned bounding box against the
    /// ground truth over the mean IoU's frames, what a perfect upright tracker would score
    /// (1 on rectangle ground truth).
    pub upright_ceiling: f64,
}

impl OnePass {
    /// Scores the pooled frames of any number of sequences. With no scored frame every value is 0.
    pub fn aggregate<'a>(seqs: impl IntoIterator<Item = &'a OnePassFrames>) -> Self {
        let mut ov: Vec<f64> = Vec::new();
        let mut dist: Vec<f64> = Vec::new();
        let mut upright: Vec<f64> = Vec::new();
        let mut angles: Vec<f64> = Vec::new();
        for s in seqs {
            ov.extend(&s.overlaps);
            dist.extend(&s.distances);
            upright.extend(&s.upright);
            angles.extend(&s.angle_errors);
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
            mean_iou: mean(&ov).unwrap_or(0.0),
            angle_error_deg: mean(&angles),
            angle_frames: angles.len(),
            upright_ceiling: mean(&upright).unwrap_or(0.0),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Point, Rect, RotatedRect};

    fn turned(cx: f64, cy: f64, w: f64, h: f64, deg: f64) -> Region {
        let r = RotatedRect::new(cx, cy, w, h, deg.to_radians());
        Region::Polygon(r.corners().to_vec())
    }

    #[test]
    fn upright_ceiling_of_axis_aligned_ground_truth_is_one() {
        let gt = vec![
            Region::Rect(Rect::new(10.0, 20.0, 40.0, 20.0)),
            Region::Rect(Rect::new(-5.0, 90.0, 30.0, 30.0)), // partly outside the image
            Region::Polygon(Rect::new(50.0, 50.0, 21.0, 11.0).to_polygon()),
        ];
        let traj = vec![Region::Rect(Rect::new(0.0, 0.0, 5.0, 5.0)); 3];
        let f = one_pass_frames(&traj, &gt, Some((100, 100)));
        assert_eq!(f.upright, vec![1.0; 3]);
        let s = OnePass::aggregate([&f]);
        assert_eq!(s.upright_ceiling, 1.0);
        // The axis-aligned 20 × 10 polygon counts in the angle error; the predicted squares
        // match it on either axis.
        assert_eq!(s.angle_frames, 1);
        assert_eq!(s.angle_error_deg, Some(0.0));
    }

    #[test]
    fn upright_ceiling_of_a_two_to_one_box_turned_45() {
        // Sides 2a and a turned 45° fill a 3a/√2 square box: IoU 2a² / (9a²/2) = 4/9. The
        // rasterised overlap of a 200 × 100 box is within 0.5 % of it.
        let gt = turned(400.0, 400.0, 201.0, 101.0, 45.0);
        let v = upright_overlap(&gt, Some((800, 800)));
        assert!((v - 4.0 / 9.0).abs() < 0.005, "{v}");
        assert_eq!(upright_overlap(&Region::Special(0), None), 0.0);
    }

    #[test]
    fn angle_and_ceiling_pool_over_frames() {
        // Sequence A: two elongated turned frames (errors 10° and 0°) and a square one (not
        // counted); sequence B: one elongated frame, 20° off, and an initialisation frame.
        let a_gt = vec![
            turned(100.0, 100.0, 41.0, 21.0, 30.0),
            turned(100.0, 100.0, 41.0, 21.0, 60.0),
            turned(100.0, 100.0, 31.0, 31.0, 30.0),
        ];
        let a_tr = vec![
            turned(100.0, 100.0, 41.0, 21.0, 40.0),
            turned(100.0, 100.0, 41.0, 21.0, 240.0),
            turned(100.0, 100.0, 41.0, 21.0, 0.0),
        ];
        let b_gt = vec![
            turned(100.0, 100.0, 41.0, 21.0, 0.0),
            turned(100.0, 100.0, 41.0, 21.0, 0.0),
        ];
        let b_tr = vec![Region::Special(1), turned(100.0, 100.0, 41.0, 21.0, -20.0)];
        let bounds = Some((200, 200));
        let a = one_pass_frames(&a_tr, &a_gt, bounds);
        let b = one_pass_frames(&b_tr, &b_gt, bounds);
        assert_eq!(a.angle_errors.len(), 2);
        assert_eq!(b.upright.len(), 1);
        let s = OnePass::aggregate([&a, &b]);
        assert_eq!(s.frames, 4);
        assert_eq!(s.angle_frames, 3);
        let e = s.angle_error_deg.unwrap();
        assert!((e - 10.0).abs() < 1e-9, "{e}");
        let want = (a.upright.iter().sum::<f64>() + b.upright[0]) / 4.0;
        assert!((s.upright_ceiling - want).abs() < 1e-12);
        assert!(s.upright_ceiling < 1.0 && b.upright[0] == 1.0);
    }

    #[test]
    fn no_elongated_polygon_frames_give_no_angle_error() {
        let gt = vec![
            Region::Rect(Rect::new(10.0, 10.0, 40.0, 20.0)),
            turned(100.0, 100.0, 31.0, 31.0, 30.0),
            Region::Polygon(vec![Point::new(f64::NAN, 1.0); 4]),
        ];
        let traj = vec![turned(100.0, 100.0, 41.0, 21.0, 30.0); 3];
        let f = one_pass_frames(&traj, &gt, Some((200, 200)));
        let s = OnePass::aggregate([&f]);
        assert_eq!((s.angle_error_deg, s.angle_frames), (None, 0));
        let empty = OnePass::aggregate([&OnePassFrames::default()]);
        assert_eq!((empty.angle_error_deg, empty.upright_ceiling), (None, 0.0));
    }
}
