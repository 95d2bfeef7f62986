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

/// The `--shard` argument: `K/N`, or `auto` / `auto/N` to take the shard from the cluster's
/// environment (see [`ShardSpec::resolve`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardSpec {
    Fixed(Shard),
    Auto { count: Option<usize> },
}

impl std::str::FromStr for ShardSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let Some(rest) = s.trim().strip_prefix("auto") else {
            return s.parse().map(ShardSpec::Fixed);
        };
        match rest.strip_prefix('/') {
            None if rest.is_empty() => Ok(ShardSpec::Auto { count: None }),
            Some(n) => match n.trim().parse::<usize>() {
                Ok(c) if c > 0 => Ok(ShardSpec::Auto { count: Some(c) }),
                _ => Err(format!(
                    "shard '{s}': N in auto/N must be a positive number"
                )),
            },
            None => Err(format!("shard '{s}' is not K/N, auto or auto/N")),
        }
    }
}

/// Slurm job arrays: this task's id, the array's first id and its number of tasks.
pub const SLURM_TASK_ID: &str = "SLURM_ARRAY_TASK_ID";
pub const SLURM_TASK_MIN: &str = "SLURM_ARRAY_TASK_MIN";
pub const SLURM_TASK_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
/// Kubernetes Indexed Jobs: this pod's 0-based completion index.
pub const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";

impl ShardSpec {
    /// The shard to run. `auto` reads a Slurm job array (`SLURM_ARRAY_TASK_ID` minus
    /// `SLURM_ARRAY_TASK_MIN`, default 0, out of `SLURM_ARRAY_TASK_COUNT`; `auto/N` must agree with
    /// the count) or else a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX` out of the `N` of
    /// `auto/N`). `var` looks a variable up (the process environment in `rotrack track`).
    pub fn resolve(&self, var: &dyn Fn(&str) -> Option<String>) -> Result<Shard, String> {
        let given = match *self {
            ShardSpec::Fixed(s) => return Ok(s),
            ShardSpec::Auto { count } => count,
        };
        let num = |name: &str| -> Result<Option<usize>, String> {
            var(name)
                .map(|v| {
                    v.trim()
                        .parse::<usize>()
                        .map_err(|_| format!("{name}='{v}' is not a non-negative number"))
                })
                .transpose()
        };
        let (index, count, from) = if let Some(id) = num(SLURM_TASK_ID)? {
            let min = num(SLURM_TASK_MIN)?.unwrap_or(0);
            let count = num(SLURM_TASK_COUNT)?
                .ok_or_else(|| format!("{SLURM_TASK_ID} is set but {SLURM_TASK_COUNT} is not"))?;
            if given.is_some_and(|n| n != count) {
                return Err(format!(
                    "--shard auto/{}: the Slurm array has {SLURM_TASK_COUNT}={count} tasks",
                    given.unwrap_or(0)
                ));
            }
            let index = id
                .checked_sub(min)
                .ok_or_else(|| format!("{SLURM_TASK_ID}={id} is below {SLURM_TASK_MIN}={min}"))?;
            (index, count, SLURM_TASK_ID)
        } else if let Some(index) = num(K8S_INDEX)? {
            let count = given.ok_or_else(|| {
                format!("{K8S_INDEX} is set: give the number of completions as --shard auto/N")
            })?;
            (index, count, K8S_INDEX)
        } else {
            return Err(format!(
                "--shard auto: neither {SLURM_TASK_ID} (Slurm job array) nor {K8S_INDEX} \
                 (Kubernetes Indexed Job) is set"
            ));
        };
        if count == 0 || index >= count {
            return Err(format!(
                "{from}: task {index} (0-based) of {count} is out of range; \
                 use a contiguous array of {count} tasks (e.g. sbatch --array=0-{})",
                count.saturating_sub(1)
            ));
        }
        Ok(Shard {
            index: index + 1,
            count,
        })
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
    /// Only the sequences `i % N == K-1` (sorted by name). `auto`: K and N from a Slurm job array
    /// (`SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT`); `auto/N`: also from a Kubernetes Indexed
    /// Job (`JOB_COMPLETION_INDEX` of N completions).
    #[arg(long, value_name = "K/N|auto|auto/N")]
    pub shard: Option<ShardSpec>,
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
    let shard = args
        .shard
        .map(|s| s.resolve(&|k| std::env::var(k).ok()))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    let dirs = select(&args.path, shard)?;
    if let (Some(s), true) = (shard, dirs.is_empty()) {
        // More tasks than sequences: this task has nothing to do, which is not a failure.
        println!(
            "shard {}/{} selects none of the sequences in {}",
            s.index,
            s.count,
            args.path.display()
        );
        return Ok(0);
    }
    if dirs.is_empty() {
        bail!("no sequences selected in {}", args.path.display());
    }
    if let (Some(ShardSpec::Auto { .. }), Some(s)) = (args.shard, shard) {
        eprintln!(
            "rotrack: shard {}/{} from the environment",
            s.index, s.count
        );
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

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve(spec: &str, vars: &[(&str, &str)]) -> Result<Shard, String> {
        let spec: ShardSpec = spec.parse()?;
        spec.resolve(&|k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        })
    }

    fn shard(index: usize, count: usize) -> Result<Shard, String> {
        Ok(Shard { index, count })
    }

    #[test]
    fn parses_fixed_and_auto() {
        assert_eq!(
            "2/3".parse(),
            Ok(ShardSpec::Fixed(Shard { index: 2, count: 3 }))
        );
        assert_eq!("auto".parse(), Ok(ShardSpec::Auto { count: None }));
        assert_eq!(" auto/4".parse(), Ok(ShardSpec::Auto { count: Some(4) }));
        for bad in ["auto/0", "auto/x", "automatic", "auto4"] {
            assert!(bad.parse::<ShardSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn slurm_array_gives_the_shard() {
        let v = [(SLURM_TASK_ID, "0"), (SLURM_TASK_COUNT, "3")];
        assert_eq!(resolve("auto", &v), shard(1, 3));
        assert_eq!(resolve("auto/3", &v), shard(1, 3));
        let v = [
            (SLURM_TASK_ID, "4"),
            (SLURM_TASK_MIN, "1"),
            (SLURM_TASK_COUNT, "4"),
        ];
        assert_eq!(resolve("auto", &v), shard(4, 4));
        // A fixed shard ignores the environment.
        assert_eq!(resolve("1/2", &v), shard(1, 2));
    }

    #[test]
    fn indexed_job_needs_the_count() {
        let v = [(K8S_INDEX, "2")];
        assert_eq!(resolve("auto/3", &v), shard(3, 3));
        let e = resolve("auto", &v).unwrap_err();
        assert!(e.contains("--shard auto/N"), "{e}");
    }

    #[test]
    fn bad_environment_is_explained() {
        let e = resolve("auto", &[]).unwrap_err();
        assert!(e.contains(SLURM_TASK_ID) && e.contains(K8S_INDEX), "{e}");
        let e = resolve("auto", &[(SLURM_TASK_ID, "1")]).unwrap_err();
        assert!(e.contains(SLURM_TASK_COUNT), "{e}");
        let e = resolve("auto", &[(SLURM_TASK_ID, "x"), (SLURM_TASK_COUNT, "2")]).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_ID='x'"), "{e}");
        let e = resolve("auto", &[(SLURM_TASK_ID, "5"), (SLURM_TASK_COUNT, "2")]).unwrap_err();
        assert!(e.contains("out of range"), "{e}");
        let e = resolve("auto/3", &[(SLURM_TASK_ID, "0"), (SLURM_TASK_COUNT, "2")]).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT=2"), "{e}");
        let e = resolve("auto/2", &[(K8S_INDEX, "2")]).unwrap_err();
        assert!(e.contains("out of range"), "{e}");
    }
}
