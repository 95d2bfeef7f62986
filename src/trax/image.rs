//! TraX image references: `file://`/`file:`/plain paths, `image:` raw pixel memory and `data:`
//! encoded buffers, decoded to [`Planar`] frames with a pixel limit against decompression bombs.
//!
//! Paths are used as given after the scheme is stripped (no %-decoding, as libtrax). Memory
//! images keep their native layout: `rgb` gives 3 channels, `gray8`/`gray16` 1 channel (the
//! [`Planar`] convention; encoded files are decoded by [`crate::imaging::decode::from_bytes`]).

use crate::imaging::Planar;
use crate::imaging::decode;
use base64::Engine;
use std::path::{Path, PathBuf};

/// Largest frame accepted, in pixels (100 megapixels).
pub const MAX_PIXELS: u64 = 100_000_000;

/// Where a frame comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ImageRef {
    /// A file on disk.
    Path(PathBuf),
    /// Raw pixels: `image:<w>;<h>;<format>;<base64>`.
    Memory {
        width: u64,
        height: u64,
        format: PixelFormat,
        data: Vec<u8>,
    },
    /// An encoded file in memory: `data:<mime>;<base64>`.
    Buffer { mime: String, data: Vec<u8> },
}

/// Pixel layout of a memory image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// 8-bit RGB, interleaved.
    Rgb,
    /// 8-bit grey.
    Gray8,
    /// 16-bit grey, little endian (as libtrax writes it on x86).
    Gray16,
}

impl PixelFormat {
    fn bytes_per_pixel(self) -> u64 {
        match self {
            PixelFormat::Rgb => 3,
            PixelFormat::Gray8 => 1,
            PixelFormat::Gray16 => 2,
        }
    }
}

/// Why a frame could not be obtained.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("empty image reference")]
    Empty,
    #[error("unsupported image reference '{0}' (supported: file paths, image:, data:)")]
    Unsupported(String),
    #[error("bad memory image: {0}")]
    BadMemory(String),
    #[error("bad buffer image: {0}")]
    BadBuffer(String),
    #[error("image '{name}' is {width}x{height}, larger than the limit of {MAX_PIXELS} pixels")]
    TooLarge {
        name: String,
        width: u64,
        height: u64,
    },
    #[error(transparent)]
    Decode(#[from] decode::DecodeError),
}

const B64: base64::engine::GeneralPurpose =
    base64::engine::general_purpose::STANDARD_PAD_INDIFFERENT;

impl ImageRef {
    /// Parses an image argument.
    pub fn parse(s: &str) -> Result<Self, ImageError> {
        if let Some(p) = file_path(s) {
            return Ok(ImageRef::Path(PathBuf::from(p)));
        }
        if s.is_empty() || s.starts_with("file:") {
            return Err(ImageError::Empty);
        }
        if let Some(rest) = s.strip_prefix("image:") {
            return parse_memory(rest);
        }
        if let Some(rest) = s.strip_prefix("data:") {
            return parse_buffer(rest);
        }
        Err(ImageError::Unsupported(s.chars().take(80).collect()))
    }

    /// Decodes the frame: `(channels, height, width)`, values 0..=255.
    pub fn load(&self) -> Result<Planar, ImageError> {
        match self {
            ImageRef::Path(p) => decode_file(&read_file(p)?, p),
            ImageRef::Buffer { mime, data } => decode_checked(data, &format!("data:{mime}")),
            ImageRef::Memory {
                width,
                height,
                format,
                data,
            } => Ok(memory_to_planar(*width, *height, *format, data)),
        }
    }
}

/// Parses and loads an image argument.
pub fn load(arg: &str) -> Result<Planar, ImageError> {
    ImageRef::parse(arg)?.load()
}

/// The path named by a file image reference (`file://` + path, `file:` + path or a plain path),
/// exactly as [`ImageRef::parse`] reads it; `None` for memory, buffer, URL and empty references.
pub fn file_path(s: &str) -> Option<&str> {
    if let Some(p) = s
        .strip_prefix("file://")
        .or_else(|| s.strip_prefix("file:"))
    {
        return (!p.is_empty()).then_some(p);
    }
    if s.is_empty() || s.starts_with("image:") || s.starts_with("data:") || looks_like_url(s) {
        return None;
    }
    Some(s)
}

/// Reads an image file's bytes; the error is the one [`ImageRef::load`] reports.
pub fn read_file(path: &Path) -> Result<Vec<u8>, ImageError> {
    std::fs::read(path).map_err(|source| {
        decode::DecodeError::Io {
            path: path.display().to_string(),
            source,
        }
        .into()
    })
}

/// Decodes the bytes of the image file `path`, as [`ImageRef::load`] does after [`read_file`].
pub fn decode_file(bytes: &[u8], path: &Path) -> Result<Planar, ImageError> {
    decode_checked(bytes, &path.display().to_string())
}

fn looks_like_url(s: &str) -> bool {
    match s.find("://") {
        Some(pos) => {
            let scheme = &s[..pos];
            !scheme.is_empty()
                && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "+.-".contains(c))
        }
        None => false,
    }
}

fn parse_memory(rest: &str) -> Result<ImageRef, ImageError> {
    let bad = |m: String| ImageError::BadMemory(m);
    let mut parts = rest.splitn(4, ';');
    let (Some(w), Some(h), Some(f), Some(b64)) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(bad(
            "expected image:<width>;<height>;<rgb|gray8|gray16>;<base64>".into(),
        ));
    };
    let dim = |v: &str| v.trim().parse::<u64>().ok().filter(|&d| d > 0);
    let (Some(width), Some(height)) = (dim(w), dim(h)) else {
        return Err(bad(format!("bad size '{w}x{h}'")));
    };
    if width.saturating_mul(height) > MAX_PIXELS {
        return Err(ImageError::TooLarge {
            name: "image:".into(),
            width,
            height,
        });
    }
    let format = match f {
        "rgb" => PixelFormat::Rgb,
        "gray8" => PixelFormat::Gray8,
        "gray16" => PixelFormat::Gray16,
        other => return Err(bad(format!("unknown pixel format '{other}'"))),
    };
    let expected = width * height * format.bytes_per_pixel();
    // Check the encoded length first so a wrong size never allocates the decoded buffer.
    let max_encoded = expected.div_ceil(3) * 4;
    if (b64.len() as u64) > max_encoded + 4 {
        return Err(bad(format!(
            "{} base64 characters for {expected} bytes of pixels",
            b64.len()
        )));
    }
    let data = B64
        .decode(b64.trim())
        .map_err(|e| bad(format!("invalid base64: {e}")))?;
    if data.len() as u64 != expected {
        return Err(bad(format!(
            "{}x{} {f} needs {expected} bytes, got {}",
            width,
            height,
            data.len()
        )));
    }
    Ok(ImageRef::Memory {
        width,
        height,
        format,
        data,
    })
}

fn parse_buffer(rest: &str) -> Result<ImageRef, ImageError> {
    let Some((mime, b64)) = rest.split_once(';') else {
        return Err(ImageError::BadBuffer(
            "expected data:<mime>;<base64>".into(),
        ));
    };
    // libtrax writes `data:<mime>;<base64>`; also accept the RFC 2397 `;base64,` form.
    let b64 = b64.strip_prefix("base64,").unwrap_or(b64);
    let data = B64
        .decode(b64.trim())
        .map_err(|e| ImageError::BadBuffer(format!("invalid base64: {e}")))?;
    if data.is_empty() {
        return Err(ImageError::BadBuffer("no image data".into()));
    }
    Ok(ImageRef::Buffer {
        mime: mime.to_string(),
        data,
    })
}

/// Reads the header for the size, refuses oversize images, then decodes.
fn decode_checked(bytes: &[u8], name: &str) -> Result<Planar, ImageError> {
    let format_err = |reason: String| decode::DecodeError::Format {
        path: name.to_string(),
        reason,
    };
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| format_err(e.to_string()))?;
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| format_err(e.to_string()))?;
    let (width, height) = (u64::from(w), u64::from(h));
    if width.saturating_mul(height) > MAX_PIXELS {
        return Err(ImageError::TooLarge {
            name: name.to_string(),
            width,
            height,
        });
    }
    Ok(decode::from_bytes(bytes, name)?)
}

fn memory_to_planar(width: u64, height: u64, format: PixelFormat, data: &[u8]) -> Planar {
    let (w, h) = (width as usize, height as usize);
    match format {
        PixelFormat::Rgb => {
            Planar::from_shape_fn((3, h, w), |(c, i, j)| f32::from(data[3 * (i * w + j) + c]))
        }
        PixelFormat::Gray8 => {
            Planar::from_shape_fn((1, h, w), |(_, i, j)| f32::from(data[i * w + j]))
        }
        PixelFormat::Gray16 => Planar::from_shape_fn((1, h, w), |(_, i, j)| {
            let k = 2 * (i * w + j);
            f32::from(u16::from_le_bytes([data[k], data[k + 1]])) / 257.0
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_bytes(w: u32, h: u32) -> Vec<u8> {
        let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb([x as u8, y as u8, 7]));
        let mut buf = std::io::Cursor::new(Vec::new());
        img.write_to(&mut buf, image::ImageFormat::Png).unwrap();
        buf.into_inner()
    }

    #[test]
    fn path_forms() {
        assert_eq!(
            ImageRef::parse("file:///tmp/a b/\"q\".jpg").unwrap(),
            ImageRef::Path("/tmp/a b/\"q\".jpg".into())
        );
        assert_eq!(
            ImageRef::parse("file:/tmp/x.jpg").unwrap(),
            ImageRef::Path("/tmp/x.jpg".into())
        );
        assert_eq!(
            ImageRef::parse("/tmp/x%20y.jpg").unwrap(),
            ImageRef::Path("/tmp/x%20y.jpg".into())
        );
        assert_eq!(
            ImageRef::parse("rel/x.jpg").unwrap(),
            ImageRef::Path("rel/x.jpg".into())
        );
        assert!(matches!(
            ImageRef::parse("http://host/x.jpg"),
            Err(ImageError::Unsupported(_))
        ));
        assert!(matches!(ImageRef::parse(""), Err(ImageError::Empty)));
        assert!(matches!(ImageRef::parse("file://"), Err(ImageError::Empty)));
    }

    #[test]
    fn memory_images_decode_with_length_checks() {
        let rgb = B64.encode([1u8, 2, 3, 4, 5, 6]);
        let f = load(&format!("image:2;1;rgb;{rgb}")).unwrap();
        assert_eq!(f.shape(), &[3, 1, 2]);
        assert_eq!((f[[0, 0, 1]], f[[1, 0, 1]], f[[2, 0, 1]]), (4.0, 5.0, 6.0));
        let g = load(&format!("image:1;2;gray8;{}", B64.encode([10u8, 200]))).unwrap();
        assert_eq!(g.shape(), &[1, 2, 1]);
        assert_eq!((g[[0, 0, 0]], g[[0, 1, 0]]), (10.0, 200.0));
        let g16 = load(&format!(
            "image:1;1;gray16;{}",
            B64.encode(65535u16.to_le_bytes())
        ))
        .unwrap();
        assert_eq!(g16[[0, 0, 0]], 255.0);
        for bad in [
            "image:2;1;rgb;AAAA",
            "image:2;1;rgbx;AAAAAAAA",
            "image:0;1;rgb;",
            "image:2;1;rgb",
            "image:2;1;rgb;!!!!",
        ] {
            assert!(matches!(load(bad), Err(ImageError::BadMemory(_))), "{bad}");
        }
        assert!(matches!(
            load("image:20000;20000;gray8;AAAA"),
            Err(ImageError::TooLarge { .. })
        ));
    }

    #[test]
    fn buffer_images_decode() {
        let png = png_bytes(4, 3);
        let f = load(&format!("data:image/png;{}", B64.encode(&png))).unwrap();
        assert_eq!(f.shape(), &[3, 3, 4]);
        assert_eq!(f[[0, 2, 3]], 3.0);
        let g = load(&format!("data:image/png;base64,{}", B64.encode(&png))).unwrap();
        assert_eq!(g, f);
        assert!(matches!(
            load("data:image/png;!!"),
            Err(ImageError::BadBuffer(_))
        ));
        assert!(matches!(
            load("data:image/png"),
            Err(ImageError::BadBuffer(_))
        ));
        assert!(matches!(
            load(&format!("data:image/png;{}", B64.encode(b"not an image"))),
            Err(ImageError::Decode(_))
        ));
    }

    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    #[test]
    fn oversize_header_is_refused_before_decoding() {
        // A PNG header claiming 20000 x 20000 pixels, with no pixel data behind it.
        let mut png = png_bytes(1, 1);
        png[16..20].copy_from_slice(&20000u32.to_be_bytes());
        png[20..24].copy_from_slice(&20000u32.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let err = decode_checked(&png, "bomb.png").unwrap_err();
        assert!(
            matches!(
                err,
                ImageError::TooLarge {
                    width: 20000,
                    height: 20000,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn missing_file_is_an_error() {
        assert!(matches!(
            load("file:///nonexistent/rotrack/x.jpg"),
            Err(ImageError::Decode(decode::DecodeError::Io { .. }))
        ));
    }
}
