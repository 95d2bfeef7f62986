//! Box orientation for the one-pass angle error: a region's long-axis direction (degrees, modulo
//! 180°) and how far a prediction's axes are from the ground truth's.

use super::region::Region;
use crate::geometry::{Point, side_pairs};

/// Ground truth counts in the angle error only when its long side is at least this many times its
/// short side (the sides differ by 30 % or more).
pub const ELONGATED: f64 = 1.3;
/// A prediction whose long side is less than this many times its short side (sides within 10 %)
/// is nearly square: its long axis is ill-defined, so either of its axes may match.
pub const NEARLY_SQUARE: f64 = 1.1;

/// The axes of a box: direction of the long side in degrees in `[0, 180)`, and the mean lengths
/// of the long and the short pair of opposite sides (corner-to-corner distances).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes {
    pub long_deg: f64,
    pub long: f64,
    pub short: f64,
}

/// Direction of a vector in degrees modulo 180, in `[0, 180)`.
fn direction_deg(x: f64, y: f64) -> f64 {
    let d = y.atan2(x).to_degrees().rem_euclid(180.0);
    if d >= 180.0 { 0.0 } else { d }
}

/// The axes of a 4-corner polygon (corners in order, either winding). Each pair of opposite sides
/// gives a mean length and a mean direction (the sum of its two side vectors, taken the same way
/// round); the long axis is the direction of the pair with the larger mean length (the first pair,
/// `p0→p1` / `p3→p2`, on a tie). For a rectangle this is the direction of its longer side; for any
/// other quadrilateral, the mean direction of its long-ish opposite sides. `None` when a
/// coordinate is not finite or the long pair has no length or no direction (degenerate polygon).
pub fn quad_axes(p: &[Point]) -> Option<Axes> {
    let corners = <[Point; 4]>::try_from(p).ok()?;
    if p.iter().any(|q| !q.x.is_finite() || !q.y.is_finite()) {
        return None;
    }
    let [a, b] = side_pairs(corners);
    let (long, short) = if a.len >= b.len { (a, b) } else { (b, a) };
    let usable = long.len > 0.0 && long.len.is_finite() && (long.dx != 0.0 || long.dy != 0.0);
    usable.then(|| Axes {
        long_deg: direction_deg(long.dx, long.dy),
        long: long.len,
        short: short.len,
    })
}

/// The axes of any shape region: a 4-corner polygon by [`quad_axes`]; a rectangle, a mask or any
/// other polygon through its axis-aligned box (long axis 0° when `w ≥ h`, else 90°). `None` for
/// special regions, empty or degenerate shapes (such as the `0,0,0,0` "no prediction").
pub fn region_axes(r: &Region) -> Option<Axes> {
    if let Region::Polygon(p) = r
        && p.len() == 4
    {
        return quad_axes(p);
    }
    let b = r.bounding_box()?;
    let finite = [b.x, b.y, b.w, b.h].iter().all(|v| v.is_finite());
    if !finite || b.w <= 0.0 || b.h <= 0.0 {
        return None;
    }
    quad_axes(&b.to_polygon())
}

/// `|Δ|` in degrees for `Δ = a − b` taken modulo 180 into `(-90, 90]`: the angle between two
/// undirected axes, in `[0, 90]`.
pub fn axis_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(180.0);
    if d > 90.0 { 180.0 - d } else { d }
}

/// The angle error of one frame in degrees, or `None` when the frame does not count: the ground
/// truth is not a 4-corner polygon, is degenerate or is not elongated (long < [`ELONGATED`] ×
/// short), or the prediction has no usable shape. The error is the [`axis_difference`] of the
/// two long axes; when the prediction is nearly square (long < [`NEARLY_SQUARE`] × short), the
/// smaller of the differences of its two axes to the ground truth's long axis.
pub fn angle_error(pred: &Region, gt: &Region) -> Option<f64> {
    let Region::Polygon(gp) = gt else { return None };
    let g = quad_axes(gp)?;
    if g.long < ELONGATED * g.short {
        return None;
    }
    let p = region_axes(pred)?;
    let along = axis_difference(p.long_deg, g.long_deg);
    let e = if p.long < NEARLY_SQUARE * p.short {
        along.min(axis_difference(p.long_deg + 90.0, g.long_deg))
    } else {
        along
    };
    e.is_finite().then_some(e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Rect, RotatedRect};

    /// A `w × h` box (corner distances `w − 1`, `h − 1`) at `(100, 80)` turned `deg` degrees.
    fn turned(w: f64, h: f64, deg: f64) -> Region {
        let r = RotatedRect::new(100.0, 80.0, w, h, deg.to_radians());
        Region::Polygon(r.corners().to_vec())
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn two_to_one_boxes_turned_30_and_40_differ_by_10() {
        let e = angle_error(&turned(41.0, 21.0, 40.0), &turned(41.0, 21.0, 30.0)).unwrap();
        assert!(close(e, 10.0), "{e}");
    }

    #[test]
    fn a_half_turn_is_the_same_box() {
        let e = angle_error(&turned(41.0, 21.0, 205.0), &turned(41.0, 21.0, 25.0)).unwrap();
        assert!(close(e, 0.0), "{e}");
        // Corners listed from another start and the other way round: same axes.
        let Region::Polygon(p) = turned(41.0, 21.0, 25.0) else {
            unreachable!()
        };
        let reordered = Region::Polygon(vec![p[2], p[1], p[0], p[3]]);
        let e = angle_error(&reordered, &turned(41.0, 21.0, 25.0)).unwrap();
        assert!(close(e, 0.0), "{e}");
    }

    #[test]
    fn plus_89_and_minus_89_differ_by_2() {
        let e = angle_error(&turned(41.0, 21.0, -89.0), &turned(41.0, 21.0, 89.0)).unwrap();
        assert!(close(e, 2.0), "{e}");
        assert!(close(axis_difference(89.0, -89.0), 2.0));
        assert!(close(axis_difference(0.0, 90.0), 90.0));
        assert!(close(axis_difference(-90.0, 90.0), 0.0));
    }

    #[test]
    fn the_long_side_sets_the_axis() {
        // A tall box turned 10° has its long axis at 100°; an upright wide rectangle at 0°.
        let tall = turned(21.0, 41.0, 10.0);
        assert!(close(region_axes(&tall).unwrap().long_deg, 100.0));
        let wide = Region::Rect(Rect::new(0.0, 0.0, 40.0, 20.0));
        let e = angle_error(&wide, &tall).unwrap();
        assert!(close(e, 80.0), "{e}");
        // A tall upright rectangle: 90°.
        let up = Region::Rect(Rect::new(0.0, 0.0, 20.0, 40.0));
        assert!(close(region_axes(&up).unwrap().long_deg, 90.0));
        assert!(close(angle_error(&up, &tall).unwrap(), 10.0));
    }

    #[test]
    fn a_nearly_square_prediction_matches_either_axis() {
        let gt = turned(41.0, 21.0, 80.0);
        // Sides 21 and 20 (corner distances): within 10 %, so its 90° axis counts.
        let square = Region::Rect(Rect::new(0.0, 0.0, 22.0, 21.0));
        assert!(close(angle_error(&square, &gt).unwrap(), 10.0));
        // Sides 30 and 20: not square, its long axis 0° is 80° away.
        let wide = Region::Rect(Rect::new(0.0, 0.0, 31.0, 21.0));
        assert!(close(angle_error(&wide, &gt).unwrap(), 80.0));
    }

    #[test]
    fn square_or_rectangle_ground_truth_is_not_counted() {
        let pred = turned(41.0, 21.0, 30.0);
        assert_eq!(angle_error(&pred, &turned(31.0, 31.0, 30.0)), None);
        // 1.25 : 1 is below the 1.3 threshold, 1.35 : 1 counts.
        assert_eq!(angle_error(&pred, &turned(26.0, 21.0, 30.0)), None);
        assert!(angle_error(&pred, &turned(28.0, 21.0, 30.0)).is_some());
        let rect = Region::Rect(Rect::new(0.0, 0.0, 40.0, 20.0));
        assert_eq!(angle_error(&pred, &rect), None);
    }

    #[test]
    fn degenerate_regions_are_skipped() {
        let gt = turned(41.0, 21.0, 30.0);
        assert_eq!(angle_error(&Region::no_prediction(), &gt), None);
        assert_eq!(angle_error(&Region::Special(1), &gt), None);
        let dot = Region::Polygon(vec![Point::new(3.0, 3.0); 4]);
        assert_eq!(angle_error(&dot, &gt), None);
        assert_eq!(angle_error(&gt, &dot), None);
        let nan = Region::Polygon(vec![Point::new(f64::NAN, 0.0); 4]);
        assert_eq!(angle_error(&nan, &gt), None);
        assert_eq!(angle_error(&gt, &nan), None);
        let inf = Region::Rect(Rect::new(0.0, 0.0, f64::INFINITY, 10.0));
        assert_eq!(angle_error(&inf, &gt), None);
        let triangle = Region::Polygon(vec![
            Point::new(0.0, 0.0),
            Point::new(40.0, 0.0),
            Point::new(0.0, 10.0),
        ]);
        assert_eq!(angle_error(&gt, &triangle), None);
        assert!(close(angle_error(&triangle, &gt).unwrap(), 30.0));
    }
}
