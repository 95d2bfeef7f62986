//! `rotrack eval` and `rotrack bench` report the angle error and the upright ceiling on a
//! `rotrack synth` rotating sequence (polygon ground truth): the ground truth itself as results
//! scores angle error 0, its upright bounding boxes score exactly the ceiling, which is below 1.

use rotrack::eval::Region;
use rotrack::eval::region::parse_line;
use std::path::Path;
use std::process::{Command, Output};

const FRAMES: usize = 20;

fn rotrack(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .env_remove("ROTRACK_MODELS")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rotrack {args:?}\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `rotrack synth DIR --kind rotating --frames 20`; returns the ground-truth lines.
fn synth(dir: &Path) -> Vec<String> {
    let d = dir.display().to_string();
    let frames = FRAMES.to_string();
    rotrack(&["synth", &d, "--kind", "rotating", "--frames", &frames]);
    let gt = std::fs::read_to_string(dir.join("groundtruth.txt")).unwrap();
    let lines: Vec<String> = gt.lines().map(str::to_string).collect();
    assert_eq!(lines.len(), FRAMES);
    assert!(lines[1..].iter().all(|l| l.split(',').count() == 8), "{gt}");
    lines
}

/// A one-pass result file: `1` on the first frame, then `line(i)`.
fn write_results(root: &Path, seq: &str, line: impl Fn(usize) -> String) {
    let dir = root.join(seq);
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = "1\n".to_string();
    for i in 1..FRAMES {
        text += &line(i);
        text += "\n";
    }
    std::fs::write(dir.join(format!("{seq}_001.txt")), text).unwrap();
}

fn upright_box(line: &str) -> String {
    let b = parse_line(line).unwrap().bounding_box().unwrap();
    Region::Rect(b).to_text()
}

#[test]
fn eval_reports_zero_angle_error_and_the_upright_ceiling() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let seq = root.join("data/rotating");
    let gt = synth(&seq);
    write_results(&root.join("truth"), "rotating", |i| gt[i].clone());
    write_results(&root.join("upright"), "rotating", |i| upright_box(&gt[i]));
    let p = |x: &str| root.join(x).display().to_string();
    let out = rotrack(&[
        "eval",
        &p("truth"),
        &p("upright"),
        "--data",
        &p("data/rotating"),
        "--json",
        &p("scores.json"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("angle°") && stdout.contains("upright"),
        "{stdout}"
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("scores.json")).unwrap()).unwrap();
    let truth = &json["results"][0]["one_pass"];
    let upright = &json["results"][1]["one_pass"];
    assert_eq!(truth["frames"], FRAMES - 1);
    assert_eq!(truth["mean_iou"].as_f64(), Some(1.0));
    let e = truth["angle_error_deg"].as_f64().unwrap();
    assert!(e.abs() < 1e-9, "{e}");
    assert_eq!(truth["angle_frames"], FRAMES - 1);
    let ceiling = truth["upright_ceiling"].as_f64().unwrap();
    assert!(ceiling > 0.3 && ceiling < 0.99, "{ceiling}");
    // The ceiling depends only on the ground truth, and is what its upright boxes score.
    assert_eq!(upright["upright_ceiling"].as_f64(), Some(ceiling));
    let upright_iou = upright["mean_iou"].as_f64().unwrap();
    assert!(
        (upright_iou - ceiling).abs() < 1e-12,
        "{upright_iou} {ceiling}"
    );
    // The upright boxes miss the turn: a positive angle error.
    let ue = upright["angle_error_deg"].as_f64().unwrap();
    assert!(ue > 5.0, "{ue}");
}

#[test]
fn eval_shows_no_angle_error_on_rectangle_ground_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let seq = root.join("data/rotating");
    let gt = synth(&seq);
    // Replace the ground truth by its upright boxes: rectangles only.
    let rects: Vec<String> = gt.iter().map(|l| upright_box(l)).collect();
    std::fs::write(seq.join("groundtruth.txt"), rects.join("\n") + "\n").unwrap();
    write_results(&root.join("truth"), "rotating", |i| rects[i].clone());
    let p = |x: &str| root.join(x).display().to_string();
    let out = rotrack(&[
        "eval",
        &p("truth"),
        "--data",
        &p("data/rotating"),
        "--json",
        &p("scores.json"),
    ]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("scores.json")).unwrap()).unwrap();
    let one_pass = &json["results"][0]["one_pass"];
    assert!(one_pass["angle_error_deg"].is_null(), "{one_pass}");
    assert_eq!(one_pass["upright_ceiling"].as_f64(), Some(1.0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let row = stdout.lines().nth(2).unwrap();
    let cells: Vec<&str> = row.split_whitespace().collect();
    // name, seqs, AUC, prec@20, mIoU, angle°, upright
    assert_eq!(cells[5..7], ["-", "1.000"], "{stdout}");
}

#[test]
fn bench_reports_angle_error_and_upright_ceiling() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let seq = root.join("rotating");
    synth(&seq);
    let p = |x: &str| root.join(x).display().to_string();
    let out = rotrack(&[
        "bench",
        &p("rotating"),
        "--presets",
        "default",
        "--mode",
        "ope",
        "--json",
        &p("bench.json"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("angle°") && stdout.contains("upright"),
        "{stdout}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("bench.json")).unwrap()).unwrap();
    let one_pass = &json["results"][0]["one_pass"];
    let e = one_pass["angle_error_deg"].as_f64().unwrap();
    assert!((0.0..=90.0).contains(&e), "{one_pass}");
    let c = one_pass["upright_ceiling"].as_f64().unwrap();
    assert!(c > 0.3 && c < 0.99, "{one_pass}");
}
