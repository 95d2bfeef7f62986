//! Decodable but damaged frames: a JPEG cut short still decodes (what is there) and one warning
//! names the file and the problem; a whole JPEG, with or without trailing bytes, gives none.

use image::{ExtendedColorType, ImageEncoder};
use rotrack::imaging::decode;
use std::io::Write;
use std::sync::{Arc, Mutex};

fn jpeg(w: u32, h: u32) -> Vec<u8> {
    let raw: Vec<u8> = (0..w * h * 3)
        .map(|i| ((i * 37 + i / 11) % 256) as u8)
        .collect();
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
        .write_image(&raw, w, h, ExtendedColorType::Rgb8)
        .unwrap();
    out
}

/// A log sink shared with the subscriber.
#[derive(Clone, Default)]
struct Sink(Arc<Mutex<Vec<u8>>>);

impl Write for Sink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Runs `f` with warnings captured; returns its value and the log text.
fn logged<T>(f: impl FnOnce() -> T) -> (T, String) {
    let sink = Sink::default();
    let writer = sink.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .with_max_level(tracing::Level::WARN)
        .finish();
    let out = tracing::subscriber::with_default(subscriber, f);
    let text = String::from_utf8_lossy(&sink.0.lock().unwrap()).into_owned();
    (out, text)
}

#[test]
fn truncated_jpeg_decodes_with_one_warning_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let whole = jpeg(96, 64);
    let path = dir.path().join("00000004.jpg");
    std::fs::write(&path, &whole[..whole.len() / 3]).unwrap();
    let (img, log) = logged(|| decode::load(&path));
    let img = img.expect("a truncated JPEG still decodes");
    assert_eq!(img.dim(), (3, 64, 96));
    assert_eq!(log.matches("WARN").count(), 1, "{log}");
    assert!(log.contains(&path.display().to_string()), "{log}");
    assert!(log.contains("premature end of data"), "{log}");
}

#[test]
fn whole_jpeg_gives_no_warning_even_with_a_trailer() {
    let mut bytes = jpeg(40, 30);
    let (img, log) = logged(|| decode::from_bytes(&bytes, "whole.jpg"));
    assert!(img.is_ok());
    assert!(log.is_empty(), "{log}");
    assert_eq!(decode::jpeg_damage(&bytes), None);
    // Data after the end marker (camera trailers, motion photos) is not damage.
    bytes.extend_from_slice(b"trailer without an end marker");
    assert_eq!(decode::jpeg_damage(&bytes), None);
}

#[test]
fn damage_is_found_wherever_the_cut_falls_in_the_scan() {
    let whole = jpeg(48, 32);
    // The entropy-coded data starts after the headers; every cut inside it lacks the end marker.
    for cut in (whole.len() / 2..whole.len() - 1).step_by(7) {
        let problem = decode::jpeg_damage(&whole[..cut]).unwrap_or_default();
        assert!(problem.contains("premature end of data"), "cut at {cut}");
    }
}
