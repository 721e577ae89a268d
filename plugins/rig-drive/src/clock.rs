//! Clocks: the wall clock that paces a real replay, a fast clock that lets
//! tests and dry runs skip the waiting, and a simulated clock on which only
//! the waiting takes time, so that emulated replays repeat bit for bit.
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
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A monotonic clock that a rig and an emulator can share.
///
/// Reply timeouts are not measured on it: the link waits for bytes by the
/// wall clock on every clock, so a dead drive is noticed on all three.
pub trait Clock: Debug + Send + Sync {
    /// Time since the clock's epoch.
    fn now(&self) -> Duration;
    /// Returns once `now() >= t` (at once if `t` has passed).
    fn sleep_until(&self, t: Duration);
    /// Name for logs: `wall`, `fast` or `simulated`.
    fn name(&self) -> &'static str;
    /// `now()` in seconds.
    fn seconds(&self) -> f64 {
        self.now().as_secs_f64()
    }
    /// Returns once `seconds() >= t`. The deadline is rounded up to the
    /// next nanosecond, so a clock that moves only when slept on (a
    /// [`SimulatedClock`]) does reach `t`.
    fn sleep_until_seconds(&self, t: f64) {
        self.sleep_until(at_or_after(t));
    }
}

/// The earliest time whose [`Duration::as_secs_f64`] is `t` or later (zero
/// for a negative `t`).
fn at_or_after(t: f64) -> Duration {
    let mut d = Duration::from_secs_f64(t.max(0.0));
    while d.as_secs_f64() < t {
        d += Duration::from_nanos(1);
    }
    d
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

/// Simulated time: only waiting moves it.
///
/// `now` starts at zero and changes only in `sleep_until(t)`, which sets it
/// to `t` (never back) and returns at once. Serial I/O, the emulator's work
/// and the host's load take no time on it. An emulator that shares it sees
/// every request at the time the host's schedule says, so the same replay
/// gives the same measurement on every run, whatever the machine's load:
/// set points are never late, and a stalled host changes nothing (a stall
/// longer than the reply timeout, which the link measures on the wall clock,
/// still aborts the replay). For emulated replays only: a real drive must be
/// paced by [`WallClock`].
#[derive(Debug, Default)]
pub struct SimulatedClock {
    now_ns: AtomicU64,
}

impl SimulatedClock {
    /// A simulated clock at time zero.
    pub fn new() -> Self {
        SimulatedClock::default()
    }
}

impl Clock for SimulatedClock {
    fn now(&self) -> Duration {
        Duration::from_nanos(self.now_ns.load(Ordering::SeqCst))
    }

    fn sleep_until(&self, t: Duration) {
        let t = u64::try_from(t.as_nanos()).unwrap_or(u64::MAX);
        self.now_ns.fetch_max(t, Ordering::SeqCst);
    }

    fn name(&self) -> &'static str {
        "simulated"
    }
}

/// The clock an emulated replay runs on: a recipe's `clock` (`simulated`,
/// the default, or `fast`). A real drive is always paced by [`WallClock`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EmulatedClock {
    /// [`SimulatedClock`]: the same bits on every run.
    #[default]
    Simulated,
    /// [`FastClock`]: real I/O time and the host's stalls show, as late set
    /// points and reruns.
    Fast,
}

impl EmulatedClock {
    /// A new clock of this kind, at its epoch.
    pub fn start(self) -> Arc<dyn Clock> {
        match self {
            EmulatedClock::Simulated => Arc::new(SimulatedClock::new()),
            EmulatedClock::Fast => Arc::new(FastClock::new()),
        }
    }

    /// The clock's name, as its [`Clock::name`] gives it.
    pub fn name(self) -> &'static str {
        self.start().name()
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
    fn a_deadline_in_seconds_is_reached() {
        for t in [
            0.0,
            1e-9,
            0.3,
            1.0 / 3.0,
            0.7 + 0.02 * 13.0,
            1.234_567_890_123,
            97.1,
        ] {
            let c = SimulatedClock::new();
            c.sleep_until_seconds(t);
            assert!(c.seconds() >= t, "{t}: {}", c.seconds());
            assert!(c.seconds() - t < 2e-9, "{t}: {}", c.seconds());
        }
        assert_eq!(at_or_after(-1.0), Duration::ZERO);
    }

    #[test]
    fn simulated_clock_moves_only_when_waiting() {
        let c = SimulatedClock::new();
        assert_eq!(c.now(), Duration::ZERO);
        std::thread::sleep(Duration::from_millis(5));
        assert_eq!(c.now(), Duration::ZERO, "real time does not pass on it");
        c.sleep_until(Duration::from_millis(1500));
        assert_eq!(c.now(), Duration::from_millis(1500));
        c.sleep_until(Duration::from_secs(1));
        assert_eq!(c.now(), Duration::from_millis(1500), "never goes back");
        assert_eq!(c.seconds(), 1.5);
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
