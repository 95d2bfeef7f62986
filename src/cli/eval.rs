//! `rotrack eval`.

/// Arguments of `rotrack eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {}

/// Runs `rotrack eval`.
pub fn run(_args: EvalArgs) -> anyhow::Result<i32> {
    anyhow::bail!("'rotrack eval' is not built yet")
}
