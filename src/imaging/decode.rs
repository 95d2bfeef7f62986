//! Decoding image files (JPEG, PNG, GIF) into [`Planar`] frames, with a decompression-bomb guard.
//!
//! Grey and grey+alpha images give 1 channel, RGB and RGBA give 3 (alpha is dropped), 16-bit
//! samples are scaled to `0..=255` (`v / 257`). Before decoding, the header dimensions are read
//! and images above [`MAX_SIDE`] pixels per side or [`MAX_PIXELS`] pixels in all are refused with
//! [`DecodeError::TooLarge`]; the decoder also runs under the same limits. Empty, truncated or
//! unrecognised data give [`DecodeError::Format`], never a panic. A JPEG that decodes but is
//! damaged (its data ends before the end-of-image marker, as when a file was cut short) gives
//! what could be decoded and one `tracing` warning naming the file ([`jpeg_damage`]).
//!
//! JPEG goes straight through `zune-jpeg` (the decoder the `image` crate wraps, with the same
//! options), skipping the format guess, the second header parse and the `DynamicImage`; other
//! formats go through `image`.

use super::Planar;
use image::{DynamicImage, ImageReader, Limits};
use std::io::Cursor;
use std::path::Path;

/// Largest accepted width or height, pixels.
pub const MAX_SIDE: u32 = 16_384;
/// Largest accepted pixel count (100 megapixels).
pub const MAX_PIXELS: u64 = 100_000_000;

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
    #[error(
        "image {path} is {width}×{height} pixels, above the limit ({max_side} per side, {max_pixels} in all)"
    )]
    TooLarge {
        path: String,
        width: u32,
        height: u32,
        max_side: u32,
        max_pixels: u64,
    },
}

/// How to decode: size limits and the channel layout wanted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeOptions {
    /// Largest accepted width or height.
    pub max_side: u32,
    /// Largest accepted `width × height`.
    pub max_pixels: u64,
    /// Always return 1 grey channel (`0.299 R + 0.587 G + 0.114 B` for colour images).
    pub grey: bool,
}

impl Default for DecodeOptions {
    /// [`MAX_SIDE`], [`MAX_PIXELS`], native channels.
    fn default() -> Self {
        Self {
            max_side: MAX_SIDE,
            max_pixels: MAX_PIXELS,
            grey: false,
        }
    }
}

/// Reads and decodes an image file (native channels, default limits).
pub fn load(path: &Path) -> Result<Planar, DecodeError> {
    load_with(path, &DecodeOptions::default())
}

/// Reads and decodes an image file into a single grey channel (default limits).
pub fn load_grey(path: &Path) -> Result<Planar, DecodeError> {
    load_with(
        path,
        &DecodeOptions {
            grey: true,
            ..DecodeOptions::default()
        },
    )
}

/// Reads and decodes an image file with explicit options.
pub fn load_with(path: &Path, opts: &DecodeOptions) -> Result<Planar, DecodeError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| DecodeError::Io {
        path: name.clone(),
        source,
    })?;
    decode_with(&bytes, &name, opts)
}

/// Decodes an encoded image held in memory (native channels, default limits); `name` is used in
/// error messages.
pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Planar, DecodeError> {
    decode_with(bytes, name, &DecodeOptions::default())
}

/// Decodes an encoded image held in memory with explicit options.
pub fn decode_with(bytes: &[u8], name: &str, opts: &DecodeOptions) -> Result<Planar, DecodeError> {
    let fmt = |reason: String| DecodeError::Format {
        path: name.to_string(),
        reason,
    };
    if bytes.is_empty() {
        return Err(fmt("empty data".into()));
    }
    if bytes.starts_with(&JPEG_MAGIC) {
        return decode_jpeg(bytes, name, opts);
    }
    let reader = || -> Result<ImageReader<Cursor<&[u8]>>, DecodeError> {
        let r = ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| fmt(e.to_string()))?;
        if r.format().is_none() {
            return Err(fmt("unrecognised image format".into()));
        }
        Ok(r)
    };
    let (width, height) = reader()?
        .into_dimensions()
        .map_err(|e| fmt(e.to_string()))?;
    check_size(name, width, height, opts)?;
    let mut r = reader()?;
    let mut limits = Limits::default();
    limits.max_image_width = Some(opts.max_side);
    limits.max_image_height = Some(opts.max_side);
    // Room for the decoded image at 16 bits × 4 channels plus the decoder's own buffers.
    limits.max_alloc = Some(opts.max_pixels.saturating_mul(16).max(1 << 26));
    r.limits(limits);
    let img = r.decode().map_err(|e| fmt(e.to_string()))?;
    Ok(to_planar(&img, opts.grey))
}

/// Start of every JPEG stream (SOI marker and the next marker's first byte), as `image` guesses it.
const JPEG_MAGIC: [u8; 3] = [0xFF, 0xD8, 0xFF];

/// What is wrong with a JPEG stream that a tolerant decoder still decodes, or `None` when it is
/// whole: data that ends before the end-of-image marker that must follow the first scan
/// (libjpeg's "premature end of data"). Markers are walked by their lengths up to the first scan,
/// so an EXIF thumbnail's own end marker does not count, and anything after the end marker
/// (camera trailers, motion-photo video) is allowed.
pub fn jpeg_damage(bytes: &[u8]) -> Option<String> {
    const SOS: u8 = 0xDA;
    const EOI: [u8; 2] = [0xFF, 0xD9];
    let premature = |what: &str| {
        Some(format!(
            "premature end of data ({} bytes, {what}): the file looks truncated",
            bytes.len()
        ))
    };
    let mut at = 2; // after SOI
    loop {
        // Fill bytes (0xFF) may precede a marker.
        while bytes.get(at) == Some(&0xFF) && bytes.get(at + 1) == Some(&0xFF) {
            at += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (bytes.get(at), bytes.get(at + 1)) else {
            return premature("cut inside the headers");
        };
        if marker == EOI[1] {
            return premature("no image scan before the end marker");
        }
        let Some(len) = bytes.get(at + 2..at + 4) else {
            return premature("cut inside the headers");
        };
        let end = at + 2 + u16::from_be_bytes([len[0], len[1]]) as usize;
        if marker == SOS {
            let scan = bytes.get(end..).unwrap_or_default();
            return if scan.windows(2).any(|w| w == EOI) {
                None
            } else {
                premature("no end-of-image marker")
            };
        }
        at = end;
    }
}

/// The size check shared by both paths.
fn check_size(
    name: &str,
    width: u32,
    height: u32,
    opts: &DecodeOptions,
) -> Result<(), DecodeError> {
    if width == 0 || height == 0 {
        return Err(DecodeError::Format {
            path: name.to_string(),
            reason: format!("empty image ({width}×{height})"),
        });
    }
    if width > opts.max_side
        || height > opts.max_side
        || width as u64 * height as u64 > opts.max_pixels
    {
        return Err(DecodeError::TooLarge {
            path: name.to_string(),
            width,
            height,
            max_side: opts.max_side,
            max_pixels: opts.max_pixels,
        });
    }
    Ok(())
}

/// Decodes a JPEG stream with `zune-jpeg`: headers once, the size check, then the pixels as
/// interleaved 8-bit RGB, RGBA, grey or grey+alpha (other colour spaces are converted to RGB, as
/// `image` does), split into planes.
fn decode_jpeg(bytes: &[u8], name: &str, opts: &DecodeOptions) -> Result<Planar, DecodeError> {
    use zune_jpeg::zune_core::{
        bytestream::ZCursor, colorspace::ColorSpace, options::DecoderOptions,
    };
    let fmt = |reason: String| DecodeError::Format {
        path: name.to_string(),
        reason,
    };
    // No decoder-side size limit: the header size is checked here so that an oversized image is
    // reported as too large (before any pixel buffer exists) rather than as a format error.
    let options = DecoderOptions::default()
        .set_strict_mode(false)
        .set_max_width(usize::MAX)
        .set_max_height(usize::MAX);
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    dec.decode_headers().map_err(|e| fmt(e.to_string()))?;
    let (w, h) = dec
        .dimensions()
        .ok_or_else(|| fmt("no image dimensions".into()))?;
    check_size(
        name,
        u32::try_from(w).unwrap_or(u32::MAX),
        u32::try_from(h).unwrap_or(u32::MAX),
        opts,
    )?;
    let input = dec.input_colorspace().unwrap_or(ColorSpace::RGB);
    let out_cs = match input {
        ColorSpace::RGB | ColorSpace::RGBA | ColorSpace::Luma | ColorSpace::LumaA => input,
        _ => ColorSpace::RGB,
    };
    dec.set_options(options.jpeg_set_out_colorspace(out_cs));
    let raw = dec.decode().map_err(|e| fmt(e.to_string()))?;
    if let Some(problem) = jpeg_damage(bytes) {
        tracing::warn!("image {name}: {problem}; decoded what is there");
    }
    let (stride, used) = match out_cs {
        ColorSpace::Luma => (1, 1),
        ColorSpace::LumaA => (2, 1),
        ColorSpace::RGBA => (4, 3),
        _ => (3, 3),
    };
    if raw.len() < w * h * stride {
        return Err(fmt(format!(
            "decoder returned {} bytes for {w}×{h}×{stride}",
            raw.len()
        )));
    }
    Ok(planes(&raw, stride, used, w, h, 1.0, opts.grey))
}

/// Converts a decoded image into planar `f32` (see the module doc for the channel rules).
pub fn to_planar(img: &DynamicImage, grey: bool) -> Planar {
    let (w, h) = (img.width() as usize, img.height() as usize);
    match img {
        DynamicImage::ImageLuma8(b) => planes(b.as_raw(), 1, 1, w, h, 1.0, grey),
        DynamicImage::ImageLumaA8(b) => planes(b.as_raw(), 2, 1, w, h, 1.0, grey),
        DynamicImage::ImageRgb8(b) => planes(b.as_raw(), 3, 3, w, h, 1.0, grey),
        DynamicImage::ImageRgba8(b) => planes(b.as_raw(), 4, 3, w, h, 1.0, grey),
        DynamicImage::ImageLuma16(b) => planes(b.as_raw(), 1, 1, w, h, 1.0 / 257.0, grey),
        DynamicImage::ImageLumaA16(b) => planes(b.as_raw(), 2, 1, w, h, 1.0 / 257.0, grey),
        DynamicImage::ImageRgb16(b) => planes(b.as_raw(), 3, 3, w, h, 1.0 / 257.0, grey),
        DynamicImage::ImageRgba16(b) => planes(b.as_raw(), 4, 3, w, h, 1.0 / 257.0, grey),
        other => {
            let rgb = other.to_rgb8();
            planes(rgb.as_raw(), 3, 3, w, h, 1.0, grey)
        }
    }
}

/// Converts 8-bit pixels laid out `(height, width, channels)` with any strides (1 grey channel,
/// 3 RGB, or 4 RGBA whose alpha is dropped) into a [`Planar`] frame with the values decoding an
/// image file of the same pixels gives; `None` for another channel count.
pub fn from_hwc(pixels: ndarray::ArrayView3<u8>) -> Option<Planar> {
    let (h, w, c) = pixels.dim();
    let used = match c {
        1 => 1,
        3 | 4 => 3,
        _ => return None,
    };
    let src = pixels.slice_move(ndarray::s![.., .., ..used]);
    let mut out = Planar::zeros((used, h, w));
    ndarray::Zip::from(&mut out)
        .and(src.permuted_axes([2, 0, 1]))
        .for_each(|o, &v| *o = f32::from(v));
    Some(out)
}

/// Splits interleaved samples (`stride` per pixel, 1 to 4, the first `used` of them kept) into
/// planes, multiplying by `k`; with `grey`, colour is reduced to luma.
fn planes<T: Copy + Into<f32>>(
    raw: &[T],
    stride: usize,
    used: usize,
    w: usize,
    h: usize,
    k: f32,
    grey: bool,
) -> Planar {
    let n = w * h;
    let raw = &raw[..(n * stride).min(raw.len())];
    let out_ch = if grey && used >= 3 { 1 } else { used };
    let mut data = Vec::with_capacity(out_ch * n);
    match stride {
        1 => split::<T, 1>(raw, out_ch, k, grey, n, &mut data),
        2 => split::<T, 2>(raw, out_ch, k, grey, n, &mut data),
        3 => split::<T, 3>(raw, out_ch, k, grey, n, &mut data),
        _ => split::<T, 4>(raw, out_ch, k, grey, n, &mut data),
    }
    data.resize(out_ch * n, 0.0);
    // The shape always matches the buffer length, so this cannot fail; keep a safe fallback.
    Planar::from_shape_vec((out_ch, h, w), data).unwrap_or_else(|_| Planar::zeros((out_ch, h, w)))
}

/// Appends the planes of `S`-sample pixels to `data` one whole plane at a time (no zero fill;
/// a short `raw` leaves zeros at the end of a plane): `planes` channels scaled by `k`, or with
/// `grey` the luma of the first three.
fn split<T: Copy + Into<f32>, const S: usize>(
    raw: &[T],
    planes: usize,
    k: f32,
    grey: bool,
    n: usize,
    data: &mut Vec<f32>,
) {
    let (px, _) = raw.as_chunks::<S>();
    if grey && S >= 3 {
        let (kr, kg, kb) = (0.299 * k, 0.587 * k, 0.114 * k);
        data.extend(
            px.iter()
                .map(|p| kr * p[0].into() + kg * p[1].into() + kb * p[2].into()),
        );
        return;
    }
    for c in 0..planes.min(S) {
        data.extend(px.iter().map(|p| p[c].into() * k));
        data.resize((c + 1) * n, 0.0);
    }
}
