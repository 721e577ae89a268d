//! Clocks: the wall clock that paces a real replay, and a fast clock that
//! lets tests and dry runs skip the waiting.
//!
//! Every time in a [`Measurement`](crate::Measurement) is read from the rig's
//! clock. A real drive is always driven by [`WallClock`]: set points go out
//! when the wall clock says so. [`FastClock`] counts real elapsed time (so
//! serial I/O, reply timeouts and a slow drive all cost what they cost) but
//! makes every `sleep_until` return at once, jumping the clock forward. An
//! emulator that shares the same `FastClock` integrates its physics up to
//! the jumped time when the next request arrives, so a 1 s stroke and its
//! run-out replay in the time the serial traffic takes.

use std::fmt::Debug;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A monotonic clock that a rig and an emulator can share.
pub trait Clock: Debug + Send + Sync {
    /// Time since the clock's epoch.
    fn now(&self) -> Duration;
    /// Returns once `now() >= t` (at once if `t` has passed).
    fn sleep_until(&self, t: Duration);
    /// Name for logs: `wall` or `fast`.
    fn name(&self) -> &'static str;
    /// `now()` in seconds.
    fn seconds(&self) -> f64 {
        self.now().as_secs_f64()
    }
}

/// Real time: `now` is wall time since creation and sleeping sleeps.
#[derive(Debug)]
pub struct WallClock {
    epoch: Instant,
}

impl WallClock {
    /// A wall clock whose epoch is now.
    pub fn new() -> Self {
        WallClock {
            epoch: Instant::now(),
        }
    }
}

impl Default for WallClock {
    fn default() -> Self {
        WallClock::new()
    }
}

impl Clock for WallClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }

    fn sleep_until(&self, t: Duration) {
        // Sleep most of the way, then spin the last ~0.5 ms: thread::sleep
        // overshoots by up to a scheduler tick.
        loop {
            let now = self.now();
            if now >= t {
                return;
            }
            let left = t - now;
            if left > Duration::from_micros(1500) {
                std::thread::sleep(left - Duration::from_micros(1000));
            } else if left > Duration::from_micros(200) {
                std::thread::sleep(Duration::from_micros(100));
            } else {
                std::hint::spin_loop();
            }
        }
    }

    fn name(&self) -> &'static str {
        "wall"
    }
}

/// Faster than real time: wall time since creation plus every skipped sleep.
///
/// `sleep_until(t)` advances the clock to `t` and returns at once; time spent
/// in I/O still elapses as on the wall. For tests and dry runs only: a real
/// drive must be paced by [`WallClock`].
#[derive(Debug)]
pub struct FastClock {
    epoch: Instant,
    skipped_ns: AtomicU64,
}

impl FastClock {
    /// A fast clock whose epoch is now.
    pub fn new() -> Self {
        FastClock {
            epoch: Instant::now(),
            skipped_ns: AtomicU64::new(0),
        }
    }
}

impl Default for FastClock {
    fn default() -> Self {
        FastClock::new()
    }
}

impl Clock for FastClock {
    fn now(&self) -> Duration {
        self.epoch.elapsed() + Duration::from_nanos(self.skipped_ns.load(Ordering::SeqCst))
    }

    fn sleep_until(&self, t: Duration) {
        let now = self.now();
        if t > now {
            let d = (t - now).as_nanos() as u64;
            self.skipped_ns.fetch_add(d, Ordering::SeqCst);
        }
    }

    fn name(&self) -> &'static str {
        "fast"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_clock_skips_sleeps_and_keeps_real_time() {
        let c = FastClock::new();
        let wall = Instant::now();
        c.sleep_until(Duration::from_secs(10));
        assert!(c.now() >= Duration::from_secs(10));
        assert!(wall.elapsed() < Duration::from_millis(100));
        let before = c.now();
        std::thread::sleep(Duration::from_millis(5));
        assert!(c.now() - before >= Duration::from_millis(5));
        c.sleep_until(Duration::from_secs(1));
        assert!(c.now() >= Duration::from_secs(10), "never goes back");
    }

    #[test]
    fn wall_clock_sleeps_until_the_deadline() {
        let c = WallClock::new();
        let t = c.now() + Duration::from_millis(3);
        c.sleep_until(t);
        let late = c.now() - t;
        assert!(c.now() >= t);
        assert!(late < Duration::from_millis(50), "late by {late:?}");
    }
}
