//! Parameter distributions: how wrong the model may be, as laws of relative
//! change drawn for several parameters at once.
//!
//! A [`Distribution`] maps parameter names to a [`Law`] of the relative
//! change `c` (the parameter becomes `nominal · (1 + c)`, as in a
//! [`Variant`]). Every law is truncated to physical values: `c > −1`, so a
//! positive parameter stays positive, and within `[low, high]` where given.
//! Draws are seeded and sequential, so the same seed gives the same draws
//! on any machine and any number of threads.
//!
//! ```
//! use equifinal_core::distribution::{Distribution, Law};
//! use equifinal_core::Parameter;
//! let params = [
//!     Parameter::new("coulomb_friction", "μc", 0.2, "N·m", true),
//!     Parameter::new("inertia", "J", 0.01, "kg·m²", true),
//! ];
//! let d = Distribution::from([
//!     ("coulomb_friction", Law::Uniform { low: -0.2, high: 0.2 }),
//!     ("inertia", Law::Normal { sd: 0.1, low: None, high: None }),
//! ]);
//! let draws = d.draw(&params, 1000, 7).unwrap();
//! assert_eq!(draws.len(), 1000);
//! assert!(draws.iter().all(|v| v.changes.len() == 2));
//! assert!(draws.iter().all(|v| v.changes[0].1.abs() <= 0.2));
//! assert_eq!(draws, d.draw(&params, 1000, 7).unwrap()); // seeded
//! ```

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{Parameter, ValidationError, Variant};

/// Draws a truncated law may reject, per accepted draw, before the law is
/// called empty: a normal truncated to less than about 10⁻⁴ of its mass.
const MAX_REJECTIONS: usize = 10_000;

/// The law of one parameter's relative change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum Law {
    /// Uniform over `[low, high]` (e.g. `−0.2` and `0.2` for ±20 %).
    Uniform {
        /// Lowest relative change, > −1.
        low: f64,
        /// Highest relative change, ≥ `low`.
        high: f64,
    },
    /// Normal with mean 0 and standard deviation `sd`, truncated to
    /// `[low, high]` (each optional) and always to `> −1`.
    Normal {
        /// Standard deviation of the relative change, > 0.
        sd: f64,
        /// Lowest relative change kept (default: just above −1).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        low: Option<f64>,
        /// Highest relative change kept (default: none).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        high: Option<f64>,
    },
}

impl Law {
    /// Checks the law's settings; the error names the field.
    ///
    /// # Errors
    /// A non-finite value, a bound at or below −1, an empty range, or a
    /// standard deviation that is not positive.
    pub fn validate(&self) -> Result<(), ValidationError> {
        let above_minus_one = |field: &str, v: f64| {
            if v.is_finite() && v > -1.0 {
                Ok(())
            } else {
                Err(ValidationError::new(
                    field,
                    format!("{v} must be finite and > -1 (a parameter stays positive)"),
                ))
            }
        };
        match *self {
            Law::Uniform { low, high } => {
                above_minus_one("low", low)?;
                above_minus_one("high", high)?;
                if high < low {
                    return Err(ValidationError::new(
                        "high",
                        format!("{high} must be at least low = {low}"),
                    ));
                }
            }
            Law::Normal { sd, low, high } => {
                if !(sd.is_finite() && sd > 0.0) {
                    return Err(ValidationError::new(
                        "sd",
                        format!("{sd} must be finite and > 0"),
                    ));
                }
                if let Some(l) = low {
                    above_minus_one("low", l)?;
                }
                if let Some(h) = high {
                    above_minus_one("high", h)?;
                }
                let (l, h) = self.range();
                if h <= l {
                    return Err(ValidationError::new(
                        "high",
                        format!("{h} must be above low = {l}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The interval the relative change is kept in.
    pub fn range(&self) -> (f64, f64) {
        match *self {
            Law::Uniform { low, high } => (low, high),
            Law::Normal { low, high, .. } => (low.unwrap_or(-1.0), high.unwrap_or(f64::INFINITY)),
        }
    }

    /// One draw of the relative change.
    fn sample(&self, rng: &mut ChaCha8Rng) -> Option<f64> {
        match *self {
            Law::Uniform { low, high } => Some(low + (high - low) * rng.random::<f64>()),
            Law::Normal { sd, .. } => {
                let (lo, hi) = self.range();
                for _ in 0..MAX_REJECTIONS {
                    let c = sd * standard_normal(rng);
                    // `> −1` strictly: a parameter of value 0 is not physical.
                    if c >= lo && c <= hi && c > -1.0 {
                        return Some(c);
                    }
                }
                None
            }
        }
    }
}

/// A standard normal draw by the Box–Muller transform (one of its pair).
fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // 1 − U is in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Laws of relative change for several parameters, drawn together and
/// independently of each other. Written in a recipe as a table from
/// parameter name to law:
///
/// ```toml
/// [study.distribution]
/// coulomb_friction = { law = "uniform", low = -0.2, high = 0.2 }
/// inertia = { law = "normal", sd = 0.1, high = 0.3 }
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Distribution {
    /// The law of each parameter, by name.
    pub laws: BTreeMap<String, Law>,
}

impl<const N: usize> From<[(&str, Law); N]> for Distribution {
    fn from(laws: [(&str, Law); N]) -> Self {
        Distribution {
            laws: laws.into_iter().map(|(n, l)| (n.to_string(), l)).collect(),
        }
    }
}

impl Distribution {
    /// Checks every law; the error's field is the parameter's name.
    ///
    /// # Errors
    /// An empty distribution, or the first law that is invalid.
    pub fn validate(&self) -> Result<(), ValidationError> {
        if self.laws.is_empty() {
            return Err(ValidationError::whole(
                "must name at least one parameter and its law",
            ));
        }
        for (name, law) in &self.laws {
            law.validate().map_err(|e| e.within(name))?;
        }
        Ok(())
    }

    /// The parameters' indices in `parameters`, in the plant's order: the
    /// order changes are listed and drawn in.
    ///
    /// # Errors
    /// A name that is not one of `parameters`, or one that may not vary;
    /// the message lists the known names.
    pub fn indices(&self, parameters: &[Parameter]) -> Result<Vec<usize>, ValidationError> {
        for name in self.laws.keys() {
            match parameters.iter().find(|p| &p.name == name) {
                None => {
                    let known: Vec<&str> = parameters.iter().map(|p| p.name.as_str()).collect();
                    return Err(ValidationError::new(
                        name,
                        format!(
                            "is not a parameter of this plant (it has: {})",
                            known.join(", ")
                        ),
                    ));
                }
                Some(p) if !p.may_vary => {
                    return Err(ValidationError::new(
                        name,
                        "is fixed by the plant and may not vary",
                    ));
                }
                Some(_) => {}
            }
        }
        Ok(parameters
            .iter()
            .enumerate()
            .filter(|(_, p)| self.laws.contains_key(&p.name))
            .map(|(i, _)| i)
            .collect())
    }

    /// `count` seeded draws, each a [`Variant`] changing every parameter of
    /// the distribution at once (in the plant's order).
    ///
    /// # Errors
    /// As [`Distribution::indices`], or a truncated law that keeps almost
    /// none of its mass.
    pub fn draw(
        &self,
        parameters: &[Parameter],
        count: usize,
        seed: u64,
    ) -> Result<Vec<Variant>, ValidationError> {
        self.validate()?;
        let indices = self.indices(parameters)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut draws = Vec::with_capacity(count);
        for _ in 0..count {
            let mut changes = Vec::with_capacity(indices.len());
            for &i in &indices {
                let name = &parameters[i].name;
                let c = self.laws[name].sample(&mut rng).ok_or_else(|| {
                    ValidationError::new(
                        name,
                        format!(
                            "the law keeps less than 1 draw in {MAX_REJECTIONS}: widen its bounds"
                        ),
                    )
                })?;
                changes.push((i, c));
            }
            draws.push(Variant { changes });
        }
        Ok(draws)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Vec<Parameter> {
        vec![
            Parameter::new("a", "a", 1.0, "", true),
            Parameter::new("b", "b", 2.0, "", true),
            Parameter::new("fixed", "f", 3.0, "", false),
        ]
    }

    #[test]
    fn uniform_draws_fill_their_range_with_the_right_mean() {
        let d = Distribution::from([(
            "b",
            Law::Uniform {
                low: -0.4,
                high: 0.2,
            },
        )]);
        let draws = d.draw(&params(), 20_000, 1).unwrap();
        let c: Vec<f64> = draws.iter().map(|v| v.changes[0].1).collect();
        assert!(draws.iter().all(|v| v.changes[0].0 == 1));
        assert!(c.iter().all(|&x| (-0.4..=0.2).contains(&x)));
        let mean = c.iter().sum::<f64>() / c.len() as f64;
        // Standard error of the mean: 0.6/√12/√20000 ≈ 0.0012.
        assert!((mean + 0.1).abs() < 0.005, "mean {mean}");
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo < -0.399 && hi > 0.199, "{lo} {hi}");
    }

    #[test]
    fn normal_draws_have_their_sd_and_respect_truncation() {
        let free = Distribution::from([(
            "a",
            Law::Normal {
                sd: 0.1,
                low: None,
                high: None,
            },
        )]);
        let c: Vec<f64> = free
            .draw(&params(), 20_000, 2)
            .unwrap()
            .iter()
            .map(|v| v.changes[0].1)
            .collect();
        let n = c.len() as f64;
        let mean = c.iter().sum::<f64>() / n;
        let sd = (c.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(mean.abs() < 0.003, "mean {mean}");
        assert!((sd - 0.1).abs() < 0.003, "sd {sd}");
        let cut = Distribution::from([(
            "a",
            Law::Normal {
                sd: 1.0,
                low: Some(-0.5),
                high: Some(0.1),
            },
        )]);
        let c: Vec<f64> = cut
            .draw(&params(), 5000, 3)
            .unwrap()
            .iter()
            .map(|v| v.changes[0].1)
            .collect();
        assert!(c.iter().all(|&x| (-0.5..=0.1).contains(&x)));
        // A wide law is still kept above −1: the parameter stays positive.
        let wide = Distribution::from([(
            "a",
            Law::Normal {
                sd: 3.0,
                low: None,
                high: None,
            },
        )]);
        assert!(
            wide.draw(&params(), 5000, 4)
                .unwrap()
                .iter()
                .all(|v| v.changes[0].1 > -1.0)
        );
    }

    #[test]
    fn draws_are_seeded_and_in_the_plants_order() {
        let d = Distribution::from([
            (
                "b",
                Law::Uniform {
                    low: 0.0,
                    high: 0.1,
                },
            ),
            (
                "a",
                Law::Uniform {
                    low: -0.1,
                    high: 0.0,
                },
            ),
        ]);
        let x = d.draw(&params(), 10, 5).unwrap();
        assert_eq!(x, d.draw(&params(), 10, 5).unwrap());
        assert_ne!(x, d.draw(&params(), 10, 6).unwrap());
        assert!(x.iter().all(|v| v.changes[0].0 == 0 && v.changes[1].0 == 1));
    }

    #[test]
    fn bad_laws_and_names_are_refused_naming_the_field() {
        let bad = |law: Law| {
            Distribution::from([("a", law)])
                .validate()
                .unwrap_err()
                .to_string()
        };
        assert!(
            bad(Law::Uniform {
                low: -1.0,
                high: 0.0
            })
            .starts_with("a.low")
        );
        assert!(
            bad(Law::Uniform {
                low: 0.2,
                high: 0.1
            })
            .starts_with("a.high")
        );
        assert!(
            bad(Law::Normal {
                sd: 0.0,
                low: None,
                high: None
            })
            .starts_with("a.sd")
        );
        let unknown = Distribution::from([(
            "nope",
            Law::Uniform {
                low: 0.0,
                high: 0.1,
            },
        )]);
        let e = unknown.draw(&params(), 1, 0).unwrap_err().to_string();
        assert!(e.contains("nope") && e.contains("a, b, fixed"), "{e}");
        let fixed = Distribution::from([(
            "fixed",
            Law::Uniform {
                low: 0.0,
                high: 0.1,
            },
        )]);
        assert!(fixed.draw(&params(), 1, 0).is_err());
        assert!(Distribution::default().validate().is_err());
        let empty = Distribution::from([(
            "a",
            Law::Normal {
                sd: 0.01,
                low: Some(0.5),
                high: Some(0.6),
            },
        )]);
        assert!(empty.draw(&params(), 1, 0).is_err());
    }

    #[test]
    fn a_recipe_table_reads_as_a_distribution() {
        let d: Distribution = toml::from_str(
            "a = { law = \"uniform\", low = -0.2, high = 0.2 }\nb = { law = \"normal\", sd = 0.1 }",
        )
        .unwrap();
        assert_eq!(d.laws.len(), 2);
        assert!(toml::from_str::<Distribution>("a = { law = \"uniform\", lo = 0.0 }").is_err());
    }
}
