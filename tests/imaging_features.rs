//! Feature maps: FHOG shape, bounds, orientation convention and rotation covariance; grey and Lab
//! channels; the composite extractor.

use ndarray::{Array3, s};
use rotrack::features::colour::{Grey, Lab};
use rotrack::features::fhog::{FHOG_CHANNELS, Fhog};
use rotrack::features::{FeatureConfig, FeatureError, FeatureExtractor, HandCrafted};
use rotrack::imaging::Planar;
use rotrack::synth::{SynthConfig, generate};

/// A textured square crop around the synthetic target (noisy, so gradients point everywhere).
fn textured(n: usize, grey: bool, noise: f64) -> Planar {
    let seq = generate(&SynthConfig {
        grey,
        noise_sigma: noise,
        ..SynthConfig::rotating()
    });
    let f = seq.frame(10);
    let r = seq.truth(10);
    let (i0, j0) = (r.cy as usize - n / 2, r.cx as usize - n / 2);
    f.slice(s![.., i0..i0 + n, j0..j0 + n]).to_owned()
}

fn fhog(p: &Planar) -> Array3<f32> {
    let mut out = Array3::zeros((0, 0, 0));
    Fhog::new(4).extract(p.view(), &mut out);
    out
}

#[test]
fn fhog_shape_is_cells_of_the_patch() {
    let p = textured(64, false, 2.0);
    let f = fhog(&p.slice(s![.., ..48, ..]).to_owned());
    assert_eq!(f.dim(), (31, 12, 16));
    // Pixels past the last whole cell are binned into the border cells, the grid is H/cell × W/cell.
    let f = fhog(&p.slice(s![.., ..50, ..63]).to_owned());
    assert_eq!(f.dim(), (31, 12, 15));
    let e = Fhog::new(6);
    assert_eq!((e.channels(), e.cell_size()), (FHOG_CHANNELS, 6));
}

#[test]
fn fhog_values_respect_the_documented_bounds() {
    for grey in [false, true] {
        let f = fhog(&textured(96, grey, 4.0));
        let orient = f.slice(s![..27, .., ..]);
        let texture = f.slice(s![27.., .., ..]);
        assert!(orient.iter().all(|v| (0.0..=0.4 + 1e-6).contains(v)));
        assert!(texture.iter().all(|v| (0.0..=0.7072).contains(v)));
        // Not trivially satisfied: the map is far from zero.
        let max = orient.iter().cloned().fold(0.0, f32::max);
        assert!(max > 0.15, "largest orientation value {max}");
    }
}

#[test]
fn fhog_of_a_constant_image_is_zero() {
    let f = fhog(&Planar::from_elem((3, 32, 40), 123.0));
    assert!(f.iter().all(|v| *v == 0.0));
}

/// Sensitive bin holding the most mass, summed over the cells of the middle columns.
fn dominant_bins(p: &Planar) -> (Vec<f32>, usize) {
    let f = fhog(p);
    let hist: Vec<f32> = (0..18).map(|o| f.slice(s![o, .., 3..5]).sum()).collect();
    let best = (0..18)
        .max_by(|&a, &b| hist[a].total_cmp(&hist[b]))
        .unwrap_or(0);
    (hist, best)
}

#[test]
fn edges_activate_the_bin_of_their_gradient_direction() {
    // Dark left, bright right: gradient along +x, angle 0 → sensitive bin 0, insensitive bin 0.
    let edge = Planar::from_shape_fn((1, 32, 32), |(_, _, j)| if j < 16 { 40.0 } else { 200.0 });
    let (hist, best) = dominant_bins(&edge);
    assert_eq!(best, 0, "{hist:?}");
    assert_eq!(hist[9], 0.0);
    let f = fhog(&edge);
    let insens: Vec<f32> = (18..27).map(|o| f.slice(s![o, .., 3..5]).sum()).collect();
    assert!(
        insens[0] > 0.0 && insens[1..].iter().all(|v| *v == 0.0),
        "{insens:?}"
    );
    // Bright left, dark right: angle 180° → bin 9, same insensitive bin.
    let flipped = edge.mapv(|v| 240.0 - v);
    assert_eq!(dominant_bins(&flipped).1, 9);
    // Dark top, bright bottom: +y is 90°, halfway between bins 4 (80°) and 5 (100°).
    let horiz = Planar::from_shape_fn((1, 32, 32), |(_, i, _)| if i < 16 { 40.0 } else { 200.0 });
    let f = fhog(&horiz);
    let hist: Vec<f32> = (0..18).map(|o| f.slice(s![o, 3..5, ..]).sum()).collect();
    assert!(
        (hist[4] - hist[5]).abs() < 1e-4 * hist[4] && hist[4] > 0.0,
        "{hist:?}"
    );
    assert!(
        hist.iter()
            .enumerate()
            .all(|(o, v)| o == 4 || o == 5 || *v == 0.0)
    );
}

#[test]
fn fhog_is_exactly_covariant_under_a_180_degree_turn() {
    // Turning the image by 180° negates every gradient: sensitive bins shift by 9, insensitive
    // bins stay, the grid flips on both axes and the texture blocks swap (+,+)↔(−,−), (+,−)↔(−,+).
    let p = textured(64, false, 3.0);
    let turned = p.slice(s![.., ..;-1, ..;-1]).to_owned();
    let (a, b) = (fhog(&p), fhog(&turned));
    let n = 16;
    let mut worst = 0f32;
    for cy in 0..n {
        for cx in 0..n {
            let (ty, tx) = (n - 1 - cy, n - 1 - cx);
            for o in 0..18 {
                worst = worst.max((b[[(o + 9) % 18, ty, tx]] - a[[o, cy, cx]]).abs());
            }
            for o in 18..27 {
                worst = worst.max((b[[o, ty, tx]] - a[[o, cy, cx]]).abs());
            }
            for t in 0..4 {
                worst = worst.max((b[[27 + 3 - t, ty, tx]] - a[[27 + t, cy, cx]]).abs());
            }
        }
    }
    assert!(worst < 1e-5, "largest mismatch {worst}");
}

/// Complex first moment of the 18 sensitive bins of one cell: its direction is the cell's
/// dominant gradient direction.
fn moment(f: &Array3<f32>, cy: usize, cx: usize) -> (f64, f64) {
    (0..18).fold((0.0, 0.0), |(re, im), o| {
        let (s, c) = (o as f64 * 20f64.to_radians()).sin_cos();
        let v = f[[o, cy, cx]] as f64;
        (re + v * c, im + v * s)
    })
}

#[test]
fn fhog_orientations_turn_with_a_90_degree_rotation() {
    // rot(x', y') = img(y', N−1−x'): gradients turn by +90° (4.5 bins, so bins cannot be compared
    // one to one). Cell (cy', cx') of the rotated map is cell (nc−1−cx', cy') of the original, and
    // its orientation moment must be the original's turned by +90°.
    // Without clipping, block normalisation is a per-cell factor and only soft binning differs:
    // a pixel split between two bins contributes a vector shortened by a factor in
    // [cos 10°, 1] that changes when its angle moves by 4.5 bins, so with T = Σ_o F_o the moment
    // can move by at most 0.0152·T and its direction by asin(0.0152·T/|M|) (+0.1° slack).
    // With the default clipping it bends a little more in cells dominated by one orientation.
    let p = textured(64, true, 6.0);
    let n = 64;
    let rot = Planar::from_shape_fn((1, n, n), |(c, i, j)| p[[c, n - 1 - j, i]]);
    let nc = 16;
    for clip in [f32::INFINITY, 0.2] {
        let run = |img: &Planar| {
            let mut out = Array3::zeros((0, 0, 0));
            Fhog::with_clip(4, clip).extract(img.view(), &mut out);
            out
        };
        let (a, b) = (run(&p), run(&rot));
        let (mut errs, mut tight) = (Vec::new(), 0);
        for cy in 0..nc {
            for cx in 0..nc {
                let (m0, m1) = (moment(&a, nc - 1 - cx, cy), moment(&b, cy, cx));
                let mag = m0.0.hypot(m0.1);
                if mag < 0.05 {
                    continue;
                }
                let want = m0.1.atan2(m0.0) + std::f64::consts::FRAC_PI_2;
                let err = rotrack::geometry::wrap_angle(m1.1.atan2(m1.0) - want)
                    .abs()
                    .to_degrees();
                errs.push(err);
                if clip.is_infinite() {
                    let total: f64 = (0..18).map(|o| a[[o, nc - 1 - cx, cy]] as f64).sum();
                    let bound = (0.0152 * total / mag).min(1.0).asin().to_degrees() + 0.1;
                    assert!(
                        err <= bound,
                        "cell ({cy},{cx}): error {err}° above the bound {bound}°"
                    );
                    tight += usize::from(bound < 1.5);
                }
            }
        }
        errs.sort_by(f64::total_cmp);
        let q = |f: f64| errs[((errs.len() - 1) as f64 * f) as usize];
        assert!(
            errs.len() > 150,
            "clip {clip}: only {} textured cells",
            errs.len()
        );
        if clip.is_infinite() {
            assert!(tight > 50, "only {tight} cells with a bound under 1.5°");
        } else {
            assert!(
                q(0.5) < 1.5 && q(0.9) < 6.0,
                "clipped: median {}°, 90th percentile {}°",
                q(0.5),
                q(0.9)
            );
        }
    }
}

#[test]
fn grey_channel_is_mean_grey_per_cell() {
    let p = Planar::from_shape_fn((3, 8, 8), |(c, i, j)| (c * 40 + i * 8 + j) as f32);
    let mut out = Array3::zeros((1, 2, 2));
    let mut g = Grey::new(4);
    g.extract(p.view(), &mut out);
    // Cell (1, 0): rows 4..8, columns 0..4 → mean of i*8+j is 5.5*8 + 1.5 = 45.5, plus 40 per channel.
    let mean = |c: f32| 45.5 + 40.0 * c;
    let luma = 0.299 * mean(0.0) + 0.587 * mean(1.0) + 0.114 * mean(2.0);
    assert!((out[[0, 1, 0]] - (luma / 255.0 - 0.5)).abs() < 1e-5);
    let grey = p.slice(s![0..1, .., ..]).to_owned();
    g.extract(grey.view(), &mut out);
    assert!((out[[0, 1, 0]] - (45.5 / 255.0 - 0.5)).abs() < 1e-5);
}

#[test]
fn lab_channels_separate_colours_and_vanish_on_grey() {
    let mut lab = Lab::new(4);
    let mut out = Array3::zeros((3, 1, 1));
    lab.extract(Planar::from_elem((3, 4, 4), 128.0).view(), &mut out);
    assert!(out[[1, 0, 0]].abs() < 1e-3 && out[[2, 0, 0]].abs() < 1e-3);
    let red = Planar::from_shape_fn((3, 4, 4), |(c, _, _)| if c == 0 { 255.0 } else { 0.0 });
    lab.extract(red.view(), &mut out);
    assert!(out[[1, 0, 0]] > 0.35 && out[[2, 0, 0]] > 0.3, "{out:?}");
    let blue = Planar::from_shape_fn((3, 4, 4), |(c, _, _)| if c == 2 { 255.0 } else { 0.0 });
    lab.extract(blue.view(), &mut out);
    assert!(out[[2, 0, 0]] < -0.4, "{out:?}");
    lab.extract(Planar::from_elem((1, 4, 4), 90.0).view(), &mut out);
    assert!(out[[1, 0, 0]].abs() < 1e-3 && out[[2, 0, 0]].abs() < 1e-3);
}

#[test]
fn hand_crafted_concatenates_fhog_grey_and_lab() {
    let cfg = FeatureConfig::default();
    assert_eq!(
        (cfg.fhog, cfg.grey, cfg.colour, cfg.cell),
        (true, true, true, 4)
    );
    let mut hc = HandCrafted::new(&cfg).unwrap();
    assert_eq!((hc.channels(), hc.cell_size()), (35, 4));
    let p = textured(64, false, 2.0).slice(s![.., ..40, ..]).to_owned();
    let mut out = Array3::zeros((1, 1, 1));
    hc.extract(p.view(), &mut out);
    assert_eq!(out.dim(), (35, 10, 16));
    let mut part = Array3::zeros((0, 0, 0));
    Fhog::new(4).extract(p.view(), &mut part);
    assert_eq!(out.slice(s![..31, .., ..]), part);
    Grey::new(4).extract(p.view(), &mut part);
    assert_eq!(out.slice(s![31..32, .., ..]), part);
    Lab::new(4).extract(p.view(), &mut part);
    assert_eq!(out.slice(s![32.., .., ..]), part);
    // Scratch buffers carry no state between calls, whatever the patch size in between.
    let first = out.clone();
    hc.extract(textured(96, false, 0.0).view(), &mut out);
    hc.extract(p.view(), &mut out);
    assert_eq!(out, first);
    let only_grey = FeatureConfig {
        fhog: false,
        colour: false,
        ..cfg.clone()
    };
    assert_eq!(HandCrafted::new(&only_grey).unwrap().channels(), 1);
}

#[test]
fn feature_config_is_checked_and_serde_friendly() {
    let none = FeatureConfig {
        fhog: false,
        grey: false,
        colour: false,
        cell: 4,
    };
    assert_eq!(
        HandCrafted::new(&none).err(),
        Some(FeatureError::NoChannels)
    );
    assert_eq!(
        HandCrafted::new(&FeatureConfig {
            cell: 0,
            ..FeatureConfig::default()
        })
        .err(),
        Some(FeatureError::Cell(0))
    );
    let parsed: FeatureConfig = serde_json::from_str(r#"{"colour": false}"#).unwrap();
    assert_eq!(
        parsed,
        FeatureConfig {
            colour: false,
            ..FeatureConfig::default()
        }
    );
    assert!(serde_json::from_str::<FeatureConfig>(r#"{"hog": true}"#).is_err());
}

#[test]
fn odd_patches_do_not_panic() {
    let mut hc = HandCrafted::new(&FeatureConfig::default()).unwrap();
    let mut out = Array3::zeros((0, 0, 0));
    hc.extract(Planar::zeros((3, 3, 3)).view(), &mut out);
    assert_eq!(out.dim(), (35, 0, 0));
    hc.extract(Planar::zeros((0, 8, 8)).view(), &mut out);
    assert!(out.iter().all(|v| *v == 0.0));
    let big = textured(64, false, 0.0);
    hc.extract(big.slice(s![.., ..;2, ..]).view(), &mut out);
    assert_eq!(out.dim(), (35, 8, 16));
}
