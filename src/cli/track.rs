//! `rotrack track`: runs a preset over a sequence, a dataset (sequences in parallel) or a video
//! file (from `--init`) and writes VOT-layout results, one atomic set of files per sequence.

use crate::eval::experiment::{self, ExperimentConfig, Mode};
use crate::eval::results::{self, RunInfo};
use crate::eval::{Region, Sequence, dataset, video};
use crate::tracking::{self, Params};
use anyhow::{Context, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// `K/N`: this process takes the sequences `i` (sorted by name, 0-based) with `i % N == K-1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}' is not K/N"))?;
        let index: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("bad shard index '{k}'"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("bad shard count '{n}'"))?;
        if count == 0 || index == 0 || index > count {
            return Err(format!("shard '{s}': need 1 <= K <= N"));
        }
        Ok(Self { index, count })
    }
}

/// Arguments of `rotrack track`.
#[derive(Debug, clap::Args)]
pub struct TrackArgs {
    /// A sequence directory (VOT or OTB layout), a dataset directory, or a video file.
    pub path: PathBuf,
    /// Parameter preset.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Override a parameter: `--set key=value` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Results directory: `<out>/<seq>/<seq>_001.txt` and friends.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Experiment: `ope` (one pass) or `supervised` (VOT re-initialisation after failures).
    #[arg(long, default_value = "ope")]
    pub mode: Mode,
    /// Only the sequences `i % N == K-1` (sorted by name).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Re-run sequences that already have results.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub start: VideoStart,
}

/// Where tracking starts in a video file.
#[derive(Debug, Clone, clap::Args)]
pub struct VideoStart {
    /// Video files: the initial region, `x,y,w,h` or 8 numbers (4 corner points).
    #[arg(long, value_name = "REGION")]
    pub init: Option<String>,
    /// Video files: the frame (counted from 0) that `--init` is on; tracking starts there.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub init_frame: usize,
}

impl VideoStart {
    /// The initial region, required for a video.
    pub fn region(&self) -> anyhow::Result<Region> {
        let text = self
            .init
            .as_deref()
            .context("a video needs --init x,y,w,h (or 8 numbers for a polygon)")?;
        let region = Region::parse(text).with_context(|| format!("--init '{text}'"))?;
        match region {
            Region::Rect(_) | Region::Polygon(_) => Ok(region),
            _ => bail!("--init '{text}' is not a rectangle or a polygon"),
        }
    }

    /// Refuses `--init`/`--init-frame` for sequence folders, which carry their ground truth.
    pub fn refuse_for_folders(&self, path: &Path) -> anyhow::Result<()> {
        if self.init.is_some() || self.init_frame != 0 {
            bail!(
                "--init and --init-frame are for video files; {} is a folder with its own ground truth",
                path.display()
            );
        }
        Ok(())
    }
}

/// The preset with `key=value` overrides applied.
pub fn params(preset: &str, sets: &[String]) -> anyhow::Result<Params> {
    let mut p = Params::preset(preset)?;
    for kv in sets {
        let (k, v) = kv
            .split_once('=')
            .with_context(|| format!("--set '{kv}' is not key=value"))?;
        p.set(k.trim(), v.trim())?;
    }
    Ok(p)
}

/// Sequences of `path`, sorted by name, restricted to a shard.
pub fn select(path: &Path, shard: Option<Shard>) -> anyhow::Result<Vec<PathBuf>> {
    let mut dirs = dataset::sequence_dirs(path)?;
    dirs.sort_by_key(|d| d.file_name().map(|n| n.to_os_string()));
    if let Some(s) = shard {
        dirs = dirs
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % s.count == s.index - 1)
            .map(|(_, d)| d)
            .collect();
    }
    Ok(dirs)
}

/// Outcome of one sequence.
pub struct Tracked {
    pub name: String,
    /// `Ok(true)` when tracked, `Ok(false)` when results existed already (no `--force`).
    pub outcome: anyhow::Result<bool>,
}

/// Tracks every sequence directory into `out` in parallel; progress bars on a terminal.
pub fn track_all(
    dirs: &[PathBuf],
    preset: &str,
    params: &Params,
    mode: Mode,
    out: &Path,
    threads: Option<usize>,
    force: bool,
) -> anyhow::Result<Vec<Tracked>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()?;
    let multi = MultiProgress::with_draw_target(if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let overall = multi.add(ProgressBar::new(dirs.len() as u64));
    overall.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} sequences {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    overall.set_prefix("total");
    let style = ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {per_sec}")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    let info = RunInfo {
        mode,
        preset: preset.to_string(),
        params: serde_json::to_value(params)?,
    };
    let cfg = ExperimentConfig::new(mode);
    let done = pool.install(|| {
        dirs.par_iter()
            .map(|dir| {
                let name = dir
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                let outcome = (|| -> anyhow::Result<bool> {
                    if !force && results::regions_path(out, &name).is_file() {
                        return Ok(false);
                    }
                    let seq = Sequence::load(dir)?;
                    let bar = multi.insert_before(&overall, ProgressBar::new(seq.len() as u64));
                    bar.set_style(style.clone());
                    bar.set_prefix(name.clone());
                    let mut tracker = tracking::build(params)?;
                    let traj = experiment::run(tracker.as_mut(), &seq, &cfg, &mut |_| bar.inc(1))
                        .with_context(|| format!("sequence {name}"))?;
                    bar.finish_and_clear();
                    results::write(out, &seq.name, &traj, &info)
                        .with_context(|| format!("writing {name}"))?;
                    Ok(true)
                })();
                overall.inc(1);
                Tracked { name, outcome }
            })
            .collect::<Vec<_>>()
    });
    overall.finish_and_clear();
    Ok(done)
}

/// Runs `rotrack track`.
pub fn run(args: TrackArgs) -> anyhow::Result<i32> {
    let p = params(&args.preset, &args.set)?;
    if args.path.is_file() {
        return track_video(&args, &p);
    }
    args.start.refuse_for_folders(&args.path)?;
    let dirs = select(&args.path, args.shard)?;
    if dirs.is_empty() {
        bail!("no sequences selected in {}", args.path.display());
    }
    let done = track_all(
        &dirs,
        &args.preset,
        &p,
        args.mode,
        &args.out,
        args.threads,
        args.force,
    )?;
    let failed: Vec<&Tracked> = done.iter().filter(|t| t.outcome.is_err()).collect();
    for t in &failed {
        if let Err(e) = &t.outcome {
            eprintln!("rotrack: {}: {e:#}", t.name);
        }
    }
    let kept = done
        .iter()
        .filter(|t| matches!(t.outcome, Ok(false)))
        .count();
    println!(
        "tracked {} of {} sequences ({}, preset {}) into {}{}",
        done.len() - failed.len() - kept,
        done.len(),
        args.mode,
        args.preset,
        args.out.display(),
        if kept > 0 {
            format!("; {kept} already had results (use --force to redo)")
        } else {
            String::new()
        }
    );
    Ok(if failed.is_empty() { 0 } else { 1 })
}

/// `rotrack track clip.mp4 --init ...`: one video, results under `<out>/<file stem>/`.
fn track_video(args: &TrackArgs, p: &Params) -> anyhow::Result<i32> {
    let init = args.start.region()?;
    let name = args
        .path
        .file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if !args.force && results::regions_path(&args.out, &name).is_file() {
        println!(
            "{} already has results in {} (use --force to redo)",
            name,
            args.out.display()
        );
        return Ok(0);
    }
    let mut tracker = tracking::build(p)?;
    let run = video::track(
        tracker.as_mut(),
        &args.path,
        init,
        args.start.init_frame,
        &ExperimentConfig::new(args.mode),
        &mut |_| {},
    )?;
    let info = RunInfo {
        mode: args.mode,
        preset: args.preset.clone(),
        params: serde_json::to_value(p)?,
    };
    results::write(&args.out, &run.seq.name, &run.traj, &info)
        .with_context(|| format!("writing {name}"))?;
    println!("{}", video_summary(&run, &args.preset));
    println!(
        "  results: {}",
        results::regions_path(&args.out, &name).display()
    );
    Ok(0)
}

/// One line on a tracked video: size, rate, frames run and speed (decode included).
pub fn video_summary(run: &video::VideoRun, preset: &str) -> String {
    let i = &run.info;
    let frames_run = run.traj.tracker_time.iter().flatten().count();
    let tracker_secs: f64 = run.traj.tracker_time.iter().flatten().sum();
    format!(
        "video '{}': {} frames {}x{} at {}, tracked {} from frame {} with preset {}: {:.1} fps end to end (decode included), {:.1} fps in the tracker",
        run.seq.name,
        i.frames,
        i.width,
        i.height,
        i.fps
            .map(|f| format!("{f:.3} fps"))
            .unwrap_or_else(|| "an unknown rate".into()),
        frames_run,
        run.traj
            .tracker_time
            .iter()
            .position(Option::is_some)
            .unwrap_or(0),
        preset,
        run.fps_end_to_end(),
        if tracker_secs > 0.0 {
            frames_run as f64 / tracker_secs
        } else {
            0.0
        },
    )
}
