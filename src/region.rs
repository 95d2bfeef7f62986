//! The one region type of rotrack — rectangle, polygon, RLE mask or VOT special code — with its
//! text parser and `%.4f` formatter, shared by the TraX wire ([`crate::trax::region`]) and VOT files
//! ([`crate::eval::region`]), which only add their policies on top.
//!
//! Text form: numbers separated by `,`, tabs or spaces (an empty field between commas is 0, as
//! libtrax's `atof` reads it), with an optional `rect:`/`rectangle:`/`poly:`/`polygon:`/`mask:`/
//! `special:` prefix. Without a prefix, 1 integer is a special code, 4 numbers a rectangle and an
//! even count ≥ 6 a polygon. VOT-file masks (`m…` without a colon) are not supported.

use crate::geometry::{Point, Rect, RotatedRect};

/// Largest mask (`w × h`) accepted, to bound the work done for one region.
pub const MAX_MASK_PIXELS: u64 = 100_000_000;

/// A region of one frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Region {
    /// VOT rectangle `x,y,w,h`.
    Rect(Rect),
    /// Polygon (at least three points when parsed).
    Polygon(Vec<Point>),
    /// Binary mask in run-length form.
    Mask(Mask),
    /// A VOT special code: [`Region::UNKNOWN`], [`Region::INITIALIZATION`], [`Region::FAILURE`] or
    /// another integer. Covers no pixels.
    Special(i32),
}

/// A binary mask: offset, size and row-major run lengths alternating background/foreground,
/// starting with background (possibly 0), as in the `mask:` text form.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    pub x: i64,
    pub y: i64,
    pub width: u64,
    pub height: u64,
    runs: Vec<u64>,
}

/// Why a text is not a region, or a region cannot be used as a target.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegionError {
    #[error("empty region")]
    Empty,
    #[error("unknown region prefix '{0}:'")]
    UnknownPrefix(String),
    #[error("'{field}' in region '{text}' is not a number")]
    NotANumber { text: String, field: String },
    #[error("region '{text}' contains a non-finite number")]
    NonFinite { text: String, nan: bool },
    #[error(
        "region '{text}' has {count} numbers; expected 4 (rectangle) or an even count of at least 6 (polygon)"
    )]
    BadCount { text: String, count: usize },
    #[error("special code '{0}' is not an integer")]
    BadCode(String),
    #[error("mask '{0}': {1}")]
    BadMask(String, String),
    #[error("mask regions in VOT file form ('m…') are not supported; use 'mask:x,y,w,h,runs…'")]
    MaskUnsupported,
    #[error("special region '{0}' cannot be tracked")]
    Special(String),
    #[error("region '{0}' has no area")]
    NoArea(String),
}

/// How a [`RotatedRect`] estimate is written as a region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// The axis-aligned bounding rectangle of the estimate.
    Rectangle,
    /// The four corners of the rotated estimate.
    Polygon,
}

/// An explicit kind prefix.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Prefix {
    Rect,
    Polygon,
    Special,
}

impl Region {
    /// Frame not annotated (ground truth) or not tracked (results).
    pub const UNKNOWN: i32 = 0;
    /// The tracker was (re)initialised on this frame.
    pub const INITIALIZATION: i32 = 1;
    /// The tracker failed on this frame (supervised experiment).
    pub const FAILURE: i32 = 2;

    /// The rectangle `0,0,0,0` reported when there is no prediction.
    pub fn no_prediction() -> Self {
        Region::Rect(Rect::new(0.0, 0.0, 0.0, 0.0))
    }

    /// Parses a region in text form (see the module doc). Any non-finite number is
    /// [`RegionError::NonFinite`]; what that means is left to the caller's policy.
    pub fn parse(text: &str) -> Result<Self, RegionError> {
        let t = text.trim();
        if t.is_empty() {
            return Err(RegionError::Empty);
        }
        let (scheme, body) = split_scheme(t);
        let prefix = match scheme {
            Some("mask") => return Mask::parse(body, text).map(Region::Mask),
            Some("rect" | "rectangle") => Some(Prefix::Rect),
            Some("poly" | "polygon") => Some(Prefix::Polygon),
            Some("special") => Some(Prefix::Special),
            Some(other) => return Err(RegionError::UnknownPrefix(other.to_string())),
            None if t.starts_with('m') => return Err(RegionError::MaskUnsupported),
            None => None,
        };
        let nums = parse_numbers(body, text)?;
        if let Some(v) = nums.iter().find(|v| !v.is_finite()) {
            return Err(RegionError::NonFinite {
                text: text.to_string(),
                nan: v.is_nan(),
            });
        }
        match (prefix, nums.len()) {
            (None | Some(Prefix::Special), 1) => {
                let v = nums[0];
                if v.fract() == 0.0 && v.abs() < 1e9 {
                    Ok(Region::Special(v as i32))
                } else {
                    Err(RegionError::BadCode(text.to_string()))
                }
            }
            (None | Some(Prefix::Rect), 4) => {
                Ok(Region::Rect(Rect::new(nums[0], nums[1], nums[2], nums[3])))
            }
            (None | Some(Prefix::Polygon), n) if n >= 6 && n % 2 == 0 => Ok(Region::Polygon(
                nums.chunks(2).map(|c| Point::new(c[0], c[1])).collect(),
            )),
            (_, count) => Err(RegionError::BadCount {
                text: text.to_string(),
                count,
            }),
        }
    }

    /// The text form: the code of a special region, `%.4f` numbers joined by commas (`-0` written
    /// as `0`) for rectangles and polygons, `mask:x,y,w,h,runs…` for masks.
    pub fn to_text(&self) -> String {
        match self {
            Region::Special(c) => c.to_string(),
            Region::Rect(r) => join(&[r.x, r.y, r.w, r.h]),
            Region::Polygon(p) => join(&p.iter().flat_map(|q| [q.x, q.y]).collect::<Vec<_>>()),
            Region::Mask(m) => m.to_text(),
        }
    }

    /// The region for an estimate: an unrotated estimate's exact rectangle or a rotated one's
    /// bounding rectangle ([`OutputKind::Rectangle`]), or its corners ([`OutputKind::Polygon`]).
    pub fn from_rotated(r: &RotatedRect, kind: OutputKind) -> Self {
        match kind {
            OutputKind::Rectangle if r.angle == 0.0 => Region::Rect(Rect::new(
                r.cx - (r.w - 1.0) / 2.0,
                r.cy - (r.h - 1.0) / 2.0,
                r.w,
                r.h,
            )),
            OutputKind::Rectangle => Region::Rect(r.bounding_rect()),
            OutputKind::Polygon => Region::Polygon(r.corners().to_vec()),
        }
    }

    /// The target this region describes. Rectangles map exactly, polygons keep their orientation
    /// ([`RotatedRect::from_polygon`]), masks give the box of their foreground pixels. Special
    /// regions and results that are not [`RotatedRect::is_valid`] are errors.
    pub fn to_rotated(&self) -> Result<RotatedRect, RegionError> {
        let no_area = || RegionError::NoArea(self.to_text());
        let r = match self {
            Region::Special(_) => return Err(RegionError::Special(self.to_text())),
            Region::Rect(r) => RotatedRect::from_rect(r),
            Region::Polygon(p) => RotatedRect::from_polygon(p).ok_or_else(no_area)?,
            Region::Mask(m) => RotatedRect::from_rect(&m.bounding_box().ok_or_else(no_area)?),
        };
        if r.is_valid() { Ok(r) } else { Err(no_area()) }
    }

    /// The axis-aligned VOT rectangle covering the region; `None` for special regions, empty
    /// polygons and empty masks.
    pub fn bounding_box(&self) -> Option<Rect> {
        match self {
            Region::Rect(r) => Some(*r),
            Region::Polygon(p) if !p.is_empty() => {
                let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
                for q in p {
                    x0 = x0.min(q.x);
                    y0 = y0.min(q.y);
                    x1 = x1.max(q.x);
                    y1 = y1.max(q.y);
                }
                Some(Rect::new(x0, y0, x1 - x0 + 1.0, y1 - y0 + 1.0))
            }
            Region::Mask(m) => m.bounding_box(),
            _ => None,
        }
    }

    /// Area of a polygon by the shoelace formula (0 for other regions).
    pub fn polygon_area(&self) -> f64 {
        let Region::Polygon(p) = self else { return 0.0 };
        let n = p.len();
        let twice: f64 = (0..n)
            .map(|i| p[i].x * p[(i + 1) % n].y - p[(i + 1) % n].x * p[i].y)
            .sum();
        twice.abs() / 2.0
    }

    /// True for rectangles, polygons and masks.
    pub fn is_shape(&self) -> bool {
        !matches!(self, Region::Special(_))
    }

    /// True for the special code `code`.
    pub fn is_special(&self, code: i32) -> bool {
        matches!(self, Region::Special(c) if *c == code)
    }

    /// Centre used for the precision metric: a rectangle's centre `x+(w-1)/2`, the mean of a
    /// polygon's vertices, a mask's bounding-box centre. `None` for special regions.
    pub fn center(&self) -> Option<Point> {
        match self {
            Region::Rect(r) => Some(Point::new(r.x + (r.w - 1.0) / 2.0, r.y + (r.h - 1.0) / 2.0)),
            Region::Polygon(p) if !p.is_empty() => {
                let n = p.len() as f64;
                Some(Point::new(
                    p.iter().map(|q| q.x).sum::<f64>() / n,
                    p.iter().map(|q| q.y).sum::<f64>() / n,
                ))
            }
            Region::Mask(m) => m.bounding_box().and_then(|b| Region::Rect(b).center()),
            _ => None,
        }
    }
}

/// Splits a `scheme:` prefix (`[a-z+.-]{1,16}`) from the body.
fn split_scheme(t: &str) -> (Option<&str>, &str) {
    if let Some(pos) = t.find(':') {
        let s = &t[..pos];
        if !s.is_empty()
            && s.len() <= 16
            && s.bytes()
                .all(|b| b.is_ascii_lowercase() || b"+.-".contains(&b))
        {
            return (Some(s), &t[pos + 1..]);
        }
    }
    (None, t)
}

/// The fields of a number list: split on `,`, each part trimmed and split again on runs of tabs
/// and spaces. A comma-separated part that is empty stays as one empty field.
fn fields(body: &str) -> Vec<&str> {
    let mut out = Vec::new();
    for part in body.split(',') {
        let part = part.trim();
        if part.is_empty() {
            out.push(part);
        } else {
            out.extend(part.split([' ', '\t']).filter(|f| !f.is_empty()));
        }
    }
    out
}

/// The numbers of a list; an empty field is 0 (libtrax `atof`).
fn parse_numbers(body: &str, text: &str) -> Result<Vec<f64>, RegionError> {
    fields(body)
        .into_iter()
        .map(|f| {
            if f.is_empty() {
                return Ok(0.0);
            }
            f.parse::<f64>().map_err(|_| RegionError::NotANumber {
                text: text.to_string(),
                field: f.to_string(),
            })
        })
        .collect()
}

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{:.4}", if *x == 0.0 { 0.0 } else { *x }))
        .collect::<Vec<_>>()
        .join(",")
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
        Self {
            x,
            y,
            width,
            height,
            runs,
        }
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
    pub fn to_text(&self) -> String {
        let mut s = format!("mask:{},{},{},{}", self.x, self.y, self.width, self.height);
        for r in &self.runs {
            s.push(',');
            s.push_str(&r.to_string());
        }
        s
    }

    fn parse(body: &str, text: &str) -> Result<Self, RegionError> {
        let bad = |why: &str| RegionError::BadMask(text.to_string(), why.to_string());
        let fields = fields(body);
        if fields.len() < 4 {
            return Err(bad("expected x,y,w,h followed by run lengths"));
        }
        let int = |f: &str| {
            f.parse::<i64>()
                .map_err(|_| bad(&format!("'{f}' is not an integer")))
        };
        let (x, y, w, h) = (
            int(fields[0])?,
            int(fields[1])?,
            int(fields[2])?,
            int(fields[3])?,
        );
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
            let r = f
                .parse::<u64>()
                .map_err(|_| bad(&format!("'{f}' is not a run length")))?;
            total = total.saturating_add(r);
            runs.push(r);
        }
        if total > w * h {
            return Err(bad(&format!(
                "runs cover {total} pixels but the mask has {}",
                w * h
            )));
        }
        Ok(Self {
            x,
            y,
            width: w,
            height: h,
            runs,
        })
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
                let (c0, c1) = if r0 == r1 {
                    (first % w, last % w)
                } else {
                    (0, w - 1)
                };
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
    fn rectangles_polygons_prefixes_and_separators() {
        let r = Region::Rect(Rect::new(1.0, 2.0, 3.0, 4.0));
        for s in [
            "1,2,3,4",
            "rect:1,2,3,4",
            "rectangle:1,2,3,4",
            "1, 2, 3, 4",
            "1\t2\t3\t4\r",
            "1 2  3 4",
        ] {
            assert_eq!(parse(s), r, "{s}");
        }
        let p = parse("poly:1,2,3,2,3,4,1,4");
        assert_eq!(p, parse("1,2,3,2,3,4,1,4"));
        assert_eq!(p, parse("polygon:1 2 3 2 3 4 1 4"));
        assert!(matches!(p, Region::Polygon(ref v) if v.len() == 4));
        assert_eq!(parse("1,,3,4"), Region::Rect(Rect::new(1.0, 0.0, 3.0, 4.0)));
        assert_eq!(parse("1"), Region::Special(1));
        assert_eq!(parse("special:2"), Region::Special(Region::FAILURE));
    }

    #[test]
    fn bad_counts_codes_and_garbage_are_errors() {
        for s in [
            "1,2",
            "1,2,3",
            "1,2,3,4,5",
            "1,2,3,4,5,6,7",
            "rect:1,2,3,4,5,6",
            "poly:1,2,3,4",
            "special:1,2",
        ] {
            assert!(
                matches!(Region::parse(s), Err(RegionError::BadCount { .. })),
                "{s}"
            );
        }
        assert!(matches!(
            Region::parse("1,2,3"),
            Err(RegionError::BadCount { count: 3, .. })
        ));
        assert!(matches!(Region::parse("1.5"), Err(RegionError::BadCode(_))));
        assert!(matches!(
            Region::parse("nan,nan,nan,nan"),
            Err(RegionError::NonFinite { nan: true, .. })
        ));
        assert!(matches!(
            Region::parse("1,2,inf,4"),
            Err(RegionError::NonFinite { nan: false, .. })
        ));
        assert!(matches!(
            Region::parse("abc"),
            Err(RegionError::NotANumber { .. })
        ));
        assert!(matches!(
            Region::parse("1,x,3,4"),
            Err(RegionError::NotANumber { .. })
        ));
        assert!(matches!(Region::parse(""), Err(RegionError::Empty)));
        assert!(matches!(
            Region::parse("circle:1,2,3"),
            Err(RegionError::UnknownPrefix(_))
        ));
        // VOT-file mask syntax (`m0,0,3,2,0,6`, no scheme) is not read as a mask.
        assert_eq!(
            Region::parse("m0,0,3,2,0,6"),
            Err(RegionError::MaskUnsupported)
        );
    }

    #[test]
    fn mask_golden_strings() {
        let m = Mask::from_bitmap(5, 6, 3, 2, &[true, true, false, false, true, true]);
        assert_eq!(m.to_text(), "mask:5,6,3,2,0,2,2,2");
        let z = Mask::from_bitmap(0, 0, 3, 2, &[false; 6]);
        assert_eq!(z.to_text(), "mask:0,0,3,2");
        let back = parse("mask:5,6,3,2,0,2,2,2");
        assert_eq!(back, Region::Mask(m.clone()));
        assert_eq!(m.to_bitmap(), vec![true, true, false, false, true, true]);
        assert_eq!(back.to_text(), "mask:5,6,3,2,0,2,2,2");
        let probe = parse("mask:10,10,4,3,0,2,2,2,2,2,2");
        assert_eq!(probe.to_text(), "mask:10,10,4,3,0,2,2,2,2,2,2");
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
            &[
                false, false, false, false, false, false, true, false, false, false, false, false,
            ],
        );
        assert_eq!(one.bounding_box(), Some(Rect::new(12.0, 21.0, 1.0, 1.0)));
        assert_eq!(
            Region::Mask(one).bounding_box(),
            Some(Rect::new(12.0, 21.0, 1.0, 1.0))
        );
        assert!(parse("mask:0,0,3,2").to_rotated().is_err());
        assert!(matches!(
            Region::parse("mask:0,0,3,2,0,7"),
            Err(RegionError::BadMask(..))
        ));
        assert!(matches!(
            Region::parse("mask:0,0,0,2"),
            Err(RegionError::BadMask(..))
        ));
        assert!(matches!(
            Region::parse("mask:0,0,100000,100000,1"),
            Err(RegionError::BadMask(..))
        ));
        assert!(matches!(
            Region::parse("mask:0,0,3"),
            Err(RegionError::BadMask(..))
        ));
        assert!(matches!(
            Region::parse("mask:0,0,3,2,-1"),
            Err(RegionError::BadMask(..))
        ));
    }

    #[test]
    fn writes_text() {
        assert_eq!(Region::Special(2).to_text(), "2");
        assert_eq!(
            Region::Rect(Rect::new(1.0, 2.5, 3.0, 4.0)).to_text(),
            "1.0000,2.5000,3.0000,4.0000"
        );
        let p = Region::Polygon(vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 1.0),
        ]);
        assert_eq!(p.to_text(), "0.0000,0.0000,1.0000,0.0000,1.0000,1.0000");
        assert_eq!(join(&[-0.0, 1.23456]), "0.0000,1.2346");
        assert_eq!(
            Region::no_prediction().to_text(),
            "0.0000,0.0000,0.0000,0.0000"
        );
    }

    #[test]
    fn conversions_to_and_from_rotated_rect() {
        let r = parse("10,20,30,40").to_rotated().unwrap();
        assert_eq!(
            r,
            RotatedRect::from_rect(&Rect::new(10.0, 20.0, 30.0, 40.0))
        );
        let p = parse("10,20,39,20,39,59,10,59").to_rotated().unwrap();
        assert!((p.cx - r.cx).abs() < 1e-9 && (p.w - r.w).abs() < 1e-9 && p.angle.abs() < 1e-9);
        let m = parse("mask:5,6,3,2,0,2,2,2").to_rotated().unwrap();
        assert_eq!(m, RotatedRect::from_rect(&Rect::new(5.0, 6.0, 3.0, 2.0)));
        for s in ["0,0,0,0", "1,2,0,4", "1,2,-3,4"] {
            assert!(
                matches!(parse(s).to_rotated(), Err(RegionError::NoArea(_))),
                "{s}"
            );
        }
        assert!(matches!(
            Region::Special(0).to_rotated(),
            Err(RegionError::Special(_))
        ));

        let e = RotatedRect::new(50.0, 40.0, 21.0, 11.0, 0.0);
        assert_eq!(
            Region::from_rotated(&e, OutputKind::Rectangle),
            Region::Rect(Rect::new(40.0, 35.0, 21.0, 11.0))
        );
        let rot = RotatedRect::new(50.0, 40.0, 21.0, 11.0, 0.3);
        let back = Region::from_rotated(&rot, OutputKind::Polygon)
            .to_rotated()
            .unwrap();
        assert!((back.angle - 0.3).abs() < 1e-9 && (back.w - 21.0).abs() < 1e-9);
        let bb = Region::from_rotated(&rot, OutputKind::Rectangle);
        assert_eq!(bb, Region::Rect(rot.bounding_rect()));
        assert_eq!(
            Region::Polygon(rot.corners().to_vec()).bounding_box(),
            Some(rot.bounding_rect())
        );
    }
}
