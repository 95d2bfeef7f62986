//! Byte transports for the server: a bounded async line reader, a whole-line writer, the TCP
//! connection to a listening client (`TRAX_SOCKET`) with bounded retries and `TCP_NODELAY`, and
//! the descriptors a client names in `TRAX_IN` / `TRAX_OUT` (libtrax's explicit-fd mode).
//!
//! Everything here is generic over `AsyncRead`/`AsyncWrite`, so the server runs the same over
//! stdin/stdout, a TCP stream, or an in-memory pipe in tests.

use crate::trax::message::Message;
use std::os::fd::OwnedFd;
use std::time::Duration;
use tokio::io::{AsyncBufRead, AsyncBufReadExt, AsyncRead, AsyncWrite, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::net::unix::pipe;

/// Longest input line accepted (16 MiB); longer lines are a protocol error.
pub const MAX_LINE: usize = 16 * 1024 * 1024;

/// Environment variable naming the port of a listening TraX client.
pub const SOCKET_ENV: &str = "TRAX_SOCKET";

/// Environment variable naming the file descriptor the server reads (instead of stdin).
pub const IN_ENV: &str = "TRAX_IN";
/// Environment variable naming the file descriptor the server writes (instead of stdout).
pub const OUT_ENV: &str = "TRAX_OUT";

/// A transport failure.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("input line longer than {limit} bytes")]
    LineTooLong { limit: usize },
    #[error("{SOCKET_ENV}='{0}' is not a port number")]
    BadPort(String),
    #[error(
        "cannot connect to the TraX client at 127.0.0.1:{port} after {attempts} attempts over {waited:?}: {source}"
    )]
    Connect {
        port: u16,
        attempts: u32,
        waited: Duration,
        source: std::io::Error,
    },
    #[error("{var}='{value}' is not a file descriptor number")]
    BadFd { var: &'static str, value: String },
    #[error("{var}={fd}: file descriptor {fd} is not open in this process: {source}")]
    ClosedFd {
        var: &'static str,
        fd: i32,
        source: std::io::Error,
    },
    #[error("{var}={fd}: file descriptor {fd} is not open for {wanted}")]
    WrongMode {
        var: &'static str,
        fd: i32,
        wanted: &'static str,
    },
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Reads `\n`-terminated lines, never buffering more than `limit` bytes of one line.
pub struct LineReader<R> {
    inner: R,
    limit: usize,
    buf: Vec<u8>,
}

impl<R: AsyncBufRead + Unpin> LineReader<R> {
    pub fn new(inner: R, limit: usize) -> Self {
        Self {
            inner,
            limit,
            buf: Vec::new(),
        }
    }

    /// The next line without its `\n` (a `\r` before it is kept; the parser tolerates it).
    /// `Ok(None)` at end of input; a final line without `\n` is returned as a line.
    pub async fn next_line(&mut self) -> Result<Option<Vec<u8>>, TransportError> {
        self.buf.clear();
        loop {
            let available = self.inner.fill_buf().await?;
            if available.is_empty() {
                return Ok(if self.buf.is_empty() {
                    None
                } else {
                    Some(std::mem::take(&mut self.buf))
                });
            }
            let (chunk, done) = match available.iter().position(|&b| b == b'\n') {
                Some(pos) => (&available[..pos], Some(pos + 1)),
                None => (available, None),
            };
            if self.buf.len() + chunk.len() > self.limit {
                return Err(TransportError::LineTooLong { limit: self.limit });
            }
            self.buf.extend_from_slice(chunk);
            let consumed = done.unwrap_or(available.len());
            self.inner.consume(consumed);
            if done.is_some() {
                return Ok(Some(std::mem::take(&mut self.buf)));
            }
        }
    }
}

/// Writes each message as one whole line with a single `write_all`, then flushes.
pub struct LineWriter<W> {
    inner: W,
}

impl<W: AsyncWrite + Unpin> LineWriter<W> {
    pub fn new(inner: W) -> Self {
        Self { inner }
    }

    pub async fn send(&mut self, msg: &Message) -> std::io::Result<()> {
        self.inner.write_all(msg.to_line().as_bytes()).await?;
        self.inner.flush().await
    }

    /// Flushes and shuts the stream down (for sockets: sends FIN).
    pub async fn shutdown(&mut self) -> std::io::Result<()> {
        self.inner.shutdown().await
    }
}

/// A boxed reader and writer: the transport the server runs over.
pub type Duplex = (
    Box<dyn AsyncRead + Unpin + Send>,
    Box<dyn AsyncWrite + Unpin + Send>,
);

/// The process's stdin and stdout as the server's transport. Pipes (how the VOT toolkit and
/// scripted harnesses start a tracker) are polled by the runtime itself, so a message is read and
/// its reply written on the thread that tracks, with no hand-over to tokio's blocking threads;
/// this puts both pipes in non-blocking mode (and stderr with stdout when the client merged
/// them). Anything else (a file, a terminal) goes through tokio's blocking threads.
pub fn stdio() -> Duplex {
    (stdin_reader(), stdout_writer())
}

fn stdin_reader() -> Box<dyn AsyncRead + Unpin + Send> {
    use std::os::fd::AsFd;
    match std::io::stdin().as_fd().try_clone_to_owned() {
        Ok(fd) => reader_of(fd),
        Err(_) => Box::new(tokio::io::stdin()),
    }
}

fn stdout_writer() -> Box<dyn AsyncWrite + Unpin + Send> {
    use std::os::fd::AsFd;
    match std::io::stdout().as_fd().try_clone_to_owned() {
        Ok(fd) => writer_of(fd),
        Err(_) => Box::new(tokio::io::stdout()),
    }
}

/// A pipe is polled by the runtime; anything else goes through tokio's blocking-thread file wrapper.
fn reader_of(fd: OwnedFd) -> Box<dyn AsyncRead + Unpin + Send> {
    match fd.try_clone().and_then(pipe::Receiver::from_owned_fd) {
        Ok(r) => Box::new(r),
        Err(_) => Box::new(tokio::fs::File::from_std(std::fs::File::from(fd))),
    }
}

fn writer_of(fd: OwnedFd) -> Box<dyn AsyncWrite + Unpin + Send> {
    match fd.try_clone().and_then(pipe::Sender::from_owned_fd) {
        Ok(w) => Box::new(w),
        Err(_) => Box::new(tokio::fs::File::from_std(std::fs::File::from(fd))),
    }
}

/// The descriptors named by `TRAX_IN` / `TRAX_OUT`, as libtrax's server takes them: each variable
/// replaces one standard stream on its own (`None`: that variable is unset).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExplicitFds {
    pub input: Option<i32>,
    pub output: Option<i32>,
}

impl ExplicitFds {
    /// Reads `TRAX_IN` and `TRAX_OUT`; a value that is not a non-negative number is an error.
    pub fn from_env() -> Result<Self, TransportError> {
        Ok(Self {
            input: fd_from_env(IN_ENV)?,
            output: fd_from_env(OUT_ENV)?,
        })
    }

    /// The transport: the named descriptors, stdin/stdout for an unset variable (a standard
    /// stream that is replaced is left as it was). Each descriptor must be open for reading
    /// (input) or writing (output); the server then owns and closes it.
    pub fn open(&self) -> Result<Duplex, TransportError> {
        let reader = match self.input {
            Some(fd) => reader_of(adopt_fd(IN_ENV, fd, Access::Read)?),
            None => stdin_reader(),
        };
        let writer = match self.output {
            Some(fd) => writer_of(adopt_fd(OUT_ENV, fd, Access::Write)?),
            None => stdout_writer(),
        };
        Ok((reader, writer))
    }
}

fn fd_from_env(var: &'static str) -> Result<Option<i32>, TransportError> {
    let bad = |value: String| TransportError::BadFd { var, value };
    match std::env::var(var) {
        Ok(v) => match v.trim().parse::<i32>() {
            Ok(fd) if fd >= 0 => Ok(Some(fd)),
            _ => Err(bad(v)),
        },
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(v)) => Err(bad(v.to_string_lossy().into_owned())),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Access {
    Read,
    Write,
}

/// Takes ownership of an inherited descriptor after checking that it is open with the access wanted.
fn adopt_fd(var: &'static str, fd: i32, access: Access) -> Result<OwnedFd, TransportError> {
    use std::os::fd::FromRawFd;
    // SAFETY: F_GETFL only reads the descriptor's status flags; it fails with EBADF when `fd` is
    // not open and has no other effect.
    let flags = unsafe { libc::fcntl(fd, libc::F_GETFL) };
    if flags == -1 {
        return Err(TransportError::ClosedFd {
            var,
            fd,
            source: std::io::Error::last_os_error(),
        });
    }
    let mode = flags & libc::O_ACCMODE;
    let (ok, wanted) = match access {
        Access::Read => (mode == libc::O_RDONLY || mode == libc::O_RDWR, "reading"),
        Access::Write => (mode == libc::O_WRONLY || mode == libc::O_RDWR, "writing"),
    };
    if !ok {
        return Err(TransportError::WrongMode { var, fd, wanted });
    }
    // SAFETY: the descriptor is open (checked above) and was handed to this process for the
    // protocol alone (libtrax's contract for TRAX_IN / TRAX_OUT), so nothing else owns it.
    Ok(unsafe { OwnedFd::from_raw_fd(fd) })
}

/// How often and how long to retry connecting to the client.
#[derive(Debug, Clone, Copy)]
pub struct RetryPolicy {
    pub interval: Duration,
    pub timeout: Duration,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        Self {
            interval: Duration::from_millis(200),
            timeout: Duration::from_secs(30),
        }
    }
}

/// The port from `TRAX_SOCKET`, if the variable is set.
pub fn socket_port_from_env() -> Result<Option<u16>, TransportError> {
    match std::env::var(SOCKET_ENV) {
        Ok(v) => v
            .trim()
            .parse::<u16>()
            .map(Some)
            .map_err(|_| TransportError::BadPort(v)),
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(v)) => {
            Err(TransportError::BadPort(v.to_string_lossy().into_owned()))
        }
    }
}

/// Connects to `127.0.0.1:port`, retrying every `policy.interval` until `policy.timeout` has
/// passed (at least one attempt). Sets `TCP_NODELAY`.
pub async fn connect(port: u16, policy: RetryPolicy) -> Result<TcpStream, TransportError> {
    let start = tokio::time::Instant::now();
    let mut attempts = 0u32;
    loop {
        attempts += 1;
        match TcpStream::connect(("127.0.0.1", port)).await {
            Ok(s) => {
                s.set_nodelay(true)?;
                return Ok(s);
            }
            Err(source) => {
                let waited = start.elapsed();
                if waited + policy.interval > policy.timeout {
                    return Err(TransportError::Connect {
                        port,
                        attempts,
                        waited,
                        source,
                    });
                }
                tracing::debug!("connect to 127.0.0.1:{port} failed ({source}); retrying");
                tokio::time::sleep(policy.interval).await;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trax::message::MessageType;
    use tokio::io::BufReader;

    async fn lines(input: &[u8], limit: usize) -> Result<Vec<Vec<u8>>, TransportError> {
        let mut r = LineReader::new(BufReader::with_capacity(3, input), limit);
        let mut out = Vec::new();
        while let Some(l) = r.next_line().await? {
            out.push(l);
        }
        Ok(out)
    }

    #[tokio::test]
    async fn splits_lines_across_small_buffers() {
        let got = lines(b"abc\r\nde\n\nfinal", 100).await.unwrap();
        assert_eq!(
            got,
            vec![
                b"abc\r".to_vec(),
                b"de".to_vec(),
                b"".to_vec(),
                b"final".to_vec()
            ]
        );
        assert!(lines(b"", 100).await.unwrap().is_empty());
    }

    #[tokio::test]
    async fn refuses_overlong_lines() {
        assert!(matches!(
            lines(b"0123456789a\n", 10).await,
            Err(TransportError::LineTooLong { limit: 10 })
        ));
        assert_eq!(lines(b"0123456789\n", 10).await.unwrap().len(), 1);
    }

    #[tokio::test]
    async fn writer_emits_whole_lines() {
        let mut out = Vec::new();
        let mut w = LineWriter::new(&mut out);
        w.send(&Message::new(MessageType::Quit)).await.unwrap();
        assert_eq!(out, b"@@TRAX:quit \n");
    }

    #[tokio::test]
    async fn connect_gives_up_after_the_timeout() {
        // Bind then drop a listener to get a port that refuses connections.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let policy = RetryPolicy {
            interval: Duration::from_millis(10),
            timeout: Duration::from_millis(50),
        };
        let err = connect(port, policy).await.unwrap_err();
        assert!(
            matches!(err, TransportError::Connect { port: p, .. } if p == port),
            "{err}"
        );
        assert!(
            err.to_string().contains(&format!("127.0.0.1:{port}")),
            "{err}"
        );
    }
}
