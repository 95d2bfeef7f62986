//! `rotrack bench`.

/// Arguments of `rotrack bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs `rotrack bench`.
pub fn run(_args: BenchArgs) -> anyhow::Result<i32> {
    anyhow::bail!("'rotrack bench' is not built yet")
}
