//! How to replay: [`ReplayOptions`] (limits, timing, the rest criterion) and
//! the [`Interrupt`] flag.
//!
//! Plain data, below [`crate::measurement`], which records the options a
//! replay used. [`ReplayOptions::validate`] returns a
//! [`RigError`](crate::RigError), which carries a record, so it is defined
//! with the sequence in `replay.rs`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use crate::drive::Limits;

/// A flag that stops a replay when raised (the CLI raises it on Ctrl-C).
///
/// It is checked at least once per sample period; a raised flag ends the
/// replay with [`RigError::Interrupted`](crate::RigError::Interrupted) and a safe stop.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(pub Option<Arc<AtomicBool>>);

impl Interrupt {
    /// An interrupt that follows `flag`.
    pub fn new(flag: Arc<AtomicBool>) -> Self {
        Interrupt(Some(flag))
    }

    /// Whether the flag is raised.
    pub fn raised(&self) -> bool {
        self.0.as_ref().is_some_and(|f| f.load(Ordering::SeqCst))
    }
}

impl PartialEq for Interrupt {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// How to replay: limits, timing and the rest criterion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayOptions {
    /// The limits enforced throughout.
    pub limits: Limits,
    /// Interval between samples of position, current and state, s (default
    /// `0.02`). Faults are noticed and the safe stop sent within about one
    /// period; over RS232 a sample (three exchanges) takes 5–15 ms.
    pub sample_period: f64,
    /// How late a set point may be acknowledged before the replay aborts, s
    /// (default `0.010`).
    pub late_margin: f64,
    /// Time from enabling to the first set point, s (default `0.05`).
    pub lead_time: f64,
    /// The arm is at rest once its position stays within `rest_tolerance`
    /// for this long, s (default `0.25`).
    pub rest_window: f64,
    /// Position band for the rest test, rad (default `2e-4`, about 3 counts
    /// of a 500-line encoder through 54:1).
    pub rest_tolerance: f64,
    /// Longest run-out after the stroke before giving up, s (default `5.0`).
    pub max_runout: f64,
    /// Largest allowed |actual − set point| current, A, once a set point has
    /// settled; `None` only logs (default `Some(0.15)`).
    pub current_tolerance: Option<f64>,
    /// Time after a set point's acknowledgement before the current is
    /// compared with it, s (default `0.005`).
    pub current_settle: f64,
    /// Stops the replay when raised (not serialised).
    #[serde(skip)]
    pub interrupt: Interrupt,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            limits: Limits::default(),
            sample_period: 0.02,
            late_margin: 0.010,
            lead_time: 0.05,
            rest_window: 0.25,
            rest_tolerance: 2e-4,
            max_runout: 5.0,
            current_tolerance: Some(0.15),
            current_settle: 0.005,
            interrupt: Interrupt::default(),
        }
    }
}
