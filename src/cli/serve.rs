//! `rotrack serve`.

/// Arguments of `rotrack serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {}

/// Runs `rotrack serve`.
pub fn run(_args: ServeArgs) -> anyhow::Result<i32> {
    anyhow::bail!("'rotrack serve' is not built yet")
}
