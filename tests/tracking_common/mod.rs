//! Exact overlap of a rotated rectangle with a polygon (Sutherland–Hodgman), shared by the tracking tests.

use rotrack::geometry::{Point, RotatedRect};

/// Area of a simple polygon (shoelace, absolute).
pub fn area(p: &[Point]) -> f64 {
    let n = p.len();
    if n < 3 {
        return 0.0;
    }
    (0..n)
        .map(|i| p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y)
        .sum::<f64>()
        .abs()
        / 2.0
}

/// `subject` clipped by the convex polygon `clip` (either orientation).
pub fn clip(subject: &[Point], clip: &[Point]) -> Vec<Point> {
    if clip.len() < 3 {
        return Vec::new();
    }
    let orient = (clip[1].x - clip[0].x) * (clip[2].y - clip[0].y)
        - (clip[1].y - clip[0].y) * (clip[2].x - clip[0].x);
    let mut out = subject.to_vec();
    for k in 0..clip.len() {
        let (a, b) = (clip[k], clip[(k + 1) % clip.len()]);
        let side =
            |p: Point| ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x)) * orient.signum();
        let input = std::mem::take(&mut out);
        for i in 0..input.len() {
            let (p, q) = (input[i], input[(i + 1) % input.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push(Point::new(p.x + t * (q.x - p.x), p.y + t * (q.y - p.y)));
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// Intersection over union of a rotated rectangle and a polygon (the polygon may be non-convex only
/// as the subject; the rectangle is the convex clip).
pub fn iou_poly(est: &RotatedRect, truth: &[Point]) -> f64 {
    let pe = est.corners();
    let inter = area(&clip(truth, &pe));
    let u = area(&pe) + area(truth) - inter;
    if u > 0.0 {
        (inter / u).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Intersection over union of two rotated rectangles.
#[allow(dead_code)] // used by tracking_synth, not by tracking_real
pub fn iou(a: &RotatedRect, b: &RotatedRect) -> f64 {
    iou_poly(a, &b.corners())
}
