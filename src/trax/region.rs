//! TraX wire policy on top of [`crate::region`]: clients may not send special, non-finite or
//! degenerate regions, and the server never sends special or empty regions back.
//!
//! An estimate that cannot be written is sent as the empty rectangle `0,0,0,0` ("no prediction").

use crate::geometry::RotatedRect;
pub use crate::region::{Mask, OutputKind, Region, RegionError};

/// Parses a region a client sent (`initialize`), rejecting special regions.
pub fn parse(text: &str) -> Result<Region, RegionError> {
    match Region::parse(text)? {
        Region::Special(_) => Err(RegionError::Special(text.to_string())),
        r => Ok(r),
    }
}

/// The target a client's region describes, for initialising a tracker; regions without area
/// (including polygons whose corners are collinear) are errors.
pub fn target(r: &Region) -> Result<RotatedRect, RegionError> {
    if matches!(r, Region::Polygon(_)) && r.polygon_area() <= 0.0 {
        return Err(RegionError::NoArea(r.to_text()));
    }
    r.to_rotated()
}

/// The region to report for an estimate: its bounding rectangle or its corners. An estimate
/// with non-finite values or no area gives the empty rectangle `0,0,0,0`.
pub fn reply(r: &RotatedRect, kind: OutputKind) -> Region {
    if r.is_valid() {
        Region::from_rotated(r, kind)
    } else {
        Region::no_prediction()
    }
}

/// The output kind that matches a client's region: rectangles stay rectangles, polygons and masks
/// are answered with polygons.
pub fn natural_output(r: &Region) -> OutputKind {
    match r {
        Region::Rect(_) | Region::Special(_) => OutputKind::Rectangle,
        Region::Polygon(_) | Region::Mask(_) => OutputKind::Polygon,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Rect;

    fn parse_ok(s: &str) -> Region {
        parse(s).unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    #[test]
    fn specials_and_non_finite_are_rejected() {
        assert!(matches!(parse("0"), Err(RegionError::Special(_))));
        assert!(matches!(parse("special:0"), Err(RegionError::Special(_))));
        assert!(matches!(
            parse("nan,nan,nan,nan"),
            Err(RegionError::NonFinite { .. })
        ));
        assert!(matches!(
            parse("1,2,inf,4"),
            Err(RegionError::NonFinite { .. })
        ));
        assert!(parse("m0,0,3,2,0,6").is_err());
        assert_eq!(
            parse_ok("rect:1,2,3,4"),
            Region::Rect(Rect::new(1.0, 2.0, 3.0, 4.0))
        );
    }

    #[test]
    fn degenerate_targets_are_rejected() {
        for s in [
            "0,0,0,0",
            "1,2,0,4",
            "1,2,-3,4",
            "1,1,2,2,3,3",
            "1,1,1,1,1,1,1,1",
        ] {
            assert!(
                matches!(target(&parse_ok(s)), Err(RegionError::NoArea(_))),
                "{s}"
            );
        }
        assert!(target(&parse_ok("mask:0,0,3,2")).is_err());
        let r = target(&parse_ok("10,20,30,40")).unwrap();
        assert_eq!(
            r,
            RotatedRect::from_rect(&Rect::new(10.0, 20.0, 30.0, 40.0))
        );
    }

    #[test]
    fn output_format() {
        let r = RotatedRect::from_rect(&Rect::new(397.0, 183.0, 100.0, 113.0));
        assert_eq!(
            reply(&r, OutputKind::Rectangle).to_text(),
            "397.0000,183.0000,100.0000,113.0000"
        );
        assert_eq!(
            reply(
                &RotatedRect::from_rect(&Rect::new(10.0, 20.0, 30.0, 40.0)),
                OutputKind::Polygon
            )
            .to_text(),
            "10.0000,20.0000,39.0000,20.0000,39.0000,59.0000,10.0000,59.0000"
        );
        let bad = RotatedRect {
            cx: f64::NAN,
            cy: 0.0,
            w: 1.0,
            h: 1.0,
            angle: 0.0,
        };
        assert_eq!(
            reply(&bad, OutputKind::Polygon).to_text(),
            "0.0000,0.0000,0.0000,0.0000"
        );
        let zero = RotatedRect::new(5.0, 5.0, 0.0, 3.0, 0.0);
        assert_eq!(
            reply(&zero, OutputKind::Rectangle).to_text(),
            "0.0000,0.0000,0.0000,0.0000"
        );
    }

    #[test]
    fn natural_output_follows_the_input_kind() {
        assert_eq!(natural_output(&parse_ok("1,2,3,4")), OutputKind::Rectangle);
        assert_eq!(
            natural_output(&parse_ok("1,2,3,2,3,4,1,4")),
            OutputKind::Polygon
        );
        assert_eq!(
            natural_output(&parse_ok("mask:5,6,3,2,0,2,2,2")),
            OutputKind::Polygon
        );
    }
}
