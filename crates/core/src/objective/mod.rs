//! Objectives: which variants to simulate and how to score their errors.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use crate::{Parameter, Signal, ValidationError, Variant};

mod effort;
mod expected;
mod first_order;
mod multi;
mod range;

pub use effort::EffortPenalty;
pub use expected::{Effort, Expected};
pub use first_order::FirstOrder;
pub use multi::{Design, MultiParameter, Reduction};
pub use range::RangeRms;

/// The paper's relative variations: −20 %, −10 %, +10 %, +20 %.
pub const PAPER_VARIATIONS: [f64; 4] = [-0.2, -0.1, 0.1, 0.2];

/// What one evaluation produced, as an objective sees it: every variant's
/// final error on every joint, and the command that produced them.
#[derive(Debug, Clone, Copy)]
pub struct Ensemble<'a> {
    /// Signed final-position errors `θ_rest − goal`, variant after variant
    /// and joint after joint: variant `v`, joint `j` is `errors[v · joints + j]`.
    pub errors: &'a [f64],
    /// Number of joints.
    pub joints: usize,
    /// The decision vector.
    pub z: &'a [f64],
    /// The command signal `z` gives (every channel).
    pub signal: &'a Signal,
    /// Relative sensitivities of the nominal model's rest positions,
    /// `p_i · ∂θ_rest,j/∂p_i` for each studied parameter `i` at its nominal
    /// value `p_i`, joint after joint (joint `j`, parameter `i` is
    /// `sensitivities[j · studied + i]`). Empty unless the objective asks
    /// for them ([`Objective::sensitivities`]).
    pub sensitivities: &'a [f64],
}

impl<'a> Ensemble<'a> {
    /// The errors of a one-joint plant, with no command attached (an empty
    /// signal): for tests and for objectives scored on stored errors.
    pub fn of_errors(errors: &'a [f64]) -> Self {
        static EMPTY: std::sync::OnceLock<Signal> = std::sync::OnceLock::new();
        Ensemble {
            errors,
            joints: 1,
            z: &[],
            signal: EMPTY.get_or_init(Signal::empty),
            sensitivities: &[],
        }
    }

    /// Number of variants.
    pub fn variants(&self) -> usize {
        self.errors.len() / self.joints.max(1)
    }
}

/// Where [`Objective::surrogate`] writes its derivatives. Both slices come
/// zeroed.
#[derive(Debug)]
pub struct EnsembleGradient<'a> {
    /// ∂surrogate/∂errors, laid out as [`Ensemble::errors`].
    pub errors: &'a mut [f64],
    /// ∂surrogate/∂signal coefficients held directly by the command (a
    /// penalty on effort, say), laid out as [`Signal::coefficients`].
    pub coefficients: &'a mut [f64],
}

/// Scores an [`Ensemble`]: the final-position errors of a set of parameter
/// variants, and the command if it cares.
///
/// The reported [`Objective::value`] is what tables show (eq. 5's E for
/// [`Rms`]); solvers work on [`Objective::surrogate`], an increasing function
/// of it that is smoother (E² for RMS: same optimum, no kink at zero).
///
/// An implementation derives `Clone` (which gives the `DynClone`
/// supertrait), so a `Box<dyn Objective>` clones without serialising.
///
/// # Who calls it
///
/// - When a recipe loads: [`Objective::validate`], then (for a `min_max`
///   study) [`Objective::validate_joints`] with the plant's joint count, and
///   [`Objective::variants`] for every group of parameters varied together,
///   to check that the objective accepts it.
/// - [`Problem::new`](crate::Problem::new), once per case: `validate`,
///   `validate_joints`, then [`Objective::variants`] once with the indices
///   of the studied parameters; the problem keeps that list
///   ([`Problem::variants`](crate::Problem::variants)) and simulates it on
///   every evaluation. An empty list is refused.
/// - Every [`Problem::evaluate`](crate::Problem::evaluate) and
///   [`Problem::evaluate_with_gradient`](crate::Problem::evaluate_with_gradient),
///   after all simulations: [`Objective::surrogate`] (the derivatives are
///   always asked for, into zeroed buffers), then [`Objective::value`], both
///   on the same [`Ensemble`] of the variants' errors (the nominal model is
///   not in it; it enters through the constraints). The problem chains
///   [`EnsembleGradient::errors`] with the plant's derivatives and adds
///   [`EnsembleGradient::coefficients`] directly.
///
/// Solvers minimise `±surrogate` ([`Direction::sign`](crate::Direction::sign));
/// results and tables report `value`.
///
/// # Example
///
/// ```
/// use equifinal_core::{Ensemble, EnsembleGradient, Objective, Parameter, Rms};
/// let rms = Rms::default(); // the paper's −20 %, −10 %, +10 %, +20 %
/// let params = [Parameter::new("inertia", "J", 1.0, "kg·m²", true)];
/// assert_eq!(rms.variants(&[0], &params).unwrap().len(), 4);
///
/// let errors = [0.3, -0.1, 0.1, -0.3];
/// let ensemble = Ensemble::of_errors(&errors);
/// let (mut de, mut dc) = ([0.0; 4], [0.0; 0]);
/// let mut grad = EnsembleGradient { errors: &mut de, coefficients: &mut dc };
/// let e2 = rms.surrogate(&ensemble, &mut grad);
/// assert!((rms.value(&ensemble) - e2.sqrt()).abs() < 1e-15); // E and E²
/// assert!((de[0] - 2.0 * 0.3 / 4.0).abs() < 1e-15);
/// ```
#[typetag::serde(tag = "type")]
pub trait Objective: Debug + Send + Sync + dyn_clone::DynClone {
    /// The variants to simulate when the parameters with these indices are
    /// under study. The nominal model is not among them.
    fn variants(&self, studied: &[usize], parameters: &[Parameter])
    -> Result<Vec<Variant>, String>;
    /// The reported value.
    fn value(&self, ensemble: &Ensemble) -> f64;
    /// The surrogate value, writing its derivatives into `gradient`.
    fn surrogate(&self, ensemble: &Ensemble, gradient: &mut EnsembleGradient) -> f64;
    /// Checks every setting; the error names the field and gives its value.
    fn validate(&self) -> Result<(), ValidationError>;
    /// Checks the settings that depend on the plant's number of joints
    /// (per-joint weights, say); by default there are none.
    fn validate_joints(&self, joints: usize) -> Result<(), ValidationError> {
        let _ = joints;
        Ok(())
    }
    /// The continuous range of relative changes `(low, high)` this
    /// objective stands for, where it is not the span of its variants (a
    /// quadrature's nodes lie inside its range); `None` by default. The
    /// `range` report of a case ([`crate::range`]) covers it.
    fn continuous_range(&self) -> Option<(f64, f64)> {
        None
    }
    /// Whether the objective scores the nominal model's parameter
    /// sensitivities ([`Ensemble::sensitivities`]); by default it does not
    /// and the problem computes none.
    fn sensitivities(&self) -> bool {
        false
    }
}

// `Box<dyn Objective>: Clone`, through each type's own `Clone`.
dyn_clone::clone_trait_object!(Objective);

/// Per-joint weights of an error: empty means every joint weighs 1.
fn check_weights(weights: &[f64], joints: usize) -> Result<(), ValidationError> {
    if weights.is_empty() {
        return Ok(());
    }
    if weights.len() != joints {
        return Err(ValidationError::new(
            "joint_weights",
            format!("{weights:?} must have one weight per joint ({joints})"),
        ));
    }
    for (j, &w) in weights.iter().enumerate() {
        if !(w.is_finite() && w >= 0.0) {
            return Err(ValidationError::new(
                format!("joint_weights[{j}]"),
                format!("{w} must be finite and ≥ 0"),
            ));
        }
    }
    if weights.iter().all(|&w| w == 0.0) {
        return Err(ValidationError::new("joint_weights", "must not all be 0"));
    }
    Ok(())
}

/// Mean of `w_j e²` over all (variant, joint) entries, normalised so that
/// equal weights give the plain mean square; writes its gradient if asked.
#[inline(always)]
fn weighted_mean_square(e: &Ensemble, weights: &[f64], gradient: Option<&mut [f64]>) -> f64 {
    let errors = e.errors;
    if weights.is_empty() {
        // The paper's eq. 5 squared, summed in this exact order (results
        // depend on it bit for bit).
        let n = errors.len() as f64;
        if let Some(g) = gradient {
            for (g, e) in g.iter_mut().zip(errors) {
                *g = 2.0 * e / n;
            }
        }
        return errors.iter().map(|e| e * e).sum::<f64>() / n;
    }
    let total: f64 = weights.iter().sum();
    let n = e.variants() as f64 * total;
    let w = |i: usize| weights[i % e.joints];
    if let Some(g) = gradient {
        for (i, (g, x)) in g.iter_mut().zip(errors).enumerate() {
            *g = 2.0 * w(i) * x / n;
        }
    }
    errors
        .iter()
        .enumerate()
        .map(|(i, x)| w(i) * x * x)
        .sum::<f64>()
        / n
}

fn check_variations(variations: &[f64]) -> Result<(), ValidationError> {
    if variations.is_empty() {
        return Err(ValidationError::new("variations", "must not be empty"));
    }
    for (i, &v) in variations.iter().enumerate() {
        if !(v.is_finite() && v > -1.0 && v != 0.0) {
            return Err(ValidationError::new(
                format!("variations[{i}]"),
                format!("{v} must be finite, > -1 and not 0"),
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

/// Root mean square of the final-position errors (paper eq. 5) over every
/// variant and joint, each studied parameter varied on its own by each of
/// `variations`.
///
/// With `joint_weights` `w`, `E = sqrt(Σ_v Σ_j w_j ε_vj² / (V Σ_j w_j))`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rms {
    /// Relative variations (default the paper's −20 %, −10 %, +10 %, +20 %).
    pub variations: Vec<f64>,
    /// One weight per joint (default: empty, every joint weighs 1).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joint_weights: Vec<f64>,
}

impl Default for Rms {
    fn default() -> Self {
        Rms {
            variations: PAPER_VARIATIONS.to_vec(),
            joint_weights: vec![],
        }
    }
}

crate::register!(objective "rms");

#[typetag::serde(name = "rms")]
impl Objective for Rms {
    fn variants(
        &self,
        studied: &[usize],
        _parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        one_at_a_time(studied, &self.variations)
    }

    fn value(&self, e: &Ensemble) -> f64 {
        weighted_mean_square(e, &self.joint_weights, None).sqrt()
    }

    fn surrogate(&self, e: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        weighted_mean_square(e, &self.joint_weights, Some(gradient.errors))
    }

    fn validate(&self) -> Result<(), ValidationError> {
        check_variations(&self.variations)
    }

    fn validate_joints(&self, joints: usize) -> Result<(), ValidationError> {
        check_weights(&self.joint_weights, joints)
    }
}

/// The largest weighted final-position error `max w_j |ε_vj|` over every
/// variant and joint, each studied parameter varied on its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorstCase {
    /// Relative variations (default the paper's −20 %, −10 %, +10 %, +20 %).
    pub variations: Vec<f64>,
    /// One weight per joint (default: empty, every joint weighs 1).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joint_weights: Vec<f64>,
}

impl Default for WorstCase {
    fn default() -> Self {
        WorstCase {
            variations: PAPER_VARIATIONS.to_vec(),
            joint_weights: vec![],
        }
    }
}

/// The entry of largest weighted magnitude: `(index, weight · error)`.
fn largest(e: &Ensemble, weights: &[f64]) -> (usize, f64, f64) {
    let w = |i: usize| {
        if weights.is_empty() {
            1.0
        } else {
            weights[i % e.joints]
        }
    };
    e.errors
        .iter()
        .enumerate()
        .fold((0, 0.0, 1.0), |(bi, be, bw), (i, &x)| {
            let wx = w(i) * x;
            if wx.abs() > f64::abs(be) {
                (i, wx, w(i))
            } else {
                (bi, be, bw)
            }
        })
}

crate::register!(objective "worst_case");

#[typetag::serde(name = "worst_case")]
impl Objective for WorstCase {
    fn variants(
        &self,
        studied: &[usize],
        _parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        one_at_a_time(studied, &self.variations)
    }

    fn value(&self, e: &Ensemble) -> f64 {
        largest(e, &self.joint_weights).1.abs()
    }

    /// `max (w_j ε_vj)²`, with the gradient of the largest term (a
    /// subgradient at ties).
    fn surrogate(&self, e: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        gradient.errors.fill(0.0);
        let (i, wx, w) = largest(e, &self.joint_weights);
        if !e.errors.is_empty() {
            gradient.errors[i] = 2.0 * wx * w;
        }
        wx * wx
    }

    fn validate(&self) -> Result<(), ValidationError> {
        check_variations(&self.variations)
    }

    fn validate_joints(&self, joints: usize) -> Result<(), ValidationError> {
        check_weights(&self.joint_weights, joints)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grad<'a>(errors: &'a mut [f64]) -> EnsembleGradient<'a> {
        EnsembleGradient {
            errors,
            coefficients: &mut [],
        }
    }

    #[test]
    fn rms_is_eq5() {
        let o = Rms::default();
        let e = [0.1, -0.2, 0.3, -0.4];
        let want = ((0.01 + 0.04 + 0.09 + 0.16) / 4.0f64).sqrt();
        let en = Ensemble::of_errors(&e);
        assert!((o.value(&en) - want).abs() < 1e-15);
        let mut g = [0.0; 4];
        let s = o.surrogate(&en, &mut grad(&mut g));
        assert!((s - want * want).abs() < 1e-15);
        assert!((g[1] - (-0.1)).abs() < 1e-15);
    }

    #[test]
    fn worst_case_takes_largest_magnitude() {
        let o = WorstCase::default();
        let e = [0.1, -0.5, 0.3];
        let en = Ensemble::of_errors(&e);
        assert_eq!(o.value(&en), 0.5);
        let mut g = [0.0; 3];
        assert!((o.surrogate(&en, &mut grad(&mut g)) - 0.25).abs() < 1e-15);
        assert_eq!(g, [0.0, -1.0, 0.0]);
    }

    /// Two variants of a two-joint plant, weighted 1 and 3.
    fn two_joints(errors: &[f64]) -> Ensemble<'_> {
        Ensemble {
            joints: 2,
            ..Ensemble::of_errors(errors)
        }
    }

    #[test]
    fn joint_weights_weigh_each_joint_and_gradients_match_differences() {
        let e = [0.1, -0.2, 0.3, 0.05];
        let rms = Rms {
            joint_weights: vec![1.0, 3.0],
            ..Rms::default()
        };
        let want = ((0.01 + 3.0 * 0.04 + 0.09 + 3.0 * 0.0025) / (2.0 * 4.0f64)).sqrt();
        assert!((rms.value(&two_joints(&e)) - want).abs() < 1e-15);
        let worst = WorstCase {
            joint_weights: vec![1.0, 3.0],
            ..WorstCase::default()
        };
        assert!((worst.value(&two_joints(&e)) - 0.6).abs() < 1e-15);
        for o in [&rms as &dyn Objective, &worst] {
            let mut g = [0.0; 4];
            o.surrogate(&two_joints(&e), &mut grad(&mut g));
            for i in 0..4 {
                let h = 1e-6;
                let (mut up, mut dn) = (e, e);
                up[i] += h;
                dn[i] -= h;
                let f = |x: &[f64]| o.surrogate(&two_joints(x), &mut grad(&mut [0.0; 4]));
                let fd = (f(&up) - f(&dn)) / (2.0 * h);
                assert!(
                    (g[i] - fd).abs() < 1e-8,
                    "{o:?} entry {i}: {} vs {fd}",
                    g[i]
                );
            }
        }
        assert!(rms.validate_joints(2).is_ok());
        assert!(rms.validate_joints(3).is_err());
    }

    #[test]
    fn unweighted_rms_is_the_plain_mean_square_bit_for_bit() {
        let e = [0.123, -0.456, 0.789, 1e-3];
        let plain = e.iter().map(|e| e * e).sum::<f64>() / 4.0;
        assert_eq!(
            Rms::default().surrogate(&Ensemble::of_errors(&e), &mut grad(&mut [0.0; 4])),
            plain
        );
    }

    #[test]
    fn variations_are_validated() {
        assert!(
            Rms {
                variations: vec![0.0],
                ..Rms::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            Rms {
                variations: vec![-1.0],
                ..Rms::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            Rms {
                variations: vec![f64::NAN],
                ..Rms::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            Rms {
                variations: vec![],
                ..Rms::default()
            }
            .validate()
            .is_err()
        );
        assert!(Rms::default().validate().is_ok());
    }

    #[test]
    fn one_parameter_gives_one_variant_per_variation() {
        let v = Rms::default().variants(&[2], &[]).unwrap();
        assert_eq!(v.len(), 4);
        assert_eq!(v[0], Variant::single(2, -0.2));
    }
}
