//! The pick-and-place task: where to start, where to stop, how long to take.

use serde::{Deserialize, Serialize};

use crate::{Joints, ValidationError};

/// A point-to-point stroke: every joint from `start` at rest to `goal` at
/// rest in `stroke_time`, followed by a run-out under the plant's holding
/// command (zero for a horizontal arm).
///
/// In a recipe, `start` and `goal` are a number for a one-joint plant and a
/// list with one entry per joint otherwise.
///
/// Who reads it: the recipe calls [`Task::validate`] when it loads and the
/// [`Problem`](crate::Problem) again when it is built; the problem passes
/// the task to every [`Plant`](crate::Plant) call, the `stroke_time` to
/// the [`Parameterisation`](crate::Parameterisation), [`Task::travel`] to
/// its initial guess, and subtracts `goal` from rest positions (the
/// objective's errors) and from the nominal state at `t_f` (the
/// constraint residuals).
///
/// ```
/// use equifinal_core::{Joints, Task};
/// let task = Task { goal: Joints::one(-0.5), ..Task::default() };
/// assert_eq!((task.joints(), task.travel(0)), (1, -0.5));
/// assert!(Task { stroke_time: 0.0, ..task }.validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Task {
    /// Start position of each joint (default `0.0`); the plant starts at rest here.
    pub start: Joints,
    /// Goal position of each joint (default `1.0`).
    pub goal: Joints,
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
            start: Joints::one(0.0),
            goal: Joints::one(1.0),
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
    /// Number of joints the task moves.
    pub fn joints(&self) -> usize {
        self.goal.len()
    }

    /// Goal minus start of joint `j`: the signed distance it travels.
    pub fn travel(&self, j: usize) -> f64 {
        self.goal[j] - self.start[j]
    }

    /// Checks that every value is usable; the error names the field.
    pub fn validate(&self) -> Result<(), ValidationError> {
        for (name, v) in [("start", &self.start), ("goal", &self.goal)] {
            if v.is_empty() {
                return Err(ValidationError::new(
                    name,
                    "[] must have one value per joint",
                ));
            }
            for (j, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    let at = if v.len() == 1 {
                        String::new()
                    } else {
                        format!("[{j}]")
                    };
                    return Err(ValidationError::new(
                        format!("{name}{at}"),
                        format!("{x} must be finite"),
                    ));
                }
            }
        }
        if self.start.len() != self.goal.len() {
            return Err(ValidationError::new(
                "goal",
                format!(
                    "{:?} has {} values but start = {:?} has {}: give both one value per joint",
                    self.goal.as_slice(),
                    self.goal.len(),
                    self.start.as_slice(),
                    self.start.len()
                ),
            ));
        }
        if !(self.stroke_time.is_finite() && self.stroke_time > 0.0) {
            return Err(ValidationError::new(
                "stroke_time",
                format!("{} must be finite and > 0", self.stroke_time),
            ));
        }
        let d = self.runout.max_duration;
        if !(d.is_finite() && d > 0.0) {
            return Err(ValidationError::new(
                "runout.max_duration",
                format!("{d} must be finite and > 0"),
            ));
        }
        Ok(())
    }
}
