//! `eval::evaluate` on results folders laid out as vot-toolkit 0.9.0 writes them: binary
//! `<seq>_001.bin` trajectories (made here by hand) with `_confidence.value` and `_time.value`
//! beside them score as the same trajectories in text; a damaged file is a clear error.

use rotrack::eval::{self, Region, Sequence, dataset};
use rotrack::geometry::Point;
use rotrack::synth::{self, SynthConfig};
use std::path::Path;

/// The toolkit's binary form of a trajectory (version 1, count, then kind-tagged regions).
fn binary(regions: &[Region]) -> Vec<u8> {
    let mut b = 1i16.to_le_bytes().to_vec();
    b.extend((regions.len() as u32).to_le_bytes());
    for r in regions {
        match r {
            Region::Special(c) => {
                b.push(0);
                b.extend((*c as u32).to_le_bytes());
            }
            Region::Rect(q) => {
                b.push(1);
                for v in [q.x, q.y, q.w, q.h] {
                    b.extend((v as f32).to_le_bytes());
                }
            }
            Region::Polygon(p) => {
                b.push(2);
                b.extend((p.len() as u16).to_le_bytes());
                for q in p {
                    b.extend((q.x as f32).to_le_bytes());
                    b.extend((q.y as f32).to_le_bytes());
                }
            }
            Region::Mask(_) => unreachable!("no masks in the synthetic ground truth"),
        }
    }
    b
}

/// The ground truth moved by (3, -2) px, with `1` on the first frame: a trajectory that scores
/// below 1.
fn trajectory(seq: &Sequence) -> Vec<Region> {
    let shift = |p: &Point| Point::new(p.x + 3.0, p.y - 2.0);
    seq.groundtruth
        .iter()
        .enumerate()
        .map(|(i, g)| match g {
            _ if i == 0 => Region::Special(Region::INITIALIZATION),
            Region::Polygon(p) => Region::Polygon(p.iter().map(shift).collect()),
            Region::Rect(r) => {
                let mut r = *r;
                r.x += 3.0;
                r.y -= 2.0;
                Region::Rect(r)
            }
            other => other.clone(),
        })
        .collect()
}

fn data(root: &Path) -> Vec<Sequence> {
    let dir = root.join("sequences");
    for mut cfg in [SynthConfig::rotating(), SynthConfig::translating()] {
        cfg.frames = 12;
        synth::generate(&cfg)
            .write_vot(&dir.join(&cfg.name))
            .unwrap();
    }
    dataset::load(&dir).unwrap()
}

fn write(root: &Path, seq: &str, suffix: &str, bytes: &[u8]) {
    let dir = root.join(seq);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(format!("{seq}_001{suffix}")), bytes).unwrap();
}

#[test]
fn binary_trajectories_score_as_their_text() {
    let tmp = tempfile::tempdir().unwrap();
    let seqs = data(tmp.path());
    let (bin, txt) = (tmp.path().join("bin"), tmp.path().join("txt"));
    for seq in &seqs {
        let traj = trajectory(seq);
        write(&bin, &seq.name, ".bin", &binary(&traj));
        let times: String = (0..traj.len()).map(|_| "0.010000\n").collect();
        write(&bin, &seq.name, "_time.value", times.as_bytes());
        write(&bin, &seq.name, "_confidence.value", b"\n0.9\n");
        let text: String = traj.iter().map(|r| r.to_text() + "\n").collect();
        write(&txt, &seq.name, ".txt", text.as_bytes());
    }
    let range = eval::EAO_RANGE_VOT2016;
    let b = eval::evaluate(&bin, "bin", &seqs, range).unwrap();
    let t = eval::evaluate(&txt, "txt", &seqs, range).unwrap();
    assert!(b.missing.is_empty() && t.missing.is_empty());
    let (bo, to) = (b.set.one_pass.unwrap(), t.set.one_pass.unwrap());
    assert_eq!(bo.frames, 22);
    assert!(bo.mean_iou > 0.3 && bo.mean_iou < 0.99, "{}", bo.mean_iou);
    assert!(
        (bo.mean_iou - to.mean_iou).abs() < 1e-5,
        "{} vs {}",
        bo.mean_iou,
        to.mean_iou
    );
    // The toolkit's _time.value is read: 100 frames a second.
    let fps = b.set.fps_total.unwrap();
    assert!((fps - 100.0).abs() < 1e-6, "{fps}");
}

#[test]
fn text_wins_over_binary_and_damage_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    let seqs = data(tmp.path());
    let root = tmp.path().join("res");
    let seq = &seqs[0];
    let bytes = binary(&trajectory(seq));
    write(&root, &seq.name, ".bin", &bytes[..bytes.len() - 5]);
    let err = eval::evaluate(&root, "r", &seqs[..1], eval::EAO_RANGE_VOT2016).unwrap_err();
    let text = err.to_string();
    assert!(text.contains(&format!("{0}_001.bin", seq.name)), "{text}");
    assert!(text.contains("truncated"), "{text}");
    // A text trajectory beside it is read instead, as the toolkit does.
    let txt: String = seq.groundtruth.iter().map(|r| r.to_text() + "\n").collect();
    write(&root, &seq.name, ".txt", txt.as_bytes());
    let e = eval::evaluate(&root, "r", &seqs[..1], eval::EAO_RANGE_VOT2016).unwrap();
    assert!(e.set.one_pass.unwrap().mean_iou > 0.999);
}
