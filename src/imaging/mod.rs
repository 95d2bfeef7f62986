//! Frames as planar `f32` images: decoding image files and videos ([`video`]), sampling rotated,
//! scaled patches.
//!
//! A frame or patch is a [`Planar`] array of shape `(channels, height, width)` with values in
//! `0.0..=255.0` (16-bit inputs are scaled down); colour frames have 3 channels in RGB order,
//! grey frames 1. Pixel `(i, j)` of the array has its centre at pixel-index coordinates
//! `(x = j, y = i)` (see [`crate::geometry`]).

pub mod decode;
pub mod video;
pub mod warp;

/// Planar image: `(channels, height, width)`, values in `0..=255`.
pub type Planar = ndarray::Array3<f32>;
