//! The learned tracker's lost state: a target that vanishes and comes back far from where it was
//! is found again by the whole-frame scan, and not without it.

mod backbone_common;
mod tracking_common;

use backbone_common::model_dir;
use rotrack::tracking::Tracker;
use rotrack::tracking::learned::NanoTracker;
use rotrack::tracking::learned::params::preset;
use tracking_common::{iou, vanishing_scene};

/// `nano-dsr` (its lost threshold set to `threshold`) on a target that vanishes for five frames
/// and comes back 400 px away, beyond the search crop, and stays there: the lost flags of the
/// absent frames and the mean IoU of the last four of twelve frames after the return.
fn far_return(threshold: f64) -> (Vec<bool>, f64) {
    let (a, b) = vanishing_scene(960);
    let mut p = preset("nano-dsr").expect("preset exists");
    p.model_dir = Some(model_dir());
    p.lost.threshold = threshold;
    let mut t = NanoTracker::new(p).expect("tracker builds");
    t.initialize(&a.frame(0), a.truth(0)).expect("init");
    let lost = (0..5)
        .map(|_| t.update(a.background()).expect("update").lost)
        .collect();
    let (frame, truth) = (b.frame(20), b.truth(20));
    let ious: Vec<f64> = (0..12)
        .map(|_| iou(&t.update(&frame).expect("update").region, &truth))
        .collect();
    eprintln!("lost threshold {threshold}: lost {lost:?}, IoU after the far return {ious:.2?}");
    (lost, ious[8..].iter().sum::<f64>() / 4.0)
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn the_scan_finds_a_target_far_from_where_it_vanished() {
    let threshold = preset("nano-dsr").expect("preset exists").lost.threshold;
    assert!(threshold > 0.0, "the preset has a lost state");
    let (lost, found) = far_return(threshold);
    assert!(
        lost.iter().any(|l| *l),
        "the absent target was never reported lost: {lost:?}"
    );
    assert!(found >= 0.5, "with the scan: IoU {found:.3}");
    let (never, missed) = far_return(0.0);
    assert!(
        never.iter().all(|l| !l),
        "lost without a threshold: {never:?}"
    );
    assert!(missed < 0.2, "without the scan: IoU {missed:.3}");
}
