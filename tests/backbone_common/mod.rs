//! Shared helper of the backbone tests: the NanoTrack v2 model directory. The tests that use it
//! are ignored unless the network files are present (`.ci/run` runs them when they are).

use std::path::PathBuf;

use rotrack::tracking::learned::resolve_model_dir;

/// The NanoTrack v2 folder from `ROTRACK_MODELS` (else `../shared/models` beside the crate).
/// Panics with a clear message when the files are absent: the tests calling it are ignored by
/// default and only run (`-- --ignored`) where the files exist.
pub fn model_dir() -> PathBuf {
    let root = std::env::var_os("ROTRACK_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models"));
    let dir = resolve_model_dir(Some(&root))
        .unwrap_or_else(|e| panic!("NanoTrack v2 models under {}: {e}", root.display()));
    let file = dir.join(rotrack::backbone::network::BACKBONE_FILE);
    assert!(
        file.is_file(),
        "NanoTrack v2 network file {} not found: set ROTRACK_MODELS to the folder holding it",
        file.display()
    );
    dir
}
