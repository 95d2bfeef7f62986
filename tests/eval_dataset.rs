//! Dataset readers on generated fixtures: VOT layout (default and `sequence`-file patterns, NaN
//! lines, polygons), OTB layout (tab, space and comma separators, not starting at frame 1),
//! datasets with and without `list.txt`.

use rotrack::eval::{Region, Sequence, dataset};
use std::path::Path;

fn png(path: &Path, w: u32, h: u32) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    image::RgbImage::new(w, h).save(path).unwrap();
}

fn vot_seq(dir: &Path, frames: usize, gt: &str) {
    for i in 1..=frames {
        png(
            &dir.join(format!("color/{i:08}.jpg")).with_extension("png"),
            32,
            24,
        );
    }
    std::fs::write(dir.join("groundtruth.txt"), gt).unwrap();
}

#[test]
fn vot_sequence_with_nan_and_polygons() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("seq_a");
    vot_seq(&dir, 3, "1,2,10,8\nnan,nan,nan,nan\n1,2,10,2,10,9,1,9\n\n");
    let s = Sequence::load(&dir).unwrap();
    assert_eq!(s.name, "seq_a");
    assert_eq!(s.len(), 3);
    assert_eq!(s.size, (32, 24));
    assert!(matches!(s.groundtruth[0], Region::Rect(_)));
    assert_eq!(s.groundtruth[1], Region::Special(0));
    assert!(matches!(&s.groundtruth[2], Region::Polygon(p) if p.len() == 4));
    assert!(s.frames[2].ends_with("color/00000003.png"));
}

#[test]
fn vot_sequence_file_pattern_and_size() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("custom");
    for i in 1..=2 {
        png(&dir.join(format!("frames/img{i:03}.png")), 16, 16);
    }
    std::fs::write(dir.join("groundtruth.txt"), "0,0,4,4\n1,1,4,4\n").unwrap();
    std::fs::write(
        dir.join("sequence"),
        "channels.color=frames/img%03d.png\nwidth=640\nheight=480\n",
    )
    .unwrap();
    let s = Sequence::load(&dir).unwrap();
    assert!(s.frames[1].ends_with("frames/img002.png"));
    assert_eq!(s.size, (640, 480), "the sequence file's size wins");
}

#[test]
fn vot_missing_frame_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("short");
    vot_seq(&dir, 2, "0,0,4,4\n0,0,4,4\n0,0,4,4\n");
    let e = Sequence::load(&dir).unwrap_err().to_string();
    assert!(e.contains("frame 3"), "{e}");
}

#[test]
fn bad_groundtruth_line_names_the_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bad");
    vot_seq(&dir, 2, "0,0,4,4\n0,0,4\n");
    let e = Sequence::load(&dir).unwrap_err().to_string();
    assert!(e.contains("groundtruth.txt:2"), "{e}");
}

#[test]
fn otb_layout_with_each_separator() {
    for (name, sep) in [("tabs", "\t"), ("spaces", " "), ("commas", ",")] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join(name);
        // Frames numbered from 5, as some OTB sequences start later.
        for i in 5..=8 {
            png(
                &dir.join(format!("img/{i:04}.jpg")).with_extension("png"),
                20,
                10,
            );
        }
        let gt: String = (0..4)
            .map(|k| ["3", "4", "5", &format!("{}", 6 + k)].join(sep) + "\n")
            .collect();
        std::fs::write(dir.join("groundtruth_rect.txt"), gt).unwrap();
        let s = Sequence::load(&dir).unwrap();
        assert_eq!(s.len(), 4, "{name}");
        assert!(s.frames[0].ends_with("img/0005.png"));
        assert_eq!(s.size, (20, 10));
        assert_eq!(
            s.groundtruth[3],
            Region::Rect(rotrack::geometry::Rect::new(3.0, 4.0, 5.0, 9.0)),
            "{name}"
        );
    }
}

#[test]
fn datasets_with_and_without_list() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    vot_seq(&root.join("b_seq"), 1, "0,0,4,4\n");
    vot_seq(&root.join("a_seq"), 1, "0,0,4,4\n");
    std::fs::create_dir_all(root.join("not_a_sequence")).unwrap();
    let names = |v: Vec<Sequence>| v.into_iter().map(|s| s.name).collect::<Vec<_>>();
    assert_eq!(names(dataset::load(root).unwrap()), ["a_seq", "b_seq"]);
    std::fs::write(root.join("list.txt"), "b_seq\n").unwrap();
    assert_eq!(names(dataset::load(root).unwrap()), ["b_seq"]);
    // A sequence path is a one-sequence dataset.
    assert_eq!(
        names(dataset::load(&root.join("a_seq")).unwrap()),
        ["a_seq"]
    );
    assert!(dataset::load(&root.join("not_a_sequence")).is_err());
}

/// Reads the real dev sequences (`ROTRACK_DATA`, else `../shared/data/sequences` beside the
/// crate): `cargo test --release --test eval_dataset -- --ignored`.
#[test]
#[ignore = "needs the VOT dev sequences (ROTRACK_DATA, default ../shared/data/sequences)"]
fn shared_sequences() {
    let dir = std::env::var_os("ROTRACK_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/sequences"));
    assert!(
        dir.is_dir(),
        "dev sequences not found at {} (set ROTRACK_DATA)",
        dir.display()
    );
    let seqs = dataset::load(&dir).unwrap();
    assert!(!seqs.is_empty());
    for s in &seqs {
        assert_eq!(s.frames.len(), s.groundtruth.len(), "{}", s.name);
    }
}
