//! The paper's three consistencies as small pure pieces: D (motion direction and length smoothing),
//! S (Gaussian fusion of scale response maps) and R (nearest rotation angles, candidate choice).

use crate::geometry::{Point, wrap_angle};
use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

/// D (§III-C): the measured centre is blended with the previous motion's direction and length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DisplacementParams {
    /// Apply D to the measured centre.
    pub enabled: bool,
    /// Weight of the previous motion direction θ0, 0..=1 (paper 0.01, authors' code 0.105).
    pub w_angle: f64,
    /// Weight of the previous motion length d0, 0..=1 (paper 0.01, authors' code 0.202).
    pub w_dist: f64,
    /// How far ahead of the last estimate the search window is centred, as a fraction of the last
    /// consistent motion, 0..=1 (0: on the last estimate, as in the paper; 1: where the target
    /// would be if it kept its last motion). Needs `enabled`.
    pub lead: f64,
}

impl Default for DisplacementParams {
    fn default() -> Self {
        Self {
            enabled: true,
            w_angle: 0.105,
            w_dist: 0.202,
            lead: 0.0,
        }
    }
}

/// S (§III-D): the scales searched each frame and the Gaussian fusion of their response maps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ScaleParams {
    /// Number of scales searched each frame (odd counts are centred on the current size; 1 = no
    /// scale search).
    pub count: usize,
    /// Ratio between neighbouring scales, > 1 (authors' code: 1.0375).
    pub step: f64,
    /// Multiplier of the peaks of the non-central scales, 0..=1 (authors' code: 0.9745).
    pub penalty: f64,
    /// σ of the Gaussian fusion of the scale maps, in scale-index units (authors' code: 0.4).
    pub sigma: f64,
}

impl Default for ScaleParams {
    fn default() -> Self {
        Self {
            count: 3,
            step: 1.0375,
            penalty: 0.9745,
            sigma: 0.4,
        }
    }
}

/// R (§III-E, SiamFC variant): a bank of rotated templates; each frame the bank angles nearest the
/// current angle compete, candidates are fused around the best of them, and the angle follows the
/// winner with damping.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RotationParams {
    /// Estimate the angle. Without R the initial angle is kept for the whole sequence.
    pub enabled: bool,
    /// Spacing of the template bank, degrees (authors' code: 10).
    pub step_deg: f64,
    /// The bank covers `−range_deg … +range_deg` around the initial angle (degrees, 180 = the
    /// full circle).
    pub range_deg: f64,
    /// Bank angles nearest the current angle evaluated each frame (paper: 5).
    pub per_frame: usize,
    /// Candidates: Gaussian-fused maps centred on this many best angle maps (paper: 3).
    pub candidates: usize,
    /// σ of the angle-map fusion, in bank steps (authors' code: 1.27; 0 = the map alone).
    pub sigma: f64,
    /// Weight of the new angle, 0..=1: `angle = w·winner + (1−w)·previous` (authors' code: 0.3).
    pub damping: f64,
    /// R holds the initial angle (and runs no rotated template) when the initial region's longer
    /// side is less than this many times its shorter one: a near-square or round target's angle
    /// is undefined. 1 = always turn (the paper), ≥ 1.
    pub min_elongation: f64,
}

impl RotationParams {
    /// Whether R turns a target whose initial region is `w × h`.
    pub fn turns(&self, w: f64, h: f64) -> bool {
        self.enabled && elongation(w, h) >= self.min_elongation
    }
}

/// A box's longer side over its shorter one (∞ for a degenerate box).
pub fn elongation(w: f64, h: f64) -> f64 {
    w.max(h) / w.min(h).max(f64::MIN_POSITIVE)
}

impl Default for RotationParams {
    fn default() -> Self {
        Self {
            enabled: true,
            step_deg: 10.0,
            range_deg: 60.0,
            per_frame: 5,
            candidates: 3,
            sigma: 1.27,
            damping: 0.3,
            min_elongation: 1.0,
        }
    }
}

/// Motions shorter than this (pixels) have no defined direction.
const MIN_MOTION: f64 = 1e-6;

/// Rolling state of displacement consistency: the last output centre and the last motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Displacement {
    params: DisplacementParams,
    centre: Option<Point>,
    /// Last motion as (direction, length); `None` before the first motion (or after a reset).
    motion: Option<(f64, f64)>,
}

impl Displacement {
    pub fn new(p: DisplacementParams) -> Self {
        Self {
            params: p,
            centre: None,
            motion: None,
        }
    }

    /// Forgets the motion history and restarts from `centre`.
    pub fn reset(&mut self, centre: Point) {
        self.centre = Some(centre);
        self.motion = None;
    }

    /// Given the newly measured centre, returns the consistent centre
    /// `c3n = c2 + d1n·(cos θ1n, sin θ1n)`, `θ1n = wθ·θ0 + (1−wθ)·θ1` (circular), `d1n = wd·d0 + (1−wd)·d1`,
    /// where `c2` is the previous output centre and `(θ0, d0)` the previous (consistent) motion.
    /// Without history (first call after [`reset`](Self::reset)) the measurement passes through.
    /// A zero-length measured motion keeps the previous direction; non-finite input passes through
    /// unchanged and restarts the history there.
    pub fn apply(&mut self, measured: Point) -> Point {
        if !measured.x.is_finite() || !measured.y.is_finite() {
            return measured;
        }
        let Some(c2) = self.centre else {
            self.reset(measured);
            return measured;
        };
        let (dx, dy) = (measured.x - c2.x, measured.y - c2.y);
        let d1 = dx.hypot(dy);
        let out = match self.motion {
            None => {
                let dir = if d1 > MIN_MOTION { dy.atan2(dx) } else { 0.0 };
                self.motion = if d1 > MIN_MOTION {
                    Some((dir, d1))
                } else {
                    None
                };
                measured
            }
            Some((theta0, d0)) => {
                let theta1 = if d1 > MIN_MOTION {
                    dy.atan2(dx)
                } else {
                    theta0
                };
                let wa = self.params.w_angle;
                let theta = wrap_angle(theta1 + wa * wrap_angle(theta0 - theta1));
                let d = self.params.w_dist * d0 + (1.0 - self.params.w_dist) * d1;
                self.motion = Some((theta, d));
                Point::new(c2.x + d * theta.cos(), c2.y + d * theta.sin())
            }
        };
        self.centre = Some(out);
        out
    }

    /// Where to centre the next search: `centre` moved by `lead` times the last consistent motion
    /// (`centre` itself before any motion).
    pub fn ahead(&self, centre: Point) -> Point {
        let lead = self.params.lead.clamp(0.0, 1.0);
        match self.motion {
            Some((theta, d)) if lead > 0.0 => Point::new(
                centre.x + lead * d * theta.cos(),
                centre.y + lead * d * theta.sin(),
            ),
            _ => centre,
        }
    }
}

/// The centre of this frame's search: D's look-ahead from `centre` (`centre` itself without D).
pub fn search_centre(d: Option<&Displacement>, centre: Point) -> Point {
    d.map_or(centre, |d| d.ahead(centre))
}

/// D's step in a frame: applied to `measured`, or restarted there while the target is lost
/// (`d` is `None` without D).
pub fn displace(d: Option<&mut Displacement>, measured: Point, lost: bool) -> Point {
    match (d, lost) {
        (Some(d), false) => d.apply(measured),
        (Some(d), true) => {
            d.reset(measured);
            measured
        }
        (None, _) => measured,
    }
}

/// Gaussian weights `w_i = exp(-((i-μ)/σ)²) / (√(2π)·σ)` for `i = 0..n` (S and R fusion).
/// A non-positive or non-finite σ gives a one-hot weight at the index nearest μ.
pub fn gaussian_weights(n: usize, centre: f64, sigma: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(n);
    gaussian_weights_into(n, centre, sigma, &mut out);
    out
}

/// [`gaussian_weights`] into a reused buffer (no allocation once its capacity reaches `n`).
pub fn gaussian_weights_into(n: usize, centre: f64, sigma: f64, out: &mut Vec<f64>) {
    out.clear();
    if !(sigma > 0.0 && sigma.is_finite()) {
        let k = if centre.is_finite() {
            centre.round().clamp(0.0, n.saturating_sub(1) as f64) as usize
        } else {
            0
        };
        out.extend((0..n).map(|i| if i == k { 1.0 } else { 0.0 }));
        return;
    }
    let norm = 1.0 / ((2.0 * std::f64::consts::PI).sqrt() * sigma);
    out.extend((0..n).map(|i| (-((i as f64 - centre) / sigma).powi(2)).exp() * norm));
}

/// Weighted average `out = Σ w_i·map_i / Σ w_i` of equally shaped maps. Maps whose shape differs from
/// the first one, and non-finite or negative weights, are skipped; `out` takes the first map's shape
/// (all zeros when nothing usable is given).
pub fn fuse_maps(maps: &[ArrayView2<f32>], weights: &[f64], out: &mut Array2<f32>) {
    let Some(first) = maps.first() else {
        out.fill(0.0);
        return;
    };
    if out.dim() != first.dim() {
        *out = Array2::zeros(first.dim());
    }
    // A map without a contiguous row-major layout reads as empty, so it is skipped like a map of
    // another shape.
    fuse_slices(
        maps.iter().map(|m| m.as_slice().unwrap_or(&[])),
        weights,
        out,
    );
}

/// [`fuse_maps`] over row-major maps of `out`'s shape, without building views (no allocation).
/// Maps of another length, and non-finite or negative weights, are skipped.
pub fn fuse_slices<'a>(
    maps: impl IntoIterator<Item = &'a [f32]>,
    weights: &[f64],
    out: &mut Array2<f32>,
) {
    out.fill(0.0);
    let Some(dst) = out.as_slice_mut() else {
        return;
    };
    let mut total = 0.0;
    for (m, &w) in maps.into_iter().zip(weights) {
        if m.len() != dst.len() || !(w.is_finite() && w > 0.0) {
            continue;
        }
        total += w;
        let w = w as f32;
        for (o, &v) in dst.iter_mut().zip(m) {
            *o += w * v;
        }
    }
    if total > 0.0 {
        let inv = (1.0 / total) as f32;
        dst.iter_mut().for_each(|v| *v *= inv);
    }
}

/// R: the indices of the `k` bank angles nearest `current` (wrap-aware), ordered by their signed
/// angular offset from `current` (so neighbours in the result are neighbours in angle).
pub fn nearest_angles(bank: &[f64], current: f64, k: usize) -> Vec<usize> {
    let (mut scratch, mut out) = (
        Vec::with_capacity(bank.len()),
        Vec::with_capacity(k.min(bank.len())),
    );
    nearest_angles_into(bank, current, k, &mut scratch, &mut out);
    out
}

/// [`nearest_angles`] into reused buffers (no allocation once their capacity reaches the bank size).
pub fn nearest_angles_into(
    bank: &[f64],
    current: f64,
    k: usize,
    scratch: &mut Vec<(usize, f64)>,
    out: &mut Vec<usize>,
) {
    scratch.clear();
    scratch.extend(
        bank.iter()
            .enumerate()
            .map(|(i, &a)| (i, wrap_angle(a - current))),
    );
    // Unstable sorts do not allocate; both orders are total (index, then distinct bank offsets).
    scratch.sort_unstable_by(|a, b| a.1.abs().total_cmp(&b.1.abs()).then(a.0.cmp(&b.0)));
    scratch.truncate(k);
    scratch.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    out.clear();
    out.extend(scratch.iter().map(|(i, _)| *i));
}

/// Displacements below this many pixels count as this many (guards `score / displacement`).
const MIN_DISPLACEMENT: f64 = 1.0;

/// R: the candidate with the highest `score / displacement` from `previous` (displacement floored at
/// one pixel). Candidates with non-finite score or position are ignored; returns 0 when none is usable.
pub fn pick_candidate(candidates: &[(Point, f64)], previous: Point) -> usize {
    let mut best = (0, f64::NEG_INFINITY);
    for (i, (p, score)) in candidates.iter().enumerate() {
        if !(score.is_finite() && p.x.is_finite() && p.y.is_finite()) {
            continue;
        }
        let d = (p.x - previous.x)
            .hypot(p.y - previous.y)
            .max(MIN_DISPLACEMENT);
        let v = score / d;
        if v > best.1 {
            best = (i, v);
        }
    }
    best.0
}

/// R's candidate step, with reusable buffers: the best-scoring angle maps (ties in angle order)
/// each centre a Gaussian fusion of all the angle maps, the fused maps' peaks are the candidates,
/// and the candidate with the best score per displacement wins ([`pick_candidate`]).
#[derive(Debug, Clone, Default)]
pub struct AngleCandidates {
    /// Angle indices of the candidates, best score first.
    pub order: Vec<usize>,
    /// Each candidate's position and score, in `order`.
    pub candidates: Vec<(Point, f64)>,
    weights: Vec<f64>,
}

impl AngleCandidates {
    /// Buffers for up to `angles` angle maps (no allocation below that).
    pub fn with_capacity(angles: usize) -> Self {
        Self {
            order: Vec::with_capacity(angles),
            candidates: Vec::with_capacity(angles),
            weights: Vec::with_capacity(angles),
        }
    }

    /// Ranks the `n` angle maps by `score`, keeps the best `keep` (at least one), and for each calls
    /// `locate(angle, weights)` with the Gaussian weights (σ `sigma` in angle-index units)
    /// centred on it, which fuses the maps and returns the fused peak's position and score.
    /// Returns the position in [`order`](Self::order) of the candidate chosen from `previous`,
    /// or `None` without angles.
    pub fn choose(
        &mut self,
        n: usize,
        score: impl Fn(usize) -> f64,
        keep: usize,
        sigma: f64,
        previous: Point,
        mut locate: impl FnMut(usize, &[f64]) -> (Point, f64),
    ) -> Option<usize> {
        self.order.clear();
        self.order.extend(0..n);
        self.order
            .sort_unstable_by(|a, b| score(*b).total_cmp(&score(*a)).then(a.cmp(b)));
        self.order.truncate(keep.max(1));
        self.candidates.clear();
        for &t in &self.order {
            gaussian_weights_into(n, t as f64, sigma, &mut self.weights);
            self.candidates.push(locate(t, &self.weights));
        }
        (!self.order.is_empty()).then(|| pick_candidate(&self.candidates, previous))
    }
}

/// The weight (0..=1) of an angle update whose winner is entry `best` of `per_angle` (each entry
/// `(winning scale, score)`, in angle order), from the peak's relative curvature over its
/// neighbours, `(2c − l − r) / c` (one neighbour `n`: `2(c − n) / c`), divided by `sharpness`.
/// `sharpness ≤ 0`, a single angle or a non-positive peak give 1.
pub fn angle_weight(per_angle: &[(usize, f64)], best: usize, sharpness: f64) -> f64 {
    let score = |i: usize| per_angle.get(i).map(|a| a.1);
    let Some(c) = score(best) else {
        return 1.0;
    };
    if !(sharpness > 0.0 && c > 0.0) {
        return 1.0;
    }
    let left = best.checked_sub(1).and_then(score);
    let right = score(best + 1);
    let drop = match (left, right) {
        (Some(l), Some(r)) => 2.0 * c - l - r,
        (Some(n), None) | (None, Some(n)) => 2.0 * (c - n),
        (None, None) => return 1.0,
    };
    (drop / c / sharpness).clamp(0.0, 1.0)
}

/// Circular weighted mean of two angles: `w·a + (1−w)·b` along the shorter arc.
pub fn blend_angle(a: f64, b: f64, w: f64) -> f64 {
    wrap_angle(b + w * wrap_angle(a - b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;
    use std::f64::consts::PI;

    fn near(a: Point, b: Point) -> bool {
        (a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9
    }

    #[test]
    fn first_motion_passes_through() {
        let mut d = Displacement::new(DisplacementParams::default());
        d.reset(Point::new(0.0, 0.0));
        assert!(near(d.apply(Point::new(3.0, 4.0)), Point::new(3.0, 4.0)));
    }

    #[test]
    fn apply_without_reset_starts_history() {
        let mut d = Displacement::new(DisplacementParams::default());
        assert!(near(d.apply(Point::new(7.0, 1.0)), Point::new(7.0, 1.0)));
        assert!(near(d.apply(Point::new(8.0, 1.0)), Point::new(8.0, 1.0)));
    }

    #[test]
    fn constant_motion_is_kept_and_changes_are_damped() {
        let p = DisplacementParams {
            enabled: true,
            w_angle: 0.5,
            w_dist: 0.5,
            ..DisplacementParams::default()
        };
        let mut d = Displacement::new(p);
        d.reset(Point::new(0.0, 0.0));
        d.apply(Point::new(2.0, 0.0));
        // Same motion again: unchanged.
        assert!(near(d.apply(Point::new(4.0, 0.0)), Point::new(4.0, 0.0)));
        // Turn by 90° and double the length: direction halfway (45°), length 3.
        let out = d.apply(Point::new(4.0, 4.0));
        let want = Point::new(4.0 + 3.0 * (PI / 4.0).cos(), 3.0 * (PI / 4.0).sin());
        assert!(near(out, want), "{out:?}");
    }

    #[test]
    fn direction_blend_is_wrap_safe_at_pi() {
        let p = DisplacementParams {
            enabled: true,
            w_angle: 0.5,
            w_dist: 0.0,
            ..DisplacementParams::default()
        };
        let mut d = Displacement::new(p);
        d.reset(Point::new(0.0, 0.0));
        // Motion at +170°.
        let a0 = 170f64.to_radians();
        let c1 = Point::new(a0.cos(), a0.sin());
        d.apply(c1);
        // Measured motion at -170°: the mean must be 180°, not 0°.
        let a1 = (-170f64).to_radians();
        let out = d.apply(Point::new(c1.x + a1.cos(), c1.y + a1.sin()));
        let dir = (out.y - c1.y).atan2(out.x - c1.x);
        assert!(
            wrap_angle(dir - PI).abs() < 1e-9,
            "direction {}",
            dir.to_degrees()
        );
    }

    #[test]
    fn zero_motion_keeps_previous_direction_and_decays() {
        let p = DisplacementParams {
            enabled: true,
            w_angle: 0.1,
            w_dist: 0.2,
            ..DisplacementParams::default()
        };
        let mut d = Displacement::new(p);
        d.reset(Point::new(0.0, 0.0));
        d.apply(Point::new(5.0, 0.0));
        let out = d.apply(Point::new(5.0, 0.0));
        assert!(out.x.is_finite() && out.y.is_finite());
        assert!(near(out, Point::new(6.0, 0.0)), "{out:?}");
        // Still standing: the kept motion decays geometrically.
        let out2 = d.apply(out);
        assert!((out2.x - out.x - 0.2).abs() < 1e-9);
    }

    #[test]
    fn search_centre_leads_by_a_fraction_of_the_last_motion() {
        let p = DisplacementParams {
            lead: 0.5,
            ..DisplacementParams::default()
        };
        let mut d = Displacement::new(p);
        d.reset(Point::new(10.0, 10.0));
        // No motion yet: the search stays on the estimate.
        assert!(near(
            search_centre(Some(&d), Point::new(10.0, 10.0)),
            Point::new(10.0, 10.0)
        ));
        let c = d.apply(Point::new(14.0, 7.0));
        assert!(near(search_centre(Some(&d), c), Point::new(16.0, 5.5)));
        // Lead 0 (and no D) keep the estimate.
        let mut plain = Displacement::new(DisplacementParams::default());
        plain.reset(Point::new(10.0, 10.0));
        plain.apply(Point::new(14.0, 7.0));
        assert!(near(search_centre(Some(&plain), c), c));
        assert!(near(search_centre(None, c), c));
        // Lost: D restarts, so the search is centred on the estimate again.
        let c = displace(Some(&mut d), Point::new(30.0, 30.0), true);
        assert!(near(search_centre(Some(&d), c), c));
    }

    #[test]
    fn zero_motion_without_history_passes_through() {
        let mut d = Displacement::new(DisplacementParams::default());
        d.reset(Point::new(1.0, 1.0));
        assert!(near(d.apply(Point::new(1.0, 1.0)), Point::new(1.0, 1.0)));
        assert!(near(d.apply(Point::new(2.0, 1.0)), Point::new(2.0, 1.0)));
    }

    #[test]
    fn non_finite_measurement_passes_through() {
        let mut d = Displacement::new(DisplacementParams::default());
        d.reset(Point::new(0.0, 0.0));
        let out = d.apply(Point::new(f64::NAN, 1.0));
        assert!(out.x.is_nan());
        assert!(near(d.apply(Point::new(1.0, 0.0)), Point::new(1.0, 0.0)));
    }

    #[test]
    fn gaussian_weights_follow_the_formula() {
        let w = gaussian_weights(3, 1.0, 0.4);
        let norm = 1.0 / ((2.0 * PI).sqrt() * 0.4);
        assert!((w[1] - norm).abs() < 1e-12);
        assert!((w[0] - (-(1.0f64 / 0.4).powi(2)).exp() * norm).abs() < 1e-12);
        assert!((w[0] - w[2]).abs() < 1e-12);
        assert_eq!(gaussian_weights(3, 2.2, 0.0), vec![0.0, 0.0, 1.0]);
    }

    #[test]
    fn fuse_maps_is_a_weighted_average() {
        let a = array![[1.0f32, 0.0], [0.0, 0.0]];
        let b = array![[0.0f32, 0.0], [0.0, 3.0]];
        let mut out = Array2::zeros((1, 1));
        fuse_maps(&[a.view(), b.view()], &[3.0, 1.0], &mut out);
        assert_eq!(out, array![[0.75f32, 0.0], [0.0, 0.75]]);
        let bad = Array2::<f32>::ones((3, 3));
        fuse_maps(&[a.view(), bad.view()], &[1.0, 1.0], &mut out);
        assert_eq!(out, a);
    }

    #[test]
    fn nearest_angles_wrap_around_pi() {
        let bank: Vec<f64> = (0..18)
            .map(|k| (-180.0 + 20.0 * k as f64).to_radians())
            .collect();
        // Current 175°: nearest are 180° (index 0, i.e. -180°), 160°, -160°.
        let got = nearest_angles(&bank, 175f64.to_radians(), 3);
        assert_eq!(got, vec![17, 0, 1]);
        let got = nearest_angles(&bank, 0.0, 5);
        assert_eq!(got, vec![7, 8, 9, 10, 11]);
        assert!(nearest_angles(&bank, 0.0, 50).len() == 18);
    }

    #[test]
    fn pick_candidate_prefers_score_per_displacement() {
        let prev = Point::new(0.0, 0.0);
        let c = [
            (Point::new(10.0, 0.0), 1.0),
            (Point::new(2.0, 0.0), 0.5),
            (Point::new(0.0, 0.0), f64::NAN),
        ];
        assert_eq!(pick_candidate(&c, prev), 1);
        // Zero displacement is guarded (floored at one pixel), not infinite.
        let c = [(Point::new(0.0, 0.0), 0.1), (Point::new(0.5, 0.0), 0.2)];
        assert_eq!(pick_candidate(&c, prev), 1);
        assert_eq!(pick_candidate(&[], prev), 0);
    }

    #[test]
    fn blend_angle_takes_the_short_arc() {
        let a = blend_angle(170f64.to_radians(), (-170f64).to_radians(), 0.5);
        assert!(wrap_angle(a - PI).abs() < 1e-12);
        assert!((blend_angle(0.3, 0.1, 0.3) - (0.3 * 0.3 + 0.7 * 0.1)).abs() < 1e-12);
    }

    #[test]
    fn angle_weight_follows_the_peak_sharpness() {
        let scores = |v: &[f64]| v.iter().map(|&s| (0, s)).collect::<Vec<_>>();
        // Interior peak: (2·1 − 0.9 − 0.95) / 1 = 0.15, over 0.2 → 0.75.
        let sharp = scores(&[0.8, 0.9, 1.0, 0.95, 0.7]);
        assert!((angle_weight(&sharp, 2, 0.2) - 0.75).abs() < 1e-12);
        // A flat curve barely moves the angle; a sharp one takes the full weight.
        let flat = scores(&[0.99, 0.995, 1.0, 0.995, 0.99]);
        assert!((angle_weight(&flat, 2, 0.2) - 0.05).abs() < 1e-12);
        assert_eq!(angle_weight(&scores(&[0.2, 1.0, 0.3]), 1, 0.2), 1.0);
        // At an end, one neighbour counts twice: 2·(1 − 0.95) / 0.2 = 0.5.
        assert!((angle_weight(&sharp[2..], 0, 0.2) - 0.5).abs() < 1e-12);
        // Off, a single angle, a non-positive peak or an index past the end: full weight.
        assert_eq!(angle_weight(&sharp, 2, 0.0), 1.0);
        assert_eq!(angle_weight(&scores(&[1.0]), 0, 0.2), 1.0);
        assert_eq!(angle_weight(&scores(&[-0.5, -0.1, -0.4]), 1, 0.2), 1.0);
        assert_eq!(angle_weight(&sharp, 9, 0.2), 1.0);
    }
}
