//! Writing a camera-rolled copy of a real VOT sequence or dataset ([`roll_sequence`],
//! [`roll_dataset`]): turned frames, turned ground truth, `sequence`, `SOURCE.txt`, all or nothing.

use super::FrameFormat;
use super::roll::{FrameTurn, RollSpec};
use super::vot::{NO_REGION, encode_frame, polygon_line};
use crate::eval::dataset::{DatasetError, Sequence, sequence_dirs};
use crate::eval::region::Region;
use crate::imaging::decode::{DecodeError, load};
use std::path::{Path, PathBuf};

/// What to roll and how to write it.
#[derive(Debug, Clone, PartialEq)]
pub struct RollJob {
    pub spec: RollSpec,
    /// Angle at frame 0 added to the schedule, degrees.
    pub start_deg: f64,
    pub format: FrameFormat,
    /// JPEG quality (1..=100).
    pub jpeg_quality: u8,
    /// Keep only the first `n` frames.
    pub frames: Option<usize>,
}

impl RollJob {
    /// Roll angle of frame `t`, radians (positive: +x towards +y).
    pub fn angle(&self, t: usize) -> f64 {
        (self.start_deg + self.spec.angle_deg(t)).to_radians()
    }

    /// The roll as a `SOURCE.txt` phrase: `steady:1` or `steady:1 from 10°`.
    fn label(&self) -> String {
        if self.start_deg == 0.0 {
            self.spec.to_string()
        } else {
            format!("{} from {}°", self.spec, self.start_deg)
        }
    }
}

/// Why a rolled copy could not be written (nothing is left at the output path).
#[derive(Debug, thiserror::Error)]
pub enum RollError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{0} already exists; remove it or choose another output folder")]
    Exists(String),
    #[error("{path}: frame {frame} is {got_w}×{got_h}, the sequence is {w}×{h}")]
    FrameSize {
        path: String,
        frame: usize,
        got_w: usize,
        got_h: usize,
        w: usize,
        h: usize,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RollError + '_ {
    move |source| RollError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Writes the rolled copy of the sequence at `src` into the new folder `out`; returns the number
/// of frames written.
pub fn roll_sequence(src: &Path, out: &Path, job: &RollJob) -> Result<usize, RollError> {
    let seq = Sequence::load(src)?;
    let name = folder_name(out);
    atomically(out, |tmp| write_rolled(&seq, tmp, &name, job))
}

/// Writes `out/<seq>_roll/…` for every sequence of the dataset at `src` and `out/list.txt`;
/// returns the sequence names written.
pub fn roll_dataset(src: &Path, out: &Path, job: &RollJob) -> Result<Vec<String>, RollError> {
    let dirs = sequence_dirs(src)?;
    atomically(out, |tmp| {
        let mut names = Vec::with_capacity(dirs.len());
        for dir in &dirs {
            let seq = Sequence::load(dir)?;
            let name = format!("{}_roll", seq.name);
            let n = write_rolled(&seq, &tmp.join(&name), &name, job)?;
            eprintln!("rolled {} ({n} frames)", seq.name);
            names.push(name);
        }
        let list = tmp.join("list.txt");
        std::fs::write(&list, names.join("\n") + "\n").map_err(io_err(&list))?;
        Ok(names)
    })
}

/// Runs `write` on a fresh `<out>.tmp-<pid>` folder and renames it to `out` on success; removes
/// it on failure. Refuses an existing `out`.
fn atomically<T>(
    out: &Path,
    write: impl FnOnce(&Path) -> Result<T, RollError>,
) -> Result<T, RollError> {
    if out.exists() {
        return Err(RollError::Exists(out.display().to_string()));
    }
    let mut tmp = out.as_os_str().to_owned();
    tmp.push(format!(".tmp-{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(io_err(parent))?;
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let result = std::fs::create_dir(&tmp)
        .map_err(io_err(&tmp))
        .and_then(|_| write(&tmp))
        .and_then(|v| std::fs::rename(&tmp, out).map(|_| v).map_err(io_err(out)));
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

/// Writes the rolled `seq` (its first `job.frames`) in VOT layout into `dir`, named `name`.
fn write_rolled(seq: &Sequence, dir: &Path, name: &str, job: &RollJob) -> Result<usize, RollError> {
    use rayon::prelude::*;
    let n = job.frames.map_or(seq.len(), |k| k.min(seq.len()));
    let (w, h) = (seq.size.0 as usize, seq.size.1 as usize);
    let ext = job.format.extension();
    let colour = dir.join("color");
    std::fs::create_dir_all(&colour).map_err(io_err(&colour))?;
    (0..n).into_par_iter().try_for_each(|t| {
        let path = colour.join(format!("{:08}.{ext}", t + 1));
        roll_frame(seq, t, &path, job)
    })?;
    let gt: String = (0..n)
        .map(|t| turned_region(&seq.groundtruth[t], &FrameTurn::new(w, h, job.angle(t))) + "\n")
        .collect();
    let side = FrameTurn::new(w, h, 0.0).side;
    let files = [
        ("groundtruth.txt", gt),
        ("sequence", metadata(seq, name, ext, side, n)),
        ("SOURCE.txt", source_note(seq, job, side, n)),
    ];
    for (file, text) in files {
        let path = dir.join(file);
        std::fs::write(&path, text).map_err(io_err(&path))?;
    }
    Ok(n)
}

/// Decodes frame `t` of `seq`, turns it and encodes it to `path`.
fn roll_frame(seq: &Sequence, t: usize, path: &Path, job: &RollJob) -> Result<(), RollError> {
    let img = load(&seq.frames[t])?;
    let (_, fh, fw) = img.dim();
    let (w, h) = (seq.size.0 as usize, seq.size.1 as usize);
    if (fw, fh) != (w, h) {
        return Err(RollError::FrameSize {
            path: seq.frames[t].display().to_string(),
            frame: t + 1,
            got_w: fw,
            got_h: fh,
            w,
            h,
        });
    }
    let turned = FrameTurn::new(w, h, job.angle(t)).frame(&img);
    encode_frame(path, &turned, job.format, job.jpeg_quality).map_err(io_err(path))
}

/// The ground-truth line of `region` turned with its frame: a polygon (a rectangle's libtrax
/// corners, a polygon's points), or [`NO_REGION`] for a frame without annotation.
fn turned_region(region: &Region, turn: &FrameTurn) -> String {
    let points = match region {
        Region::Rect(r) => r.to_polygon(),
        Region::Polygon(p) => p.clone(),
        Region::Mask(_) | Region::Special(_) => return NO_REGION.to_string(),
    };
    let turned: Vec<_> = points.into_iter().map(|p| turn.point(p)).collect();
    polygon_line(&turned, 6)
}

/// The VOT `sequence` file of the rolled copy (fps kept from the source, else 30).
fn metadata(seq: &Sequence, name: &str, ext: &str, side: usize, n: usize) -> String {
    let fps = std::fs::read_to_string(seq.dir.join("sequence"))
        .ok()
        .and_then(|text| {
            text.lines()
                .filter_map(|l| l.split_once('='))
                .find(|(k, _)| k.trim() == "fps")
                .and_then(|(_, v)| v.trim().parse::<u32>().ok())
        })
        .unwrap_or(30);
    format!(
        "channels.color=color/%08d.{ext}\nfps={fps}\nformat=default\nname={name}\nwidth={side}\nheight={side}\nlength={n}\n"
    )
}

/// `SOURCE.txt`: the roll applied, then the source's own `SOURCE.txt` if it has one.
fn source_note(seq: &Sequence, job: &RollJob, side: usize, n: usize) -> String {
    let original = std::fs::read_to_string(seq.dir.join("SOURCE.txt"))
        .unwrap_or_else(|_| "(none)\n".to_string());
    let kept = if n < seq.len() {
        format!(", first {n} of {} frames", seq.len())
    } else {
        String::new()
    };
    format!(
        "camera roll {} of {}; original SOURCE.txt follows\n\
         (frames padded to a {side}×{side} square with their mean colour and turned about the \
         centre by θ(t), t counted from 0, positive from +x towards +y{kept})\n\n{original}",
        job.label(),
        seq.name,
    )
}

fn folder_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "rolled".to_string())
}
