//! The `rotrack` command line: parses arguments and runs the library's commands.

use clap::Parser;

/// rotrack — rotation-adaptive visual object tracker with a TraX server.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: rotrack::cli::Command,
}

fn main() {
    let cli = Cli::parse();
    match cli.command.run() {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("rotrack: {e:#}");
            std::process::exit(1);
        }
    }
}
