//! Thread-count independence: the SiamFC scale lanes and the CFNet (rotation, scale) lanes run in
//! parallel on rayon's pool, and every preset gives bit-identical estimates on a 1-thread pool (the
//! single-thread mode) and a 2-thread pool.

use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::{Estimate, Params, build};

/// Every estimate of `preset` (with `overrides`) over the sequence, run inside a pool of `threads`
/// threads.
fn estimates(preset: &str, overrides: &[(&str, &str)], threads: usize) -> Vec<Estimate> {
    let seq = generate(&SynthConfig::rotating());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut params = Params::preset(preset).expect("preset");
        for (k, v) in overrides {
            params.set(k, v).expect("parameter");
        }
        let mut tracker = build(&params).expect("tracker");
        let mut out = vec![
            tracker
                .initialize(&seq.frame(0), seq.truth(0))
                .expect("initialise"),
        ];
        for t in 1..seq.len().min(40) {
            out.push(tracker.update(&seq.frame(t)).expect("update"));
        }
        out
    })
}

#[test]
fn one_and_two_threads_give_identical_estimates() {
    let pyramid: &[(&str, &str)] = &[("scale.feature_pyramid", "true")];
    let turned: &[(&str, &str)] = &[
        ("scale.feature_pyramid", "true"),
        ("rotation.feature_turn", "true"),
    ];
    for (preset, overrides) in [
        ("default", &[][..]),
        ("siamfc", &[]),
        ("siamfc-ds", &[]),
        ("siamfc-dsr", &[]),
        ("cfnet-ds", &[]),
        ("cfnet-dsr", &[]),
        ("cfnet-dsr", pyramid),
        ("cfnet-dsr", turned),
    ] {
        let single = estimates(preset, overrides, 1);
        let parallel = estimates(preset, overrides, 2);
        assert_eq!(single.len(), parallel.len());
        for (t, (a, b)) in single.iter().zip(&parallel).enumerate() {
            assert_eq!(a, b, "{preset}: frame {t} differs between 1 and 2 threads");
        }
        // The sequence moves the target: a tracker stuck at its start would make this test vacuous.
        let (first, last) = (single[0].region, single[single.len() - 1].region);
        assert!(
            (first.cx - last.cx).abs()
                + (first.cy - last.cy).abs()
                + (first.angle - last.angle).abs()
                > 1e-3
        );
    }
}
