//! `rotrack models` and its fetch against a local HTTP server on 127.0.0.1 started here: a good
//! fetch, a wrong checksum, a connection cut mid-file, a refused connection, and the cache left
//! with whole files only. The library tests serve generated files; the CLI tests serve the real
//! NanoTrack v2 files from `../shared/models` (SKIPPED when absent).

use rotrack::models::{self, Fetched, ModelFile, ModelSet, ModelsError};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// What the server answers for one path: the body, or only its first `cut` bytes (the
/// Content-Length still announcing the whole body) before the connection is closed.
#[derive(Clone)]
struct Route {
    body: Vec<u8>,
    cut: Option<usize>,
}

/// Serves `routes` on 127.0.0.1 (one request per connection) until the test process ends;
/// returns the base URL.
fn serve(routes: HashMap<String, Route>) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    std::thread::spawn(move || {
        for conn in listener.incoming().flatten() {
            answer(conn, &routes);
        }
    });
    format!("http://127.0.0.1:{port}")
}

fn answer(mut conn: TcpStream, routes: &HashMap<String, Route>) {
    let mut reader = BufReader::new(conn.try_clone().unwrap());
    let mut request = String::new();
    let _ = reader.read_line(&mut request);
    let mut line = String::new();
    while reader.read_line(&mut line).is_ok_and(|n| n > 2) {
        line.clear();
    }
    let path = request.split_whitespace().nth(1).unwrap_or("");
    let Some(route) = routes.get(path) else {
        let _ = conn
            .write_all(b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n");
        return;
    };
    let head = format!(
        "HTTP/1.1 200 OK\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
        route.body.len()
    );
    let sent = route.cut.unwrap_or(route.body.len());
    let _ = conn.write_all(head.as_bytes());
    let _ = conn.write_all(&route.body[..sent]);
    let _ = conn.shutdown(std::net::Shutdown::Both);
}

fn sha256(b: &[u8]) -> String {
    Sha256::digest(b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect()
}

/// A set of two generated files published under `base`.
fn test_set(base: &str) -> (ModelSet, Vec<Vec<u8>>) {
    let bodies: Vec<Vec<u8>> = (0..2u32)
        .map(|k| {
            (0..150_000u32)
                .map(|i| (i.wrapping_mul(31 + k) >> 3) as u8)
                .collect()
        })
        .collect();
    let files = bodies
        .iter()
        .enumerate()
        .map(|(k, b)| ModelFile {
            name: format!("net{k}.onnx"),
            size: b.len() as u64,
            sha256: sha256(b),
            url: format!("{base}/set/net{k}.onnx"),
        })
        .collect();
    let set = ModelSet {
        name: "set".into(),
        title: "Test set".into(),
        presets: vec!["test".into()],
        files,
    };
    (set, bodies)
}

fn routes(set: &ModelSet, bodies: &[Vec<u8>], prefix: &str) -> HashMap<String, Route> {
    set.files
        .iter()
        .zip(bodies)
        .map(|(f, b)| {
            let route = Route {
                body: b.clone(),
                cut: None,
            };
            (format!("{prefix}/{}", f.name), route)
        })
        .collect()
}

/// File names in `dir` (temporary files included).
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn good_fetch_verifies_and_keeps_whole_files() {
    let (mut set, bodies) = test_set("");
    let base = serve(routes(&set, &bodies, "/set"));
    for f in &mut set.files {
        f.url = format!("{base}/set/{}", f.name);
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("set");
    let got = models::fetch(&set, &dir, None).unwrap();
    assert_eq!(
        got,
        vec![
            ("net0.onnx".to_string(), Fetched::Downloaded(150_000)),
            ("net1.onnx".to_string(), Fetched::Downloaded(150_000)),
        ]
    );
    assert_eq!(listing(&dir), ["net0.onnx", "net1.onnx"]);
    assert_eq!(std::fs::read(dir.join("net1.onnx")).unwrap(), bodies[1]);
    assert!(set.missing_in(&dir).is_empty());
    // A second fetch keeps intact files; a damaged one is downloaded again.
    std::fs::write(dir.join("net0.onnx"), b"damaged").unwrap();
    let again = models::fetch(&set, &dir, None).unwrap();
    assert_eq!(again[0].1, Fetched::Downloaded(150_000));
    assert_eq!(again[1].1, Fetched::Present);
    assert_eq!(std::fs::read(dir.join("net0.onnx")).unwrap(), bodies[0]);
}

#[test]
fn wrong_checksum_writes_nothing() {
    let (set, mut bodies) = test_set("");
    bodies[1][1000] ^= 0xFF;
    let base = serve(routes(&set, &bodies, "/mirror"));
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("set");
    let err = models::fetch(&set, &dir, Some(&format!("{base}/mirror/"))).unwrap_err();
    let ModelsError::Checksum { expected, got, .. } = &err else {
        panic!("{err}")
    };
    assert_eq!(expected, &set.files[1].sha256);
    assert_eq!(got, &sha256(&bodies[1]));
    let text = err.to_string();
    assert!(
        text.contains("/mirror/net1.onnx") && text.contains("nothing was written"),
        "{text}"
    );
    // The first file was whole and stays; the bad one left no trace.
    assert_eq!(listing(&dir), ["net0.onnx"]);
}

#[test]
fn connection_cut_mid_file_writes_nothing() {
    let (set, bodies) = test_set("");
    let mut r = routes(&set, &bodies, "/m");
    for route in r.values_mut() {
        route.cut = Some(60_000);
    }
    let base = serve(r);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("set");
    let err = models::fetch(&set, &dir, Some(&format!("{base}/m"))).unwrap_err();
    let text = err.to_string();
    assert!(text.contains(&format!("{base}/m/net0.onnx")), "{text}");
    assert!(text.contains(&set.files[0].sha256), "{text}");
    assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));
}

#[test]
fn refused_connection_and_missing_file_say_how_to_fetch_by_hand() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let (set, _) = test_set(&format!("http://127.0.0.1:{port}"));
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("set");
    let err = models::fetch(&set, &dir, None).unwrap_err();
    assert!(matches!(err, ModelsError::Download { .. }), "{err}");
    let text = err.to_string();
    for f in &set.files {
        assert!(text.contains(&f.url) && text.contains(&f.sha256), "{text}");
    }
    let base = serve(HashMap::new());
    let err = models::fetch(&set, &dir, Some(&base)).unwrap_err();
    assert!(err.to_string().contains("404"), "{err}");
    assert!(listing(&dir).is_empty());
}

// ------------------------------------------------------------------------------------- the CLI

fn shared_models() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models/nanotrackv2");
    let set = models::nanotrack_v2();
    if set.missing_in(&dir).is_empty() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: {} lacks the NanoTrack v2 files", dir.display());
        None
    }
}

/// `rotrack ARGS` with `home` as HOME and XDG_CACHE_HOME unset, no ROTRACK_MODELS, no proxy.
fn rotrack(home: &Path, args: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rotrack"));
    cmd.args(args).env("HOME", home);
    for v in [
        "XDG_CACHE_HOME",
        "ROTRACK_MODELS",
        "http_proxy",
        "HTTP_PROXY",
        "https_proxy",
        "HTTPS_PROXY",
        "all_proxy",
        "ALL_PROXY",
    ] {
        cmd.env_remove(v);
    }
    cmd.output().unwrap()
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

#[test]
fn cli_fetch_from_a_local_mirror_fills_the_cache() {
    let Some(src) = shared_models() else { return };
    let set = models::nanotrack_v2();
    let bodies: Vec<Vec<u8>> = set
        .files
        .iter()
        .map(|f| std::fs::read(src.join(&f.name)).unwrap())
        .collect();
    let base = serve(routes(&set, &bodies, "/nanotrackv2"));
    let home = tempfile::tempdir().unwrap();
    let before = rotrack(home.path(), &["models"]);
    assert_eq!(before.status.code(), Some(2), "{}", text(&before));
    assert!(
        text(&before).contains("rotrack models fetch"),
        "{}",
        text(&before)
    );

    let from = format!("{base}/nanotrackv2");
    let out = rotrack(home.path(), &["models", "fetch", "--from", &from]);
    assert!(out.status.success(), "{}", text(&out));
    println!("{}", text(&out));
    let cache = home.path().join(".cache/rotrack/models/nanotrackv2");
    assert_eq!(
        listing(&cache),
        ["nanotrack_backbone_sim.onnx", "nanotrack_head_sim.onnx"]
    );
    assert!(text(&out).contains("nanotrack_head_sim.onnx: downloaded 726198 bytes, checksum ok"));

    let after = rotrack(home.path(), &["models"]);
    assert_eq!(after.status.code(), Some(0), "{}", text(&after));
    let t = text(&after);
    assert!(
        t.contains("nanotrack_backbone_sim.onnx ok, nanotrack_head_sim.onnx ok"),
        "{t}"
    );
    assert!(t.contains(&format!("used: {}", cache.display())), "{t}");
}

#[test]
fn cli_fetch_offline_fails_with_url_and_checksum() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let home = tempfile::tempdir().unwrap();
    let from = format!("http://127.0.0.1:{port}/nanotrackv2");
    let out = rotrack(home.path(), &["models", "fetch", "--from", &from]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let t = text(&out);
    let set = models::nanotrack_v2();
    for f in &set.files {
        assert!(t.contains(&f.url) && t.contains(&f.sha256), "{t}");
    }
    assert!(!t.contains("panicked"), "{t}");
    let cache = home.path().join(".cache/rotrack/models/nanotrackv2");
    assert!(listing(&cache).is_empty(), "{:?}", listing(&cache));
}

#[test]
fn nano_preset_without_files_says_how_to_get_them() {
    let home = tempfile::tempdir().unwrap();
    let data = home.path().join("data");
    let mut cfg = rotrack::synth::SynthConfig::translating();
    cfg.frames = 3;
    rotrack::synth::generate(&cfg)
        .write_vot(&data.join(&cfg.name))
        .unwrap();
    let out_dir = home.path().join("out");
    let out = rotrack(
        home.path(),
        &[
            "track",
            &data.display().to_string(),
            "--preset",
            "nano",
            "--out",
            &out_dir.display().to_string(),
        ],
    );
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(t.contains("rotrack models fetch"), "{t}");
    assert!(t.contains(".cache/rotrack/models/nanotrackv2"), "{t}");
    assert!(
        t.contains("sha256 530bdd0cd00f19afab79a863e71ba71e3312395a5dc9151af675082bdaaa2fc4"),
        "{t}"
    );
}
