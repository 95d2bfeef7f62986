//! `rotrack models`: lists the network files of the learned presets (checksums, sources, where
//! rotrack looks and what it finds); `rotrack models fetch` downloads them into the user cache.

use crate::models::{self, Fetched, Location, ModelSet, Origin};
use std::path::{Path, PathBuf};

/// Arguments of `rotrack models`.
#[derive(Debug, clap::Args)]
pub struct ModelsArgs {
    /// The folder `--model` would name (shown first in the search order).
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    #[command(subcommand)]
    pub action: Option<Action>,
}

/// What `rotrack models` does besides listing.
#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Download the files into the user cache (`$XDG_CACHE_HOME/rotrack/models` or
    /// `~/.cache/rotrack/models`), verifying each checksum; files already there intact are kept.
    Fetch {
        /// Download `<URL>/<file name>` instead of each file's public source (a mirror).
        #[arg(long, value_name = "URL")]
        from: Option<String>,
    },
}

/// Runs `rotrack models`: 0 when every set's files are usable, 2 when some are missing (list),
/// 1 when a fetch failed.
pub fn run(args: ModelsArgs) -> anyhow::Result<i32> {
    match args.action {
        None => Ok(list(args.model.as_deref())),
        Some(Action::Fetch { from }) => fetch(from.as_deref()),
    }
}

fn list(param: Option<&Path>) -> i32 {
    let mut complete = true;
    for set in models::registry() {
        println!("{} (presets {})", set.title, set.presets.join(", "));
        for f in &set.files {
            println!("  {}  {} bytes  sha256 {}", f.name, f.size, f.sha256);
            println!("    source {}", f.url);
        }
        println!("  looked for in this order (the first one set is used):");
        let mut used = false;
        for loc in models::locations(param) {
            let line = describe(&set, &loc);
            let mark = if !used && loc.base.is_some() {
                used = true;
                "*"
            } else {
                " "
            };
            println!("  {mark} {:<26} {line}", loc.origin.to_string());
        }
        match models::resolve(&set, param) {
            Ok(dir) => println!("  used: {}", dir.display()),
            Err(e) => {
                complete = false;
                println!("  not usable: {e}");
            }
        }
    }
    if complete { 0 } else { 2 }
}

/// A location's folder and the state of each file there.
fn describe(set: &ModelSet, loc: &Location) -> String {
    let Some(base) = &loc.base else {
        return "(not set)".into();
    };
    let dir = set.dir_in(base, loc.origin);
    let states: Vec<String> = set
        .files
        .iter()
        .map(|f| {
            let path = dir.join(&f.name);
            let state = if !path.is_file() {
                "missing".to_string()
            } else {
                match models::sha256_file(&path) {
                    Ok(h) if h == f.sha256 => "ok".to_string(),
                    Ok(_) => "checksum differs".to_string(),
                    Err(e) => format!("unreadable ({e})"),
                }
            };
            format!("{} {state}", f.name)
        })
        .collect();
    format!("{}: {}", dir.display(), states.join(", "))
}

fn fetch(from: Option<&str>) -> anyhow::Result<i32> {
    let root = models::cache_root().ok_or(models::ModelsError::NoLocation)?;
    for set in models::registry() {
        let dir = set.dir_in(&root, Origin::Cache);
        for (name, what) in models::fetch(&set, &dir, from)? {
            match what {
                Fetched::Downloaded(n) => println!("{name}: downloaded {n} bytes, checksum ok"),
                Fetched::Present => println!("{name}: already there, checksum ok"),
            }
        }
        println!("{}: {}", set.title, dir.display());
    }
    if std::env::var_os(models::MODELS_ENV).is_some_and(|v| !v.is_empty()) {
        eprintln!(
            "rotrack: note: {} is set, so rotrack looks there before the cache",
            models::MODELS_ENV
        );
    }
    Ok(0)
}
