//! Video files as frame sources: `ffprobe` reads the size, frame rate and frame count, and an
//! `ffmpeg` child process pipes every frame as raw RGB (`-f rawvideo -pix_fmt rgb24`), in order.
//!
//! Frames are passed through as stored (`-fps_mode passthrough`, no rotation by container
//! metadata), so frame `i` here is the `i`-th decoded picture of the first video stream.

use super::Planar;
use super::decode::{self, MAX_PIXELS, MAX_SIDE};
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::thread::JoinHandle;

/// Why a video could not be read.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("{tool} not found ({reason}); install FFmpeg (Debian: apt-get install ffmpeg)")]
    Missing { tool: &'static str, reason: String },
    #[error("cannot read video {path}: {reason}")]
    Unreadable { path: String, reason: String },
    #[error("video {path} ended after {got} of {expected} frames: {reason}")]
    EndedEarly {
        path: String,
        got: usize,
        expected: usize,
        reason: String,
    },
    #[error(
        "video {path}: frame {wanted} was asked for after frame {next}; video frames are read in order"
    )]
    Backwards {
        path: String,
        wanted: usize,
        next: usize,
    },
}

/// What `ffprobe` says of the first video stream.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoInfo {
    /// The file.
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Frames per second (the stream's average rate; `None` when the file does not say).
    pub fps: Option<f64>,
    /// Number of frames: the container's count where it keeps one (MP4), else the packets of
    /// the stream counted by demuxing (without decoding).
    pub frames: usize,
}

/// Reads size, frame rate and frame count of `path`'s first video stream.
pub fn probe(path: &Path) -> Result<VideoInfo, VideoError> {
    let name = path.display().to_string();
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_packets"])
        .args([
            "-show_entries",
            "stream=width,height,avg_frame_rate,nb_frames,nb_read_packets",
        ])
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| missing("ffprobe", e))?;
    let unreadable = |reason: String| VideoError::Unreadable {
        path: name.clone(),
        reason,
    };
    if !out.status.success() {
        return Err(unreadable(last_line(&out.stderr)));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let field = |key: &str| {
        text.lines()
            .filter_map(|l| l.split_once('='))
            .find(|(k, _)| k.trim() == key)
            .map(|(_, v)| v.trim().to_string())
    };
    let number = |key: &str| -> Result<u64, VideoError> {
        field(key)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| unreadable(format!("no video stream with a known {key}")))
    };
    let (width, height) = (number("width")?, number("height")?);
    if width == 0 || height == 0 || width > MAX_SIDE as u64 || height > MAX_SIDE as u64 {
        return Err(unreadable(format!(
            "frame size {width}×{height} is outside 1..={MAX_SIDE} per side"
        )));
    }
    if width * height > MAX_PIXELS {
        return Err(unreadable(format!(
            "frame size {width}×{height} is above {MAX_PIXELS} pixels"
        )));
    }
    // The container's own count when it has one (MP4), so that a cut file shows as cut; else
    // the packets the demuxer found (Matroska, raw streams).
    let frames = match number("nb_frames") {
        Ok(n) if n > 0 => n,
        _ => number("nb_read_packets")?,
    } as usize;
    if frames == 0 {
        return Err(unreadable("the video stream has no frames".into()));
    }
    Ok(VideoInfo {
        path: path.to_path_buf(),
        width: width as u32,
        height: height as u32,
        fps: field("avg_frame_rate").and_then(|r| rate(&r)),
        frames,
    })
}

/// `num/den` (or a plain number) as frames per second; `None` for `0/0` and the like.
fn rate(text: &str) -> Option<f64> {
    let v = match text.split_once('/') {
        Some((n, d)) => n.trim().parse::<f64>().ok()? / d.trim().parse::<f64>().ok()?,
        None => text.trim().parse().ok()?,
    };
    (v.is_finite() && v > 0.0).then_some(v)
}

fn missing(tool: &'static str, e: std::io::Error) -> VideoError {
    VideoError::Missing {
        tool,
        reason: e.to_string(),
    }
}

fn last_line(stderr: &[u8]) -> String {
    String::from_utf8_lossy(stderr)
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("ffmpeg failed without a message")
        .trim()
        .to_string()
}

/// The frames of a video, decoded by an `ffmpeg` child process and read in order.
pub struct VideoReader {
    info: VideoInfo,
    child: Child,
    stdout: BufReader<ChildStdout>,
    stderr: Option<JoinHandle<Vec<u8>>>,
    rgb: Vec<u8>,
    next: usize,
}

impl VideoReader {
    /// Probes `path` and starts decoding it.
    pub fn open(path: &Path) -> Result<Self, VideoError> {
        let info = probe(path)?;
        let mut child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-noautorotate", "-i"])
            .arg(path)
            .args(["-map", "0:v:0", "-fps_mode", "passthrough"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| missing("ffmpeg", e))?;
        let (Some(stdout), Some(mut err)) = (child.stdout.take(), child.stderr.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(VideoError::Unreadable {
                path: path.display().to_string(),
                reason: "ffmpeg's output pipes could not be opened".into(),
            });
        };
        // Drained on its own thread so that a chatty ffmpeg never blocks on a full pipe.
        let stderr = std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = err.read_to_end(&mut buf);
            buf
        });
        let frame_bytes = info.width as usize * info.height as usize * 3;
        Ok(Self {
            info,
            child,
            stdout: BufReader::with_capacity(frame_bytes.min(1 << 22), stdout),
            stderr: Some(stderr),
            rgb: vec![0; frame_bytes],
            next: 0,
        })
    }

    /// Size, rate and length of the video.
    pub fn info(&self) -> &VideoInfo {
        &self.info
    }

    /// The next frame as interleaved 8-bit RGB, `height × width × 3`; `None` after the last one.
    /// A stream that stops before the probed frame count, or inside a frame, is
    /// [`VideoError::EndedEarly`].
    pub fn next_rgb(&mut self) -> Result<Option<&[u8]>, VideoError> {
        let mut filled = 0;
        while filled < self.rgb.len() {
            match self.stdout.read(&mut self.rgb[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.ended(e.to_string())),
            }
        }
        if filled == self.rgb.len() {
            self.next += 1;
            return Ok(Some(&self.rgb));
        }
        let status = self.child.wait();
        let stderr = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        let failed = !matches!(status, Ok(s) if s.success());
        if filled > 0 || failed || self.next < self.info.frames {
            let reason = if filled > 0 {
                format!(
                    "the last frame is cut short ({filled} of {} bytes)",
                    self.rgb.len()
                )
            } else if failed {
                last_line(&stderr)
            } else {
                "the stream holds fewer frames than its container announced".into()
            };
            return Err(self.ended(reason));
        }
        Ok(None)
    }

    fn ended(&self, reason: String) -> VideoError {
        VideoError::EndedEarly {
            path: self.info.path.display().to_string(),
            got: self.next,
            expected: self.info.frames,
            reason,
        }
    }

    /// Frame `index` (0-based) as interleaved 8-bit RGB. Frames between the last one read and
    /// `index` are skipped; going back is [`VideoError::Backwards`].
    pub fn frame_rgb(&mut self, index: usize) -> Result<&[u8], VideoError> {
        if index + 1 < self.next {
            return Err(VideoError::Backwards {
                path: self.info.path.display().to_string(),
                wanted: index,
                next: self.next,
            });
        }
        while self.next <= index {
            if self.next_rgb()?.is_none() {
                return Err(self.ended(format!("frame {index} does not exist")));
            }
        }
        Ok(&self.rgb)
    }

    /// Frame `index` (0-based, read as [`Self::frame_rgb`] does) as a [`Planar`] RGB frame, with
    /// the values decoding the same pixels from an image file gives.
    pub fn frame(&mut self, index: usize) -> Result<Planar, VideoError> {
        let (w, h) = (self.info.width as usize, self.info.height as usize);
        let rgb = self.frame_rgb(index)?;
        ndarray::ArrayView3::from_shape((h, w, 3), rgb)
            .ok()
            .and_then(decode::from_hwc)
            .ok_or_else(|| self.ended("frame buffer of the wrong size".into()))
    }
}

impl Drop for VideoReader {
    /// Stops a decoder that is still running (a run that ended before the last frame).
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
