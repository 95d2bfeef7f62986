//! `rotrack track`: runs a preset over a sequence or a dataset (sequences in parallel) and writes
//! VOT-layout results, one atomic set of files per sequence.

use crate::eval::experiment::{self, ExperimentConfig, Mode};
use crate::eval::results::{self, RunInfo};
use crate::eval::{Sequence, dataset};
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
    /// A sequence directory (VOT or OTB layout) or a dataset directory.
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
