//! Feature maps φ: the [`FeatureExtractor`] trait and the hand-crafted extractors behind it.
//!
//! - [`fhog::Fhog`]: 31 FHOG channels;
//! - [`colour::Grey`]: 1 grey channel, [`colour::Lab`]: 3 CIE Lab channels;
//! - [`HandCrafted`]: the configured concatenation of those (FHOG, then grey, then Lab), the
//!   default φ of the trackers.

pub mod colour;
pub mod fhog;

use ndarray::{Array3, ArrayView3};

/// Turns a planar image patch into a `channels × (H/cell) × (W/cell)` feature map.
///
/// `Sync` so that the parallel stages of a frame can read the lanes that own an extractor (its
/// work happens in `extract`, through `&mut self`).
pub trait FeatureExtractor: Send + Sync + CloneExtractor {
    /// Number of feature channels produced.
    fn channels(&self) -> usize;
    /// Patch pixels per feature cell along each axis.
    fn cell_size(&self) -> usize;
    /// Extracts the features of `patch` (shape `(C, H, W)`, values `0..=255`, H and W multiples of
    /// the cell size) into `out`, whose shape must be `(channels, H/cell, W/cell)`.
    fn extract(&mut self, patch: ArrayView3<f32>, out: &mut Array3<f32>);
    /// The channels that are histograms over orientation, which move between bins when the
    /// window turns (none by default: such features can only be turned by sampling again).
    fn orientation_bins(&self) -> Vec<OrientationBins> {
        Vec::new()
    }
}

/// A run of channels that histogram an orientation: `count` bins, from channel `first`, covering
/// `period` radians (bin `o` centred at `o · period / count`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationBins {
    pub first: usize,
    pub count: usize,
    pub period: f64,
}

/// Copies of an extractor behind a `Box`, for work on another thread; every `Clone` extractor has it.
pub trait CloneExtractor {
    /// An independent copy (same configuration, own scratch buffers).
    fn boxed_clone(&self) -> Box<dyn FeatureExtractor>;
}

impl<T: FeatureExtractor + Clone + 'static> CloneExtractor for T {
    fn boxed_clone(&self) -> Box<dyn FeatureExtractor> {
        Box::new(self.clone())
    }
}

/// Reallocates `out` when its shape or memory layout is not the standard `dim` layout.
pub(crate) fn ensure_shape(out: &mut Array3<f32>, dim: (usize, usize, usize)) {
    if out.dim() != dim || !out.is_standard_layout() {
        *out = Array3::zeros(dim);
    }
}

/// Which hand-crafted channels to compute, and the cell size.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    /// 31 FHOG channels.
    pub fhog: bool,
    /// 1 grey channel (`mean gray/255 − 0.5`).
    pub grey: bool,
    /// 3 CIE Lab channels.
    pub colour: bool,
    /// Pixels per cell along each axis.
    pub cell: usize,
}

impl Default for FeatureConfig {
    /// FHOG + grey + colour (35 channels), cell 4.
    fn default() -> Self {
        Self {
            fhog: true,
            grey: true,
            colour: true,
            cell: 4,
        }
    }
}

/// Why a feature configuration was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FeatureError {
    #[error("feature cell size {0} is outside 1..=32")]
    Cell(usize),
    #[error("no feature channel is enabled (fhog, grey and colour are all false)")]
    NoChannels,
}

impl FeatureConfig {
    /// Total channel count of this configuration.
    pub fn channels(&self) -> usize {
        31 * usize::from(self.fhog) + usize::from(self.grey) + 3 * usize::from(self.colour)
    }
}

/// FHOG, grey and Lab channels concatenated in that order (each only when enabled).
#[derive(Debug, Clone)]
pub struct HandCrafted {
    cfg: FeatureConfig,
    fhog: fhog::Fhog,
    /// Per-cell channel means, shared by the grey and Lab channels.
    means: colour::CellMeans,
}

impl HandCrafted {
    /// Builds the extractor; refuses a cell outside `1..=32` or a configuration with no channel.
    pub fn new(cfg: &FeatureConfig) -> Result<Self, FeatureError> {
        if !(1..=32).contains(&cfg.cell) {
            return Err(FeatureError::Cell(cfg.cell));
        }
        if cfg.channels() == 0 {
            return Err(FeatureError::NoChannels);
        }
        Ok(Self {
            cfg: cfg.clone(),
            fhog: fhog::Fhog::new(cfg.cell),
            means: colour::CellMeans::default(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &FeatureConfig {
        &self.cfg
    }
}

/// The grey and Lab channels of `cfg` (in that order) from the cell means of `patch`.
fn cell_channels(
    cfg: &FeatureConfig,
    patch: ArrayView3<f32>,
    means: &mut colour::CellMeans,
    mut out: &mut [f32],
) {
    if !(cfg.grey || cfg.colour) {
        return;
    }
    let cell = cfg.cell;
    let (ch, h, w) = patch.dim();
    let n = (h / cell) * (w / cell);
    let patch = patch.as_standard_layout();
    let Some(src) = patch.as_slice() else { return };
    if ch == 0 || n == 0 {
        out.fill(0.0);
        return;
    }
    let means = means.compute(src, ch, h, w, cell);
    if cfg.grey {
        let (head, tail) = out.split_at_mut(n);
        colour::grey_from_means(means, ch, head);
        out = tail;
    }
    if cfg.colour {
        colour::lab_from_means(means, ch, out);
    }
}

impl FeatureExtractor for HandCrafted {
    fn channels(&self) -> usize {
        self.cfg.channels()
    }

    fn cell_size(&self) -> usize {
        self.cfg.cell
    }

    /// See [`FeatureExtractor::extract`]; an `out` of the wrong shape is reallocated. Allocates
    /// nothing once the scratch buffers have grown to the patch size.
    fn extract(&mut self, patch: ArrayView3<f32>, out: &mut Array3<f32>) {
        let cell = self.cfg.cell;
        let (ncy, ncx) = (patch.dim().1 / cell, patch.dim().2 / cell);
        ensure_shape(out, (self.channels(), ncy, ncx));
        let n = ncy * ncx;
        let Some(out) = out.as_slice_mut() else {
            return;
        };
        let (fhog_out, cells_out) = out.split_at_mut(if self.cfg.fhog {
            fhog::FHOG_CHANNELS * n
        } else {
            0
        });
        // FHOG and the cell-mean channels write disjoint channels: they run side by side.
        let (cfg, fhog, means) = (&self.cfg, &mut self.fhog, &mut self.means);
        rayon::join(
            || {
                if cfg.fhog {
                    fhog.extract_slice(patch, fhog_out);
                }
            },
            || cell_channels(cfg, patch, means, cells_out),
        );
    }

    fn orientation_bins(&self) -> Vec<OrientationBins> {
        if self.cfg.fhog {
            self.fhog.orientation_bins()
        } else {
            Vec::new()
        }
    }
}
