//! Bad input to the real `rotrack serve` binary, beyond `tests/trax_*.rs`: binary junk, regions
//! that are infinite, negative, too short or outside the image, unreadable / truncated / empty /
//! mislabelled / huge-header images, EOF inside a line, `quit` mid-sequence and a client that closes
//! the socket. Each test backs a row of the bad-input table in `protocol/README.md`. Timeouts are
//! safety nets against a hung child only.

use std::io::{BufRead, BufReader, Cursor, Read, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn serve() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rotrack"));
    c.arg("serve")
        .env_remove("TRAX_SOCKET")
        .env_remove("RUST_LOG");
    c
}

fn wait(child: &mut Child) -> i32 {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        if let Some(s) = child.try_wait().expect("try_wait") {
            return s.code().unwrap_or(-1);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("rotrack serve did not exit");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Writes `input` to a fresh server, closes stdin, returns (stdout lines after the hello, status).
fn session(input: &[u8]) -> (Vec<String>, i32) {
    let mut child = serve()
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn rotrack");
    let mut stdin = child.stdin.take().expect("stdin");
    // The server may exit (and close the pipe) before reading everything: ignore EPIPE.
    let _ = stdin.write_all(input);
    drop(stdin);
    let mut out = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut out)
        .expect("read stdout");
    let code = wait(&mut child);
    let mut lines: Vec<String> = out.lines().map(str::to_string).collect();
    assert!(
        lines.first().is_some_and(|l| l.starts_with("@@TRAX:hello")),
        "no hello: {out}"
    );
    lines.remove(0);
    (lines, code)
}

/// A textured 64×48 RGB PNG.
fn png_bytes() -> Vec<u8> {
    let img = image::RgbImage::from_fn(64, 48, |x, y| {
        image::Rgb([(x * 4) as u8, (y * 5) as u8, ((x ^ y) * 8) as u8])
    });
    let mut b = Vec::new();
    image::DynamicImage::ImageRgb8(img)
        .write_to(&mut Cursor::new(&mut b), image::ImageFormat::Png)
        .expect("png");
    b
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write file");
    p
}

fn init_frame(region: &str, image: &Path) -> Vec<u8> {
    format!(
        "@@TRAX:initialize \"{region}\" \n@@TRAX:frame \"file://{}\" \n",
        image.display()
    )
    .into_bytes()
}

fn assert_quit(lines: &[String], code: i32, expected_code: i32, reason_part: &str) {
    assert_eq!(code, expected_code, "{lines:?}");
    let last = lines.last().map(String::as_str).unwrap_or_default();
    assert!(last.starts_with("@@TRAX:quit \"trax.reason="), "{lines:?}");
    assert!(
        last.contains(reason_part),
        "expected '{reason_part}' in {last}"
    );
}

fn state_numbers(line: &str) -> Vec<f64> {
    let region = line
        .strip_prefix("@@TRAX:state \"")
        .and_then(|r| r.split('"').next())
        .unwrap_or_default();
    region
        .split(',')
        .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn binary_junk_lines_are_ignored() {
    let mut input = vec![0u8, 0xff, 0xfe, b'\n', 0x1b, b'[', b'2', b'J', b'\r', b'\n'];
    input
        .extend_from_slice(b"@@TRAX:\xff\xfe \"x\"\n@@TRAX:frame\x00 \"junk\"\n\x00@@TRAX:quit \n");
    input.extend(
        (0..4096u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8)
            .filter(|&b| b != b'@'),
    );
    input.push(b'\n');
    let (lines, code) = session(&input);
    assert_eq!(code, 0, "{lines:?}");
    assert!(lines.is_empty(), "junk must produce no reply: {lines:?}");
}

#[test]
fn infinite_region_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "f.png", &png_bytes());
    let (lines, code) = session(&init_frame("inf,0,10,10", &img));
    assert_quit(&lines, code, 2, "non-finite");
}

#[test]
fn negative_size_region_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "f.png", &png_bytes());
    let (lines, code) = session(&init_frame("10,10,-5,-5", &img));
    assert_quit(&lines, code, 2, "has no area");
}

#[test]
fn polygon_with_two_points_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "f.png", &png_bytes());
    let (lines, code) = session(&init_frame("poly:1,2,30,40", &img));
    assert_quit(&lines, code, 2, "4 numbers");
}

#[test]
fn region_outside_the_image_gives_finite_states() {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "f.png", &png_bytes());
    let mut input = init_frame("1000,-500,20,20", &img);
    input.extend_from_slice(
        format!("@@TRAX:frame \"file://{}\" \n@@TRAX:quit \n", img.display()).as_bytes(),
    );
    let (lines, code) = session(&input);
    assert_eq!(code, 0, "{lines:?}");
    assert_eq!(lines.len(), 2, "{lines:?}");
    for l in &lines {
        let v = state_numbers(l);
        assert_eq!(
            v.len(),
            8,
            "the default reply is the rotated box as a polygon: {l}"
        );
        assert!(v.iter().all(|x| x.is_finite()), "{l}");
    }
}

#[test]
fn zero_byte_image_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "empty.png", b"");
    let (lines, code) = session(&init_frame("10,10,20,20", &img));
    assert_quit(&lines, code, 2, "cannot decode image");
}

#[test]
fn truncated_png_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let full = png_bytes();
    let img = write(dir.path(), "cut.png", &full[..full.len() / 2]);
    let (lines, code) = session(&init_frame("10,10,20,20", &img));
    assert_quit(&lines, code, 2, "cannot decode image");
}

#[test]
fn wrong_extension_is_decoded_by_content_or_refused_cleanly() {
    // A PNG named .jpg: decoded from its content, or refused with a reason; never a crash.
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "really_png.jpg", &png_bytes());
    let (lines, code) = session(&init_frame("10,10,20,20", &img));
    match code {
        0 => assert!(
            lines.len() == 1 && lines[0].starts_with("@@TRAX:state "),
            "{lines:?}"
        ),
        _ => assert_quit(&lines, code, 2, "bad frame"),
    }
    // Text named .png: refused.
    let txt = write(dir.path(), "text.png", b"not an image at all\n");
    let (lines, code) = session(&init_frame("10,10,20,20", &txt));
    assert_quit(&lines, code, 2, "cannot decode image");
}

#[test]
fn unreadable_image_path_is_refused() {
    // A directory cannot be read as a file (permission bits do not stop root, a directory does).
    let dir = tempfile::tempdir().expect("tempdir");
    let (lines, code) = session(&init_frame("10,10,20,20", dir.path()));
    assert_quit(&lines, code, 2, "cannot read image");
}

#[test]
fn png_header_claiming_huge_dimensions_is_refused_before_decoding() {
    let mut b = png_bytes();
    b[16..20].copy_from_slice(&60_000u32.to_be_bytes());
    b[20..24].copy_from_slice(&60_000u32.to_be_bytes());
    // Fix the IHDR CRC so the decoder reads the header as valid.
    let mut c = 0xFFFF_FFFFu32;
    for &x in &b[12..29] {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    b[29..33].copy_from_slice(&(!c).to_be_bytes());
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "huge.png", &b);
    let (lines, code) = session(&init_frame("10,10,20,20", &img));
    assert_quit(&lines, code, 2, "60000");
}

#[test]
fn eof_in_the_middle_of_a_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "f.png", &png_bytes());
    // After a good frame, the input ends inside a frame message (no closing quote, no newline).
    let mut input = init_frame("10,10,20,20", &img);
    input.extend_from_slice(format!("@@TRAX:frame \"file://{}", img.display()).as_bytes());
    let (lines, code) = session(&input);
    // The final unterminated line is still a line: it is answered, then end of input exits 0.
    assert_eq!(code, 0, "{lines:?}");
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(
        lines.iter().all(|l| l.starts_with("@@TRAX:state ")),
        "{lines:?}"
    );
    // EOF in the middle of the prefix: ignored, exit 0.
    let mut input = init_frame("10,10,20,20", &img);
    input.extend_from_slice(b"@@TR");
    let (lines, code) = session(&input);
    assert_eq!((lines.len(), code), (1, 0), "{lines:?}");
}

#[test]
fn quit_mid_sequence_stops_at_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "f.png", &png_bytes());
    let frame = format!("@@TRAX:frame \"file://{}\" \n", img.display());
    let mut input = init_frame("10,10,20,20", &img);
    input.extend_from_slice(frame.as_bytes());
    input.extend_from_slice(b"@@TRAX:quit \"reason=abort\" \n");
    input.extend_from_slice(frame.as_bytes());
    let (lines, code) = session(&input);
    assert_eq!(code, 0, "{lines:?}");
    assert_eq!(
        lines.len(),
        2,
        "two states, then nothing after quit: {lines:?}"
    );
}

/// Socket mode: initialise, get one state, write `tail` and close the connection; returns the status.
fn socket_session_closed_after(tail: &[u8]) -> i32 {
    let dir = tempfile::tempdir().expect("tempdir");
    let img = write(dir.path(), "f.png", &png_bytes());
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = listener.local_addr().expect("addr").port();
    let mut child = serve()
        .env("TRAX_SOCKET", port.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let (sock, _) = listener.accept().expect("accept");
    let mut reader = BufReader::new(sock.try_clone().expect("clone"));
    let mut line = String::new();
    reader.read_line(&mut line).expect("hello");
    assert!(line.starts_with("@@TRAX:hello"), "{line}");
    let mut w = sock;
    w.write_all(&init_frame("10,10,20,20", &img))
        .expect("write");
    line.clear();
    reader.read_line(&mut line).expect("state");
    assert!(line.starts_with("@@TRAX:state "), "{line}");
    w.write_all(tail).expect("write");
    w.shutdown(std::net::Shutdown::Both).expect("shutdown");
    drop(w);
    drop(reader);
    let code = wait(&mut child);
    let mut out = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut out)
        .expect("read");
    assert_eq!(out, "", "stdout stays quiet in socket mode");
    code
}

#[test]
fn client_closing_the_socket_between_messages_exits_zero() {
    assert_eq!(socket_session_closed_after(b""), 0);
}

#[test]
fn client_closing_the_socket_inside_a_message_processes_the_partial_line() {
    // As on a pipe, the unterminated last line is a line: here `frame "file://` with an empty
    // image reference, which is bad input (exit 2; the quit cannot be delivered).
    assert_eq!(socket_session_closed_after(b"@@TRAX:frame \"file://"), 2);
}
