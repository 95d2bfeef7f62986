//! Shared helpers of the backbone tests: model directory lookup and rotated-box IoU.
#![allow(dead_code)]

use std::path::PathBuf;

use rotrack::backbone::nano::resolve_model_dir;
use rotrack::geometry::RotatedRect;

/// The NanoTrack v2 folder from `ROTRACK_MODELS` (else `../shared/models` beside the crate);
/// `None`, with a SKIPPED message, when the files are absent.
pub fn model_dir() -> Option<PathBuf> {
    let root = std::env::var_os("ROTRACK_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models"));
    match resolve_model_dir(Some(&root)) {
        Ok(dir) => Some(dir),
        Err(e) => {
            eprintln!(
                "SKIPPED: NanoTrack v2 models not found under {} (set ROTRACK_MODELS): {e}",
                root.display()
            );
            None
        }
    }
}

/// Area polygon of a rotated rect: corners at ±w/2, ±h/2 (pixel areas, not pixel centres).
pub fn area_polygon(r: &RotatedRect) -> Vec<(f64, f64)> {
    let (s, c) = r.angle.sin_cos();
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|&(a, b)| {
            let (u, v) = (a * r.w / 2.0, b * r.h / 2.0);
            (r.cx + c * u - s * v, r.cy + s * u + c * v)
        })
        .collect()
}

pub fn area(p: &[(f64, f64)]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i].0 * p[(i + 1) % n].1 - p[(i + 1) % n].0 * p[i].1)
        .sum::<f64>()
        .abs()
        / 2.0
}

/// Convex polygon intersection (Sutherland–Hodgman; both polygons counter- or clockwise alike).
pub fn clip(subject: &[(f64, f64)], clipper: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let orient = {
        let n = clipper.len();
        (0..n)
            .map(|i| clipper[i].0 * clipper[(i + 1) % n].1 - clipper[(i + 1) % n].0 * clipper[i].1)
            .sum::<f64>()
    };
    let mut out = subject.to_vec();
    for i in 0..clipper.len() {
        let (a, b) = (clipper[i], clipper[(i + 1) % clipper.len()]);
        let side = |p: (f64, f64)| {
            ((b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0)) * orient.signum()
        };
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)));
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

pub fn iou(a: &RotatedRect, b: &RotatedRect) -> f64 {
    let (pa, pb) = (area_polygon(a), area_polygon(b));
    let inter = area(&clip(&pa, &pb));
    let union = area(&pa) + area(&pb) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}
