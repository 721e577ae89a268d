//! Parameterisations: decision vector → command signal.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use crate::{Signal, Task};

/// Maps a decision vector `z` to a command [`Signal`] over the stroke.
///
/// The map must be linear in `z`, so that bounds on `z` and derivatives with
/// respect to the signal's coefficients carry over exactly.
#[typetag::serde(tag = "type")]
pub trait Parameterisation: Debug + Send + Sync {
    /// Length of the decision vector.
    fn dim(&self) -> usize;
    /// The signal over `[0, stroke_time]` for decision vector `z`.
    fn signal(&self, z: &[f64], stroke_time: f64) -> Signal;
    /// Bounds on `z` that keep the whole command within `±limit`.
    fn bounds(&self, limit: f64) -> (Vec<f64>, Vec<f64>) {
        (vec![-limit; self.dim()], vec![limit; self.dim()])
    }
    /// A deterministic first guess for a rest-to-rest `task` within `±limit`:
    /// by default the decision variables sampled from the half cosine
    /// `(limit/2)·cos(π·(k + ½)/n)`, which pushes towards the goal and then
    /// brakes, signed by the direction of travel.
    fn initial_guess(&self, limit: f64, task: &Task) -> Vec<f64> {
        let n = self.dim();
        let s = if task.goal >= task.start { 1.0 } else { -1.0 };
        (0..n)
            .map(|k| s * 0.5 * limit * (std::f64::consts::PI * (k as f64 + 0.5) / n as f64).cos())
            .collect()
    }
    /// Pulls a gradient with respect to the signal's coefficients back to
    /// one with respect to `z` (multiplies by the transposed Jacobian).
    fn pull_back(&self, coefficient_gradient: &[f64], stroke_time: f64, out: &mut [f64]);
    /// Checks every setting; the message names the field and its value.
    fn validate(&self) -> Result<(), String>;
}

/// The paper's command: `segments` equal pieces over the stroke, each
/// constant at its own decision variable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiecewiseConstant {
    /// Number of equal pieces (the paper's N = 10 set points).
    pub segments: usize,
}

impl Default for PiecewiseConstant {
    fn default() -> Self {
        PiecewiseConstant { segments: 10 }
    }
}

#[typetag::serde(name = "piecewise_constant")]
impl Parameterisation for PiecewiseConstant {
    fn dim(&self) -> usize {
        self.segments
    }

    fn signal(&self, z: &[f64], stroke_time: f64) -> Signal {
        assert_eq!(z.len(), self.segments, "decision vector length");
        Signal::piecewise_constant(stroke_time, z)
    }

    fn pull_back(&self, coefficient_gradient: &[f64], _stroke_time: f64, out: &mut [f64]) {
        out.copy_from_slice(coefficient_gradient);
    }

    fn validate(&self) -> Result<(), String> {
        if self.segments < 2 {
            return Err(format!("segments = {} must be at least 2", self.segments));
        }
        Ok(())
    }
}
