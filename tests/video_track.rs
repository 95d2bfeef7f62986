//! Video files end to end: a lossless clip made with ffmpeg from a synth sequence decodes to the
//! PNG frames' exact pixels, `rotrack track clip.mp4 --init ...` writes the result file that
//! tracking the PNG folder writes, `--init-frame` starts later, and bad input fails cleanly.
//! The ffmpeg tests are `#[ignore]`d for hosts without FFmpeg; `.ci/run` installs it and runs
//! them (`cargo test --release --test video_track -- --ignored`).

use rotrack::eval::Region;
use rotrack::imaging::decode;
use rotrack::imaging::video::{self, VideoReader};
use rotrack::synth::{self, FrameFormat, SynthConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FRAMES: usize = 24;
const NEEDS: &str = "needs ffmpeg and ffprobe on PATH (Debian: apt-get install ffmpeg)";

/// A PNG synth sequence and a lossless MP4 of its frames at 25 fps (H.264 in RGB at QP 0, the
/// index at the front so that a cut file still announces every frame).
fn clip(root: &Path) -> (PathBuf, PathBuf) {
    let mut cfg = SynthConfig::rotating();
    cfg.frames = FRAMES;
    cfg.format = FrameFormat::Png;
    let seq = root.join("rotating");
    synth::generate(&cfg).write_vot(&seq).unwrap();
    let clip = root.join("clip.mp4");
    let made = Command::new("ffmpeg")
        .args(["-v", "error", "-framerate", "25", "-i"])
        .arg(seq.join("color/%08d.png"))
        .args(["-c:v", "libx264rgb", "-qp", "0", "-movflags", "+faststart"])
        .arg(&clip)
        .status()
        .expect(NEEDS);
    assert!(made.success(), "ffmpeg could not encode the clip");
    (seq, clip)
}

fn rotrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "rotrack failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

fn groundtruth(seq: &Path) -> Vec<String> {
    std::fs::read_to_string(seq.join("groundtruth.txt"))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

fn result_lines(out: &Path, name: &str) -> Vec<String> {
    std::fs::read_to_string(out.join(name).join(format!("{name}_001.txt")))
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
#[ignore = "needs ffmpeg and ffprobe on PATH (Debian: apt-get install ffmpeg)"]
fn clip_frames_and_rate_are_the_png_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let (seq, clip) = clip(tmp.path());
    let mut reader = VideoReader::open(&clip).unwrap();
    let info = reader.info().clone();
    assert_eq!((info.width, info.height, info.frames), (320, 240, FRAMES));
    assert_eq!(info.fps, Some(25.0));
    for i in 0..FRAMES {
        let png = decode::load(&seq.join(format!("color/{:08}.png", i + 1))).unwrap();
        assert!(reader.frame(i).unwrap() == png, "frame {i} differs");
    }
    assert!(
        reader.next_rgb().unwrap().is_none(),
        "no frame past the end"
    );
    assert!(matches!(
        reader.frame(3),
        Err(video::VideoError::Backwards { .. })
    ));
}

#[test]
#[ignore = "needs ffmpeg and ffprobe on PATH (Debian: apt-get install ffmpeg)"]
fn tracking_the_clip_equals_tracking_the_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let (seq, clip) = clip(tmp.path());
    let init = &groundtruth(&seq)[0];
    for preset in ["default", "cfnet-dsr"] {
        let (from_video, from_folder) = (tmp.path().join("v"), tmp.path().join("f"));
        let said = ok(rotrack(&[
            "track",
            &s(&clip),
            "--init",
            init,
            "--preset",
            preset,
            "--out",
            &s(&from_video),
        ]));
        assert!(
            said.contains("25.000 fps") && said.contains("fps end to end"),
            "{said}"
        );
        ok(rotrack(&[
            "track",
            &s(&seq),
            "--preset",
            preset,
            "--out",
            &s(&from_folder),
        ]));
        let v = result_lines(&from_video, "clip");
        assert_eq!(v.len(), FRAMES);
        assert_eq!(v, result_lines(&from_folder, "rotating"), "{preset}");
        std::fs::remove_dir_all(&from_video).unwrap();
        std::fs::remove_dir_all(&from_folder).unwrap();
    }
}

#[test]
#[ignore = "needs ffmpeg and ffprobe on PATH (Debian: apt-get install ffmpeg)"]
fn init_frame_starts_later_in_the_clip() {
    let tmp = tempfile::tempdir().unwrap();
    let (seq, clip) = clip(tmp.path());
    let start = 5;
    let gt = groundtruth(&seq);
    let out = tmp.path().join("late");
    ok(rotrack(&[
        "track",
        &s(&clip),
        "--init",
        &gt[start],
        "--init-frame",
        "5",
        "--out",
        &s(&out),
    ]));
    let lines = result_lines(&out, "clip");
    assert_eq!(lines.len(), FRAMES);
    assert!(lines[..start].iter().all(|l| l == "0"), "{lines:?}");
    assert_eq!(lines[start], "1");
    // The same frames through the library: initialise on frame 5, update on the rest.
    let p = rotrack::tracking::Params::preset("default").unwrap();
    let mut tracker = rotrack::tracking::build(&p).unwrap();
    let frame = |i: usize| decode::load(&seq.join(format!("color/{:08}.png", i + 1))).unwrap();
    let target = Region::parse(&gt[start]).unwrap().to_rotated().unwrap();
    tracker.initialize(&frame(start), target).unwrap();
    for (i, line) in lines.iter().enumerate().skip(start + 1) {
        let est = tracker.update(&frame(i)).unwrap();
        let want = rotrack::eval::region::from_estimate(&est.region).to_text();
        assert_eq!(line, &want, "frame {i}");
    }
}

#[test]
#[ignore = "needs ffmpeg and ffprobe on PATH (Debian: apt-get install ffmpeg)"]
fn truncated_clips_and_bad_starts_fail_without_results() {
    let tmp = tempfile::tempdir().unwrap();
    let (seq, clip) = clip(tmp.path());
    let init = &groundtruth(&seq)[0];
    let bytes = std::fs::read(&clip).unwrap();
    let cut = tmp.path().join("cut.mp4");
    let not_video = tmp.path().join("notes.mp4");
    std::fs::write(&not_video, b"not a video").unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = tmp.path().join("out");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec![s(&cut), "--init".into(), init.clone()], "ended after"),
        (
            vec![s(&not_video), "--init".into(), init.clone()],
            "cannot read video",
        ),
        (vec![s(&clip)], "needs --init"),
        (
            vec![s(&clip), "--init".into(), "1,2,3".into()],
            "--init '1,2,3'",
        ),
        (
            vec![
                s(&clip),
                "--init".into(),
                init.clone(),
                "--init-frame".into(),
                "24".into(),
            ],
            "past the last frame",
        ),
    ];
    for (args, want) in cases {
        let mut all = vec!["track".to_string()];
        all.extend(args);
        all.extend(["--out".to_string(), s(&out)]);
        let r = rotrack(&all.iter().map(String::as_str).collect::<Vec<_>>());
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{all:?} succeeded");
        assert!(
            err.contains(want) && !err.contains("panicked"),
            "{all:?}: {err}"
        );
    }
    assert!(!out.exists(), "a failed run left results");
}

#[test]
fn missing_ffmpeg_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let not_video = tmp.path().join("notes.mp4");
    std::fs::write(&not_video, b"not a video").unwrap();
    let r = Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(["track", &s(&not_video), "--init", "1,1,5,5", "--out"])
        .arg(tmp.path().join("out"))
        .env("PATH", "")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(
        err.contains("ffprobe not found") && err.contains("apt-get install ffmpeg"),
        "{err}"
    );
    assert!(!tmp.path().join("out").exists());
}

#[test]
#[ignore = "needs ffmpeg and ffprobe on PATH (Debian: apt-get install ffmpeg)"]
fn demo_draws_a_clip_into_an_mp4_and_a_gif() {
    let tmp = tempfile::tempdir().unwrap();
    let (seq, clip) = clip(tmp.path());
    let init = &groundtruth(&seq)[0];
    let out = tmp.path().join("demo");
    for picture in ["mp4", "gif"] {
        let said = ok(rotrack(&[
            "demo",
            &s(&clip),
            "--init",
            init,
            "--picture",
            picture,
            "--out",
            &s(&out),
        ]));
        assert!(said.contains(&format!("demo.{picture}")), "{said}");
    }
    let drawn = video::probe(&out.join("demo.mp4")).unwrap();
    assert_eq!(
        (drawn.frames, drawn.width, drawn.height),
        (FRAMES, 320, 240)
    );
    assert_eq!(drawn.fps, Some(25.0));
    assert!(image::image_dimensions(out.join("demo.gif")).is_ok());
    assert!(!out.join("demo.mp4.part").exists());
    assert_eq!(result_lines(&out.join("results"), "clip").len(), FRAMES);
}
