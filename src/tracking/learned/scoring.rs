//! Decoding the head's outputs: foreground scores, the scale/aspect penalty, the cosine window
//! and the box of each score-map cell.

use ndarray::{Array2, Array3, ArrayView2};

use super::STRIDE;
use super::params::LearnedParams;
use crate::backbone::network::SCORE_CELLS;
use crate::geometry::RotatedRect;

/// One evaluated (scale, angle) pair: the windowed score map and what decoding needs.
pub(super) struct Scored {
    /// `penalty·score·(1−wi) + hann·wi`.
    pub windowed: Array2<f32>,
    /// Foreground probability.
    pub score: Array2<f32>,
    /// Foreground minus background logit (unlike the probability, not saturated near 1).
    pub margin: Array2<f32>,
    /// Scale/aspect penalty.
    pub penalty: Array2<f32>,
    /// Box per cell in search-crop pixels relative to the crop centre: (dx, dy, w, h).
    pub boxes: Array3<f32>,
}

impl Scored {
    /// Maps for one pass, all zero.
    pub fn zeros() -> Self {
        let n = SCORE_CELLS;
        Self {
            windowed: Array2::zeros((n, n)),
            score: Array2::zeros((n, n)),
            margin: Array2::zeros((n, n)),
            penalty: Array2::zeros((n, n)),
            boxes: Array3::zeros((4, n, n)),
        }
    }

    /// Decodes one head output (class logits `cls`, box distances `loc`) into scores, penalties
    /// and boxes for a target of crop size `tw × th`, windowed by `hann`; every cell is written.
    pub fn fill(
        &mut self,
        (cls, loc): (&Array3<f32>, &Array3<f32>),
        tw: f64,
        th: f64,
        p: &LearnedParams,
        hann: &Array2<f32>,
    ) {
        let n = SCORE_CELLS;
        let target_sz = padded_size(tw, th);
        let target_ratio = tw / th.max(1e-9);
        let (k, wi) = (p.penalty_k, p.window_influence as f32);
        for r in 0..n {
            for c in 0..n {
                let s = 1.0 / (1.0 + (cls[[0, r, c]] - cls[[1, r, c]]).exp());
                let ltrb = [0, 1, 2, 3].map(|k| loc[[k, r, c]] as f64);
                let (bx, by, w, h) = decode_cell(r, c, ltrb);
                let sc = change(padded_size(w, h) / target_sz);
                let rc = change(target_ratio / (w / h));
                let pen = if (sc * rc).is_finite() {
                    (-(sc * rc - 1.0) * k).exp()
                } else {
                    0.0
                } as f32;
                let s = if s.is_finite() { s } else { 0.0 };
                self.score[[r, c]] = s;
                let m = cls[[1, r, c]] - cls[[0, r, c]];
                self.margin[[r, c]] = if m.is_finite() { m } else { f32::NEG_INFINITY };
                self.penalty[[r, c]] = pen;
                self.windowed[[r, c]] = pen * s * (1.0 - wi) + hann[[r, c]] * wi;
                self.boxes[[0, r, c]] = bx as f32;
                self.boxes[[1, r, c]] = by as f32;
                self.boxes[[2, r, c]] = w as f32;
                self.boxes[[3, r, c]] = h as f32;
            }
        }
    }
}

/// The Hanning window of `n` points.
pub(super) fn hanning(n: usize) -> Vec<f32> {
    if n < 2 {
        return vec![1.0; n];
    }
    (0..n)
        .map(|i| {
            (0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos()) as f32
        })
        .collect()
}

/// Offset `(x, y)` of score cell (row `r`, column `c`) from the search-crop centre, in crop pixels:
/// `((c − 8)·16, (r − 8)·16)`, so cell (8, 8) sits on the centre and the grid runs −128..=112.
pub(super) fn grid_point(r: usize, c: usize) -> (f64, f64) {
    let half = (SCORE_CELLS / 2) as f64;
    ((c as f64 - half) * STRIDE, (r as f64 - half) * STRIDE)
}

/// Box `(cx, cy, w, h)` in crop pixels relative to the crop centre from the head's distances
/// `(l, t, r, b)` at cell (`row`, `col`): corners `(px − l, py − t)` and `(px + r, py + b)`.
fn decode_cell(row: usize, col: usize, ltrb: [f64; 4]) -> (f64, f64, f64, f64) {
    let (px, py) = grid_point(row, col);
    let (x1, y1, x2, y2) = (px - ltrb[0], py - ltrb[1], px + ltrb[2], py + ltrb[3]);
    ((x1 + x2) / 2.0, (y1 + y2) / 2.0, x2 - x1, y2 - y1)
}

/// `max(r, 1/r)`.
fn change(r: f64) -> f64 {
    if r > 0.0 && r.is_finite() {
        r.max(1.0 / r)
    } else {
        f64::INFINITY
    }
}

/// `√((w+p)(h+p))`, `p = (w+h)/2`.
fn padded_size(w: f64, h: f64) -> f64 {
    let p = (w + h) / 2.0;
    ((w + p) * (h + p)).max(0.0).sqrt()
}

/// Row, column and value of the largest entry (the first one on ties).
pub(super) fn argmax(map: ArrayView2<f32>) -> (usize, usize, f32) {
    let mut best = (0, 0, f32::NEG_INFINITY);
    for ((r, c), &v) in map.indexed_iter() {
        if v > best.2 {
            best = (r, c, v);
        }
    }
    best
}

/// The same box with the angle in `[−45°, 45°]`: a quarter turn more or less swaps `w` and `h`.
/// The networks were trained on upright images, and a VOT polygon of an axis-aligned box may
/// start at any corner (angle −90°, 180°, ...), which would show them the scene on its side.
pub(super) fn upright(r: RotatedRect) -> RotatedRect {
    let quarter = std::f64::consts::FRAC_PI_2;
    let k = (r.angle / quarter).round();
    if !k.is_finite() {
        return r;
    }
    let (w, h) = if (k as i64) % 2 == 0 {
        (r.w, r.h)
    } else {
        (r.h, r.w)
    };
    RotatedRect::new(r.cx, r.cy, w, h, r.angle - k * quarter)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_and_box_decoding_follow_the_centre_offset_convention() {
        assert_eq!(grid_point(8, 8), (0.0, 0.0));
        assert_eq!(grid_point(0, 0), (-128.0, -128.0));
        assert_eq!(grid_point(15, 15), (112.0, 112.0));
        // Row 2, column 10: grid point (32, −96); l, t, r, b = 10, 20, 30, 40 give corners
        // (22, −116) and (62, −56).
        assert_eq!(
            decode_cell(2, 10, [10.0, 20.0, 30.0, 40.0]),
            (42.0, -86.0, 40.0, 60.0)
        );
    }

    #[test]
    fn upright_turns_quarter_turned_boxes_back_and_swaps_sides() {
        let d = std::f64::consts::PI / 180.0;
        for (angle, w, h, want_angle) in [
            (-90.0, 20.0, 50.0, 0.0),
            (90.0, 20.0, 50.0, 0.0),
            (180.0, 20.0, 50.0, 0.0),
            (-100.0, 20.0, 50.0, -10.0),
            (30.0, 20.0, 50.0, 30.0),
            (60.0, 20.0, 50.0, -30.0),
        ] {
            let r = upright(RotatedRect::new(100.0, 80.0, w, h, angle * d));
            assert!(
                (r.angle - want_angle * d).abs() < 1e-9,
                "{angle}: got {}",
                r.angle / d
            );
            assert_eq!((r.cx, r.cy), (100.0, 80.0));
            // Same box: the corner set is unchanged (up to order).
            let before = RotatedRect::new(100.0, 80.0, w, h, angle * d).corners();
            for p in r.corners() {
                assert!(
                    before.iter().any(|q| (q.x - p.x).hypot(q.y - p.y) < 1e-9),
                    "{angle}: corner {p:?}"
                );
            }
        }
    }
}
