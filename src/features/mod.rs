//! Feature maps φ: the [`FeatureExtractor`] trait and the hand-crafted extractors behind it.

use ndarray::{Array3, ArrayView3};

/// Turns a planar image patch into a `channels × (H/cell) × (W/cell)` feature map.
pub trait FeatureExtractor: Send {
    /// Number of feature channels produced.
    fn channels(&self) -> usize;
    /// Patch pixels per feature cell along each axis.
    fn cell_size(&self) -> usize;
    /// Extracts the features of `patch` (shape `(C, H, W)`, values `0..=255`, H and W multiples of
    /// the cell size) into `out`, whose shape must be `(channels, H/cell, W/cell)`.
    fn extract(&mut self, patch: ArrayView3<f32>, out: &mut Array3<f32>);
}
