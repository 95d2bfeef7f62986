//! Decoding: channel layouts, 16-bit scaling, the size guard and bad input (never a panic).

use image::{ExtendedColorType, ImageEncoder};
use rotrack::imaging::decode::{self, DecodeError, DecodeOptions};
use std::path::Path;

fn png(buf: &[u8], w: u32, h: u32, c: ExtendedColorType) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(buf, w, h, c)
        .unwrap();
    out
}

fn jpeg(buf: &[u8], w: u32, h: u32, c: ExtendedColorType) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95)
        .write_image(buf, w, h, c)
        .unwrap();
    out
}

/// A deterministic pattern of `n` bytes.
fn pattern(n: usize) -> Vec<u8> {
    (0..n).map(|i| ((i * 37 + i / 7) % 256) as u8).collect()
}

#[test]
fn grey_png_gives_one_channel_with_exact_values() {
    let (w, h) = (7u32, 5u32);
    let raw = pattern((w * h) as usize);
    let img = decode::from_bytes(&png(&raw, w, h, ExtendedColorType::L8), "g.png").unwrap();
    assert_eq!(img.dim(), (1, 5, 7));
    assert_eq!(img[[0, 2, 3]], raw[2 * 7 + 3] as f32);
    assert_eq!(img[[0, 4, 6]], raw[34] as f32);
}

#[test]
fn rgb_and_rgba_png_give_three_planar_channels() {
    let (w, h) = (6u32, 4u32);
    let rgb = pattern((w * h * 3) as usize);
    let img = decode::from_bytes(&png(&rgb, w, h, ExtendedColorType::Rgb8), "c.png").unwrap();
    assert_eq!(img.dim(), (3, 4, 6));
    let (i, j) = (3usize, 5usize);
    for c in 0..3 {
        assert_eq!(img[[c, i, j]], rgb[(i * 6 + j) * 3 + c] as f32);
    }
    let rgba = pattern((w * h * 4) as usize);
    let img = decode::from_bytes(&png(&rgba, w, h, ExtendedColorType::Rgba8), "a.png").unwrap();
    assert_eq!(img.dim(), (3, 4, 6));
    for c in 0..3 {
        assert_eq!(img[[c, 1, 2]], rgba[(6 + 2) * 4 + c] as f32);
    }
}

#[test]
fn grey_alpha_png_drops_alpha() {
    let raw: Vec<u8> = (0..12)
        .flat_map(|i| [i as u8 * 20, 255 - i as u8])
        .collect();
    let img = decode::from_bytes(&png(&raw, 4, 3, ExtendedColorType::La8), "la.png").unwrap();
    assert_eq!(img.dim(), (1, 3, 4));
    assert_eq!(img[[0, 2, 1]], 180.0);
}

#[test]
fn sixteen_bit_png_is_scaled_to_0_255() {
    let vals: [u16; 4] = [0, 257 * 100, 65535, 257 * 7 + 128];
    // PngEncoder takes 16-bit samples in native endianness.
    let native: Vec<u8> = vals.iter().flat_map(|v| v.to_ne_bytes()).collect();
    let img = decode::from_bytes(&png(&native, 2, 2, ExtendedColorType::L16), "g16.png").unwrap();
    assert_eq!(img.dim(), (1, 2, 2));
    assert_eq!(img[[0, 0, 0]], 0.0);
    assert!((img[[0, 0, 1]] - 100.0).abs() < 1e-4);
    assert!((img[[0, 1, 0]] - 255.0).abs() < 1e-4);
    assert!((img[[0, 1, 1]] - (257.0 * 7.0 + 128.0) / 257.0).abs() < 1e-4);
    let rgb16: Vec<u8> = (0..12u16).flat_map(|v| (v * 5000).to_ne_bytes()).collect();
    let img = decode::from_bytes(&png(&rgb16, 2, 2, ExtendedColorType::Rgb16), "c16.png").unwrap();
    assert_eq!(img.dim(), (3, 2, 2));
    assert!((img[[2, 1, 1]] - 55000.0 / 257.0).abs() < 1e-3);
}

#[test]
fn jpeg_colour_and_grey_decode_close_to_the_source() {
    let (w, h) = (32u32, 24u32);
    let rgb: Vec<u8> = (0..w * h)
        .flat_map(|p| [(p % w * 8) as u8, (p / w * 10) as u8, 128])
        .collect();
    let img = decode::from_bytes(&jpeg(&rgb, w, h, ExtendedColorType::Rgb8), "c.jpg").unwrap();
    assert_eq!(img.dim(), (3, 24, 32));
    let mae: f32 = (0..(w * h) as usize)
        .map(|p| {
            (0..3)
                .map(|c| (img[[c, p / 32, p % 32]] - rgb[p * 3 + c] as f32).abs())
                .sum::<f32>()
        })
        .sum::<f32>()
        / (w * h * 3) as f32;
    assert!(mae < 4.0, "{mae}");
    let grey: Vec<u8> = (0..w * h).map(|p| (p % w * 8) as u8).collect();
    let img = decode::from_bytes(&jpeg(&grey, w, h, ExtendedColorType::L8), "g.jpg").unwrap();
    assert_eq!(img.dim(), (1, 24, 32));
}

#[test]
fn grey_option_reduces_colour_to_luma() {
    let rgb = [200u8, 100, 50, 0, 0, 0];
    let bytes = png(&rgb, 2, 1, ExtendedColorType::Rgb8);
    let opts = DecodeOptions {
        grey: true,
        ..DecodeOptions::default()
    };
    let img = decode::decode_with(&bytes, "c.png", &opts).unwrap();
    assert_eq!(img.dim(), (1, 1, 2));
    assert!((img[[0, 0, 0]] - (0.299 * 200.0 + 0.587 * 100.0 + 0.114 * 50.0)).abs() < 1e-3);
}

#[test]
fn load_reads_files_and_reports_missing_ones() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.png");
    std::fs::write(&p, png(&pattern(12), 4, 3, ExtendedColorType::L8)).unwrap();
    assert_eq!(decode::load(&p).unwrap().dim(), (1, 3, 4));
    std::fs::write(
        dir.path().join("c.png"),
        png(&pattern(36), 4, 3, ExtendedColorType::Rgb8),
    )
    .unwrap();
    assert_eq!(
        decode::load_grey(&dir.path().join("c.png")).unwrap().dim(),
        (1, 3, 4)
    );
    assert!(matches!(
        decode::load(Path::new("/nonexistent/rotrack.png")),
        Err(DecodeError::Io { .. })
    ));
}

#[test]
fn too_wide_images_are_refused_before_decoding() {
    let wide = png(&vec![0u8; 20_000], 20_000, 1, ExtendedColorType::L8);
    match decode::from_bytes(&wide, "wide.png") {
        Err(DecodeError::TooLarge {
            width: 20_000,
            height: 1,
            ..
        }) => {}
        other => panic!("expected TooLarge, got {other:?}"),
    }
    let small = png(&pattern(100), 10, 10, ExtendedColorType::L8);
    let opts = DecodeOptions {
        max_pixels: 99,
        ..DecodeOptions::default()
    };
    assert!(matches!(
        decode::decode_with(&small, "s.png", &opts),
        Err(DecodeError::TooLarge { .. })
    ));
}

/// CRC-32 (IEEE) as PNG chunks use it.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

#[test]
fn forged_huge_png_header_is_refused_without_allocating() {
    // A valid PNG signature and IHDR claiming 100 000 × 100 000 RGB pixels (30 GB).
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(100_000u32.to_be_bytes());
    ihdr.extend(100_000u32.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    let mut bytes = b"\x89PNG\r\n\x1a\n".to_vec();
    bytes.extend(13u32.to_be_bytes());
    bytes.extend(&ihdr);
    bytes.extend(crc32(&ihdr).to_be_bytes());
    // A short IDAT (a zlib stream start) and IEND: the header is complete, the data is not.
    for (kind, data) in [
        (&b"IDAT"[..], &[0x78u8, 0x9c, 0x63, 0x00][..]),
        (&b"IEND"[..], &[][..]),
    ] {
        let mut chunk = kind.to_vec();
        chunk.extend(data);
        bytes.extend((data.len() as u32).to_be_bytes());
        bytes.extend(&chunk);
        bytes.extend(crc32(&chunk).to_be_bytes());
    }
    match decode::from_bytes(&bytes, "bomb.png") {
        Err(DecodeError::TooLarge {
            width: 100_000,
            height: 100_000,
            ..
        }) => {}
        other => panic!("expected TooLarge, got {other:?}"),
    }
}

#[test]
fn empty_garbage_and_truncated_data_are_errors_not_panics() {
    assert!(matches!(
        decode::from_bytes(&[], "empty"),
        Err(DecodeError::Format { .. })
    ));
    assert!(matches!(
        decode::from_bytes(b"hello, this is not an image", "t.txt"),
        Err(DecodeError::Format { .. })
    ));
    let good = png(&pattern(64 * 64 * 3), 64, 64, ExtendedColorType::Rgb8);
    for cut in [8, 20, 33, good.len() / 2, good.len() - 13] {
        assert!(
            decode::from_bytes(&good[..cut], "cut.png").is_err(),
            "PNG cut at {cut} decoded"
        );
    }
    let jpg = jpeg(&pattern(64 * 64 * 3), 64, 64, ExtendedColorType::Rgb8);
    for cut in [2, 4, 100, 300] {
        assert!(
            decode::from_bytes(&jpg[..cut], "cut.jpg").is_err(),
            "JPEG cut at {cut} decoded"
        );
    }
    // Cut inside the entropy-coded data: an error or an image of the header's size, never a panic.
    for cut in [jpg.len() / 2, jpg.len() - 2] {
        if let Ok(img) = decode::from_bytes(&jpg[..cut], "cut.jpg") {
            assert_eq!(img.dim(), (3, 64, 64));
        }
    }
    // A zero-byte file on disk.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("zero.jpg");
    std::fs::write(&p, b"").unwrap();
    assert!(matches!(decode::load(&p), Err(DecodeError::Format { .. })));
}
