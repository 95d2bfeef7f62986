//! Heap allocations per `Tracker::update()` for every preset, counted by a wrapping global allocator
//! on a synthetic rotating sequence after a few warm-up frames (the per-frame hot path is bounded),
//! and the same trajectories when the trackers run concurrently on rayon threads.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use rotrack::geometry::RotatedRect;
use rotrack::imaging::Planar;
use rotrack::synth::{SynthConfig, generate};
use rotrack::tracking::{self, Params, params::PRESETS};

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
/// (Before the buffers were made tracker-owned: cfnet/cfnet-d 2, cfnet-ds/-dsr 4, siamfc/-d 11,
/// siamfc-ds 13, siamfc-dsr 25.)
const BOUND: usize = 0;

/// Runs `preset` from frame 0 through the warm-up, then the counted updates; returns the
/// allocations made during the counted updates (meaningful only when nothing else runs) and an
/// FNV-1a digest of the bits of every counted estimate (a fingerprint of the trajectory).
fn run(preset: &str, frames: &[Planar], start: RotatedRect) -> (usize, u64) {
    let params = Params::preset(preset).unwrap();
    let mut tracker = tracking::build(&params).unwrap();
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

/// One test only: the counter is global, so nothing else may run in this process meanwhile.
/// Afterwards every preset runs again, all at once on rayon's pool (as the TraX server updates its
/// trackers): each trajectory must be bit-identical to its single-threaded run.
#[test]
fn per_frame_allocations_are_bounded_and_threads_do_not_change_results() {
    let seq = generate(&SynthConfig::rotating());
    let frames: Vec<Planar> = (0..1 + WARM_UP + COUNTED).map(|t| seq.frame(t)).collect();
    let start = seq.truth(0);
    let mut failures = Vec::new();
    let mut digests = Vec::new();
    // The updates run on a rayon worker, as in the TraX server: a parallel call made from outside
    // a pool queues a job in rayon's global injector, which allocates a block every 63 jobs.
    let worker = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for preset in PRESETS {
        let (count, digest) = worker.install(|| run(preset, &frames, start));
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
        PRESETS
            .par_iter()
            .map(|p| run(p, &frames, start).1)
            .collect()
    });
    assert_eq!(
        parallel, digests,
        "trajectories differ when the presets run in parallel"
    );
}
