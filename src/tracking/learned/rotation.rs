//! R of the learned tracker: the angle evidence of the template bank, scored on the backbone
//! features at the target or on the head's maps, and the pick among the head-scored angles.

use std::time::Instant;

use ndarray::{Array2, Array3};

use super::STRIDE;
use super::buffers::AngleBuffers;
use super::params::{LearnedParams, LearnedRotationParams};
use super::passes::{Branch, Runner, branch_job};
use super::plan::Geometry;
use super::scoring::{Scored, argmax, grid_point};
use super::target::Target;
use crate::backbone::network::{SCORE_CELLS, TEMPLATE_CELLS};
use crate::geometry::Point;
use crate::imaging::warp::{self, Border, Warp};
use crate::tracking::TrackError;
use crate::tracking::consistency::{fuse_slices, gaussian_weights_into};
use crate::tracking::ncc::weighted_cosine;

/// The search features `x` sampled on the template's grid around `at` (the target's offset from
/// the crop centre, in cells), into `window`; taps outside the map read 0, and all of it when
/// `at` is not finite.
pub(super) fn search_window(x: &Array3<f32>, at: (f64, f64), window: &mut Array3<f32>) {
    let n = TEMPLATE_CELLS;
    // Template cell (i, j) sits (j − n/2, i − n/2) cells from the target, which sits `at` from
    // search cell (SCORE_CELLS/2, SCORE_CELLS/2).
    let centre = (SCORE_CELLS / 2) as f64 - (n / 2) as f64 + (n as f64 - 1.0) / 2.0;
    let grid = Warp {
        cx: centre + at.0,
        cy: centre + at.1,
        angle: 0.0,
        scale: 1.0,
    };
    if window.dim() != (x.dim().0, n, n) {
        *window = Array3::zeros((x.dim().0, n, n));
    }
    warp::sample_into(x.view(), &grid, Border::Constant([0.0; 3]), window);
}

/// Cell weights of [`feature_similarity`]: a Gaussian of σ `focus` times the target's half sides
/// `size` (cells) about the template's centre; uniform for `focus ≤ 0`.
fn focus_weights(size: (f64, f64), focus: f64) -> [[f64; TEMPLATE_CELLS]; TEMPLATE_CELLS] {
    let n = TEMPLATE_CELLS;
    let tmpl_half = (n / 2) as f64;
    let mut weight = [[1.0; TEMPLATE_CELLS]; TEMPLATE_CELLS];
    if focus <= 0.0 {
        return weight;
    }
    let (sx, sy) = (
        (focus * size.0 / 2.0).max(1e-3),
        (focus * size.1 / 2.0).max(1e-3),
    );
    for (i, row) in weight.iter_mut().enumerate() {
        for (j, w) in row.iter_mut().enumerate() {
            let (dx, dy) = (j as f64 - tmpl_half, i as f64 - tmpl_half);
            *w = (-0.5 * (dx * dx / (sx * sx) + dy * dy / (sy * sy))).exp();
        }
    }
    weight
}

/// Cosine similarity of each bank template's features with `window`, the search features at the
/// target ([`search_window`]), cells weighted by [`focus_weights`], into `sim`.
pub(super) fn feature_similarity(
    bank: &[Array3<f32>],
    window: &Array3<f32>,
    size: (f64, f64),
    focus: f64,
    sim: &mut Vec<f64>,
) {
    let weight = focus_weights(size, focus);
    let cosine = |z: &Array3<f32>| weighted_cosine(z, window, weight.as_flattened());
    sim.clear();
    sim.extend(bank.iter().map(cosine));
}

/// A rotated bank entry's R evidence after this frame: the moving average (memory `decay`,
/// clamped to 0..=1; 0 keeps this frame alone) of its lead over the upright template (a
/// non-finite lead counts as none). See [`LearnedRotationParams::evidence_decay`].
fn updated_evidence(previous: f64, lead: f64, decay: f64) -> f64 {
    let decay = decay.clamp(0.0, 1.0);
    let lead = if lead.is_finite() { lead } else { 0.0 };
    decay * previous + (1.0 - decay) * lead
}

/// R's turn scored on the features ([`super::params::AngleScoring::Features`]): the bank's similarities at the
/// target's offset `at` (cells, size `size` in cells) ranked by [`evidence_turn`], the margin held
/// against turns away from the initial angle when `free_return` is set.
pub(super) fn feature_turn(
    t: &mut Target,
    window: &Array3<f32>,
    size: (f64, f64),
    r: &LearnedRotationParams,
    sim: &mut Vec<f64>,
) -> f64 {
    feature_similarity(&t.bank, window, size, r.feature_focus, sim);
    let (now, a0) = (t.angle, t.initial_angle);
    let off = |a: f64| crate::geometry::wrap_angle(a - a0).abs();
    let away = |rel: f64| !r.free_return || off(now + rel) > off(now);
    t.gate
        .turn(sim, &t.bank_angles, &mut t.angle_evidence, r, away)
}

/// The feature-scored R's gates, kept from frame to frame: the upright template's similarity at
/// R's first reading (what a turned template must come near, [`LearnedRotationParams::min_likeness`])
/// and the frames left in which R reads without its margin after a turn that beat it
/// ([`LearnedRotationParams::hold_frames`]).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct TurnGate {
    reference: Option<f64>,
    free_frames: usize,
}

impl TurnGate {
    /// The turn read from the bank's similarities `sim` (see [`evidence_turn`]): held at 0 when
    /// it turns away from the initial angle with a template less like the target than the first
    /// reading's; while free, read without the margin and refined to the vertex of the parabola
    /// through the winner's similarity and its neighbours'.
    fn turn(
        &mut self,
        sim: &[f64],
        angles: &[f64],
        evidence: &mut [f64],
        r: &LearnedRotationParams,
        away: impl Fn(f64) -> bool,
    ) -> f64 {
        let free = self.free_frames > 0;
        self.free_frames = self.free_frames.saturating_sub(1);
        let margin = if free { 0.0 } else { r.feature_margin };
        let Some(BankPick { up, win: k }) =
            evidence_turn(sim, angles, evidence, margin, r.evidence_decay, &away)
        else {
            return 0.0;
        };
        let rel = angles[k];
        let reference = *self.reference.get_or_insert(sim[up]);
        let turning = k != up && away(rel);
        if turning && sim[k] < r.min_likeness * reference {
            return 0.0;
        }
        if turning && evidence[k] > r.feature_margin {
            self.free_frames = r.hold_frames;
        }
        match (k.checked_sub(1), sim.get(k + 1)) {
            (Some(l), Some(&right)) if free => {
                let step = angles[k + 1] - angles[k];
                rel + step * crate::fourier::vertex_offset(sim[l], sim[k], right)
            }
            _ => rel,
        }
    }
}

/// The bank entries of one reading ([`evidence_turn`]): the upright one and the winner (the
/// upright one when nothing turns).
struct BankPick {
    up: usize,
    win: usize,
}

/// R's reading of the bank's similarities `sim` (upright entry: relative angle 0): each rotated
/// entry's evidence is the moving average (memory `decay`) of its lead over the upright one, and
/// the entry with the most evidence beyond `margin` wins (the upright one when none has). `None`
/// without an upright entry.
fn evidence_turn(
    sim: &[f64],
    angles: &[f64],
    evidence: &mut [f64],
    margin: f64,
    decay: f64,
    away: &impl Fn(f64) -> bool,
) -> Option<BankPick> {
    let up = angles.iter().position(|a| a.abs() < 1e-9)?;
    let mut best = (up, 0.0);
    for (i, ((&s, &a), e)) in sim.iter().zip(angles).zip(evidence.iter_mut()).enumerate() {
        if i == up {
            *e = 0.0;
            continue;
        }
        *e = updated_evidence(*e, s - sim[up], decay);
        let m = if away(a) { margin } else { 0.0 };
        if *e - m > best.1 {
            best = (i, *e - m);
        }
    }
    Some(BankPick { up, win: best.0 })
}

/// R with the head's maps (`a.maps`): each angle's score for the candidate step (its evidence
/// less the rotation penalty) into `a.scores`, and its updated evidence into `a.evidence`. The
/// evidence of a rotated angle is the moving average (memory `evidence_decay`) of its logit
/// margin over the upright template's, both at their windowed peaks (the probabilities saturate
/// and tie); the upright entry stays 0. Below `min_score` (the upright template's probability at
/// its windowed peak) the angle holds: the rotated angles score −∞ and keep their evidence.
fn head_evidence(p: &LearnedParams, t: &Target, a: &mut AngleBuffers) {
    let r = &p.rotation;
    let angle_idx = &a.idx;
    let n = angle_idx.len().min(a.maps.len());
    let rotated = |i: usize| t.bank_angles[angle_idx[i]].abs() > 1e-9;
    let maps = &a.maps[..n];
    a.peaks.clear();
    a.peaks.extend(maps.iter().map(|m| {
        let (row, col, _) = argmax(m.windowed.view());
        (row, col)
    }));
    a.margins.clear();
    a.margins.extend(
        maps.iter()
            .zip(&a.peaks)
            .map(|(m, &at)| m.margin[at] as f64),
    );
    let upright = (0..n).find(|&i| !rotated(i));
    let upright_margin = upright.map_or(0.0, |i| a.margins[i]);
    let confident = upright.is_none_or(|i| maps[i].score[a.peaks[i]] as f64 >= r.min_score);
    a.evidence.clear();
    a.evidence.resize(n, 0.0);
    for (i, &b) in angle_idx[..n].iter().enumerate() {
        if !confident {
            a.evidence[i] = t.angle_evidence[b];
        } else if rotated(i) {
            let lead = a.margins[i] - upright_margin;
            a.evidence[i] = updated_evidence(t.angle_evidence[b], lead, r.evidence_decay);
        }
    }
    a.scores.clear();
    a.scores
        .extend((0..n).map(|i| match (confident, rotated(i)) {
            (false, true) => f64::NEG_INFINITY,
            (false, false) => 0.0,
            (true, true) => a.evidence[i] - r.penalty,
            (true, false) => a.evidence[i],
        }));
}

/// R's pick among the head-scored angles: the winning angle (index into the angles in use) and
/// its fused map (index into [`AngleBuffers::fused`]).
pub(super) struct AnglePick {
    pub win: usize,
    pub fused: usize,
}

/// R with the head's maps: angles rank by their evidence ([`head_evidence`], into `a.evidence`)
/// less the rotation penalty; the candidates are fused around the best of them and chosen by
/// score per displacement, in score cells.
pub(super) fn pick_angle(
    p: &LearnedParams,
    t: &Target,
    g: &Geometry,
    a: &mut AngleBuffers,
) -> AnglePick {
    let n = a.idx.len().min(a.maps.len());
    if n < 2 {
        a.fused[0].assign(&a.maps[0].windowed);
        a.evidence.clear();
        a.evidence.resize(n, 0.0);
        return AnglePick { win: 0, fused: 0 };
    }
    head_evidence(p, t, a);
    // Candidate positions in score-map cells: `pick_candidate` floors the displacement at one
    // unit, so candidates on the previous cell or a neighbour compete on score alone.
    let cell = STRIDE * g.crop_to_frame;
    let cell = if cell.is_finite() && cell > 0.0 {
        cell
    } else {
        1.0
    };
    let previous = Point::new(g.centre.x / cell, g.centre.y / cell);
    let r = &p.rotation.common;
    let AngleBuffers {
        maps,
        fused,
        candidates,
        scores,
        ..
    } = a;
    let maps = &maps[..n];
    let mut next = 0;
    let chosen = candidates.choose(
        n,
        |i| scores[i],
        r.candidates,
        r.sigma,
        previous,
        |_, w| {
            let out = &mut fused[next];
            next += 1;
            fuse_slices(windowed(maps), w, out);
            let (row, col, v) = argmax(out.view());
            let (dx, dy) = grid_point(row, col);
            let q = g.to_frame(dx, dy, g.crop_to_frame);
            (Point::new(q.x / cell, q.y / cell), v as f64)
        },
    );
    let k = chosen.unwrap_or(0);
    AnglePick {
        win: candidates.order[k],
        fused: k,
    }
}

/// The windowed maps as row-major slices (see [`fuse_slices`]).
fn windowed(maps: &[Scored]) -> impl Iterator<Item = &[f32]> {
    maps.iter().map(|m| m.windowed.as_slice().unwrap_or(&[]))
}

/// A winner scored with borrowed boxes gets its own (into `a.own_boxes`), and its maps and fused
/// map are made again with them.
#[allow(clippy::too_many_arguments)]
pub(super) fn own_boxes(
    runner: &mut Runner,
    p: &LearnedParams,
    hann: &Array2<f32>,
    (z, x): (&Array3<f32>, &Array3<f32>),
    g: &Geometry,
    pick: &AnglePick,
    a: &mut AngleBuffers,
) -> Result<(), TrackError> {
    runner.on_lanes(
        &[Branch::Boxes],
        std::slice::from_mut(&mut a.own_boxes),
        |w, &b, out| branch_job(w, z, x, b, out),
    )?;
    let tp = Instant::now();
    let (win, n) = (pick.win, a.idx.len().min(a.maps.len()));
    a.owned = Some(win);
    let cls = &a.outputs[a.slots[win].0];
    a.maps[win].fill((cls, &a.own_boxes), g.tw, g.th, p, hann);
    gaussian_weights_into(n, win as f64, p.rotation.common.sigma, &mut a.weights);
    fuse_slices(windowed(&a.maps[..n]), &a.weights, &mut a.fused[pick.fused]);
    runner.times.post += tp.elapsed();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feature_similarity_samples_the_template_grid_at_fractional_offsets() {
        // Search features linear in the column: bilinear sampling is exact, so the template
        // equal to the window half a cell right of the centre scores 1.
        let x = Array3::from_shape_fn((2, SCORE_CELLS, SCORE_CELLS), |(c, _, q)| {
            (q + 1) as f32 * (c + 1) as f32
        });
        let n = TEMPLATE_CELLS;
        let half = (SCORE_CELLS / 2) as f64;
        let aligned = Array3::from_shape_fn((2, n, n), |(c, _, j)| {
            ((half + 0.5 + j as f64 - (n / 2) as f64) + 1.0) as f32 * (c + 1) as f32
        });
        let other = Array3::from_shape_fn((2, n, n), |(c, i, _)| (i + 1) as f32 * (2 - c) as f32);
        let mut window = Array3::zeros((2, n, n));
        search_window(&x, (0.5, 0.0), &mut window);
        assert!(
            window
                .iter()
                .zip(&aligned)
                .all(|(a, b)| (a - b).abs() < 1e-4)
        );
        let bank = [other, aligned];
        let mut sim = Vec::new();
        for focus in [0.0, 1.0] {
            feature_similarity(&bank, &window, (4.0, 3.0), focus, &mut sim);
            assert!((sim[1] - 1.0).abs() < 1e-6, "{sim:?}");
            assert!(sim[0] < 0.99, "{sim:?}");
        }
        let mut nowhere = Array3::zeros((2, n, n));
        search_window(&x, (f64::NAN, 0.0), &mut nowhere);
        feature_similarity(&bank, &nowhere, (4.0, 3.0), 1.0, &mut sim);
        assert_eq!(sim, vec![0.0, 0.0]);
    }

    #[test]
    fn the_gate_frees_r_after_a_clear_turn_and_holds_unlike_templates() {
        let a = 10f64.to_radians();
        let angles = [-a, 0.0, a];
        let r = LearnedRotationParams {
            feature_margin: 0.05,
            hold_frames: 2,
            min_likeness: 0.5,
            ..LearnedRotationParams::default()
        };
        let mut gate = TurnGate::default();
        let mut ev = [0.0; 3];
        let mut turn = |sim: [f64; 3]| gate.turn(&sim, &angles, &mut ev, &r, |_| true);
        // The first reading sets the reference (0.9); no lead, no turn.
        assert_eq!(turn([0.5, 0.9, 0.5]), 0.0);
        // A lead of 0.1 beats the margin: a whole step, and R is free for two frames.
        assert_eq!(turn([0.5, 0.6, 0.7]), a);
        // Free: no margin, and the upright winner refined towards +a by a third of a step.
        let refined = turn([0.60, 0.70, 0.68]);
        assert!((refined - a / 3.0).abs() < 1e-12, "{refined}");
        // Still free: a lead of 0.02 turns (no neighbour beyond +a to refine with).
        assert_eq!(turn([0.5, 0.6, 0.62]), a);
        // The two frames are over: the same lead is under the margin again.
        assert_eq!(turn([0.5, 0.6, 0.62]), 0.0);
        // A clear lead from a template less than half as like the target as at first holds.
        assert_eq!(turn([0.2, 0.3, 0.4]), 0.0);
        assert_eq!(turn([0.2, 0.6, 0.7]), a);
    }

    #[test]
    fn evidence_turn_needs_a_lead_beyond_the_margin_unless_turning_back() {
        let angles = [-0.2, 0.0, 0.2];
        let away = |_: f64| true;
        let back = |rel: f64| rel > 0.0;
        // (similarities per frame, memory, turns count as away unless `back`, expected turns).
        type Case<'a> = (&'a [[f64; 3]], f64, bool, &'a [f64]);
        let cases: [Case; 4] = [
            (&[[0.5, 0.5, 0.54]], 0.0, false, &[0.0]),
            (&[[0.5, 0.5, 0.56]], 0.0, false, &[0.2]),
            // With memory 0.5 a lead of 0.08 must last two frames: 0.04, then 0.06.
            (
                &[[0.58, 0.5, 0.5], [0.58, 0.5, 0.5]],
                0.5,
                false,
                &[0.0, -0.2],
            ),
            // A turn that is not "away" needs no margin.
            (
                &[[0.51, 0.5, 0.5], [0.5, 0.5, 0.5]],
                0.0,
                true,
                &[-0.2, 0.0],
            ),
        ];
        for (frames, decay, free, expected) in cases {
            let mut ev = [0.0; 3];
            for (sim, &want) in frames.iter().zip(expected) {
                let pick = if free {
                    evidence_turn(sim, &angles, &mut ev, 0.05, decay, &back)
                } else {
                    evidence_turn(sim, &angles, &mut ev, 0.05, decay, &away)
                };
                let turn = pick.map_or(0.0, |p| angles[p.win]);
                assert_eq!(turn, want, "{frames:?}, memory {decay}");
                assert_eq!(ev[1], 0.0);
            }
        }
    }
}
