//! Speculative decoding of the next frame (`Config::prefetch`, `rotrack serve --no-prefetch`):
//! the replies of the real tracker on synthetic sequences are byte-for-byte those of a session
//! without prefetching, whatever the client requests (consecutive, skipping, repeating, out of
//! order, files rewritten, missing or corrupt when guessed); and on consecutive numbering the
//! guesses are actually used; a shutdown with a guess in flight still finishes the reply and exits
//! 143. No check depends on timing.

use rotrack::geometry::RotatedRect;
use rotrack::imaging::Planar;
use rotrack::synth::{FrameFormat, SynthConfig, generate};
use rotrack::tracking::{self, Estimate, Params, TrackError, Tracker};
use rotrack::trax::server::{
    self, Config, CreateError, Outcome, ParamsFactory, Report, TrackerFactory, Version,
};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};

const FRAMES: usize = 40;

/// A synthetic sequence of `FRAMES` frames in VOT layout; returns the dir and the initial region.
fn sequence(format: FrameFormat) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().expect("tempdir");
    let seq = generate(&SynthConfig {
        frames: FRAMES,
        format,
        ..SynthConfig::rotating().resized(160, 120)
    });
    seq.write_vot(dir.path()).expect("write frames");
    let r = seq.truth(0).bounding_rect();
    (dir, format!("{:.4},{:.4},{:.4},{:.4}", r.x, r.y, r.w, r.h))
}

/// Frame `t` (1-based) of the sequence in `dir`.
fn frame_path(dir: &Path, t: usize, format: FrameFormat) -> PathBuf {
    dir.join(format!("color/{t:08}.{}", format.extension()))
}

/// What the client sends.
#[derive(Debug, Clone)]
enum Req {
    /// v4 `initialize "<region>"` (no reply) or, in v3, `initialize "<image>" "<region>"` (a reply).
    Init(Option<String>, String),
    /// `frame "<image>"` (one reply: one object).
    Frame(String),
    /// v4 bare `initialize` (no reply).
    Reset,
}

fn quote(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// Runs one in-process session with the default preset, calling `before(k)` before sending
/// request `k` (after the replies to the earlier ones were read); returns every line after the
/// hello and the report.
async fn session(
    prefetch: bool,
    version: Version,
    reqs: &[Req],
    before: impl FnMut(usize),
) -> (Vec<String>, Report) {
    // The synthetic frames are small: guess after every frame.
    session_with(
        Config {
            prefetch,
            version,
            prefetch_min_pixels: 0,
            ..Config::default()
        },
        reqs,
        before,
    )
    .await
}

/// [`session`] with an explicit server configuration.
async fn session_with(
    config: Config,
    reqs: &[Req],
    mut before: impl FnMut(usize),
) -> (Vec<String>, Report) {
    let factory = Arc::new(ParamsFactory::new(
        Params::preset("default").expect("preset"),
        tracking::build,
    ));
    let (client, server_end) = tokio::io::duplex(1 << 16);
    let (sr, sw) = tokio::io::split(server_end);
    let h = tokio::spawn(server::run_reporting(
        sr,
        sw,
        factory,
        config,
        std::future::pending::<&'static str>(),
    ));
    let (cr, mut cw) = tokio::io::split(client);
    let mut lines = BufReader::new(cr).lines();
    // A safety net against a hung session only.
    let limit = Duration::from_secs(120);
    let mut next = async || {
        tokio::time::timeout(limit, lines.next_line())
            .await
            .expect("safety timeout")
            .expect("read")
            .unwrap_or_default()
    };
    assert!(next().await.starts_with("@@TRAX:hello "));
    let mut out = Vec::new();
    for (k, r) in reqs.iter().enumerate() {
        before(k);
        let (line, replies) = match r {
            Req::Init(Some(img), region) => (
                format!("@@TRAX:initialize \"{}\" \"{region}\"\n", quote(img)),
                true,
            ),
            Req::Init(None, region) => (format!("@@TRAX:initialize \"{region}\"\n"), false),
            Req::Frame(img) => (format!("@@TRAX:frame \"{}\"\n", quote(img)), true),
            Req::Reset => ("@@TRAX:initialize\n".to_string(), false),
        };
        cw.write_all(line.as_bytes()).await.expect("send");
        if replies {
            out.push(next().await);
        }
    }
    cw.write_all(b"@@TRAX:quit\n").await.expect("send quit");
    let report = tokio::time::timeout(limit, h)
        .await
        .expect("session ended")
        .expect("join");
    assert_eq!(report.outcome, Outcome::Quit, "{out:?}");
    for l in &out {
        assert!(l.starts_with("@@TRAX:state "), "{l}");
    }
    (out, report)
}

/// v4 requests: initialise, then the given frames (1-based numbers, `file://` references).
fn v4_requests(dir: &Path, region: &str, frames: &[usize], format: FrameFormat) -> Vec<Req> {
    let mut reqs = vec![Req::Init(None, region.to_string())];
    reqs.extend(
        frames
            .iter()
            .map(|&t| Req::Frame(format!("file://{}", frame_path(dir, t, format).display()))),
    );
    reqs
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_below_the_pixel_threshold_start_no_guess() {
    let (dir, region) = sequence(FrameFormat::Jpg);
    let all: Vec<usize> = (1..=10).collect();
    let reqs = v4_requests(dir.path(), &region, &all, FrameFormat::Jpg);
    // 160×120 = 19,200 pixels: the default (every frame), at the threshold, above it.
    for (min_pixels, started) in [
        (server::DEFAULT_PREFETCH_MIN_PIXELS, 10),
        (19_200, 10),
        (19_201, 0),
    ] {
        let config = Config {
            prefetch_min_pixels: min_pixels,
            ..Config::default()
        };
        let (_, report) = session_with(config, &reqs, |_| {}).await;
        assert_eq!(
            report.prefetch.started, started,
            "threshold {min_pixels}: {}",
            report.prefetch
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn consecutive_frames_give_the_same_replies_and_use_the_guesses() {
    let (dir, region) = sequence(FrameFormat::Jpg);
    let all: Vec<usize> = (1..=FRAMES).collect();
    let reqs = v4_requests(dir.path(), &region, &all, FrameFormat::Jpg);
    let (off, off_report) = session(false, Version::V4, &reqs, |_| {}).await;
    let (on, on_report) = session(true, Version::V4, &reqs, |_| {}).await;
    assert_eq!(off.len(), FRAMES);
    assert_eq!(on, off);
    assert_eq!(
        off_report.prefetch,
        Default::default(),
        "nothing is guessed with prefetching off"
    );
    let s = on_report.prefetch;
    // Frame 1 has no guess; every later frame was predicted; the guess after the last is dropped.
    assert_eq!(s.started, FRAMES as u64, "{s}");
    assert!(s.hits >= FRAMES as u64 - 2, "{s}");
    assert_eq!(s.wrong, 0, "{s}");
    // The tracker really depends on the frames (otherwise equal replies would prove nothing).
    assert!(off.windows(2).any(|w| w[0] != w[1]), "{off:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn version_3_initialize_and_frames_use_the_guesses_too() {
    let (dir, region) = sequence(FrameFormat::Png);
    let path = |t| {
        format!(
            "file:{}",
            frame_path(dir.path(), t, FrameFormat::Png).display()
        )
    };
    let mut reqs = vec![Req::Init(Some(path(1)), region.clone())];
    reqs.extend((2..=30).map(|t| Req::Frame(path(t))));
    // A re-initialisation on a later frame, then consecutive frames again.
    reqs.push(Req::Init(Some(path(35)), region));
    reqs.extend((36..=FRAMES).map(|t| Req::Frame(path(t))));
    let (off, _) = session(false, Version::V3, &reqs, |_| {}).await;
    let (on, report) = session(true, Version::V3, &reqs, |_| {}).await;
    assert_eq!(on, off);
    let s = report.prefetch;
    assert_eq!(
        s.wrong, 1,
        "only the re-initialisation was mispredicted: {s}"
    );
    assert!(s.hits >= 30 - 1 + 5 - 2, "{s}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_guesses_never_change_a_reply() {
    let (dir, region) = sequence(FrameFormat::Jpg);
    let file = |t| {
        format!(
            "file://{}",
            frame_path(dir.path(), t, FrameFormat::Jpg).display()
        )
    };
    let mut reqs = v4_requests(
        dir.path(),
        &region,
        &[1, 2, 3, 5, 9, 8, 8, 7, 10, 11, 11, 12, 30, 13],
        FrameFormat::Jpg,
    );
    // The same file under other spellings of its reference: not the predicted string, so a miss.
    reqs.push(Req::Frame(
        frame_path(dir.path(), 14, FrameFormat::Jpg)
            .display()
            .to_string(),
    ));
    reqs.push(Req::Frame(format!(
        "file:{}",
        frame_path(dir.path(), 15, FrameFormat::Jpg).display()
    )));
    reqs.push(Req::Frame(file(16)));
    // Reset and a new object mid-sequence, then a frame that is not the one after the last.
    reqs.extend([
        Req::Reset,
        Req::Init(None, region.clone()),
        Req::Frame(file(17)),
        Req::Frame(file(18)),
    ]);
    reqs.extend([
        Req::Reset,
        Req::Init(None, region),
        Req::Frame(file(25)),
        Req::Frame(file(26)),
    ]);
    let (off, _) = session(false, Version::V4, &reqs, |_| {}).await;
    let (on, report) = session(true, Version::V4, &reqs, |_| {}).await;
    assert_eq!(on, off);
    let s = report.prefetch;
    // Counted by hand from the requests above (string comparisons only, so exact).
    assert_eq!((s.hits, s.wrong), (6, 12), "{s}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_frame_rewritten_after_it_was_guessed_is_read_again() {
    let (dir, region) = sequence(FrameFormat::Png);
    let all: Vec<usize> = (1..=30).collect();
    let reqs = v4_requests(dir.path(), &region, &all, FrameFormat::Png);
    let original = session(false, Version::V4, &reqs, |_| {}).await.0;
    // Request k = 11 is frame 11: after the reply to frame 10 (while frame 11 was being guessed
    // or already decoded), frame 11 becomes frame 30's picture.
    let target = frame_path(dir.path(), 11, FrameFormat::Png);
    let replacement =
        std::fs::read(frame_path(dir.path(), 30, FrameFormat::Png)).expect("read frame 30");
    let before_bytes = std::fs::read(&target).expect("read frame 11");
    let overwrite = |k: usize| {
        if k == 11 {
            // Not needed for correctness: gives the guess time to finish reading the old file, so
            // the stale case is what gets exercised (printed below, not asserted).
            std::thread::sleep(Duration::from_millis(200));
            std::fs::write(&target, &replacement).expect("overwrite");
        }
    };
    let (on, report) = session(true, Version::V4, &reqs, overwrite).await;
    let (off, _) = session(false, Version::V4, &reqs, |_| {}).await;
    assert_ne!(
        off, original,
        "the new content must change the replies, or this test shows nothing"
    );
    assert_eq!(on, off);
    eprintln!("rewritten frame: {}", report.prefetch);

    // The worst case: the new content has the same length and modification time as the old one
    // (both PNGs padded with zeros after their end to the same length).
    let len = before_bytes.len().max(replacement.len());
    let (mut old, mut new) = (before_bytes, replacement);
    old.resize(len, 0);
    new.resize(len, 0);
    std::fs::write(&target, &old).expect("write padded old");
    let baseline = session(false, Version::V4, &reqs, |_| {}).await.0;
    assert_eq!(
        baseline, original,
        "zero padding after the PNG end does not change the decoded frame"
    );
    let mtime = std::fs::metadata(&target)
        .expect("metadata")
        .modified()
        .expect("mtime");
    let sneaky = |k: usize| {
        if k == 11 {
            std::thread::sleep(Duration::from_millis(200));
            std::fs::write(&target, &new).expect("overwrite");
            std::fs::File::options()
                .write(true)
                .open(&target)
                .and_then(|f| f.set_modified(mtime))
                .expect("mtime");
        }
    };
    let (on, report) = session(true, Version::V4, &reqs, sneaky).await;
    assert_eq!(
        on, off,
        "same length and mtime, other bytes: the stale guess must not be used"
    );
    eprintln!(
        "rewritten frame, same length and mtime: {}",
        report.prefetch
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn missing_and_corrupt_guesses_fixed_before_the_request_change_nothing() {
    let (dir, region) = sequence(FrameFormat::Jpg);
    let all: Vec<usize> = (1..=30).collect();
    let reqs = v4_requests(dir.path(), &region, &all, FrameFormat::Jpg);
    let (off, _) = session(false, Version::V4, &reqs, |_| {}).await;
    let missing = frame_path(dir.path(), 16, FrameFormat::Jpg);
    let corrupt = frame_path(dir.path(), 21, FrameFormat::Jpg);
    let good16 = std::fs::read(&missing).expect("read 16");
    let good21 = std::fs::read(&corrupt).expect("read 21");
    std::fs::remove_file(&missing).expect("remove 16");
    std::fs::write(&corrupt, &good21[..good21.len() / 3]).expect("truncate 21");
    let fix = |k: usize| {
        // Request k is frame k: each file is repaired after the reply to the frame before it.
        if k == 16 {
            std::thread::sleep(Duration::from_millis(200));
            std::fs::write(&missing, &good16).expect("create 16");
        }
        if k == 21 {
            std::thread::sleep(Duration::from_millis(200));
            std::fs::write(&corrupt, &good21).expect("repair 21");
        }
    };
    let (on, report) = session(true, Version::V4, &reqs, fix).await;
    assert_eq!(on, off);
    let s = report.prefetch;
    assert!(s.hits >= 30 - 4, "{s}");
    assert_eq!(
        s.hits + s.unusable,
        29,
        "every frame after the first was predicted: {s}"
    );
    eprintln!("missing/corrupt: {s}");
}

/// The binary: `--no-prefetch` gives the same output, byte for byte, and the debug log counts the
/// guesses used.
#[test]
fn the_binary_gives_the_same_output_with_and_without_prefetch() {
    let (dir, region) = sequence(FrameFormat::Jpg);
    let mut input = format!("@@TRAX:initialize \"{region}\"\n");
    for t in 1..=FRAMES {
        input.push_str(&format!(
            "@@TRAX:frame \"file://{}\"\n",
            frame_path(dir.path(), t, FrameFormat::Jpg).display()
        ));
    }
    input.push_str("@@TRAX:quit\n");
    let run = |extra: &[&str]| {
        use std::io::Write;
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_rotrack"))
            .args([
                "serve",
                "--log-level",
                "debug",
                "--prefetch-min-pixels",
                "0",
            ])
            .args(extra)
            .env_remove("TRAX_SOCKET")
            .env_remove("RUST_LOG")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn rotrack serve");
        child
            .stdin
            .take()
            .expect("stdin")
            .write_all(input.as_bytes())
            .expect("write");
        let out = child.wait_with_output().expect("wait");
        assert_eq!(out.status.code(), Some(0));
        (
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (with, log) = run(&[]);
    let (without, log_off) = run(&["--no-prefetch"]);
    assert_eq!(
        with.lines()
            .filter(|l| l.starts_with("@@TRAX:state "))
            .count(),
        FRAMES,
        "{with}"
    );
    assert_eq!(with, without);
    // The last debug line: "session ended: Quit; prefetch: N speculative decodes, H used, ...".
    let used = |log: &str| {
        let line = log.lines().find(|l| l.contains("session ended:"))?;
        line.split(" used")
            .next()?
            .rsplit(", ")
            .next()?
            .parse::<u64>()
            .ok()
    };
    assert!(used(&log).is_some_and(|n| n >= FRAMES as u64 - 2), "{log}");
    assert_eq!(used(&log_off), Some(0), "{log_off}");
    let help = std::process::Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["serve", "--help"])
        .output()
        .expect("help");
    assert!(String::from_utf8_lossy(&help.stdout).contains("--no-prefetch"));
}

/// Reports the initial region; `update` runs a hook first (to hold the frame's work open).
struct Held {
    target: RotatedRect,
    on_update: Option<Box<dyn FnMut() + Send>>,
}

impl Tracker for Held {
    fn initialize(&mut self, _frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        self.target = target;
        Ok(Estimate {
            region: target,
            confidence: 0.5,
            lost: false,
        })
    }
    fn update(&mut self, _frame: &Planar) -> Result<Estimate, TrackError> {
        if let Some(h) = self.on_update.as_mut() {
            h();
        }
        Ok(Estimate {
            region: self.target,
            confidence: 0.5,
            lost: false,
        })
    }
}

struct HeldFactory(Mutex<Option<Box<dyn FnMut() + Send>>>);

impl TrackerFactory for HeldFactory {
    fn create(&self, _props: &[(String, String)]) -> Result<Box<dyn Tracker>, CreateError> {
        let on_update = self.0.lock().expect("lock").take();
        Ok(Box::new(Held {
            target: RotatedRect::default(),
            on_update,
        }))
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_with_a_guess_in_flight_finishes_the_reply_and_stops() {
    let (dir, _) = sequence(FrameFormat::Jpg);
    let file = |t| {
        format!(
            "file://{}",
            frame_path(dir.path(), t, FrameFormat::Jpg).display()
        )
    };
    let (entered_tx, entered_rx) = mpsc::channel::<()>();
    let (release_tx, release_rx) = mpsc::channel::<()>();
    let hook: Box<dyn FnMut() + Send> = Box::new(move || {
        let _ = entered_tx.send(());
        let _ = release_rx.recv();
    });
    let factory = Arc::new(HeldFactory(Mutex::new(Some(hook))));
    let (sig_tx, sig_rx) = tokio::sync::oneshot::channel::<()>();
    let shutdown = async move {
        let _ = sig_rx.await;
        "SIGTERM"
    };
    let (client, server_end) = tokio::io::duplex(1 << 16);
    let (sr, sw) = tokio::io::split(server_end);
    let config = Config {
        prefetch_min_pixels: 0,
        ..Config::default()
    };
    let h = tokio::spawn(server::run_reporting(sr, sw, factory, config, shutdown));
    let (cr, mut cw) = tokio::io::split(client);
    let mut lines = BufReader::new(cr).lines();
    let limit = Duration::from_secs(60);
    let mut next = async || {
        tokio::time::timeout(limit, lines.next_line())
            .await
            .expect("safety timeout")
            .expect("read")
            .unwrap_or_default()
    };
    next().await;
    let state = "@@TRAX:state \"1.0000,2.0000,3.0000,4.0000\" \"confidence=0.5000\" ";
    cw.write_all(
        format!(
            "@@TRAX:initialize \"1,2,3,4\"\n@@TRAX:frame \"{}\"\n",
            file(1)
        )
        .as_bytes(),
    )
    .await
    .expect("send");
    assert_eq!(next().await, state);
    // Frame 2 is the guess made on frame 1; frame 3's guess starts before the tracker is entered.
    cw.write_all(format!("@@TRAX:frame \"{}\"\n", file(2)).as_bytes())
        .await
        .expect("send");
    tokio::task::spawn_blocking(move || entered_rx.recv())
        .await
        .expect("join")
        .expect("update entered");
    sig_tx.send(()).expect("signal");
    release_tx.send(()).expect("release");
    assert_eq!(next().await, state);
    assert_eq!(
        next().await,
        "@@TRAX:quit \"trax.reason=server stopped by SIGTERM\" "
    );
    let report = tokio::time::timeout(limit, h)
        .await
        .expect("session ended")
        .expect("join");
    assert_eq!(report.outcome.exit_code(), 143);
    assert_eq!(
        (report.prefetch.started, report.prefetch.hits),
        (2, 1),
        "{}",
        report.prefetch
    );
}

#[test]
fn sigterm_with_a_guess_in_flight_exits_143() {
    use std::io::{BufRead, Write};
    let (dir, region) = sequence(FrameFormat::Jpg);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .arg("serve")
        .env_remove("TRAX_SOCKET")
        .env_remove("RUST_LOG")
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn rotrack serve");
    let mut stdin = child.stdin.take().expect("stdin");
    let mut out = std::io::BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("hello");
    let frame = frame_path(dir.path(), 1, FrameFormat::Jpg);
    write!(
        stdin,
        "@@TRAX:initialize \"{region}\"\n@@TRAX:frame \"file://{}\"\n",
        frame.display()
    )
    .expect("write");
    line.clear();
    out.read_line(&mut line).expect("state");
    assert!(line.starts_with("@@TRAX:state "), "{line}");
    let killed = std::process::Command::new("kill")
        .arg("-TERM")
        .arg(child.id().to_string())
        .status()
        .expect("kill");
    assert!(killed.success());
    // A safety net only.
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = child.try_wait().expect("try_wait") {
            break s;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("rotrack serve did not exit");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(143));
    line.clear();
    out.read_line(&mut line).expect("quit");
    assert!(
        line.starts_with("@@TRAX:quit \"trax.reason=server stopped by SIGTERM\""),
        "{line}"
    );
    drop(stdin);
}
