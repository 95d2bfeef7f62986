//! Per-stage benchmarks of the per-frame pipeline on generated inputs: JPEG decoding (the `image`
//! crate's generic path against `imaging::decode`), rotated sampling, features, the feature pyramid's
//! resampling, FFTs and the filter.

use std::hint::black_box;
use std::io::Cursor;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use image::ImageEncoder;
use rotrack::features::fhog::Fhog;
use rotrack::features::{FeatureConfig, FeatureExtractor, HandCrafted};
use rotrack::fourier::{C32, CorrelationFilter, Fft2, find_peak, gaussian_label};
use rotrack::imaging::Planar;
use rotrack::imaging::decode::{from_bytes, to_planar};
use rotrack::imaging::warp::{Border, Warp, sample_into};
use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::sampling::Resampler;

/// Frame 0 of the synthetic rotating sequence at `w × h` (RGB, values 0..=255).
fn synth_frame(w: usize, h: usize) -> Planar {
    let mut cfg = SynthConfig::rotating().resized(w, h);
    cfg.frames = 1;
    cfg.supersample = 1;
    generate(&cfg).frame(0)
}

/// `frame` as an in-memory JPEG of quality 90 (as the synthetic sequences are written).
fn jpeg(frame: &Planar) -> Vec<u8> {
    let (ch, h, w) = frame.dim();
    let mut raw = vec![0u8; ch * h * w];
    for ((i, j, k), px) in raw
        .iter_mut()
        .enumerate()
        .map(|(n, px)| ((n / ch / w, (n / ch) % w, n % ch), px))
    {
        *px = frame[[k, i, j]].clamp(0.0, 255.0) as u8;
    }
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
        .write_image(&raw, w as u32, h as u32, image::ExtendedColorType::Rgb8)
        .unwrap();
    out
}

/// The `image` crate's generic path (format guess, `DynamicImage`), then the planar conversion.
fn decode_with_image(bytes: &[u8]) -> Planar {
    let img = image::ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .unwrap()
        .decode()
        .unwrap();
    to_planar(&img, false)
}

fn decode(c: &mut Criterion) {
    let mut g = c.benchmark_group("decode");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    for (w, h) in [(640, 480), (1920, 1080)] {
        let bytes = jpeg(&synth_frame(w, h));
        let size = format!("{w}x{h}");
        assert_eq!(
            decode_with_image(&bytes),
            from_bytes(&bytes, "bench").unwrap()
        );
        g.bench_with_input(
            BenchmarkId::new("image_crate", &size),
            &bytes,
            |b, bytes| b.iter(|| decode_with_image(black_box(bytes))),
        );
        g.bench_with_input(
            BenchmarkId::new("imaging_decode", &size),
            &bytes,
            |b, bytes| b.iter(|| from_bytes(black_box(bytes), "bench").unwrap()),
        );
    }
    g.finish();
}

/// Patch side of the default presets' largest grid (36 cells of 4 pixels).
const PATCH: usize = 144;
/// Feature grid side of that patch.
const GRID: usize = PATCH / 4;

fn sampling_and_features(c: &mut Criterion) {
    let frame = synth_frame(640, 480);
    let mut g = c.benchmark_group("per_patch");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_secs(1));
    let warp = Warp {
        cx: 320.0,
        cy: 240.0,
        angle: 0.3,
        scale: 1.3,
    };
    let mut patch = Planar::zeros((3, PATCH, PATCH));
    g.bench_function("sample_into_3x144x144", |b| {
        b.iter(|| {
            sample_into(
                black_box(frame.view()),
                &warp,
                Border::Replicate,
                &mut patch,
            )
        })
    });
    sample_into(frame.view(), &warp, Border::Replicate, &mut patch);
    let mut fhog = Fhog::new(4);
    let mut out = ndarray::Array3::zeros((fhog.channels(), GRID, GRID));
    g.bench_function("fhog_144x144", |b| {
        b.iter(|| fhog.extract(black_box(patch.view()), &mut out))
    });
    let mut hc = HandCrafted::new(&FeatureConfig::default()).unwrap();
    let mut out = ndarray::Array3::zeros((hc.channels(), GRID, GRID));
    g.bench_function("handcrafted_144x144", |b| {
        b.iter(|| hc.extract(black_box(patch.view()), &mut out))
    });
    hc.extract(patch.view(), &mut out);
    let mut resampler = Resampler::new(GRID, GRID, 1.0375);
    let mut scaled = out.clone();
    g.bench_function("resample_35x36x36", |b| {
        b.iter(|| resampler.apply(black_box(&out), &mut scaled))
    });
    g.finish();
}

fn fourier(c: &mut Criterion) {
    let channels = FeatureConfig::default().channels();
    let mut g = c.benchmark_group("fourier");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_secs(1));
    for side in [GRID, 64] {
        let mut fft = Fft2::new(side, side);
        let n = fft.spectrum_len();
        let real: Vec<f32> = (0..side * side)
            .map(|k| ((k * 7919) % 255) as f32 / 255.0 - 0.5)
            .collect();
        let mut spec = vec![C32::default(); n];
        let mut back = vec![0f32; side * side];
        g.bench_function(BenchmarkId::new("forward_1ch", side), |b| {
            b.iter(|| fft.forward(black_box(&real), &mut spec))
        });
        g.bench_function(BenchmarkId::new("inverse_1ch", side), |b| {
            b.iter(|| {
                fft.forward(&real, &mut spec);
                fft.inverse(black_box(&mut spec), &mut back)
            })
        });
        let mut spectra = vec![vec![C32::default(); n]; channels];
        for (k, s) in spectra.iter_mut().enumerate() {
            let shifted: Vec<f32> = real.iter().map(|v| v * (1.0 + k as f32 * 0.01)).collect();
            fft.forward(&shifted, s);
        }
        let label = gaussian_label(side, side, 1.5);
        let mut filter = CorrelationFilter::new(&mut fft, channels, &label, 1e-3);
        filter.train(&spectra, 1.0);
        g.bench_function(BenchmarkId::new("filter_train_35ch", side), |b| {
            b.iter(|| filter.train(black_box(&spectra), 0.015))
        });
        let mut resp = vec![C32::default(); n];
        g.bench_function(BenchmarkId::new("filter_respond_35ch", side), |b| {
            b.iter(|| filter.respond(black_box(&spectra), &mut resp))
        });
        // Detection: response spectrum, its inverse transform and the refined peak.
        g.bench_function(BenchmarkId::new("detect_35ch", side), |b| {
            b.iter(|| {
                filter.respond(black_box(&spectra), &mut resp);
                fft.inverse(&mut resp, &mut back);
                find_peak(&back, side, side)
            })
        });
    }
    g.finish();
}

// No plots: the plotters backend needs system fonts, which CI machines may lack.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = decode, sampling_and_features, fourier
}
criterion_main!(benches);
