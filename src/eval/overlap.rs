//! Region overlap (IoU) exactly as the VOT toolkit 0.9.0 rasterises it (`vot/region/raster.py`),
//! quirks included: half-to-even rounding of `f32` coordinates, inclusive pixel bounds, "two empty
//! regions are identical", image-bounded clipping and the rectangle fill's mixed coordinates.
//!
//! Instead of allocating masks, each region is reduced to column spans per raster row; the counts
//! are the same as the toolkit's pixel loop. Cost is O(rows × vertices) of the (clipped) union box.

use super::region::Region;

/// A region after the toolkit's `_infer_meta`: coordinates rounded as `f32`, half to even.
enum Shape {
    Empty,
    /// Rounded `x, y, w, h`.
    Rect([f64; 4]),
    /// Rounded vertices.
    Polygon(Vec<(f64, f64)>),
}

fn round32(v: f64) -> f64 {
    (v as f32).round_ties_even() as f64
}

fn prepare(r: &Region) -> Shape {
    match r {
        Region::Rect(r) => {
            let v = [r.x, r.y, r.w, r.h];
            if v.iter().all(|x| x.is_finite()) {
                Shape::Rect(v.map(round32))
            } else {
                Shape::Empty
            }
        }
        Region::Polygon(p)
            if p.len() >= 3 && p.iter().all(|q| q.x.is_finite() && q.y.is_finite()) =>
        {
            Shape::Polygon(p.iter().map(|q| (round32(q.x), round32(q.y))).collect())
        }
        _ => Shape::Empty,
    }
}

/// Inclusive pixel bounds `(left, top, right, bottom)`.
type Bounds = (i64, i64, i64, i64);

fn bounds(s: &Shape) -> Bounds {
    match s {
        Shape::Empty => (0, 0, 0, 0),
        Shape::Rect([x, y, w, h]) => {
            // The toolkit adds in f32 (the values are f32), then subtracts 1.
            let right = ((*x as f32 + *w as f32) as f64 - 1.0).round_ties_even();
            let bottom = ((*y as f32 + *h as f32) as f64 - 1.0).round_ties_even();
            (*x as i64, *y as i64, right as i64, bottom as i64)
        }
        Shape::Polygon(p) => {
            let (mut l, mut t, mut r, mut b) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            for &(x, y) in p {
                l = l.min(x);
                t = t.min(y);
                r = r.max(x);
                b = b.max(y);
            }
            (l as i64, t as i64, r as i64, b as i64)
        }
    }
}

/// Python slice `start:stop` on a sequence of length `len`, as an index range.
fn py_slice(start: i64, stop: i64, len: i64) -> (i64, i64) {
    let norm = |v: i64| if v < 0 { (v + len).max(0) } else { v.min(len) };
    let (a, b) = (norm(start), norm(stop));
    (a, b.max(a))
}

/// Column spans `[lo, hi)` of one region in one raster row (may overlap, unsorted).
fn row_spans(s: &Shape, raster: Bounds, row: i64, out: &mut Vec<(i64, i64)>) {
    let width = raster.2 - raster.0 + 1;
    let height = raster.3 - raster.1 + 1;
    match s {
        Shape::Empty => {}
        Shape::Rect([x, y, w, h]) => {
            let (x1, y1) = (x + w - 1.0, y + h - 1.0);
            let (b0, b1, b2, b3) = (
                raster.0 as f64,
                raster.1 as f64,
                raster.2 as f64,
                raster.3 as f64,
            );
            if *x > b2 || x1 < b0 || *y > b3 || y1 < b1 {
                return;
            }
            // The toolkit clips the relative right/bottom edges against the *absolute* bounds.
            let left = (x - b0).max(0.0) as i64;
            let top = (y - b1).max(0.0) as i64;
            let right = b2.min(x1 - b0) as i64;
            let bottom = b3.min(y1 - b1) as i64;
            let rows = py_slice(top, bottom + 1, height);
            let cols = py_slice(left, right + 1, width);
            if row >= rows.0 && row < rows.1 && cols.1 > cols.0 {
                out.push(cols);
            }
        }
        Shape::Polygon(p) => {
            let py = row as f64;
            let (ox, oy) = (raster.0 as f64, raster.1 as f64);
            let mut nodes: Vec<i64> = Vec::with_capacity(p.len());
            let mut j = p.len() - 1;
            for i in 0..p.len() {
                let (xi, yi) = (p[i].0 - ox, p[i].1 - oy);
                let (xj, yj) = (p[j].0 - ox, p[j].1 - oy);
                let crosses = (yi <= py && yj > py)
                    || (yj <= py && yi > py)
                    || (yi < py && yj >= py)
                    || (yj < py && yi >= py)
                    || (yi == yj && yi == py);
                if crosses {
                    let r = yj - yi;
                    let k = xj - xi;
                    // Truncation towards zero, as the toolkit's int64 store does.
                    nodes.push(if r != 0.0 {
                        (xi + (py - yi) / r * k) as i64
                    } else {
                        xi as i64
                    });
                }
                j = i;
            }
            nodes.sort_unstable();
            let n = nodes.len();
            let mut i = 0;
            while i + 1 < n {
                if nodes[i] >= width {
                    break;
                }
                // A vertex on the row gives two equal nodes: skip the first unless it is the last pair.
                if nodes[i] == nodes[i + 1] && i + 2 < n {
                    i += 1;
                    continue;
                }
                if nodes[i + 1] >= 0 {
                    let lo = nodes[i].max(0);
                    let hi = nodes[i + 1].min(width - 1);
                    out.push((lo, hi + 1));
                }
                i += 2;
            }
        }
    }
}

/// Sorts and merges spans into disjoint ones.
fn merge(spans: &mut Vec<(i64, i64)>) {
    spans.sort_unstable();
    let mut w = 0;
    for r in 0..spans.len() {
        if w > 0 && spans[r].0 <= spans[w - 1].1 {
            spans[w - 1].1 = spans[w - 1].1.max(spans[r].1);
        } else {
            spans[w] = spans[r];
            w += 1;
        }
    }
    spans.truncate(w);
}

fn length(spans: &[(i64, i64)]) -> i64 {
    spans.iter().map(|s| s.1 - s.0).sum()
}

fn intersection(a: &[(i64, i64)], b: &[(i64, i64)]) -> i64 {
    let (mut i, mut j, mut total) = (0, 0, 0);
    while i < a.len() && j < b.len() {
        let lo = a[i].0.max(b[j].0);
        let hi = a[i].1.min(b[j].1);
        total += (hi - lo).max(0);
        if a[i].1 < b[j].1 { i += 1 } else { j += 1 }
    }
    total
}

/// IoU of two regions as `vot.region.raster.calculate_overlap(a, b, bounds)` computes it.
/// `bounds` is the image size `(width, height)`; the toolkit's analyses pass it.
/// Special regions count as empty.
pub fn overlap(a: &Region, b: &Region, bounds: Option<(u32, u32)>) -> f64 {
    let (sa, sb) = (prepare(a), prepare(b));
    let (ba, bb) = (self::bounds(&sa), self::bounds(&sb));
    let union = (
        ba.0.min(bb.0),
        ba.1.min(bb.1),
        ba.2.max(bb.2),
        ba.3.max(bb.3),
    );
    if union.0 >= union.2 || union.1 >= union.3 {
        // "Two empty regions are considered to be identical."
        return 1.0;
    }
    let raster = match bounds {
        Some((w, h)) => (
            union.0.max(0),
            union.1.max(0),
            (w as i64 - 1).min(union.2),
            (h as i64 - 1).min(union.3),
        ),
        None => union,
    };
    if raster.0 >= raster.2 || raster.1 >= raster.3 {
        return 0.0;
    }
    let (mut inter, mut uni) = (0i64, 0i64);
    let (mut ra, mut rb) = (Vec::new(), Vec::new());
    for row in 0..(raster.3 - raster.1 + 1) {
        ra.clear();
        rb.clear();
        row_spans(&sa, raster, row, &mut ra);
        row_spans(&sb, raster, row, &mut rb);
        merge(&mut ra);
        merge(&mut rb);
        let i = intersection(&ra, &rb);
        inter += i;
        uni += length(&ra) + length(&rb) - i;
    }
    if uni > 0 {
        inter as f64 / uni as f64
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_joins_overlapping_and_touching_spans() {
        let mut s = vec![(5, 8), (0, 2), (1, 3), (3, 4)];
        merge(&mut s);
        assert_eq!(s, vec![(0, 4), (5, 8)]);
        assert_eq!(intersection(&s, &[(2, 6)]), 3);
    }

    #[test]
    fn python_slice_semantics() {
        assert_eq!(py_slice(0, 5, 10), (0, 5));
        assert_eq!(py_slice(2, -3, 10), (2, 7));
        assert_eq!(py_slice(12, 15, 10), (10, 10));
        assert_eq!(py_slice(3, 1, 10), (3, 3));
    }
}
