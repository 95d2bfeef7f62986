//! Parameters and presets of the learned NanoTrack v2 tracker (`src/backbone`); running them
//! needs the network files (see [`crate::backbone::nano::resolve_model_dir`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::consistency::DisplacementParams;

/// Channel order of the network input (frames are RGB, see [`crate::imaging`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChannelOrder {
    Rgb,
    Bgr,
}

/// S: search at several scales and fuse their score maps with Gaussian weights (§III-D).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScaleParams {
    /// Number of search scales (1 disables S; odd counts are centred on the current size).
    pub count: usize,
    /// Ratio between neighbouring search scales (authors' code: 1.0375).
    pub step: f64,
    /// Peak multiplier for every scale other than the middle one (authors' code: 0.9745).
    pub penalty: f64,
    /// Gaussian σ of the fusion, in scale-index units (authors' code: 0.4).
    pub sigma: f64,
    /// Whether every scale is its own search crop with a backbone and a head pass (the paper's S).
    /// Off, the scales are size hypotheses on the middle pass: its head output is rescored with
    /// the scale/aspect penalty of a target `step^k` times the current size, at no network cost.
    pub passes: bool,
}

impl Default for ScaleParams {
    fn default() -> Self {
        Self {
            count: 1,
            step: 1.0375,
            penalty: 0.9745,
            sigma: 0.4,
            passes: true,
        }
    }
}

/// R: a bank of rotated templates computed at initialisation (§III-E, SiamFC variant).
///
/// The search crop is rotated by the current angle estimate, so one backbone run serves every
/// angle; the bank holds template features at the *relative* angles `k·step_deg`,
/// `k = −half_bank..=half_bank`. Each frame either the head runs on the `per_frame` of them nearest
/// 0 ([`AngleScoring::Head`]) or their backbone features are compared with the search features
/// at the target ([`AngleScoring::Features`], the presets).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RotationParams {
    /// Whether R is on.
    pub enabled: bool,
    /// Angle between neighbouring templates of the bank, degrees (authors' code: 10).
    pub step_deg: f64,
    /// Templates on each side of the unrotated one.
    pub half_bank: usize,
    /// Bank angles evaluated per frame (paper: 5).
    pub per_frame: usize,
    /// Candidates: Gaussian-averaged maps centred on this many best angle maps (paper: 3). With the
    /// learned head, 1 (the best-ranked angle, no displacement test) measured better: the nearest
    /// candidate wins the `score / displacement` test whatever its angle, and the angle drifts.
    pub candidates: usize,
    /// Gaussian σ of the angle fusion, in bank-index units (authors' code: 1.27; 0 uses the winning
    /// angle's map alone). `nano-r` with `min_score` 0.9 (20 dev sequences, `tests/backbone_devset.rs`,
    /// mean IoU / zero-overlap frames / polygon-annotated 7): 1.27 0.684 / 111 / 0.714, 0 0.686 /
    /// 141 / 0.715. Through the harness (20 dev sequences, `--mode both`, AUC / mean IoU /
    /// failures / rotated 7) `nano-dsr` scored 0.645 / 0.653 / 3 / 0.696 with 1.27 and 0.672 /
    /// 0.681 / 2 / 0.705 with 0, so the presets use 0.
    pub sigma: f64,
    /// Weight of the winning angle in the damped angle update (authors' code: 0.3).
    pub angle_lr: f64,
    /// Subtracted from the foreground logit margin of every bank angle other than 0 when the angles
    /// are ranked. The learned head scores rotated templates almost alike, so without it noise
    /// picks the angle each frame and the estimate random-walks on upright objects. R is what costs
    /// `nano-dsr` accuracy on upright targets (dev set, `tests/backbone_devset.rs`, mean IoU on the
    /// 13 sequences with axis-aligned ground truth: `nano` 0.684, `nano-d` 0.678, `nano-ds` 0.679,
    /// `nano-r` 0.650). `nano-dsr` on the 20 sequences with 0.5 / 1.5 / 2.0: mean IoU 0.675 /
    /// 0.665 / 0.681, zero-overlap frames 151 / 140 / 105, polygon-annotated 7: 0.697 / 0.691 /
    /// 0.722 (`nano-r`: 0.668 → 0.685 from 0.5 to 2.0; 1.0 lost Dog1). But 2.0 no longer
    /// follows a target that keeps turning (synthetic rotating sequence, 2°/frame: `nano-dsr`
    /// angle error 32.4° against 6.7°, mean IoU 0.713 against 0.867), so the default stays 0.5.
    /// (These numbers predate the presets' OpenCV constants, see [`preset`].)
    pub penalty: f64,
    /// Memory of R's angle evidence: a rotated template's evidence is the exponential moving
    /// average `e ← decay·e + (1 − decay)·d` of `d`, its margin over the upright template's (both
    /// at their windowed peaks), and the angles rank by `e − penalty` (the upright one by 0). So a
    /// one-frame spike must be `penalty / (1 − decay)` high to turn the crop, a persistent lead
    /// only `penalty`. 0 decides on the frame alone (the margins as they are). Measured, and the
    /// presets keep 0: `nano-r` on the 20 dev sequences (mean IoU / zero-overlap frames /
    /// polygon-annotated 7) with 0 and penalty 0.5 0.682 / 149 / 0.712, with 0.7 and penalty 0.7
    /// 0.675 / 158 / 0.695 (0.678 / 191 / 0.713 with `sigma` 0); on the synthetic rotating sequence
    /// `nano-dsr` 0.778 / 12.9° against 0.804 / 10.5°. An earlier form (a decaying sum, 0.8, that
    /// restarted from 0 after each turn, threshold 2.0) scored 0.698 / 147 / 0.737 on the dev set
    /// but lost the synthetic rotating target (mean IoU 0.650, angle error 43.9°): waiting for
    /// evidence after every 3° turn cannot keep up with 2°/frame.
    pub evidence_decay: f64,
    /// Confidence gate: on frames where the upright template's foreground probability at its
    /// windowed peak is below this, the angle holds (the upright template wins) and the evidence
    /// is not updated. 0 turns the gate off. The R presets use 0.9: `nano-r` on the 20 dev
    /// sequences 0.684 / 111 / 0.714 against 0.682 / 149 / 0.712 without it (mean IoU /
    /// zero-overlap frames / polygon-annotated 7; the ungated run padded with the first frame's
    /// mean, which moved `nano` by less than 0.001); the synthetic rotating sequence is unchanged
    /// (`nano-dsr` 0.804, 10.5° with `sigma` 1.27; 0.793, 11.4° with 0).
    pub min_score: f64,
    /// [`AngleScoring::Head`]: rotated templates run only the head's classification branch and are scored with the
    /// upright template's boxes (for the scale/aspect penalty); the winner's own boxes are
    /// computed only when a rotated template wins. The two branches share no computation, so
    /// this halves a rotated template's head pass.
    pub shared_boxes: bool,
    /// How the bank's angles are scored each frame. The R presets use
    /// [`AngleScoring::Features`]: `rotrack bench` on the 7 polygon-annotated sequences (`--mode
    /// ope`, mean IoU) `nano-dsr` 0.707 with the head's maps, 0.715 with the features, and on the
    /// 20 dev sequences (`--mode both`, AUC / mean IoU / failures) 0.673 / 0.682 / 3 (harness) →
    /// 0.687 / 0.697 / 2 with margin 0.02, focus 1, elongation 1.25; a frame costs one head pass
    /// instead of six. Synthetic rotating sequence (`tests/backbone_synth.rs`): mean IoU 0.810 →
    /// 0.852, angle error 9.5° → 6.3°.
    pub scoring: AngleScoring,
    /// [`AngleScoring::Features`]: subtracted from every rotated template's evidence (cosine
    /// similarity lead over the upright template, see `evidence_decay`) when the angles are
    /// ranked. Polygon-annotated 7, mean IoU (no focus, no elongation gate): 0 0.715, 0.01 0.723,
    /// 0.03 0.723. On 8 dev sequences (Couple, Dog1, DragonBaby, bag, book, car_vot2014,
    /// dtb70_Surfing06, traffic; focus 1, elongation 1.25, `--mode ope` mean IoU): 0.04 0.762,
    /// with `free_return` 0.776, 0.06 with it 0.785 (`nano`: 0.785), which the presets use: the
    /// upright-annotated targets (Dog1 0.795 at 0.02, 0.833 at 0.06 with `free_return`; `nano`
    /// 0.831) pay for every turn the features suggest.
    pub feature_margin: f64,
    /// [`AngleScoring::Features`]: the similarity weighs template cells by a Gaussian centred on
    /// the target with σ this many times its half sides (the context around the target turns
    /// with the crop but not in the scene); 0 weighs every cell alike. Polygon-annotated 7 (margin
    /// 0.01, elongation 1.25): 0 0.736, 1 0.745, 2 0.739; the presets use 1.
    pub feature_focus: f64,
    /// [`AngleScoring::Features`]: `feature_margin` only holds back turns away from the initial
    /// angle; a turn back towards it needs no margin.
    pub free_return: bool,
    /// R holds the angle (and runs no rotated template) while the target's longer side is less
    /// than this many times its shorter one: a near-square box looks the same a quarter turn on,
    /// and a round target's angle is undefined, so turning them only follows texture (the ball of
    /// ball_vot2014, whose ground truth stays upright, spun the estimate to 20–30°). 1 = always.
    /// Polygon-annotated 7, margin 0.01: 1 0.723, 1.25 0.736 (with the head's maps 0.707 → 0.716).
    pub min_elongation: f64,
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
}

impl Default for RotationParams {
    fn default() -> Self {
        Self {
            enabled: false,
            step_deg: 10.0,
            half_bank: 2,
            per_frame: 5,
            candidates: 1,
            sigma: 1.27,
            angle_lr: 0.3,
            penalty: 0.5,
            evidence_decay: 0.0,
            min_score: 0.0,
            shared_boxes: false,
            scoring: AngleScoring::Head,
            feature_margin: 0.0,
            feature_focus: 0.0,
            free_return: false,
            min_elongation: 1.0,
        }
    }
}

/// Parameters of [`crate::backbone::nano::NanoTracker`]. Defaults are NanoTrack v2's `configv2.yaml` (exemplar 127,
/// instance 255, stride 16 and the 16×16 score map are fixed by the networks: see
/// [`crate::backbone::network`]) with D, S and R off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NanoParams {
    /// Directory with the two ONNX files (or a models root with a `nanotrackv2/` sub-directory).
    /// Unset: the `ROTRACK_MODELS` environment variable. No working-directory default: the VOT
    /// toolkit starts trackers from a temporary directory.
    pub model_dir: Option<PathBuf>,
    /// Context added around the target: `w_z = w + context·(w + h)` (CONTEXT_AMOUNT 0.5).
    pub context: f64,
    /// Weight of the cosine window in the final score (WINDOW_INFLUENCE 0.490; the presets use
    /// OpenCV's 0.455, see [`preset`]).
    pub window_influence: f64,
    /// Exponent of the cosine window: `hann = (h_i·h_j)^window_power` (1: NanoTrack's outer
    /// product of Hanning windows; 0.5: its square root, as OpenCV's `TrackerNano`, a flatter
    /// centre prior). The presets use 0.5: `nano` on the 20 dev sequences (with OpenCV's window
    /// influence, k and lr, RGB) mean IoU 0.708 → 0.710, zero-overlap frames 161 → 152.
    pub window_power: f64,
    /// Scale/aspect change penalty coefficient k (PENALTY_K 0.150; the presets: OpenCV's 0.055).
    pub penalty_k: f64,
    /// Size learning rate (LR 0.385; the presets: OpenCV's 0.37), multiplied by penalty·score at
    /// the winner.
    pub lr: f64,
    /// Channel order fed to the networks (default BGR, the original tracker's). On 5 dev sequences
    /// (820 frames) BGR measured better (mean IoU 0.600 vs 0.589), on all 20 RGB did (0.702 vs
    /// 0.698, 175 vs 199 zero-overlap frames), so the presets feed RGB (see [`preset`]).
    pub channels: ChannelOrder,
    /// Pad the search crop outside the frame with the current frame's per-channel mean (as
    /// OpenCV's `TrackerNano`) instead of the first frame's (NanoTrack); the template always uses
    /// the first frame's. The presets turn it on: `nano` on the 20 dev sequences mean IoU 0.710 →
    /// 0.710, zero-overlap frames 152 → 150, polygon-annotated 7 0.745 → 0.747.
    pub fill_each_frame: bool,
    /// Template learning rate (CFNet's online template, §III-B's second base): after each frame
    /// the moving average `z̄ ← (1 − lr)·z̄ + lr·x_t` takes in `x_t`, the search features sampled
    /// on the template's grid at the new estimate (no network pass), and the head runs with
    /// `anchor·z_0 + (1 − anchor)·z̄` (`z_0` the first frame's template). 0: NanoTrack's fixed
    /// template. Measured in [`preset`].
    pub template_lr: f64,
    /// Weight of the first frame's template in the head's template (see `template_lr`).
    pub template_anchor: f64,
    /// D: displacement consistency weights; `None` disables D.
    pub displacement: Option<DisplacementParams>,
    /// S: multi-scale search with Gaussian map fusion.
    pub scales: ScaleParams,
    /// R: rotated template bank, rotated output.
    pub rotation: RotationParams,
    /// Network lanes: a frame's independent passes (S's backbone passes, R's head passes, S's head
    /// passes) are spread over this many reusable network states, run in parallel on rayon's pool
    /// when above 1. The estimates are the same for every value (1 = all passes in turn).
    pub lanes: usize,
}

impl Default for NanoParams {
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
            displacement: None,
            scales: ScaleParams::default(),
            rotation: RotationParams::default(),
            lanes: 2,
        }
    }
}

/// The named parameter sets: `nano` (plain NanoTrack v2, fixed template), `nano-t` (with the
/// learned template, [`NanoParams::template_lr`]) and, on `nano-t`, the consistencies: `nano-d`,
/// `nano-ds`, `nano-r`, `nano-dr`, `nano-dsr`.
///
/// Measured with `rotrack bench DATA --mode both` on the 20 dev sequences (AUC / failures; OpenCV
/// NanoTrack v2 through the side-by-side harness: 0.702 / 3). Fixed template: `nano` 0.699 / 4,
/// `nano-dsr` 0.698 / 3. Learned template (2026-12-20, rate 0.005, anchor 0.5): `nano-t` 0.711 /
/// 3, `nano-d` 0.712 / 2, `nano-ds` 0.712 / 2, `nano-r` 0.708 / 5, `nano-dsr` 0.709 / 2. For
/// `nano-dsr`, rate / anchor 0.003 / 0.5: 0.708 / 2, 0.01 / 0.5: 0.706 / 2, 0.01 / 0.6: 0.708 /
/// 2, 0.005 / 0.6: 0.707 / 3, 0.01 / 0.3: 0.691 / 3, 0.02 / 0.5: 0.703 / 3, and with no anchor
/// 0.01: 0.694 / 2 (FaceOcc1's occluder creeps into the template). Templates cropped at the
/// estimate and run through the backbone instead of sampled from the search features (0.02 / 0.5:
/// 0.705 / 1; one more backbone pass, 22 % more time a frame on one thread) measured no better in
/// AUC, so the features are reused.
///
/// The earlier history (fixed template): with `configv2.yaml`'s constants `nano` 0.688 / 3 and
/// `nano-dsr` 0.666 / 4; with the constants below `nano-dsr` 0.672 / 2 when R ranked angles by
/// head passes and 0.698 / 3 with R scored on the backbone features ([`AngleScoring::Features`]).
pub fn preset(name: &str) -> Option<NanoParams> {
    // The tracking constants OpenCV's `TrackerNano` uses on the same networks, which measured
    // better than `configv2.yaml`'s (`tests/backbone_devset.rs`, 20 dev sequences, mean IoU /
    // zero-overlap frames / polygon-annotated 7): configv2 BGR 0.698 / 199 / 0.725; RGB 0.702 /
    // 175 / 0.722; window 0.455, k 0.055, lr 0.37 with BGR 0.703 / 208 / 0.728, with RGB 0.708 /
    // 161 / 0.739; plus the square-root window 0.710 / 152 / 0.745; plus padding with each
    // frame's mean 0.710 / 150 / 0.747.
    let plain = NanoParams {
        window_influence: 0.455,
        window_power: 0.5,
        penalty_k: 0.055,
        lr: 0.37,
        channels: ChannelOrder::Rgb,
        fill_each_frame: true,
        ..NanoParams::default()
    };
    let d = Some(DisplacementParams::default());
    // S as size hypotheses on the one search pass (`scales.passes` off). `rotrack bench`, 20 dev
    // sequences, `--mode both` (AUC / failures / FPS) and the 7 polygon-annotated (mean IoU), with
    // passes / without: `nano-dsr` 0.667 / 4 / 35 / 0.698 → 0.670 / 2 / 65 / 0.703; `nano-ds`
    // 0.699 / 2 / 46 → 0.699 / 3 / 124.
    let s = ScaleParams {
        count: 3,
        passes: false,
        ..ScaleParams::default()
    };
    // R gated by confidence (measurements under `RotationParams::min_score`).
    let r = RotationParams {
        enabled: true,
        min_score: 0.9,
        sigma: 0.0,
        // Used when `scoring` is switched to the head (as measured before the feature scoring).
        shared_boxes: true,
        scoring: AngleScoring::Features,
        feature_margin: 0.06,
        feature_focus: 1.0,
        free_return: true,
        min_elongation: 1.25,
        ..RotationParams::default()
    };
    let learned = NanoParams {
        template_lr: 0.005,
        template_anchor: 0.5,
        ..plain.clone()
    };
    Some(match name {
        "nano" => plain,
        "nano-t" => learned,
        "nano-d" => NanoParams {
            displacement: d,
            ..learned
        },
        "nano-ds" => NanoParams {
            displacement: d,
            scales: s,
            ..learned
        },
        "nano-r" => NanoParams {
            rotation: r,
            ..learned
        },
        "nano-dr" => NanoParams {
            displacement: d,
            rotation: r,
            ..learned
        },
        "nano-dsr" => NanoParams {
            displacement: d,
            scales: s,
            rotation: r,
            ..learned
        },
        _ => return None,
    })
}
