//! Writing a [`SynthSequence`] to disk in VOT layout: encoded frames, ground truth, the
//! `sequence` file and the occlusion tags.

use super::{FrameFormat, SynthSequence};
use std::io::Write;
use std::path::Path;

impl SynthSequence {
    /// Writes the sequence in VOT layout into `dir` (created if missing):
    /// `color/00000001.<ext>` …, `groundtruth.txt` (one `x1,y1,…,x4,y4` polygon per frame, `%.4f`),
    /// `sequence` (channels, fps, format, name, width, height, length) and, with an occluder,
    /// `occlusion.tag` (`1` on frames where more than 10 % of the target is hidden, else `0`).
    pub fn write_vot(&self, dir: &Path) -> std::io::Result<()> {
        use rayon::prelude::*;
        let ext = self.cfg.format.extension();
        let colour = dir.join("color");
        std::fs::create_dir_all(&colour)?;
        (0..self.len())
            .into_par_iter()
            .try_for_each(|t| self.write_frame(&colour.join(format!("{:08}.{ext}", t + 1)), t))?;
        let mut gt = String::with_capacity(self.len() * 80);
        for t in 0..self.len() {
            let line: Vec<String> = self
                .truth(t)
                .corners()
                .iter()
                .flat_map(|p| [format!("{:.4}", p.x), format!("{:.4}", p.y)])
                .collect();
            gt.push_str(&line.join(","));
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

    /// Encodes frame `t` to `path` in the configured format.
    fn write_frame(&self, path: &Path, t: usize) -> std::io::Result<()> {
        use image::ImageEncoder;
        let f = self.frame(t);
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
        let res = match self.cfg.format {
            FrameFormat::Jpg => {
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, self.cfg.jpeg_quality)
                    .write_image(&buf, w as u32, h as u32, colour)
            }
            FrameFormat::Png => image::codecs::png::PngEncoder::new(&mut out)
                .write_image(&buf, w as u32, h as u32, colour),
        };
        res.map_err(std::io::Error::other)?;
        out.flush()
    }
}
