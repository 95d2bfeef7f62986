//! R's angle reading on hand-crafted features: the target's window is sampled at a few angles
//! about the current one, and the angle whose FHOG features are most like the first frame's
//! (cosine similarity, cells weighed towards the target) is the reading, refined between angles.

use ndarray::Array3;
use serde::{Deserialize, Serialize};

use super::ncc::weighted_cosine;
use super::params::WindowParams;
use super::sampling::Sampler;
use crate::features::{FeatureConfig, HandCrafted};
use crate::fourier::vertex_offset;
use crate::geometry::{Point, wrap_angle};
use crate::imaging::Planar;

/// The angles a [`TurnProbe`] samples and its window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ProbeParams {
    /// Angles on each side of the current one (at most 36).
    pub reach: usize,
    /// Spacing of the angles, degrees.
    pub step_deg: f64,
    /// Window size over target size (see [`WindowParams::padding`]).
    pub padding: f64,
}

impl Default for ProbeParams {
    fn default() -> Self {
        Self {
            reach: 2,
            step_deg: 5.0,
            padding: 1.5,
        }
    }
}

/// The first frame's window features and the buffers of a reading.
pub struct TurnProbe {
    params: ProbeParams,
    sampler: Option<Sampler>,
    /// First-frame features, the cell weights, and the first frame's target side `√(w·h)`.
    first: Array3<f32>,
    weights: Vec<f32>,
    side: f64,
    similarity: Vec<f64>,
}

impl TurnProbe {
    /// A probe with `params` (reach capped at 36 angles a side); it reads nothing until it has
    /// learned a target.
    pub fn new(params: ProbeParams) -> Self {
        let params = ProbeParams {
            reach: params.reach.min(36),
            ..params
        };
        Self {
            similarity: Vec::with_capacity(2 * params.reach + 1),
            params,
            sampler: None,
            first: Array3::zeros((0, 0, 0)),
            weights: Vec::new(),
            side: 0.0,
        }
    }

    /// Learns the `w × h` target at `centre` and `angle` in `frame` (allocates its sampler);
    /// a degenerate size leaves nothing learned.
    pub fn learn(&mut self, frame: &Planar, centre: Point, w: f64, h: f64, angle: f64) {
        self.sampler = None;
        let finite = [centre.x, centre.y, w, h, angle]
            .iter()
            .all(|v| v.is_finite());
        if !(finite && w > 0.0 && h > 0.0) {
            return;
        }
        let cfg = FeatureConfig {
            fhog: true,
            grey: false,
            colour: false,
            cell: 4,
        };
        let Ok(extractor) = HandCrafted::new(&cfg) else {
            return;
        };
        let window = WindowParams {
            padding: self.params.padding,
            cells: 16,
            max_cells: 32,
        };
        let mut sampler = Sampler::new(Box::new(extractor), w, h, &window);
        self.first = sampler.features(frame, centre, angle, 1.0).clone();
        self.weights = target_weights(&sampler, w, h);
        self.side = (w * h).sqrt();
        self.sampler = Some(sampler);
    }

    /// The target's turn from `angle` at `centre` (size `w × h`): the most similar angle,
    /// refined between its neighbours; `None` when that is the current angle or nothing was
    /// learned.
    pub fn read(
        &mut self,
        frame: &Planar,
        centre: Point,
        w: f64,
        h: f64,
        angle: f64,
    ) -> Option<f64> {
        let sampler = self.sampler.as_mut()?;
        let p = self.params;
        let scale = (w * h).sqrt() / self.side;
        if !(scale > 0.0 && scale.is_finite()) {
            return None;
        }
        let step = p.step_deg.to_radians();
        let reach = p.reach as i64;
        self.similarity.clear();
        for k in -reach..=reach {
            let f = sampler.features(frame, centre, angle + k as f64 * step, scale);
            self.similarity
                .push(weighted_cosine(f, &self.first, &self.weights));
        }
        let mid = p.reach;
        let best = self
            .similarity
            .iter()
            .enumerate()
            .fold(mid, |b, (i, &v)| if v > self.similarity[b] { i } else { b });
        if best == mid {
            return None;
        }
        let v = &self.similarity;
        // The ends keep their angle.
        let offset = if best == 0 || best + 1 == v.len() {
            0.0
        } else {
            vertex_offset(v[best - 1], v[best], v[best + 1])
        };
        Some(wrap_angle((best as f64 - mid as f64 + offset) * step))
    }
}

/// Cell weights: a Gaussian on the target's half sides about the window's centre.
fn target_weights(s: &Sampler, w: f64, h: f64) -> Vec<f32> {
    let cell = s.cell_pixels();
    let (sx, sy) = ((w / 2.0 / cell).max(0.5), (h / 2.0 / cell).max(0.5));
    let (cx, cy) = ((s.gw as f64 - 1.0) / 2.0, (s.gh as f64 - 1.0) / 2.0);
    let mut weights = Vec::with_capacity(s.gh * s.gw);
    for i in 0..s.gh {
        for j in 0..s.gw {
            let (dx, dy) = ((j as f64 - cx) / sx, (i as f64 - cy) / sy);
            weights.push((-0.5 * (dx * dx + dy * dy)).exp() as f32);
        }
    }
    weights
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame with a bar and a dot about `(80, 80)`, turned by `turn`.
    fn scene(turn: f64) -> Planar {
        Planar::from_shape_fn((3, 160, 160), |(_, i, j)| {
            let (dx, dy) = (j as f64 - 80.0, i as f64 - 80.0);
            let (s, c) = (-turn).sin_cos();
            let (u, v) = (c * dx - s * dy, s * dx + c * dy);
            let bar = (-(v / 5.0).powi(2)).exp() * f64::from(u8::from(u.abs() < 24.0));
            let dot = (-((u - 10.0).powi(2) + (v - 9.0).powi(2)) / 12.0).exp();
            (40.0 + 150.0 * bar + 100.0 * dot) as f32
        })
    }

    #[test]
    fn reads_the_turn_of_a_turned_target_and_none_without_one() {
        let centre = Point::new(80.0, 80.0);
        let mut probe = TurnProbe::new(ProbeParams::default());
        probe.learn(&scene(0.0), centre, 48.0, 16.0, 0.0);
        let still = |t: Option<f64>| t.is_none_or(|t| t.to_degrees().abs() < 1.0);
        let none = probe.read(&scene(0.0), centre, 48.0, 16.0, 0.0);
        assert!(still(none), "{none:?}");
        for deg in [-8.0f64, 4.0, 9.0] {
            let turn = probe.read(&scene(deg.to_radians()), centre, 48.0, 16.0, 0.0);
            let turn = turn.map(f64::to_degrees).unwrap_or(0.0);
            assert!(
                turn * deg > 0.0 && (turn - deg).abs() < 4.0,
                "{deg}: {turn}"
            );
        }
        // Sampled along the target's angle, nothing is left to turn.
        let at = 9f64.to_radians();
        let none = probe.read(&scene(at), centre, 48.0, 16.0, at);
        assert!(still(none), "{none:?}");
    }

    #[test]
    fn reads_nothing_before_learning_or_for_a_degenerate_size() {
        let centre = Point::new(80.0, 80.0);
        let mut probe = TurnProbe::new(ProbeParams::default());
        assert_eq!(probe.read(&scene(0.1), centre, 48.0, 16.0, 0.0), None);
        probe.learn(&scene(0.0), centre, 48.0, 16.0, 0.0);
        assert_eq!(probe.read(&scene(0.1), centre, f64::NAN, 16.0, 0.0), None);
        assert_eq!(probe.read(&scene(0.1), centre, 0.0, 16.0, 0.0), None);
        probe.learn(&scene(0.0), centre, f64::NAN, 16.0, 0.0);
        assert_eq!(probe.read(&scene(0.1), centre, 48.0, 16.0, 0.0), None);
    }
}
