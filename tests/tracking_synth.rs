//! Synthetic tracking accuracy: every paper variant on a rotating and a scaling textured target,
//! scored with the exact IoU of rotated rectangles (polygon clipping).

mod tracking_common;

use ndarray::{Array3, ArrayView3};
use rotrack::features::FeatureExtractor;
use rotrack::geometry::{RotatedRect, wrap_angle};
use rotrack::imaging::Planar;
use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::{Params, build_with};
use tracking_common::iou;

/// Frames and truth of a synthetic sequence.
fn sequence(cfg: &SynthConfig) -> Vec<(Planar, RotatedRect)> {
    let seq = generate(cfg);
    (0..seq.len())
        .map(|t| (seq.frame(t), seq.truth(t)))
        .collect()
}

/// Test-only features: per cell the mean grey and four unsigned gradient-orientation bins.
#[derive(Clone)]
struct GreyHog {
    cell: usize,
}

impl FeatureExtractor for GreyHog {
    fn channels(&self) -> usize {
        5
    }
    fn cell_size(&self) -> usize {
        self.cell
    }
    fn extract(&mut self, patch: ArrayView3<f32>, out: &mut Array3<f32>) {
        let (c, h, w) = patch.dim();
        let grey =
            |i: usize, j: usize| (0..c).map(|k| patch[[k, i, j]]).sum::<f32>() / (255.0 * c as f32);
        out.fill(0.0);
        let (_, oh, ow) = out.dim();
        let norm = 1.0 / (self.cell * self.cell) as f32;
        for i in 0..h {
            for j in 0..w {
                let (ci, cj) = ((i / self.cell).min(oh - 1), (j / self.cell).min(ow - 1));
                out[[0, ci, cj]] += (grey(i, j) - 0.5) * norm;
                let gx = grey(i, (j + 1).min(w - 1)) - grey(i, j.saturating_sub(1));
                let gy = grey((i + 1).min(h - 1), j) - grey(i.saturating_sub(1), j);
                let mag = (gx * gx + gy * gy).sqrt();
                let ang = gy.atan2(gx).rem_euclid(std::f32::consts::PI);
                let bin = ((ang / std::f32::consts::PI * 4.0) as usize).min(3);
                out[[1 + bin, ci, cj]] += 2.0 * mag * norm;
            }
        }
    }
}

#[test]
fn rotated_rectangle_iou_counts_pixels_as_the_toolkit_does() {
    // 11 × 11 pixels; shifted by 5 they share 6 columns: 66 / (121 + 121 − 66).
    let a = RotatedRect::new(0.0, 0.0, 11.0, 11.0, 0.0);
    assert_eq!(iou(&a, &a), 1.0);
    let b = RotatedRect::new(5.0, 0.0, 11.0, 11.0, 0.0);
    assert_eq!(iou(&a, &b), 66.0 / 176.0);
    let far = RotatedRect::new(40.0, 0.0, 11.0, 11.0, std::f64::consts::FRAC_PI_4);
    assert_eq!(iou(&a, &far), 0.0);
}

struct Score {
    iou: f64,
    angle_err_deg: f64,
    /// Estimated over true size (geometric mean of the sides), per frame.
    size_ratio: Vec<f64>,
}

fn run(preset: &str, seq: &[(Planar, RotatedRect)]) -> Score {
    run_with(preset, &Params::preset(preset).unwrap(), seq)
}

fn run_with(preset: &str, params: &Params, seq: &[(Planar, RotatedRect)]) -> Score {
    let mut tracker =
        build_with(params, Box::new(GreyHog { cell: 4 })).expect("hand-crafted bases always build");
    tracker.initialize(&seq[0].0, seq[0].1).unwrap();
    let (mut ious, mut angs) = (0.0, 0.0);
    let mut size_ratio = vec![1.0];
    for (frame, truth) in &seq[1..] {
        let e = tracker.update(frame).unwrap();
        ious += iou(&e.region, truth);
        // Rectangles are symmetric under a half turn.
        let d = wrap_angle(e.region.angle - truth.angle).abs();
        angs += d.min(std::f64::consts::PI - d).to_degrees();
        if std::env::var("TRACE").is_ok() {
            eprintln!(
                "{:.1} {:.1} {:.3}",
                truth.angle.to_degrees(),
                e.region.angle.to_degrees(),
                e.confidence
            );
        }
        size_ratio.push((e.region.w * e.region.h / (truth.w * truth.h)).sqrt());
    }
    let n = (seq.len() - 1) as f64;
    let s = Score {
        iou: ious / n,
        angle_err_deg: angs / n,
        size_ratio,
    };
    let worst = s
        .size_ratio
        .iter()
        .map(|r| (r - 1.0).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "{preset}: mean IoU {:.3}, angle error {:.2}°, worst size error {:.3}",
        s.iou, s.angle_err_deg, worst
    );
    s
}

#[test]
fn rotation_presets_follow_a_spinning_target_and_beat_their_base() {
    let seq = sequence(&SynthConfig::rotating());
    assert!(seq.len() >= 100);
    for (dsr, ds) in [("cfnet-dsr", "cfnet-ds"), ("siamfc-dsr", "siamfc-ds")] {
        let r = run(dsr, &seq);
        let b = run(ds, &seq);
        assert!(r.iou >= 0.7, "{dsr}: mean IoU {}", r.iou);
        assert!(
            r.angle_err_deg <= 5.0,
            "{dsr}: mean angle error {}",
            r.angle_err_deg
        );
        assert!(r.iou > b.iou, "{dsr} {} vs {ds} {}", r.iou, b.iou);
    }
}

#[test]
fn scale_change_is_followed() {
    let cfg = SynthConfig::scaling();
    let seq = sequence(&cfg);
    // Frames where the true scale is largest and smallest (1.3 and 0.7).
    let peak = (0..seq.len())
        .max_by(|a, b| seq[*a].1.w.total_cmp(&seq[*b].1.w))
        .unwrap();
    let trough = (0..seq.len())
        .min_by(|a, b| seq[*a].1.w.total_cmp(&seq[*b].1.w))
        .unwrap();
    // The CFNet presets also with their scales resampled from one extraction (whose responses
    // must be brought back to the central window's energy, or the scale freezes).
    let pyramid = |name: &str| {
        let mut p = Params::preset(name).unwrap();
        p.set("scale.feature_pyramid", "true").unwrap();
        p
    };
    let cases = ["cfnet-ds", "cfnet-dsr", "siamfc-ds", "siamfc-dsr"]
        .map(|name| (name.to_string(), Params::preset(name).unwrap()))
        .into_iter()
        .chain(["cfnet-ds", "cfnet-dsr"].map(|name| (format!("{name}+pyramid"), pyramid(name))));
    for (preset, params) in cases {
        let s = run_with(&preset, &params, &seq);
        assert!(s.iou >= 0.6, "{preset}: mean IoU {}", s.iou);
        for t in [peak, trough, seq.len() - 1] {
            let r = s.size_ratio[t];
            assert!(
                (r - 1.0).abs() < 0.1,
                "{preset}: size ratio {r} at frame {t}"
            );
        }
    }
}

#[test]
fn default_preset_with_hand_crafted_features_follows_rotation_and_scale() {
    for cfg in [SynthConfig::rotating(), SynthConfig::scaling()] {
        let seq = sequence(&cfg);
        let mut tracker = rotrack::tracking::build(&Params::preset("default").unwrap()).unwrap();
        tracker.initialize(&seq[0].0, seq[0].1).unwrap();
        let mut total = 0.0;
        for (frame, truth) in &seq[1..] {
            total += iou(&tracker.update(frame).unwrap().region, truth);
        }
        let mean = total / (seq.len() - 1) as f64;
        eprintln!("default on {}: mean IoU {mean:.3}", cfg.name);
        assert!(mean >= 0.7, "default on {}: mean IoU {mean}", cfg.name);
    }
}

#[test]
fn cfnet_with_turned_features_follows_a_spinning_target() {
    // One search extraction a frame: the ±ζ windows' FHOG features are turned from the upright
    // window's (cells and orientation bins) instead of sampled.
    let seq = sequence(&SynthConfig::rotating());
    let mut params = Params::preset("cfnet-dsr").unwrap();
    params.set("scale.feature_pyramid", "true").unwrap();
    params.set("rotation.feature_turn", "true").unwrap();
    let mut tracker = rotrack::tracking::build(&params).unwrap();
    tracker.initialize(&seq[0].0, seq[0].1).unwrap();
    let (mut ious, mut angs) = (0.0, 0.0);
    for (frame, truth) in &seq[1..] {
        let e = tracker.update(frame).unwrap();
        ious += iou(&e.region, truth);
        let d = wrap_angle(e.region.angle - truth.angle).abs();
        angs += d.min(std::f64::consts::PI - d).to_degrees();
    }
    let n = (seq.len() - 1) as f64;
    let (iou_mean, ang_mean) = (ious / n, angs / n);
    eprintln!("cfnet-dsr, turned features: mean IoU {iou_mean:.3}, angle error {ang_mean:.2}°");
    assert!(iou_mean >= 0.7, "mean IoU {iou_mean}");
    assert!(ang_mean <= 5.0, "mean angle error {ang_mean}°");
}

#[test]
fn rotation_penalty_holds_the_angle_back() {
    // A 2°/frame turn: without a penalty siamfc-dsr follows it; a prohibitive penalty on turning
    // away from the current angle keeps the estimate near the initial angle.
    let seq = sequence(&SynthConfig::rotating());
    let run_with = |penalty: f64| {
        let mut params = Params::preset("siamfc-dsr").unwrap();
        params
            .set("rotation.penalty", &penalty.to_string())
            .unwrap();
        let mut tracker = build_with(&params, Box::new(GreyHog { cell: 4 })).unwrap();
        tracker.initialize(&seq[0].0, seq[0].1).unwrap();
        let mut turned = 0.0f64;
        for (frame, _) in &seq[1..] {
            let e = tracker.update(frame).unwrap();
            turned = turned.max(
                wrap_angle(e.region.angle - seq[0].1.angle)
                    .abs()
                    .to_degrees(),
            );
        }
        turned
    };
    let (free, held) = (run_with(1.0), run_with(1e-6));
    let truth = seq
        .iter()
        .map(|(_, t)| wrap_angle(t.angle - seq[0].1.angle).abs().to_degrees())
        .fold(0.0, f64::max);
    eprintln!("largest turn: truth {truth:.1}°, penalty 1 {free:.1}°, penalty 1e-6 {held:.1}°");
    assert!(free > 0.7 * truth, "penalty 1 turned {free}° of {truth}°");
    assert!(
        held < 0.3 * truth,
        "penalty 1e-6 still turned {held}° of {truth}°"
    );
}

#[test]
fn r_holds_the_angle_of_a_target_less_elongated_than_min_elongation() {
    let seq = sequence(&SynthConfig::rotating());
    let (start, frames) = (seq[0].1, &seq[1..40]);
    let e0 = rotrack::tracking::consistency::elongation(start.w, start.h);
    let angles = |min_elongation: f64| -> Vec<f64> {
        let mut params = Params::preset("siamfc-dsr").unwrap();
        if let Params::Siamfc(p) = &mut params {
            p.rotation.common.min_elongation = min_elongation;
        }
        let mut tracker = build_with(&params, Box::new(GreyHog { cell: 4 })).unwrap();
        tracker.initialize(&seq[0].0, start).unwrap();
        frames
            .iter()
            .map(|(f, _)| tracker.update(f).unwrap().region.angle)
            .collect()
    };
    assert!(angles(e0 * 1.01).iter().all(|&a| a == start.angle));
    assert!(angles(e0 * 0.99).iter().any(|&a| a != start.angle));
}
