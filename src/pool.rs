//! Rayon pool helpers: a partner worker that polls for jobs while a frame's work runs, so its
//! parallel sections start at once instead of waking a sleeping thread each time.

use std::sync::atomic::{AtomicBool, Ordering};

/// Runs `f` on this thread while one other worker of the current rayon pool polls for jobs,
/// spinning between them, until `f` returns. A `rayon::join` inside `f` (a split convolution,
/// passes on two lanes) then has its second half stolen within microseconds; with the partner
/// asleep, this thread usually finishes both halves itself before the wake-up lands. The partner
/// runs any job of the pool, so use it where a frame is the only work (the TraX server) rather
/// than around jobs that are themselves long (a whole sequence). With fewer than two workers it
/// just runs `f`.
pub fn with_partner<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_num_threads() < 2 {
        return f();
    }
    /// Stops the partner when `f` returns or unwinds (the scope waits for the partner before it
    /// passes a panic on).
    struct Stop<'a>(&'a AtomicBool);
    impl Drop for Stop<'_> {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Release);
        }
    }
    let done = AtomicBool::new(false);
    rayon::in_place_scope(|s| {
        s.spawn(|_| {
            while !done.load(Ordering::Acquire) {
                if rayon::yield_now() != Some(rayon::Yield::Executed) {
                    std::hint::spin_loop();
                }
            }
        });
        let _stop = Stop(&done);
        f()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn returns_the_result_with_one_thread_or_several() {
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let sum = pool.install(|| {
                with_partner(|| {
                    let (a, b) = rayon::join(|| (0..1000u64).sum::<u64>(), || 7u64);
                    a + b
                })
            });
            assert_eq!(sum, 499_507);
        }
    }

    #[test]
    fn a_panic_in_the_work_stops_the_partner_and_is_passed_on() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap();
            let caught = pool.install(|| {
                std::panic::catch_unwind(|| with_partner(|| -> u32 { panic!("tracker bug") }))
            });
            let _ = tx.send(caught.is_err());
        });
        let passed_on = rx
            .recv_timeout(std::time::Duration::from_secs(30))
            .expect("with_partner hung after a panic");
        assert!(passed_on);
    }
}
