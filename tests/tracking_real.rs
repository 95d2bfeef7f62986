//! Real-sequence accuracy and speed of the presets (VOT layout under `ROTRACK_DATA`); ignored in CI.
//! `ROTRACK_DATA=../shared/data/sequences ROTRACK_PRESETS=default,cfnet-dsr cargo test --release
//! --test tracking_real -- --ignored --nocapture` prints per sequence and frame-weighted mean IoU, AUC
//! (success over 21 thresholds, one pass), supervised failures (IoU 0 → re-initialise 5 frames later)
//! and FPS (tracking only, and including JPEG decoding). `ROTRACK_SET=key=value,...` overrides parameters.

mod tracking_common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rotrack::geometry::{Point, RotatedRect};
use rotrack::imaging::decode::load;
use rotrack::tracking::{Params, build};
use tracking_common::iou_poly;

struct Sequence {
    name: String,
    frames: Vec<PathBuf>,
    truth: Vec<Option<Vec<Point>>>,
}

fn read_sequence(dir: &Path) -> Option<Sequence> {
    let text = std::fs::read_to_string(dir.join("groundtruth.txt")).ok()?;
    let truth: Vec<Option<Vec<Point>>> = text
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|t| t.trim().parse().ok()).collect();
            if v.iter().any(|x| !x.is_finite()) {
                return None;
            }
            match v.len() {
                4 => Some(rotrack::geometry::Rect::new(v[0], v[1], v[2], v[3]).to_polygon()),
                8 => Some((0..4).map(|i| Point::new(v[2 * i], v[2 * i + 1])).collect()),
                _ => None,
            }
        })
        .collect();
    let frames: Vec<PathBuf> = (1..=truth.len())
        .map(|i| dir.join("color").join(format!("{i:08}.jpg")))
        .collect();
    Some(Sequence {
        name: dir.file_name()?.to_string_lossy().into_owned(),
        frames,
        truth,
    })
}

#[derive(Default, Clone)]
struct Stats {
    ious: Vec<f64>,
    failures: usize,
    track_secs: f64,
    total_secs: f64,
    tracked_frames: usize,
}

impl Stats {
    fn mean(&self) -> f64 {
        self.ious.iter().sum::<f64>() / self.ious.len().max(1) as f64
    }
    fn auc(&self) -> f64 {
        let n = self.ious.len().max(1) as f64;
        (0..=20)
            .map(|k| self.ious.iter().filter(|&&v| v > k as f64 / 20.0).count() as f64 / n)
            .sum::<f64>()
            / 21.0
    }
}

/// One pass (no re-initialisation) when `supervised` is false; VOT-style re-initialisation otherwise.
fn run(params: &Params, seq: &Sequence, supervised: bool) -> Stats {
    let mut st = Stats::default();
    let Ok(mut tracker) = build(params) else {
        return st;
    };
    let mut t = 0;
    let mut init_at = Some(0);
    let start = Instant::now();
    while t < seq.frames.len() {
        let Ok(frame) = load(&seq.frames[t]) else {
            break;
        };
        if init_at.is_some_and(|i| t >= i) {
            let Some(poly) = &seq.truth[t] else {
                t += 1;
                continue;
            };
            let Some(r) = RotatedRect::from_polygon(poly) else {
                break;
            };
            let t0 = Instant::now();
            if tracker.initialize(&frame, r).is_err() {
                break;
            }
            st.track_secs += t0.elapsed().as_secs_f64();
            init_at = None;
            t += 1;
            continue;
        }
        let t0 = Instant::now();
        let Ok(e) = tracker.update(&frame) else { break };
        st.track_secs += t0.elapsed().as_secs_f64();
        st.tracked_frames += 1;
        if let Some(poly) = &seq.truth[t] {
            let v = iou_poly(&e.region, poly);
            if supervised && v <= 0.0 {
                st.failures += 1;
                init_at = Some(t + 5);
                t += 5;
                continue;
            }
            st.ious.push(v);
        }
        t += 1;
    }
    st.total_secs = start.elapsed().as_secs_f64();
    st
}

#[test]
#[ignore]
fn real_sequences_table() {
    let Ok(root) = std::env::var("ROTRACK_DATA") else {
        eprintln!("ROTRACK_DATA is not set: skipping the real-sequence table");
        return;
    };
    let presets = std::env::var("ROTRACK_PRESETS").unwrap_or_else(|_| "default".into());
    let overrides = std::env::var("ROTRACK_SET").unwrap_or_default();
    let supervised = std::env::var("ROTRACK_SUPERVISED")
        .map(|v| v != "0")
        .unwrap_or(true);
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_dir())
                .collect()
        })
        .unwrap_or_default();
    dirs.sort();
    let seqs: Vec<Sequence> = dirs.iter().filter_map(|d| read_sequence(d)).collect();
    for preset in presets.split(',') {
        let mut params = Params::preset(preset).unwrap();
        for kv in overrides.split(',').filter(|s| !s.is_empty()) {
            let (k, v) = kv.split_once('=').unwrap();
            params.set(k, v).unwrap();
        }
        let mut all = Stats::default();
        for seq in &seqs {
            let one = run(&params, seq, false);
            let sup = if supervised {
                run(&params, seq, true)
            } else {
                Stats::default()
            };
            eprintln!(
                "{preset:>12} {:<18} IoU {:.3} AUC {:.3} zero-IoU {:>4} failures {:>2} fps {:>6.0}",
                seq.name,
                one.mean(),
                one.auc(),
                one.ious.iter().filter(|&&v| v <= 0.0).count(),
                sup.failures,
                one.tracked_frames as f64 / one.track_secs.max(1e-9)
            );
            all.ious.extend(&one.ious);
            all.failures += sup.failures;
            all.track_secs += one.track_secs;
            all.total_secs += one.total_secs;
            all.tracked_frames += one.tracked_frames;
        }
        eprintln!(
            "TOTAL {preset} {overrides}: mean IoU {:.3} AUC {:.3} zero-IoU frames {} supervised failures {} fps {:.0} (with decoding {:.0})",
            all.mean(),
            all.auc(),
            all.ious.iter().filter(|&&v| v <= 0.0).count(),
            all.failures,
            all.tracked_frames as f64 / all.track_secs.max(1e-9),
            all.tracked_frames as f64 / all.total_secs.max(1e-9)
        );
    }
}
