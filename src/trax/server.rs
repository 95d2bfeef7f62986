//! The TraX server state machine (protocol v4 with multi-object, or v3), generic over the
//! tracker factory and over any `AsyncRead`/`AsyncWrite` pair.
//!
//! Concurrency: the protocol loop is async (it reads lines, watches for a shutdown signal and
//! writes replies); every frame's work — decoding the image, creating trackers, initialising and
//! updating them — runs on the loop's own thread between two messages (a panic in it ends the
//! session with a reason), and the objects of a multi-object session are updated in parallel with
//! rayon. `rotrack serve` makes that thread rayon's worker 0, so a frame is read, tracked and
//! answered without waking another thread ([`crate::trax::transport::stdio`]); while the trackers
//! run, a second worker polls for their parallel sections ([`crate::pool::with_partner`]). A
//! reply in progress is always finished before a shutdown is honoured. With [`Config::prefetch`],
//! once this frame's trackers are done the predicted next frame decodes as a job on the same
//! rayon pool, through the reply and the client's turn (see [`prefetch`]).

use crate::geometry::RotatedRect;
use crate::imaging::Planar;
use crate::tracking::{Estimate, ParamError, Params, TrackError, Tracker};
use crate::trax::image;
use crate::trax::message::{Message, MessageType, Parsed, parse_line};
use crate::trax::prefetch::{self, Prefetch, PrefetchStats};
use crate::trax::region::{self, OutputKind};
use crate::trax::transport::{LineReader, LineWriter, MAX_LINE, TransportError};
use rayon::prelude::*;
use std::collections::BTreeSet;
use std::future::Future;
use std::sync::Arc;
use tokio::io::{AsyncRead, AsyncWrite, BufReader};

/// Exit statuses of `rotrack serve`.
pub mod exit {
    /// `quit` received, end of input, or the client went away.
    pub const OK: i32 = 0;
    /// Bad input from the client (message, region, image, parameter): `quit` with a reason sent.
    pub const INPUT: i32 = 2;
    /// Could not connect to the client, or the connection failed.
    pub const CONNECTION: i32 = 3;
    /// The tracker could not be built or failed internally: `quit` with a reason sent.
    pub const TRACKER: i32 = 4;
    /// Stopped by SIGINT.
    pub const SIGINT: i32 = 130;
    /// Stopped by SIGTERM.
    pub const SIGTERM: i32 = 143;
}

/// Protocol version announced in the hello.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Version {
    /// `initialize <image> <region>`, one object.
    V3,
    /// `initialize <region>` per object, then `frame`; bare `initialize` resets.
    V4,
}

/// Server settings.
#[derive(Debug, Clone)]
pub struct Config {
    pub version: Version,
    /// Announce and accept several objects (v4 only).
    pub multiobject: bool,
    /// `trax.name` in the hello.
    pub name: String,
    /// Region kind of the replies; `None` answers each object in the kind it was given
    /// (rectangle → rectangle, polygon or mask → polygon).
    pub output: Option<OutputKind>,
    /// Longest accepted input line.
    pub max_line: usize,
    /// Decode the predicted next frame (consecutive file numbering) from the moment the current
    /// frame is in hand; a guess is used only when verified, so results are the same
    /// either way.
    pub prefetch: bool,
    /// Frames with fewer pixels than this start no guess (0, the default: every frame). On a
    /// machine where the guess competes with the trackers for the cores more than it saves, a
    /// threshold keeps small frames, whose decode is cheap, out of it.
    pub prefetch_min_pixels: usize,
}

/// Default [`Config::prefetch_min_pixels`]: every frame is guessed (harness, 20 dev sequences,
/// three alternating runs: 201 / 200 / 232 FPS against 185 / 202 / 180 with the former 200,000,
/// small frames +12 to +21 %; see `benches/RESULTS.md`).
pub const DEFAULT_PREFETCH_MIN_PIXELS: usize = 0;

impl Default for Config {
    fn default() -> Self {
        Self {
            version: Version::V4,
            multiobject: true,
            name: "rotrack".into(),
            output: None,
            max_line: MAX_LINE,
            prefetch: true,
            prefetch_min_pixels: DEFAULT_PREFETCH_MIN_PIXELS,
        }
    }
}

impl Config {
    /// The hello message this configuration announces.
    pub fn hello(&self) -> Message {
        let version = match self.version {
            Version::V3 => "3",
            Version::V4 => "4",
        };
        let mut m = Message::new(MessageType::Hello)
            .prop("trax.version", version)
            .prop("trax.name", self.name.clone())
            .prop("trax.region", "rectangle;polygon;")
            .prop("trax.image", "path;memory;buffer;")
            .prop("trax.channels", "color;");
        if self.multi() {
            m = m.prop("trax.multiobject", "1");
        }
        m
    }

    fn multi(&self) -> bool {
        self.multiobject && self.version == Version::V4
    }
}

/// Why a tracker could not be created for an object.
#[derive(Debug, thiserror::Error)]
pub enum CreateError {
    #[error("bad tracker parameter: {0}")]
    Param(#[from] ParamError),
    #[error("{0}")]
    Track(#[from] TrackError),
}

/// Creates one tracker per object. `props` are the TraX properties that came with the object
/// (frame properties first, then the object's own, later ones overriding earlier ones).
pub trait TrackerFactory: Send + Sync + 'static {
    fn create(&self, props: &[(String, String)]) -> Result<Box<dyn Tracker>, CreateError>;
}

type BuildFn = dyn Fn(&Params) -> Result<Box<dyn Tracker>, TrackError> + Send + Sync;

/// A factory that applies properties to base [`Params`] (see [`apply_properties`]) and builds
/// the tracker with a function such as [`crate::tracking::build`].
pub struct ParamsFactory {
    params: Params,
    build: Box<BuildFn>,
}

impl ParamsFactory {
    pub fn new(
        params: Params,
        build: impl Fn(&Params) -> Result<Box<dyn Tracker>, TrackError> + Send + Sync + 'static,
    ) -> Self {
        Self {
            params,
            build: Box::new(build),
        }
    }
}

impl TrackerFactory for ParamsFactory {
    fn create(&self, props: &[(String, String)]) -> Result<Box<dyn Tracker>, CreateError> {
        let mut p = self.params.clone();
        apply_properties(&mut p, props)?;
        Ok((self.build)(&p)?)
    }
}

/// Applies TraX properties to tracker parameters. Rule (see `protocol/README.md`):
/// `trax.*` and `vot.*` keys are ignored; `rotrack.<key>` sets `<key>`; a key whose first dotted
/// segment is a parameter or parameter section of the tracker's family (e.g. `rotation`) is set;
/// every other key is ignored.
/// A key that is set but unknown, or has a bad value, is an error naming the valid keys.
pub fn apply_properties(params: &mut Params, props: &[(String, String)]) -> Result<(), ParamError> {
    let keys = params.keys();
    let sections: BTreeSet<&str> = keys
        .iter()
        .map(|k| k.split('.').next().unwrap_or(k))
        .collect();
    for (k, v) in props {
        let key = if let Some(rest) = k.strip_prefix("rotrack.") {
            rest
        } else if k.starts_with("trax.") || k.starts_with("vot.") {
            continue;
        } else if sections.contains(k.split('.').next().unwrap_or(k)) {
            k.as_str()
        } else {
            tracing::debug!("ignoring property '{k}'");
            continue;
        };
        params.set(key, v)?;
    }
    Ok(())
}

/// How a session ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// The client sent `quit`.
    Quit,
    /// End of input.
    Eof,
    /// The client closed the connection while we were writing.
    ClientGone,
    /// A shutdown signal arrived (its name, e.g. `SIGTERM`).
    Interrupted(&'static str),
    /// The session failed; `quit` with `reason` was sent when the connection allowed it.
    Failed { code: i32, reason: String },
}

impl Outcome {
    /// The process exit status for this outcome (see [`exit`]).
    pub fn exit_code(&self) -> i32 {
        match self {
            Outcome::Quit | Outcome::Eof | Outcome::ClientGone => exit::OK,
            Outcome::Interrupted("SIGINT") => exit::SIGINT,
            Outcome::Interrupted(_) => exit::SIGTERM,
            Outcome::Failed { code, .. } => *code,
        }
    }
}

/// A failure that ends the session with `quit "trax.reason=..."`.
#[derive(Debug)]
struct Fail {
    code: i32,
    reason: String,
}

fn input(reason: impl Into<String>) -> Fail {
    Fail {
        code: exit::INPUT,
        reason: reason.into(),
    }
}

impl From<TrackError> for Fail {
    fn from(e: TrackError) -> Self {
        let code = match e {
            TrackError::BadRegion(_) | TrackError::BadFrame(_) => exit::INPUT,
            TrackError::Unavailable(_) => exit::TRACKER,
        };
        Fail {
            code,
            reason: format!("tracker error: {e}"),
        }
    }
}

impl From<CreateError> for Fail {
    fn from(e: CreateError) -> Self {
        match e {
            CreateError::Param(p) => input(format!("bad tracker parameter: {p}")),
            CreateError::Track(t) => t.into(),
        }
    }
}

/// One tracked object.
struct Object {
    tracker: Box<dyn Tracker>,
    output: OutputKind,
}

/// An object announced by `initialize`, waiting for its first frame.
struct Pending {
    target: RotatedRect,
    output: OutputKind,
    props: Vec<(String, String)>,
}

struct Session<F> {
    config: Config,
    factory: Arc<F>,
    objects: Vec<Object>,
    pending: Vec<Pending>,
    /// The guess for the next frame; `None` when prefetching is off.
    prefetch: Option<Prefetch>,
}

enum Step {
    Continue,
    Reply(Vec<Message>),
    Quit,
}

/// How a session ended, and what became of its speculative decodes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Report {
    pub outcome: Outcome,
    /// All zero when prefetching is off.
    pub prefetch: PrefetchStats,
}

/// Runs one TraX session: sends the hello, then answers messages until `quit`, end of input,
/// an error, or `shutdown` completes (its output names the signal).
pub async fn run<R, W, F, S>(
    reader: R,
    writer: W,
    factory: Arc<F>,
    config: Config,
    shutdown: S,
) -> Outcome
where
    R: AsyncRead + Unpin,
    W: AsyncWrite + Unpin,
    F: TrackerFactory,
    S: Future<Output = &'static str>,
{
    run_reporting(reader, writer, factory, config, shutdown)
        .await
        .outcome
}

/// [`run`], also reporting the prefetch counts. A guess still in flight at the end is dropped
/// without waiting for it.
pub async fn run_reporting<R, W, F, S>(
    reader: R,
    writer: W,
    factory: Arc<F>,
    config: Config,
    shutdown: S,
) -> Report
where
    R: AsyncRead + Unpin,
    W: AsyncWrite + Unpin,
    F: TrackerFactory,
    S: Future<Output = &'static str>,
{
    let mut reader = LineReader::new(BufReader::new(reader), config.max_line);
    let mut writer = LineWriter::new(writer);
    if let Err(e) = writer.send(&config.hello()).await {
        return Report {
            outcome: connection_failed("write to", e),
            prefetch: PrefetchStats::default(),
        };
    }
    let prefetch = config.prefetch.then(Prefetch::new);
    let mut session = Session {
        config,
        factory,
        objects: Vec::new(),
        pending: Vec::new(),
        prefetch,
    };
    tokio::pin!(shutdown);
    let outcome = loop {
        let line = tokio::select! {
            biased;
            sig = &mut shutdown => {
                tracing::info!("{sig} received, stopping");
                let quit = Message::new(MessageType::Quit).prop("trax.reason", format!("server stopped by {sig}"));
                let _ = writer.send(&quit).await;
                break Outcome::Interrupted(sig);
            }
            line = reader.next_line() => line,
        };
        let line = match line {
            Ok(Some(l)) => l,
            Ok(None) => break Outcome::Eof,
            Err(TransportError::Io(e)) => break connection_failed("read from", e),
            Err(e) => break fail(&mut writer, input(e.to_string())).await,
        };
        let msg = match parse_line(&line) {
            Parsed::Message(m) => m,
            Parsed::Ignored => {
                tracing::debug!(
                    "ignoring line {:?}",
                    String::from_utf8_lossy(&line[..line.len().min(200)])
                );
                continue;
            }
        };
        match session.handle(msg).await {
            Ok(Step::Continue) => {}
            Ok(Step::Quit) => break Outcome::Quit,
            Ok(Step::Reply(msgs)) => {
                let mut gone = None;
                for m in &msgs {
                    if let Err(e) = writer.send(m).await {
                        gone = Some(connection_failed("write to", e));
                        break;
                    }
                }
                if let Some(o) = gone {
                    break o;
                }
            }
            Err(f) => break fail(&mut writer, f).await,
        }
    };
    let _ = writer.shutdown().await;
    // Dropping the session detaches a guess still in flight.
    Report {
        outcome,
        prefetch: session.prefetch.map(|p| p.stats()).unwrap_or_default(),
    }
}

async fn fail<W: AsyncWrite + Unpin>(writer: &mut LineWriter<W>, f: Fail) -> Outcome {
    tracing::error!("{}", f.reason);
    let _ = writer
        .send(&Message::new(MessageType::Quit).prop("trax.reason", f.reason.clone()))
        .await;
    Outcome::Failed {
        code: f.code,
        reason: f.reason,
    }
}

fn client_gone(kind: std::io::ErrorKind) -> bool {
    use std::io::ErrorKind::*;
    matches!(
        kind,
        BrokenPipe | ConnectionReset | ConnectionAborted | UnexpectedEof | NotConnected
    )
}

/// The outcome of a failed read or write (`action`: "read from" or "write to"): the client gone,
/// or a connection failure.
fn connection_failed(action: &str, e: std::io::Error) -> Outcome {
    if client_gone(e.kind()) {
        tracing::debug!("client gone: {e}");
        Outcome::ClientGone
    } else {
        Outcome::Failed {
            code: exit::CONNECTION,
            reason: format!("cannot {action} the client: {e}"),
        }
    }
}

/// One image argument per announced channel (colour only).
fn one_image(msg: &Message) -> Result<String, Fail> {
    match msg.args.as_slice() {
        [img] => Ok(img.clone()),
        args => Err(input(format!(
            "'{}' needs exactly 1 image argument (channels: color), got {}",
            msg.kind,
            args.len()
        ))),
    }
}

impl<F: TrackerFactory> Session<F> {
    async fn handle(&mut self, msg: Message) -> Result<Step, Fail> {
        match (msg.kind, self.config.version) {
            (MessageType::Quit, _) => Ok(Step::Quit),
            (MessageType::Initialize, Version::V4) => {
                self.initialize_v4(msg).map(|_| Step::Continue)
            }
            (MessageType::Initialize, Version::V3) => {
                let [img, region] = msg.args.as_slice() else {
                    return Err(input(format!(
                        "'initialize' needs an image and a region in TraX v3, got {} arguments",
                        msg.args.len()
                    )));
                };
                let pending = self.pending_object(region, msg.props.clone())?;
                self.objects.clear();
                self.track(img.clone(), vec![pending]).map(Step::Reply)
            }
            (MessageType::Frame, _) => {
                let img = one_image(&msg)?;
                if self.objects.is_empty() && self.pending.is_empty() {
                    return Err(input("'frame' before 'initialize': no object to track"));
                }
                let mut new = std::mem::take(&mut self.pending);
                // v4: the properties of the client's initialize call travel on the frame message;
                // they apply to the objects starting on this frame, under their own properties.
                for p in &mut new {
                    let mut props = msg.props.clone();
                    props.append(&mut p.props);
                    p.props = props;
                }
                self.track(img, new).map(Step::Reply)
            }
            (kind @ (MessageType::Hello | MessageType::State), _) => Err(input(format!(
                "unexpected '{kind}' message from the client"
            ))),
        }
    }

    fn initialize_v4(&mut self, msg: Message) -> Result<(), Fail> {
        match msg.args.as_slice() {
            [] => {
                self.objects.clear();
                self.pending.clear();
                if let Some(p) = &mut self.prefetch {
                    p.discard();
                }
                Ok(())
            }
            [region] => {
                if !(self.config.multi() || self.objects.is_empty() && self.pending.is_empty()) {
                    return Err(input(
                        "more than one object given, but multi-object tracking is off",
                    ));
                }
                let p = self.pending_object(region, msg.props)?;
                self.pending.push(p);
                Ok(())
            }
            args => Err(input(format!(
                "'initialize' takes one region argument in TraX v4, got {}",
                args.len()
            ))),
        }
    }

    fn pending_object(&self, text: &str, props: Vec<(String, String)>) -> Result<Pending, Fail> {
        let r = region::parse(text).map_err(|e| input(format!("bad region: {e}")))?;
        let target = region::target(&r).map_err(|e| input(format!("bad region: {e}")))?;
        let output = self
            .config
            .output
            .unwrap_or_else(|| region::natural_output(&r));
        Ok(Pending {
            target,
            output,
            props,
        })
    }

    /// Loads the frame, starts the new objects and updates the others (in parallel); returns one
    /// `state` per object, old objects first.
    fn track(&mut self, img: String, new: Vec<Pending>) -> Result<Vec<Message>, Fail> {
        let objects = std::mem::take(&mut self.objects);
        let min_pixels = self.config.prefetch_min_pixels;
        let prefetch = self.prefetch.as_mut();
        let factory = &*self.factory;
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            step(objects, new, factory, &img, prefetch, min_pixels)
        }))
        .map_err(|_| Fail {
            code: exit::TRACKER,
            reason: "the tracker panicked".into(),
        })?;
        let (objects, estimates) = result?;
        let replies = objects
            .iter()
            .zip(&estimates)
            .map(|(o, e)| {
                let conf = if e.confidence.is_finite() {
                    e.confidence
                } else {
                    0.0
                };
                Message::new(MessageType::State)
                    .arg(region::reply(&e.region, o.output).to_text())
                    .prop("confidence", format!("{conf:.4}"))
            })
            .collect();
        self.objects = objects;
        Ok(replies)
    }
}

type StepResult = Result<(Vec<Object>, Vec<Estimate>), Fail>;

/// The blocking part of a frame: decode (or take the verified guess), create, initialise/update
/// (with a partner worker polling for the trackers' parallel sections), then start the guess of
/// the next frame.
fn step<F: TrackerFactory>(
    mut objects: Vec<Object>,
    new: Vec<Pending>,
    factory: &F,
    img: &str,
    mut prefetch: Option<&mut Prefetch>,
    min_pixels: usize,
) -> StepResult {
    let frame: Planar = match prefetch.as_mut().and_then(|p| p.take(img)) {
        Some(f) => f,
        None => image::load(img).map_err(|e| input(format!("bad frame: {e}")))?,
    };
    let (_, h, w) = frame.dim();
    let old = objects.len();
    let mut targets = Vec::with_capacity(new.len());
    for p in new {
        objects.push(Object {
            tracker: factory.create(&p.props)?,
            output: p.output,
        });
        targets.push(p.target);
    }
    let results: Vec<Result<Estimate, TrackError>> = crate::pool::with_partner(|| {
        objects
            .par_iter_mut()
            .enumerate()
            .map(|(i, o)| match i.checked_sub(old) {
                Some(k) => o.tracker.initialize(&frame, targets[k]),
                None => o.tracker.update(&frame),
            })
            .collect()
    });
    // The guess of the next frame decodes while the reply travels and the client takes its turn,
    // leaving both cores to this frame's trackers.
    if let Some(p) = prefetch.filter(|_| h * w >= min_pixels)
        && let Some(next) = prefetch::predict_next(img)
    {
        p.start(next);
    }
    let estimates = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok((objects, estimates))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hello_matches_the_documented_line() {
        let c = Config::default();
        assert_eq!(
            c.hello().to_line(),
            "@@TRAX:hello \"trax.version=4\" \"trax.name=rotrack\" \"trax.region=rectangle;polygon;\" \
             \"trax.image=path;memory;buffer;\" \"trax.channels=color;\" \"trax.multiobject=1\" \n"
        );
        let v3 = Config {
            version: Version::V3,
            ..Config::default()
        };
        let line = v3.hello().to_line();
        assert!(
            line.contains("\"trax.version=3\"") && !line.contains("multiobject"),
            "{line}"
        );
        assert!(!line.contains("vot="));
    }

    #[test]
    fn property_rule() {
        let mut p = Params::default();
        let props = |v: &[(&str, &str)]| {
            v.iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect::<Vec<_>>()
        };
        apply_properties(
            &mut p,
            &props(&[
                ("trax.x", "1"),
                ("vot.y", "2"),
                ("init.prop", "x=y"),
                ("time_wait", "5"),
            ]),
        )
        .unwrap();
        assert_eq!(p, Params::default());
        apply_properties(&mut p, &props(&[("rotation.step_deg", "6")])).unwrap();
        apply_properties(&mut p, &props(&[("rotrack.scale.count", "5")])).unwrap();
        let mut want = Params::default();
        want.set("rotation.step_deg", "6").unwrap();
        want.set("scale.count", "5").unwrap();
        assert_eq!(p, want);
        assert!(matches!(
            apply_properties(&mut p, &props(&[("rotrack.nosuch", "1")])),
            Err(ParamError::UnknownKey { .. })
        ));
        assert!(matches!(
            apply_properties(&mut p, &props(&[("rotrack.base", "cfnet")])),
            Err(ParamError::UnknownKey { .. })
        ));
        assert!(matches!(
            apply_properties(&mut p, &props(&[("rotation.x", "1")])),
            Err(ParamError::UnknownKey { .. })
        ));
        assert!(matches!(
            apply_properties(&mut p, &props(&[("rotation.step_deg", "sideways")])),
            Err(ParamError::BadValue { .. })
        ));
    }

    #[test]
    fn exit_codes() {
        assert_eq!(Outcome::Quit.exit_code(), 0);
        assert_eq!(Outcome::Eof.exit_code(), 0);
        assert_eq!(Outcome::Interrupted("SIGINT").exit_code(), 130);
        assert_eq!(Outcome::Interrupted("SIGTERM").exit_code(), 143);
        assert_eq!(
            Outcome::Failed {
                code: 2,
                reason: String::new()
            }
            .exit_code(),
            2
        );
    }
}
