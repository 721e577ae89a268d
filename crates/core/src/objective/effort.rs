//! A command-aware objective: another objective plus a penalty on effort.

use serde::{Deserialize, Serialize};

use super::{Ensemble, EnsembleGradient, Objective};
use crate::{Parameter, Signal, ValidationError, Variant};

/// Another objective plus `weight` times the command's effort
/// `Q = Σ_j ∫₀^{t_f} u_j(t)² dt` (A²·s for a current drive): among commands
/// that are about as robust, it prefers the gentler one.
///
/// The solver drives `inner.surrogate + weight · Q`, with its exact
/// gradient; [`Objective::value`] reports the inner objective alone (E for
/// RMS), so tables stay comparable, and the effort is a pure function of the
/// stored command.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffortPenalty {
    /// Weight on the effort, in the surrogate's unit per unit of `Q`.
    pub weight: f64,
    /// The objective whose variants are simulated and whose errors are scored.
    pub inner: Box<dyn Objective>,
}

impl EffortPenalty {
    /// `Q` of a signal, writing `∂Q/∂coefficients` into `gradient` if given.
    pub fn effort(signal: &Signal, mut gradient: Option<&mut [f64]>) -> f64 {
        let order = signal.order;
        let pieces = signal.pieces();
        let mut q = 0.0;
        for j in 0..signal.channels {
            for k in 0..pieces {
                let h = signal.breaks[k + 1] - signal.breaks[k];
                let c = signal.channel_piece(j, k);
                let at = (j * pieces + k) * order;
                // ∫₀ʰ (Σ c_m τ^m)² dτ = Σ_{m,n} c_m c_n h^{m+n+1}/(m+n+1).
                for m in 0..order {
                    let mut dm = 0.0;
                    for (n, &cn) in c.iter().enumerate() {
                        let p = (m + n + 1) as i32;
                        dm += cn * h.powi(p) / p as f64;
                    }
                    q += c[m] * dm;
                    if let Some(g) = gradient.as_deref_mut() {
                        g[at + m] += 2.0 * dm;
                    }
                }
            }
        }
        q
    }
}

crate::register!(objective "effort_penalty");

#[typetag::serde(name = "effort_penalty")]
impl Objective for EffortPenalty {
    fn variants(
        &self,
        studied: &[usize],
        parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        self.inner.variants(studied, parameters)
    }

    fn value(&self, e: &Ensemble) -> f64 {
        self.inner.value(e)
    }

    fn surrogate(&self, e: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        let inner = self.inner.surrogate(e, gradient);
        let mut dq = vec![0.0; gradient.coefficients.len()];
        let q = Self::effort(e.signal, Some(&mut dq));
        for (g, d) in gradient.coefficients.iter_mut().zip(dq) {
            *g += self.weight * d;
        }
        inner + self.weight * q
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if !(self.weight.is_finite() && self.weight >= 0.0) {
            return Err(ValidationError::new(
                "weight",
                format!("{} must be finite and ≥ 0", self.weight),
            ));
        }
        self.inner.validate().map_err(|e| e.within("inner"))
    }

    fn validate_joints(&self, joints: usize) -> Result<(), ValidationError> {
        self.inner
            .validate_joints(joints)
            .map_err(|e| e.within("inner"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Joints, Rms};

    fn spline_like() -> Signal {
        Signal {
            breaks: vec![0.0, 0.4, 1.0],
            order: 3,
            channels: 2,
            coefficients: vec![
                1.0, -2.0, 0.5, 0.3, 0.0, 1.0, -1.0, 0.2, 0.0, 2.0, 0.1, -0.4,
            ],
            hold: Joints::from([0.0, 0.0]),
        }
    }

    #[test]
    fn effort_is_the_integral_of_the_squared_command() {
        let s = spline_like();
        let q = EffortPenalty::effort(&s, None);
        let n = 200_000;
        let dt = 1.0 / n as f64;
        let numeric: f64 = (0..n)
            .map(|i| {
                let t = (i as f64 + 0.5) * dt;
                (s.channel_value(0, t).powi(2) + s.channel_value(1, t).powi(2)) * dt
            })
            .sum();
        assert!((q - numeric).abs() < 1e-8, "{q} vs {numeric}");
        let pc = Signal::piecewise_constant(1.0, &[1.0, -2.0]);
        assert!((EffortPenalty::effort(&pc, None) - 2.5).abs() < 1e-15);
    }

    #[test]
    fn effort_gradient_matches_central_differences() {
        let s = spline_like();
        let mut g = vec![0.0; s.coefficients.len()];
        EffortPenalty::effort(&s, Some(&mut g));
        for (i, &exact) in g.iter().enumerate() {
            let h = 1e-6;
            let (mut up, mut dn) = (s.clone(), s.clone());
            up.coefficients[i] += h;
            dn.coefficients[i] -= h;
            let fd =
                (EffortPenalty::effort(&up, None) - EffortPenalty::effort(&dn, None)) / (2.0 * h);
            assert!(
                (exact - fd).abs() < 1e-7,
                "coefficient {i}: {exact} vs {fd}"
            );
        }
    }

    #[test]
    fn the_penalty_adds_to_the_surrogate_but_not_to_the_value() {
        let o = EffortPenalty {
            weight: 0.5,
            inner: Box::new(Rms::default()),
        };
        let s = Signal::piecewise_constant(1.0, &[1.0, -1.0]);
        let errors = [0.1, -0.1];
        let e = Ensemble {
            signal: &s,
            ..Ensemble::of_errors(&errors)
        };
        let (mut ge, mut gc) = ([0.0; 2], [0.0; 2]);
        let v = o.surrogate(
            &e,
            &mut EnsembleGradient {
                errors: &mut ge,
                coefficients: &mut gc,
            },
        );
        assert!((v - (0.01 + 0.5 * 1.0)).abs() < 1e-15);
        assert!((o.value(&e) - 0.1).abs() < 1e-15);
        assert_eq!(gc, [0.5, -0.5]);
        assert!(o.validate().is_ok());
        let bad = EffortPenalty {
            weight: -1.0,
            inner: Box::new(Rms::default()),
        };
        assert_eq!(bad.validate().unwrap_err().field, "weight");
    }
}
