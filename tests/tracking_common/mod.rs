//! Shared pieces of the tracking and backbone tests: the overlap of an estimate with the ground
//! truth, measured by the library's VOT-toolkit overlap ([`rotrack::eval::overlap`]) on the two
//! regions' polygons, and the scene of the lost-state tests.

use rotrack::eval::{Region, overlap};
use rotrack::geometry::RotatedRect;
use rotrack::synth::{SynthConfig, SynthSequence, generate};

/// Intersection over union of two rotated rectangles, counted in pixels as the VOT toolkit counts
/// them (unbounded: no image size).
pub fn iou(a: &RotatedRect, b: &RotatedRect) -> f64 {
    let polygon = |r: &RotatedRect| Region::Polygon(r.corners().to_vec());
    overlap(&polygon(a), &polygon(b), None)
}

/// Two sequences on one `width × 240` background: a still 48 × 36 target at the centre, and the
/// same target moving 20 px a frame from there (same seed, so the same background and texture).
#[allow(dead_code)]
pub fn vanishing_scene(width: usize) -> (SynthSequence, SynthSequence) {
    let here = SynthConfig {
        width,
        height: 240,
        target_w: 48.0,
        target_h: 36.0,
        amplitude_x: 0.0,
        amplitude_y: 0.0,
        ..SynthConfig::default()
    };
    let there = SynthConfig {
        velocity_x: 20.0,
        ..here.clone()
    };
    let (a, b) = (generate(&here), generate(&there));
    assert_eq!(
        a.background(),
        b.background(),
        "both sequences must share their background"
    );
    (a, b)
}
