//! Overlap of an estimate with the ground truth for the tracking and backbone tests, measured by
//! the library's VOT-toolkit overlap ([`rotrack::eval::overlap`]) on the two regions' polygons.

use rotrack::eval::{Region, overlap};
use rotrack::geometry::RotatedRect;

/// Intersection over union of two rotated rectangles, counted in pixels as the VOT toolkit counts
/// them (unbounded: no image size).
pub fn iou(a: &RotatedRect, b: &RotatedRect) -> f64 {
    let polygon = |r: &RotatedRect| Region::Polygon(r.corners().to_vec());
    overlap(&polygon(a), &polygon(b), None)
}
