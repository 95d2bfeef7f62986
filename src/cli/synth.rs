//! `rotrack synth`: writes deterministic synthetic sequences in VOT layout (one sequence, or a
//! dataset folder with `list.txt`), or with `--from … --roll …` a camera-rolled real sequence.

use crate::synth::roll::RollSpec;
use crate::synth::{FrameFormat, RollJob, SynthConfig, generate, roll_dataset, roll_sequence};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Arguments of `rotrack synth`.
#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Output folder: the sequence folder, or with `--dataset` the dataset root.
    pub out_dir: PathBuf,
    /// Kind of motion (default `rotating`; with `--dataset` and no `--kind`, every kind).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(SynthConfig::KINDS))]
    pub kind: Option<String>,
    /// Number of frames (the motion is stretched to keep its shape); with `--from`, keep only the
    /// first N frames.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Random seed of textures, clutter and noise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Frame file format.
    #[arg(long, value_parser = ["jpg", "png"])]
    pub format: Option<String>,
    /// Frame width in pixels (spatial settings are scaled with the frame size).
    #[arg(long)]
    pub width: Option<usize>,
    /// Frame height in pixels.
    #[arg(long)]
    pub height: Option<usize>,
    /// Render grey (1-channel) frames.
    #[arg(long)]
    pub grey: bool,
    /// Additive Gaussian noise sigma (grey levels).
    #[arg(long)]
    pub noise: Option<f64>,
    /// Gaussian blur sigma (pixels).
    #[arg(long)]
    pub blur: Option<f64>,
    /// Write a dataset: `<out_dir>/<kind>/…` per sequence and `<out_dir>/list.txt` (with `--from`:
    /// `<out_dir>/<seq>_roll/…` for every sequence of the dataset `--from`).
    #[arg(long)]
    pub dataset: bool,
    /// Roll this real VOT sequence (or dataset, with `--dataset`) instead of rendering one; the
    /// output folder must not exist and is written all or nothing.
    #[arg(long, requires = "roll", conflicts_with_all = ["kind", "seed", "width", "height", "grey", "noise", "blur"])]
    pub from: Option<PathBuf>,
    /// Camera roll about the frame centre: `steady:DEG_PER_FRAME` (θ(t) = DEG·t) or
    /// `swing:AMPLITUDE_DEG:PERIOD_FRAMES` (θ(t) = A·sin(2πt/P)); t counts from 0, positive
    /// angles turn +x towards +y.
    #[arg(long, requires = "from", value_parser = parse_roll, allow_hyphen_values = true)]
    pub roll: Option<RollSpec>,
    /// Roll angle added at every frame (the angle of frame 0), degrees.
    #[arg(long, requires = "roll", allow_hyphen_values = true)]
    pub roll_start: Option<f64>,
}

fn parse_roll(s: &str) -> Result<RollSpec, String> {
    s.parse()
}

/// Runs `rotrack synth`.
pub fn run(args: SynthArgs) -> anyhow::Result<i32> {
    if let (Some(src), Some(spec)) = (&args.from, args.roll) {
        return run_roll(&args, src, spec);
    }
    let kinds: Vec<String> = match (&args.kind, args.dataset) {
        (Some(k), _) => vec![k.clone()],
        (None, true) => SynthConfig::KINDS.iter().map(|k| k.to_string()).collect(),
        (None, false) => vec!["rotating".to_string()],
    };
    let mut written = Vec::new();
    for kind in &kinds {
        let mut cfg =
            SynthConfig::by_name(kind).with_context(|| format!("unknown synthetic kind {kind}"))?;
        if args.width.is_some() || args.height.is_some() {
            let (w, h) = (
                args.width.unwrap_or(cfg.width),
                args.height.unwrap_or(cfg.height),
            );
            cfg = cfg.resized(w, h);
        }
        if let Some(n) = args.frames {
            cfg = cfg.stretched(n);
        }
        if let Some(s) = args.seed {
            cfg.seed = s;
        }
        if let Some(f) = &args.format {
            cfg.format = if f == "png" {
                FrameFormat::Png
            } else {
                FrameFormat::Jpg
            };
        }
        if let Some(n) = args.noise {
            cfg.noise_sigma = n;
        }
        if let Some(b) = args.blur {
            cfg.blur_sigma = b;
        }
        cfg.grey = args.grey;
        cfg.validate()?;
        let dir = if args.dataset {
            args.out_dir.join(kind)
        } else {
            args.out_dir.clone()
        };
        let seq = generate(&cfg);
        seq.write_vot(&dir)
            .with_context(|| format!("writing {}", dir.display()))?;
        eprintln!(
            "wrote {} ({} frames, {}×{})",
            dir.display(),
            seq.len(),
            cfg.width,
            cfg.height
        );
        written.push(kind.clone());
    }
    if args.dataset {
        let list = args.out_dir.join("list.txt");
        let mut names: Vec<String> = match std::fs::read_to_string(&list) {
            Ok(s) => s
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect(),
            Err(_) => Vec::new(),
        };
        for k in written {
            if !names.contains(&k) {
                names.push(k);
            }
        }
        let mut text = names.join("\n");
        text.push('\n');
        std::fs::write(&list, text).with_context(|| format!("writing {}", list.display()))?;
    }
    Ok(0)
}

/// `rotrack synth OUT --from SEQ --roll SPEC`: the rolled copy of a sequence or a dataset.
fn run_roll(args: &SynthArgs, src: &Path, spec: RollSpec) -> anyhow::Result<i32> {
    let job = RollJob {
        spec,
        start_deg: args.roll_start.unwrap_or(0.0),
        format: match args.format.as_deref() {
            Some("png") => FrameFormat::Png,
            _ => FrameFormat::Jpg,
        },
        jpeg_quality: 90,
        frames: args.frames,
    };
    anyhow::ensure!(
        job.start_deg.is_finite(),
        "--roll-start {} is not finite",
        job.start_deg
    );
    let out = &args.out_dir;
    let what = format!("rolling {} into {}", src.display(), out.display());
    if args.dataset {
        let names = roll_dataset(src, out, &job).context(what)?;
        eprintln!("wrote {} ({} sequences)", out.display(), names.len());
    } else {
        let n = roll_sequence(src, out, &job).context(what)?;
        eprintln!("wrote {} ({n} frames)", out.display());
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(out_dir: PathBuf) -> SynthArgs {
        SynthArgs {
            out_dir,
            kind: None,
            frames: Some(3),
            seed: None,
            format: Some("png".into()),
            width: Some(160),
            height: Some(120),
            grey: false,
            noise: None,
            blur: None,
            dataset: false,
            from: None,
            roll: None,
            roll_start: None,
        }
    }

    #[test]
    fn writes_one_sequence_or_a_dataset_with_list() {
        let dir = tempfile::tempdir().unwrap();
        let one = dir.path().join("one");
        assert_eq!(run(args(one.clone())).unwrap(), 0);
        let meta = std::fs::read_to_string(one.join("sequence")).unwrap();
        assert!(
            meta.contains("name=rotating")
                && meta.contains("width=160")
                && meta.contains("length=3")
        );
        assert!(one.join("color/00000003.png").exists());
        let ds = dir.path().join("ds");
        let a = SynthArgs {
            dataset: true,
            grey: true,
            ..args(ds.clone())
        };
        assert_eq!(run(a).unwrap(), 0);
        let list = std::fs::read_to_string(ds.join("list.txt")).unwrap();
        assert_eq!(
            list.lines().collect::<Vec<_>>(),
            SynthConfig::KINDS.to_vec()
        );
        let img = crate::imaging::decode::load(&ds.join("occluded/color/00000001.png")).unwrap();
        assert_eq!(img.dim(), (1, 120, 160));
        // Invalid settings are reported, not panicked on.
        assert!(
            run(SynthArgs {
                width: Some(2),
                ..args(dir.path().join("bad"))
            })
            .is_err()
        );
    }
}
