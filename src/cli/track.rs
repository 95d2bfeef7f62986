//! `rotrack track`.

/// Arguments of `rotrack track`.
#[derive(Debug, clap::Args)]
pub struct TrackArgs {}

/// Runs `rotrack track`.
pub fn run(_args: TrackArgs) -> anyhow::Result<i32> {
    anyhow::bail!("'rotrack track' is not built yet")
}
