//! A long mutation-fuzzing run (in place of `cargo fuzz`) over the TraX input surface: the line
//! reader, the message parser, the region parser and the image-reference parser and decoder.
//!
//! Run: `ROBUST_FUZZ_SECS=600 nice -n 10 cargo test --test robust_fuzz -- --ignored --nocapture`
//! (default 600 s; `ROBUST_FUZZ_SEED` changes the random stream). Seeds are the client lines of
//! `protocol/recordings/*.trax` plus hand-written edge cases; inputs are mutated (bit flips, byte
//! insertions/deletions, splices, dictionary tokens) and every one is driven through all parsers
//! under `catch_unwind`. Crashing inputs are written to `target/robust_fuzz_crashes/` and fail the
//! test. The short `fuzz_smoke` test runs the same loop for 2,000 inputs in every `cargo test`.

use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::{Duration, Instant};

use base64::Engine;
use rotrack::trax::image::ImageRef;
use rotrack::trax::message::{Parsed, parse_line};
use rotrack::trax::region::Region;
use rotrack::trax::transport::LineReader;

/// xorshift64* — deterministic and dependency-free.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const DICT: &[&str] = &[
    "@@TRAX:",
    "initialize",
    "frame",
    "state",
    "quit",
    "hello",
    "\"",
    "\\",
    "\\\"",
    "\\n",
    "=",
    ",",
    ";",
    " ",
    "\r",
    "\n",
    "mask:",
    "rect:",
    "poly:",
    "polygon:",
    "special:",
    "image:",
    "data:",
    "file://",
    "http://",
    "gray16",
    "gray8",
    "rgb",
    "image/png",
    "base64,",
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "-0",
    "0",
    "4294967296",
    "18446744073709551616",
    "-1",
    "99999999999",
    "trax.version=4",
    "rotrack.base=cfnet",
    "confidence=",
];

fn tiny_png(w: u32, h: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb([x as u8, y as u8, 7]));
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .expect("encode png");
    bytes
}

/// A PNG whose IHDR claims `w × h` (CRC fixed), with the tiny image's data.
fn png_claiming(w: u32, h: u32) -> Vec<u8> {
    let mut b = tiny_png(2, 2);
    b[16..20].copy_from_slice(&w.to_be_bytes());
    b[20..24].copy_from_slice(&h.to_be_bytes());
    let crc = crc32(&b[12..29]);
    b[29..33].copy_from_slice(&crc.to_be_bytes());
    b
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &x in data {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn b64(b: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(b)
}

/// Seed inputs: every client line of the recordings, plus edge cases.
fn seeds() -> Vec<Vec<u8>> {
    let mut out: Vec<Vec<u8>> = Vec::new();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("protocol/recordings");
    for entry in std::fs::read_dir(&dir).expect("recordings dir").flatten() {
        let text = std::fs::read_to_string(entry.path()).unwrap_or_default();
        for line in text.lines() {
            let line = line
                .replace("<FRAMES>", "/nonexistent")
                .replace("<BUFFER>", &b64(&tiny_png(3, 2)));
            let line = line.replace(
                "<MEMORY>",
                &format!("image:2;1;rgb;{}", b64(&[1, 2, 3, 4, 5, 6])),
            );
            if let Some(l) = line.strip_prefix(">> ") {
                out.push(format!("{l}\r").into_bytes());
            } else if let Some(l) = line.strip_prefix("> ") {
                out.push(l.as_bytes().to_vec());
            }
        }
    }
    assert!(
        out.len() > 20,
        "expected the recordings' client lines, found {}",
        out.len()
    );
    for extra in [
        format!("@@TRAX:frame \"data:image/png;{}\"", b64(&tiny_png(4, 3))),
        format!(
            "@@TRAX:frame \"data:image/png;{}\"",
            b64(&png_claiming(60_000, 60_000))
        ),
        format!(
            "@@TRAX:frame \"data:image/png;{}\"",
            b64(&png_claiming(9_000, 9_000))
        ),
        format!(
            "@@TRAX:frame \"data:image/png;{}\"",
            b64(&tiny_png(4, 3)[..40])
        ),
        format!(
            "@@TRAX:frame \"image:2;2;gray16;{}\"",
            b64(&[0, 1, 2, 3, 4, 5, 6, 7])
        ),
        "@@TRAX:initialize \"mask:0,0,4294967295,4294967295,1\"".into(),
        "@@TRAX:initialize \"mask:-5,-5,3,3,0,9\"".into(),
        "@@TRAX:initialize \"1e308,1e308,1e308,1e308\"".into(),
        "@@TRAX:initialize \"-10,-10,-5,-5\"".into(),
        "@@TRAX:initialize \"poly:1,1,1,1,1,1\"".into(),
        "@@TRAX:initialize \"1,2\"".into(),
    ] {
        out.push(extra.into_bytes());
    }
    out
}

fn mutate(rng: &mut Rng, seeds: &[Vec<u8>], base: &[u8]) -> Vec<u8> {
    let mut v = base.to_vec();
    for _ in 0..1 + rng.below(6) {
        match rng.below(8) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 => {
                let i = rng.below(v.len() + 1);
                v.insert(i, rng.next() as u8);
            }
            2 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = 1 + rng.below(8.min(v.len() - i));
                v.drain(i..i + n);
            }
            3 => {
                let t = DICT[rng.below(DICT.len())].as_bytes();
                let i = rng.below(v.len() + 1);
                v.splice(i..i, t.iter().copied());
            }
            4 => {
                // Splice the tail of another seed.
                let other = &seeds[rng.below(seeds.len())];
                let (i, j) = (rng.below(v.len() + 1), rng.below(other.len() + 1));
                v.truncate(i);
                v.extend_from_slice(&other[j..]);
            }
            5 if !v.is_empty() => {
                // Replace a digit run with an interesting number.
                let i = rng.below(v.len());
                let n = ["0", "-1", "nan", "1e400", "65536", "-0.0", ""][rng.below(7)];
                v.splice(i..(i + 1).min(v.len()), n.bytes());
            }
            6 if !v.is_empty() => {
                // Duplicate a chunk (long lines, repeated tokens).
                let i = rng.below(v.len());
                let chunk = v[i..(i + 1 + rng.below(32)).min(v.len())].to_vec();
                for _ in 0..1 + rng.below(4) {
                    v.splice(i..i, chunk.iter().copied());
                }
            }
            _ => {
                let i = rng.below(v.len() + 1);
                v.insert(
                    i,
                    [b'"', b'\\', b' ', b'=', b',', b';', b'\r', 0, 0xff][rng.below(9)],
                );
            }
        }
    }
    v.truncate(64 * 1024);
    v
}

/// Drives one input through every parser; panics propagate to the caller's `catch_unwind`.
fn exercise(rt: &tokio::runtime::Runtime, input: &[u8]) {
    // The line reader with a small cap, over the raw bytes (may hold many lines).
    let lines: Vec<Vec<u8>> = rt.block_on(async {
        let mut r = LineReader::new(tokio::io::BufReader::with_capacity(7, input), 256);
        let mut lines = Vec::new();
        while let Ok(Some(l)) = r.next_line().await {
            assert!(
                l.len() <= 256,
                "line reader returned {} bytes over its cap",
                l.len()
            );
            lines.push(l);
        }
        lines
    });
    for line in lines
        .iter()
        .map(|l| l.as_slice())
        .chain(std::iter::once(input))
    {
        let Parsed::Message(m) = parse_line(line) else {
            continue;
        };
        let reparsed = parse_line(m.to_line().trim_end_matches('\n').as_bytes());
        assert!(
            matches!(reparsed, Parsed::Message(_)),
            "a written message must read back"
        );
        for text in m.args.iter().chain(m.props.iter().map(|(_, v)| v)) {
            if let Ok(r) = Region::parse(text) {
                if let Ok(rr) = r.to_rotated() {
                    assert!(
                        rr.is_valid(),
                        "region '{text}' gave an invalid rotated rect {rr:?}"
                    );
                }
                let _ = r.to_text();
            }
            match ImageRef::parse(text) {
                Ok(ImageRef::Path(_)) | Err(_) => {}
                Ok(other) => {
                    if let Ok(f) = other.load() {
                        assert!(
                            f.iter().all(|v| v.is_finite()),
                            "non-finite pixels from '{text}'"
                        );
                    }
                }
            }
        }
    }
}

/// Runs the loop; returns (executions, crashing inputs, slowest execution).
fn fuzz(budget: Duration, max_execs: u64, seed: u64) -> (u64, Vec<Vec<u8>>, Duration) {
    let rt = tokio::runtime::Builder::new_current_thread()
        .build()
        .expect("runtime");
    let seeds = seeds();
    let mut corpus = seeds.clone();
    let mut rng = Rng(seed | 1);
    let mut crashes = Vec::new();
    let (start, mut execs, mut slowest) = (Instant::now(), 0u64, Duration::ZERO);
    let quiet = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    while execs < max_execs && start.elapsed() < budget {
        let input = if execs < seeds.len() as u64 {
            seeds[execs as usize].clone()
        } else if rng.below(20) == 0 {
            (0..rng.below(300)).map(|_| rng.next() as u8).collect()
        } else {
            let base = &corpus[rng.below(corpus.len())];
            mutate(&mut rng, &seeds, base)
        };
        let t = Instant::now();
        let ok = catch_unwind(AssertUnwindSafe(|| exercise(&rt, &input))).is_ok();
        slowest = slowest.max(t.elapsed());
        execs += 1;
        if !ok {
            crashes.push(input);
        } else if rng.below(50) == 0 && corpus.len() < 5_000 {
            // Keep some mutants as new bases so mutations stack.
            corpus.push(input);
        }
    }
    std::panic::set_hook(quiet);
    (execs, crashes, slowest)
}

fn report(execs: u64, crashes: &[Vec<u8>], slowest: Duration, secs: f64) {
    eprintln!(
        "robust_fuzz: {execs} executions in {secs:.0} s ({:.0}/s), {} crashes, slowest input {:.1} ms",
        execs as f64 / secs.max(1e-9),
        crashes.len(),
        slowest.as_secs_f64() * 1e3
    );
    if !crashes.is_empty() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/robust_fuzz_crashes");
        let _ = std::fs::create_dir_all(&dir);
        for (i, c) in crashes.iter().enumerate().take(50) {
            let _ = std::fs::write(dir.join(format!("crash-{i}.bin")), c);
        }
        panic!(
            "{} crashing inputs (first: {:?}), written to {}",
            crashes.len(),
            String::from_utf8_lossy(&crashes[0]),
            dir.display()
        );
    }
}

#[test]
fn fuzz_smoke() {
    let t = Instant::now();
    let (execs, crashes, slowest) = fuzz(Duration::from_secs(3600), 2_000, 7);
    assert_eq!(execs, 2_000);
    report(execs, &crashes, slowest, t.elapsed().as_secs_f64());
}

#[test]
#[ignore = "long fuzzing run: ROBUST_FUZZ_SECS=600 cargo test --test robust_fuzz -- --ignored --nocapture"]
fn fuzz_long() {
    let secs: u64 = std::env::var("ROBUST_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let seed: u64 = std::env::var("ROBUST_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5eed);
    let t = Instant::now();
    let (execs, crashes, slowest) = fuzz(Duration::from_secs(secs), u64::MAX, seed);
    report(execs, &crashes, slowest, t.elapsed().as_secs_f64());
}
