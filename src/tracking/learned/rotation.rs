//! R of the learned tracker: the angle evidence of the template bank, scored on the backbone
//! features at the target or on the head's maps.

use ndarray::{Array2, Array3};

use super::params::{LearnedParams, LearnedRotationParams};
use super::scoring::{Scored, argmax};
use super::target::Target;
use crate::backbone::network::{SCORE_CELLS, TEMPLATE_CELLS};
use crate::imaging::warp::{self, Border, Warp};

/// The search features `x` sampled on the template's grid around `at` (the target's offset from
/// the crop centre, in cells); taps outside the map read 0, and all of it when `at` is not finite.
pub(super) fn search_window(x: &Array3<f32>, at: (f64, f64)) -> Array3<f32> {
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
    let mut window = Array3::<f32>::zeros((x.dim().0, n, n));
    warp::sample_into(x.view(), &grid, Border::Constant([0.0; 3]), &mut window);
    window
}

/// Cosine similarity of each bank template's features with `window`, the search features at the
/// target ([`search_window`]), cells weighted by a Gaussian of σ `focus` times the target's half
/// sides `size` (cells; 0: uniform).
fn feature_similarity(
    bank: &[Array3<f32>],
    window: &Array3<f32>,
    size: (f64, f64),
    focus: f64,
) -> Vec<f64> {
    let n = TEMPLATE_CELLS;
    let tmpl_half = (n / 2) as f64;
    let ch = window.dim().0;
    let weight = Array2::from_shape_fn((n, n), |(i, j)| {
        if focus <= 0.0 {
            return 1.0f64;
        }
        let (sx, sy) = (
            (focus * size.0 / 2.0).max(1e-3),
            (focus * size.1 / 2.0).max(1e-3),
        );
        let (dx, dy) = (j as f64 - tmpl_half, i as f64 - tmpl_half);
        (-0.5 * (dx * dx / (sx * sx) + dy * dy / (sy * sy))).exp()
    });
    let cosine = |z: &Array3<f32>| -> f64 {
        if z.dim() != window.dim() {
            return 0.0;
        }
        let (mut zw, mut zz, mut ww) = (0.0f64, 0.0f64, 0.0f64);
        for c in 0..ch {
            for i in 0..n {
                for j in 0..n {
                    let (a, b, g) = (
                        z[[c, i, j]] as f64,
                        window[[c, i, j]] as f64,
                        weight[[i, j]],
                    );
                    zw += g * a * b;
                    zz += g * a * a;
                    ww += g * b * b;
                }
            }
        }
        let d = (zz * ww).sqrt();
        if d > 0.0 && d.is_finite() {
            zw / d
        } else {
            0.0
        }
    };
    bank.iter().map(cosine).collect()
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
) -> f64 {
    let sim = feature_similarity(&t.bank, window, size, r.feature_focus);
    let (now, a0) = (t.angle, t.initial_angle);
    let off = |a: f64| crate::geometry::wrap_angle(a - a0).abs();
    let away = |rel: f64| !r.free_return || off(now + rel) > off(now);
    let (margin, decay) = (r.feature_margin, r.evidence_decay);
    evidence_turn(
        &sim,
        &t.bank_angles,
        &mut t.angle_evidence,
        margin,
        decay,
        away,
    )
}

/// R's turn from the bank's similarities `sim` (upright entry: relative angle 0): each rotated
/// entry's evidence is the moving average (memory `decay`) of its lead over the upright one, and
/// the entry with the most evidence beyond `margin` wins (0 when none has).
fn evidence_turn(
    sim: &[f64],
    angles: &[f64],
    evidence: &mut [f64],
    margin: f64,
    decay: f64,
    away: impl Fn(f64) -> bool,
) -> f64 {
    let Some(up) = angles.iter().position(|a| a.abs() < 1e-9) else {
        return 0.0;
    };
    let mut best = (0.0, 0.0);
    for ((&s, &a), e) in sim.iter().zip(angles).zip(evidence.iter_mut()) {
        if a.abs() < 1e-9 {
            *e = 0.0;
            continue;
        }
        *e = updated_evidence(*e, s - sim[up], decay);
        let m = if away(a) { margin } else { 0.0 };
        if *e - m > best.1 {
            best = (a, *e - m);
        }
    }
    best.0
}

/// R with the head's maps: each angle's score for the candidate step (its evidence less the
/// rotation penalty) and its updated evidence. The evidence of a rotated angle is the moving
/// average (memory `evidence_decay`) of its logit margin over the upright template's, both at
/// their windowed peaks (the probabilities saturate and tie); the upright entry stays 0. Below
/// `min_score` (the upright template's probability at its windowed peak) the angle holds: the
/// rotated angles score −∞ and keep their evidence.
pub(super) fn head_evidence(
    p: &LearnedParams,
    t: &Target,
    maps: &[Scored],
    angle_idx: &[usize],
) -> (Vec<f64>, Vec<f64>) {
    let r = &p.rotation;
    let rotated = |i: usize| t.bank_angles[angle_idx[i]].abs() > 1e-9;
    let peaks: Vec<(usize, usize)> = maps
        .iter()
        .map(|m| {
            let (row, col, _) = argmax(m.windowed.view());
            (row, col)
        })
        .collect();
    let margins: Vec<f64> = maps
        .iter()
        .zip(&peaks)
        .map(|(m, &at)| m.margin[at] as f64)
        .collect();
    let upright = (0..maps.len()).find(|&i| !rotated(i));
    let upright_margin = upright.map_or(0.0, |i| margins[i]);
    let confident = upright.is_none_or(|i| maps[i].score[peaks[i]] as f64 >= r.min_score);
    let mut evidence = vec![0.0; maps.len()];
    for (i, &a) in angle_idx.iter().enumerate() {
        if !confident {
            evidence[i] = t.angle_evidence[a];
        } else if rotated(i) {
            let lead = margins[i] - upright_margin;
            evidence[i] = updated_evidence(t.angle_evidence[a], lead, r.evidence_decay);
        }
    }
    let scores = (0..maps.len())
        .map(|i| match (confident, rotated(i)) {
            (false, true) => f64::NEG_INFINITY,
            (false, false) => 0.0,
            (true, true) => evidence[i] - r.penalty,
            (true, false) => evidence[i],
        })
        .collect();
    (scores, evidence)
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
        let window = search_window(&x, (0.5, 0.0));
        assert!(
            window
                .iter()
                .zip(&aligned)
                .all(|(a, b)| (a - b).abs() < 1e-4)
        );
        let bank = [other, aligned];
        for focus in [0.0, 1.0] {
            let sim = feature_similarity(&bank, &window, (4.0, 3.0), focus);
            assert!((sim[1] - 1.0).abs() < 1e-6, "{sim:?}");
            assert!(sim[0] < 0.99, "{sim:?}");
        }
        let nowhere = search_window(&x, (f64::NAN, 0.0));
        let sim = feature_similarity(&bank, &nowhere, (4.0, 3.0), 1.0);
        assert_eq!(sim, vec![0.0, 0.0]);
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
                let turn = if free {
                    evidence_turn(sim, &angles, &mut ev, 0.05, decay, back)
                } else {
                    evidence_turn(sim, &angles, &mut ev, 0.05, decay, away)
                };
                assert_eq!(turn, want, "{frames:?}, memory {decay}");
                assert_eq!(ev[1], 0.0);
            }
        }
    }
}
