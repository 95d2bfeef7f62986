//! Rotated, scaled sampling: identity, exactness on linear images, 90° turns, round trips,
//! the sub-pixel centre convention, replicated borders, the constant border and the two-thread row
//! split.

use ndarray::{Array3, s};
use rotrack::imaging::Planar;
use rotrack::imaging::warp::{Border, Warp, sample_into, sample_planes};

/// A deterministic textured frame.
fn textured(ch: usize, h: usize, w: usize) -> Planar {
    Array3::from_shape_fn((ch, h, w), |(c, i, j)| {
        ((i * 31 + j * 17 + c * 57 + (i * j) % 13) % 256) as f32
    })
}

/// A smooth frame (low-frequency sinusoids), for round trips where bilinear error must be small.
fn smooth(h: usize, w: usize) -> Planar {
    Array3::from_shape_fn((1, h, w), |(_, i, j)| {
        let (x, y) = (j as f32, i as f32);
        128.0 + 50.0 * (x * 0.15).sin() * (y * 0.11).cos() + 30.0 * ((x + y) * 0.07).sin()
    })
}

#[test]
fn identity_warp_reproduces_the_frame_exactly() {
    let f = textured(3, 17, 24);
    let mut out = Planar::zeros((3, 17, 24));
    sample_into(
        f.view(),
        &Warp {
            cx: 11.5,
            cy: 8.0,
            angle: 0.0,
            scale: 1.0,
        },
        Border::Replicate,
        &mut out,
    );
    assert_eq!(out, f);
}

#[test]
fn bilinear_sampling_is_exact_on_a_linear_image_for_any_angle_and_scale() {
    // Bilinear interpolation reproduces affine functions exactly, so every sample inside the frame
    // must equal the function at the documented sampling position.
    let (a, b, c0) = (0.7f64, -0.4f64, 90.0f64);
    let f = Array3::from_shape_fn((1, 60, 80), |(_, i, j)| {
        (a * j as f64 + b * i as f64 + c0) as f32
    });
    for (angle, scale) in [
        (0.3f64, 1.0f64),
        (-1.1, 0.6),
        (2.5, 1.7),
        (std::f64::consts::FRAC_PI_2, 1.0),
    ] {
        let w = Warp {
            cx: 41.3,
            cy: 28.7,
            angle,
            scale,
        };
        let mut out = Planar::zeros((1, 15, 20));
        sample_into(f.view(), &w, Border::Replicate, &mut out);
        let (sn, cs) = angle.sin_cos();
        for i in 0..15 {
            for j in 0..20 {
                let (u, v) = ((j as f64 - 9.5) * scale, (i as f64 - 7.0) * scale);
                let (x, y) = (w.cx + cs * u - sn * v, w.cy + sn * u + cs * v);
                let want = a * x + b * y + c0;
                assert!(
                    (out[[0, i, j]] as f64 - want).abs() < 1e-3,
                    "angle {angle} at ({i},{j})"
                );
            }
        }
    }
}

#[test]
fn rotation_by_90_degrees_is_a_transpose_and_flip() {
    // Frame H×W, output W×H centred: out[i, j] = frame[j, W-1-i].
    let (h, w) = (9usize, 14usize);
    let f = textured(2, h, w);
    let mut out = Planar::zeros((2, w, h));
    let warp = Warp {
        cx: (w as f64 - 1.0) / 2.0,
        cy: (h as f64 - 1.0) / 2.0,
        angle: std::f64::consts::FRAC_PI_2,
        scale: 1.0,
    };
    sample_into(f.view(), &warp, Border::Replicate, &mut out);
    for c in 0..2 {
        for i in 0..w {
            for j in 0..h {
                assert!(
                    (out[[c, i, j]] - f[[c, j, w - 1 - i]]).abs() < 1e-3,
                    "({c},{i},{j})"
                );
            }
        }
    }
}

#[test]
fn rotating_then_rotating_back_round_trips_the_interior() {
    let f = smooth(64, 64);
    let theta = 0.61;
    let mut rotated = Planar::zeros((1, 91, 91));
    sample_into(
        f.view(),
        &Warp {
            cx: 31.5,
            cy: 31.5,
            angle: theta,
            scale: 1.0,
        },
        Border::Replicate,
        &mut rotated,
    );
    let mut back = Planar::zeros((1, 64, 64));
    sample_into(
        rotated.view(),
        &Warp {
            cx: 45.0,
            cy: 45.0,
            angle: -theta,
            scale: 1.0,
        },
        Border::Replicate,
        &mut back,
    );
    let (mut max, mut sum, mut n) = (0f32, 0f32, 0);
    for i in 8..56 {
        for j in 8..56 {
            let e = (back[[0, i, j]] - f[[0, i, j]]).abs();
            max = max.max(e);
            sum += e;
            n += 1;
        }
    }
    assert!(
        sum / (n as f32) < 0.5 && max < 2.0,
        "mean {} max {max}",
        sum / n as f32
    );
    // A different angle back does not round-trip: the test can fail.
    sample_into(
        rotated.view(),
        &Warp {
            cx: 45.0,
            cy: 45.0,
            angle: -theta + 0.2,
            scale: 1.0,
        },
        Border::Replicate,
        &mut back,
    );
    let wrong: f32 = (8..56)
        .flat_map(|i| (8..56).map(move |j| (i, j)))
        .map(|(i, j)| (back[[0, i, j]] - f[[0, i, j]]).abs())
        .sum();
    assert!(wrong / (n as f32) > 2.0);
}

#[test]
fn sub_pixel_centre_averages_neighbours() {
    let f = textured(1, 6, 8);
    let mut out = Planar::zeros((1, 1, 1));
    sample_into(
        f.view(),
        &Warp {
            cx: 3.5,
            cy: 2.0,
            angle: 0.0,
            scale: 1.0,
        },
        Border::Replicate,
        &mut out,
    );
    assert_eq!(out[[0, 0, 0]], (f[[0, 2, 3]] + f[[0, 2, 4]]) / 2.0);
    sample_into(
        f.view(),
        &Warp {
            cx: 3.0,
            cy: 4.5,
            angle: 0.0,
            scale: 1.0,
        },
        Border::Replicate,
        &mut out,
    );
    assert_eq!(out[[0, 0, 0]], (f[[0, 4, 3]] + f[[0, 5, 3]]) / 2.0);
    // An even-sized patch centred on a pixel centre samples half a pixel either side.
    let mut two = Planar::zeros((1, 1, 2));
    sample_into(
        f.view(),
        &Warp {
            cx: 3.0,
            cy: 2.0,
            angle: 0.0,
            scale: 1.0,
        },
        Border::Replicate,
        &mut two,
    );
    assert_eq!(two[[0, 0, 0]], (f[[0, 2, 2]] + f[[0, 2, 3]]) / 2.0);
    assert_eq!(two[[0, 0, 1]], (f[[0, 2, 3]] + f[[0, 2, 4]]) / 2.0);
}

#[test]
fn outside_the_frame_replicates_the_border() {
    let f = textured(3, 10, 12);
    let mut out = Planar::zeros((3, 5, 5));
    sample_into(
        f.view(),
        &Warp {
            cx: -40.0,
            cy: 4.0,
            angle: 0.0,
            scale: 1.0,
        },
        Border::Replicate,
        &mut out,
    );
    for c in 0..3 {
        for i in 0..5 {
            assert_eq!(out[[c, i, 0]], f[[c, 2 + i, 0]]);
            assert_eq!(out[[c, i, 4]], f[[c, 2 + i, 0]]);
        }
    }
    sample_into(
        f.view(),
        &Warp {
            cx: 100.0,
            cy: 100.0,
            angle: 0.4,
            scale: 2.0,
        },
        Border::Replicate,
        &mut out,
    );
    assert!(
        out.iter()
            .step_by(25)
            .zip(0..3)
            .all(|(v, c)| *v == f[[c, 9, 11]])
    );
}

#[test]
fn non_contiguous_views_and_odd_inputs_are_handled() {
    let big = textured(3, 20, 30);
    let view = big.slice(s![.., 2..12;1, 5..25;2]);
    let owned = view.to_owned();
    let w = Warp {
        cx: 4.2,
        cy: 4.9,
        angle: 0.8,
        scale: 0.9,
    };
    let (mut a, mut b) = (Planar::zeros((3, 7, 7)), Planar::zeros((3, 7, 7)));
    sample_into(view, &w, Border::Replicate, &mut a);
    sample_into(owned.view(), &w, Border::Replicate, &mut b);
    assert_eq!(a, b);
    // Non-finite warps and empty frames give zeros; a 1-channel frame fills 3 output channels.
    sample_into(
        owned.view(),
        &Warp { cx: f64::NAN, ..w },
        Border::Replicate,
        &mut a,
    );
    assert!(a.iter().all(|v| *v == 0.0));
    sample_into(
        Planar::zeros((3, 0, 4)).view(),
        &w,
        Border::Replicate,
        &mut a,
    );
    assert!(a.iter().all(|v| *v == 0.0));
    let grey = owned.slice(s![0..1, .., ..]).to_owned();
    sample_into(grey.view(), &w, Border::Replicate, &mut a);
    let mut one = Planar::zeros((1, 7, 7));
    sample_into(grey.view(), &w, Border::Replicate, &mut one);
    for c in 0..3 {
        assert_eq!(a.slice(s![c, .., ..]), one.slice(s![0, .., ..]));
    }
}

#[test]
fn extreme_finite_warps_read_only_frame_pixels() {
    // Coordinates that overflow to ±∞ (or ∞ − ∞ = NaN) must still read pixels of the frame:
    // every finite output lies within the frame's range. Frames of one row, one column and one
    // pixel have no right or lower neighbour to step to.
    for (h, w) in [(1, 1), (1, 9), (9, 1), (6, 7)] {
        let f = textured(3, h, w);
        let (lo, hi) = f
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        for (cx, scale, angle) in [
            (1e300, 1e300, 0.7),
            (-1e300, 1e10, 2.5),
            (3.0, f64::MAX, -1.2),
            (f64::MAX, 1.0, 0.0),
            (-0.49, 1e-300, 3.1),
        ] {
            let mut out = Planar::zeros((3, 9, 9));
            sample_into(
                f.view(),
                &Warp {
                    cx,
                    cy: -cx,
                    angle,
                    scale,
                },
                Border::Replicate,
                &mut out,
            );
            assert!(
                out.iter()
                    .filter(|v| v.is_finite())
                    .all(|&v| (lo..=hi).contains(&v)),
                "{h}×{w} frame, warp ({cx}, {scale}, {angle})"
            );
        }
    }
}

#[test]
fn a_constant_border_changes_only_samples_whose_taps_leave_the_frame() {
    let f = textured(3, 40, 50);
    let fill = [-7.0, 300.0, 1.5];
    for (cx, cy, angle, scale) in [
        (25.0, 20.0, 0.0, 1.0),
        (3.2, 4.7, 0.4, 1.3),
        (48.0, 38.5, -2.2, 0.8),
        (-20.0, 15.0, 1.0, 1.0),
        (25.0, 20.0, std::f64::consts::FRAC_PI_2, 2.5),
    ] {
        let w = Warp {
            cx,
            cy,
            angle,
            scale,
        };
        let (mut rep, mut con) = (Planar::zeros((3, 31, 29)), Planar::zeros((3, 31, 29)));
        sample_into(f.view(), &w, Border::Replicate, &mut rep);
        sample_into(f.view(), &w, Border::Constant(fill), &mut con);
        let (s, c) = angle.sin_cos();
        for i in 0..31 {
            for j in 0..29 {
                let (u, v) = ((j as f64 - 14.0) * scale, (i as f64 - 15.0) * scale);
                let (x, y) = (cx + c * u - s * v, cy + s * u + c * v);
                // Away from the edges by a margin, so that rounding of the position cannot matter.
                let inside = x > 1e-6 && y > 1e-6 && x < 49.0 - 1e-6 && y < 39.0 - 1e-6;
                let outside = x < -1.0 - 1e-6 || y < -1.0 - 1e-6 || x > 50.0 || y > 40.0;
                for k in 0..3 {
                    if inside {
                        assert_eq!(con[[k, i, j]], rep[[k, i, j]], "{w:?} ({i}, {j})");
                    } else if outside {
                        assert_eq!(con[[k, i, j]], fill[k], "{w:?} ({i}, {j})");
                    } else {
                        // Straddling: a blend of frame pixels and the fill, so between them.
                        let (lo, hi) = (fill[k].min(0.0), fill[k].max(255.0));
                        assert!((lo..=hi).contains(&con[[k, i, j]]), "{w:?} ({i}, {j})");
                    }
                }
            }
        }
    }
    // A grey frame into three channels: the extra channels repeat the sampled one.
    let g = textured(1, 10, 10);
    let mut out = Planar::zeros((3, 8, 8));
    let w = Warp {
        cx: 0.0,
        cy: 0.0,
        angle: 0.3,
        scale: 1.0,
    };
    sample_into(g.view(), &w, Border::Constant([5.0; 3]), &mut out);
    assert_eq!(out.slice(s![0, .., ..]), out.slice(s![2, .., ..]));
    assert_eq!(out[[0, 0, 0]], 5.0);
}

#[test]
fn large_crops_split_over_two_threads_give_the_same_bits_and_planes_take_any_order() {
    // 3 × 160 × 160 outputs pass the split threshold; a rotated, partly outside crop with a
    // constant border exercises the sampled, recomputed and constant columns of every row.
    let f = textured(3, 120, 150);
    let w = Warp {
        cx: 20.0,
        cy: 100.0,
        angle: 0.7,
        scale: 1.3,
    };
    let border = Border::Constant([5.0, 6.0, 7.0]);
    let mut alone = Planar::zeros((3, 160, 160));
    sample_into(f.view(), &w, border, &mut alone);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut split = Planar::zeros((3, 160, 160));
    pool.install(|| sample_into(f.view(), &w, border, &mut split));
    assert_eq!(split, alone);
    assert!(alone.iter().any(|&v| v == 6.0) && alone.iter().any(|&v| v != 6.0 && v != 5.0));
    // Planes handed over in reverse order receive the same channels.
    let mut reversed = Planar::zeros((3, 160, 160));
    {
        let data = reversed.as_slice_mut().unwrap();
        let mut planes: Vec<&mut [f32]> = data.chunks_exact_mut(160 * 160).rev().collect();
        pool.install(|| sample_planes(f.view(), &w, border, 160, &mut planes));
    }
    for k in 0..3 {
        assert_eq!(
            reversed.slice(s![2 - k, .., ..]),
            alone.slice(s![k, .., ..])
        );
    }
}
