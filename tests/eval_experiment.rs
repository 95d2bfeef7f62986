//! One-pass and supervised runs with test-double trackers (no real tracker or image files needed),
//! and the results files they produce.

use rotrack::eval::experiment::{self, ExperimentConfig, Mode};
use rotrack::eval::results::{self, RunInfo};
use rotrack::eval::{Region, Sequence};
use rotrack::geometry::{Rect, RotatedRect};
use rotrack::imaging::Planar;
use rotrack::tracking::{Estimate, TrackError, Tracker};
use std::path::PathBuf;

/// Reports the initialisation region on every frame, with a confidence that counts frames.
struct Echo {
    region: Option<RotatedRect>,
    frames: usize,
}

impl Tracker for Echo {
    fn initialize(&mut self, _frame: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
        self.region = Some(target);
        self.frames = 0;
        Ok(Estimate {
            region: target,
            confidence: 1.0,
            lost: false,
        })
    }
    fn update(&mut self, _frame: &Planar) -> Result<Estimate, TrackError> {
        self.frames += 1;
        let region = self
            .region
            .ok_or_else(|| TrackError::BadFrame("not initialised".into()))?;
        Ok(Estimate {
            region,
            confidence: 1.0 / self.frames as f64,
            lost: false,
        })
    }
}

fn echo() -> Echo {
    Echo {
        region: None,
        frames: 0,
    }
}

fn rect(x: f64, y: f64) -> Region {
    Region::Rect(Rect::new(x, y, 10.0, 10.0))
}

fn sequence(gt: Vec<Region>) -> Sequence {
    Sequence {
        name: "double".into(),
        dir: PathBuf::from("unused"),
        frames: (0..gt.len())
            .map(|i| PathBuf::from(format!("{i}.png")))
            .collect(),
        groundtruth: gt,
        size: (100, 100),
    }
}

fn run(seq: &Sequence, mode: Mode) -> experiment::Trajectory {
    let mut t = echo();
    let mut seen = Vec::new();
    let traj = experiment::run_with_loader(
        &mut t,
        seq,
        &ExperimentConfig::new(mode),
        &mut |_| Ok(Planar::zeros((3, 4, 4))),
        &mut |i| seen.push(i),
    )
    .unwrap();
    assert_eq!(
        seen,
        (0..seq.len()).collect::<Vec<_>>(),
        "every frame is reported once, in order"
    );
    traj
}

/// Target at (0,0) for frames 0..=4, then at (50,50).
fn jumping(n: usize) -> Vec<Region> {
    (0..n)
        .map(|i| {
            if i < 5 {
                rect(0.0, 0.0)
            } else {
                rect(50.0, 50.0)
            }
        })
        .collect()
}

#[test]
fn one_pass_initialises_once() {
    let seq = sequence(jumping(12));
    let t = run(&seq, Mode::Ope);
    assert_eq!(t.regions[0], Region::Special(1));
    assert!(t.regions[1..].iter().all(|r| *r == rect(0.0, 0.0)));
    assert!(t.tracker_time.iter().all(|x| x.is_some()) && t.total_time.iter().all(|x| x.is_some()));
    assert_eq!(t.confidence[2], Some(0.5));
}

#[test]
fn supervised_reinitialises_five_frames_after_a_failure() {
    let seq = sequence(jumping(14));
    let t = run(&seq, Mode::Supervised);
    let codes: Vec<String> = t.regions.iter().map(|r| r.to_text()).collect();
    let want: Vec<String> = [
        "1", "r", "r", "r", "r", "2", "0", "0", "0", "0", "1", "s", "s", "s",
    ]
    .iter()
    .map(|c| match *c {
        "r" => rect(0.0, 0.0).to_text(),
        "s" => rect(50.0, 50.0).to_text(),
        other => other.to_string(),
    })
    .collect();
    assert_eq!(codes, want);
    assert!(t.tracker_time[7].is_none() && t.tracker_time[5].is_some());
}

#[test]
fn unannotated_frames_neither_initialise_nor_fail() {
    let mut gt = jumping(9);
    gt[0] = Region::Special(0);
    gt[5] = Region::Special(0);
    gt[6] = Region::Special(0);
    gt[7] = Region::Special(0);
    gt[8] = rect(0.0, 0.0);
    let seq = sequence(gt);
    let t = run(&seq, Mode::Supervised);
    assert_eq!(
        t.regions[0],
        Region::Special(0),
        "not run before the first annotation"
    );
    assert_eq!(t.regions[1], Region::Special(1));
    // Frames 5..=7 have no ground truth: no failure, the tracker keeps running.
    assert!(
        t.regions[2..].iter().all(|r| *r == rect(0.0, 0.0)),
        "{:?}",
        t.regions
    );
}

#[test]
fn tracker_errors_name_the_frame() {
    struct Failing;
    impl Tracker for Failing {
        fn initialize(&mut self, _f: &Planar, target: RotatedRect) -> Result<Estimate, TrackError> {
            Ok(Estimate {
                region: target,
                confidence: 0.0,
                lost: false,
            })
        }
        fn update(&mut self, _f: &Planar) -> Result<Estimate, TrackError> {
            Err(TrackError::BadFrame("broken".into()))
        }
    }
    let seq = sequence(jumping(3));
    let e = experiment::run_with_loader(
        &mut Failing,
        &seq,
        &ExperimentConfig::new(Mode::Ope),
        &mut |_| Ok(Planar::zeros((3, 4, 4))),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("frame 1"), "{e}");
}

#[test]
fn results_round_trip_and_are_deterministic() {
    let seq = sequence(jumping(14));
    let info = RunInfo {
        mode: Mode::Supervised,
        preset: "double".into(),
        params: serde_json::json!({"k": 1}),
    };
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    results::write(&a, &seq.name, &run(&seq, Mode::Supervised), &info).unwrap();
    results::write(&b, &seq.name, &run(&seq, Mode::Supervised), &info).unwrap();
    for f in [
        "double_001.txt",
        "double_001_confidence.value",
        "double_001_run.json",
    ] {
        let x = std::fs::read(a.join("double").join(f)).unwrap();
        let y = std::fs::read(b.join("double").join(f)).unwrap();
        assert_eq!(x, y, "{f} differs between identical runs");
    }
    let text = std::fs::read_to_string(a.join("double/double_001.txt")).unwrap();
    assert_eq!(text.lines().next(), Some("1"));
    assert_eq!(text.lines().nth(1), Some("0.0000,0.0000,10.0000,10.0000"));
    let times = std::fs::read_to_string(a.join("double/double_001_time.value")).unwrap();
    assert_eq!(times.lines().count(), 14);
    assert_eq!(
        times.lines().nth(7),
        Some(""),
        "frames not run have no time"
    );
    let back = results::read(&a, "double").unwrap().unwrap();
    assert_eq!(back.mode(), Mode::Supervised);
    assert_eq!(back.regions.len(), 14);
    assert_eq!(back.confidence[2], Some(0.5));
    // No temporary files are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(a.join("double"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
    assert!(results::read(&a, "absent").unwrap().is_none());
}

#[test]
fn mode_is_inferred_for_foreign_results() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("seq");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("seq_001.txt"), "1\n1,1,4,4\n2\n0\n1\n").unwrap();
    assert_eq!(
        results::read(tmp.path(), "seq").unwrap().unwrap().mode(),
        Mode::Supervised
    );
    std::fs::write(dir.join("seq_001.txt"), "1\n1,1,4,4\n1,1,4,4\n").unwrap();
    assert_eq!(
        results::read(tmp.path(), "seq").unwrap().unwrap().mode(),
        Mode::Ope
    );
}
