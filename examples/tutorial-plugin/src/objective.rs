//! The book's example objective: the mean absolute final-position error.

use equifinal::core::{Ensemble, EnsembleGradient, Objective, Parameter, ValidationError, Variant};
use serde::{Deserialize, Serialize};

/// Mean of `|θ_i − goal|` over each studied parameter changed on its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeanAbsolute {
    /// Relative changes applied to each studied parameter on its own.
    pub variations: Vec<f64>,
}

/// The surrogate's smoothing: `sqrt(e² + ε²)` with ε = 1 µrad.
const EPS2: f64 = 1e-12;

equifinal::core::register!(objective "mean_absolute");

#[typetag::serde(name = "mean_absolute")]
impl Objective for MeanAbsolute {
    fn variants(&self, studied: &[usize], _: &[Parameter]) -> Result<Vec<Variant>, String> {
        Ok(studied
            .iter()
            .flat_map(|&p| self.variations.iter().map(move |&c| Variant::single(p, c)))
            .collect())
    }

    fn value(&self, e: &Ensemble) -> f64 {
        let e = e.errors;
        e.iter().map(|x| x.abs()).sum::<f64>() / e.len() as f64
    }

    /// A smooth stand-in for the value: the mean of `sqrt(e² + ε²)`.
    fn surrogate(&self, e: &Ensemble, g: &mut EnsembleGradient) -> f64 {
        let e = e.errors;
        let n = e.len() as f64;
        for (gi, x) in g.errors.iter_mut().zip(e) {
            *gi = x / (x * x + EPS2).sqrt() / n;
        }
        e.iter().map(|x| (x * x + EPS2).sqrt()).sum::<f64>() / n
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if self.variations.is_empty() {
            return Err(ValidationError::new("variations", "must not be empty"));
        }
        if let Some(v) = self
            .variations
            .iter()
            .find(|v| !(v.is_finite() && **v > -1.0 && **v != 0.0))
        {
            return Err(ValidationError::new(
                "variations",
                format!("{v} must be finite, > -1 and not 0"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_and_surrogate_agree_away_from_zero() {
        let o = MeanAbsolute {
            variations: vec![-0.1, 0.1],
        };
        let errors = [0.01, -0.03];
        let e = Ensemble::of_errors(&errors);
        let mut g = [0.0f64; 2];
        let s = o.surrogate(
            &e,
            &mut EnsembleGradient {
                errors: &mut g,
                coefficients: &mut [],
            },
        );
        assert!((o.value(&e) - 0.02).abs() < 1e-15);
        assert!((s - 0.02).abs() < 1e-9);
        assert!((g[0] - 0.5).abs() < 1e-6 && (g[1] + 0.5).abs() < 1e-6);
        assert_eq!(o.variants(&[1], &[]).unwrap().len(), 2);
        assert!(
            MeanAbsolute {
                variations: vec![0.0]
            }
            .validate()
            .is_err()
        );
    }
}
