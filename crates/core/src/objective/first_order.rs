//! First-order desensitisation: the linearisation of eq. 5's E in the
//! parameters, scored on the exact sensitivities `∂θ_rest/∂p`.

use serde::{Deserialize, Serialize};

use super::{Ensemble, EnsembleGradient, Objective, check_variations, one_at_a_time};
use crate::{Parameter, ValidationError, Variant};

/// The RMS of the first-order predictions of the variants' final errors:
/// with relative variations `c ∈ {−δ, −δ/2, +δ/2, +δ}` (δ = `range`; 0.2 gives
/// the paper's −20, −10, +10, +20 %) of each studied parameter `p_i` on its
/// own, the prediction for joint `j` is `c · p_i · ∂θ_rest,j/∂p_i`, and
///
/// ```text
/// E₁ = sqrt( Σ_i Σ_c Σ_j (c · p_i ∂θ_rest,j/∂p_i)² / (P · 4 · n) ),
/// ```
///
/// eq. 5's E with each variant's rest position replaced by its tangent line
/// at the nominal model (under the nominal constraints the nominal model's
/// own error is zero). The derivatives are the plant's exact ones
/// ([`Plant::rest_sensitivity`](crate::Plant::rest_sensitivity)), through the
/// stick-slip events; a plant without them is an evaluation error.
///
/// The surrogate is `E₁²`. Its gradient by the command needs second
/// derivatives, which plants do not give: the problem takes central finite
/// differences of the surrogate by each signal coefficient, with the exact
/// sensitivities recomputed at each step (two sensitivity calls per
/// coefficient).
///
/// The variants `c` are still simulated on every evaluation, so results
/// record each variant's actual final error beside `E₁`; they do not enter
/// the value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FirstOrder {
    /// Relative range δ of the variations (default `0.2`): the variants are
    /// `−δ, −δ/2, +δ/2, +δ`.
    pub range: f64,
}

impl Default for FirstOrder {
    fn default() -> Self {
        FirstOrder { range: 0.2 }
    }
}

impl FirstOrder {
    /// The relative variations `−δ, −δ/2, +δ/2, +δ`.
    pub fn variations(&self) -> [f64; 4] {
        let d = self.range;
        [-d, -0.5 * d, 0.5 * d, d]
    }

    /// `E₁²`: the mean square of the predictions over variations,
    /// parameters and joints.
    fn mean_square(&self, e: &Ensemble) -> f64 {
        let c = self.variations();
        let c2 = c.iter().map(|c| c * c).sum::<f64>() / c.len() as f64;
        let s = e.sensitivities;
        if s.is_empty() {
            return f64::NAN;
        }
        c2 * s.iter().map(|x| x * x).sum::<f64>() / s.len() as f64
    }
}

crate::register!(objective "first_order");

#[typetag::serde(name = "first_order")]
impl Objective for FirstOrder {
    fn variants(
        &self,
        studied: &[usize],
        _parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        one_at_a_time(studied, &self.variations())
    }

    fn value(&self, e: &Ensemble) -> f64 {
        self.mean_square(e).sqrt()
    }

    /// `E₁²`; nothing depends directly on the errors or the coefficients
    /// (the problem adds the part through the sensitivities).
    fn surrogate(&self, e: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        gradient.errors.fill(0.0);
        gradient.coefficients.fill(0.0);
        self.mean_square(e)
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if !(self.range.is_finite() && self.range > 0.0 && self.range < 1.0) {
            return Err(ValidationError::new(
                "range",
                format!("{} must be in (0, 1)", self.range),
            ));
        }
        check_variations(&self.variations())
    }

    fn sensitivities(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_is_the_rms_of_the_linear_predictions() {
        let o = FirstOrder { range: 0.2 };
        // Two studied parameters, one joint.
        let s = [0.5, -0.25];
        let e = Ensemble {
            sensitivities: &s,
            ..Ensemble::of_errors(&[0.0; 8])
        };
        let mut sq = 0.0;
        for x in s {
            for c in [-0.2, -0.1, 0.1, 0.2] {
                sq += (c * x) * (c * x);
            }
        }
        let want = (sq / 8.0f64).sqrt();
        assert!((o.value(&e) - want).abs() < 1e-15, "{} {want}", o.value(&e));
        let (mut de, mut dc) = ([1.0; 8], [1.0; 0]);
        let s2 = o.surrogate(
            &e,
            &mut EnsembleGradient {
                errors: &mut de,
                coefficients: &mut dc,
            },
        );
        assert!((s2 - want * want).abs() < 1e-15);
        assert_eq!(de, [0.0; 8]);
    }

    #[test]
    fn without_sensitivities_the_value_is_nan_and_range_is_checked() {
        let o = FirstOrder::default();
        assert!(o.value(&Ensemble::of_errors(&[0.1])).is_nan());
        assert!(o.sensitivities());
        assert_eq!(o.variants(&[3], &[]).unwrap().len(), 4);
        for bad in [0.0, -0.1, 1.0, f64::NAN] {
            assert_eq!(
                FirstOrder { range: bad }.validate().unwrap_err().field,
                "range"
            );
        }
        assert!(o.validate().is_ok());
    }
}
