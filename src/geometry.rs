//! Geometry shared by every layer: points, polygons and the rotated rectangle the tracker estimates.
//!
//! Coordinate convention (used everywhere in rotrack): **pixel-index coordinates**, x to the right,
//! y down, the centre of pixel `(i, j)` at `(i, j)`. A VOT rectangle `x,y,w,h` covers the pixels
//! `x ..= x+w-1`, so its centre is `x + (w-1)/2` and it has `w` pixels across; its polygon has corners
//! at `x` and `x+w-1`, exactly as libtrax converts a rectangle to a polygon. A [`RotatedRect`] keeps
//! this pixel-count size: its polygon corners sit at `±(w-1)/2, ±(h-1)/2` from the centre, so that
//! rectangle → rotated rect → polygon and polygon → rotated rect → polygon both round-trip.
//! Angles are in radians, positive from the +x axis towards +y (clockwise on screen).

use std::f64::consts::PI;

/// A point in pixel-index coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl Point {
    pub fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }
}

/// An axis-aligned VOT rectangle: top-left pixel `(x, y)` and `w × h` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Rect {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

/// A target estimate: centre, size in pixels along its own axes, and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct RotatedRect {
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
    /// Radians, wrapped to `(-π, π]`.
    pub angle: f64,
}

/// Wraps an angle in radians to `(-π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    if !a.is_finite() {
        return 0.0;
    }
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// One pair of opposite sides of a quadrilateral: their mean length, and the sum of their two
/// side vectors taken the same way round (the pair's mean direction, not normalised).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SidePair {
    pub len: f64,
    pub dx: f64,
    pub dy: f64,
}

/// The two pairs of opposite sides of the quadrilateral `p0 p1 p2 p3` (corners in order):
/// `p0→p1` with `p3→p2`, then `p1→p2` with `p0→p3`.
pub fn side_pairs([p0, p1, p2, p3]: [Point; 4]) -> [SidePair; 2] {
    let dist = |a: Point, b: Point| ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt();
    [
        SidePair {
            len: (dist(p0, p1) + dist(p3, p2)) / 2.0,
            dx: (p1.x - p0.x) + (p2.x - p3.x),
            dy: (p1.y - p0.y) + (p2.y - p3.y),
        },
        SidePair {
            len: (dist(p1, p2) + dist(p0, p3)) / 2.0,
            dx: (p2.x - p1.x) + (p3.x - p0.x),
            dy: (p2.y - p1.y) + (p3.y - p0.y),
        },
    ]
}

impl Rect {
    pub fn new(x: f64, y: f64, w: f64, h: f64) -> Self {
        Self { x, y, w, h }
    }

    /// The four corners as libtrax converts a rectangle to a polygon: `x .. x+w-1`.
    pub fn to_polygon(&self) -> Vec<Point> {
        RotatedRect::from_rect(self).corners().to_vec()
    }
}

impl RotatedRect {
    pub fn new(cx: f64, cy: f64, w: f64, h: f64, angle: f64) -> Self {
        Self {
            cx,
            cy,
            w,
            h,
            angle: wrap_angle(angle),
        }
    }

    /// The axis-aligned rotated rect covering the same pixels as a VOT rectangle.
    pub fn from_rect(r: &Rect) -> Self {
        Self {
            cx: r.x + (r.w - 1.0) / 2.0,
            cy: r.y + (r.h - 1.0) / 2.0,
            w: r.w,
            h: r.h,
            angle: 0.0,
        }
    }

    /// Rotated rect from a polygon. A 4-point polygon keeps its orientation and side lengths
    /// (angle of the first edge, mean lengths of opposite edges, centroid of the corners); any
    /// other polygon gives the axis-aligned box of its points. `None` for fewer than 3 points
    /// or non-finite coordinates.
    pub fn from_polygon(points: &[Point]) -> Option<Self> {
        if points.len() < 3 || points.iter().any(|p| !p.x.is_finite() || !p.y.is_finite()) {
            return None;
        }
        if points.len() != 4 {
            let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            for p in points {
                x0 = x0.min(p.x);
                y0 = y0.min(p.y);
                x1 = x1.max(p.x);
                y1 = y1.max(p.y);
            }
            return Some(Self::from_rect(&Rect::new(
                x0,
                y0,
                x1 - x0 + 1.0,
                y1 - y0 + 1.0,
            )));
        }
        let [p0, p1, p2, p3] = [points[0], points[1], points[2], points[3]];
        let [a, b] = side_pairs([p0, p1, p2, p3]);
        // Direction of the "a" edges, averaged over both of them.
        let angle = if a.dx == 0.0 && a.dy == 0.0 {
            0.0
        } else {
            a.dy.atan2(a.dx)
        };
        let cx = (p0.x + p1.x + p2.x + p3.x) / 4.0;
        let cy = (p0.y + p1.y + p2.y + p3.y) / 4.0;
        Some(Self::new(cx, cy, a.len + 1.0, b.len + 1.0, angle))
    }

    /// Corners in order: (-,-), (+,-), (+,+), (-,+) in the rect's own axes.
    pub fn corners(&self) -> [Point; 4] {
        let (s, c) = self.angle.sin_cos();
        let hw = (self.w - 1.0).max(0.0) / 2.0;
        let hh = (self.h - 1.0).max(0.0) / 2.0;
        let at = |u: f64, v: f64| Point::new(self.cx + c * u - s * v, self.cy + s * u + c * v);
        [at(-hw, -hh), at(hw, -hh), at(hw, hh), at(-hw, hh)]
    }

    /// The axis-aligned VOT rectangle that covers the corners.
    pub fn bounding_rect(&self) -> Rect {
        let cs = self.corners();
        let x0 = cs.iter().map(|p| p.x).fold(f64::MAX, f64::min);
        let y0 = cs.iter().map(|p| p.y).fold(f64::MAX, f64::min);
        let x1 = cs.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        let y1 = cs.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        Rect::new(x0, y0, x1 - x0 + 1.0, y1 - y0 + 1.0)
    }

    /// True when every field is finite and the size is positive.
    pub fn is_valid(&self) -> bool {
        [self.cx, self.cy, self.w, self.h, self.angle]
            .iter()
            .all(|v| v.is_finite())
            && self.w > 0.0
            && self.h > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn rectangle_to_polygon_matches_libtrax_conversion() {
        // libtrax: 10,20,30,40 becomes 10,20,39,20,39,59,10,59
        let p = Rect::new(10.0, 20.0, 30.0, 40.0).to_polygon();
        let flat: Vec<f64> = p.iter().flat_map(|q| [q.x, q.y]).collect();
        let want = [10.0, 20.0, 39.0, 20.0, 39.0, 59.0, 10.0, 59.0];
        assert!(flat.iter().zip(want).all(|(a, b)| close(*a, b)), "{flat:?}");
    }

    #[test]
    fn polygon_round_trip_keeps_angle_and_sides() {
        let r = RotatedRect::new(100.0, 80.0, 41.0, 21.0, 0.7);
        let back = RotatedRect::from_polygon(&r.corners()).unwrap();
        assert!(close(back.cx, r.cx) && close(back.cy, r.cy));
        assert!(close(back.w, r.w) && close(back.h, r.h));
        assert!(close(back.angle, r.angle));
    }

    #[test]
    fn wrap_angle_maps_into_half_open_range() {
        assert!(close(wrap_angle(3.0 * PI), PI));
        assert!(close(wrap_angle(-PI), PI));
        assert!(close(wrap_angle(-3.0 * PI / 2.0), PI / 2.0));
        assert_eq!(wrap_angle(f64::NAN), 0.0);
    }

    #[test]
    fn degenerate_polygons_are_refused() {
        assert!(RotatedRect::from_polygon(&[Point::new(0.0, 0.0), Point::new(1.0, 1.0)]).is_none());
        let nan = [
            Point::new(f64::NAN, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 1.0),
            Point::new(0.0, 1.0),
        ];
        assert!(RotatedRect::from_polygon(&nan).is_none());
    }

    #[test]
    fn other_polygons_give_their_bounding_box() {
        let tri = [
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(5.0, 8.0),
        ];
        let r = RotatedRect::from_polygon(&tri).unwrap();
        assert!(close(r.w, 11.0) && close(r.h, 9.0) && close(r.angle, 0.0));
    }
}
