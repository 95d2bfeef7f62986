//! Camera roll: the angle schedule `θ(t)` (`steady:DEG` or `swing:AMP:PERIOD`) and the turn of a
//! frame, padded to its diagonal square, about its centre — pixels and ground-truth points alike.

use crate::geometry::Point;
use crate::imaging::warp::{Border, Warp, sample_into};
use crate::imaging::{Planar, channel_mean};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// How the roll angle changes with the 0-based frame index `t`, in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RollSpec {
    /// `steady:D`: `θ(t) = D·t`.
    Steady { deg_per_frame: f64 },
    /// `swing:A:P`: `θ(t) = A·sin(2πt/P)`.
    Swing {
        amplitude_deg: f64,
        period_frames: f64,
    },
}

impl RollSpec {
    /// `θ(t)` in degrees, without any start offset.
    pub fn angle_deg(&self, t: usize) -> f64 {
        let t = t as f64;
        match *self {
            RollSpec::Steady { deg_per_frame } => deg_per_frame * t,
            RollSpec::Swing {
                amplitude_deg,
                period_frames,
            } => amplitude_deg * (2.0 * PI * t / period_frames).sin(),
        }
    }
}

impl FromStr for RollSpec {
    type Err = String;

    /// Parses `steady:DEG_PER_FRAME` or `swing:AMPLITUDE_DEG:PERIOD_FRAMES`.
    fn from_str(s: &str) -> Result<Self, String> {
        let usage = "expected steady:DEG_PER_FRAME or swing:AMPLITUDE_DEG:PERIOD_FRAMES";
        let parts: Vec<&str> = s.trim().split(':').collect();
        let num = |text: &str, what: &str| -> Result<f64, String> {
            match text.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!(
                    "roll '{s}': {what} '{text}' is not a finite number"
                )),
            }
        };
        match parts.as_slice() {
            ["steady", d] => Ok(RollSpec::Steady {
                deg_per_frame: num(d, "degrees per frame")?,
            }),
            ["swing", a, p] => {
                let period_frames = num(p, "period")?;
                if period_frames <= 0.0 {
                    return Err(format!("roll '{s}': the period must be positive"));
                }
                Ok(RollSpec::Swing {
                    amplitude_deg: num(a, "amplitude")?,
                    period_frames,
                })
            }
            _ => Err(format!("roll '{s}': {usage}")),
        }
    }
}

impl fmt::Display for RollSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RollSpec::Steady { deg_per_frame } => write!(f, "steady:{deg_per_frame}"),
            RollSpec::Swing {
                amplitude_deg,
                period_frames,
            } => write!(f, "swing:{amplitude_deg}:{period_frames}"),
        }
    }
}

/// Side of the square a `w × h` frame is padded to: `ceil(sqrt(w² + h²))`.
pub fn padded_side(w: usize, h: usize) -> usize {
    let n = (w * w + h * h) as u128;
    let mut s = (n as f64).sqrt() as u128;
    while s * s < n {
        s += 1;
    }
    while s > 0 && (s - 1) * (s - 1) >= n {
        s -= 1;
    }
    s as usize
}

/// The turn of one `w × h` frame by `angle` radians (positive: +x towards +y, clockwise on
/// screen) about its centre `((w-1)/2, (h-1)/2)`, which lands on the centre `((S-1)/2, (S-1)/2)`
/// of the `S × S` padded frame ([`padded_side`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTurn {
    /// Source frame size.
    pub width: usize,
    pub height: usize,
    /// Side of the turned, padded frame.
    pub side: usize,
    /// Radians.
    pub angle: f64,
}

impl FrameTurn {
    pub fn new(width: usize, height: usize, angle: f64) -> Self {
        Self {
            width,
            height,
            side: padded_side(width, height),
            angle,
        }
    }

    /// Where source point `p` (pixel-index coordinates) lies in the turned frame.
    pub fn point(&self, p: Point) -> Point {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (
            p.x - (self.width as f64 - 1.0) / 2.0,
            p.y - (self.height as f64 - 1.0) / 2.0,
        );
        let o = (self.side as f64 - 1.0) / 2.0;
        Point::new(o + c * dx - s * dy, o + s * dx + c * dy)
    }

    /// The turned frame, `(channels, S, S)`: every pixel samples the source bilinearly at its
    /// pre-image; the padding (and any tap outside the source) is the source's mean colour.
    /// Values are rounded to integers in `0..=255`.
    pub fn frame(&self, src: &Planar) -> Planar {
        let ch = src.dim().0;
        let warp = Warp {
            cx: (self.width as f64 - 1.0) / 2.0,
            cy: (self.height as f64 - 1.0) / 2.0,
            angle: -self.angle,
            scale: 1.0,
        };
        let mut out = Planar::zeros((ch, self.side, self.side));
        sample_into(
            src.view(),
            &warp,
            Border::Constant(channel_mean(src.view())),
            &mut out,
        );
        out.mapv_inplace(|v| v.round().clamp(0.0, 255.0));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints_specs() {
        let s: RollSpec = "steady:1.5".parse().unwrap();
        assert_eq!(s, RollSpec::Steady { deg_per_frame: 1.5 });
        assert_eq!(s.angle_deg(4), 6.0);
        let w: RollSpec = "swing:45:120".parse().unwrap();
        assert!((w.angle_deg(30) - 45.0).abs() < 1e-12);
        assert_eq!(w.to_string(), "swing:45:120");
        for bad in [
            "",
            "steady",
            "steady:x",
            "swing:45",
            "swing:45:0",
            "spin:3",
            "steady:inf",
        ] {
            assert!(bad.parse::<RollSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn pads_to_the_diagonal_and_turns_about_the_centre() {
        assert_eq!(padded_side(3, 4), 5);
        assert_eq!(padded_side(320, 240), 400);
        assert_eq!(padded_side(640, 360), 735);
        let t = FrameTurn::new(320, 240, 90f64.to_radians());
        let c = t.point(Point::new(159.5, 119.5));
        assert!((c.x - 199.5).abs() < 1e-9 && (c.y - 199.5).abs() < 1e-9);
        // +x turns towards +y.
        let p = t.point(Point::new(169.5, 119.5));
        assert!((p.x - 199.5).abs() < 1e-9 && (p.y - 209.5).abs() < 1e-9);
    }
}
