//! `rotrack bench`: tracks and scores several presets on one dataset and prints one table.

use super::eval::{Range, present};
use super::track::{params, select, track_all};
use crate::eval::{self, Mode, ResultSet, dataset};
use crate::tracking::params::PRESETS;
use anyhow::bail;
use std::path::PathBuf;

/// Which experiments `bench` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchMode {
    Ope,
    Supervised,
    Both,
}

/// Arguments of `rotrack bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Dataset (or sequence) directory.
    pub data: PathBuf,
    /// Presets to compare, comma separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub presets: Vec<String>,
    /// Experiments to run.
    #[arg(long, value_enum, default_value = "ope")]
    pub mode: BenchMode,
    /// Override a parameter in every preset: `--set key=value` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Where results go: `<out>/<preset>/<mode>/` (default: a temporary directory).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the scores as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write a success plot (PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Worker threads.
    #[arg(long)]
    pub threads: Option<usize>,
    /// EAO range of sequence lengths.
    #[arg(long, default_value = "108-371")]
    pub eao_range: Range,
}

/// Runs `rotrack bench`.
pub fn run(args: BenchArgs) -> anyhow::Result<i32> {
    let presets: Vec<String> = if args.presets.is_empty() {
        PRESETS.iter().map(|s| s.to_string()).collect()
    } else {
        args.presets.clone()
    };
    let modes: &[Mode] = match args.mode {
        BenchMode::Ope => &[Mode::Ope],
        BenchMode::Supervised => &[Mode::Supervised],
        BenchMode::Both => &[Mode::Ope, Mode::Supervised],
    };
    let (out, temporary) = match &args.out {
        Some(o) => (o.clone(), false),
        None => (
            std::env::temp_dir().join(format!("rotrack-bench-{}", std::process::id())),
            true,
        ),
    };
    let dirs = select(&args.data, None)?;
    if dirs.is_empty() {
        bail!("no sequences in {}", args.data.display());
    }
    let seqs = dataset::load(&args.data)?;
    let mut sets: Vec<ResultSet> = Vec::new();
    let mut failed = false;
    for preset in &presets {
        let p = params(preset, &args.set)?;
        let mut merged: Option<ResultSet> = None;
        for &mode in modes {
            let dir = out.join(preset).join(mode.to_string());
            let done = track_all(&dirs, preset, &p, mode, &dir, args.threads, true)?;
            for t in &done {
                if let Err(e) = &t.outcome {
                    failed = true;
                    eprintln!("rotrack: {preset}/{mode}/{}: {e:#}", t.name);
                }
            }
            let e = eval::evaluate(&dir, preset, &seqs, (args.eao_range.0, args.eao_range.1))?;
            merged = Some(match merged {
                None => e.set,
                Some(mut m) => {
                    m.one_pass = m.one_pass.or(e.set.one_pass);
                    m.supervised = m.supervised.or(e.set.supervised);
                    m.fps_tracker = m.fps_tracker.or(e.set.fps_tracker);
                    m.fps_total = m.fps_total.or(e.set.fps_total);
                    m
                }
            });
        }
        sets.extend(merged);
    }
    if temporary {
        let _ = std::fs::remove_dir_all(&out);
    }
    present(&sets, args.json.as_deref(), args.plot.as_deref())?;
    if !temporary {
        println!("results: {}", out.display());
    }
    Ok(if failed { 1 } else { 0 })
}
