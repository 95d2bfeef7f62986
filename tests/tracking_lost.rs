//! The lost state of both bases: while the target is absent the tracker reports it lost, and the
//! wider search finds it again where the normal window cannot reach.

mod tracking_common;

use rotrack::tracking::{Params, build};
use tracking_common::{iou, vanishing_scene as scene};

/// Tracks a target that vanishes for six frames and comes back 120 px away (beyond the normal
/// search window, within the doubled one). Returns the lost flags of the absent frames and the
/// mean IoU of the four frames after the return, for `preset` with `lost.threshold` set to
/// `threshold` and `lost.search` to `search`.
fn vanish_and_return(preset: &str, threshold: &str, search: f64) -> (Vec<bool>, f64) {
    let (a, b) = scene(480);
    let mut p = Params::preset(preset).unwrap();
    p.set("lost.threshold", threshold).unwrap();
    p.set("lost.search", &search.to_string()).unwrap();
    let mut t = build(&p).unwrap();
    t.initialize(&a.frame(0), a.truth(0)).unwrap();
    let lost: Vec<bool> = (1..6)
        .map(|_| {
            let est = t.update(a.background()).unwrap();
            eprintln!("absent: confidence {:.3}", est.confidence);
            est.lost
        })
        .collect();
    let ious: Vec<f64> = (6..10)
        .map(|k| {
            let est = t.update(&b.frame(k)).unwrap();
            let truth = b.truth(k);
            eprintln!("frame {k}: estimate {:?} truth {:?}", est.region, truth);
            iou(&est.region, &truth)
        })
        .collect();
    (lost, ious.iter().sum::<f64>() / ious.len() as f64)
}

/// Asserts that `preset` reports the absent target lost and finds it again only with the wide
/// search.
fn lost_and_found(preset: &str, threshold: &str) {
    let (lost, wide) = vanish_and_return(preset, threshold, 2.0);
    eprintln!("{preset}: lost flags {lost:?}, IoU after the return {wide:.3}");
    assert!(
        lost.iter().filter(|l| **l).count() >= 3,
        "{preset}: absent target not reported lost: {lost:?}"
    );
    assert!(
        wide >= 0.5,
        "{preset}: wide search did not re-detect: IoU {wide:.3}"
    );
    // The same run without the wider search cannot reach the target.
    let (_, narrow) = vanish_and_return(preset, threshold, 1.0);
    assert!(
        narrow < 0.2,
        "{preset}: the normal window reached the target: IoU {narrow:.3}"
    );
}

#[test]
fn siamfc_an_absent_target_is_lost_and_the_wide_search_finds_it_again() {
    // A cosine-similarity threshold above that of this background (0.13-0.16).
    lost_and_found("default", "0.2");
}

#[test]
fn cfnet_an_absent_target_is_lost_and_the_wide_search_finds_it_again() {
    // A response-peak threshold above this background's 0.25 (the filter's peak on the
    // target while tracking is about 0.7).
    lost_and_found("cfnet-dsr", "0.4");
}

/// Tracks a target that vanishes for five frames and comes back 400 px away, beyond the doubled
/// window too, and stays there; returns the mean IoU of the last four of twelve frames after the
/// return, for `preset` with `lost.threshold` set to `threshold`.
fn far_return(preset: &str, threshold: &str) -> f64 {
    let (a, b) = scene(960);
    let mut p = Params::preset(preset).unwrap();
    p.set("lost.threshold", threshold).unwrap();
    let mut t = build(&p).unwrap();
    t.initialize(&a.frame(0), a.truth(0)).unwrap();
    for _ in 0..5 {
        t.update(a.background()).unwrap();
    }
    let (frame, truth) = (b.frame(20), b.truth(20));
    let ious: Vec<f64> = (0..12)
        .map(|_| iou(&t.update(&frame).unwrap().region, &truth))
        .collect();
    eprintln!("{preset}: IoU after the far return {ious:.2?}");
    ious[8..].iter().sum::<f64>() / 4.0
}

#[test]
fn siamfc_the_whole_frame_scan_finds_a_target_far_from_where_it_vanished() {
    let found = far_return("default", "0.2");
    assert!(found >= 0.5, "default: IoU {found:.3}");
}

#[test]
fn cfnet_the_whole_frame_scan_finds_a_target_far_from_where_it_vanished() {
    let found = far_return("cfnet-dsr", "0.4");
    assert!(found >= 0.5, "cfnet-dsr: IoU {found:.3}");
}
