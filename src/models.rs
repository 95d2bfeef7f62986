//! The network files of the learned presets: which files each set has (size, SHA-256, public
//! source), where rotrack looks for them, and fetching them into the per-user cache.
//!
//! Search order: the `--model` / `model_dir` parameter, else `ROTRACK_MODELS`, else the cache
//! (`$XDG_CACHE_HOME/rotrack/models`, or `~/.cache/rotrack/models`). The first of these that is
//! set is used; each may name the folder with the files or a root holding `<set>/` (such as
//! `nanotrackv2/`). A fetch writes each file through a temporary file, checks its size and
//! checksum, and renames it into place, so a file under its own name is always whole.

use sha2::{Digest, Sha256};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Environment variable naming the model directory when the parameter is unset.
pub const MODELS_ENV: &str = "ROTRACK_MODELS";

/// One network file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelFile {
    pub name: String,
    pub size: u64,
    /// Lower-case hex SHA-256 of the whole file.
    pub sha256: String,
    /// Where it is published.
    pub url: String,
}

/// The files one family of presets needs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelSet {
    /// Also the sub-directory name under a models root.
    pub name: String,
    pub title: String,
    pub presets: Vec<String>,
    pub files: Vec<ModelFile>,
}

/// NanoTrack v2's source: the HonglinChu/SiamTrackers repository at a fixed commit.
const NANO_SOURCE: &str = "https://raw.githubusercontent.com/HonglinChu/SiamTrackers/\
    248663fde6bf7c40190cf10ee396d5662919ecd3/NanoTrack/models/nanotrackv2";

/// The NanoTrack v2 networks of the `nano*` presets.
pub fn nanotrack_v2() -> ModelSet {
    let file = |name: &str, size, sha256: &str| ModelFile {
        name: name.into(),
        size,
        sha256: sha256.into(),
        url: format!("{NANO_SOURCE}/{name}"),
    };
    ModelSet {
        name: "nanotrackv2".into(),
        title: "NanoTrack v2".into(),
        presets: crate::tracking::params::LEARNED_PRESETS
            .iter()
            .map(|p| p.to_string())
            .collect(),
        files: vec![
            file(
                crate::backbone::network::BACKBONE_FILE,
                1_056_849,
                "530bdd0cd00f19afab79a863e71ba71e3312395a5dc9151af675082bdaaa2fc4",
            ),
            file(
                crate::backbone::network::HEAD_FILE,
                726_198,
                "0d8c0637be849f092cc7236cae02e55c8b9455ebe37ba50601d6115db4247cd9",
            ),
        ],
    }
}

/// Every model set rotrack knows.
pub fn registry() -> Vec<ModelSet> {
    vec![nanotrack_v2()]
}

/// Where a location comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    Param,
    Env,
    Cache,
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Origin::Param => "--model / model_dir",
            Origin::Env => MODELS_ENV,
            Origin::Cache => "user cache",
        })
    }
}

/// One place rotrack looks, `None` when it is not set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    pub origin: Origin,
    pub base: Option<PathBuf>,
}

/// The per-user cache root: `$XDG_CACHE_HOME/rotrack/models` (an absolute path), else
/// `$HOME/.cache/rotrack/models`; `None` without either.
pub fn cache_root() -> Option<PathBuf> {
    let xdg = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute());
    let base = xdg.or_else(|| {
        std::env::var_os("HOME")
            .filter(|h| !h.is_empty())
            .map(|h| PathBuf::from(h).join(".cache"))
    })?;
    Some(base.join("rotrack").join("models"))
}

/// The three locations in search order.
pub fn locations(param: Option<&Path>) -> [Location; 3] {
    [
        Location {
            origin: Origin::Param,
            base: param.map(Path::to_path_buf),
        },
        Location {
            origin: Origin::Env,
            base: std::env::var_os(MODELS_ENV)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from),
        },
        Location {
            origin: Origin::Cache,
            base: cache_root(),
        },
    ]
}

impl ModelSet {
    /// The folder of this set under `base`: `base` itself when it holds the first file, else
    /// `base/<name>` when that does, else `base/<name>` for a cache root and `base` otherwise.
    pub fn dir_in(&self, base: &Path, origin: Origin) -> PathBuf {
        let nested = base.join(&self.name);
        let first = self.files.first().map(|f| f.name.as_str()).unwrap_or("");
        if base.join(first).is_file() {
            base.to_path_buf()
        } else if nested.join(first).is_file() || origin == Origin::Cache {
            nested
        } else {
            base.to_path_buf()
        }
    }

    /// The files of this set that `dir` lacks.
    pub fn missing_in(&self, dir: &Path) -> Vec<&ModelFile> {
        self.files
            .iter()
            .filter(|f| !dir.join(&f.name).is_file())
            .collect()
    }

    /// How to get the files by hand: each URL, its checksum and the target path.
    pub fn by_hand(&self, dir: &Path) -> String {
        self.files
            .iter()
            .map(|f| {
                format!(
                    "\n  {} (sha256 {}, {} bytes) -> {}",
                    f.url,
                    f.sha256,
                    f.size,
                    dir.join(&f.name).display()
                )
            })
            .collect()
    }
}

/// Why the files of a set are not usable, or could not be fetched.
#[derive(Debug, thiserror::Error)]
pub enum ModelsError {
    #[error(
        "{title} network files missing in {dir} (from {origin}): {missing}. Get them with \
         `rotrack models fetch` (into the user cache), or download them by hand:{by_hand}"
    )]
    Missing {
        title: String,
        dir: PathBuf,
        origin: Origin,
        missing: String,
        by_hand: String,
    },
    #[error(
        "no model directory: --model / model_dir, {MODELS_ENV}, HOME and XDG_CACHE_HOME are \
         all unset"
    )]
    NoLocation,
    #[error("cannot download {url}: {reason}. Fetch it by hand:{by_hand}")]
    Download {
        url: String,
        reason: String,
        by_hand: String,
    },
    #[error(
        "{url}: downloaded {got_size} bytes with sha256 {got}, expected {size} bytes with sha256 \
         {expected}; nothing was written"
    )]
    Checksum {
        url: String,
        expected: String,
        size: u64,
        got: String,
        got_size: u64,
    },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The folder holding `set`'s files: the first location that is set (see the module doc). Its
/// files must all be there.
pub fn resolve(set: &ModelSet, param: Option<&Path>) -> Result<PathBuf, ModelsError> {
    let loc = locations(param)
        .into_iter()
        .find(|l| l.base.is_some())
        .ok_or(ModelsError::NoLocation)?;
    let base = loc.base.unwrap_or_default();
    let dir = set.dir_in(&base, loc.origin);
    let missing = set.missing_in(&dir);
    if missing.is_empty() {
        return Ok(dir);
    }
    Err(ModelsError::Missing {
        title: set.title.clone(),
        origin: loc.origin,
        missing: missing
            .iter()
            .map(|f| f.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        by_hand: set.by_hand(&dir),
        dir,
    })
}

/// Lower-case hex SHA-256 of a file.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            return Ok(hex(&h.finalize()));
        }
        h.update(&buf[..n]);
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// What a fetch did with one file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fetched {
    /// Downloaded and verified (bytes).
    Downloaded(u64),
    /// Already there with the right checksum.
    Present,
}

/// Downloads the files of `set` that `dir` does not already hold intact, from each file's URL or,
/// with `mirror`, from `<mirror>/<file name>`. Each file is streamed into a temporary file in
/// `dir`, checked (size, SHA-256), synced and renamed into place; on any failure the temporary
/// file is removed and the error names the URL and the checksum to fetch it by hand.
pub fn fetch(
    set: &ModelSet,
    dir: &Path,
    mirror: Option<&str>,
) -> Result<Vec<(String, Fetched)>, ModelsError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ModelsError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let agent = agent();
    let mut done = Vec::new();
    for f in &set.files {
        let target = dir.join(&f.name);
        if target.is_file() && sha256_file(&target).map_err(io(&target))? == f.sha256 {
            done.push((f.name.clone(), Fetched::Present));
            continue;
        }
        let url = match mirror {
            Some(m) => format!("{}/{}", m.trim_end_matches('/'), f.name),
            None => f.url.clone(),
        };
        let size = download(&agent, &url, f, &target, set)?;
        done.push((f.name.clone(), Fetched::Downloaded(size)));
    }
    Ok(done)
}

/// An HTTP client with TLS through rustls on the `ring` provider and bounded waits.
// rustls 0.23.48 deprecated the ring provider for lacking post-quantum key exchange; it is kept
// because the alternative (aws-lc-rs) needs a much heavier C build, and files checked against a
// pinned SHA-256 gain nothing from it.
#[allow(deprecated)]
fn agent() -> ureq::Agent {
    let tls = ureq::tls::TlsConfig::builder()
        .unversioned_rustls_crypto_provider(std::sync::Arc::new(
            rustls::crypto::ring::default_provider(),
        ))
        .build();
    let config = ureq::Agent::config_builder()
        .tls_config(tls)
        .timeout_connect(Some(Duration::from_secs(15)))
        .timeout_recv_response(Some(Duration::from_secs(30)))
        .timeout_per_read(Some(Duration::from_secs(60)))
        .build();
    ureq::Agent::new_with_config(config)
}

/// A temporary file removed on drop unless it was renamed into place.
struct Partial {
    path: PathBuf,
    kept: bool,
}

impl Drop for Partial {
    fn drop(&mut self) {
        if !self.kept {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn download(
    agent: &ureq::Agent,
    url: &str,
    f: &ModelFile,
    target: &Path,
    set: &ModelSet,
) -> Result<u64, ModelsError> {
    let dir = target.parent().unwrap_or(Path::new("."));
    let failed = |reason: String| ModelsError::Download {
        url: url.to_string(),
        reason,
        by_hand: set.by_hand(dir),
    };
    let response = agent.get(url).call().map_err(|e| failed(e.to_string()))?;
    let mut partial = Partial {
        path: dir.join(format!(".{}.partial{}", f.name, std::process::id())),
        kept: false,
    };
    let io = |source| ModelsError::Io {
        path: partial.path.clone(),
        source,
    };
    let mut out = std::fs::File::create(&partial.path).map_err(io)?;
    // One byte more than expected is enough to tell that the file is too large.
    let mut body = response.into_body().into_reader().take(f.size + 1);
    let mut hash = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut got = 0u64;
    loop {
        let n = match body.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => {
                return Err(failed(format!(
                    "the transfer broke off after {got} of {} bytes: {e}",
                    f.size
                )));
            }
        };
        hash.update(&buf[..n]);
        out.write_all(&buf[..n]).map_err(io)?;
        got += n as u64;
    }
    let digest = hex(&hash.finalize());
    if got != f.size || digest != f.sha256 {
        return Err(ModelsError::Checksum {
            url: url.to_string(),
            expected: f.sha256.clone(),
            size: f.size,
            got: digest,
            got_size: got,
        });
    }
    out.sync_all().map_err(io)?;
    drop(out);
    std::fs::rename(&partial.path, target).map_err(|source| ModelsError::Io {
        path: target.to_path_buf(),
        source,
    })?;
    partial.kept = true;
    Ok(got)
}
