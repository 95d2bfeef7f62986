//! TraX region codec: rectangles, polygons and `mask:` RLE regions in libtrax's text form, and
//! their conversion to and from the tracker's [`RotatedRect`].
//!
//! Input accepts an optional `rect:`/`rectangle:`/`poly:`/`polygon:`/`mask:` prefix; without one,
//! 4 numbers are a rectangle and an even count ≥ 6 a polygon. Special regions (1 number, NaN),
//! other counts, non-finite numbers and regions without area are errors. Output numbers are
//! written as `%.4f`; an estimate that cannot be written is sent as the empty rectangle
//! `0,0,0,0` ("no prediction"), never as a special or empty region.

use crate::geometry::{Point, Rect, RotatedRect};

/// Largest mask (`w × h`) accepted, to bound the work done for one region.
pub const MAX_MASK_PIXELS: u64 = 100_000_000;

/// A region as carried by TraX.
#[derive(Debug, Clone, PartialEq)]
pub enum Region {
    Rectangle(Rect),
    Polygon(Vec<Point>),
    Mask(Mask),
}

/// A binary mask: offset, size and row-major run lengths alternating background/foreground,
/// starting with background (possibly 0), as on the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    pub x: i64,
    pub y: i64,
    pub width: u64,
    pub height: u64,
    runs: Vec<u64>,
}

/// Why a region could not be parsed or used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegionError {
    #[error("empty region")]
    Empty,
    #[error("unknown region prefix '{0}:'")]
    UnknownPrefix(String),
    #[error("special region '{0}' cannot be tracked")]
    Special(String),
    #[error("'{field}' in region '{text}' is not a number")]
    NotANumber { text: String, field: String },
    #[error("region '{0}' contains a non-finite number")]
    NonFinite(String),
    #[error("region '{text}' has {count} numbers; expected 4 (rectangle) or an even count of at least 6 (polygon)")]
    BadCount { text: String, count: usize },
    #[error("mask '{0}': {1}")]
    BadMask(String, String),
    #[error("region '{0}' has no area")]
    NoArea(String),
}

/// The kind of region the server writes back for an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// The axis-aligned bounding rectangle of the estimate.
    Rectangle,
    /// The four corners of the rotated estimate.
    Polygon,
}

impl Region {
    /// Parses a region in libtrax text form.
    pub fn parse(text: &str) -> Result<Self, RegionError> {
        let t = text.trim();
        if t.is_empty() {
            return Err(RegionError::Empty);
        }
        let (scheme, body) = split_scheme(t);
        match scheme {
            Some("mask") => return Mask::parse(body, text).map(Region::Mask),
            Some("special") => return Err(RegionError::Special(text.to_string())),
            Some("rect" | "rectangle" | "poly" | "polygon") | None => {}
            Some(other) => return Err(RegionError::UnknownPrefix(other.to_string())),
        }
        let nums = parse_numbers(body, text)?;
        if nums.iter().any(|v| !v.is_finite()) {
            return Err(RegionError::NonFinite(text.to_string()));
        }
        let bad_count = || RegionError::BadCount { text: text.to_string(), count: nums.len() };
        match (scheme, nums.len()) {
            (None, 1) => Err(RegionError::Special(text.to_string())),
            (None | Some("rect" | "rectangle"), 4) => {
                Ok(Region::Rectangle(Rect::new(nums[0], nums[1], nums[2], nums[3])))
            }
            (None | Some("poly" | "polygon"), n) if n >= 6 && n % 2 == 0 => {
                Ok(Region::Polygon(nums.chunks(2).map(|c| Point::new(c[0], c[1])).collect()))
            }
            _ => Err(bad_count()),
        }
    }

    /// The region in libtrax text form (`%.4f` numbers; masks as `mask:x,y,w,h,runs...`).
    pub fn to_wire(&self) -> String {
        match self {
            Region::Rectangle(r) => join(&[r.x, r.y, r.w, r.h]),
            Region::Polygon(p) => join(&p.iter().flat_map(|q| [q.x, q.y]).collect::<Vec<_>>()),
            Region::Mask(m) => m.to_wire(),
        }
    }

    /// The target this region describes, for initialising a tracker. Rectangles map exactly,
    /// polygons keep their orientation ([`RotatedRect::from_polygon`]), masks give the box of
    /// their foreground pixels.
    pub fn to_rotated(&self) -> Result<RotatedRect, RegionError> {
        let no_area = || RegionError::NoArea(self.to_wire());
        let r = match self {
            Region::Rectangle(r) => {
                if !(r.w > 0.0 && r.h > 0.0) {
                    return Err(no_area());
                }
                RotatedRect::from_rect(r)
            }
            Region::Polygon(p) => {
                let r = RotatedRect::from_polygon(p).ok_or_else(no_area)?;
                if polygon_area(p) <= 0.0 {
                    return Err(no_area());
                }
                r
            }
            Region::Mask(m) => RotatedRect::from_rect(&m.bounding_box().ok_or_else(no_area)?),
        };
        if r.is_valid() { Ok(r) } else { Err(no_area()) }
    }

    /// The region to report for an estimate: its bounding rectangle or its corners. An
    /// estimate with non-finite values or no area gives the empty rectangle `0,0,0,0`.
    pub fn from_estimate(r: &RotatedRect, kind: OutputKind) -> Self {
        if !r.is_valid() {
            return Region::Rectangle(Rect::new(0.0, 0.0, 0.0, 0.0));
        }
        match kind {
            OutputKind::Rectangle => Region::Rectangle(r.bounding_rect()),
            OutputKind::Polygon => Region::Polygon(r.corners().to_vec()),
        }
    }

    /// The output kind that matches this region: rectangles stay rectangles, polygons and masks
    /// are answered with polygons.
    pub fn natural_output(&self) -> OutputKind {
        match self {
            Region::Rectangle(_) => OutputKind::Rectangle,
            Region::Polygon(_) | Region::Mask(_) => OutputKind::Polygon,
        }
    }
}

/// Splits a `scheme:` prefix (`[a-z+.-]{1,16}`) from the body.
fn split_scheme(t: &str) -> (Option<&str>, &str) {
    if let Some(pos) = t.find(':') {
        let s = &t[..pos];
        if !s.is_empty() && s.len() <= 16 && s.bytes().all(|b| b.is_ascii_lowercase() || b"+.-".contains(&b)) {
            return (Some(s), &t[pos + 1..]);
        }
    }
    (None, t)
}

/// Splits on `,`; each field is trimmed, and an empty field is 0 (libtrax `atof`).
fn parse_numbers(body: &str, text: &str) -> Result<Vec<f64>, RegionError> {
    body.split(',')
        .map(|f| {
            let f = f.trim();
            if f.is_empty() {
                return Ok(0.0);
            }
            f.parse::<f64>().map_err(|_| RegionError::NotANumber { text: text.to_string(), field: f.to_string() })
        })
        .collect()
}

fn join(v: &[f64]) -> String {
    v.iter().map(|x| format!("{:.4}", if *x == 0.0 { 0.0 } else { *x })).collect::<Vec<_>>().join(",")
}

fn polygon_area(p: &[Point]) -> f64 {
    let n = p.len();
    let twice: f64 = (0..n).map(|i| p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y).sum();
    twice.abs() / 2.0
}

impl Mask {
    /// A mask from a row-major bitmap of `width × height` pixels at offset `(x, y)`.
    pub fn from_bitmap(x: i64, y: i64, width: u64, height: u64, pixels: &[bool]) -> Self {
        let mut runs = Vec::new();
        let mut current = false;
        let mut len = 0u64;
        for &p in pixels {
            if p != current {
                runs.push(len);
                current = p;
                len = 0;
            }
            len += 1;
        }
        if current {
            runs.push(len);
        }
        Self { x, y, width, height, runs }
    }

    /// The mask as a row-major bitmap; pixels not covered by the runs are background.
    pub fn to_bitmap(&self) -> Vec<bool> {
        let total = (self.width * self.height) as usize;
        let mut out = Vec::with_capacity(total);
        for (i, &len) in self.runs.iter().enumerate() {
            out.extend(std::iter::repeat_n(i % 2 == 1, len as usize));
        }
        out.resize(total, false);
        out
    }

    /// `mask:x,y,w,h,runs...` (a trailing background run is not written).
    pub fn to_wire(&self) -> String {
        let mut s = format!("mask:{},{},{},{}", self.x, self.y, self.width, self.height);
        for r in &self.runs {
            s.push(',');
            s.push_str(&r.to_string());
        }
        s
    }

    fn parse(body: &str, text: &str) -> Result<Self, RegionError> {
        let bad = |why: &str| RegionError::BadMask(text.to_string(), why.to_string());
        let fields: Vec<&str> = body.split(',').map(str::trim).collect();
        if fields.len() < 4 {
            return Err(bad("expected x,y,w,h followed by run lengths"));
        }
        let int = |f: &str| f.parse::<i64>().map_err(|_| bad(&format!("'{f}' is not an integer")));
        let (x, y, w, h) = (int(fields[0])?, int(fields[1])?, int(fields[2])?, int(fields[3])?);
        if w <= 0 || h <= 0 {
            return Err(bad("width and height must be positive"));
        }
        let (w, h) = (w as u64, h as u64);
        if w.saturating_mul(h) > MAX_MASK_PIXELS {
            return Err(bad(&format!("larger than {MAX_MASK_PIXELS} pixels")));
        }
        let mut runs = Vec::with_capacity(fields.len() - 4);
        let mut total = 0u64;
        for f in &fields[4..] {
            let r = f.parse::<u64>().map_err(|_| bad(&format!("'{f}' is not a run length")))?;
            total = total.saturating_add(r);
            runs.push(r);
        }
        if total > w * h {
            return Err(bad(&format!("runs cover {total} pixels but the mask has {}", w * h)));
        }
        Ok(Self { x, y, width: w, height: h, runs })
    }

    /// The VOT rectangle covering the foreground pixels (in image coordinates), or `None` for an
    /// empty mask. Works on the runs without building the bitmap.
    pub fn bounding_box(&self) -> Option<Rect> {
        let w = self.width;
        let (mut x0, mut y0, mut x1, mut y1) = (u64::MAX, u64::MAX, 0u64, 0u64);
        let mut pos = 0u64;
        for (i, &len) in self.runs.iter().enumerate() {
            if i % 2 == 1 && len > 0 {
                let (first, last) = (pos, pos + len - 1);
                let (r0, r1) = (first / w, last / w);
                let (c0, c1) = if r0 == r1 { (first % w, last % w) } else { (0, w - 1) };
                x0 = x0.min(c0);
                x1 = x1.max(c1);
                y0 = y0.min(r0);
                y1 = y1.max(r1);
            }
            pos += len;
        }
        if x0 == u64::MAX {
            return None;
        }
        Some(Rect::new(
            (self.x + x0 as i64) as f64,
            (self.y + y0 as i64) as f64,
            (x1 - x0 + 1) as f64,
            (y1 - y0 + 1) as f64,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Region {
        Region::parse(s).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    #[test]
    fn rectangles_polygons_and_prefixes() {
        assert_eq!(parse("1,2,3,4"), Region::Rectangle(Rect::new(1.0, 2.0, 3.0, 4.0)));
        assert_eq!(parse("rect:1,2,3,4"), parse("1,2,3,4"));
        assert_eq!(parse("rectangle:1,2,3,4"), parse("1,2,3,4"));
        assert_eq!(parse("1, 2, 3, 4"), parse("1,2,3,4"));
        let p = parse("poly:1,2,3,2,3,4,1,4");
        assert_eq!(p, parse("1,2,3,2,3,4,1,4"));
        assert!(matches!(p, Region::Polygon(ref v) if v.len() == 4));
        assert_eq!(parse("1,,3,4"), Region::Rectangle(Rect::new(1.0, 0.0, 3.0, 4.0)));
    }

    #[test]
    fn bad_counts_specials_and_garbage_are_errors() {
        for s in ["1,2", "1,2,3", "1,2,3,4,5", "1,2,3,4,5,6,7", "rect:1,2,3,4,5,6", "poly:1,2,3,4"] {
            assert!(matches!(Region::parse(s), Err(RegionError::BadCount { .. })), "{s}");
        }
        assert!(matches!(Region::parse("0"), Err(RegionError::Special(_))));
        assert!(matches!(Region::parse("special:0"), Err(RegionError::Special(_))));
        assert!(matches!(Region::parse("nan,nan,nan,nan"), Err(RegionError::NonFinite(_))));
        assert!(matches!(Region::parse("1,2,inf,4"), Err(RegionError::NonFinite(_))));
        assert!(matches!(Region::parse("abc"), Err(RegionError::NotANumber { .. })));
        assert!(matches!(Region::parse(""), Err(RegionError::Empty)));
        assert!(matches!(Region::parse("circle:1,2,3"), Err(RegionError::UnknownPrefix(_))));
    }

    #[test]
    fn vot_file_mask_syntax_is_not_a_mask() {
        // libtrax parses `m0,0,3,2,0,6` as text without a scheme; `m0` is not a number here.
        assert!(Region::parse("m0,0,3,2,0,6").is_err());
    }

    #[test]
    fn mask_golden_strings() {
        let m = Mask::from_bitmap(5, 6, 3, 2, &[true, true, false, false, true, true]);
        assert_eq!(m.to_wire(), "mask:5,6,3,2,0,2,2,2");
        let z = Mask::from_bitmap(0, 0, 3, 2, &[false; 6]);
        assert_eq!(z.to_wire(), "mask:0,0,3,2");
        let back = parse("mask:5,6,3,2,0,2,2,2");
        assert_eq!(back, Region::Mask(m.clone()));
        assert_eq!(m.to_bitmap(), vec![true, true, false, false, true, true]);
        assert_eq!(back.to_wire(), "mask:5,6,3,2,0,2,2,2");
        let probe = parse("mask:10,10,4,3,0,2,2,2,2,2,2");
        assert_eq!(probe.to_wire(), "mask:10,10,4,3,0,2,2,2,2,2,2");
    }

    #[test]
    fn mask_bounding_box_and_errors() {
        let m = Mask::from_bitmap(5, 6, 3, 2, &[true, true, false, false, true, true]);
        assert_eq!(m.bounding_box(), Some(Rect::new(5.0, 6.0, 3.0, 2.0)));
        let one = Mask::from_bitmap(
            10,
            20,
            4,
            3,
            &[false, false, false, false, false, false, true, false, false, false, false, false],
        );
        assert_eq!(one.bounding_box(), Some(Rect::new(12.0, 21.0, 1.0, 1.0)));
        assert!(parse("mask:0,0,3,2").to_rotated().is_err());
        assert!(matches!(Region::parse("mask:0,0,3,2,0,7"), Err(RegionError::BadMask(..))));
        assert!(matches!(Region::parse("mask:0,0,0,2"), Err(RegionError::BadMask(..))));
        assert!(matches!(Region::parse("mask:0,0,100000,100000,1"), Err(RegionError::BadMask(..))));
        assert!(matches!(Region::parse("mask:0,0,3"), Err(RegionError::BadMask(..))));
        assert!(matches!(Region::parse("mask:0,0,3,2,-1"), Err(RegionError::BadMask(..))));
    }

    #[test]
    fn conversion_to_rotated_rect() {
        let r = parse("10,20,30,40").to_rotated().unwrap();
        assert_eq!(r, RotatedRect::from_rect(&Rect::new(10.0, 20.0, 30.0, 40.0)));
        let p = parse("10,20,39,20,39,59,10,59").to_rotated().unwrap();
        assert!((p.cx - r.cx).abs() < 1e-9 && (p.w - r.w).abs() < 1e-9 && p.angle.abs() < 1e-9);
        let m = parse("mask:5,6,3,2,0,2,2,2").to_rotated().unwrap();
        assert_eq!(m, RotatedRect::from_rect(&Rect::new(5.0, 6.0, 3.0, 2.0)));
        for s in ["0,0,0,0", "1,2,0,4", "1,2,-3,4", "1,1,2,2,3,3", "1,1,1,1,1,1,1,1"] {
            assert!(matches!(parse(s).to_rotated(), Err(RegionError::NoArea(_))), "{s}");
        }
    }

    #[test]
    fn output_format() {
        let r = RotatedRect::from_rect(&Rect::new(397.0, 183.0, 100.0, 113.0));
        assert_eq!(Region::from_estimate(&r, OutputKind::Rectangle).to_wire(), "397.0000,183.0000,100.0000,113.0000");
        assert_eq!(
            Region::from_estimate(&RotatedRect::from_rect(&Rect::new(10.0, 20.0, 30.0, 40.0)), OutputKind::Polygon)
                .to_wire(),
            "10.0000,20.0000,39.0000,20.0000,39.0000,59.0000,10.0000,59.0000"
        );
        let bad = RotatedRect { cx: f64::NAN, cy: 0.0, w: 1.0, h: 1.0, angle: 0.0 };
        assert_eq!(Region::from_estimate(&bad, OutputKind::Polygon).to_wire(), "0.0000,0.0000,0.0000,0.0000");
        let zero = RotatedRect::new(5.0, 5.0, 0.0, 3.0, 0.0);
        assert_eq!(Region::from_estimate(&zero, OutputKind::Rectangle).to_wire(), "0.0000,0.0000,0.0000,0.0000");
        assert_eq!(join(&[-0.0, 1.23456]), "0.0000,1.2346");
    }
}
