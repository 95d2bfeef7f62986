//! `rotrack track --shard auto` as cluster engines run it: N Slurm array tasks
//! (`SLURM_ARRAY_TASK_ID` / `SLURM_ARRAY_TASK_COUNT`) or Kubernetes Indexed Job pods
//! (`JOB_COMPLETION_INDEX` with `auto/N`) into one folder equal one unsharded run bit for bit.

use rotrack::synth::{self, SynthConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FRAMES: usize = 12;
/// Engine variables given to one run.
type Vars = Vec<(&'static str, String)>;
const ENGINE_VARS: [&str; 4] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_COUNT",
    "JOB_COMPLETION_INDEX",
];

fn dataset(root: &Path) -> PathBuf {
    let data = root.join("data");
    for mut cfg in [
        SynthConfig::rotating(),
        SynthConfig::translating(),
        SynthConfig::scaling(),
    ] {
        cfg.frames = FRAMES;
        synth::generate(&cfg)
            .write_vot(&data.join(&cfg.name))
            .unwrap();
    }
    data
}

/// Runs `rotrack track DATA --out OUT ARGS` with only `vars` of the engine variables set.
fn track(data: &Path, out: &Path, args: &[&str], vars: &[(&str, String)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rotrack"));
    cmd.arg("track")
        .arg(data)
        .arg("--out")
        .arg(out)
        .args(["--threads", "1"])
        .args(args);
    for v in ENGINE_VARS {
        cmd.env_remove(v);
    }
    cmd.envs(vars.iter().map(|(k, v)| (k, v)));
    cmd.output().unwrap()
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The deterministic files of a results folder (regions, confidences, run info), by relative path.
fn result_files(root: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for seq in std::fs::read_dir(root).unwrap() {
        let seq = seq.unwrap().path();
        for f in std::fs::read_dir(&seq).unwrap() {
            let f = f.unwrap().path();
            let name = f.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with(".txt")
                || name.ends_with("_confidence.value")
                || name.ends_with("_run.json")
            {
                let rel = f.strip_prefix(root).unwrap().display().to_string();
                files.push((rel, std::fs::read(&f).unwrap()));
            }
        }
    }
    files.sort();
    files
}

#[test]
fn engine_shards_merge_to_the_unsharded_run() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let whole = tmp.path().join("whole");
    ok(track(&data, &whole, &[], &[]));
    let want = result_files(&whole);
    assert_eq!(want.len(), 9, "3 sequences x 3 files");

    let slurm = tmp.path().join("slurm");
    for id in 0..3 {
        let vars = [
            ("SLURM_ARRAY_TASK_ID", id.to_string()),
            ("SLURM_ARRAY_TASK_COUNT", "3".to_string()),
        ];
        let out = ok(track(&data, &slurm, &["--shard", "auto"], &vars));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(&format!("shard {}/3", id + 1)), "{err}");
    }
    assert!(result_files(&slurm) == want, "Slurm shards differ");

    let k8s = tmp.path().join("k8s");
    for index in 0..2 {
        let vars = [("JOB_COMPLETION_INDEX", index.to_string())];
        ok(track(&data, &k8s, &["--shard", "auto/2"], &vars));
    }
    assert!(result_files(&k8s) == want, "Indexed Job shards differ");
}

#[test]
fn surplus_task_has_nothing_to_do() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let out = tmp.path().join("out");
    let vars = [("JOB_COMPLETION_INDEX", "4".to_string())];
    let o = ok(track(&data, &out, &["--shard", "auto/5"], &vars));
    assert!(String::from_utf8_lossy(&o.stdout).contains("shard 5/5 selects none"));
    assert!(!out.exists());
}

#[test]
fn missing_or_bad_environment_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(tmp.path());
    let out = tmp.path().join("out");
    let cases: [(&str, Vars, &str); 3] = [
        ("auto", vec![], "neither SLURM_ARRAY_TASK_ID"),
        (
            "auto",
            vec![("JOB_COMPLETION_INDEX", "1".into())],
            "--shard auto/N",
        ),
        (
            "auto",
            vec![
                ("SLURM_ARRAY_TASK_ID", "one".into()),
                ("SLURM_ARRAY_TASK_COUNT", "2".into()),
            ],
            "SLURM_ARRAY_TASK_ID='one'",
        ),
    ];
    for (spec, vars, needle) in cases {
        let o = track(&data, &out, &["--shard", spec], &vars);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!out.exists());
}
