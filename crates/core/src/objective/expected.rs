//! The expected squared error over a parameter distribution, and the
//! command's effort alone (the nominal-only baseline).

use serde::{Deserialize, Serialize};

use super::{Ensemble, EnsembleGradient, Objective, check_weights, weighted_mean_square};
use crate::distribution::Distribution;
use crate::{EffortPenalty, Parameter, ValidationError, Variant};

/// The root of the expected squared final-position error when the studied
/// parameters are drawn from `distribution`, all at once: `E = sqrt(mean
/// over samples and joints of ε²)`, estimated on `samples` seeded draws
/// (the same draws at every evaluation, so the solver sees a smooth
/// function). It is eq. 5's RMS with the distribution's draws as variants.
///
/// The study's parameter group must name exactly the distribution's
/// parameters. Judge a minimiser on draws it was not optimised on (a
/// `monte_carlo` study with another seed): the sample average is biased
/// low on its own sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expected {
    /// The law of each studied parameter's relative change.
    pub distribution: Distribution,
    /// Draws the expectation is averaged over (default `64`).
    #[serde(default = "sixty_four")]
    pub samples: usize,
    /// Seed of the draws (default `0`).
    #[serde(default)]
    pub seed: u64,
    /// One weight per joint (default: empty, every joint weighs 1).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joint_weights: Vec<f64>,
}

fn sixty_four() -> usize {
    64
}

crate::register!(objective "expected");

#[typetag::serde(name = "expected")]
impl Objective for Expected {
    fn variants(
        &self,
        studied: &[usize],
        parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        let name = |i: usize| parameters.get(i).map_or("?", |p| p.name.as_str());
        for &i in studied {
            if !self.distribution.laws.contains_key(name(i)) {
                return Err(format!(
                    "distribution has no law for `{}`, which the study varies",
                    name(i)
                ));
            }
        }
        for law in self.distribution.laws.keys() {
            if !studied.iter().any(|&i| name(i) == law) {
                return Err(format!(
                    "distribution names `{law}`, which the study's parameter group does not vary"
                ));
            }
        }
        self.distribution
            .draw(parameters, self.samples, self.seed)
            .map_err(|e| format!("distribution.{e}"))
    }

    fn value(&self, e: &Ensemble) -> f64 {
        weighted_mean_square(e, &self.joint_weights, None).sqrt()
    }

    fn surrogate(&self, e: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        weighted_mean_square(e, &self.joint_weights, Some(gradient.errors))
    }

    fn validate(&self) -> Result<(), ValidationError> {
        self.distribution
            .validate()
            .map_err(|e| e.within("distribution"))?;
        if self.samples == 0 || self.samples > 100_000 {
            return Err(ValidationError::new(
                "samples",
                format!("{} must be in 1..=100000", self.samples),
            ));
        }
        Ok(())
    }

    fn validate_joints(&self, joints: usize) -> Result<(), ValidationError> {
        check_weights(&self.joint_weights, joints)
    }
}

/// The command's effort `Q = Σ_j ∫₀^{t_f} u_j² dt` alone, no robustness:
/// minimised under the nominal constraints it gives the gentlest command
/// that brings the nominal model to the goal at rest, the baseline a
/// robust command is compared with.
///
/// Its one variant is the nominal model itself (its error is zero wherever
/// the constraints hold, and it does not enter the score), so a case of
/// this objective may name any parameter group.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effort {}

crate::register!(objective "effort");

#[typetag::serde(name = "effort")]
impl Objective for Effort {
    fn variants(&self, _: &[usize], _: &[Parameter]) -> Result<Vec<Variant>, String> {
        Ok(vec![Variant::nominal()])
    }

    fn value(&self, e: &Ensemble) -> f64 {
        EffortPenalty::effort(e.signal, None)
    }

    fn surrogate(&self, e: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        EffortPenalty::effort(e.signal, Some(gradient.coefficients))
    }

    fn validate(&self) -> Result<(), ValidationError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distribution::Law;

    fn params() -> Vec<Parameter> {
        ["coulomb_friction", "viscous_friction", "inertia"]
            .iter()
            .map(|n| Parameter::new(n, n, 1.0, "", true))
            .collect()
    }

    fn expected() -> Expected {
        Expected {
            distribution: Distribution::from([
                (
                    "coulomb_friction",
                    Law::Uniform {
                        low: -0.2,
                        high: 0.2,
                    },
                ),
                (
                    "inertia",
                    Law::Uniform {
                        low: -0.1,
                        high: 0.1,
                    },
                ),
            ]),
            samples: 32,
            seed: 3,
            joint_weights: vec![],
        }
    }

    #[test]
    fn the_variants_are_the_seeded_draws_of_every_studied_parameter() {
        let o = expected();
        let v = o.variants(&[0, 2], &params()).unwrap();
        assert_eq!(v.len(), 32);
        assert!(
            v.iter()
                .all(|v| v.changes.len() == 2 && v.changes[1].0 == 2)
        );
        assert_eq!(v, o.variants(&[0, 2], &params()).unwrap());
        let missing = o.variants(&[0], &params()).unwrap_err();
        assert!(missing.contains("`inertia`"), "{missing}");
        let extra = o.variants(&[0, 1, 2], &params()).unwrap_err();
        assert!(extra.contains("`viscous_friction`"), "{extra}");
    }

    #[test]
    fn the_value_is_the_rms_of_the_sample_and_the_surrogate_its_square() {
        let o = expected();
        let errors = [0.1, -0.3, 0.2];
        let e = Ensemble::of_errors(&errors);
        let mut g = [0.0; 3];
        let s = o.surrogate(
            &e,
            &mut EnsembleGradient {
                errors: &mut g,
                coefficients: &mut [],
            },
        );
        assert!((s - 0.14 / 3.0).abs() < 1e-15);
        assert!((o.value(&e) - s.sqrt()).abs() < 1e-15);
        assert!((g[1] + 0.2).abs() < 1e-15);
        let bad = Expected {
            samples: 0,
            ..expected()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .starts_with("samples")
        );
    }

    #[test]
    fn effort_scores_the_command_alone() {
        let signal = crate::Signal::piecewise_constant(1.0, &[1.0, -2.0]);
        let e = Ensemble {
            signal: &signal,
            ..Ensemble::of_errors(&[0.5])
        };
        let mut dc = vec![0.0; 2];
        let q = Effort {}.surrogate(
            &e,
            &mut EnsembleGradient {
                errors: &mut [0.0],
                coefficients: &mut dc,
            },
        );
        assert!((q - 2.5).abs() < 1e-15);
        assert_eq!(Effort {}.value(&e), q);
        assert!((dc[0] - 1.0).abs() < 1e-15 && (dc[1] + 2.0).abs() < 1e-15);
        assert_eq!(
            Effort {}.variants(&[], &[]).unwrap(),
            vec![Variant::nominal()]
        );
    }
}
