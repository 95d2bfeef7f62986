//! The synthetic kinds `small-fast`, `distractors`, `out-of-view` and `full-occlusion`: their
//! ground truth is inside or outside the frame as designed, frames without the target are not
//! annotated, and they render deterministically.

use rotrack::eval::dataset::Sequence;
use rotrack::eval::region::Region;
use rotrack::geometry::RotatedRect;
use rotrack::synth::{SynthConfig, generate};

fn clean(mut cfg: SynthConfig) -> SynthConfig {
    cfg.noise_sigma = 0.0;
    cfg
}

/// True when every polygon corner of `r` lies on a pixel of a `w × h` frame.
fn inside(r: &RotatedRect, w: usize, h: usize) -> bool {
    r.corners()
        .iter()
        .all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= (w - 1) as f64 && p.y <= (h - 1) as f64)
}

#[test]
fn new_kinds_are_named_valid_and_last_100_to_200_frames() {
    for k in ["small-fast", "distractors", "out-of-view", "full-occlusion"] {
        let cfg = SynthConfig::by_name(k).unwrap();
        assert!(SynthConfig::KINDS.contains(&k));
        assert_eq!(cfg.name, k);
        cfg.validate().unwrap();
        assert!((100..=200).contains(&cfg.frames), "{k}: {}", cfg.frames);
    }
}

#[test]
fn small_fast_target_jumps_and_turns_but_stays_in_the_frame() {
    let cfg = SynthConfig::small_fast();
    let seq = generate(&cfg);
    let steps: Vec<(f64, f64)> = (1..seq.len())
        .map(|t| {
            let (a, b) = (seq.truth(t - 1), seq.truth(t));
            (b.cx - a.cx, b.cy - a.cy)
        })
        .collect();
    let speeds: Vec<f64> = steps.iter().map(|(dx, dy)| dx.hypot(*dy)).collect();
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    assert!((12.0..=25.0).contains(&mean), "mean step {mean}");
    assert!(
        speeds.iter().all(|s| (6.0..=32.0).contains(s)),
        "{speeds:?}"
    );
    let turns = steps.windows(2).filter(|w| w[0].0 * w[1].0 < 0.0).count();
    assert!(turns >= 3, "{turns} reversals in x");
    for t in 0..seq.len() {
        let r = seq.truth(t);
        assert!(inside(&r, cfg.width, cfg.height), "frame {t}: {r:?}");
        assert!((16.0..=24.0).contains(&r.w) && r.h <= 24.0);
        assert_eq!(seq.annotation(t), Some(r));
    }
    let turn = (seq.truth(1).angle - seq.truth(0).angle).to_degrees();
    assert!(turn.abs() <= 0.5, "{turn}°/frame");
    // The jitter is seeded: the same seed repeats the path, another changes it.
    assert_eq!(generate(&cfg).truth(77), seq.truth(77));
    assert_ne!(
        generate(&SynthConfig { seed: 9, ..cfg }).truth(77),
        seq.truth(77)
    );
}

#[test]
fn distractors_cross_the_target_below_it_and_render_deterministically() {
    let cfg = clean(SynthConfig::distractors());
    let (a, b) = (generate(&cfg), generate(&cfg));
    let plain = generate(&SynthConfig {
        distractors: Vec::new(),
        ..cfg.clone()
    });
    let mut crossings = [false; 2];
    let mut differs = false;
    for t in (0..a.len()).step_by(3) {
        assert_eq!(a.frame(t), b.frame(t), "frame {t}");
        assert_eq!(
            a.truth(t),
            plain.truth(t),
            "ground truth follows the target"
        );
        let r = a.truth(t);
        let (fa, fp) = (a.frame(t), plain.frame(t));
        differs |= fa != fp;
        let drawn = a.distractor_rects(t);
        for (k, d) in cfg.distractors.iter().enumerate() {
            if !(d.start..d.end).contains(&t) {
                continue;
            }
            let dt = (t - d.start) as f64;
            let (x, y) = (
                160.0 + d.offset_x + d.velocity_x * dt,
                120.0 + d.offset_y + d.velocity_y * dt,
            );
            assert!(
                drawn
                    .iter()
                    .any(|q| (q.cx - x).abs() < 1e-9 && (q.cy - y).abs() < 1e-9)
            );
            crossings[k] |= (x - r.cx).hypot(y - r.cy) < r.h / 2.0;
        }
        // Drawn below: the target's interior pixels are the same as without distractors.
        let (s, c) = r.angle.sin_cos();
        for u in [-25.0, -10.0, 0.0, 12.0, 25.0] {
            for v in [-15.0, 0.0, 15.0] {
                let (x, y) = (r.cx + c * u - s * v, r.cy + s * u + c * v);
                let (i, j) = (y.round() as usize, x.round() as usize);
                for ch in 0..3 {
                    assert_eq!(fa[[ch, i, j]], fp[[ch, i, j]], "t={t} ({i},{j})");
                }
            }
        }
    }
    assert!(differs, "the distractors are never drawn");
    assert_eq!(
        crossings,
        [true, true],
        "each distractor passes over the target"
    );
}

#[test]
fn out_of_view_frames_are_not_annotated_and_show_no_target() {
    let cfg = clean(SynthConfig::out_of_view());
    let seq = generate(&cfg);
    let absent: Vec<usize> = (0..seq.len())
        .filter(|&t| seq.annotation(t).is_none())
        .collect();
    assert!((20..=60).contains(&absent.len()), "{absent:?}");
    let (first, last) = (absent[0], *absent.last().unwrap());
    assert_eq!(last - first + 1, absent.len(), "one contiguous absence");
    assert!(first > 10 && last + 20 < seq.len(), "the target comes back");
    let empty = seq.background().mapv(|v| v.round().clamp(0.0, 255.0));
    for t in [first, (first + last) / 2, last] {
        assert_eq!(seq.frame(t), empty, "frame {t} shows the target");
    }
    for t in [first - 1, last + 1] {
        assert_ne!(seq.frame(t), empty, "frame {t} misses the target");
    }
    let dir = tempfile::tempdir().unwrap();
    seq.write_vot(dir.path()).unwrap();
    let read = Sequence::load(dir.path()).unwrap();
    for (t, g) in read.groundtruth.iter().enumerate() {
        assert_eq!(
            absent.contains(&t),
            *g == Region::Special(Region::UNKNOWN),
            "frame {t}: {g:?}"
        );
    }
}

#[test]
fn full_occlusion_hides_the_whole_target_for_20_to_40_frames() {
    let cfg = clean(SynthConfig::full_occlusion());
    let seq = generate(&cfg);
    let hidden: Vec<usize> = (0..seq.len())
        .filter(|&t| seq.occluded_fraction(t) >= 1.0)
        .collect();
    assert!((20..=40).contains(&hidden.len()), "{hidden:?}");
    assert_eq!(hidden.last().unwrap() - hidden[0] + 1, hidden.len());
    assert_eq!(seq.occluded_fraction(seq.len() - 1), 0.0, "visible again");
    let plain = generate(&SynthConfig {
        occlusion: None,
        ..cfg
    });
    let t = hidden[hidden.len() / 2];
    let r = seq.truth(t);
    let (i, j) = (r.cy.round() as usize, r.cx.round() as usize);
    let (a, b) = (seq.frame(t), plain.frame(t));
    assert!(
        (0..3)
            .map(|k| (a[[k, i, j]] - b[[k, i, j]]).abs())
            .sum::<f32>()
            > 10.0
    );
    // Fully hidden frames keep their annotation (the target is there, behind the occluder).
    assert!(hidden.iter().all(|&t| seq.annotation(t).is_some()));
}
