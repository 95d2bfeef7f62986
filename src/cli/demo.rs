//! `rotrack demo`.

/// Arguments of `rotrack demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {}

/// Runs `rotrack demo`.
pub fn run(_args: DemoArgs) -> anyhow::Result<i32> {
    anyhow::bail!("'rotrack demo' is not built yet")
}
