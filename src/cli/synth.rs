//! `rotrack synth`.

/// Arguments of `rotrack synth`.
#[derive(Debug, clap::Args)]
pub struct SynthArgs {}

/// Runs `rotrack synth`.
pub fn run(_args: SynthArgs) -> anyhow::Result<i32> {
    anyhow::bail!("'rotrack synth' is not built yet")
}
