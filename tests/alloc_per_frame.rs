//! Heap allocations per `Tracker::update()` for every preset, counted by a wrapping global allocator
//! on a synthetic rotating sequence after a few warm-up frames (the per-frame hot path is bounded),
//! and the same trajectories when the trackers run concurrently on rayon threads. The learned
//! presets' test needs the NanoTrack v2 network files and is ignored without them.

mod backbone_common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use rotrack::geometry::RotatedRect;
use rotrack::imaging::Planar;
use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::params::{LEARNED_PRESETS, PRESETS};
use rotrack::tracking::{self, Params};

/// `System`, counting every allocation and reallocation.
struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Updates before counting (buffers that grow lazily reach their size).
const WARM_UP: usize = 3;
/// Updates counted.
const COUNTED: usize = 12;

/// Allocations allowed per counted update, every preset: the trackers own all their buffers.
const BOUND: usize = 0;

/// Held by each test while it counts: the counter is global to the process.
static COUNTING: Mutex<()> = Mutex::new(());

/// Runs `preset` from frame 0 through the warm-up, then the counted updates; returns the
/// allocations made during the counted updates (meaningful only when nothing else runs) and an
/// FNV-1a digest of the bits of every counted estimate (a fingerprint of the trajectory).
fn run(params: &Params, frames: &[Planar], start: RotatedRect) -> (usize, u64) {
    let mut tracker = tracking::build(params).unwrap();
    tracker.initialize(&frames[0], start).unwrap();
    for f in &frames[1..=WARM_UP] {
        tracker.update(f).unwrap();
    }
    let mut estimates = [None; COUNTED];
    let before = ALLOCS.load(Ordering::Relaxed);
    for (f, slot) in frames[1 + WARM_UP..].iter().zip(&mut estimates) {
        *slot = Some(tracker.update(f).unwrap());
    }
    let count = ALLOCS.load(Ordering::Relaxed) - before;
    let mut digest = 0xcbf2_9ce4_8422_2325u64;
    for e in estimates.iter().flatten() {
        let r = e.region;
        for v in [
            r.cx,
            r.cy,
            r.w,
            r.h,
            r.angle,
            e.confidence,
            f64::from(u8::from(e.lost)),
        ] {
            digest = (digest ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
        }
    }
    (count, digest)
}

/// Counts every preset's allocations on a rayon worker (as in the TraX server), then runs them
/// again, all at once on rayon's pool: each trajectory must be bit-identical to its
/// single-threaded run.
fn check(presets: &[(&str, Params)]) {
    let _counting = COUNTING.lock().unwrap_or_else(|e| e.into_inner());
    let seq = generate(&SynthConfig::rotating());
    let frames: Vec<Planar> = (0..1 + WARM_UP + COUNTED).map(|t| seq.frame(t)).collect();
    let start = seq.truth(0);
    let mut failures = Vec::new();
    let mut digests = Vec::new();
    // A parallel call made from outside a pool queues a job in rayon's global injector, which
    // allocates a block every 63 jobs.
    let worker = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for (preset, params) in presets {
        let (count, digest) = worker.install(|| run(params, &frames, start));
        let per_frame = count.div_ceil(COUNTED);
        println!(
            "{preset:>10}: {count} allocations in {COUNTED} updates ({per_frame}/frame), estimates {digest:016x}"
        );
        if count > BOUND * COUNTED {
            failures.push(format!(
                "{preset}: {count} allocations in {COUNTED} updates, bound {BOUND}/frame"
            ));
        }
        digests.push(digest);
    }
    assert!(failures.is_empty(), "{failures:#?}");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    let parallel: Vec<u64> = pool.install(|| {
        presets
            .par_iter()
            .map(|(_, p)| run(p, &frames, start).1)
            .collect()
    });
    assert_eq!(
        parallel, digests,
        "trajectories differ when the presets run in parallel"
    );
}

#[test]
fn hand_crafted_presets_allocate_nothing_per_frame_and_threads_do_not_change_results() {
    let presets: Vec<(&str, Params)> = PRESETS
        .iter()
        .map(|&name| (name, Params::preset(name).unwrap()))
        .collect();
    check(&presets);
}

#[test]
#[ignore = "needs the NanoTrack v2 network files (ROTRACK_MODELS)"]
fn learned_presets_allocate_nothing_per_frame_and_threads_do_not_change_results() {
    let dir = backbone_common::model_dir();
    let mut presets: Vec<(&str, Params)> = LEARNED_PRESETS
        .iter()
        .map(|&name| {
            let mut params = Params::preset(name).unwrap();
            if let Params::Nano(p) = &mut params {
                p.model_dir = Some(dir.clone());
            }
            (name, params)
        })
        .collect();
    // `nano-dsr` with R read by the turn probe instead of the template bank.
    let mut probe = Params::preset("nano-dsr").unwrap();
    if let Params::Nano(p) = &mut probe {
        p.model_dir = Some(dir.clone());
        p.rotation.scoring = rotrack::tracking::learned::AngleScoring::Probe;
    }
    presets.push(("probe", probe));
    // `nano-dsr` lost on every frame, so that each update also scans a tile of the frame.
    let mut scanning = Params::preset("nano-dsr").unwrap();
    if let Params::Nano(p) = &mut scanning {
        p.model_dir = Some(dir.clone());
        p.lost.threshold = 1.0;
        p.lost.patience = 0;
    }
    presets.push(("scanning", scanning));
    check(&presets);
}
