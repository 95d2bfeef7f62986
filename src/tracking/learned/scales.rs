//! S of the learned tracker: the other scales scored with R's winning template (search passes of
//! their own, or size hypotheses on the winning angle's head output) and fused around the best.

use std::time::Instant;

use ndarray::{Array2, Array3};

use super::buffers::ScaleBuffers;
use super::params::LearnedParams;
use super::passes::{Runner, head_job};
use super::plan::{Geometry, ScalePlan};
use super::scoring::{Scored, argmax};
use crate::tracking::TrackError;
use crate::tracking::consistency::{fuse_slices, gaussian_weights_into};

/// S's outcome (its fused map is [`ScaleBuffers::fused`]): the crop scale of the winning scale
/// and its maps (None: the winning angle's own, else an index into [`ScaleBuffers::maps`]).
pub(super) struct ScalePick {
    pub factor: f64,
    pub scored: Option<usize>,
}

/// R's winner, which S starts from: its template, its head output and its fused map.
pub(super) struct Winner<'a> {
    pub z: &'a Array3<f32>,
    pub cls: &'a Array3<f32>,
    pub loc: &'a Array3<f32>,
    pub map: &'a Array2<f32>,
}

/// S: the other scales with the winning template, their maps fused with Gaussian weights centred
/// on the best (into `b.fused`; the winner's map alone without S).
#[allow(clippy::too_many_arguments)]
pub(super) fn fuse_scales(
    runner: &mut Runner,
    p: &LearnedParams,
    hann: &Array2<f32>,
    plan: &ScalePlan,
    g: &Geometry,
    win: Winner,
    x_scales: &[Array3<f32>],
    b: &mut ScaleBuffers,
) -> Result<ScalePick, TrackError> {
    let n = plan.count;
    let mut pick = ScalePick {
        factor: 1.0,
        scored: None,
    };
    if n < 2 {
        b.fused.assign(win.map);
        return Ok(pick);
    }
    if plan.passes {
        let outs = &mut b.outputs[..x_scales.len()];
        runner.on_lanes(x_scales, outs, |w, x, out| head_job(w, win.z, x, out))?;
    }
    let tp = Instant::now();
    let best = score_scales(p, hann, plan, g, &win, b)?;
    gaussian_weights_into(n, best as f64, p.scale.search.sigma, &mut b.weights);
    let mut others = b.maps.iter();
    let maps = (0..n).map(|i| {
        let map = if plan.is_mid(i) {
            Some(win.map)
        } else {
            others.next().map(|m| &m.windowed)
        };
        map.and_then(|m| m.as_slice()).unwrap_or(&[])
    });
    fuse_slices(maps, &b.weights, &mut b.fused);
    if !plan.is_mid(best) {
        if plan.passes {
            pick.factor = plan.step.powf(best as f64 - plan.mid);
        }
        pick.scored = Some(plan.others().take_while(|&i| i != best).count());
    }
    runner.times.post += tp.elapsed();
    Ok(pick)
}

/// Decodes every other scale into `b.maps` (in scale order) and returns the best scale: the
/// highest windowed peak, the other scales' peaks times the scale penalty (the last on ties).
fn score_scales(
    p: &LearnedParams,
    hann: &Array2<f32>,
    plan: &ScalePlan,
    g: &Geometry,
    win: &Winner,
    b: &mut ScaleBuffers,
) -> Result<usize, TrackError> {
    let s = &p.scale;
    b.peaks.clear();
    let mut k = 0;
    for i in 0..plan.count {
        if plan.is_mid(i) {
            b.peaks.push(argmax(win.map.view()).2 as f64);
            continue;
        }
        let head = if plan.passes {
            let out = b.outputs.get(k);
            out.map(|o| (&o.cls, &o.loc))
        } else {
            Some((win.cls, win.loc))
        };
        let (Some(head), Some(sc)) = (head, b.maps.get_mut(k)) else {
            return Err(TrackError::Unavailable("missing scale head output".into()));
        };
        let f = plan.factor(i);
        sc.fill(head, g.tw / f, g.th / f, p, hann);
        b.peaks
            .push(argmax(sc.windowed.view()).2 as f64 * s.search.penalty);
        k += 1;
    }
    let peaks = &b.peaks;
    Ok((0..plan.count)
        .max_by(|&a, &b| peaks[a].total_cmp(&peaks[b]))
        .unwrap_or(0))
}

/// The maps decoding uses: the winning scale's, or the winning angle's own.
pub(super) fn chosen<'a>(pick: &ScalePick, b: &'a ScaleBuffers, angle: &'a Scored) -> &'a Scored {
    pick.scored.and_then(|k| b.maps.get(k)).unwrap_or(angle)
}
