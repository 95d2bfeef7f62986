//! The learned tracker's lost state: once the estimate's foreground probability has been below
//! `lost.threshold` for more than `lost.patience` frames in a row, one more search crop a frame,
//! the next tile of a scan over the whole frame, runs through the networks with the upright
//! template, and its peak moves the target when it reaches `lost.detect`, beats the estimate and
//! looks like the first frame's template (at most one extra backbone and head pass a lost frame).

use ndarray::{Array2, Array3};

use super::STRIDE;
use super::params::LearnedParams;
use super::passes::{Branch, Runner, SearchPasses, branch_job, search_job};
use super::plan::Geometry;
use super::rotation::{feature_similarity, search_window};
use super::scoring::{Scored, argmax};
use super::target::Target;
use crate::backbone::network::{BOXES, CHANNELS, SCORE_CELLS, TEMPLATE_CELLS};
use crate::imaging::Planar;
use crate::tracking::TrackError;
use crate::tracking::redetect::scan_centre;
use crate::tracking::sampling::clamp_to_frame;

/// The likeness check's cell weights: a Gaussian of σ one half side about the target (as R's
/// feature reading in the presets, `rotation.feature_focus`).
const LIKENESS_FOCUS: f64 = 1.0;

/// The scan's buffers: one search crop's features, its head outputs and their maps, the features
/// at the peak and their similarity with the first frame's template.
pub(super) struct ScanBuffers {
    features: Vec<Array3<f32>>,
    outputs: Vec<Array3<f32>>,
    map: Scored,
    window: Array3<f32>,
    similarity: Vec<f64>,
}

impl ScanBuffers {
    pub fn new() -> Self {
        Self {
            features: vec![Array3::zeros((CHANNELS, SCORE_CELLS, SCORE_CELLS))],
            outputs: vec![Array3::zeros(BOXES), Array3::zeros(BOXES)],
            map: Scored::zeros(),
            window: Array3::zeros((CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS)),
            similarity: Vec::with_capacity(1),
        }
    }
}

/// The tile of the scan for this lost frame (side: the search crop's) searched with the upright
/// template; the target moves to its peak when the peak's probability reaches `lost.detect` and
/// beats `score`, the estimate's, and the features there are like the first frame's template
/// (cosine similarity at least `lost.likeness`). Returns whether it moved.
#[allow(clippy::too_many_arguments)]
pub(super) fn scan(
    runner: &mut Runner,
    p: &LearnedParams,
    hann: &Array2<f32>,
    frame: &Planar,
    t: &mut Target,
    g: &Geometry,
    (fill, score): ([f32; 3], f64),
    b: &mut ScanBuffers,
) -> Result<bool, TrackError> {
    let (_, h, w) = frame.dim();
    let at = scan_centre(
        w as f64,
        h as f64,
        (g.s_x, g.s_x),
        t.lost_frames.saturating_sub(p.lost.patience + 1),
    );
    let sides = [g.s_x];
    let passes = SearchPasses {
        frame,
        target: t,
        centre: at,
        sides: &sides,
        channels: p.channels,
        fill,
    };
    runner.on_lanes(passes.sides, &mut b.features, |wk, &side, out| {
        search_job(wk, &passes, side, out)
    })?;
    let up = t.upright();
    let branches = [Branch::Classes, Branch::Boxes];
    let (z, x) = (t.template(up), &b.features[0]);
    runner.on_lanes(&branches, &mut b.outputs, |wk, &branch, out| {
        branch_job(wk, z, x, branch, out)
    })?;
    b.map
        .fill((&b.outputs[0], &b.outputs[1]), g.tw, g.th, p, hann);
    let (r, c, best) = argmax(b.map.score.view());
    let best = f64::from(best);
    if !(best >= p.lost.detect && best > score) {
        return Ok(false);
    }
    let (dx, dy) = (b.map.boxes[[0, r, c]] as f64, b.map.boxes[[1, r, c]] as f64);
    search_window(&b.features[0], (dx / STRIDE, dy / STRIDE), &mut b.window);
    let size = (g.tw / STRIDE, g.th / STRIDE);
    let (bank, window) = (&t.bank[up..=up], &b.window);
    feature_similarity(bank, window, size, LIKENESS_FOCUS, &mut b.similarity);
    if b.similarity.first().is_none_or(|&s| s < p.lost.likeness) {
        return Ok(false);
    }
    let tile = Geometry { centre: at, ..*g };
    let found = tile.to_frame(dx, dy, g.crop_to_frame);
    if !(found.x.is_finite() && found.y.is_finite()) {
        return Ok(false);
    }
    t.centre = clamp_to_frame(found, frame);
    if let Some(d) = t.displacement.as_mut() {
        d.reset(t.centre);
    }
    Ok(true)
}
