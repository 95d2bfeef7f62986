//! Speculative decoding of a session's next frame: guesses the next file name from consecutive
//! numbering, decodes it in the background, and hands it out only when the guess is verified.
//!
//! A guess is used only if the requested reference is the predicted string exactly, the file's
//! length and modification time are those seen around the speculative read, and the file's bytes
//! read again at request time are the bytes that were decoded. Decoding is a pure function of the
//! bytes, so a used guess gives exactly the frame the normal load would give; anything else (a
//! wrong guess, a failed or stale read, a decode error) is dropped and the caller loads normally,
//! with the normal path's errors.

use crate::imaging::Planar;
use crate::trax::image;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::SystemTime;

/// Files larger than this are not read speculatively (the normal load still reads them).
pub const MAX_SPECULATIVE_BYTES: u64 = 256 * 1024 * 1024;

/// The reference of the frame that follows `reference` in a consecutively numbered sequence:
/// the last run of ASCII digits in the file *name* (not the directories) plus one, keeping its
/// zero-padding width (`00000009.jpg` → `00000010.jpg`, `frame_99.png` → `frame_100.png`). Any
/// `file://`/`file:` prefix and the rest of the string are kept as given. `None` for memory and
/// buffer images, URLs, names without digits, and numbers that do not fit in a `u64` after the
/// increment.
pub fn predict_next(reference: &str) -> Option<String> {
    let path = image::file_path(reference)?;
    let name_start = reference.len() - path.len() + path.rfind('/').map_or(0, |i| i + 1);
    let name = &reference[name_start..];
    let end = name_start + name.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = reference[..end]
        .trim_end_matches(|c: char| c.is_ascii_digit())
        .len()
        .max(name_start);
    let digits = &reference[start..end];
    let next = digits.parse::<u64>().ok()?.checked_add(1)?;
    Some(format!(
        "{}{next:0width$}{}",
        &reference[..start],
        &reference[end..],
        width = digits.len()
    ))
}

/// What was seen of a file: its length and modification time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Identity {
    len: u64,
    modified: SystemTime,
}

/// The identity of a regular file, `None` if it cannot be read or is not a regular file (a FIFO
/// or device could block or never end).
fn identity(path: &Path) -> Option<Identity> {
    let m = std::fs::metadata(path).ok()?;
    if !m.is_file() {
        return None;
    }
    Some(Identity {
        len: m.len(),
        modified: m.modified().ok()?,
    })
}

/// A finished speculative decode.
struct Decoded {
    identity: Identity,
    bytes: Vec<u8>,
    frame: Planar,
}

/// Reads and decodes `path`; `None` if anything fails or the file changed during the read.
fn speculate(path: &Path) -> Option<Decoded> {
    let before = identity(path)?;
    if before.len > MAX_SPECULATIVE_BYTES {
        return None;
    }
    let bytes = std::fs::read(path).ok()?;
    if identity(path)? != before {
        return None;
    }
    let frame = image::decode_file(&bytes, path).ok()?;
    Some(Decoded {
        identity: before,
        bytes,
        frame,
    })
}

/// At most the first 200 characters of `s` (for logs: a memory image argument can be megabytes).
fn short(s: &str) -> &str {
    s.char_indices().nth(200).map_or(s, |(i, _)| &s[..i])
}

/// A speculative decode in flight.
struct Guess {
    reference: String,
    path: PathBuf,
    /// The decode's outcome, sent once when the job ends.
    done: Receiver<Option<Decoded>>,
    /// The outcome once received (by [`Prefetch::is_ready`] or [`Prefetch::take`]).
    outcome: Option<Option<Decoded>>,
}

impl Guess {
    /// Receives the outcome if the job has ended; `true` once it is in hand.
    fn poll(&mut self) -> bool {
        if self.outcome.is_none() {
            match self.done.try_recv() {
                Ok(d) => self.outcome = Some(d),
                Err(TryRecvError::Disconnected) => self.outcome = Some(None),
                Err(TryRecvError::Empty) => {}
            }
        }
        self.outcome.is_some()
    }

    /// The outcome, waiting for the job if needed. A job still queued on this rayon worker is
    /// run here (with a one-thread pool nobody else would); one taken by another worker is
    /// waited for.
    fn wait(mut self) -> Option<Decoded> {
        while !self.poll() {
            if rayon::yield_local() != Some(rayon::Yield::Executed) {
                return self.done.recv().ok().flatten();
            }
        }
        self.outcome.flatten()
    }
}

/// Counts of what became of the guesses of a session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PrefetchStats {
    /// Speculative decodes started.
    pub started: u64,
    /// Guesses used as the requested frame.
    pub hits: u64,
    /// Guesses dropped because another reference was requested.
    pub wrong: u64,
    /// Right guesses not used: the read or decode failed, or the file changed since it was read.
    pub unusable: u64,
}

impl std::fmt::Display for PrefetchStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let PrefetchStats {
            started,
            hits,
            wrong,
            unusable,
        } = self;
        write!(
            f,
            "{started} speculative decodes, {hits} used, {wrong} wrong guesses, {unusable} unusable"
        )
    }
}

/// At most one speculative decode of the next frame.
///
/// The decode is a job on rayon's pool, the trackers' own: while it runs on one worker, the
/// trackers' parallel sections run on the others (work stealing), so the guess and the
/// trackers never oversubscribe the cores, and the decode's worker joins the trackers when it is
/// done. A discarded guess's job finishes on its own; nothing waits for it.
#[derive(Default)]
pub struct Prefetch {
    guess: Option<Guess>,
    stats: PrefetchStats,
}

impl Prefetch {
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts decoding the file named by `reference` in the background, discarding any guess in
    /// flight. Nothing is started for a reference that is not a file.
    pub fn start(&mut self, reference: String) {
        self.discard();
        let Some(path) = image::file_path(&reference).map(PathBuf::from) else {
            return;
        };
        let target = path.clone();
        let (tx, done) = mpsc::sync_channel(1);
        rayon::spawn(move || {
            // A decoder panic must not abort the pool: it is a failed guess, and the normal
            // load then reports the frame's error.
            let d = std::panic::catch_unwind(|| speculate(&target))
                .ok()
                .flatten();
            let _ = tx.send(d);
        });
        self.stats.started += 1;
        self.guess = Some(Guess {
            reference,
            path,
            done,
            outcome: None,
        });
    }

    /// Drops the guess in flight, if any (its job finishes on its own and is not waited for).
    pub fn discard(&mut self) {
        self.guess = None;
    }

    /// Whether a guess is in flight and its decode has finished (successfully or not).
    pub fn is_ready(&mut self) -> bool {
        self.guess.as_mut().is_some_and(Guess::poll)
    }

    /// The frame for `requested` if it is the verified guess; waits for the guess's decode if it
    /// is still running. `None` means "load it normally": no guess, a different reference, a
    /// failed speculative read or decode, or a file that changed since it was read. The guess is
    /// consumed either way.
    pub fn take(&mut self, requested: &str) -> Option<Planar> {
        let ready = self.is_ready();
        let guess = self.guess.take()?;
        if guess.reference != requested {
            self.stats.wrong += 1;
            tracing::debug!(
                "prefetch: guessed {:?}, got {:?}",
                guess.reference,
                short(requested)
            );
            return None;
        }
        let path = guess.path.clone();
        let verified = guess.wait().filter(|d| {
            identity(&path) == Some(d.identity) && std::fs::read(&path).is_ok_and(|b| b == d.bytes)
        });
        match verified {
            Some(d) => {
                self.stats.hits += 1;
                tracing::debug!(
                    "prefetch: using {requested:?} ({})",
                    if ready { "ready" } else { "waited" }
                );
                Some(d.frame)
            }
            None => {
                self.stats.unusable += 1;
                tracing::debug!(
                    "prefetch: {requested:?} failed or changed since it was read; loading it again"
                );
                None
            }
        }
    }

    /// What became of the guesses so far.
    pub fn stats(&self) -> PrefetchStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn next(s: &str) -> Option<String> {
        predict_next(s)
    }

    #[test]
    fn increments_the_last_number_of_the_name_keeping_its_width() {
        assert_eq!(next("00000009.jpg").as_deref(), Some("00000010.jpg"));
        assert_eq!(
            next("/seq/color/00000001.jpg").as_deref(),
            Some("/seq/color/00000002.jpg")
        );
        assert_eq!(next("frame_99.png").as_deref(), Some("frame_100.png"));
        assert_eq!(next("img7.jpg").as_deref(), Some("img8.jpg"));
        assert_eq!(next("a1b2c3").as_deref(), Some("a1b2c4"));
        assert_eq!(
            next("v2_frame0099_x.png").as_deref(),
            Some("v2_frame0100_x.png")
        );
        assert_eq!(next("999").as_deref(), Some("1000"));
        assert_eq!(next("0").as_deref(), Some("1"));
    }

    #[test]
    fn directories_are_never_changed() {
        assert_eq!(
            next("/data/seq12/img7.jpg").as_deref(),
            Some("/data/seq12/img8.jpg")
        );
        assert_eq!(next("/data/seq12/frame.jpg"), None);
        assert_eq!(next("/data/2024/"), None);
        assert_eq!(next("12/34"), Some("12/35".into()));
        assert_eq!(
            next("file:///data/v3/00000041.png").as_deref(),
            Some("file:///data/v3/00000042.png")
        );
    }

    #[test]
    fn prefixes_spaces_and_quotes_are_kept() {
        assert_eq!(
            next("file:///tmp/a b/\"q\" 07.png").as_deref(),
            Some("file:///tmp/a b/\"q\" 08.png")
        );
        assert_eq!(
            next("file:/tmp/9 lives/x 009.jpg").as_deref(),
            Some("file:/tmp/9 lives/x 010.jpg")
        );
        assert_eq!(
            next("file://rel/0001.jpg").as_deref(),
            Some("file://rel/0002.jpg")
        );
        assert_eq!(
            next("rel dir/it's 1.jpg").as_deref(),
            Some("rel dir/it's 2.jpg")
        );
        assert_eq!(next("/tmp/é/ü9.png").as_deref(), Some("/tmp/é/ü10.png"));
    }

    #[test]
    fn no_guess_for_non_files_no_digits_or_overflow() {
        assert_eq!(next("image:2;1;rgb;AAAAAAAA"), None);
        assert_eq!(next("data:image/png;iVBORw0KGgo1"), None);
        assert_eq!(next("http://host/00000001.jpg"), None);
        assert_eq!(next(""), None);
        assert_eq!(next("file://"), None);
        assert_eq!(next("/tmp/frame.jpg"), None);
        assert_eq!(
            next("18446744073709551614.jpg").as_deref(),
            Some("18446744073709551615.jpg")
        );
        assert_eq!(next("18446744073709551615.jpg"), None);
        assert_eq!(next("99999999999999999999999.jpg"), None);
    }

    #[test]
    fn logged_references_are_cut_at_200_characters() {
        assert_eq!(short("abc"), "abc");
        let long = "é".repeat(300);
        assert_eq!(short(&long).chars().count(), 200);
    }

    fn png(dir: &Path, name: &str, grey: u8) -> (PathBuf, String) {
        let p = dir.join(name);
        ::image::RgbImage::from_fn(8, 6, |x, y| ::image::Rgb([grey, x as u8, y as u8]))
            .save(&p)
            .unwrap();
        let r = format!("file://{}", p.display());
        (p, r)
    }

    fn wait_ready(p: &mut Prefetch) {
        // A safety limit only: the checks below do not depend on how long the decode takes.
        for _ in 0..6000 {
            if p.is_ready() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        panic!("speculative decode did not finish");
    }

    #[test]
    fn a_verified_guess_is_the_normal_frame() {
        let d = tempfile::tempdir().unwrap();
        let (_, r) = png(d.path(), "0001.png", 50);
        let mut p = Prefetch::new();
        p.start(r.clone());
        assert_eq!(p.take(&r), Some(image::load(&r).unwrap()));
        assert_eq!(p.take(&r), None, "a guess is used once");
        assert_eq!(
            p.stats(),
            PrefetchStats {
                started: 1,
                hits: 1,
                wrong: 0,
                unusable: 0
            }
        );
    }

    #[test]
    fn another_reference_is_not_served() {
        let d = tempfile::tempdir().unwrap();
        let (p1, r) = png(d.path(), "0001.png", 50);
        let mut p = Prefetch::new();
        p.start(r.clone());
        let same_file_other_spelling = p1.display().to_string();
        assert_eq!(p.take(&same_file_other_spelling), None);
        assert_eq!(p.stats().wrong, 1);
    }

    #[test]
    fn a_file_changed_after_the_speculative_read_is_loaded_again() {
        let d = tempfile::tempdir().unwrap();
        let (path, r) = png(d.path(), "0001.png", 50);
        let mut p = Prefetch::new();
        p.start(r.clone());
        wait_ready(&mut p);
        png(d.path(), "0001.png", 200);
        assert_eq!(p.take(&r), None);
        assert_eq!(p.stats().unusable, 1);
        assert_eq!(image::load(&r).unwrap()[[0, 0, 0]], 200.0);
        // Same length and modification time, different bytes: still refused.
        let original = std::fs::read(&path).unwrap();
        p.start(r.clone());
        wait_ready(&mut p);
        let mtime = std::fs::metadata(&path).unwrap().modified().unwrap();
        let mut changed = original.clone();
        let last = changed.len() - 1;
        changed[last] ^= 0xFF;
        std::fs::write(&path, &changed).unwrap();
        std::fs::File::options()
            .write(true)
            .open(&path)
            .unwrap()
            .set_modified(mtime)
            .unwrap();
        assert_eq!(identity(&path).map(|i| i.len), Some(original.len() as u64));
        assert_eq!(p.take(&r), None);
        assert_eq!(p.stats().unusable, 2);
    }

    #[test]
    fn missing_or_corrupt_guesses_are_never_used() {
        let d = tempfile::tempdir().unwrap();
        let r = format!("file://{}", d.path().join("0002.png").display());
        let mut p = Prefetch::new();
        p.start(r.clone());
        assert_eq!(p.take(&r), None);
        std::fs::write(d.path().join("0002.png"), b"not a png").unwrap();
        p.start(r.clone());
        wait_ready(&mut p);
        png(d.path(), "0002.png", 9);
        assert_eq!(p.take(&r), None);
        assert_eq!(
            p.stats(),
            PrefetchStats {
                started: 2,
                hits: 0,
                wrong: 0,
                unusable: 2
            }
        );
        p.start("image:1;1;gray8;AA==".into());
        assert_eq!(p.stats().started, 2, "memory images are not speculated");
    }

    #[test]
    fn directories_and_fifos_are_not_read() {
        let d = tempfile::tempdir().unwrap();
        let fifo = d.path().join("0003.png");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success());
        let mut refs = vec![d.path().display().to_string()];
        if made {
            refs.push(fifo.display().to_string());
        } else {
            eprintln!("mkfifo unavailable: only the directory case is checked");
        }
        let mut p = Prefetch::new();
        for (k, r) in refs.iter().enumerate() {
            p.start(r.clone());
            // Reading a FIFO nobody writes to would block: the guess must finish without reading.
            wait_ready(&mut p);
            assert_eq!(p.take(r), None);
            assert_eq!(p.stats().unusable, k as u64 + 1);
        }
    }
}
