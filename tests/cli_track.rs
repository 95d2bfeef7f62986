//! The CLI end to end with the real tracker on a generated dataset of 2 synthetic sequences:
//! `track` (one-pass, deterministic; supervised in two shards) → `eval` (JSON, plot), `bench`, `demo`.

use rotrack::synth::{self, SynthConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FRAMES: usize = 16;

fn dataset(root: &Path) -> PathBuf {
    let data = root.join("data");
    for mut cfg in [SynthConfig::rotating(), SynthConfig::translating()] {
        cfg.frames = FRAMES;
        synth::generate(&cfg)
            .write_vot(&data.join(&cfg.name))
            .unwrap();
    }
    data
}

fn rotrack(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rotrack {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

#[test]
fn track_eval_bench_end_to_end() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let data = dataset(root);
    let (ope, again, sup) = (root.join("ope"), root.join("again"), root.join("sup"));

    rotrack(&[
        "track",
        &s(&data),
        "--preset",
        "default",
        "--out",
        &s(&ope),
        "--threads",
        "2",
    ]);
    for name in ["rotating", "translating"] {
        let txt = std::fs::read_to_string(ope.join(name).join(format!("{name}_001.txt"))).unwrap();
        let lines: Vec<&str> = txt.lines().collect();
        assert_eq!(lines.len(), FRAMES);
        assert_eq!(lines[0], "1");
        for l in &lines[1..] {
            let n = rotrack::eval::region::parse_line(l).unwrap();
            assert!(n.is_shape(), "{l}");
        }
        for suffix in [
            "_time.value",
            "_tracker_time.value",
            "_confidence.value",
            "_run.json",
        ] {
            assert!(
                ope.join(name).join(format!("{name}_001{suffix}")).is_file(),
                "{suffix}"
            );
        }
    }

    // Same input and preset: byte-identical regions and confidences.
    rotrack(&[
        "track",
        &s(&data),
        "--preset",
        "default",
        "--out",
        &s(&again),
        "--threads",
        "1",
    ]);
    for name in ["rotating", "translating"] {
        for suffix in [".txt", "_confidence.value", "_run.json"] {
            let f = format!("{name}/{name}_001{suffix}");
            assert_eq!(
                std::fs::read(ope.join(&f)).unwrap(),
                std::fs::read(again.join(&f)).unwrap(),
                "{f} differs"
            );
        }
    }

    // Supervised, in two shards into one directory.
    rotrack(&[
        "track",
        &s(&data),
        "--mode",
        "supervised",
        "--shard",
        "1/2",
        "--out",
        &s(&sup),
    ]);
    rotrack(&[
        "track",
        &s(&data),
        "--mode",
        "supervised",
        "--shard",
        "2/2",
        "--out",
        &s(&sup),
    ]);

    let (json, plot) = (root.join("scores.json"), root.join("success.png"));
    let out = rotrack(&[
        "eval",
        &s(&ope),
        &s(&sup),
        "--data",
        &s(&data),
        "--json",
        &s(&json),
        "--plot",
        &s(&plot),
    ]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("AUC"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let sets = v["results"].as_array().unwrap();
    assert_eq!(sets[0]["sequences"], 2);
    let auc = sets[0]["one_pass"]["auc"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&auc));
    assert_eq!(sets[1]["sequences"], 2);
    assert!(sets[1]["supervised"]["accuracy"].as_f64().is_some());
    assert!(image::open(&plot).is_ok());

    // bench: two presets, both experiments, one table.
    let other = rotrack::tracking::params::PRESETS
        .iter()
        .find(|p| **p != "default")
        .copied()
        .unwrap_or("default");
    let presets = format!("default,{other}");
    let bj = root.join("bench.json");
    let out = rotrack(&[
        "bench",
        &s(&data),
        "--presets",
        &presets,
        "--mode",
        "both",
        "--json",
        &s(&bj),
    ]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("default") && table.contains(other),
        "{table}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&bj).unwrap()).unwrap();
    for set in v["results"].as_array().unwrap() {
        assert!(
            set["one_pass"]["auc"].is_number() && set["supervised"]["failures"].is_number(),
            "{set}"
        );
    }
}

#[test]
fn demo_writes_its_picture() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("demo");
    let out = rotrack(&["demo", "--out", &s(&out_dir), "--frames", "12"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("mean IoU") && text.contains("angle error"),
        "{text}"
    );
    let gif = std::fs::File::open(out_dir.join("demo.gif")).unwrap();
    let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(gif)).unwrap();
    use image::AnimationDecoder;
    assert_eq!(decoder.into_frames().count(), 12);
    // On a given sequence, as a PNG contact sheet.
    let seq = out_dir.join("rotating");
    let sheet_dir = tmp.path().join("sheet");
    rotrack(&[
        "demo",
        &s(&seq),
        "--out",
        &s(&sheet_dir),
        "--picture",
        "png",
    ]);
    assert!(image::open(sheet_dir.join("demo.png")).is_ok());
}
