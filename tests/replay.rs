//! Replays every `protocol/recordings/*.trax` exchange against the in-process server, driven
//! over an in-memory pipe, with a deterministic echo tracker standing in for the tracking core.
//!
//! Recording format (one directive per line):
//! - `# ...` and blank lines: comments;
//! - `! version 3`, `! single-object`, `! output rectangle|polygon`, `! max-line N`: server options;
//! - `> TEXT`: the client sends `TEXT\n`; `>> TEXT`: sends `TEXT\r\n`;
//! - `< TEXT`: the next server line must equal `TEXT` (trailing spaces are not compared);
//! - `<~ TEXT`: the next server line must start with `TEXT`;
//! - `close`: the client closes its side (end of input);
//! - `exit N`: the session must end with exit status N and no further output.
//!
//! Placeholders: `<FRAMES>` is a temporary directory holding `00000001.jpg` … `00000012.jpg`
//! (64×48), `a b/"q".jpg`, `frame.png` and `garbage.jpg` (not an image); `<BUFFER>` is a
//! `data:image/png;…` frame and `<MEMORY>` an `image:64;48;rgb;…` frame.

use base64::Engine;
use rotrack::geometry::RotatedRect;
use rotrack::imaging::Planar;
use rotrack::tracking::{Estimate, Params, TrackError, Tracker};
use rotrack::trax::region::OutputKind;
use rotrack::trax::server::{self, Config, ParamsFactory, Version};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};

/// Test double: reports the initial target on every frame with confidence 0.5, and refuses
/// frames that are not 64×48 RGB (so a wrongly decoded frame shows up as an error).
struct Echo {
    target: Option<RotatedRect>,
}

impl Echo {
    fn check(frame: &Planar) -> Result<(), TrackError> {
        if frame.shape() == [3, 48, 64] {
            Ok(())
        } else {
            Err(TrackError::BadFrame(format!("shape {:?}", frame.shape())))
        }
    }
}

impl Tracker for Echo {
    fn initialize(&mut self, frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        Self::check(frame)?;
        self.target = Some(target);
        Ok(Estimate {
            region: target,
            confidence: 0.5,
            lost: false,
        })
    }

    fn update(&mut self, frame: &Planar) -> Result<Estimate, TrackError> {
        Self::check(frame)?;
        let region = self
            .target
            .ok_or_else(|| TrackError::Unavailable("update before initialize".into()))?;
        Ok(Estimate {
            region,
            confidence: 0.5,
            lost: false,
        })
    }
}

fn factory() -> Arc<ParamsFactory> {
    Arc::new(ParamsFactory::new(Params::default(), |_p: &Params| {
        Ok(Box::new(Echo { target: None }) as Box<dyn Tracker>)
    }))
}

const B64: base64::engine::GeneralPurpose = base64::engine::general_purpose::STANDARD;

fn test_image() -> image::RgbImage {
    image::RgbImage::from_fn(64, 48, |x, y| {
        image::Rgb([(x * 4) as u8, (y * 5) as u8, 128])
    })
}

struct Frames {
    _dir: tempfile::TempDir,
    path: PathBuf,
    buffer: String,
    memory: String,
}

fn make_frames() -> Frames {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().to_path_buf();
    let img = test_image();
    for i in 1..=12 {
        img.save(path.join(format!("{i:08}.jpg")))
            .expect("write jpg");
    }
    std::fs::create_dir_all(path.join("a b")).expect("mkdir");
    img.save_with_format(path.join("a b").join("\"q\".jpg"), image::ImageFormat::Jpeg)
        .expect("write jpg");
    img.save(path.join("frame.png")).expect("write png");
    std::fs::write(path.join("garbage.jpg"), b"this is not a jpeg").expect("write garbage");
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .expect("encode png");
    let buffer = format!("data:image/png;{}", B64.encode(png.into_inner()));
    let memory = format!("image:64;48;rgb;{}", B64.encode(img.as_raw()));
    Frames {
        _dir: dir,
        path,
        buffer,
        memory,
    }
}

enum Step {
    Send(String),
    Expect(String),
    ExpectPrefix(String),
    Close,
    Exit(i32),
}

fn bad<T>(n: usize, line: &str) -> T {
    panic!("recording line {}: cannot read {line:?}", n + 1)
}

fn parse_recording(text: &str, frames: &Frames) -> (Config, Vec<Step>) {
    let subst = |s: &str| {
        s.replace("<FRAMES>", &frames.path.display().to_string())
            .replace("<BUFFER>", &frames.buffer)
            .replace("<MEMORY>", &frames.memory)
    };
    let mut config = Config::default();
    let mut steps = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        if let Some(opt) = line.strip_prefix("! ") {
            let mut it = opt.split_whitespace();
            match (it.next(), it.next()) {
                (Some("version"), Some("3")) => config.version = Version::V3,
                (Some("single-object"), None) => config.multiobject = false,
                (Some("output"), Some("rectangle")) => config.output = Some(OutputKind::Rectangle),
                (Some("output"), Some("polygon")) => config.output = Some(OutputKind::Polygon),
                (Some("max-line"), Some(v)) => {
                    config.max_line = v.parse().unwrap_or_else(|_| bad(n, line))
                }
                _ => bad::<()>(n, line),
            }
        } else if let Some(t) = line.strip_prefix(">> ") {
            steps.push(Step::Send(format!("{}\r\n", subst(t))));
        } else if let Some(t) = line.strip_prefix("> ") {
            steps.push(Step::Send(format!("{}\n", subst(t))));
        } else if let Some(t) = line.strip_prefix("<~ ") {
            steps.push(Step::ExpectPrefix(subst(t)));
        } else if let Some(t) = line.strip_prefix("< ") {
            steps.push(Step::Expect(subst(t)));
        } else if line.trim() == "close" {
            steps.push(Step::Close);
        } else if let Some(code) = line.strip_prefix("exit ") {
            steps.push(Step::Exit(
                code.trim().parse().unwrap_or_else(|_| bad(n, line)),
            ));
        } else {
            bad::<()>(n, line);
        }
    }
    (config, steps)
}

/// Runs one recording; returns a description of the first mismatch.
async fn replay(path: &Path, frames: &Frames) -> Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    let (config, steps) = parse_recording(&text, frames);
    if !matches!(steps.last(), Some(Step::Exit(_))) {
        return Err("a recording must end with `exit N`".into());
    }
    let (client, server_end) = tokio::io::duplex(1 << 20);
    let (sr, sw) = tokio::io::split(server_end);
    let session = tokio::spawn(server::run(
        sr,
        sw,
        factory(),
        config,
        std::future::pending::<&'static str>(),
    ));
    let (cr, mut cw) = tokio::io::split(client);
    let mut lines = BufReader::new(cr).lines();
    // Safety net against a hung session; the checks themselves do not depend on timing.
    let limit = Duration::from_secs(60);
    let mut next = async || match tokio::time::timeout(limit, lines.next_line()).await {
        Ok(Ok(Some(l))) => Ok(l),
        Ok(Ok(None)) => Err("server closed its output".to_string()),
        Ok(Err(e)) => Err(e.to_string()),
        Err(_) => Err("no reply (timed out)".to_string()),
    };
    for (i, step) in steps.into_iter().enumerate() {
        match step {
            Step::Send(t) => {
                // The server may already have stopped (e.g. after an error): ignore write errors.
                let _ = cw.write_all(t.as_bytes()).await;
            }
            Step::Expect(want) => {
                let got = next()
                    .await
                    .map_err(|e| format!("step {i}: expected {want:?}: {e}"))?;
                if got.trim_end() != want.trim_end() {
                    return Err(format!(
                        "step {i}:\n  expected {want:?}\n  got      {got:?}"
                    ));
                }
            }
            Step::ExpectPrefix(want) => {
                let got = next()
                    .await
                    .map_err(|e| format!("step {i}: expected {want:?}...: {e}"))?;
                if !got.starts_with(&want) {
                    return Err(format!(
                        "step {i}:\n  expected {want:?}...\n  got      {got:?}"
                    ));
                }
            }
            Step::Close => {
                let _ = cw.shutdown().await;
            }
            Step::Exit(code) => {
                let outcome = tokio::time::timeout(limit, session)
                    .await
                    .map_err(|_| format!("step {i}: session did not end"))?
                    .map_err(|e| format!("step {i}: session task failed: {e}"))?;
                if outcome.exit_code() != code {
                    return Err(format!("step {i}: expected exit {code}, got {outcome:?}"));
                }
                if let Ok(extra) = next().await {
                    return Err(format!(
                        "step {i}: unexpected output after the end: {extra:?}"
                    ));
                }
                return Ok(());
            }
        }
    }
    Err("a recording must end with `exit N`".into())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replay_all_recordings() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("protocol/recordings");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("protocol/recordings")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "trax"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 10,
        "expected the recordings in {}",
        dir.display()
    );
    let frames = make_frames();
    let mut failures = Vec::new();
    for f in &files {
        if let Err(e) = replay(f, &frames).await {
            failures.push(format!(
                "{}: {e}",
                f.file_name().unwrap_or_default().to_string_lossy()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} recordings failed:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}
