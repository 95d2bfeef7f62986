//! The plan of one learned update: the crop geometry, S's scales and the bank angles the head
//! runs on.

use super::buffers::AngleBuffers;
use super::params::{AngleScoring, LearnedParams};
use super::passes::Branch;
use super::target::Target;
use crate::backbone::network::{EXEMPLAR, INSTANCE};
use crate::geometry::Point;
use crate::tracking::consistency::nearest_angles_into;

/// The crop geometry of a frame: context and search sides, and the target in crop pixels.
pub(super) struct Geometry {
    /// Search crop side (frame pixels).
    pub s_x: f64,
    /// Target size in template-crop pixels.
    pub tw: f64,
    pub th: f64,
    /// Frame pixels per search-crop pixel.
    pub crop_to_frame: f64,
    /// The target's centre and angle (crop offsets turn with it).
    pub centre: Point,
    pub angle: f64,
}

impl Geometry {
    /// The geometry of this frame's crops around `centre`.
    pub fn of(p: &LearnedParams, t: &Target, centre: Point) -> Self {
        let s_z = context_side(p, t.w, t.h);
        let s_x = s_z * INSTANCE as f64 / EXEMPLAR as f64;
        Self {
            s_x,
            tw: t.w * EXEMPLAR as f64 / s_z,
            th: t.h * EXEMPLAR as f64 / s_z,
            crop_to_frame: s_x / INSTANCE as f64,
            centre,
            angle: t.angle,
        }
    }

    /// Frame position of an offset `(dx, dy)` from the crop centre, in crop pixels times `scale`.
    pub fn to_frame(&self, dx: f64, dy: f64, scale: f64) -> Point {
        let (sa, ca) = self.angle.sin_cos();
        let (u, v) = (dx * scale, dy * scale);
        Point::new(
            self.centre.x + ca * u - sa * v,
            self.centre.y + sa * u + ca * v,
        )
    }
}

/// Context crop side `s_z = √(w_z·h_z)` for a target of size `w × h`.
pub(super) fn context_side(p: &LearnedParams, w: f64, h: f64) -> f64 {
    let c = p.context * (w + h);
    ((w + c) * (h + c)).max(1.0).sqrt()
}

/// S's scales: index `i` searches (or hypothesises) a crop of side `s_x·step^(i − mid)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct ScalePlan {
    pub count: usize,
    pub mid: f64,
    pub step: f64,
    /// Every scale is a search pass of its own.
    pub passes: bool,
}

impl ScalePlan {
    pub fn new(p: &LearnedParams) -> Self {
        let s = &p.scale;
        let count = s.search.count.max(1);
        Self {
            count,
            mid: (count - 1) as f64 / 2.0,
            step: s.search.step,
            passes: count > 1 && s.passes,
        }
    }

    /// The search crops' sides into `sides`: the current size `s_x` first, then S's other scales
    /// when they are passes of their own.
    pub fn sides(&self, s_x: f64, sides: &mut Vec<f64>) {
        sides.clear();
        sides.push(s_x);
        if self.passes {
            sides.extend(self.others().map(|i| s_x * self.factor(i)));
        }
    }

    /// The scales other than the current size, in order.
    pub fn others(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.count).filter(|&i| !self.is_mid(i))
    }

    pub fn factor(&self, i: usize) -> f64 {
        self.step.powf(i as f64 - self.mid)
    }

    pub fn is_mid(&self, i: usize) -> bool {
        (i as f64 - self.mid).abs() < 1e-9
    }
}

/// The bank angles the head runs on this frame (their indices in [`AngleBuffers::idx`]).
pub(super) struct HeadPlan {
    /// R may turn the target (R on, the initial region elongated enough).
    pub turning: bool,
    /// Position of the upright template in the angles in use.
    pub upright: Option<usize>,
}

impl HeadPlan {
    /// Chooses the angles into `a.idx` and lists their head branches in `a.branches`: one
    /// classification branch per angle, with the box branch unless it borrows the upright one's.
    pub fn new(p: &LearnedParams, t: &Target, a: &mut AngleBuffers) -> Self {
        let r = &p.rotation;
        let turning = r.common.enabled && t.elongation >= r.common.min_elongation;
        // The nearest bank angles when the head ranks them, else the upright template alone.
        let n = if turning && r.scoring == AngleScoring::Head {
            r.common.per_frame
        } else {
            1
        };
        let k = n.clamp(1, t.bank.len()).min(a.maps.len());
        nearest_angles_into(&t.bank_angles, 0.0, k, &mut a.nearest, &mut a.idx);
        let upright = a.idx.iter().position(|&i| t.bank_angles[i].abs() < 1e-9);
        a.branches.clear();
        for (i, &bank) in a.idx.iter().enumerate() {
            a.branches.push((bank, Branch::Classes));
            if !r.shared_boxes || upright.is_none_or(|u| u == i) {
                a.branches.push((bank, Branch::Boxes));
            }
        }
        Self { turning, upright }
    }

    /// Resolves each angle's output slots from the finished branch jobs (see
    /// [`AngleBuffers::slots`]); an angle without boxes of its own borrows the upright one's.
    pub fn slots(&self, a: &mut AngleBuffers) -> Result<(), crate::tracking::TrackError> {
        a.slots.clear();
        a.borrowed.clear();
        a.owned = None;
        let mut shared = None;
        for (slot, &(_, branch)) in a.branches.iter().enumerate() {
            match branch {
                Branch::Classes => {
                    a.slots.push((slot, usize::MAX));
                    a.borrowed.push(true);
                }
                Branch::Boxes => {
                    if let (Some(s), Some(b)) = (a.slots.last_mut(), a.borrowed.last_mut()) {
                        s.1 = slot;
                        *b = false;
                        if self.upright == Some(a.slots.len() - 1) {
                            shared = Some(slot);
                        }
                    }
                }
            }
        }
        for (s, &b) in a.slots.iter_mut().zip(&a.borrowed) {
            if b {
                s.1 = shared.ok_or_else(|| {
                    crate::tracking::TrackError::Unavailable("missing box head output".into())
                })?;
            }
        }
        Ok(())
    }
}
