//! The learned tracker's state of one target: position, size, angle, the template bank and the
//! learned template.

use ndarray::Array3;

#[cfg(doc)]
use super::params::{LearnedParams, LearnedRotationParams};
use super::rotation::TurnGate;
use crate::geometry::{Point, wrap_angle};
use crate::tracking::consistency::Displacement;

/// The tracker state after initialisation.
pub(super) struct Target {
    pub centre: Point,
    /// Size along the target's own axes (frame pixels).
    pub w: f64,
    pub h: f64,
    /// Current angle (radians; stays 0 without R).
    pub angle: f64,
    /// R's turn rate, radians a frame ([`LearnedRotationParams::rate_gain`]).
    pub turn_rate: f64,
    /// The feature-scored R's gates.
    pub gate: TurnGate,
    /// The angle at initialisation (radians).
    pub initial_angle: f64,
    /// The initial region's longer side over its shorter one (the object's own elongation, which
    /// the estimated box loses when the angle lags).
    pub elongation: f64,
    /// Template features per bank angle (one entry without R).
    pub bank: Vec<Array3<f32>>,
    /// The upright template the head runs with: the bank's upright entry, or with
    /// [`LearnedParams::template_lr`] its blend with `z_average`.
    pub z: Array3<f32>,
    /// Moving average of the search features at the estimates, on the template's grid.
    pub z_average: Array3<f32>,
    /// Relative angle of each bank entry (radians).
    pub bank_angles: Vec<f64>,
    /// R's accumulated margin of each bank entry over the upright one (see
    /// [`LearnedRotationParams::evidence_decay`]).
    pub angle_evidence: Vec<f64>,
    /// Per-channel mean of the first frame (crop padding).
    pub fill: [f32; 3],
    pub displacement: Option<Displacement>,
    /// Frames lost in a row (0 while tracking; see [`super::lost`]).
    pub lost_frames: usize,
}

impl Target {
    /// R's prediction: the angle turns by the turn rate.
    pub fn turn_ahead(&mut self) {
        self.angle = wrap_angle(self.angle + self.turn_rate);
    }

    /// R's correction of the predicted angle; the turn rate takes in `gain` of it.
    pub fn correct_turn(&mut self, correction: f64, gain: f64) {
        self.angle = wrap_angle(self.angle + correction);
        self.turn_rate += gain * correction;
    }

    /// The bank's upright entry (the first one when none is upright).
    pub fn upright(&self) -> usize {
        self.bank_angles
            .iter()
            .position(|a| a.abs() < 1e-9)
            .unwrap_or(0)
    }

    /// The template the head runs with for bank entry `a` (the upright one is [`Target::z`]).
    pub fn template(&self, a: usize) -> &Array3<f32> {
        if self.bank_angles[a].abs() < 1e-9 {
            &self.z
        } else {
            &self.bank[a]
        }
    }

    /// Moves `z_average` towards this frame's features at the target, `window` (rate `lr`), and
    /// makes the head's template `anchor·z_0 + (1 − anchor)·z_average` (see
    /// [`LearnedParams::template_lr`]).
    pub fn learn_template(&mut self, window: &Array3<f32>, lr: f64, anchor: f64) {
        if window.dim() != self.z.dim() || window.iter().any(|v| !v.is_finite()) {
            return;
        }
        let (lr, anchor) = (lr.clamp(0.0, 1.0) as f32, anchor.clamp(0.0, 1.0) as f32);
        self.z_average
            .zip_mut_with(window, |m, &w| *m = (1.0 - lr) * *m + lr * w);
        let z0 = &self.bank[self.upright()];
        ndarray::Zip::from(&mut self.z)
            .and(z0)
            .and(&self.z_average)
            .for_each(|z, &z0, &m| *z = anchor * z0 + (1.0 - anchor) * m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backbone::network::TEMPLATE_CELLS;

    /// A target whose bank holds `z0` upright and `rotated` at +10°.
    fn bank_target(z0: Array3<f32>, rotated: Array3<f32>) -> Target {
        Target {
            z: z0.clone(),
            z_average: z0.clone(),
            centre: Point::new(0.0, 0.0),
            w: 10.0,
            h: 10.0,
            angle: 0.0,
            turn_rate: 0.0,
            gate: TurnGate::default(),
            elongation: 1.0,
            initial_angle: 0.0,
            bank: vec![z0, rotated],
            bank_angles: vec![0.0, 10f64.to_radians()],
            angle_evidence: vec![0.0; 2],
            fill: [0.0; 3],
            displacement: None,
            lost_frames: 0,
        }
    }

    #[test]
    fn the_turn_rate_takes_up_a_steady_turn() {
        let dim = (2, TEMPLATE_CELLS, TEMPLATE_CELLS);
        // The target turns 1° a frame; each frame R corrects 0.3 of what is left.
        let lag_after = |gain: f64| {
            let mut t = bank_target(Array3::zeros(dim), Array3::zeros(dim));
            let rate = 1f64.to_radians();
            for frame in 1..=300 {
                t.turn_ahead();
                let left = wrap_angle(frame as f64 * rate - t.angle);
                t.correct_turn(0.3 * left, gain);
            }
            wrap_angle(300.0 * rate - t.angle).to_degrees()
        };
        // Without a rate the angle trails by (1 − 0.3) / 0.3 of a frame's turn.
        assert!(
            (lag_after(0.0) - 7.0 / 3.0).abs() < 1e-6,
            "{}",
            lag_after(0.0)
        );
        assert!(lag_after(0.05).abs() < 0.1, "{}", lag_after(0.05));
        // Between readings the angle keeps turning at the rate.
        let mut t = bank_target(Array3::zeros(dim), Array3::zeros(dim));
        t.correct_turn(0.1, 0.5);
        t.turn_ahead();
        assert!((t.angle - 0.15).abs() < 1e-12 && (t.turn_rate - 0.05).abs() < 1e-12);
    }

    #[test]
    fn learned_template_blends_the_first_template_with_the_moving_average() {
        let dim = (2, TEMPLATE_CELLS, TEMPLATE_CELLS);
        let mut t = bank_target(Array3::from_elem(dim, 1.0), Array3::from_elem(dim, 7.0));
        let seen = Array3::from_elem(dim, 3.0);
        // Rate 0.5: the average moves 1 -> 2 -> 2.5; anchor 0.25 keeps a quarter of z_0 = 1.
        t.learn_template(&seen, 0.5, 0.25);
        assert!(t.z.iter().all(|&v| (v - (0.25 + 0.75 * 2.0)).abs() < 1e-6));
        t.learn_template(&seen, 0.5, 0.25);
        assert!(t.z.iter().all(|&v| (v - (0.25 + 0.75 * 2.5)).abs() < 1e-6));
        // The head runs with the learned template upright, the bank's own entry otherwise.
        assert_eq!(t.template(0), &t.z);
        assert!(t.template(1).iter().all(|&v| v == 7.0));
        assert!(t.bank[0].iter().all(|&v| v == 1.0), "z_0 itself stays");
        // A window with a non-finite value or of the wrong shape is ignored.
        let before = t.z.clone();
        let mut bad = seen.clone();
        bad[[1, 2, 3]] = f32::NAN;
        t.learn_template(&bad, 0.5, 0.25);
        t.learn_template(&Array3::from_elem((2, 3, 3), 3.0), 0.5, 0.25);
        assert_eq!(t.z, before);
    }
}
