//! Soak test: 10,000 frames through one `rotrack serve` process over a pipe, recording peak and
//! current RSS (`/proc/<pid>/status` VmHWM / VmRSS) at frame 1,000 and 10,000 and the mean time
//! per frame over the first and last 500 frames.
//!
//! Run: `nice -n 10 cargo test --test robust_soak -- --ignored --nocapture`
//! (`ROBUST_SOAK_FRAMES=N` changes the count, `ROBUST_SOAK_PRESET=name` the preset, default
//! `default`). The frames are 100 synthetic PNGs (`rotrack::synth`, 320×240) played forwards then
//! backwards, so the motion stays continuous. The test fails if a reply is not a `state`, if the
//! process exits early, or if RSS grows by more than 64 MiB between frame 1,000 and the end (a
//! leak); the times are printed, never asserted.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::Instant;

use rotrack::synth::{FrameFormat, SynthConfig, generate};

fn status_kib(pid: u32, key: &str) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("read /proc status");
    s.lines()
        .find_map(|l| {
            l.strip_prefix(key)
                .map(|v| v.trim().trim_end_matches("kB").trim().parse().unwrap_or(0))
        })
        .unwrap_or(0)
}

#[test]
#[ignore = "soak: nice -n 10 cargo test --test robust_soak -- --ignored --nocapture"]
fn ten_thousand_frames_through_one_server() {
    let total: usize = std::env::var("ROBUST_SOAK_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let preset = std::env::var("ROBUST_SOAK_PRESET").unwrap_or_else(|_| "default".into());
    let dir = tempfile::tempdir().expect("tempdir");
    let cfg = SynthConfig {
        frames: 100,
        format: FrameFormat::Png,
        ..SynthConfig::rotating()
    };
    let seq = generate(&cfg);
    seq.write_vot(dir.path()).expect("write synth frames");
    let paths: Vec<String> = (1..=100)
        .map(|t| {
            dir.path()
                .join(format!("color/{t:08}.png"))
                .display()
                .to_string()
        })
        .collect();
    let order: Vec<usize> = (0..100).chain((1..99).rev()).collect();
    let r = seq.truth(0).bounding_rect();

    let mut child = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["serve", "--preset", &preset])
        .env_remove("TRAX_SOCKET")
        .env_remove("RUST_LOG")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn rotrack serve");
    let pid = child.id();
    let mut stdin = child.stdin.take().expect("stdin");
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("hello");
    assert!(line.starts_with("@@TRAX:hello"), "{line}");
    writeln!(
        stdin,
        "@@TRAX:initialize \"{:.4},{:.4},{:.4},{:.4}\" ",
        r.x, r.y, r.w, r.h
    )
    .expect("write");

    let window = 500.min(total / 2).max(1);
    let (mut first_ms, mut last_ms) = (0.0, 0.0);
    let mut at_1k = (0, 0);
    for k in 0..total {
        let t = order[k % order.len()];
        let start = Instant::now();
        writeln!(stdin, "@@TRAX:frame \"file://{}\" ", paths[t]).expect("write frame");
        line.clear();
        out.read_line(&mut line).expect("read state");
        let ms = start.elapsed().as_secs_f64() * 1e3;
        assert!(line.starts_with("@@TRAX:state "), "frame {k}: {line}");
        if k < window {
            first_ms += ms / window as f64;
        }
        if k >= total - window {
            last_ms += ms / window as f64;
        }
        if k + 1 == 1_000.min(total) {
            at_1k = (status_kib(pid, "VmHWM:"), status_kib(pid, "VmRSS:"));
        }
    }
    let at_end = (status_kib(pid, "VmHWM:"), status_kib(pid, "VmRSS:"));
    writeln!(stdin, "@@TRAX:quit ").expect("write quit");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(0));
    eprintln!(
        "robust_soak ({preset}, {total} frames): at 1k VmHWM {} KiB VmRSS {} KiB; at {total} VmHWM {} KiB VmRSS {} KiB; \
         mean ms/frame first {window}: {first_ms:.2}, last {window}: {last_ms:.2}",
        at_1k.0, at_1k.1, at_end.0, at_end.1
    );
    assert!(
        at_end.1 <= at_1k.1 + 64 * 1024,
        "RSS grew from {} KiB at frame 1,000 to {} KiB at the end",
        at_1k.1,
        at_end.1
    );
}
