//! Unit tests of the kernels against a direct (textbook) convolution.

use super::*;

/// Direct (textbook) convolution with `groups` groups, for checking the fast kernels.
fn reference(x: &[f32], g: &ConvShape, weights: &[f32], bias: &[f32], groups: usize) -> Vec<f32> {
    let (cin_g, cout_g) = (g.cin / groups, g.cout / groups);
    let mut y = vec![0.0f32; g.cout * g.oh * g.ow];
    for co in 0..g.cout {
        let grp = co / cout_g;
        for oy in 0..g.oh {
            for ox in 0..g.ow {
                let mut acc = bias[co] as f64;
                for cg in 0..cin_g {
                    let ci = grp * cin_g + cg;
                    for ky in 0..g.kh {
                        for kx in 0..g.kw {
                            let iy = (oy * g.stride + ky) as isize - g.pad_top as isize;
                            let ix = (ox * g.stride + kx) as isize - g.pad_left as isize;
                            if iy < 0 || ix < 0 || iy as usize >= g.h || ix as usize >= g.w {
                                continue;
                            }
                            let xv = x[(ci * g.h + iy as usize) * g.w + ix as usize];
                            let wv = weights[((co * cin_g + cg) * g.kh + ky) * g.kw + kx];
                            acc += xv as f64 * wv as f64;
                        }
                    }
                }
                y[(co * g.oh + oy) * g.ow + ox] = acc as f32;
            }
        }
    }
    y
}

/// Deterministic values in [−1, 1).
fn values(n: usize, seed: u32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(2654435761).wrapping_add(12345);
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            (s as f32 / u32::MAX as f32) * 2.0 - 1.0
        })
        .collect()
}

fn shape(c: (usize, usize), hw: (usize, usize), k: usize, s: usize, p: usize) -> ConvShape {
    let oh = (hw.0 + 2 * p - k) / s + 1;
    let ow = (hw.1 + 2 * p - k) / s + 1;
    ConvShape {
        cin: c.0,
        h: hw.0,
        w: hw.1,
        cout: c.1,
        oh,
        ow,
        kh: k,
        kw: k,
        stride: s,
        pad_top: p,
        pad_left: p,
    }
}

fn filter(weights: Vec<f32>, bias: Vec<f32>) -> Filter {
    Filter {
        packed: Vec::new(),
        weights,
        bias,
        act: Act::Identity,
    }
}

fn assert_close(got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len());
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
            "at {i}: {a} vs {b}"
        );
    }
}

#[test]
fn depthwise_matches_direct_convolution_for_each_stride_kernel_and_odd_size() {
    for (k, s, p, h, w) in [
        (3, 1, 1, 9, 7),
        (3, 2, 1, 9, 8),
        (5, 1, 2, 6, 11),
        (5, 2, 2, 13, 10),
        (3, 3, 0, 10, 10),
    ] {
        let g = shape((4, 4), (h, w), k, s, p);
        let x = values(4 * h * w, 1);
        let f = filter(values(4 * k * k, 2), values(4, 3));
        let want = reference(&x, &g, &f.weights, &f.bias, 4);
        let mut y = vec![0.0; 4 * g.oh * g.ow];
        depthwise(&x, &g, &f, 0..4, &mut y, &mut Scratch::default());
        assert_close(&y, &want);
        // Channels 1..3 alone land on the same values.
        let plane = g.oh * g.ow;
        let mut part = vec![0.0; 2 * plane];
        depthwise(&x, &g, &f, 1..3, &mut part, &mut Scratch::default());
        assert_eq!(part, y[plane..3 * plane]);
    }
}

#[cfg(target_arch = "x86_64")]
#[test]
fn the_avx512_pointwise_kernel_gives_the_avx2_kernels_bits() {
    if !(std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
        && std::arch::is_x86_feature_detected!("avx512f"))
    {
        eprintln!("SKIPPED: this CPU lacks AVX2, FMA or AVX-512F");
        return;
    }
    let (cin, cout, hw) = (10, 13, 96);
    let g = shape((cin, cout), (8, 12), 1, 1, 0);
    let x = values(cin * hw, 21);
    for act in [Act::Identity, Act::HardSwish, Act::Relu, Act::Sigmoid] {
        let mut f = filter(values(cout * cin, 22), values(cout, 23));
        f.act = act;
        f.packed = pack_rows(&f.weights, cout, cin);
        for channels in [0..cout, 4..11] {
            let n = channels.len();
            let mut wide = vec![0.0; n * hw];
            pointwise(&x, &g, &f, channels.clone(), &mut wide);
            let mut narrow = vec![0.0; n * hw];
            // SAFETY: the features were checked above; the buffers have the sizes required.
            let fused = unsafe { panel::pointwise(&x, cin, hw, &f, channels.clone(), &mut narrow) };
            if !fused {
                f.act.apply(&mut narrow);
            }
            assert_eq!(wide, narrow, "{act:?} {channels:?}");
            let want = reference(&x, &g, &f.weights, &f.bias, 1);
            let mut want = want[channels.start * hw..channels.end * hw].to_vec();
            act.apply(&mut want);
            assert_close(&wide, &want);
        }
    }
}

#[test]
fn general_and_pointwise_match_direct_convolution() {
    let g = shape((3, 5), (11, 9), 3, 2, 1);
    let (x, f) = (values(3 * 99, 4), filter(values(5 * 27, 5), values(5, 6)));
    let mut y = vec![0.0; 5 * g.oh * g.ow];
    let (mut scratch, mut phases) = (Scratch::default(), InputPhases::default());
    input_phases(&x, &g, &mut phases, false);
    let phases_once = phases.as_slice().to_vec();
    // Filled again for the same shape (padding kept, not re-zeroed) and on two threads.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(|| input_phases(&x, &g, &mut phases, true));
    assert_eq!(phases.as_slice(), phases_once);
    let phases = phases_once;
    general(&phases, &g, &f, 0..5, &mut y, &mut scratch);
    assert_close(&y, &reference(&x, &g, &f.weights, &f.bias, 1));
    let plane = g.oh * g.ow;
    let mut part = vec![0.0; 2 * plane];
    general(&phases, &g, &f, 3..5, &mut part, &mut scratch);
    assert_eq!(part, y[3 * plane..]);
    // The same scratch serves a second, smaller convolution.
    let g2 = shape((3, 2), (6, 6), 3, 1, 1);
    let (x2, f2) = (
        values(3 * 36, 10),
        filter(values(2 * 27, 11), values(2, 12)),
    );
    let mut y2 = vec![0.0; 2 * 36];
    let mut phases = InputPhases::default();
    input_phases(&values(3 * 99, 13), &g, &mut phases, false);
    input_phases(&x2, &g2, &mut phases, false);
    general(phases.as_slice(), &g2, &f2, 0..2, &mut y2, &mut scratch);
    assert_close(&y2, &reference(&x2, &g2, &f2.weights, &f2.bias, 1));

    let g = shape((6, 7), (5, 4), 1, 1, 0);
    let (x, f) = (values(6 * 20, 7), filter(values(7 * 6, 8), values(7, 9)));
    let mut y = vec![0.0; 7 * 20];
    pointwise(&x, &g, &f, 0..7, &mut y);
    assert_close(&y, &reference(&x, &g, &f.weights, &f.bias, 1));
    let mut part = vec![0.0; 3 * 20];
    pointwise(&x, &g, &f, 4..7, &mut part);
    assert_eq!(part, y[4 * 20..]);
}

#[test]
fn packed_pointwise_matches_direct_convolution_on_any_row_range() {
    // 13 rows: two full panels of 6 and one padded; 48 columns: three blocks of 16.
    let g = shape((10, 13), (6, 8), 1, 1, 0);
    let (x, w, b) = (values(10 * 48, 13), values(13 * 10, 14), values(13, 15));
    let want = reference(&x, &g, &w, &b, 1);
    let mut f = filter(w, b);
    f.packed = pack_rows(&f.weights, 13, 10);
    let mut y = vec![0.0; 13 * 48];
    pointwise(&x, &g, &f, 0..13, &mut y);
    assert_close(&y, &want);
    // A range that starts and ends inside panels gives the same values for its rows.
    let mut part = vec![0.0; 6 * 48];
    pointwise(&x, &g, &f, 4..10, &mut part);
    assert_eq!(part, y[4 * 48..10 * 48]);
}

#[test]
fn activations_follow_their_onnx_definitions() {
    let xs = [-4.0f32, -1.0, 0.0, 0.5, 2.0, 4.0];
    let run = |a: Act| {
        let mut v = xs;
        a.apply(&mut v);
        v
    };
    assert_eq!(run(Act::Relu), [0.0, 0.0, 0.0, 0.5, 2.0, 4.0]);
    assert_eq!(run(Act::Clip(0.0, 1.0)), [0.0, 0.0, 0.0, 0.5, 1.0, 1.0]);
    let hs = run(Act::HardSwish);
    for (h, x) in hs.iter().zip(xs) {
        let want = x * ((x + 3.0).clamp(0.0, 6.0) / 6.0);
        assert!((h - want).abs() < 1e-6, "{x}: {h} vs {want}");
    }
    let hsig = run(Act::HardSigmoid(1.0 / 6.0, 0.5));
    assert!((hsig[2] - 0.5).abs() < 1e-7 && hsig[0] == 0.0 && hsig[5] == 1.0);
    let s = run(Act::Sigmoid);
    assert!((s[2] - 0.5).abs() < 1e-7 && (s[4] - 0.880797).abs() < 1e-6);
    assert!((run(Act::Exp)[4] - 2.0f32.exp()).abs() < 1e-5);
}

#[test]
fn global_average_takes_the_mean_of_each_plane() {
    let x = [1.0, 2.0, 3.0, 4.0, 10.0, 20.0, 30.0, 40.0];
    let mut y = [0.0; 2];
    global_average(&x, 4, &mut y);
    assert_eq!(y, [2.5, 25.0]);
}

#[test]
fn matmul_gives_the_bits_of_matrixmultiply() {
    // Shapes of the networks' products (1×1 channel attention, the head's correlation), a depth
    // beyond one block of the sums, and ragged tiles.
    for (m, k, n) in [
        (96, 24, 1),
        (64, 48, 256),
        (5, 600, 70),
        (1, 1, 1),
        (3, 257, 65),
    ] {
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) / 7.0)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 53 % 97) as f32 - 48.0) / 11.0)
            .collect();
        let mut y = vec![f32::NAN; m * n];
        matmul(&a, &b, &mut y, m, k, n);
        let av = ndarray::ArrayView2::from_shape((m, k), &a).unwrap();
        let bv = ndarray::ArrayView2::from_shape((k, n), &b).unwrap();
        let mut want = ndarray::Array2::<f32>::zeros((m, n));
        ndarray::linalg::general_mat_mul(1.0, &av, &bv, 0.0, &mut want);
        let same = y
            .iter()
            .zip(want.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same, "({m}, {k}, {n}) differs from matrixmultiply");
    }
}
