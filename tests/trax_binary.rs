//! Integration tests of the real `rotrack serve` binary over pipes and TCP: handshake, quit,
//! end of input, protocol errors, signals and socket mode. Timeouts here are only safety nets
//! against a hung child; no assertion depends on timing.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

const HELLO: &str = "@@TRAX:hello \"trax.version=4\" \"trax.name=rotrack\" \"trax.region=rectangle;polygon;\" \
                     \"trax.image=path;memory;buffer;\" \"trax.channels=color;\" \"trax.multiobject=1\" ";

fn serve(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rotrack"));
    c.arg("serve")
        .args(args)
        .env_remove("TRAX_SOCKET")
        .env_remove("RUST_LOG");
    c
}

fn spawn(mut c: Command) -> Child {
    c.stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn rotrack")
}

/// Waits for the child, killing it after a generous safety limit.
fn wait(child: &mut Child) -> ExitStatus {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(s) = child.try_wait().expect("try_wait") {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("rotrack serve did not exit");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn read_line(r: &mut impl BufRead) -> String {
    let mut l = String::new();
    r.read_line(&mut l).expect("read line");
    l
}

#[test]
fn hello_is_the_first_line_and_quit_exits_zero() {
    let mut child = spawn(serve(&[]));
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    assert_eq!(read_line(&mut out), format!("{HELLO}\n"));
    let mut stdin = child.stdin.take().expect("stdin");
    stdin.write_all(b"@@TRAX:quit \n").expect("write");
    // stdin stays open: the server must exit on quit alone.
    let status = wait(&mut child);
    assert_eq!(status.code(), Some(0));
    let mut rest = String::new();
    out.read_to_string(&mut rest).expect("read rest");
    assert_eq!(rest, "", "nothing may follow a client quit");
    drop(stdin);
}

#[test]
fn end_of_input_exits_zero() {
    let mut child = spawn(serve(&[]));
    drop(child.stdin.take());
    let status = wait(&mut child);
    assert_eq!(status.code(), Some(0));
    let mut out = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut out)
        .expect("read");
    assert_eq!(out, format!("{HELLO}\n"));
}

#[test]
fn version_3_and_single_object_hellos() {
    let out = serve(&["--trax-version", "3"])
        .stdin(Stdio::null())
        .output()
        .expect("run");
    let first = String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    assert!(
        first.starts_with("@@TRAX:hello \"trax.version=3\""),
        "{first}"
    );
    assert!(!first.contains("multiobject"), "{first}");
    let out = serve(&["--single-object"])
        .stdin(Stdio::null())
        .output()
        .expect("run");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("multiobject"));
    assert_eq!(out.status.code(), Some(0));
}

#[test]
fn frame_before_initialize_quits_with_a_reason() {
    let mut child = spawn(serve(&[]));
    let mut stdin = child.stdin.take().expect("stdin");
    stdin
        .write_all(b"@@TRAX:frame \"file:///nonexistent.jpg\" \n")
        .expect("write");
    let status = wait(&mut child);
    let mut out = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut out)
        .expect("read");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert!(lines[1].starts_with("@@TRAX:quit \"trax.reason="), "{out}");
    assert!(lines[1].contains("no object to track"), "{out}");
    assert_eq!(status.code(), Some(2));
}

#[test]
fn initialize_and_frame_give_a_state_or_a_clear_quit() {
    // Until the tracking core is merged, `tracking::build` is unavailable: the server must then
    // answer with quit + reason and a non-zero status; afterwards it must answer with a state.
    let dir = tempfile::tempdir().expect("tempdir");
    let frame = dir.path().join("f.png");
    image::RgbImage::from_fn(64, 48, |x, y| {
        image::Rgb([(x * 4) as u8, (y * 5) as u8, 90])
    })
    .save(&frame)
    .expect("png");
    let mut child = spawn(serve(&[]));
    let mut stdin = child.stdin.take().expect("stdin");
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    assert_eq!(read_line(&mut out), format!("{HELLO}\n"));
    let msg = format!(
        "@@TRAX:initialize \"20,15,20,16\" \n@@TRAX:frame \"file://{}\" \n",
        frame.display()
    );
    stdin.write_all(msg.as_bytes()).expect("write");
    let reply = read_line(&mut out);
    if reply.starts_with("@@TRAX:state \"") {
        assert!(reply.contains("\"confidence="), "{reply}");
        stdin.write_all(b"@@TRAX:quit \n").expect("write");
        assert_eq!(wait(&mut child).code(), Some(0));
    } else {
        assert!(reply.starts_with("@@TRAX:quit \"trax.reason="), "{reply}");
        assert_ne!(wait(&mut child).code(), Some(0));
    }
}

#[test]
fn bad_command_line_parameters_fail_before_the_hello() {
    let out = serve(&["--set", "no_such_param=1"])
        .stdin(Stdio::null())
        .output()
        .expect("run");
    assert_ne!(out.status.code(), Some(0));
    assert!(out.stdout.is_empty(), "no hello for a bad configuration");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown parameter 'no_such_param'"), "{err}");
    let out = serve(&["--preset", "no_such_preset"])
        .stdin(Stdio::null())
        .output()
        .expect("run");
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown preset"));
}

#[test]
fn sigterm_stops_the_server() {
    let mut child = spawn(serve(&[]));
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    assert_eq!(read_line(&mut out), format!("{HELLO}\n"));
    let killed = Command::new("kill")
        .arg("-TERM")
        .arg(child.id().to_string())
        .status()
        .expect("kill");
    assert!(killed.success());
    let status = wait(&mut child);
    assert_eq!(status.code(), Some(143));
    let rest = read_line(&mut out);
    assert!(
        rest.starts_with("@@TRAX:quit \"trax.reason=server stopped by SIGTERM\""),
        "{rest}"
    );
}

#[test]
fn socket_mode_gives_up_when_nobody_listens() {
    let port = TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port();
    let out = serve(&["--connect-timeout", "0.3", "--connect-interval-ms", "50"])
        .env("TRAX_SOCKET", port.to_string())
        .stdin(Stdio::null())
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(3));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "cannot connect to the TraX client at 127.0.0.1:{port}"
        )),
        "{err}"
    );
}

#[test]
fn socket_mode_bad_port_is_a_clear_error() {
    let out = serve(&[])
        .env("TRAX_SOCKET", "not-a-port")
        .stdin(Stdio::null())
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(3));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("TRAX_SOCKET='not-a-port' is not a port number")
    );
}

#[test]
fn socket_mode_talks_over_tcp_and_keeps_stdout_quiet() {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = listener.local_addr().expect("addr").port();
    let mut child = spawn({
        let mut c = serve(&[]);
        c.env("TRAX_SOCKET", port.to_string());
        c
    });
    let (stream, _) = listener.accept().expect("accept");
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .expect("timeout");
    let mut reader = BufReader::new(stream.try_clone().expect("clone"));
    assert_eq!(read_line(&mut reader), format!("{HELLO}\n"));
    let mut w = stream;
    w.write_all(b"@@TRAX:frame \"x.jpg\" \n").expect("write");
    assert!(
        read_line(&mut reader).starts_with("@@TRAX:quit \"trax.reason='frame' before 'initialize'")
    );
    assert_eq!(wait(&mut child).code(), Some(2));
    let mut out = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut out)
        .expect("read");
    assert_eq!(out, "", "stdout is not the protocol stream in socket mode");
}

#[test]
fn socket_mode_quit_exits_zero() {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = listener.local_addr().expect("addr").port();
    let mut child = spawn({
        let mut c = serve(&[]);
        c.env("TRAX_SOCKET", port.to_string());
        c
    });
    let (stream, _) = listener.accept().expect("accept");
    stream
        .set_read_timeout(Some(Duration::from_secs(60)))
        .expect("timeout");
    let mut reader = BufReader::new(stream.try_clone().expect("clone"));
    assert_eq!(read_line(&mut reader), format!("{HELLO}\n"));
    (&stream).write_all(b"@@TRAX:quit \n").expect("write");
    assert_eq!(wait(&mut child).code(), Some(0));
    assert_eq!(
        read_line(&mut reader),
        "",
        "the server closes the connection without sending quit"
    );
}

#[test]
fn log_file_receives_the_logs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = dir.path().join("serve.log");
    let c = serve(&["--log-file", log.to_str().expect("utf-8 path")]);
    let mut child = spawn(c);
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(b"@@TRAX:frame \"x.jpg\" \n")
        .expect("write");
    assert_eq!(wait(&mut child).code(), Some(2));
    let mut err = String::new();
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err)
        .expect("read");
    assert_eq!(err, "", "logs go to the file, not stderr");
    let text = std::fs::read_to_string(&log).expect("log file");
    assert!(text.contains("no object to track"), "{text}");
}
