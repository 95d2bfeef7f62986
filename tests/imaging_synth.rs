//! Synthetic sequences: determinism, ground truth agreeing with the rendered target, VOT output.

use rotrack::geometry::{Point, RotatedRect};
use rotrack::synth::{FrameFormat, SynthConfig, generate};

/// A clean (no noise, no blur) copy of a configuration.
fn clean(mut cfg: SynthConfig) -> SynthConfig {
    cfg.noise_sigma = 0.0;
    cfg.blur_sigma = 0.0;
    cfg
}

/// Local target coordinates `(u, v)` of pixel `(x, y)` for a truth rect, in unscaled target pixels.
fn local(r: &RotatedRect, scale: f64, x: f64, y: f64) -> (f64, f64) {
    let (s, c) = r.angle.sin_cos();
    let (dx, dy) = (x - r.cx, y - r.cy);
    ((c * dx + s * dy) / scale, (-s * dx + c * dy) / scale)
}

#[test]
fn same_seed_gives_identical_frames_and_other_seed_differs() {
    let cfg = SynthConfig::rotating();
    let (a, b) = (generate(&cfg), generate(&cfg));
    for t in [0, 17, 119] {
        assert_eq!(a.frame(t), b.frame(t), "frame {t}");
        assert_eq!(a.truth(t), b.truth(t));
    }
    let other = generate(&SynthConfig { seed: 2, ..cfg });
    assert_ne!(a.frame(5), other.frame(5));
}

#[test]
fn frame_is_independent_of_render_order() {
    let seq = generate(&SynthConfig::occluded());
    let late_first = seq.frame(60);
    let _ = seq.frame(3);
    assert_eq!(seq.frame(60), late_first);
}

#[test]
fn long_sequences_are_cheap_to_create_and_render_late_frames() {
    let seq = generate(&SynthConfig {
        frames: 10_000,
        ..SynthConfig::rotating()
    });
    assert_eq!(seq.len(), 10_000);
    let f = seq.frame(9_999);
    assert_eq!(f.dim(), (3, 240, 320));
    assert!(
        f.iter()
            .all(|v| (0.0..=255.0).contains(v) && v.fract() == 0.0)
    );
}

#[test]
fn motion_follows_the_configured_rotation_and_scale() {
    let seq = generate(&SynthConfig::rotating());
    let step = rotrack::geometry::wrap_angle(seq.truth(11).angle - seq.truth(10).angle);
    assert!((step - 2f64.to_radians()).abs() < 1e-12, "{step}");
    let sc = generate(&SynthConfig::scaling());
    let sizes: Vec<f64> = (0..120).map(|t| sc.truth(t).w / 64.0).collect();
    let (lo, hi) = sizes
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &s| (l.min(s), h.max(s)));
    assert!(
        (hi - 1.3).abs() < 0.01 && (lo - 0.7).abs() < 0.01,
        "{lo} {hi}"
    );
    // Speed of the translating preset: a few pixels per frame, never a jump.
    let tr = generate(&SynthConfig::translating());
    let max_step = (1..120)
        .map(|t| {
            let (a, b) = (tr.truth(t - 1), tr.truth(t));
            (b.cx - a.cx).hypot(b.cy - a.cy)
        })
        .fold(0.0, f64::max);
    assert!(max_step > 4.0 && max_step < 8.0, "{max_step}");
}

#[test]
fn rendered_target_matches_truth_and_texture() {
    for cfg in [SynthConfig::rotating(), SynthConfig::scaling()] {
        let seq = generate(&clean(cfg));
        for t in [0usize, 23, 50, 97] {
            let frame = seq.frame(t);
            let r = seq.truth(t);
            let s = seq.scale(t);
            let bg = seq.background();
            let (_, h, w) = frame.dim();
            let (mut inside_err, mut inside_n) = (0.0f64, 0usize);
            let (mut outside_bad, mut outside_n) = (0usize, 0usize);
            for i in 0..h {
                for j in 0..w {
                    let (u, v) = local(&r, s, j as f64, i as f64);
                    // Half a pixel diagonal (in target units) away from the edge on either side.
                    let margin = 0.75 / s;
                    let (hw, hh) = (32.0, 20.0);
                    if u.abs() < hw - margin && v.abs() < hh - margin {
                        let tex = seq.texture_at(u, v);
                        inside_err += (0..3)
                            .map(|k| (frame[[k, i, j]] - tex[k]).abs() as f64)
                            .sum::<f64>()
                            / 3.0;
                        inside_n += 1;
                    } else if u.abs() > hw + margin || v.abs() > hh + margin {
                        outside_n += 1;
                        if (0..3).any(|k| (frame[[k, i, j]] - bg[[k, i, j]].round()).abs() > 0.5) {
                            outside_bad += 1;
                        }
                    }
                }
            }
            let area = r.w * r.h;
            assert!(
                (inside_n as f64) > 0.85 * area,
                "t={t}: {inside_n} interior pixels for area {area}"
            );
            assert!(
                inside_err / (inside_n as f64) < 3.0,
                "t={t}: mean |frame - texture| = {}",
                inside_err / inside_n as f64
            );
            assert_eq!(
                outside_bad, 0,
                "t={t}: {outside_bad}/{outside_n} background pixels changed"
            );
        }
    }
}

#[test]
fn target_is_not_rotation_symmetric() {
    let seq = generate(&clean(SynthConfig::rotating()));
    // Compare the texture with itself turned by 180° around the centre.
    let mut diff = 0.0;
    let mut n = 0;
    for a in -14..=14 {
        for b in -8..=8 {
            let (u, v) = (a as f64 * 2.0, b as f64 * 2.0);
            let (p, q) = (seq.texture_at(u, v), seq.texture_at(-u, -v));
            diff += (0..3).map(|k| (p[k] - q[k]).abs()).sum::<f32>() as f64 / 3.0;
            n += 1;
        }
    }
    assert!(
        diff / n as f64 > 15.0,
        "mean difference to the 180° turn: {}",
        diff / n as f64
    );
}

#[test]
fn occluder_hides_the_target_in_its_frame_range_only() {
    let seq = generate(&clean(SynthConfig::occluded()));
    assert_eq!(seq.occluded_fraction(10), 0.0);
    assert!(seq.occluder_rect(39).is_none() && seq.occluder_rect(80).is_none());
    let peak = (40..80)
        .map(|t| seq.occluded_fraction(t))
        .fold(0.0, f64::max);
    assert!(peak > 0.4 && peak < 0.9, "peak occlusion {peak}");
    // The occluder really changes the pixels at the target centre at mid-range.
    let plain = generate(&clean(SynthConfig {
        occlusion: None,
        ..SynthConfig::occluded()
    }));
    let r = seq.truth(60);
    let (i, j) = (r.cy.round() as usize, r.cx.round() as usize);
    let (a, b) = (seq.frame(60), plain.frame(60));
    assert!(
        (0..3)
            .map(|k| (a[[k, i, j]] - b[[k, i, j]]).abs())
            .sum::<f32>()
            > 10.0
    );
}

#[test]
fn grey_frames_have_one_channel_of_luma() {
    let cfg = clean(SynthConfig::translating());
    let rgb = generate(&cfg).frame(7);
    let grey = generate(&SynthConfig { grey: true, ..cfg }).frame(7);
    assert_eq!(grey.dim(), (1, 240, 320));
    let (i, j) = (100, 150);
    let luma = 0.299 * rgb[[0, i, j]] + 0.587 * rgb[[1, i, j]] + 0.114 * rgb[[2, i, j]];
    assert!((grey[[0, i, j]] - luma).abs() <= 1.5);
}

#[test]
fn write_vot_produces_a_readable_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        frames: 6,
        format: FrameFormat::Png,
        ..SynthConfig::occluded().stretched(6)
    };
    let seq = generate(&cfg);
    seq.write_vot(dir.path()).unwrap();
    let meta = std::fs::read_to_string(dir.path().join("sequence")).unwrap();
    for line in [
        "channels.color=color/%08d.png",
        "fps=30",
        "format=default",
        "name=occluded",
        "width=320",
        "height=240",
        "length=6",
    ] {
        assert!(meta.lines().any(|l| l == line), "missing {line} in\n{meta}");
    }
    let gt = std::fs::read_to_string(dir.path().join("groundtruth.txt")).unwrap();
    let lines: Vec<&str> = gt.lines().collect();
    assert_eq!(lines.len(), 6);
    for (t, line) in lines.iter().enumerate() {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v.len(), 8);
        let pts: Vec<Point> = v.chunks(2).map(|p| Point::new(p[0], p[1])).collect();
        let back = RotatedRect::from_polygon(&pts).unwrap();
        let want = seq.truth(t);
        assert!((back.cx - want.cx).abs() < 1e-3 && (back.w - want.w).abs() < 1e-3);
        assert!(rotrack::geometry::wrap_angle(back.angle - want.angle).abs() < 1e-3);
    }
    // PNG frames decode to exactly the rendered frames.
    for t in [0, 5] {
        let img =
            rotrack::imaging::decode::load(&dir.path().join(format!("color/{:08}.png", t + 1)))
                .unwrap();
        assert_eq!(img, seq.frame(t), "frame {t}");
    }
    assert!(!dir.path().join("color/00000007.png").exists());
    let tags = std::fs::read_to_string(dir.path().join("occlusion.tag")).unwrap();
    assert_eq!(tags.lines().count(), 6);
}

#[test]
fn jpeg_frames_are_close_to_the_rendered_frames() {
    let dir = tempfile::tempdir().unwrap();
    let seq = generate(&SynthConfig {
        frames: 2,
        ..SynthConfig::rotating()
    });
    seq.write_vot(dir.path()).unwrap();
    let img = rotrack::imaging::decode::load(&dir.path().join("color/00000002.jpg")).unwrap();
    let f = seq.frame(1);
    let mae = img
        .iter()
        .zip(f.iter())
        .map(|(a, b)| (a - b).abs() as f64)
        .sum::<f64>()
        / f.len() as f64;
    assert!(mae < 4.0, "JPEG mean abs error {mae}");
}

#[test]
fn invalid_configurations_are_reported_and_clamped() {
    let bad = SynthConfig {
        width: 0,
        ..SynthConfig::default()
    };
    assert!(bad.validate().is_err());
    assert!(
        SynthConfig {
            target_w: f64::NAN,
            ..SynthConfig::default()
        }
        .validate()
        .is_err()
    );
    assert!(
        SynthConfig {
            supersample: 0,
            ..SynthConfig::default()
        }
        .validate()
        .is_err()
    );
    for k in SynthConfig::KINDS {
        SynthConfig::by_name(k).unwrap().validate().unwrap();
    }
    // generate() never panics: it clamps.
    let seq = generate(&SynthConfig {
        target_w: f64::INFINITY,
        ..bad
    });
    assert_eq!(seq.frame(0).dim(), (3, 240, 8));
}
