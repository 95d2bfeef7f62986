//! Tracking edge cases for every preset in `PRESETS`: targets leaving the frame, tiny and
//! frame-sized targets, grey and 16-bit PNG frames, a 4K frame, and a bounded feature grid.
//! Every estimate must be finite with a positive size; no preset may panic or refuse a frame.

use std::io::Cursor;

use rotrack::features::{FeatureConfig, HandCrafted};
use rotrack::geometry::RotatedRect;
use rotrack::imaging::Planar;
use rotrack::imaging::decode;
use rotrack::tracking::params::PRESETS;
use rotrack::tracking::sampling::Sampler;
use rotrack::tracking::{self, Estimate, Params};

/// Deterministic hash noise in 0..1.
fn noise(x: usize, y: usize, seed: u64) -> f32 {
    let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ seed;
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h % 1000) as f32 / 1000.0
}

/// A `channels × h × w` frame: a smooth noisy background and a checkered `tw × th` target centred
/// at `(cx, cy)` (pixel-index coordinates), clipped to the frame.
fn frame(channels: usize, w: usize, h: usize, cx: f64, cy: f64, tw: f64, th: f64) -> Planar {
    let mut f = Planar::zeros((channels, h, w));
    for i in 0..h {
        for j in 0..w {
            let (dx, dy) = (j as f64 - cx, i as f64 - cy);
            let inside = dx.abs() <= (tw - 1.0) / 2.0 + 0.5 && dy.abs() <= (th - 1.0) / 2.0 + 0.5;
            for c in 0..channels {
                f[[c, i, j]] = if inside {
                    // Checker of 4-pixel squares relative to the target, two colours per channel.
                    let check = (((dx + 1000.0) / 4.0).floor() as i64
                        + ((dy + 1000.0) / 4.0).floor() as i64)
                        % 2;
                    if check == 0 {
                        230.0 - 40.0 * c as f32
                    } else {
                        30.0 + 50.0 * c as f32
                    }
                } else {
                    90.0 + 60.0 * noise(j / 3, i / 3, c as u64)
                };
            }
        }
    }
    f
}

fn assert_finite(preset: &str, case: &str, t: usize, e: &Estimate) {
    let r = e.region;
    assert!(
        [r.cx, r.cy, r.w, r.h, r.angle, e.confidence]
            .iter()
            .all(|v| v.is_finite()),
        "{preset}/{case} frame {t}: non-finite estimate {e:?}"
    );
    assert!(
        r.w > 0.0 && r.h > 0.0,
        "{preset}/{case} frame {t}: empty estimate {e:?}"
    );
}

/// Initialises `preset` on `frames[0]` with `target`, then updates on the rest; checks every estimate.
fn run(preset: &str, case: &str, frames: &[Planar], target: RotatedRect) -> Vec<Estimate> {
    let params = Params::preset(preset).unwrap_or_else(|e| panic!("preset {preset}: {e}"));
    let mut tracker = tracking::build(&params).unwrap_or_else(|e| panic!("build {preset}: {e}"));
    let mut out = Vec::new();
    let e = tracker
        .initialize(&frames[0], target)
        .unwrap_or_else(|e| panic!("{preset}/{case}: initialize failed: {e}"));
    assert_finite(preset, case, 0, &e);
    out.push(e);
    for (t, f) in frames.iter().enumerate().skip(1) {
        let e = tracker
            .update(f)
            .unwrap_or_else(|e| panic!("{preset}/{case}: update {t} failed: {e}"));
        assert_finite(preset, case, t, &e);
        out.push(e);
    }
    out
}

#[test]
fn target_touching_and_leaving_the_border() {
    // A 24×24 target moving right 10 px/frame from the centre of a 160×120 frame until its
    // centre is 40 px outside, then coming back.
    let (w, h) = (160, 120);
    let xs: Vec<f64> = (0..14)
        .map(|t| 80.0 + 10.0 * t as f64)
        .chain((0..6).map(|t| 200.0 - 20.0 * t as f64))
        .collect();
    let frames: Vec<Planar> = xs
        .iter()
        .map(|&x| frame(3, w, h, x, 60.0, 24.0, 24.0))
        .collect();
    for preset in PRESETS {
        let est = run(
            preset,
            "border",
            &frames,
            RotatedRect::new(80.0, 60.0, 24.0, 24.0, 0.0),
        );
        // The reported centre may sit on the border but the tracker keeps a finite estimate.
        assert_eq!(est.len(), frames.len());
    }
}

#[test]
fn target_in_a_corner_and_at_the_top_edge() {
    let (w, h) = (96, 80);
    let frames: Vec<Planar> = (0..8)
        .map(|t| frame(3, w, h, 2.0 - t as f64, 1.0 - t as f64, 20.0, 16.0))
        .collect();
    for preset in PRESETS {
        run(
            preset,
            "corner",
            &frames,
            RotatedRect::new(2.0, 1.0, 20.0, 16.0, 0.0),
        );
    }
}

#[test]
fn tiny_four_by_four_target() {
    let frames: Vec<Planar> = (0..8)
        .map(|t| frame(3, 64, 48, 30.0 + t as f64, 24.0, 4.0, 4.0))
        .collect();
    for preset in PRESETS {
        run(
            preset,
            "4x4",
            &frames,
            RotatedRect::new(30.0, 24.0, 4.0, 4.0, 0.0),
        );
    }
}

#[test]
fn target_as_large_as_the_frame() {
    let (w, h) = (120, 90);
    let frames: Vec<Planar> = (0..6)
        .map(|t| frame(3, w, h, 59.5 + t as f64, 44.5, w as f64, h as f64))
        .collect();
    for preset in PRESETS {
        run(
            preset,
            "frame-sized",
            &frames,
            RotatedRect::new(59.5, 44.5, w as f64, h as f64, 0.0),
        );
    }
}

#[test]
fn target_larger_than_the_frame_and_rotated() {
    let frames: Vec<Planar> = (0..4)
        .map(|_| frame(3, 80, 60, 40.0, 30.0, 60.0, 40.0))
        .collect();
    for preset in PRESETS {
        run(
            preset,
            "oversize",
            &frames,
            RotatedRect::new(40.0, 30.0, 200.0, 150.0, 0.7),
        );
    }
}

#[test]
fn grey_one_channel_frames() {
    let frames: Vec<Planar> = (0..8)
        .map(|t| frame(1, 128, 96, 60.0 + 2.0 * t as f64, 48.0, 30.0, 20.0))
        .collect();
    for preset in PRESETS {
        run(
            preset,
            "grey",
            &frames,
            RotatedRect::new(60.0, 48.0, 30.0, 20.0, 0.0),
        );
    }
}

/// Encodes `f` (1 or 3 channels) as a 16-bit PNG (value·257) and decodes it back.
fn png16_roundtrip(f: &Planar) -> Planar {
    let (c, h, w) = f.dim();
    let mut bytes = Vec::new();
    let px = |ch: usize, i: usize, j: usize| (f[[ch, i, j]].clamp(0.0, 255.0) * 257.0) as u16;
    let dynimg = if c == 1 {
        image::DynamicImage::ImageLuma16(image::ImageBuffer::from_fn(w as u32, h as u32, |x, y| {
            image::Luma([px(0, y as usize, x as usize)])
        }))
    } else {
        image::DynamicImage::ImageRgb16(image::ImageBuffer::from_fn(w as u32, h as u32, |x, y| {
            image::Rgb([0, 1, 2].map(|ch| px(ch, y as usize, x as usize)))
        }))
    };
    dynimg
        .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .expect("encode png16");
    decode::from_bytes(&bytes, "png16").expect("decode png16")
}

#[test]
fn sixteen_bit_png_frames_grey_and_rgb() {
    for channels in [1, 3] {
        let frames: Vec<Planar> = (0..6)
            .map(|t| {
                png16_roundtrip(&frame(
                    channels,
                    96,
                    72,
                    40.0 + 2.0 * t as f64,
                    36.0,
                    24.0,
                    18.0,
                ))
            })
            .collect();
        let (c, h, w) = frames[0].dim();
        assert_eq!((h, w), (72, 96));
        assert!(c == 1 || c == 3, "decoded 16-bit PNG has {c} channels");
        let max = frames[0].iter().cloned().fold(0.0f32, f32::max);
        assert!(
            max > 200.0 && max <= 255.0 + 1e-3,
            "16-bit PNG decoded to 0..255, max {max}"
        );
        for preset in PRESETS {
            run(
                preset,
                &format!("png16-{channels}ch"),
                &frames,
                RotatedRect::new(40.0, 36.0, 24.0, 18.0, 0.0),
            );
        }
    }
}

#[test]
fn four_k_frames_small_and_large_target() {
    let (w, h) = (3840, 2160);
    let small: Vec<Planar> = (0..3)
        .map(|t| frame(3, w, h, 1900.0 + 6.0 * t as f64, 1000.0, 120.0, 80.0))
        .collect();
    for preset in PRESETS {
        run(
            preset,
            "4k-small",
            &small,
            RotatedRect::new(1900.0, 1000.0, 120.0, 80.0, 0.0),
        );
        // A target covering most of the 4K frame: the grid must stay bounded (see the next test).
        run(
            preset,
            "4k-large",
            &small[..2],
            RotatedRect::new(1919.5, 1079.5, 3000.0, 1800.0, 0.2),
        );
    }
}

#[test]
fn feature_grid_is_bounded_by_max_cells_for_any_target() {
    for preset in PRESETS {
        let (f, window) = match Params::preset(preset).expect("preset") {
            Params::Siamfc(s) => (s.features, s.window),
            Params::Cfnet(c) => (c.features, c.window),
            Params::Nano(_) => panic!("{preset} is not hand-crafted"),
        };
        let cfg = FeatureConfig {
            fhog: f.fhog,
            grey: f.grey,
            colour: f.colour,
            cell: f.cell,
        };
        let bound = window.max_cells.max(8);
        for (tw, th) in [
            (4.0, 4.0),
            (1.0, 1.0),
            (3840.0, 2160.0),
            (16384.0, 3.0),
            (3.0, 16384.0),
            (1e6, 1e6),
        ] {
            let ex = HandCrafted::new(&cfg).expect("extractor");
            let s = Sampler::new(Box::new(ex), tw, th, &window);
            assert!(
                s.gh >= 8 && s.gw >= 8,
                "{preset} {tw}x{th}: grid {}x{} below the minimum",
                s.gh,
                s.gw
            );
            assert!(
                s.gh <= bound && s.gw <= bound,
                "{preset} {tw}x{th}: grid {}x{} exceeds max_cells {bound}",
                s.gh,
                s.gw
            );
            assert!(
                s.cell_pixels().is_finite() && s.cell_pixels() > 0.0,
                "{preset} {tw}x{th}"
            );
        }
    }
}

#[test]
fn a_flat_frame_and_a_constant_target_stay_finite() {
    // No texture at all: every response is flat, normalisations divide by ~0.
    let flat = Planar::from_elem((3, 64, 64), 128.0);
    let frames = vec![flat.clone(), flat.clone(), Planar::zeros((3, 64, 64)), flat];
    for preset in PRESETS {
        run(
            preset,
            "flat",
            &frames,
            RotatedRect::new(32.0, 32.0, 16.0, 16.0, 0.0),
        );
    }
}

#[test]
fn frame_size_change_mid_sequence_is_not_a_panic() {
    let frames = [
        frame(3, 128, 96, 64.0, 48.0, 24.0, 24.0),
        frame(3, 64, 48, 32.0, 24.0, 24.0, 24.0),
        frame(1, 200, 150, 64.0, 48.0, 24.0, 24.0),
    ];
    for preset in PRESETS {
        let params = Params::preset(preset).expect("preset");
        let mut tr = tracking::build(&params).expect("build");
        tr.initialize(&frames[0], RotatedRect::new(64.0, 48.0, 24.0, 24.0, 0.0))
            .expect("init");
        for (t, f) in frames.iter().enumerate().skip(1) {
            // A refusal is acceptable here; a panic or a non-finite estimate is not.
            if let Ok(e) = tr.update(f) {
                assert_finite(preset, "resize", t, &e);
            }
        }
    }
}
