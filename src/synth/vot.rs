//! Writing a [`SynthSequence`] to disk in VOT layout: encoded frames, ground truth, the
//! `sequence` file and the occlusion tags; the frame encoder and line formats the roll shares.

use super::{FrameFormat, SynthSequence};
use crate::geometry::Point;
use crate::imaging::Planar;
use std::io::Write;
use std::path::Path;

/// The ground-truth line of a frame without annotation (the target is not in view), as the
/// shared datasets write it; [`crate::eval::region::parse_line`] reads it as "not annotated".
pub const NO_REGION: &str = "nan,nan,nan,nan";

impl SynthSequence {
    /// Writes the sequence in VOT layout into `dir` (created if missing):
    /// `color/00000001.<ext>` …, `groundtruth.txt` (one `x1,y1,…,x4,y4` polygon per frame, `%.4f`,
    /// or [`NO_REGION`] where the target is entirely outside the frame),
    /// `sequence` (channels, fps, format, name, width, height, length) and, with an occluder,
    /// `occlusion.tag` (`1` on frames where more than 10 % of the target is hidden, else `0`).
    pub fn write_vot(&self, dir: &Path) -> std::io::Result<()> {
        use rayon::prelude::*;
        let ext = self.cfg.format.extension();
        let colour = dir.join("color");
        std::fs::create_dir_all(&colour)?;
        (0..self.len()).into_par_iter().try_for_each(|t| {
            let path = colour.join(format!("{:08}.{ext}", t + 1));
            encode_frame(
                &path,
                &self.frame(t),
                self.cfg.format,
                self.cfg.jpeg_quality,
            )
        })?;
        let mut gt = String::with_capacity(self.len() * 80);
        for t in 0..self.len() {
            match self.annotation(t) {
                Some(r) => gt.push_str(&polygon_line(&r.corners(), 4)),
                None => gt.push_str(NO_REGION),
            }
            gt.push('\n');
        }
        std::fs::write(dir.join("groundtruth.txt"), gt)?;
        let meta = format!(
            "channels.color=color/%08d.{ext}\nfps={}\nformat=default\nname={}\nwidth={}\nheight={}\nlength={}\n",
            self.cfg.fps,
            self.cfg.name,
            self.cfg.width,
            self.cfg.height,
            self.len()
        );
        std::fs::write(dir.join("sequence"), meta)?;
        if self.cfg.occlusion.is_some() {
            let tags: String = (0..self.len())
                .map(|t| {
                    if self.occluded_fraction(t) > 0.1 {
                        "1\n"
                    } else {
                        "0\n"
                    }
                })
                .collect();
            std::fs::write(dir.join("occlusion.tag"), tags)?;
        }
        Ok(())
    }
}

/// `x1,y1,x2,y2,…` with `decimals` digits after the point.
pub(super) fn polygon_line(points: &[Point], decimals: usize) -> String {
    let fields: Vec<String> = points
        .iter()
        .flat_map(|p| [format!("{:.decimals$}", p.x), format!("{:.decimals$}", p.y)])
        .collect();
    fields.join(",")
}

/// Encodes a frame (`(1 or 3, H, W)`, integer values in `0..=255`) to `path` as `format`.
pub(super) fn encode_frame(
    path: &Path,
    f: &Planar,
    format: FrameFormat,
    jpeg_quality: u8,
) -> std::io::Result<()> {
    use image::ImageEncoder;
    let (ch, h, w) = f.dim();
    let mut buf = vec![0u8; ch * h * w];
    for i in 0..h {
        for j in 0..w {
            for k in 0..ch {
                buf[(i * w + j) * ch + k] = f[[k, i, j]] as u8;
            }
        }
    }
    let colour = if ch == 1 {
        image::ExtendedColorType::L8
    } else {
        image::ExtendedColorType::Rgb8
    };
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    let res = match format {
        FrameFormat::Jpg => {
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, jpeg_quality)
                .write_image(&buf, w as u32, h as u32, colour)
        }
        FrameFormat::Png => image::codecs::png::PngEncoder::new(&mut out)
            .write_image(&buf, w as u32, h as u32, colour),
    };
    res.map_err(std::io::Error::other)?;
    out.flush()
}
