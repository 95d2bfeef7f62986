//! VOT file policy on top of [`crate::region`]: how ground-truth and result lines are read and
//! how a tracker estimate is written into a result file.
//!
//! A line with any NaN is [`Region::UNKNOWN`]; masks are out of scope ([`RegionError::MaskUnsupported`]).

use crate::geometry::RotatedRect;
pub use crate::region::{OutputKind, Region, RegionError};

/// Parses one line of a VOT or OTB file (values separated by commas, tabs or spaces). One value
/// is a special code; any NaN makes the region [`Region::UNKNOWN`].
pub fn parse_line(line: &str) -> Result<Region, RegionError> {
    match Region::parse(line) {
        Err(RegionError::NonFinite { nan: true, .. }) => Ok(Region::Special(Region::UNKNOWN)),
        Ok(Region::Mask(_)) => Err(RegionError::MaskUnsupported),
        other => other,
    }
}

/// The region a tracker estimate is reported as: a rectangle when the angle is exactly 0, else
/// the 4-corner polygon. A non-finite estimate becomes `0,0,0,0` ("no prediction").
pub fn from_estimate(r: &RotatedRect) -> Region {
    if ![r.cx, r.cy, r.w, r.h, r.angle]
        .iter()
        .all(|v| v.is_finite())
    {
        Region::no_prediction()
    } else if r.angle == 0.0 {
        Region::from_rotated(r, OutputKind::Rectangle)
    } else {
        Region::from_rotated(r, OutputKind::Polygon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Rect;

    #[test]
    fn nan_lines_are_unknown_and_masks_unsupported() {
        assert_eq!(parse_line("1").unwrap(), Region::Special(1));
        assert_eq!(parse_line("nan,nan,nan,nan").unwrap(), Region::Special(0));
        assert_eq!(
            parse_line("NaN\tNaN\tNaN\tNaN").unwrap(),
            Region::Special(0)
        );
        assert_eq!(parse_line("nan").unwrap(), Region::Special(0));
        assert_eq!(
            parse_line("1\t2\t3\t4\r").unwrap(),
            Region::Rect(Rect::new(1.0, 2.0, 3.0, 4.0))
        );
        assert!(
            matches!(parse_line("1,2,3,4,5,6,7,8").unwrap(), Region::Polygon(p) if p.len() == 4)
        );
        assert!(matches!(
            parse_line("1,2,3"),
            Err(RegionError::BadCount { count: 3, .. })
        ));
        assert_eq!(parse_line(""), Err(RegionError::Empty));
        assert_eq!(parse_line("m1,2,3,4,5"), Err(RegionError::MaskUnsupported));
        assert_eq!(
            parse_line("mask:0,0,3,2,0,2"),
            Err(RegionError::MaskUnsupported)
        );
        assert!(matches!(
            parse_line("1,x,3,4"),
            Err(RegionError::NotANumber { .. })
        ));
        assert!(parse_line("1.5").is_err());
    }

    #[test]
    fn estimate_round_trips_through_region() {
        let r = RotatedRect::new(50.0, 40.0, 21.0, 11.0, 0.0);
        assert_eq!(
            from_estimate(&r),
            Region::Rect(Rect::new(40.0, 35.0, 21.0, 11.0))
        );
        let rot = RotatedRect::new(50.0, 40.0, 21.0, 11.0, 0.3);
        let back = from_estimate(&rot).to_rotated().unwrap();
        assert!((back.angle - 0.3).abs() < 1e-9 && (back.w - 21.0).abs() < 1e-9);
        let bad = RotatedRect { cx: f64::NAN, ..r };
        assert_eq!(from_estimate(&bad), Region::no_prediction());
        assert!(Region::Special(0).to_rotated().is_err());
    }
}
