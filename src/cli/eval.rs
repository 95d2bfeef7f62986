//! `rotrack eval`: scores results directories against a dataset (one-pass and supervised
//! metrics), prints a table and optionally writes JSON and a success plot.

use crate::eval::{self, EAO_RANGE_VOT2016, ResultSet, dataset, report};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// An inclusive range of sequence lengths, `LOW-HIGH`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Range(pub usize, pub usize);

impl std::str::FromStr for Range {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once(['-', ':'])
            .ok_or_else(|| format!("range '{s}' is not LOW-HIGH"))?;
        let lo = a.trim().parse().map_err(|_| format!("bad number '{a}'"))?;
        let hi = b.trim().parse().map_err(|_| format!("bad number '{b}'"))?;
        if lo > hi {
            return Err(format!("range '{s}': LOW > HIGH"));
        }
        Ok(Range(lo, hi))
    }
}

impl Default for Range {
    fn default() -> Self {
        Range(EAO_RANGE_VOT2016.0, EAO_RANGE_VOT2016.1)
    }
}

/// Arguments of `rotrack eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Results directories written by `rotrack track` (shards merged: every file in a directory
    /// counts) or by `vot evaluate` (`WS/results/<tracker>/<experiment>`, text or binary).
    #[arg(required = true)]
    pub results: Vec<PathBuf>,
    /// The dataset (or single sequence) the results are for.
    #[arg(long)]
    pub data: PathBuf,
    /// Write the scores as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write a success plot (PNG) comparing the result sets.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// EAO range of sequence lengths (VOT2016: 108-371).
    #[arg(long, default_value = "108-371")]
    pub eao_range: Range,
}

/// Label of a results directory: its name, or the whole path when names repeat.
pub fn labels(dirs: &[PathBuf]) -> Vec<String> {
    let names: Vec<String> = dirs
        .iter()
        .map(|d| {
            d.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| d.display().to_string())
        })
        .collect();
    names
        .iter()
        .zip(dirs)
        .map(|(n, d)| {
            if names.iter().filter(|m| *m == n).count() > 1 {
                d.display().to_string()
            } else {
                n.clone()
            }
        })
        .collect()
}

/// Prints the table and writes the optional JSON and plot.
pub fn present(sets: &[ResultSet], json: Option<&Path>, plot: Option<&Path>) -> anyhow::Result<()> {
    print!("{}", report::table(sets));
    if let Some(p) = json {
        eval::results::write_atomic(p, report::json(sets).as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
        println!("scores: {}", p.display());
    }
    if let Some(p) = plot {
        report::success_plot(sets, p)?;
        println!("success plot: {}", p.display());
    }
    Ok(())
}

/// Runs `rotrack eval`.
pub fn run(args: EvalArgs) -> anyhow::Result<i32> {
    let seqs = dataset::load(&args.data)?;
    let mut sets = Vec::new();
    let mut incomplete = false;
    for (dir, label) in args.results.iter().zip(labels(&args.results)) {
        let e = eval::evaluate(dir, &label, &seqs, (args.eao_range.0, args.eao_range.1))
            .with_context(|| format!("scoring {}", dir.display()))?;
        if !e.missing.is_empty() {
            incomplete = true;
            eprintln!(
                "rotrack: {}: no results for {} of {} sequences: {}",
                dir.display(),
                e.missing.len(),
                seqs.len(),
                e.missing.join(", ")
            );
        }
        sets.push(e.set);
    }
    present(&sets, args.json.as_deref(), args.plot.as_deref())?;
    Ok(if incomplete { 2 } else { 0 })
}
