//! Every per-frame buffer of the learned tracker, sized from its parameters when it is built, so
//! that an update allocates nothing.

use ndarray::{Array2, Array3};

use super::lost::ScanBuffers;
use super::params::{AngleScoring, LearnedParams};
use super::passes::Branch;
use super::scoring::Scored;
use crate::backbone::network::{BOXES, CHANNELS, CLASSES, HeadOutput, SCORE_CELLS, TEMPLATE_CELLS};
use crate::tracking::consistency::AngleCandidates;
use crate::tracking::turn_probe::TurnProbe;

/// R's per-angle buffers: the head's maps of each angle in use and the candidate step.
pub(super) struct AngleBuffers {
    /// Bank entries the head runs on this frame, nearest the current angle first in angle order,
    /// and the scratch that orders them.
    pub idx: Vec<usize>,
    pub nearest: Vec<(usize, f64)>,
    /// Head branch jobs (bank entry, branch) and their outputs, in job order.
    pub branches: Vec<(usize, Branch)>,
    pub outputs: Vec<Array3<f32>>,
    /// Per angle: the output slots of its class logits and of the boxes it is decoded with
    /// (the upright template's when it borrowed them), and whether it borrowed.
    pub slots: Vec<(usize, usize)>,
    pub borrowed: Vec<bool>,
    /// The winner's own boxes when it had borrowed the upright template's, and which angle that
    /// was this frame.
    pub own_boxes: Array3<f32>,
    pub owned: Option<usize>,
    /// Decoded maps per angle.
    pub maps: Vec<Scored>,
    /// The candidates' fused maps, in candidate order.
    pub fused: Vec<Array2<f32>>,
    pub candidates: AngleCandidates,
    /// Per angle: windowed peak, logit margin there, candidate score and updated evidence.
    pub peaks: Vec<(usize, usize)>,
    pub margins: Vec<f64>,
    pub scores: Vec<f64>,
    pub evidence: Vec<f64>,
    pub weights: Vec<f64>,
}

impl AngleBuffers {
    /// Angle `i`'s head output: class logits and the boxes it is decoded with.
    pub fn head(&self, i: usize) -> (&Array3<f32>, &Array3<f32>) {
        let (cls, loc) = self.slots[i];
        let loc = if self.owned == Some(i) {
            &self.own_boxes
        } else {
            &self.outputs[loc]
        };
        (&self.outputs[cls], loc)
    }
}

/// S's buffers: the other scales' head outputs and maps, and the fused map.
pub(super) struct ScaleBuffers {
    pub outputs: Vec<HeadOutput>,
    pub maps: Vec<Scored>,
    pub peaks: Vec<f64>,
    pub weights: Vec<f64>,
    /// The final map: S's fusion (or R's winner alone without S).
    pub fused: Array2<f32>,
}

/// The buffers of one update.
pub(super) struct Buffers {
    /// Search crop sides and their backbone features: the current size first, then S's other
    /// scales when they are passes of their own.
    pub sides: Vec<f64>,
    pub features: Vec<Array3<f32>>,
    pub angles: AngleBuffers,
    pub scales: ScaleBuffers,
    /// The search features at the estimate, on the template's grid.
    pub window: Array3<f32>,
    /// The bank's feature similarities at the estimate.
    pub similarity: Vec<f64>,
    /// R's probe ([`AngleScoring::Probe`]).
    pub probe: TurnProbe,
    /// The whole-frame scan while lost.
    pub scan: ScanBuffers,
}

impl Buffers {
    /// Buffers for `p`'s passes with a bank of `bank` entries.
    pub fn new(p: &LearnedParams, bank: usize) -> Self {
        let r = &p.rotation;
        let angles = if r.common.enabled && r.scoring == AngleScoring::Head {
            r.common.per_frame.clamp(1, bank.max(1))
        } else {
            1
        };
        let scales = p.scale.search.count.max(1);
        let passes = if p.scale.passes { scales } else { 1 };
        let map = || Array2::zeros((SCORE_CELLS, SCORE_CELLS));
        let head = || HeadOutput {
            cls: Array3::zeros(CLASSES),
            loc: Array3::zeros(BOXES),
        };
        Self {
            sides: Vec::with_capacity(passes),
            features: (0..passes)
                .map(|_| Array3::zeros((CHANNELS, SCORE_CELLS, SCORE_CELLS)))
                .collect(),
            angles: AngleBuffers {
                idx: Vec::with_capacity(bank),
                nearest: Vec::with_capacity(bank),
                branches: Vec::with_capacity(2 * angles),
                outputs: (0..2 * angles).map(|_| Array3::zeros(BOXES)).collect(),
                slots: Vec::with_capacity(angles),
                borrowed: Vec::with_capacity(angles),
                own_boxes: Array3::zeros(BOXES),
                owned: None,
                maps: (0..angles).map(|_| Scored::zeros()).collect(),
                fused: (0..angles).map(|_| map()).collect(),
                candidates: AngleCandidates::with_capacity(angles),
                peaks: Vec::with_capacity(angles),
                margins: Vec::with_capacity(angles),
                scores: Vec::with_capacity(angles),
                evidence: Vec::with_capacity(angles),
                weights: Vec::with_capacity(angles),
            },
            scales: ScaleBuffers {
                outputs: (0..scales).map(|_| head()).collect(),
                maps: (0..scales).map(|_| Scored::zeros()).collect(),
                peaks: Vec::with_capacity(scales),
                weights: Vec::with_capacity(scales),
                fused: map(),
            },
            window: Array3::zeros((CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS)),
            similarity: Vec::with_capacity(bank),
            probe: TurnProbe::new(r.probe),
            scan: ScanBuffers::new(),
        }
    }
}
