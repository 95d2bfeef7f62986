//! `rotrack synth --from SEQ --roll SPEC`: a rolled synthetic sequence has diagonal-square
//! frames, ground truth turned about the frame centre and pixels taken from the turned source;
//! bad input fails cleanly and leaves nothing behind.

use rotrack::eval::dataset::{Sequence, read_groundtruth};
use rotrack::eval::region::Region;
use rotrack::geometry::Point;
use rotrack::imaging::Planar;
use rotrack::imaging::decode::load;
use std::path::Path;
use std::process::{Command, Output};

fn rotrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotrack"))
        .args(args)
        .output()
        .expect("run rotrack")
}

/// Writes a clean 160×120 rotating synthetic sequence of `frames` PNG frames to `dir`.
fn synth_source(dir: &Path, frames: usize) {
    let out = rotrack(&[
        "synth",
        dir.to_str().unwrap(),
        "--kind",
        "rotating",
        "--frames",
        &frames.to_string(),
        "--width",
        "160",
        "--height",
        "120",
        "--noise",
        "0",
        "--format",
        "png",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `p` turned by `deg` about the centre of a `w × h` frame, placed in the `side²` square.
fn turned(p: Point, deg: f64, (w, h): (f64, f64), side: f64) -> Point {
    let (s, c) = deg.to_radians().sin_cos();
    let (dx, dy) = (p.x - (w - 1.0) / 2.0, p.y - (h - 1.0) / 2.0);
    let o = (side - 1.0) / 2.0;
    Point::new(o + c * dx - s * dy, o + s * dx + c * dy)
}

/// Bilinear value of channel `k` of `img` at `(x, y)` (inside the frame).
fn bilinear(img: &Planar, k: usize, x: f64, y: f64) -> f64 {
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (ax, ay) = (x - x0 as f64, y - y0 as f64);
    let v = |i: usize, j: usize| img[[k, i, j]] as f64;
    let top = v(y0, x0) * (1.0 - ax) + v(y0, x0 + 1) * ax;
    let bot = v(y0 + 1, x0) * (1.0 - ax) + v(y0 + 1, x0 + 1) * ax;
    top * (1.0 - ay) + bot * ay
}

fn polygon(r: &Region) -> Vec<Point> {
    match r {
        Region::Polygon(p) => p.clone(),
        other => panic!("not a polygon: {other:?}"),
    }
}

/// Entries of `dir` whose name starts with `prefix` (the output or its temporary folder).
fn leftovers(dir: &Path, prefix: &str) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix))
        .collect()
}

#[test]
fn steady_roll_turns_frames_and_ground_truth_about_the_centre() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("src"), dir.path().join("rolled"));
    synth_source(&src, 12);
    let res = rotrack(&[
        "synth",
        out.to_str().unwrap(),
        "--from",
        src.to_str().unwrap(),
        "--roll",
        "steady:1",
        "--format",
        "png",
    ]);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    // 160×120 has a 200-pixel diagonal.
    let seq = Sequence::load(&out).unwrap();
    assert_eq!((seq.len(), seq.size), (12, (200, 200)));
    let orig = read_groundtruth(&src.join("groundtruth.txt")).unwrap();
    for (t, region) in orig.iter().enumerate() {
        let want: Vec<Point> = polygon(region)
            .into_iter()
            .map(|p| turned(p, t as f64, (160.0, 120.0), 200.0))
            .collect();
        let got = polygon(&seq.groundtruth[t]);
        assert_eq!(got.len(), 4);
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g.x - w.x).abs() < 1e-6 && (g.y - w.y).abs() < 1e-6,
                "frame {t}: {g:?} vs {w:?}"
            );
        }
    }
    for t in [0usize, 5, 11] {
        let a = load(&src.join(format!("color/{:08}.png", t + 1))).unwrap();
        let b = load(&seq.frames[t]).unwrap();
        assert_eq!(b.dim(), (3, 200, 200));
        let (s, c) = (t as f64).to_radians().sin_cos();
        let mut checked = 0;
        for i in (0..200).step_by(7) {
            for j in (0..200).step_by(7) {
                // Pre-image of output pixel (j, i) under the turn.
                let (dx, dy) = (j as f64 - 99.5, i as f64 - 99.5);
                let (x, y) = (79.5 + c * dx + s * dy, 59.5 - s * dx + c * dy);
                if !(0.0..159.0).contains(&x) || !(0.0..119.0).contains(&y) {
                    continue;
                }
                for k in 0..3 {
                    let want = bilinear(&a, k, x, y);
                    let got = b[[k, i, j]] as f64;
                    assert!(
                        (got - want).abs() <= 1.0,
                        "t={t} ({i},{j},{k}): {got} vs {want}"
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 300, "{checked}");
        // The padding is the source's mean colour.
        for k in 0..3 {
            let mean = a.index_axis(ndarray::Axis(0), k).mean().unwrap() as f64;
            assert!((b[[k, 0, 0]] as f64 - mean).abs() <= 0.51, "padding {k}");
        }
    }
    let note = std::fs::read_to_string(out.join("SOURCE.txt")).unwrap();
    assert!(
        note.starts_with("camera roll steady:1 of src; original SOURCE.txt follows"),
        "{note}"
    );
    assert!(leftovers(dir.path(), "rolled").len() == 1);
}

#[test]
fn swing_roll_of_a_dataset_writes_a_list_and_keeps_the_first_frames() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    synth_source(&ds.join("one"), 6);
    std::fs::write(ds.join("list.txt"), "one\n").unwrap();
    let out = dir.path().join("ds-swing");
    let res = rotrack(&[
        "synth",
        out.to_str().unwrap(),
        "--dataset",
        "--from",
        ds.to_str().unwrap(),
        "--roll",
        "swing:30:8",
        "--roll-start",
        "10",
        "--frames",
        "4",
    ]);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(out.join("list.txt")).unwrap(),
        "one_roll\n"
    );
    let seq = Sequence::load(&out.join("one_roll")).unwrap();
    assert_eq!(seq.len(), 4);
    assert!(seq.frames[0].extension().is_some_and(|e| e == "jpg"));
    // Frame 2: 10° + 30°·sin(2π·2/8) = 40°.
    let orig = read_groundtruth(&ds.join("one/groundtruth.txt")).unwrap();
    let want = turned(polygon(&orig[2])[0], 40.0, (160.0, 120.0), 200.0);
    let got = polygon(&seq.groundtruth[2])[0];
    assert!((got.x - want.x).abs() < 1e-6 && (got.y - want.y).abs() < 1e-6);
    let note = std::fs::read_to_string(out.join("one_roll/SOURCE.txt")).unwrap();
    assert!(
        note.starts_with("camera roll swing:30:8 from 10° of one;"),
        "{note}"
    );
}

#[test]
fn bad_spec_missing_sequence_or_broken_frame_fail_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    synth_source(&src, 4);
    let out = dir.path().join("out");
    let roll = |from: &Path, spec: &str| {
        rotrack(&[
            "synth",
            out.to_str().unwrap(),
            "--from",
            from.to_str().unwrap(),
            "--roll",
            spec,
        ])
    };
    let cases = [
        (roll(&src, "spin:3"), "steady:DEG_PER_FRAME"),
        (roll(&src, "swing:10:0"), "period must be positive"),
        (roll(&dir.path().join("nope"), "steady:1"), "nope"),
    ];
    for (res, msg) in &cases {
        let err = String::from_utf8_lossy(&res.stderr);
        assert!(!res.status.success() && err.contains(msg), "{err}");
        assert!(leftovers(dir.path(), "out").is_empty());
    }
    std::fs::write(src.join("color/00000003.png"), b"not a png").unwrap();
    let res = roll(&src, "steady:1");
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && err.contains("00000003"), "{err}");
    assert!(leftovers(dir.path(), "out").is_empty());
    // An existing output folder is refused, not overwritten.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(src.join("color/00000003.png"), b"").unwrap();
    let res = roll(&src, "steady:1");
    assert!(!res.status.success());
    assert!(String::from_utf8_lossy(&res.stderr).contains("already exists"));
}
