//! Frames as planar `f32` images: decoding image files and videos ([`video`]), sampling rotated,
//! scaled patches, per-channel means.
//!
//! A frame or patch is a [`Planar`] array of shape `(channels, height, width)` with values in
//! `0.0..=255.0` (16-bit inputs are scaled down); colour frames have 3 channels in RGB order,
//! grey frames 1. Pixel `(i, j)` of the array has its centre at pixel-index coordinates
//! `(x = j, y = i)` (see [`crate::geometry`]).

pub mod decode;
pub mod video;
pub mod warp;

use ndarray::ArrayView3;

/// Planar image: `(channels, height, width)`, values in `0..=255`.
pub type Planar = ndarray::Array3<f32>;

/// Per-channel mean of a frame (RGB order; a grey frame gives its mean three times).
pub fn channel_mean(frame: ArrayView3<f32>) -> [f32; 3] {
    let c = frame.dim().0;
    let mut m = [0.0f32; 3];
    if c == 0 {
        return m;
    }
    let contiguous = frame.as_standard_layout();
    let Some(pixels) = contiguous.as_slice() else {
        return m;
    };
    let plane = pixels.len() / c;
    for (k, v) in m.iter_mut().enumerate() {
        let ch = &pixels[k.min(c - 1) * plane..][..plane];
        *v = (sum(ch) / plane.max(1) as f64) as f32;
    }
    m
}

/// The sum of `x`: eight f32 lanes (so the loop vectorises) over blocks of 4096 values, each
/// block's total added in f64. Exact for 8-bit pixel values (a lane adds at most 512 of them).
fn sum(x: &[f32]) -> f64 {
    x.chunks(4096)
        .map(|block| {
            let mut lanes = [0.0f32; 8];
            let mut groups = block.chunks_exact(8);
            for g in &mut groups {
                for (l, v) in lanes.iter_mut().zip(g) {
                    *l += v;
                }
            }
            let tail: f64 = groups.remainder().iter().map(|&v| v as f64).sum();
            lanes.iter().map(|&l| l as f64).sum::<f64>() + tail
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_of_grey_frame_repeats() {
        let frame = Planar::from_elem((1, 2, 2), 4.0f32);
        assert_eq!(channel_mean(frame.view()), [4.0; 3]);
    }
}
