//! VOT results layout: `<dir>/<seq>/<seq>_001.txt` (one region per frame: `1` initialisation,
//! `2` failure, `0` not run, else `x,y,w,h` or a polygon with `%.4f`), `<seq>_001_time.value`
//! (seconds per frame, decoding included, as the toolkit times a TraX tracker),
//! `<seq>_001_tracker_time.value` (tracker only), `<seq>_001_confidence.value`, and
//! `<seq>_001_run.json` (mode and parameters). Files are written atomically (temp file + rename).
//! Reading also takes the toolkit's binary `<seq>_001.bin` ([`super::trajectory_bin`]) when there
//! is no `.txt`, as vot-toolkit 0.9.0 does.

use super::dataset::{DatasetError, read_regions};
use super::experiment::{Mode, Trajectory};
use super::region::Region;
use super::trajectory_bin;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// What produced a result file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub mode: Mode,
    /// Preset name.
    pub preset: String,
    /// The full parameter set used, as JSON.
    pub params: serde_json::Value,
}

/// A trajectory read back from disk.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredRun {
    pub regions: Vec<Region>,
    /// Seconds per frame including decoding (`_time.value`), if present.
    pub total_time: Vec<Option<f64>>,
    /// Seconds per frame in the tracker only (`_tracker_time.value`), if present.
    pub tracker_time: Vec<Option<f64>>,
    pub confidence: Vec<Option<f64>>,
    /// `None` for results written by other tools.
    pub info: Option<RunInfo>,
}

impl StoredRun {
    /// The run's mode: from its `_run.json`, else supervised if it has a failure or a second
    /// initialisation, else one-pass.
    pub fn mode(&self) -> Mode {
        if let Some(i) = &self.info {
            return i.mode;
        }
        let inits = self
            .regions
            .iter()
            .filter(|r| r.is_special(Region::INITIALIZATION))
            .count();
        if inits > 1 || self.regions.iter().any(|r| r.is_special(Region::FAILURE)) {
            Mode::Supervised
        } else {
            Mode::Ope
        }
    }
}

/// Directory of a sequence's results.
pub fn sequence_dir(root: &Path, seq: &str) -> PathBuf {
    root.join(seq)
}

fn base(root: &Path, seq: &str) -> PathBuf {
    sequence_dir(root, seq).join(format!("{seq}_001"))
}

fn with_suffix(p: &Path, suffix: &str) -> PathBuf {
    let mut s = p.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// Path of a sequence's region file.
pub fn regions_path(root: &Path, seq: &str) -> PathBuf {
    with_suffix(&base(root, seq), ".txt")
}

/// Writes `contents` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

fn values(v: &[Option<f64>], precision: usize) -> String {
    v.iter()
        .map(|x| x.map(|x| format!("{x:.precision$}")).unwrap_or_default() + "\n")
        .collect()
}

/// Writes one sequence's results under `root`. The region file is renamed into place last, so a
/// sequence whose `.txt` exists is complete.
pub fn write(root: &Path, seq: &str, traj: &Trajectory, info: &RunInfo) -> std::io::Result<()> {
    let b = base(root, seq);
    let json = serde_json::to_string_pretty(info).map_err(std::io::Error::other)? + "\n";
    write_atomic(&with_suffix(&b, "_run.json"), json.as_bytes())?;
    write_atomic(
        &with_suffix(&b, "_time.value"),
        values(&traj.total_time, 6).as_bytes(),
    )?;
    write_atomic(
        &with_suffix(&b, "_tracker_time.value"),
        values(&traj.tracker_time, 6).as_bytes(),
    )?;
    write_atomic(
        &with_suffix(&b, "_confidence.value"),
        values(&traj.confidence, 6).as_bytes(),
    )?;
    let text: String = traj.regions.iter().map(|r| r.to_text() + "\n").collect();
    write_atomic(&with_suffix(&b, ".txt"), text.as_bytes())
}

fn read_values(path: &Path) -> Result<Vec<Option<f64>>, DatasetError> {
    if !path.is_file() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(|source| DatasetError::Io {
        path: path.display().to_string(),
        source,
    })?;
    Ok(text.lines().map(|l| l.trim().parse::<f64>().ok()).collect())
}

/// Reads one sequence's results (the `.txt` trajectory, else the `.bin` one); `Ok(None)` when
/// `root` has neither for it.
pub fn read(root: &Path, seq: &str) -> Result<Option<StoredRun>, DatasetError> {
    let b = base(root, seq);
    let txt = with_suffix(&b, ".txt");
    let bin = with_suffix(&b, ".bin");
    let regions = if txt.is_file() {
        read_regions(&txt)?
    } else if bin.is_file() {
        trajectory_bin::read(&bin)?
    } else {
        return Ok(None);
    };
    let info_path = with_suffix(&b, "_run.json");
    let info = if info_path.is_file() {
        let text = std::fs::read_to_string(&info_path).map_err(|source| DatasetError::Io {
            path: info_path.display().to_string(),
            source,
        })?;
        Some(
            serde_json::from_str(&text).map_err(|e| DatasetError::Invalid {
                path: info_path.display().to_string(),
                reason: e.to_string(),
            })?,
        )
    } else {
        None
    };
    Ok(Some(StoredRun {
        regions,
        total_time: read_values(&with_suffix(&b, "_time.value"))?,
        tracker_time: read_values(&with_suffix(&b, "_tracker_time.value"))?,
        confidence: read_values(&with_suffix(&b, "_confidence.value"))?,
        info,
    }))
}
