//! Decoding image files (JPEG, PNG) into [`Planar`] frames.

use super::Planar;
use std::path::Path;

/// Why a frame could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("cannot read image {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot decode image {path}: {reason}")]
    Format { path: String, reason: String },
}

/// Reads and decodes an image file.
pub fn load(path: &Path) -> Result<Planar, DecodeError> {
    let bytes = std::fs::read(path).map_err(|source| DecodeError::Io {
        path: path.display().to_string(),
        source,
    })?;
    from_bytes(&bytes, &path.display().to_string())
}

/// Decodes an encoded image held in memory; `name` is used in error messages.
pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Planar, DecodeError> {
    let img = image::load_from_memory(bytes).map_err(|e| DecodeError::Format {
        path: name.to_string(),
        reason: e.to_string(),
    })?;
    let rgb = img.to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let mut out = Planar::zeros((3, h, w));
    for (i, px) in rgb.pixels().enumerate() {
        let (y, x) = (i / w, i % w);
        for c in 0..3 {
            out[[c, y, x]] = px.0[c] as f32;
        }
    }
    Ok(out)
}
