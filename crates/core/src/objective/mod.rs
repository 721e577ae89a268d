//! Objectives: which variants to simulate and how to score their errors.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use crate::{Parameter, Variant};

mod multi;

pub use multi::{Design, MultiParameter, Reduction};

/// The paper's relative variations: −20 %, −10 %, +10 %, +20 %.
pub const PAPER_VARIATIONS: [f64; 4] = [-0.2, -0.1, 0.1, 0.2];

/// Scores the final-position errors of a set of parameter variants.
///
/// The reported [`Objective::value`] is what tables show (eq. 5's E for
/// [`Rms`]); solvers work on [`Objective::surrogate`], an increasing function
/// of it that is smoother (E² for RMS: same optimum, no kink at zero).
#[typetag::serde(tag = "type")]
pub trait Objective: Debug + Send + Sync {
    /// The variants to simulate when the parameters with these indices are
    /// under study. The nominal model is not among them.
    fn variants(&self, studied: &[usize], parameters: &[Parameter])
    -> Result<Vec<Variant>, String>;
    /// The reported value for signed errors `errors[i] = θ_i − goal`.
    fn value(&self, errors: &[f64]) -> f64;
    /// The surrogate value, writing ∂surrogate/∂errors into `gradient`.
    fn surrogate(&self, errors: &[f64], gradient: &mut [f64]) -> f64;
    /// Checks every setting; the message names the field and its value.
    fn validate(&self) -> Result<(), String>;
}

fn check_variations(variations: &[f64]) -> Result<(), String> {
    if variations.is_empty() {
        return Err("variations must not be empty".into());
    }
    for (i, &v) in variations.iter().enumerate() {
        if !(v.is_finite() && v > -1.0 && v != 0.0) {
            return Err(format!(
                "variations[{i}] = {v} must be finite, > -1 and not 0"
            ));
        }
    }
    Ok(())
}

fn one_at_a_time(studied: &[usize], variations: &[f64]) -> Result<Vec<Variant>, String> {
    if studied.is_empty() {
        return Err("no parameter under study".into());
    }
    Ok(studied
        .iter()
        .flat_map(|&p| variations.iter().map(move |&c| Variant::single(p, c)))
        .collect())
}

/// Root mean square of the final-position errors (paper eq. 5), each studied
/// parameter varied on its own by each of `variations`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rms {
    /// Relative variations (default the paper's −20 %, −10 %, +10 %, +20 %).
    pub variations: Vec<f64>,
}

impl Default for Rms {
    fn default() -> Self {
        Rms {
            variations: PAPER_VARIATIONS.to_vec(),
        }
    }
}

#[typetag::serde(name = "rms")]
impl Objective for Rms {
    fn variants(
        &self,
        studied: &[usize],
        _parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        one_at_a_time(studied, &self.variations)
    }

    fn value(&self, errors: &[f64]) -> f64 {
        self.surrogate_value(errors).sqrt()
    }

    fn surrogate(&self, errors: &[f64], gradient: &mut [f64]) -> f64 {
        let n = errors.len() as f64;
        for (g, e) in gradient.iter_mut().zip(errors) {
            *g = 2.0 * e / n;
        }
        self.surrogate_value(errors)
    }

    fn validate(&self) -> Result<(), String> {
        check_variations(&self.variations)
    }
}

impl Rms {
    fn surrogate_value(&self, errors: &[f64]) -> f64 {
        errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64
    }
}

/// The largest final-position error, each studied parameter varied on its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorstCase {
    /// Relative variations (default the paper's −20 %, −10 %, +10 %, +20 %).
    pub variations: Vec<f64>,
}

impl Default for WorstCase {
    fn default() -> Self {
        WorstCase {
            variations: PAPER_VARIATIONS.to_vec(),
        }
    }
}

#[typetag::serde(name = "worst_case")]
impl Objective for WorstCase {
    fn variants(
        &self,
        studied: &[usize],
        _parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        one_at_a_time(studied, &self.variations)
    }

    fn value(&self, errors: &[f64]) -> f64 {
        errors.iter().fold(0.0, |m, e| m.max(e.abs()))
    }

    /// `max ε_i²`, with the gradient of the largest term (a subgradient at ties).
    fn surrogate(&self, errors: &[f64], gradient: &mut [f64]) -> f64 {
        gradient.fill(0.0);
        let (i, e) = errors
            .iter()
            .enumerate()
            .fold((0, 0.0), |(bi, be), (i, &e)| {
                if e.abs() > f64::abs(be) {
                    (i, e)
                } else {
                    (bi, be)
                }
            });
        if !errors.is_empty() {
            gradient[i] = 2.0 * e;
        }
        e * e
    }

    fn validate(&self) -> Result<(), String> {
        check_variations(&self.variations)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_is_eq5() {
        let o = Rms::default();
        let e = [0.1, -0.2, 0.3, -0.4];
        let want = ((0.01 + 0.04 + 0.09 + 0.16) / 4.0f64).sqrt();
        assert!((o.value(&e) - want).abs() < 1e-15);
        let mut g = [0.0; 4];
        let s = o.surrogate(&e, &mut g);
        assert!((s - want * want).abs() < 1e-15);
        assert!((g[1] - (-0.1)).abs() < 1e-15);
    }

    #[test]
    fn worst_case_takes_largest_magnitude() {
        let o = WorstCase::default();
        let e = [0.1, -0.5, 0.3];
        assert_eq!(o.value(&e), 0.5);
        let mut g = [0.0; 3];
        assert!((o.surrogate(&e, &mut g) - 0.25).abs() < 1e-15);
        assert_eq!(g, [0.0, -1.0, 0.0]);
    }

    #[test]
    fn variations_are_validated() {
        assert!(
            Rms {
                variations: vec![0.0]
            }
            .validate()
            .is_err()
        );
        assert!(
            Rms {
                variations: vec![-1.0]
            }
            .validate()
            .is_err()
        );
        assert!(
            Rms {
                variations: vec![f64::NAN]
            }
            .validate()
            .is_err()
        );
        assert!(Rms { variations: vec![] }.validate().is_err());
        assert!(Rms::default().validate().is_ok());
    }

    #[test]
    fn one_parameter_gives_one_variant_per_variation() {
        let v = Rms::default().variants(&[2], &[]).unwrap();
        assert_eq!(v.len(), 4);
        assert_eq!(v[0], Variant::single(2, -0.2));
    }
}
