//! VOT regions as they appear in ground-truth and result files: rectangles, polygons and the
//! special codes (0 unknown / skipped / not annotated, 1 initialisation, 2 failure).
//!
//! Masks (`m…` lines) are out of scope: reading one gives [`RegionError::MaskUnsupported`].

use crate::geometry::{Point, Rect, RotatedRect};

/// A region of one frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Region {
    /// VOT rectangle `x,y,w,h`.
    Rect(Rect),
    /// Polygon with at least three points.
    Polygon(Vec<Point>),
    /// A special code: [`Region::UNKNOWN`], [`Region::INITIALIZATION`], [`Region::FAILURE`] or another
    /// integer. Rasterises to nothing.
    Special(i32),
}

/// A line that is not a region.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RegionError {
    #[error("empty region")]
    Empty,
    #[error("'{0}' is not a number")]
    BadNumber(String),
    #[error("a region needs 1, 4 or an even number (at least 6) of values, not {0}")]
    BadCount(usize),
    #[error("mask regions are not supported")]
    MaskUnsupported,
}

impl Region {
    /// Frame not annotated (ground truth) or not tracked (results).
    pub const UNKNOWN: i32 = 0;
    /// The tracker was (re)initialised on this frame.
    pub const INITIALIZATION: i32 = 1;
    /// The tracker failed on this frame (supervised experiment).
    pub const FAILURE: i32 = 2;

    /// Parses one line of a VOT or OTB file. Values may be separated by commas, tabs or spaces.
    /// One value is a special code; any NaN makes the region [`Region::UNKNOWN`].
    pub fn parse(line: &str) -> Result<Self, RegionError> {
        let line = line.trim();
        if line.is_empty() {
            return Err(RegionError::Empty);
        }
        if line.starts_with('m') {
            return Err(RegionError::MaskUnsupported);
        }
        let mut values = Vec::with_capacity(8);
        for tok in line.split([',', '\t', ' ']).filter(|t| !t.is_empty()) {
            let v: f64 = tok
                .trim()
                .parse()
                .map_err(|_| RegionError::BadNumber(tok.to_string()))?;
            values.push(v);
        }
        match values.len() {
            1 if values[0].is_nan() => Ok(Region::Special(Self::UNKNOWN)),
            1 if values[0].is_finite() && values[0].fract() == 0.0 && values[0].abs() < 1e9 => {
                Ok(Region::Special(values[0] as i32))
            }
            1 => Err(RegionError::BadNumber(line.to_string())),
            _ if values.iter().any(|v| v.is_nan()) => Ok(Region::Special(Self::UNKNOWN)),
            4 => Ok(Region::Rect(Rect::new(
                values[0], values[1], values[2], values[3],
            ))),
            n if n >= 6 && n % 2 == 0 => Ok(Region::Polygon(
                values.chunks(2).map(|c| Point::new(c[0], c[1])).collect(),
            )),
            n => Err(RegionError::BadCount(n)),
        }
    }

    /// The VOT text form: the code for a special region, else `%.4f` values separated by commas.
    pub fn to_vot_string(&self) -> String {
        match self {
            Region::Special(c) => c.to_string(),
            Region::Rect(r) => format!("{:.4},{:.4},{:.4},{:.4}", r.x, r.y, r.w, r.h),
            Region::Polygon(pts) => pts
                .iter()
                .map(|p| format!("{:.4},{:.4}", p.x, p.y))
                .collect::<Vec<_>>()
                .join(","),
        }
    }

    /// The region a tracker estimate is reported as: a rectangle when the angle is exactly 0,
    /// else the 4-corner polygon. A non-finite estimate becomes `0,0,0,0` ("no prediction").
    pub fn from_estimate(r: &RotatedRect) -> Self {
        let finite = [r.cx, r.cy, r.w, r.h, r.angle]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            Region::Rect(Rect::new(0.0, 0.0, 0.0, 0.0))
        } else if r.angle == 0.0 {
            Region::Rect(Rect::new(
                r.cx - (r.w - 1.0) / 2.0,
                r.cy - (r.h - 1.0) / 2.0,
                r.w,
                r.h,
            ))
        } else {
            Region::Polygon(r.corners().to_vec())
        }
    }

    /// The rotated rectangle to initialise a tracker with; `None` for special or degenerate regions.
    pub fn to_rotated(&self) -> Option<RotatedRect> {
        let r = match self {
            Region::Rect(r) => RotatedRect::from_rect(r),
            Region::Polygon(p) => RotatedRect::from_polygon(p)?,
            Region::Special(_) => return None,
        };
        r.is_valid().then_some(r)
    }

    /// True for rectangles and polygons.
    pub fn is_shape(&self) -> bool {
        !matches!(self, Region::Special(_))
    }

    /// True for the special code `code`.
    pub fn is_special(&self, code: i32) -> bool {
        matches!(self, Region::Special(c) if *c == code)
    }

    /// Centre used for the precision metric: the rectangle's centre `x+(w-1)/2`, or the mean of
    /// the polygon's vertices. `None` for special regions.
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
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_all_forms_and_separators() {
        assert_eq!(Region::parse("1").unwrap(), Region::Special(1));
        assert_eq!(
            Region::parse("nan,nan,nan,nan").unwrap(),
            Region::Special(0)
        );
        assert_eq!(
            Region::parse("NaN\tNaN\tNaN\tNaN").unwrap(),
            Region::Special(0)
        );
        assert_eq!(
            Region::parse("1,2,3,4").unwrap(),
            Region::Rect(Rect::new(1.0, 2.0, 3.0, 4.0))
        );
        assert_eq!(
            Region::parse("1\t2\t3\t4\r").unwrap(),
            Region::Rect(Rect::new(1.0, 2.0, 3.0, 4.0))
        );
        assert_eq!(
            Region::parse("1 2  3 4").unwrap(),
            Region::Rect(Rect::new(1.0, 2.0, 3.0, 4.0))
        );
        assert!(
            matches!(Region::parse("1,2,3,4,5,6,7,8").unwrap(), Region::Polygon(p) if p.len() == 4)
        );
        assert_eq!(Region::parse("1,2,3"), Err(RegionError::BadCount(3)));
        assert_eq!(Region::parse(""), Err(RegionError::Empty));
        assert_eq!(
            Region::parse("m1,2,3,4,5"),
            Err(RegionError::MaskUnsupported)
        );
        assert!(matches!(
            Region::parse("1,x,3,4"),
            Err(RegionError::BadNumber(_))
        ));
        assert!(Region::parse("1.5").is_err());
    }

    #[test]
    fn writes_vot_text() {
        assert_eq!(Region::Special(2).to_vot_string(), "2");
        assert_eq!(
            Region::Rect(Rect::new(1.0, 2.5, 3.0, 4.0)).to_vot_string(),
            "1.0000,2.5000,3.0000,4.0000"
        );
        let p = Region::Polygon(vec![
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(1.0, 1.0),
        ]);
        assert_eq!(
            p.to_vot_string(),
            "0.0000,0.0000,1.0000,0.0000,1.0000,1.0000"
        );
    }

    #[test]
    fn estimate_round_trips_through_region() {
        let r = RotatedRect::new(50.0, 40.0, 21.0, 11.0, 0.0);
        assert_eq!(
            Region::from_estimate(&r),
            Region::Rect(Rect::new(40.0, 35.0, 21.0, 11.0))
        );
        let rot = RotatedRect::new(50.0, 40.0, 21.0, 11.0, 0.3);
        let back = Region::from_estimate(&rot).to_rotated().unwrap();
        assert!((back.angle - 0.3).abs() < 1e-9 && (back.w - 21.0).abs() < 1e-9);
        let bad = RotatedRect { cx: f64::NAN, ..r };
        assert_eq!(
            Region::from_estimate(&bad),
            Region::Rect(Rect::new(0.0, 0.0, 0.0, 0.0))
        );
        assert!(Region::Special(0).to_rotated().is_none());
    }
}
