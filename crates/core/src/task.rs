//! The pick-and-place task: where to start, where to stop, how long to take.

use serde::{Deserialize, Serialize};

/// A point-to-point stroke: from `start` at rest to `goal` at rest in
/// `stroke_time`, followed by a run-out with zero command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Task {
    /// Start position in rad (default `0.0`); the plant starts at rest here.
    pub start: f64,
    /// Goal position in rad (default `1.0`).
    pub goal: f64,
    /// Duration of the commanded stroke in s (default `1.0`).
    pub stroke_time: f64,
    /// Limits on the run-out after the stroke.
    pub runout: Runout,
}

/// Limits of the run-out: the phase after the stroke, with zero command,
/// which ends when the plant comes to rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Runout {
    /// Longest run-out in s before the simulation gives up (default `60.0`).
    pub max_duration: f64,
}

impl Default for Task {
    fn default() -> Self {
        Task {
            start: 0.0,
            goal: 1.0,
            stroke_time: 1.0,
            runout: Runout::default(),
        }
    }
}

impl Default for Runout {
    fn default() -> Self {
        Runout { max_duration: 60.0 }
    }
}

impl Task {
    /// Checks that every value is usable; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [("start", self.start), ("goal", self.goal)] {
            if !v.is_finite() {
                return Err(format!("{name} = {v} must be finite"));
            }
        }
        if !(self.stroke_time.is_finite() && self.stroke_time > 0.0) {
            return Err(format!(
                "stroke_time = {} must be finite and > 0",
                self.stroke_time
            ));
        }
        let d = self.runout.max_duration;
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("runout.max_duration = {d} must be finite and > 0"));
        }
        Ok(())
    }
}
