//! The RMS error over the whole range of a parameter, not at a few samples.

use serde::{Deserialize, Serialize};

use super::{Ensemble, EnsembleGradient, Objective, check_weights, one_at_a_time};
use crate::parameter::{Parameter, Variant};
use crate::validation::ValidationError;

/// The 3-point Gauss–Legendre rule on `[−1, 1]`: nodes and weights.
const GAUSS3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];

/// The RMS final-position error over the continuous range `[low, high]` of
/// relative changes of each studied parameter (varied on its own), by
/// composite 3-point Gauss–Legendre quadrature on `panels` equal panels:
///
/// ```text
/// E = sqrt( Σ_v w_v Σ_j ω_j ε_vj² / (Σ_v w_v · Σ_j ω_j) )
/// ```
///
/// with `w_v` the quadrature weights and `ω_j` the joint weights (1 by
/// default). Where [`super::Rms`] scores the paper's four samples, this
/// scores the whole range, which the samples leave free between them; the
/// `range` report of a `min_max` case measures the same quantity by
/// adaptive quadrature (equal to it when the quadrature here is exact).
///
/// ```toml
/// [objective]
/// type = "range_rms"
/// low = -0.2     # default
/// high = 0.2     # default
/// panels = 8     # default: 24 models per parameter
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RangeRms {
    /// Lowest relative change (default −0.2).
    pub low: f64,
    /// Highest relative change (default +0.2).
    pub high: f64,
    /// Equal panels of the composite rule (default 8; 3 models each).
    pub panels: usize,
    /// One weight per joint (default: empty, every joint weighs 1).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub joint_weights: Vec<f64>,
}

impl Default for RangeRms {
    fn default() -> Self {
        RangeRms {
            low: -0.2,
            high: 0.2,
            panels: 8,
            joint_weights: vec![],
        }
    }
}

impl RangeRms {
    /// The quadrature's nodes (relative changes) and weights (summing to 1).
    pub fn nodes(&self) -> Vec<(f64, f64)> {
        let h = (self.high - self.low) / self.panels as f64;
        (0..self.panels)
            .flat_map(|k| {
                let mid = self.low + (k as f64 + 0.5) * h;
                GAUSS3
                    .iter()
                    .map(move |&(x, w)| (mid + 0.5 * h * x, w / (2.0 * self.panels as f64)))
            })
            .collect()
    }

    /// Weighted mean square over variants and joints, with its gradient.
    fn mean_square(&self, e: &Ensemble, gradient: Option<&mut [f64]>) -> f64 {
        let nodes = self.nodes();
        let per_parameter = nodes.len();
        let joint_w = |j: usize| self.joint_weights.get(j).copied().unwrap_or(1.0);
        let total_joint: f64 = (0..e.joints).map(joint_w).sum();
        let parameters = (e.variants() / per_parameter).max(1) as f64;
        let scale = 1.0 / (parameters * total_joint);
        let weight = |i: usize| {
            let (v, j) = (i / e.joints, i % e.joints);
            nodes[v % per_parameter].1 * joint_w(j) * scale
        };
        if let Some(g) = gradient {
            for (i, (g, x)) in g.iter_mut().zip(e.errors).enumerate() {
                *g = 2.0 * weight(i) * x;
            }
        }
        e.errors
            .iter()
            .enumerate()
            .map(|(i, x)| weight(i) * x * x)
            .sum()
    }
}

crate::register!(objective "range_rms");

#[typetag::serde(name = "range_rms")]
impl Objective for RangeRms {
    fn variants(
        &self,
        studied: &[usize],
        _parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        let changes: Vec<f64> = self.nodes().iter().map(|n| n.0).collect();
        one_at_a_time(studied, &changes)
    }

    fn value(&self, e: &Ensemble) -> f64 {
        self.mean_square(e, None).sqrt()
    }

    fn surrogate(&self, e: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        self.mean_square(e, Some(gradient.errors))
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if !(self.low.is_finite() && self.low > -1.0) {
            return Err(ValidationError::new(
                "low",
                format!("{} must be finite and > -1", self.low),
            ));
        }
        if !(self.high.is_finite() && self.high > self.low) {
            return Err(ValidationError::new(
                "high",
                format!("{} must be finite and above low ({})", self.high, self.low),
            ));
        }
        if !(1..=1000).contains(&self.panels) {
            return Err(ValidationError::new(
                "panels",
                format!("{} must be between 1 and 1000", self.panels),
            ));
        }
        Ok(())
    }

    fn validate_joints(&self, joints: usize) -> Result<(), ValidationError> {
        check_weights(&self.joint_weights, joints)
    }

    fn continuous_range(&self) -> Option<(f64, f64)> {
        Some((self.low, self.high))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_integrates_quintics_exactly_and_its_weights_sum_to_one() {
        let r = RangeRms {
            low: -0.2,
            high: 0.3,
            panels: 3,
            ..RangeRms::default()
        };
        let nodes = r.nodes();
        assert_eq!(nodes.len(), 9);
        assert!((nodes.iter().map(|n| n.1).sum::<f64>() - 1.0).abs() < 1e-15);
        // Mean of c⁵ − c² over [−0.2, 0.3].
        let f = |c: f64| c.powi(5) - c * c;
        let exact = ((0.3f64.powi(6) - 0.2f64.powi(6)) / 6.0 - (0.027 + 0.008) / 3.0) / 0.5;
        let got: f64 = nodes.iter().map(|&(c, w)| w * f(c)).sum();
        assert!((got - exact).abs() < 1e-15, "{got} vs {exact}");
    }

    #[test]
    fn value_is_the_weighted_rms_and_the_surrogate_its_square() {
        let r = RangeRms {
            panels: 1,
            ..RangeRms::default()
        };
        // One parameter, one joint: errors at the three nodes.
        let errors = [0.3, 0.0, -0.1];
        let e = Ensemble::of_errors(&errors);
        let want = ((5.0 / 18.0) * 0.09 + (5.0 / 18.0) * 0.01f64).sqrt();
        assert!((r.value(&e) - want).abs() < 1e-15);
        let (mut de, mut dc) = ([0.0; 3], [0.0; 0]);
        let mut g = EnsembleGradient {
            errors: &mut de,
            coefficients: &mut dc,
        };
        assert!((r.surrogate(&e, &mut g) - want * want).abs() < 1e-15);
        assert!((de[0] - 2.0 * (5.0 / 18.0) * 0.3).abs() < 1e-15);
    }

    #[test]
    fn bad_settings_name_their_field() {
        let bad = RangeRms {
            high: -0.3,
            ..RangeRms::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "high");
        let bad = RangeRms {
            panels: 0,
            ..RangeRms::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "panels");
    }
}
