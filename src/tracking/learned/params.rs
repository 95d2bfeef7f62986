//! Parameters and presets of the learned NanoTrack v2 tracker (`nano*`); running them needs the
//! network files (see [`super::resolve_model_dir`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::tracking::consistency::{DisplacementParams, RotationParams, ScaleParams};
use crate::tracking::turn_probe::ProbeParams;

/// Channel order of the network input (frames are RGB, see [`crate::imaging`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChannelOrder {
    Rgb,
    Bgr,
}

/// S of the learned tracker: the shared scale search, as crops of their own or as size
/// hypotheses on one crop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LearnedScaleParams {
    /// Scales searched and their fusion (`count` 1 disables S).
    #[serde(flatten)]
    pub search: ScaleParams,
    /// Every scale is its own search crop with a backbone and a head pass (the paper's S). Off,
    /// the scales are size hypotheses on the middle pass: its head output is rescored with the
    /// scale/aspect penalty of a target `step^k` times the current size, at no network cost.
    pub passes: bool,
}

impl Default for LearnedScaleParams {
    fn default() -> Self {
        Self {
            search: ScaleParams {
                count: 1,
                ..ScaleParams::default()
            },
            passes: true,
        }
    }
}

/// What ranks R's bank angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AngleScoring {
    /// A classification head pass per bank angle (the paper's score maps); the best-ranked
    /// angle's map also places the target.
    Head,
    /// The upright template places the target; the angle is then ranked by the cosine
    /// similarity of each bank template's backbone features with the search features sampled
    /// at the new position (no extra network pass).
    Features,
    /// The upright template places the target; the angle is then read on hand-crafted features
    /// of the frame at a few angles ([`crate::tracking::turn_probe`]); no bank.
    Probe,
}

/// R of the learned tracker: a bank of rotated templates computed at initialisation, or the
/// hand-crafted turn probe ([`AngleScoring::Probe`]).
///
/// The search crop is rotated by the current angle estimate, so one backbone run serves every
/// angle; the bank holds template features at the relative angles `k·step_deg` within
/// `±range_deg`. Each frame either the head runs on the `per_frame` of them nearest 0
/// ([`AngleScoring::Head`]) or their backbone features are compared with the search features at
/// the target ([`AngleScoring::Features`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LearnedRotationParams {
    /// The bank, the angles evaluated per frame, the candidates and the damping.
    #[serde(flatten)]
    pub common: RotationParams,
    /// [`AngleScoring::Head`]: subtracted from the foreground logit margin of every bank angle
    /// other than 0 when the angles are ranked (the head scores rotated templates almost alike).
    pub penalty: f64,
    /// Memory of R's angle evidence, 0..=1: a rotated template's evidence is the moving average
    /// `e ← decay·e + (1 − decay)·d` of its lead `d` over the upright template; 0 decides on the
    /// frame alone.
    pub evidence_decay: f64,
    /// Confidence gate: while the upright template's foreground probability at its peak is below
    /// this, the angle holds and the evidence is not updated (0 = no gate).
    pub min_score: f64,
    /// [`AngleScoring::Head`]: rotated templates run only the head's classification branch and
    /// borrow the upright template's boxes; the winner's own boxes are computed only when a
    /// rotated template wins.
    pub shared_boxes: bool,
    /// How the bank's angles are scored each frame.
    pub scoring: AngleScoring,
    /// [`AngleScoring::Features`]: subtracted from every rotated template's evidence (its cosine
    /// similarity lead over the upright template) when the angles are ranked.
    pub feature_margin: f64,
    /// [`AngleScoring::Features`]: template cells are weighed by a Gaussian centred on the target
    /// with σ this many times its half sides; 0 weighs every cell alike.
    pub feature_focus: f64,
    /// [`AngleScoring::Features`]: `feature_margin` only holds back turns away from the initial
    /// angle; a turn back towards it needs no margin.
    pub free_return: bool,
    /// [`AngleScoring::Probe`]: the angles sampled and the window.
    pub probe: ProbeParams,
    /// Turn-rate consistency: each frame the angle first turns by the target's turn rate, which
    /// takes in this fraction of every correction R then makes (0 = no rate; the angle holds
    /// until R reads a turn).
    pub rate_gain: f64,
    /// [`AngleScoring::Features`]: after a turn that beat `feature_margin`, R reads the angle for
    /// this many frames without the margin, refined between bank angles (0 = always the margin).
    pub hold_frames: usize,
    /// [`AngleScoring::Features`]: a turn away from the initial angle needs the turned template's
    /// similarity to reach this fraction of the upright one's at R's first reading (0 = any).
    pub min_likeness: f64,
}

impl Default for LearnedRotationParams {
    fn default() -> Self {
        Self {
            common: RotationParams {
                enabled: false,
                step_deg: 10.0,
                range_deg: 20.0,
                per_frame: 5,
                candidates: 1,
                sigma: 1.27,
                damping: 0.3,
                min_elongation: 1.0,
            },
            penalty: 0.5,
            evidence_decay: 0.0,
            min_score: 0.0,
            shared_boxes: false,
            scoring: AngleScoring::Head,
            feature_margin: 0.0,
            feature_focus: 0.0,
            free_return: false,
            probe: ProbeParams::default(),
            rate_gain: 0.0,
            hold_frames: 0,
            min_likeness: 0.0,
        }
    }
}

/// When the target counts as lost, and what a whole-frame scan must find to move it (see
/// `tracking::learned::lost`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnedLostParams {
    /// Foreground probability at the estimate below which the target counts as lost (0 = never).
    pub threshold: f64,
    /// Frames lost in a row before the scan runs (a dip of a frame or two is not a loss: a
    /// look-alike elsewhere would win over the target).
    pub patience: usize,
    /// Foreground probability a scan's peak needs to move the target (the head's probabilities
    /// saturate: background reaches 0.99 on cluttered scenes).
    pub detect: f64,
    /// Cosine similarity with the first frame's template that the backbone features at a scan
    /// peak need (cells weighed towards the target): look-alikes score as high as the target in
    /// probability but not in likeness.
    pub likeness: f64,
}

impl Default for LearnedLostParams {
    fn default() -> Self {
        Self {
            threshold: 0.0,
            patience: 3,
            detect: 0.999,
            likeness: 0.5,
        }
    }
}

/// Every parameter of the learned tracker. Defaults are NanoTrack v2's `configv2.yaml`
/// (exemplar 127, instance 255, stride 16 and the 16×16 score map are fixed by the networks)
/// with D, S and R off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnedParams {
    /// Directory with the two ONNX files (or a models root with a `nanotrackv2/` sub-directory).
    /// Unset: the `ROTRACK_MODELS` environment variable. No working-directory default: the VOT
    /// toolkit starts trackers from a temporary directory.
    pub model_dir: Option<PathBuf>,
    /// Context added around the target: `w_z = w + context·(w + h)` (CONTEXT_AMOUNT 0.5).
    pub context: f64,
    /// Weight of the cosine window in the final score, 0..=1 (WINDOW_INFLUENCE 0.490).
    pub window_influence: f64,
    /// Exponent of the cosine window: `hann = (h_i·h_j)^window_power` (1: NanoTrack's outer
    /// product of Hanning windows; 0.5: its square root, as OpenCV's `TrackerNano`).
    pub window_power: f64,
    /// Scale/aspect change penalty coefficient k (PENALTY_K 0.150).
    pub penalty_k: f64,
    /// Size learning rate (LR 0.385), multiplied by penalty·score at the winner.
    pub lr: f64,
    /// Channel order fed to the networks (default BGR, the original tracker's).
    pub channels: ChannelOrder,
    /// Pad the search crop outside the frame with the current frame's per-channel mean (as
    /// OpenCV's `TrackerNano`) instead of the first frame's (NanoTrack); the template always uses
    /// the first frame's.
    pub fill_each_frame: bool,
    /// Template learning rate, 0..=1 (CFNet's online template): after each frame the moving
    /// average `z̄ ← (1 − lr)·z̄ + lr·x_t` takes in `x_t`, the search features sampled on the
    /// template's grid at the new estimate (no network pass), and the head runs with
    /// `anchor·z_0 + (1 − anchor)·z̄`. 0: NanoTrack's fixed template.
    pub template_lr: f64,
    /// Weight of the first frame's template in the head's template, 0..=1 (see `template_lr`).
    pub template_anchor: f64,
    /// D.
    pub displacement: DisplacementParams,
    /// S.
    pub scale: LearnedScaleParams,
    /// R: rotated template bank, rotated output.
    pub rotation: LearnedRotationParams,
    /// The lost state and the whole-frame scan while lost.
    pub lost: LearnedLostParams,
    /// Network states a frame's independent passes are spread over, run in parallel on rayon's
    /// pool when above 1. The estimates are the same for every value.
    pub lanes: usize,
}

impl Default for LearnedParams {
    fn default() -> Self {
        Self {
            model_dir: None,
            context: 0.5,
            window_influence: 0.490,
            window_power: 1.0,
            penalty_k: 0.150,
            lr: 0.385,
            channels: ChannelOrder::Bgr,
            fill_each_frame: false,
            template_lr: 0.0,
            template_anchor: 0.5,
            displacement: DisplacementParams {
                enabled: false,
                ..DisplacementParams::default()
            },
            scale: LearnedScaleParams::default(),
            rotation: LearnedRotationParams::default(),
            lost: LearnedLostParams::default(),
            lanes: 2,
        }
    }
}

/// The learned preset of that name, if it is one. Every preset uses the tracking constants of
/// OpenCV's `TrackerNano` on the same networks (RGB input, square-root window, each frame's mean
/// as padding); `nano` is NanoTrack v2 as published (fixed template), `nano-t` adds the learned
/// template and the lost state (below a foreground probability of 0.97 for more than three frames
/// a whole-frame scan runs), and `nano-d`, `nano-ds`, `nano-r`, `nano-dr`, `nano-dsr` put D, S and
/// R on `nano-t`.
pub fn preset(name: &str) -> Option<LearnedParams> {
    let plain = LearnedParams {
        window_influence: 0.455,
        window_power: 0.5,
        penalty_k: 0.055,
        lr: 0.37,
        channels: ChannelOrder::Rgb,
        fill_each_frame: true,
        ..LearnedParams::default()
    };
    let d = DisplacementParams::default();
    // S as size hypotheses on the one search pass.
    let s = LearnedScaleParams {
        search: ScaleParams {
            count: 3,
            ..plain.scale.search
        },
        passes: false,
    };
    // R scored on the features, gated by confidence and likeness, free for a while after a
    // clear turn.
    let r = LearnedRotationParams {
        common: RotationParams {
            enabled: true,
            sigma: 0.0,
            min_elongation: 1.25,
            ..plain.rotation.common
        },
        min_score: 0.9,
        // Used when `scoring` is switched to the head.
        shared_boxes: true,
        scoring: AngleScoring::Features,
        feature_margin: 0.06,
        feature_focus: 1.0,
        free_return: true,
        rate_gain: 0.05,
        hold_frames: 10,
        min_likeness: 0.5,
        ..plain.rotation
    };
    let learned = LearnedParams {
        template_lr: 0.005,
        template_anchor: 0.5,
        lost: LearnedLostParams {
            threshold: 0.97,
            ..plain.lost
        },
        ..plain.clone()
    };
    let (dp, sp, rp) = match name {
        "nano" => return Some(plain),
        "nano-t" => (false, false, false),
        "nano-d" => (true, false, false),
        "nano-ds" => (true, true, false),
        "nano-r" => (false, false, true),
        "nano-dr" => (true, false, true),
        "nano-dsr" => (true, true, true),
        _ => return None,
    };
    Some(LearnedParams {
        displacement: if dp { d } else { learned.displacement },
        scale: if sp { s } else { learned.scale },
        rotation: if rp { r } else { learned.rotation },
        ..learned
    })
}
