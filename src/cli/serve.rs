//! `rotrack serve`: runs the TraX server over TCP when `TRAX_SOCKET` is set, else over the
//! descriptors named by `TRAX_IN` / `TRAX_OUT` or stdin/stdout (as libtrax's server chooses),
//! with trackers built by the tracking core from a preset, `--set` overrides and the objects'
//! TraX properties.

use crate::tracking::{self, Params};
use crate::trax::region::OutputKind;
use crate::trax::server::{self, Config, ParamsFactory, Version, exit};
use crate::trax::transport::{self, ExplicitFds, RetryPolicy};
use anyhow::Context;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Arguments of `rotrack serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Tracker preset.
    #[arg(long, default_value = "default")]
    pub preset: String,
    /// Folder of the NanoTrack v2 ONNX files for the `nano*` presets (same as `--set model_dir=DIR`).
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    /// Override a tracker parameter (dotted key), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// TraX protocol version to announce (4: multi-object capable; 3: legacy single object).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(3..=4))]
    pub trax_version: u8,
    /// Do not announce or accept several objects (v4).
    #[arg(long)]
    pub single_object: bool,
    /// Region kind of the replies: the rotated box as a 4-point polygon (default, so VOT's
    /// rotated-box evaluation sees the angle), its axis-aligned rectangle, or `auto` (the kind each
    /// object was given).
    #[arg(long, value_enum, default_value = "polygon")]
    pub output: OutputArg,
    /// Do not decode the predicted next frame (`00000041.jpg` after `00000040.jpg`) while the
    /// current one is tracked. A guess is used only when the requested path is the predicted one
    /// and the file is unchanged since it was read, so replies are the same either way.
    #[arg(long)]
    pub no_prefetch: bool,
    /// Guess only after frames of at least this many pixels (default: every frame; a threshold
    /// helps where the guess of a small frame costs the trackers more than its decode).
    #[arg(long, default_value_t = server::DEFAULT_PREFETCH_MIN_PIXELS)]
    pub prefetch_min_pixels: usize,
    /// `trax.name` announced in the hello.
    #[arg(long, default_value = "rotrack")]
    pub name: String,
    /// Log filter (e.g. `warn`, `debug`, `rotrack=trace`); default `warn`, or `RUST_LOG` if set.
    #[arg(long)]
    pub log_level: Option<String>,
    /// Append logs to this file instead of stderr.
    #[arg(long)]
    pub log_file: Option<PathBuf>,
    /// Socket mode: give up connecting to the client after this many seconds.
    #[arg(long, default_value_t = 30.0)]
    pub connect_timeout: f64,
    /// Socket mode: milliseconds between connection attempts.
    #[arg(long, default_value_t = 200)]
    pub connect_interval_ms: u64,
}

/// Region kind of the replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputArg {
    Auto,
    Rectangle,
    Polygon,
}

/// Runs `rotrack serve`; returns the exit status documented in `protocol/README.md`.
pub fn run(args: ServeArgs) -> anyhow::Result<i32> {
    init_logging(&args)?;
    let mut params = Params::preset(&args.preset)?;
    if let Some(dir) = &args.model {
        params.set_model_dir(dir);
    }
    for kv in &args.set {
        let (k, v) = kv
            .split_once('=')
            .with_context(|| format!("--set '{kv}': expected KEY=VALUE"))?;
        params.set(k.trim(), v.trim())?;
    }
    if !(args.connect_timeout.is_finite() && args.connect_timeout >= 0.0) {
        anyhow::bail!("--connect-timeout must be a non-negative number of seconds");
    }
    let config = Config {
        version: if args.trax_version == 3 {
            Version::V3
        } else {
            Version::V4
        },
        multiobject: !args.single_object,
        name: args.name.clone(),
        output: match args.output {
            OutputArg::Auto => None,
            OutputArg::Rectangle => Some(OutputKind::Rectangle),
            OutputArg::Polygon => Some(OutputKind::Polygon),
        },
        prefetch: !args.no_prefetch,
        prefetch_min_pixels: args.prefetch_min_pixels,
        ..Config::default()
    };
    let retry = RetryPolicy {
        interval: Duration::from_millis(args.connect_interval_ms.max(1)),
        timeout: Duration::from_secs_f64(args.connect_timeout),
    };
    let factory = Arc::new(ParamsFactory::new(params, tracking::build));
    // This thread runs the protocol loop and every frame's work: as rayon's worker 0 it takes
    // part in the tracker's parallel sections itself instead of handing each frame to the pool.
    if let Err(e) = rayon::ThreadPoolBuilder::new()
        .use_current_thread()
        .build_global()
    {
        tracing::debug!("rayon pool not built here: {e}");
    }
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let code = rt.block_on(serve(config, factory, retry));
    // stdin is read on a blocking thread that cannot be cancelled: do not wait for it.
    rt.shutdown_background();
    Ok(code)
}

async fn serve(config: Config, factory: Arc<ParamsFactory>, retry: RetryPolicy) -> i32 {
    // Register the handlers before the hello so an early signal is not lost.
    let shutdown = shutdown_signal();
    let port = match transport::socket_port_from_env() {
        Ok(p) => p,
        Err(e) => {
            tracing::error!("{e}");
            return exit::CONNECTION;
        }
    };
    let report = match port {
        Some(port) => match transport::connect(port, retry).await {
            Ok(stream) => {
                let (r, w) = stream.into_split();
                server::run_reporting(r, w, factory, config, shutdown).await
            }
            Err(e) => {
                tracing::error!("{e}");
                return exit::CONNECTION;
            }
        },
        None => match ExplicitFds::from_env().and_then(|fds| fds.open()) {
            Ok((reader, writer)) => {
                server::run_reporting(reader, writer, factory, config, shutdown).await
            }
            Err(e) => {
                tracing::error!("{e}");
                return exit::CONNECTION;
            }
        },
    };
    tracing::debug!(
        "session ended: {:?}; prefetch: {}",
        report.outcome,
        report.prefetch
    );
    report.outcome.exit_code()
}

/// Completes with the signal's name on SIGTERM or SIGINT (never, if handlers cannot be set).
fn shutdown_signal() -> impl std::future::Future<Output = &'static str> {
    use tokio::signal::unix::{SignalKind, signal};
    let term = signal(SignalKind::terminate());
    let int = signal(SignalKind::interrupt());
    async move {
        match (term, int) {
            (Ok(mut term), Ok(mut int)) => tokio::select! {
                _ = term.recv() => "SIGTERM",
                _ = int.recv() => "SIGINT",
            },
            (Err(e), _) | (_, Err(e)) => {
                tracing::warn!("cannot install signal handlers: {e}");
                std::future::pending().await
            }
        }
    }
}

fn init_logging(args: &ServeArgs) -> anyhow::Result<()> {
    use tracing_subscriber::EnvFilter;
    let filter = match &args.log_level {
        Some(l) => EnvFilter::try_new(l).with_context(|| format!("--log-level '{l}'"))?,
        None => EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("warn")),
    };
    // A client may merge stderr into the (non-blocking, see `transport::stdio`) stdout pipe: a log
    // line that finds it full is dropped, not reported with `eprintln!`, which would panic.
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(false)
        .with_target(false)
        .log_internal_errors(false);
    let res = match &args.log_file {
        Some(path) => {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path)
                .with_context(|| format!("cannot open log file {}", path.display()))?;
            builder.with_writer(std::sync::Mutex::new(file)).try_init()
        }
        None => builder.with_writer(std::io::stderr).try_init(),
    };
    res.map_err(|e| anyhow::anyhow!("cannot set up logging: {e}"))
}
