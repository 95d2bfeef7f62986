//! Metrics on hand-computed cases: one-pass success/AUC/precision/mean IoU, supervised accuracy
//! with burn-in, failures, EAO, and the all-failure, empty and un-annotated cases.

use rotrack::eval::Region;
use rotrack::eval::metrics::{self, OnePass, Supervised};
use rotrack::geometry::Rect;

fn r(x: f64, y: f64, w: f64, h: f64) -> Region {
    Region::Rect(Rect::new(x, y, w, h))
}
const NAN: Region = Region::Special(0);

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn one_pass_hand_computed() {
    let gt = vec![r(0.0, 0.0, 10.0, 10.0); 6];
    let mut gt = gt;
    gt[5] = NAN;
    // init, IoU 1, IoU 1/3, IoU 0, not run, un-annotated.
    let traj = vec![
        Region::Special(1),
        r(0.0, 0.0, 10.0, 10.0),
        r(5.0, 0.0, 10.0, 10.0),
        r(100.0, 100.0, 10.0, 10.0),
        Region::Special(0),
        r(0.0, 0.0, 10.0, 10.0),
    ];
    let f = metrics::one_pass_frames(&traj, &gt, Some((200, 200)));
    assert_eq!(f.overlaps.len(), 3);
    let s = OnePass::aggregate([&f]);
    assert_eq!(s.frames, 3);
    // Thresholds 0..=0.30 (7 of them): 2 of 3 frames; 0.35..=0.95 (13): 1 of 3; 1.0 (>=): 1 of 3.
    for (i, v) in s.success.iter().enumerate() {
        let want = if i <= 6 { 2.0 / 3.0 } else { 1.0 / 3.0 };
        assert!(close(*v, want), "threshold {i}: {v} != {want}");
    }
    assert!(close(s.auc, 4.0 / 9.0), "{}", s.auc);
    assert!(close(s.mean_iou, 4.0 / 9.0));
    // Centre distances 0, 5 and 141 px.
    assert!(close(s.precision, 2.0 / 3.0));
}

#[test]
fn one_pass_pools_frames_over_sequences() {
    let a = metrics::one_pass_frames(
        &[Region::Special(1), r(0.0, 0.0, 10.0, 10.0)],
        &vec![r(0.0, 0.0, 10.0, 10.0); 2],
        None,
    );
    let b_traj = [
        Region::Special(1),
        r(50.0, 50.0, 10.0, 10.0),
        r(50.0, 50.0, 10.0, 10.0),
        r(50.0, 50.0, 10.0, 10.0),
    ];
    let b = metrics::one_pass_frames(&b_traj, &vec![r(0.0, 0.0, 10.0, 10.0); 4], None);
    let s = OnePass::aggregate([&a, &b]);
    // One frame at IoU 1 and three at 0: frame-weighted, not the mean of per-sequence means (0.5).
    assert!(close(s.mean_iou, 0.25));
    assert_eq!(s.frames, 4);
}

#[test]
fn one_pass_empty_and_unannotated() {
    let none = OnePass::aggregate(std::iter::empty());
    assert_eq!(none.frames, 0);
    assert_eq!(none.auc, 0.0);
    assert_eq!(none.success.len(), 21);
    let f = metrics::one_pass_frames(
        &[Region::Special(1), r(0.0, 0.0, 5.0, 5.0)],
        &[NAN, NAN],
        None,
    );
    assert!(f.overlaps.is_empty());
}

/// 30 frames, ground truth R(0,0,10,10) except frame 20 (not annotated). Init at 0, IoU 1 up to
/// frame 7, failure at 8, frames 9..=12 skipped, re-init at 13, IoU 1/3 afterwards.
fn supervised_case() -> (Vec<Region>, Vec<Region>) {
    let mut gt = vec![r(0.0, 0.0, 10.0, 10.0); 30];
    gt[20] = NAN;
    let mut traj = vec![Region::Special(0); 30];
    traj[0] = Region::Special(1);
    for t in traj.iter_mut().take(8).skip(1) {
        *t = r(0.0, 0.0, 10.0, 10.0);
    }
    traj[8] = Region::Special(2);
    traj[13] = Region::Special(1);
    for t in traj.iter_mut().skip(14) {
        *t = r(5.0, 0.0, 10.0, 10.0);
    }
    (traj, gt)
}

#[test]
fn supervised_hand_computed() {
    let (traj, gt) = supervised_case();
    let f = metrics::supervised_frames(&traj, &gt, Some((100, 100)));
    // Burn-in hides 0..=9 and 13..=22; frame 8 is the failure; 20 is not annotated: 23..=29 remain.
    assert_eq!(f.accuracy_overlaps.len(), 7);
    assert_eq!(f.failures, 1);
    assert_eq!(f.segments.len(), 2);
    assert_eq!(f.segments[0].0.len(), 8);
    assert!(!f.segments[0].1);
    assert_eq!(f.segments[1].0.len(), 16);
    assert!(f.segments[1].1);

    let s = Supervised::aggregate([&f], (1, 15));
    assert!(close(s.accuracy, 1.0 / 3.0));
    assert_eq!(s.failures, 1);
    assert!(close(s.failure_rate, 100.0 / 30.0));
    // EAO curve: j = 1..=7: (1 + 1/3)/2; j = 8..=15: (7/j + 1/3)/2 (failed segment zero-padded).
    let mut want = 7.0 * (2.0 / 3.0);
    for j in 8..=15 {
        want += (7.0 / j as f64 + 1.0 / 3.0) / 2.0;
    }
    want /= 15.0;
    let eao = s.eao.unwrap();
    assert!(close(eao, want), "{eao} != {want}");
    // A range past the longest segment has no curve points.
    assert_eq!(Supervised::aggregate([&f], (50, 60)).eao, None);
    // The range is clipped to the curve.
    let clipped = Supervised::aggregate([&f], (8, 1000)).eao.unwrap();
    let mut w2 = 0.0;
    for j in 8..=15 {
        w2 += (7.0 / j as f64 + 1.0 / 3.0) / 2.0;
    }
    assert!(close(clipped, w2 / 8.0));
}

#[test]
fn eao_curve_matches_toolkit_definition() {
    // One successful segment [init, 0.5, 1.0] and one failed [init, 1.0].
    let segs: Vec<(&[f64], bool)> = vec![(&[0.0, 0.5, 1.0], true), (&[0.0, 1.0], false)];
    let c = metrics::eao_curve(segs.into_iter());
    assert_eq!(c.len(), 3);
    assert!(close(c[1], (0.5 + 1.0) / 2.0));
    assert!(close(c[2], (0.75 + 0.5) / 2.0));
}

#[test]
fn supervised_all_failures() {
    let gt = vec![r(0.0, 0.0, 10.0, 10.0); 14];
    let mut traj = vec![Region::Special(0); 14];
    for k in [0, 6, 12] {
        traj[k] = Region::Special(1);
        traj[k + 1] = Region::Special(2);
    }
    let f = metrics::supervised_frames(&traj, &gt, None);
    assert_eq!(f.failures, 3);
    assert!(f.accuracy_overlaps.is_empty());
    let s = Supervised::aggregate([&f], (1, 10));
    assert_eq!(s.accuracy, 0.0);
    assert_eq!(s.frames, 0);
    assert_eq!(s.failures, 3);
    // Every segment is only its initialisation frame: no curve point at length >= 1.
    assert_eq!(s.eao, None);
}

#[test]
fn supervised_empty() {
    let s = Supervised::aggregate(std::iter::empty(), (108, 371));
    assert_eq!((s.frames, s.failures, s.accuracy, s.eao), (0, 0, 0.0, None));
}
