//! Parallel network lanes change nothing but the speed: backbone passes on a second lane or on a
//! rayon thread give the same features bit for bit, and `nano-dsr`'s estimates are identical for
//! every lane count and every rayon pool size.

mod backbone_common;

use backbone_common::model_dir;
use ndarray::Array3;
use rotrack::backbone::network::Networks;
use rotrack::geometry::RotatedRect;
use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::Tracker;
use rotrack::tracking::learned::AngleScoring;
use rotrack::tracking::learned::NanoTracker;
use rotrack::tracking::learned::params::preset;

fn pattern(side: usize, seed: usize) -> Array3<f32> {
    Array3::from_shape_fn((3, side, side), |(c, i, j)| {
        ((i * 7 + j * 13 + c * 50 + (i * j) % 31 + seed * 37) % 256) as f32
    })
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn second_lane_and_threads_give_identical_features() {
    let mut nets = Networks::load(&model_dir()).expect("networks load");
    nets.set_lanes(2);
    assert_eq!(nets.lanes_mut().len(), 2);
    let (a, b) = (pattern(255, 1), pattern(255, 2));
    let seq = (
        nets.search_features(a.view()).unwrap(),
        nets.search_features(b.view()).unwrap(),
    );
    let (l0, l1) = nets.lanes_mut().split_at_mut(1);
    let features = || Array3::zeros((48, 16, 16));
    let (mut fa, mut fb) = (features(), features());
    rayon::join(
        || l0[0].search_features(a.view(), &mut fa).unwrap(),
        || l1[0].search_features(b.view(), &mut fb).unwrap(),
    );
    let par = (fa, fb);
    assert_eq!(
        seq, par,
        "parallel lanes must reproduce the sequential features bit for bit"
    );
    nets.set_lanes(1);
    assert_eq!(nets.lanes_mut().len(), 1);
}

/// Regions of `nano-dsr` (with `scale.passes = passes`, R scored by head passes: the most passes a
/// frame can make, on every frame whatever the target's shape) over the first frames of the rotating synthetic sequence with `lanes` lanes,
/// inside a rayon pool of `threads` threads.
fn regions(dir: &std::path::Path, passes: bool, lanes: usize, threads: usize) -> Vec<RotatedRect> {
    let mut params = preset("nano-dsr").expect("preset exists");
    params.model_dir = Some(dir.to_path_buf());
    params.lanes = lanes;
    params.scale.passes = passes;
    params.rotation.scoring = AngleScoring::Head;
    params.rotation.common.min_elongation = 1.0;
    let mut cfg = SynthConfig::rotating();
    cfg.frames = 12;
    let seq = generate(&cfg);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut tracker = NanoTracker::new(params).expect("tracker builds");
        let mut out = vec![
            tracker
                .initialize(&seq.frame(0), seq.truth(0))
                .unwrap()
                .region,
        ];
        for t in 1..seq.len() {
            out.push(tracker.update(&seq.frame(t)).unwrap().region);
        }
        let times = tracker.stage_times();
        assert_eq!(times.frames as usize, seq.len() - 1);
        // R: 5 angles a frame; S with passes: 2 more backbone and head passes (the other scales).
        let (backbone, head) = if passes { (3, 7) } else { (1, 5) };
        assert_eq!(times.backbone_runs, backbone * times.frames);
        assert_eq!(times.head_runs, head * times.frames);
        // Box branches: the upright template's and S's passes', plus a rotated winner's own.
        let boxes = if passes { 3 } else { 1 } * times.frames;
        assert!(
            (boxes..=boxes + times.frames).contains(&times.box_runs),
            "{} box runs over {} frames",
            times.box_runs,
            times.frames
        );
        out
    })
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn nano_dsr_estimates_do_not_depend_on_lanes_or_threads() {
    let dir = model_dir();
    for passes in [true, false] {
        let reference = regions(&dir, passes, 1, 1);
        for (lanes, threads) in [(2, 1), (2, 2), (3, 2), (2, 4)] {
            assert_eq!(
                regions(&dir, passes, lanes, threads),
                reference,
                "scale passes {passes}: {lanes} lanes on {threads} threads differ from 1 lane"
            );
        }
    }
}
