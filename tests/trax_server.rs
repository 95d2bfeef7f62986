//! In-process tests of the server state machine that need special tracker doubles: a tracker
//! that panics, a factory that is unavailable, a shutdown that arrives while a reply is being
//! computed, and per-object properties reaching the factory.

use rotrack::geometry::RotatedRect;
use rotrack::imaging::Planar;
use rotrack::tracking::{Estimate, TrackError, Tracker};
use rotrack::trax::server::{self, Config, CreateError, Outcome, TrackerFactory};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{
    AsyncBufReadExt, AsyncWriteExt, BufReader, DuplexStream, Lines, ReadHalf, WriteHalf,
};

type Closure = dyn Fn(&[(String, String)]) -> Result<Box<dyn Tracker>, CreateError> + Send + Sync;

struct Factory(Box<Closure>);

impl TrackerFactory for Factory {
    fn create(&self, props: &[(String, String)]) -> Result<Box<dyn Tracker>, CreateError> {
        (self.0)(props)
    }
}

/// Reports a fixed estimate; `update` optionally runs a hook first.
struct Fixed {
    confidence: f64,
    on_update: Option<Box<dyn FnMut() + Send>>,
    target: RotatedRect,
}

impl Tracker for Fixed {
    fn initialize(&mut self, _frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        self.target = target;
        Ok(Estimate {
            region: target,
            confidence: self.confidence,
            lost: false,
        })
    }
    fn update(&mut self, _frame: &Planar) -> Result<Estimate, TrackError> {
        if let Some(h) = self.on_update.as_mut() {
            h();
        }
        Ok(Estimate {
            region: self.target,
            confidence: self.confidence,
            lost: false,
        })
    }
}

struct Panicky;

impl Tracker for Panicky {
    fn initialize(
        &mut self,
        _frame: &Planar,
        _target: RotatedRect,
    ) -> Result<Estimate, TrackError> {
        panic!("test double panics on purpose")
    }
    fn update(&mut self, _frame: &Planar) -> Result<Estimate, TrackError> {
        panic!("test double panics on purpose")
    }
}

struct Client {
    lines: Lines<BufReader<ReadHalf<DuplexStream>>>,
    w: WriteHalf<DuplexStream>,
}

impl Client {
    async fn send(&mut self, s: &str) {
        self.w.write_all(s.as_bytes()).await.expect("send");
    }
    async fn line(&mut self) -> String {
        tokio::time::timeout(Duration::from_secs(60), self.lines.next_line())
            .await
            .expect("safety timeout")
            .expect("read")
            .unwrap_or_default()
    }
}

fn start<S>(factory: Factory, shutdown: S) -> (Client, tokio::task::JoinHandle<Outcome>)
where
    S: std::future::Future<Output = &'static str> + Send + 'static,
{
    let (client, server_end) = tokio::io::duplex(1 << 16);
    let (sr, sw) = tokio::io::split(server_end);
    let h = tokio::spawn(server::run(
        sr,
        sw,
        Arc::new(factory),
        Config::default(),
        shutdown,
    ));
    let (cr, w) = tokio::io::split(client);
    (
        Client {
            lines: BufReader::new(cr).lines(),
            w,
        },
        h,
    )
}

fn frame_file() -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("f.png");
    image::RgbImage::from_pixel(16, 12, image::Rgb([9, 9, 9]))
        .save(&p)
        .expect("png");
    let arg = format!("file://{}", p.display());
    (dir, arg)
}

#[tokio::test]
async fn a_panicking_tracker_ends_the_session_with_a_reason() {
    let (_d, frame) = frame_file();
    let f = Factory(Box::new(|_| Ok(Box::new(Panicky) as Box<dyn Tracker>)));
    let (mut c, h) = start(f, std::future::pending());
    assert!(c.line().await.starts_with("@@TRAX:hello "));
    c.send(&format!(
        "@@TRAX:initialize \"1,2,3,4\"\n@@TRAX:frame \"{frame}\"\n"
    ))
    .await;
    assert_eq!(
        c.line().await,
        "@@TRAX:quit \"trax.reason=the tracker panicked\" "
    );
    assert_eq!(h.await.expect("join").exit_code(), 4);
}

#[tokio::test]
async fn an_unavailable_tracker_ends_the_session_with_status_4() {
    let (_d, frame) = frame_file();
    let f = Factory(Box::new(|_| {
        Err(TrackError::Unavailable("no model".into()).into())
    }));
    let (mut c, h) = start(f, std::future::pending());
    c.line().await;
    c.send(&format!(
        "@@TRAX:initialize \"1,2,3,4\"\n@@TRAX:frame \"{frame}\"\n"
    ))
    .await;
    assert_eq!(
        c.line().await,
        "@@TRAX:quit \"trax.reason=tracker error: no model\" "
    );
    assert_eq!(
        h.await.expect("join"),
        Outcome::Failed {
            code: 4,
            reason: "tracker error: no model".into()
        }
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_during_a_reply_finishes_the_reply_first() {
    let (_d, frame) = frame_file();
    let (entered_tx, entered_rx) = mpsc::channel::<()>();
    let (release_tx, release_rx) = mpsc::channel::<()>();
    let hooks = Mutex::new(Some((entered_tx, release_rx)));
    let f = Factory(Box::new(move |_| {
        let hook: Option<Box<dyn FnMut() + Send>> =
            hooks
                .lock()
                .expect("lock")
                .take()
                .map(|(entered, release)| {
                    Box::new(move || {
                        let _ = entered.send(());
                        let _ = release.recv();
                    }) as Box<dyn FnMut() + Send>
                });
        Ok(Box::new(Fixed {
            confidence: 0.25,
            on_update: hook,
            target: RotatedRect::default(),
        }) as Box<dyn Tracker>)
    }));
    let (sig_tx, sig_rx) = tokio::sync::oneshot::channel::<()>();
    let shutdown = async move {
        let _ = sig_rx.await;
        "SIGTERM"
    };
    let (mut c, h) = start(f, shutdown);
    c.line().await;
    c.send(&format!(
        "@@TRAX:initialize \"1,2,3,4\"\n@@TRAX:frame \"{frame}\"\n"
    ))
    .await;
    assert_eq!(
        c.line().await,
        "@@TRAX:state \"1.0000,2.0000,3.0000,4.0000\" \"confidence=0.2500\" "
    );
    c.send(&format!("@@TRAX:frame \"{frame}\"\n")).await;
    // The tracker is now inside `update`; the signal arrives before it returns.
    tokio::task::spawn_blocking(move || entered_rx.recv())
        .await
        .expect("join")
        .expect("update entered");
    sig_tx.send(()).expect("signal");
    release_tx.send(()).expect("release");
    assert_eq!(
        c.line().await,
        "@@TRAX:state \"1.0000,2.0000,3.0000,4.0000\" \"confidence=0.2500\" "
    );
    assert_eq!(
        c.line().await,
        "@@TRAX:quit \"trax.reason=server stopped by SIGTERM\" "
    );
    assert_eq!(h.await.expect("join").exit_code(), 143);
}

#[tokio::test]
async fn frame_and_object_properties_reach_the_factory_in_order() {
    let (_d, frame) = frame_file();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = Arc::clone(&seen);
    let f = Factory(Box::new(move |props| {
        log.lock().expect("lock").push(props.to_vec());
        Ok(Box::new(Fixed {
            confidence: 1.0,
            on_update: None,
            target: RotatedRect::default(),
        }) as Box<dyn Tracker>)
    }));
    let (mut c, h) = start(f, std::future::pending());
    c.line().await;
    c.send("@@TRAX:initialize \"1,2,3,4\" \"a=1\"\n@@TRAX:initialize \"5,6,7,8\" \"b=2\"\n")
        .await;
    c.send(&format!("@@TRAX:frame \"{frame}\" \"g=0\" \"a=0\"\n"))
        .await;
    assert!(
        c.line()
            .await
            .starts_with("@@TRAX:state \"1.0000,2.0000,3.0000,4.0000\"")
    );
    assert!(
        c.line()
            .await
            .starts_with("@@TRAX:state \"5.0000,6.0000,7.0000,8.0000\"")
    );
    c.send("@@TRAX:quit\n").await;
    assert_eq!(h.await.expect("join"), Outcome::Quit);
    let p = |v: &[(&str, &str)]| {
        v.iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        *seen.lock().expect("lock"),
        vec![
            p(&[("g", "0"), ("a", "0"), ("a", "1")]),
            p(&[("g", "0"), ("a", "0"), ("b", "2")])
        ]
    );
}
