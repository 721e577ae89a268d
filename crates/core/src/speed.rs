//! How fast a command's motions go, against the speeds its plant's model
//! is trusted at ([`Plant::trusted_speed`](crate::Plant::trusted_speed)).
//!
//! A maximiser in particular is free to find commands that drive a joint
//! far faster than the plant was ever identified at, where a friction law
//! with a negative viscous term turns and pushes the joint along: the error
//! it then reports says nothing about the real arm. [`speed_report`]
//! re-simulates the nominal model and every variant from the stroke's
//! start until it rests, sampled at [`SAMPLES`] equal instants, and
//! reports each joint's fastest speed against its bound.

use serde::{Deserialize, Serialize};

use crate::problem::{Evaluation, Problem};

/// Instants per motion at which the speed is sampled, from the start to
/// rest (a peak between two is missed by at most the speed's change over
/// one interval).
pub const SAMPLES: usize = 2000;

/// The fastest a case's models move, against the speeds they are trusted
/// at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedReport {
    /// Per joint, the largest `|speed|` of any model (the nominal and every
    /// variant), in the joint's unit per second.
    pub max_speed: Vec<f64>,
    /// Per joint, the largest ratio of `|speed|` to the speed trusted at
    /// that instant, over every model and sample: above 1 the model's law
    /// is extrapolated there.
    pub max_ratio: Vec<f64>,
    /// Models in which some joint goes faster than it is trusted at.
    pub models_beyond: usize,
    /// Models simulated (the nominal and every variant).
    pub models: usize,
}

impl SpeedReport {
    /// Whether some model leaves the speeds it is trusted at.
    pub fn beyond(&self) -> bool {
        self.models_beyond > 0
    }
}

/// The [`SpeedReport`] of decision vector `z`, whose evaluation `eval`
/// (from [`Problem::evaluate`]) gives each model's rest time, or `None` if
/// the plant has no trusted speed or a model cannot be re-simulated.
pub fn speed_report(problem: &Problem, z: &[f64], eval: &Evaluation) -> Option<SpeedReport> {
    let plant = problem.plant();
    let n = problem.joints().len();
    let signal = problem.signal(z);
    let t_f = problem.task().stroke_time;
    let models = problem.variants().len() + 1;
    let mut max_speed = vec![0.0f64; n];
    let mut max_ratio = vec![0.0f64; n];
    let (mut beyond, mut any_bound) = (0, false);
    for i in 0..models {
        let values = problem.values_of(i);
        let rest = if i == 0 {
            eval.nominal.rest_time
        } else {
            eval.rest_time(i - 1)
        };
        let times: Vec<f64> = (0..=SAMPLES)
            .map(|k| rest * k as f64 / SAMPLES as f64)
            .collect();
        let states = plant
            .sample(&values, problem.actuator(), &signal, problem.task(), &times)
            .ok()?;
        let mut out = false;
        for (&t, s) in times.iter().zip(&states) {
            let command: Vec<f64> = (0..n).map(|j| signal.channel_value(j, t)).collect();
            let speed = s.speed.to_vec();
            for (m, v) in max_speed.iter_mut().zip(&speed) {
                *m = m.max(v.abs());
            }
            let Some(bound) =
                plant.trusted_speed(&values, problem.actuator(), t > t_f, &command, &speed)
            else {
                continue;
            };
            any_bound = true;
            for j in 0..n {
                let ratio = speed[j].abs() / bound[j];
                max_ratio[j] = max_ratio[j].max(ratio);
                out |= ratio > 1.0;
            }
        }
        beyond += usize::from(out);
    }
    any_bound.then_some(SpeedReport {
        max_speed,
        max_ratio,
        models_beyond: beyond,
        models,
    })
}
