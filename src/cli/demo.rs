//! `rotrack demo`: tracks a synthetic rotating sequence (or a given one, or a video file from
//! `--init`), prints the score and draws ground truth (green) and tracker output (red) into an
//! animated GIF, a PNG contact sheet or an MP4.

use super::track::{VideoStart, params, video_summary};
use crate::eval::experiment::{self, ExperimentConfig, Mode, Trajectory};
use crate::eval::metrics::{self, OnePass};
use crate::eval::results::{self, RunInfo};
use crate::eval::{Region, Sequence, dataset, video};
use crate::imaging::video::VideoReader;
use crate::synth::{self, SynthConfig};
use crate::tracking;
use anyhow::{Context, bail};
use image::{Rgb, RgbImage, RgbaImage};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// Picture format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Picture {
    /// Animated GIF of the whole sequence.
    Gif,
    /// PNG contact sheet of 12 evenly spaced frames.
    Png,
    /// H.264 MP4 of every frame at the source's frame rate (encoded by ffmpeg).
    Mp4,
}

/// Arguments of `rotrack demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// A sequence directory (VOT or OTB layout) or a video file; default: a generated rotating
    /// sequence.
    pub path: Option<PathBuf>,
    /// Parameter preset.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Override a parameter: `--set key=value` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output directory (generated sequence, results, picture).
    #[arg(long, default_value = "rotrack-demo")]
    pub out: PathBuf,
    /// Picture format.
    #[arg(long, value_enum, default_value = "gif")]
    pub picture: Picture,
    /// Frames of the generated sequence.
    #[arg(long)]
    pub frames: Option<usize>,
    #[command(flatten)]
    pub start: VideoStart,
}

/// Mean absolute angle difference in degrees, modulo 180° (a rectangle turned by 180° is the same).
pub fn angle_error_deg(traj: &[Region], gt: &[Region]) -> Option<f64> {
    let mut errs = Vec::new();
    for (p, g) in traj.iter().zip(gt) {
        if let (Some(a), Some(b)) = (p.to_rotated().ok(), g.to_rotated().ok()) {
            let d = (a.angle - b.angle).rem_euclid(PI);
            errs.push(d.min(PI - d).to_degrees());
        }
    }
    (!errs.is_empty()).then(|| errs.iter().sum::<f64>() / errs.len() as f64)
}

/// Runs `rotrack demo`.
pub fn run(args: DemoArgs) -> anyhow::Result<i32> {
    let p = params(&args.preset, &args.set)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    if let Some(path) = args.path.as_deref().filter(|p| p.is_file()) {
        return run_video(&args, &p, path);
    }
    if let Some(path) = &args.path {
        args.start.refuse_for_folders(path)?;
    }
    let (seq_dir, what) = match &args.path {
        Some(path) => {
            let dirs = dataset::sequence_dirs(path)?;
            if dirs.len() != 1 {
                bail!(
                    "{} holds {} sequences; give demo one sequence directory",
                    path.display(),
                    dirs.len()
                );
            }
            (dirs[0].clone(), "sequence")
        }
        None => {
            let mut cfg = SynthConfig::rotating();
            if let Some(n) = args.frames {
                cfg.frames = n;
            }
            let dir = args.out.join(&cfg.name);
            synth::generate(&cfg)
                .write_vot(&dir)
                .with_context(|| format!("writing {}", dir.display()))?;
            (dir, "synthetic rotating sequence")
        }
    };
    let seq = Sequence::load(&seq_dir)?;
    let mut tracker = tracking::build(&p)?;
    let traj = experiment::run(
        tracker.as_mut(),
        &seq,
        &ExperimentConfig::new(Mode::Ope),
        &mut |_| {},
    )?;
    let results_dir = write_results(&args, &p, &seq.name, &traj)?;

    let score = OnePass::aggregate([&metrics::one_pass_frames(
        &traj.regions,
        &seq.groundtruth,
        Some(seq.size),
    )]);
    let angle = angle_error_deg(&traj.regions, &seq.groundtruth);
    let tracker_secs: f64 = traj.tracker_time.iter().flatten().sum();
    let total_secs: f64 = traj.total_time.iter().flatten().sum();
    let picture = picture_path(&args.out, args.picture);
    let mut frame = |i: usize| -> anyhow::Result<RgbImage> {
        Ok(image::open(&seq.frames[i])
            .with_context(|| format!("reading {}", seq.frames[i].display()))?
            .to_rgb8())
    };
    draw(&seq, &traj, args.picture, &picture, None, &mut frame)?;

    println!(
        "{} '{}': {} frames {}x{}, preset {}",
        what,
        seq.name,
        seq.len(),
        seq.size.0,
        seq.size.1,
        args.preset
    );
    println!(
        "  mean IoU {:.3}   AUC {:.3}   precision@20px {:.3}   angle error {}   {:.0} fps ({:.0} fps with decoding)",
        score.mean_iou,
        score.auc,
        score.precision,
        angle
            .map(|a| format!("{a:.1}°"))
            .unwrap_or_else(|| "-".into()),
        if tracker_secs > 0.0 {
            seq.len() as f64 / tracker_secs
        } else {
            0.0
        },
        if total_secs > 0.0 {
            seq.len() as f64 / total_secs
        } else {
            0.0
        },
    );
    println!(
        "  picture: {} (green: ground truth, red: tracker)",
        picture.display()
    );
    println!("  results: {}", results_dir.display());
    Ok(0)
}

fn polygon(r: &Region) -> Option<Vec<(f64, f64)>> {
    match r {
        Region::Rect(b) => Some(vec![
            (b.x, b.y),
            (b.x + b.w - 1.0, b.y),
            (b.x + b.w - 1.0, b.y + b.h - 1.0),
            (b.x, b.y + b.h - 1.0),
        ]),
        Region::Polygon(p) => Some(p.iter().map(|q| (q.x, q.y)).collect()),
        Region::Mask(_) | Region::Special(_) => None,
    }
}

/// Draws a closed polygon with lines `thick` pixels wide.
fn draw_polygon(img: &mut RgbImage, pts: &[(f64, f64)], colour: Rgb<u8>, thick: i64) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    for k in 0..pts.len() {
        let (a, b) = (pts[k], pts[(k + 1) % pts.len()]);
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).clamp(1, 100_000);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = (
                (a.0 + (b.0 - a.0) * t).round() as i64,
                (a.1 + (b.1 - a.1) * t).round() as i64,
            );
            for dy in 0..thick {
                for dx in 0..thick {
                    let (px, py) = (x + dx - thick / 2, y + dy - thick / 2);
                    if px >= 0 && py >= 0 && px < w && py < h {
                        img.put_pixel(px as u32, py as u32, colour);
                    }
                }
            }
        }
    }
}

/// Frame `i` of a sequence as RGB (frames are asked for in increasing order).
type FrameSource<'a> = dyn FnMut(usize) -> anyhow::Result<RgbImage> + 'a;

fn annotated(
    seq: &Sequence,
    traj: &Trajectory,
    i: usize,
    frame: &mut FrameSource,
) -> anyhow::Result<RgbImage> {
    let mut img = frame(i)?;
    if let Some(g) = polygon(&seq.groundtruth[i]) {
        draw_polygon(&mut img, &g, Rgb([0, 220, 0]), 2);
    }
    if let Some(p) = polygon(&traj.regions[i]) {
        draw_polygon(&mut img, &p, Rgb([230, 0, 0]), 2);
    }
    Ok(img)
}

fn shrink(img: RgbImage, max_w: u32) -> RgbImage {
    if img.width() <= max_w {
        return img;
    }
    let h = (img.height() as u64 * max_w as u64 / img.width() as u64).max(1) as u32;
    image::imageops::resize(&img, max_w, h, image::imageops::FilterType::Triangle)
}

fn draw(
    seq: &Sequence,
    traj: &Trajectory,
    kind: Picture,
    path: &Path,
    fps: Option<f64>,
    frame: &mut FrameSource,
) -> anyhow::Result<()> {
    let n = seq.len();
    match kind {
        Picture::Mp4 => {
            let mut enc = Mp4Writer::start(path, seq.size, fps.unwrap_or(25.0))?;
            for i in 0..n {
                enc.frame(&annotated(seq, traj, i, frame)?)?;
            }
            enc.finish()?;
        }
        Picture::Gif => {
            use image::codecs::gif::{GifEncoder, Repeat};
            let stride = n.div_ceil(60).max(1);
            let file = std::fs::File::create(path)
                .with_context(|| format!("creating {}", path.display()))?;
            let mut enc = GifEncoder::new_with_speed(std::io::BufWriter::new(file), 20);
            enc.set_repeat(Repeat::Infinite)?;
            let delay = image::Delay::from_numer_denom_ms(40 * stride as u32, 1);
            for i in (0..n).step_by(stride) {
                let img: RgbaImage =
                    image::DynamicImage::ImageRgb8(shrink(annotated(seq, traj, i, frame)?, 480))
                        .to_rgba8();
                enc.encode_frame(image::Frame::from_parts(img, 0, 0, delay))?;
            }
        }
        Picture::Png => {
            let picks: Vec<usize> = (0..12).map(|k| k * (n - 1) / 11).collect::<Vec<_>>();
            let mut picks = picks;
            picks.dedup();
            let thumbs: Vec<RgbImage> = picks
                .iter()
                .map(|&i| annotated(seq, traj, i, frame).map(|im| shrink(im, 240)))
                .collect::<Result<_, _>>()?;
            let (tw, th) = (
                thumbs.iter().map(|t| t.width()).max().unwrap_or(1),
                thumbs.iter().map(|t| t.height()).max().unwrap_or(1),
            );
            let cols = 4u32.min(thumbs.len() as u32).max(1);
            let rows = (thumbs.len() as u32).div_ceil(cols);
            let gap = 4;
            let mut sheet = RgbImage::from_pixel(
                cols * (tw + gap) + gap,
                rows * (th + gap) + gap,
                Rgb([255, 255, 255]),
            );
            for (k, t) in thumbs.iter().enumerate() {
                let (c, r) = (k as u32 % cols, k as u32 / cols);
                image::imageops::overlay(
                    &mut sheet,
                    t,
                    (gap + c * (tw + gap)) as i64,
                    (gap + r * (th + gap)) as i64,
                );
            }
            sheet
                .save(path)
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(())
}

/// Writes the one-pass results of `seq_name` under `<out>/results` and returns that folder.
fn write_results(
    args: &DemoArgs,
    p: &tracking::Params,
    seq_name: &str,
    traj: &Trajectory,
) -> anyhow::Result<PathBuf> {
    let results_dir = args.out.join("results");
    let info = RunInfo {
        mode: Mode::Ope,
        preset: args.preset.clone(),
        params: serde_json::to_value(p)?,
    };
    results::write(&results_dir, seq_name, traj, &info)?;
    Ok(results_dir)
}

fn picture_path(out: &Path, kind: Picture) -> PathBuf {
    out.join(match kind {
        Picture::Gif => "demo.gif",
        Picture::Png => "demo.png",
        Picture::Mp4 => "demo.mp4",
    })
}

/// `rotrack demo clip.mp4 --init ...`: tracks the video, writes its results and the picture
/// (tracker output in red, the initial region in green on its frame).
fn run_video(args: &DemoArgs, p: &tracking::Params, path: &Path) -> anyhow::Result<i32> {
    let mut tracker = tracking::build(p)?;
    let run = video::track(
        tracker.as_mut(),
        path,
        args.start.region()?,
        args.start.init_frame,
        &ExperimentConfig::new(Mode::Ope),
        &mut |_| {},
    )?;
    let results_dir = write_results(args, p, &run.seq.name, &run.traj)?;
    let picture = picture_path(&args.out, args.picture);
    let mut reader = VideoReader::open(path)?;
    let (w, h) = (run.info.width, run.info.height);
    let mut frame = |i: usize| -> anyhow::Result<RgbImage> {
        let rgb = reader.frame_rgb(i)?.to_vec();
        RgbImage::from_raw(w, h, rgb).context("a video frame of the wrong size")
    };
    draw(
        &run.seq,
        &run.traj,
        args.picture,
        &picture,
        run.info.fps,
        &mut frame,
    )?;
    println!("{}", video_summary(&run, &args.preset));
    println!(
        "  picture: {} (green: the initial region, red: tracker)",
        picture.display()
    );
    println!("  results: {}", results_dir.display());
    Ok(0)
}

/// An `ffmpeg` child encoding raw RGB frames from its stdin to H.264 MP4, written next to the
/// target path and renamed into place when complete.
struct Mp4Writer {
    child: std::process::Child,
    part: PathBuf,
    path: PathBuf,
}

impl Mp4Writer {
    fn start(path: &Path, (w, h): (u32, u32), fps: f64) -> anyhow::Result<Self> {
        let part = path.with_extension("mp4.part");
        let child = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24"])
            .args([
                "-s",
                &format!("{w}x{h}"),
                "-r",
                &format!("{fps}"),
                "-i",
                "-",
            ])
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264"])
            .args(["-pix_fmt", "yuv420p", "-f", "mp4"])
            .arg(&part)
            .stdin(std::process::Stdio::piped())
            .spawn()
            .context("ffmpeg not found; install FFmpeg (Debian: apt-get install ffmpeg)")?;
        Ok(Self {
            child,
            part,
            path: path.to_path_buf(),
        })
    }

    fn frame(&mut self, img: &RgbImage) -> anyhow::Result<()> {
        use std::io::Write;
        self.child
            .stdin
            .as_mut()
            .context("ffmpeg's input is closed")?
            .write_all(img.as_raw())
            .context("ffmpeg stopped while encoding")
    }

    fn finish(mut self) -> anyhow::Result<()> {
        drop(self.child.stdin.take());
        let status = self.child.wait()?;
        if !status.success() {
            let _ = std::fs::remove_file(&self.part);
            bail!("ffmpeg could not encode {} ({status})", self.path.display());
        }
        std::fs::rename(&self.part, &self.path)
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

impl Drop for Mp4Writer {
    /// An encoder abandoned on an error: stop it and remove its partial file.
    fn drop(&mut self) {
        if self.child.stdin.is_some() {
            let _ = self.child.kill();
            let _ = self.child.wait();
            let _ = std::fs::remove_file(&self.part);
        }
    }
}
