//! `rotrack eval` end to end on a generated 2-sequence dataset with results written by test-double
//! trackers (an oracle and a static one): table, JSON, success plot, shard merging, missing results.

use rotrack::eval::experiment::Mode;
use rotrack::eval::results::{self, RunInfo};
use rotrack::eval::{Region, Trajectory};
use rotrack::geometry::Rect;
use std::path::Path;
use std::process::Command;

const FRAMES: usize = 12;

fn truth(seq: usize, i: usize) -> Rect {
    Rect::new(
        5.0 + 2.0 * i as f64 + seq as f64,
        8.0 + i as f64,
        12.0,
        10.0,
    )
}

/// Two VOT sequences in a dataset with `list.txt`.
fn dataset(root: &Path) {
    for s in 0..2 {
        let dir = root.join(format!("seq{s}"));
        std::fs::create_dir_all(dir.join("color")).unwrap();
        let mut gt = String::new();
        for i in 0..FRAMES {
            image::RgbImage::new(64, 48)
                .save(dir.join(format!("color/{:08}.png", i + 1)))
                .unwrap();
            let r = truth(s, i);
            gt += &format!("{},{},{},{}\n", r.x, r.y, r.w, r.h);
        }
        std::fs::write(dir.join("groundtruth.txt"), gt).unwrap();
        std::fs::write(
            dir.join("sequence"),
            "channels.color=color/%08d.png\nwidth=64\nheight=48\n",
        )
        .unwrap();
    }
    std::fs::write(root.join("list.txt"), "seq0\nseq1\n").unwrap();
}

fn trajectory(s: usize, oracle: bool) -> Trajectory {
    let mut t = Trajectory::unknown(FRAMES);
    for i in 0..FRAMES {
        t.regions[i] = if i == 0 {
            Region::Special(1)
        } else {
            Region::Rect(if oracle { truth(s, i) } else { truth(s, 0) })
        };
        t.tracker_time[i] = Some(0.01);
        t.total_time[i] = Some(0.02);
        t.confidence[i] = Some(1.0);
    }
    t
}

fn write(dir: &Path, seqs: &[usize], oracle: bool) {
    let info = RunInfo {
        mode: Mode::Ope,
        preset: "double".into(),
        params: serde_json::json!({}),
    };
    for &s in seqs {
        results::write(dir, &format!("seq{s}"), &trajectory(s, oracle), &info).unwrap();
    }
}

fn rotrack(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn eval_scores_compares_and_plots() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    dataset(&root.join("data"));
    // The oracle's results arrive as two shards in one directory.
    write(&root.join("oracle"), &[0], true);
    write(&root.join("oracle"), &[1], true);
    write(&root.join("static"), &[0, 1], false);
    let p = |x: &str| root.join(x).display().to_string();
    let out = rotrack(&[
        "eval",
        &p("oracle"),
        &p("static"),
        "--data",
        &p("data"),
        "--json",
        &p("scores.json"),
        "--plot",
        &p("success.png"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("oracle") && stdout.contains("static") && stdout.contains("AUC"),
        "{stdout}"
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("scores.json")).unwrap()).unwrap();
    let sets = json["results"].as_array().unwrap();
    assert_eq!(sets.len(), 2);
    assert_eq!(sets[0]["name"], "oracle");
    assert_eq!(sets[0]["sequences"], 2);
    assert_eq!(sets[0]["one_pass"]["auc"].as_f64(), Some(1.0));
    assert_eq!(sets[0]["one_pass"]["frames"], 2 * (FRAMES - 1));
    assert!((sets[0]["fps_tracker"].as_f64().unwrap() - 100.0).abs() < 1e-6);
    let static_auc = sets[1]["one_pass"]["auc"].as_f64().unwrap();
    assert!(static_auc > 0.0 && static_auc < 0.8, "{static_auc}");
    assert!(sets[1]["supervised"].is_null());

    let png = image::open(root.join("success.png")).unwrap();
    assert_eq!((png.width(), png.height()), (800, 600));
}

#[test]
fn eval_reports_missing_sequences() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    dataset(&root.join("data"));
    write(&root.join("half"), &[1], true);
    let out = rotrack(&[
        "eval",
        &root.join("half").display().to_string(),
        "--data",
        &root.join("data").display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("seq0"));
}

#[test]
fn eval_rejects_results_of_the_wrong_length() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    dataset(&root.join("data"));
    std::fs::create_dir_all(root.join("bad/seq0")).unwrap();
    std::fs::write(root.join("bad/seq0/seq0_001.txt"), "1\n1,1,4,4\n").unwrap();
    let out = rotrack(&[
        "eval",
        &root.join("bad").display().to_string(),
        "--data",
        &root.join("data").display().to_string(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("2 result lines for 12 frames"));
}

#[test]
fn shards_partition_sorted_sequences() {
    let tmp = tempfile::tempdir().unwrap();
    for n in ["d", "b", "a", "c", "e"] {
        let dir = tmp.path().join(n);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("groundtruth.txt"), "0,0,1,1\n").unwrap();
    }
    let pick = |k: usize| -> Vec<String> {
        rotrack::cli::track::select(
            tmp.path(),
            Some(rotrack::cli::track::Shard { index: k, count: 2 }),
        )
        .unwrap()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
    };
    assert_eq!(pick(1), ["a", "c", "e"]);
    assert_eq!(pick(2), ["b", "d"]);
    assert!("0/2".parse::<rotrack::cli::track::Shard>().is_err());
    assert!("3/2".parse::<rotrack::cli::track::Shard>().is_err());
    assert_eq!(
        "2/3".parse::<rotrack::cli::track::Shard>(),
        Ok(rotrack::cli::track::Shard { index: 2, count: 3 })
    );
}
