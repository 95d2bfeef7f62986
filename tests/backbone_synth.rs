//! The learned tracker on the project's own synthetic sequences: `nano-dsr` follows a rotating
//! target, angle included (with either angle reading), and does better on it than plain `nano`.

mod backbone_common;
mod tracking_common;

use backbone_common::model_dir;
use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::Tracker;
use rotrack::tracking::learned::params::preset;
use rotrack::tracking::learned::{AngleScoring, LearnedParams, NanoTracker};
use tracking_common::iou;

/// Mean IoU (frames 1..) and mean absolute angle error (degrees) of `name` on `cfg`.
fn run(name: &str, cfg: &SynthConfig) -> (f64, f64) {
    run_with(name, preset(name).expect("preset exists"), cfg)
}

/// [`run`] with the parameters `params`, reported as `name`.
fn run_with(name: &str, mut params: LearnedParams, cfg: &SynthConfig) -> (f64, f64) {
    params.model_dir = Some(model_dir());
    let mut tracker = NanoTracker::new(params).expect("tracker builds");
    let seq = generate(cfg);
    let (mut sum, mut angle_err) = (0.0, 0.0);
    tracker
        .initialize(&seq.frame(0), seq.truth(0))
        .expect("init");
    for t in 1..seq.len() {
        let est = tracker.update(&seq.frame(t)).expect("update");
        let truth = seq.truth(t);
        sum += iou(&est.region, &truth);
        // A rectangle is symmetric under half turns.
        let d = rotrack::geometry::wrap_angle(2.0 * (est.region.angle - truth.angle)) / 2.0;
        angle_err += d.abs().to_degrees();
    }
    let n = (seq.len() - 1) as f64;
    let (m, a) = (sum / n, angle_err / n);
    eprintln!(
        "{name} on {}: mean IoU {m:.3}, mean |angle error| {a:.1}°",
        cfg.name
    );
    (m, a)
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn nano_dsr_follows_a_rotating_target() {
    let cfg = SynthConfig::rotating();
    let (dsr_iou, dsr_angle) = run("nano-dsr", &cfg);
    let (plain_iou, _) = run("nano", &cfg);
    assert!(
        dsr_iou >= BOUND_DSR,
        "nano-dsr mean IoU {dsr_iou:.3} < {BOUND_DSR}"
    );
    assert!(
        dsr_angle <= BOUND_ANGLE_DEG,
        "nano-dsr mean angle error {dsr_angle:.1}° > {BOUND_ANGLE_DEG}°"
    );
    assert!(
        dsr_iou > plain_iou + 0.05,
        "R gains nothing: nano-dsr {dsr_iou:.3} vs nano {plain_iou:.3}"
    );
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn nano_dsr_with_the_turn_probe_follows_a_rotating_target() {
    let cfg = SynthConfig::rotating();
    let mut params = preset("nano-dsr").expect("preset exists");
    params.rotation.scoring = AngleScoring::Probe;
    let (iou, angle) = run_with("nano-dsr, probe", params, &cfg);
    assert!(iou >= BOUND_DSR, "mean IoU {iou:.3} < {BOUND_DSR}");
    assert!(
        angle <= BOUND_ANGLE_DEG,
        "mean angle error {angle:.1}° > {BOUND_ANGLE_DEG}°"
    );
}

/// Measured 0.854 (nano: 0.663) as the VOT toolkit counts overlap (`rotrack::eval::overlap`,
/// 2026-12-21; the figures after this one are exact polygon IoU): 0.852 (nano: 0.670) with R scored on the backbone features (0.810 with head-scored R,
/// rotrack's own inference on x86-64 and the presets' OpenCV constants; 0.793 with tract 0.23.10 before `rotation.shared_boxes`; 0.867 and 0.681 with
/// `configv2.yaml`'s); the margin absorbs float and platform differences, not a weaker tracker.
const BOUND_DSR: f64 = 0.70;
/// Measured 6.2° (6.3° earlier) with feature-scored R (0.871 mean IoU, 4.4° with the turn probe) (head-scored: 9.5°, 11.4° with tract before `rotation.shared_boxes`, 6.7° with `configv2.yaml`'s
/// constants; nano, which never rotates: 41.3°).
const BOUND_ANGLE_DEG: f64 = 20.0;
