//! Whole `Tracker::update()` per preset on the synthetic rotating sequence (320×240, target 64×40).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rotrack::imaging::Planar;
use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::{self, Params, params::PRESETS};

/// Frames per pass: the tracker is re-initialised on frame 0 (untimed) before each pass.
const PASS: usize = 40;

fn updates(c: &mut Criterion) {
    let seq = generate(&SynthConfig::rotating());
    let frames: Vec<Planar> = (0..=PASS).map(|t| seq.frame(t)).collect();
    let start = seq.truth(0);
    let mut g = c.benchmark_group("update");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    for preset in PRESETS {
        let params = Params::preset(preset).unwrap();
        let mut tracker = tracking::build(&params).unwrap();
        g.bench_function(BenchmarkId::from_parameter(preset), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                let mut t = PASS;
                for _ in 0..iters {
                    if t == PASS {
                        tracker.initialize(&frames[0], start).unwrap();
                        t = 0;
                    }
                    t += 1;
                    let now = Instant::now();
                    black_box(tracker.update(black_box(&frames[t])).unwrap());
                    total += now.elapsed();
                }
                total
            })
        });
    }
    g.finish();
}

// No plots: the plotters backend needs system fonts, which CI machines may lack.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = updates
}
criterion_main!(benches);
