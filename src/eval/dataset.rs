//! Sequences and datasets on disk: the VOT layout (`color/%08d.jpg` or the `sequence` file's
//! `channels.color`, `groundtruth.txt`, `list.txt`) and the OTB layout (`img/%04d.jpg`,
//! `groundtruth_rect.txt`, comma, tab or space separated); a video file with one initial region
//! ([`Sequence::from_video`]).

use super::region::{Region, RegionError};
use crate::imaging::video::VideoInfo;
use std::path::{Path, PathBuf};

/// Why a sequence or dataset could not be read.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {source}")]
    Region {
        path: String,
        line: usize,
        source: RegionError,
    },
    #[error("{0} is neither a sequence (groundtruth.txt or groundtruth_rect.txt) nor a dataset")]
    NotASequence(String),
    #[error("{path}: {reason}")]
    Invalid { path: String, reason: String },
}

/// One annotated image sequence.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Directory name.
    pub name: String,
    /// Its directory.
    pub dir: PathBuf,
    /// One image per frame.
    pub frames: Vec<PathBuf>,
    /// One region per frame; [`Region::Special`]`(0)` where not annotated.
    pub groundtruth: Vec<Region>,
    /// Image size `(width, height)`, the bounds of the overlap computation.
    pub size: (u32, u32),
}

impl Sequence {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True for a sequence without frames (never produced by [`Sequence::load`]).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Reads a sequence directory in VOT or OTB layout.
    pub fn load(dir: &Path) -> Result<Self, DatasetError> {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| dir.display().to_string());
        if dir.join("groundtruth.txt").is_file() {
            Self::load_vot(dir, name)
        } else if let Some(gt) = otb_groundtruth(dir) {
            Self::load_otb(dir, name, &gt)
        } else {
            Err(DatasetError::NotASequence(dir.display().to_string()))
        }
    }

    /// A video as a sequence annotated only on `init_frame` (0-based) with `init`. There are no
    /// image files: `frames` name the frames `clip.mp4#N` (1-based) for messages, and the pixels
    /// come from [`crate::imaging::video::VideoReader`].
    pub fn from_video(
        info: &VideoInfo,
        init: Region,
        init_frame: usize,
    ) -> Result<Self, DatasetError> {
        let path = &info.path;
        if init_frame >= info.frames {
            return Err(invalid(
                path,
                format!(
                    "initial frame {init_frame} is past the last frame ({} frames, counted from 0)",
                    info.frames
                ),
            ));
        }
        if init.to_rotated().is_err() {
            return Err(invalid(
                path,
                format!("the initial region '{}' has no area", init.to_text()),
            ));
        }
        let name = path
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        let frames = (1..=info.frames)
            .map(|i| PathBuf::from(format!("{}#{i}", path.display())))
            .collect();
        let mut groundtruth = vec![Region::Special(Region::UNKNOWN); info.frames];
        groundtruth[init_frame] = init;
        Self::finish(name, path, frames, groundtruth, (info.width, info.height))
    }

    fn load_vot(dir: &Path, name: String) -> Result<Self, DatasetError> {
        let groundtruth = read_groundtruth(&dir.join("groundtruth.txt"))?;
        let meta = read_metadata(&dir.join("sequence"))?;
        let pattern = match meta.iter().find(|(k, _)| k == "channels.color") {
            Some((_, v)) => v.clone(),
            None if dir.join("color").is_dir() => "color/%08d.jpg".to_string(),
            None => "%08d.jpg".to_string(),
        };
        let mut frames = Vec::with_capacity(groundtruth.len());
        for i in 1..=groundtruth.len() {
            frames.push(find_frame(dir, &pattern, i)?);
        }
        let size = match (meta_u32(&meta, "width"), meta_u32(&meta, "height")) {
            (Some(w), Some(h)) => (w, h),
            _ => image_size(&frames)?,
        };
        Self::finish(name, dir, frames, groundtruth, size)
    }

    fn load_otb(dir: &Path, name: String, gt: &Path) -> Result<Self, DatasetError> {
        let groundtruth = read_groundtruth(gt)?;
        let img = dir.join("img");
        let entries = std::fs::read_dir(&img).map_err(|source| io(&img, source))?;
        // OTB sequences may start at a frame other than 1: use the lowest numbered image.
        let mut numbered: Vec<(usize, PathBuf)> = Vec::new();
        for e in entries {
            let p = e.map_err(|source| io(&img, source))?.path();
            let stem = p
                .file_stem()
                .and_then(|s| s.to_str())
                .and_then(|s| s.parse::<usize>().ok());
            let ext = p
                .extension()
                .and_then(|s| s.to_str())
                .map(|s| s.to_ascii_lowercase());
            if let (Some(n), Some("jpg" | "jpeg" | "png")) = (stem, ext.as_deref()) {
                numbered.push((n, p));
            }
        }
        numbered.sort();
        let first = numbered.first().map(|f| f.0).unwrap_or(1);
        let mut frames = Vec::with_capacity(groundtruth.len());
        for (k, (n, p)) in numbered.into_iter().enumerate().take(groundtruth.len()) {
            if n != first + k {
                return Err(invalid(&img, format!("frame {} is missing", first + k)));
            }
            frames.push(p);
        }
        if frames.len() < groundtruth.len() {
            return Err(invalid(
                &img,
                format!(
                    "{} images for {} ground-truth lines",
                    frames.len(),
                    groundtruth.len()
                ),
            ));
        }
        let size = image_size(&frames)?;
        Self::finish(name, dir, frames, groundtruth, size)
    }

    fn finish(
        name: String,
        dir: &Path,
        frames: Vec<PathBuf>,
        groundtruth: Vec<Region>,
        size: (u32, u32),
    ) -> Result<Self, DatasetError> {
        if frames.is_empty() {
            return Err(invalid(dir, "no annotated frames".into()));
        }
        Ok(Self {
            name,
            dir: dir.to_path_buf(),
            frames,
            groundtruth,
            size,
        })
    }
}

fn io(path: &Path, source: std::io::Error) -> DatasetError {
    DatasetError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn invalid(path: &Path, reason: String) -> DatasetError {
    DatasetError::Invalid {
        path: path.display().to_string(),
        reason,
    }
}

fn otb_groundtruth(dir: &Path) -> Option<PathBuf> {
    ["groundtruth_rect.txt", "groundtruth_rect.1.txt"]
        .iter()
        .map(|n| dir.join(n))
        .find(|p| p.is_file())
}

/// Reads a region file, one region per line; trailing blank lines are ignored.
pub fn read_groundtruth(path: &Path) -> Result<Vec<Region>, DatasetError> {
    read_regions(path)
}

/// Reads a file of regions (ground truth or results), one per line.
pub fn read_regions(path: &Path) -> Result<Vec<Region>, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(|source| io(path, source))?;
    let lines: Vec<&str> = text.trim_end().lines().collect();
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            super::region::parse_line(l).map_err(|source| DatasetError::Region {
                path: path.display().to_string(),
                line: i + 1,
                source,
            })
        })
        .collect()
}

/// `key=value` lines of a VOT `sequence` file; a missing file gives no entries.
fn read_metadata(path: &Path) -> Result<Vec<(String, String)>, DatasetError> {
    if !path.is_file() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(|source| io(path, source))?;
    Ok(text
        .lines()
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect())
}

fn meta_u32(meta: &[(String, String)], key: &str) -> Option<u32> {
    meta.iter()
        .find(|(k, _)| k == key)
        .and_then(|(_, v)| v.parse().ok())
}

/// Expands a printf-style `%0Nd` / `%d` pattern with the frame number.
fn expand(pattern: &str, n: usize) -> Option<String> {
    let start = pattern.find('%')?;
    let rest = &pattern[start + 1..];
    let end = rest.find('d')?;
    let spec = &rest[..end];
    let width: usize = if spec.is_empty() {
        0
    } else {
        spec.trim_start_matches('0').parse().ok().or(Some(0))?
    };
    if !spec.chars().all(|c| c.is_ascii_digit()) {
        return None;
    }
    Some(format!(
        "{}{:0width$}{}",
        &pattern[..start],
        n,
        &rest[end + 1..],
        width = width
    ))
}

fn find_frame(dir: &Path, pattern: &str, n: usize) -> Result<PathBuf, DatasetError> {
    let rel =
        expand(pattern, n).ok_or_else(|| invalid(dir, format!("bad frame pattern '{pattern}'")))?;
    let p = dir.join(&rel);
    if p.is_file() {
        return Ok(p);
    }
    // VOT sequences may store PNG frames under a `.jpg` pattern's name and vice versa.
    for ext in ["jpg", "png", "jpeg"] {
        let alt = p.with_extension(ext);
        if alt.is_file() {
            return Ok(alt);
        }
    }
    Err(invalid(dir, format!("frame {n} ({rel}) is missing")))
}

fn image_size(frames: &[PathBuf]) -> Result<(u32, u32), DatasetError> {
    let first = frames
        .first()
        .ok_or_else(|| invalid(Path::new("."), "no frames".into()))?;
    image::image_dimensions(first)
        .map_err(|e| invalid(first, format!("cannot read image size: {e}")))
}

/// True when `dir` looks like a single sequence.
pub fn is_sequence(dir: &Path) -> bool {
    dir.join("groundtruth.txt").is_file() || otb_groundtruth(dir).is_some()
}

/// The sequence directories of `path`: the path itself if it is a sequence, the entries of its
/// `list.txt`, or else its sub-directories that are sequences; sorted by name (list order for
/// `list.txt`).
pub fn sequence_dirs(path: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    if is_sequence(path) {
        return Ok(vec![path.to_path_buf()]);
    }
    let list = path.join("list.txt");
    if list.is_file() {
        let text = std::fs::read_to_string(&list).map_err(|source| io(&list, source))?;
        return Ok(text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(|l| path.join(l))
            .collect());
    }
    let entries = std::fs::read_dir(path).map_err(|source| io(path, source))?;
    let mut dirs = Vec::new();
    for e in entries {
        let p = e.map_err(|source| io(path, source))?.path();
        if p.is_dir() && is_sequence(&p) {
            dirs.push(p);
        }
    }
    if dirs.is_empty() {
        return Err(DatasetError::NotASequence(path.display().to_string()));
    }
    dirs.sort();
    Ok(dirs)
}

/// Loads every sequence of a sequence or dataset path.
pub fn load(path: &Path) -> Result<Vec<Sequence>, DatasetError> {
    sequence_dirs(path)?
        .iter()
        .map(|d| Sequence::load(d))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expands_printf_patterns() {
        assert_eq!(
            expand("color/%08d.jpg", 3).as_deref(),
            Some("color/00000003.jpg")
        );
        assert_eq!(expand("img/%04d.png", 12).as_deref(), Some("img/0012.png"));
        assert_eq!(expand("%d.jpg", 7).as_deref(), Some("7.jpg"));
        assert_eq!(expand("frames.jpg", 7), None);
        assert_eq!(expand("%x.jpg", 7), None);
    }
}
