//! The learned backbone's per-pass costs: search crop, backbone (255), head, and the same passes
//! on two parallel lanes (needs the NanoTrack v2 files under `ROTRACK_MODELS`, else it prints
//! SKIPPED and measures nothing).

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use ndarray::Array3;
use rotrack::backbone::network::{BACKBONE_FILE, Networks};
use rotrack::tracking::learned::ChannelOrder;
use rotrack::tracking::learned::resolve_model_dir;
use rotrack::tracking::learned::{CropSpec, crop_into};

fn pattern(side: usize) -> Array3<f32> {
    Array3::from_shape_fn((3, side, side), |(c, i, j)| {
        ((i * 7 + j * 13 + c * 50 + (i * j) % 31) % 256) as f32
    })
}

fn models() -> Option<PathBuf> {
    let root = std::env::var_os("ROTRACK_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/models"));
    let dir = resolve_model_dir(Some(&root)).ok()?;
    dir.join(BACKBONE_FILE).is_file().then_some(dir)
}

fn backbone(c: &mut Criterion) {
    let Some(dir) = models() else {
        eprintln!("SKIPPED: NanoTrack v2 models not found (set ROTRACK_MODELS)");
        return;
    };
    // As `rotrack serve` does: this thread is rayon's worker 0, so the splits' joins are hot.
    rayon::ThreadPoolBuilder::new()
        .use_current_thread()
        .build_global()
        .unwrap();
    let mut nets = Networks::load(&dir).unwrap();
    nets.set_lanes(2);
    let frame = pattern(480);
    let mut crop = Array3::zeros((3, 255, 255));
    let spec = CropSpec {
        cx: 240.0,
        cy: 200.0,
        side: 300.0,
        angle: 0.2,
    };
    c.bench_function("crop 255 rotated", |b| {
        b.iter(|| {
            crop_into(
                frame.view(),
                &spec,
                [100.0; 3],
                ChannelOrder::Bgr,
                &mut crop,
            )
        })
    });
    let z = nets.template_features(pattern(127).view()).unwrap();
    let xs = pattern(255);
    let x = nets.search_features(xs.view()).unwrap();
    let zs = pattern(127);
    c.bench_function("backbone 127 (template)", |b| {
        b.iter(|| nets.template_features(black_box(zs.view())).unwrap())
    });
    c.bench_function("backbone 255", |b| {
        b.iter(|| nets.search_features(black_box(xs.view())).unwrap())
    });
    let (mut fa, mut fb) = (x.clone(), x.clone());
    c.bench_function("backbone 255 x2 parallel lanes", |b| {
        b.iter(|| {
            let (l0, l1) = nets.lanes_mut().split_at_mut(1);
            rayon::join(
                || l0[0].search_features(xs.view(), &mut fa).unwrap(),
                || l1[0].search_features(xs.view(), &mut fb).unwrap(),
            )
        })
    });
    nets.set_split(true);
    c.bench_function("backbone 255 split over 2 threads", |b| {
        b.iter(|| nets.search_features(black_box(xs.view())).unwrap())
    });
    nets.set_split(false);
    c.bench_function("head", |b| {
        b.iter(|| nets.head(black_box(z.view()), x.view()).unwrap())
    });
    c.bench_function("head x5", |b| {
        b.iter(|| {
            (0..5)
                .map(|_| nets.head(z.view(), x.view()).unwrap())
                .count()
        })
    });
    c.bench_function("head x5 on 2 parallel lanes", |b| {
        b.iter(|| {
            let (l0, l1) = nets.lanes_mut().split_at_mut(1);
            rayon::join(
                || {
                    (0..3)
                        .map(|_| l0[0].head(z.view(), x.view()).unwrap())
                        .count()
                },
                || {
                    (0..2)
                        .map(|_| l1[0].head(z.view(), x.view()).unwrap())
                        .count()
                },
            )
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).without_plots();
    targets = backbone
}
criterion_main!(benches);
