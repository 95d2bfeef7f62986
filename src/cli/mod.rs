//! The `rotrack` subcommands: argument structures and what each command runs.

pub mod bench;
pub mod demo;
pub mod eval;
pub mod models;
pub mod serve;
pub mod synth;
pub mod track;

/// A `rotrack` subcommand.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Serve the tracker over TraX (stdin/stdout, TRAX_IN/TRAX_OUT descriptors, or TCP with TRAX_SOCKET).
    Serve(serve::ServeArgs),
    /// Track a sequence or a whole dataset folder and write VOT-format results.
    Track(track::TrackArgs),
    /// Score result files against a dataset (one-pass and supervised metrics).
    Eval(eval::EvalArgs),
    /// Track and score several presets on a dataset and print one table.
    Bench(bench::BenchArgs),
    /// Track a synthetic (or given) sequence, print the score and draw the result.
    Demo(demo::DemoArgs),
    /// Write a synthetic sequence in VOT layout.
    Synth(synth::SynthArgs),
    /// List the network files of the learned presets and where they are found; `fetch` them.
    Models(models::ModelsArgs),
}

impl Command {
    /// Runs the command; returns the process exit status.
    pub fn run(self) -> anyhow::Result<i32> {
        match self {
            Command::Serve(a) => serve::run(a),
            Command::Track(a) => track::run(a),
            Command::Eval(a) => eval::run(a),
            Command::Bench(a) => bench::run(a),
            Command::Demo(a) => demo::run(a),
            Command::Synth(a) => synth::run(a),
            Command::Models(a) => models::run(a),
        }
    }
}
