//! Measurement on real VOT-layout sequences (ignored by default; needs the models and the data):
//! `ROTRACK_SEQUENCES=../shared/data/sequences cargo test --release
//! --test backbone_devset -- --ignored --nocapture`. Prints mean IoU, zero-overlap frames and the
//! per-stage cost for each preset (`ROTRACK_PRESETS`, comma-separated; a `+rgb` suffix feeds RGB,
//! `@key=value;...` overrides `nano.*` parameters).

mod backbone_common;
mod tracking_common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rotrack::geometry::{Point, Rect, RotatedRect};
use rotrack::tracking::Tracker;
use rotrack::tracking::learned::ChannelOrder;
use rotrack::tracking::learned::LearnedParams;
use rotrack::tracking::learned::NanoTracker;
use rotrack::tracking::params::Params;
use tracking_common::iou;

fn env_path(var: &str, default: &str) -> PathBuf {
    std::env::var_os(var)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(default))
}

/// Ground truth line → rotated rect (`None` for unannotated frames).
fn parse_gt(line: &str) -> Option<RotatedRect> {
    let v: Vec<f64> = line
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    if v.iter().any(|x| !x.is_finite()) {
        return None;
    }
    match v.len() {
        4 => Some(RotatedRect::from_rect(&Rect::new(v[0], v[1], v[2], v[3]))),
        8 => RotatedRect::from_polygon(
            &(0..4)
                .map(|i| Point::new(v[2 * i], v[2 * i + 1]))
                .collect::<Vec<_>>(),
        ),
        _ => None,
    }
}

/// `name` is a preset, optionally with `+rgb` and then `@key=value;key=value` overrides of the
/// learned tracker's parameters (e.g. `nano-dsr@scale.passes=false;rotation.per_frame=3`).
fn params_for(name: &str, models: &Path) -> Option<LearnedParams> {
    let (name, overrides) = name.split_once('@').unwrap_or((name, ""));
    let (base, rgb) = match name.strip_suffix("+rgb") {
        Some(b) => (b, true),
        None => (name, false),
    };
    let mut all = Params::preset(base).ok()?;
    for kv in overrides.split(';').filter(|s| !s.is_empty()) {
        let (k, v) = kv.split_once('=')?;
        all.set(k, v).unwrap_or_else(|e| panic!("{kv}: {e}"));
    }
    let Params::Nano(mut p) = all else {
        return None;
    };
    p.model_dir = Some(models.to_path_buf());
    if rgb {
        p.channels = ChannelOrder::Rgb;
    }
    Some(p)
}

#[test]
#[ignore = "needs ../shared models and sequences; a measurement, minutes long"]
fn devset_mean_iou_per_preset() {
    let models = backbone_common::model_dir();
    let data = env_path("ROTRACK_SEQUENCES", "../shared/data/sequences");
    assert!(
        data.is_dir(),
        "sequences not found at {} (set ROTRACK_SEQUENCES)",
        data.display()
    );
    let presets = std::env::var("ROTRACK_PRESETS").unwrap_or_else(|_| "nano,nano-dsr".into());
    let seqs: Vec<String> = match std::env::var("ROTRACK_SEQS") {
        Ok(s) => s.split(',').map(String::from).collect(),
        Err(_) => std::fs::read_to_string(data.join("list.txt"))
            .unwrap()
            .lines()
            .map(String::from)
            .collect(),
    };
    let mut plain_iou = None;
    for name in presets.split(',') {
        let params = params_for(name, &models).unwrap_or_else(|| panic!("unknown preset {name}"));
        let (mut total, mut frames, mut zero) = (0.0, 0usize, 0usize);
        // Sequences annotated with 4-point polygons (the rotated ones).
        let (mut rot_total, mut rot_frames) = (0.0, 0usize);
        let mut times = rotrack::tracking::learned::StageTimes::default();
        let mut wall = 0.0;
        for seq in &seqs {
            let dir = data.join(seq);
            let gt: Vec<Option<RotatedRect>> = std::fs::read_to_string(dir.join("groundtruth.txt"))
                .unwrap()
                .lines()
                .map(parse_gt)
                .collect();
            let mut images: Vec<PathBuf> = std::fs::read_dir(dir.join("color"))
                .unwrap()
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "jpg" || x == "png"))
                .collect();
            images.sort();
            let Some(init) = gt.first().copied().flatten() else {
                continue;
            };
            let mut tracker = NanoTracker::new(params.clone()).unwrap();
            let (mut s_total, mut s_frames) = (0.0, 0usize);
            for (k, path) in images.iter().enumerate().take(gt.len()) {
                let frame = rotrack::imaging::decode::load(path).unwrap();
                let t0 = Instant::now();
                let est = if k == 0 {
                    tracker.initialize(&frame, init)
                } else {
                    tracker.update(&frame)
                }
                .unwrap();
                if k > 0 {
                    wall += t0.elapsed().as_secs_f64();
                }
                if let (true, Some(g)) = (k > 0, gt[k]) {
                    let v = iou(&est.region, &g);
                    s_total += v;
                    s_frames += 1;
                    zero += (v == 0.0) as usize;
                }
            }
            times.add(&tracker.stage_times());
            eprintln!(
                "{name:>12} {seq:<18} mean IoU {:.3} ({s_frames} frames)",
                s_total / s_frames.max(1) as f64
            );
            total += s_total;
            frames += s_frames;
            let polygon_gt = std::fs::read_to_string(dir.join("groundtruth.txt"))
                .ok()
                .and_then(|t| t.lines().next().map(|l| l.split(',').count() == 8))
                .unwrap_or(false);
            if polygon_gt {
                rot_total += s_total;
                rot_frames += s_frames;
            }
        }
        let n = times.frames.max(1) as f64;
        let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3 / n;
        let mean = total / frames.max(1) as f64;
        eprintln!(
            "{name:>12} POLYGON-GT mean IoU {:.4} over {rot_frames} frames",
            rot_total / rot_frames.max(1) as f64
        );
        eprintln!(
            "{name:>12} ALL mean IoU {mean:.4} over {frames} frames, {zero} zero-overlap frames; per frame: crop {:.2} ms, backbone {:.2} ms ({:.1} runs), head {:.2} ms ({:.1} runs), post {:.2} ms, update {:.2} ms (tracker wall {:.2} ms)",
            ms(times.crop),
            ms(times.backbone),
            times.backbone_runs as f64 / n,
            ms(times.head),
            times.head_runs as f64 / n,
            ms(times.post),
            wall * 1e3 / n,
            ms(times.update)
        );
        if name == "nano" {
            plain_iou = Some(mean);
        }
    }
    // Plain NanoTrack v2 must track these sequences sensibly (OpenCV's port: mean IoU ≈ 0.7).
    if let Some(m) = plain_iou {
        assert!(m > 0.5, "nano mean IoU {m:.3}");
    }
}
