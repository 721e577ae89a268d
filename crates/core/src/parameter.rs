//! Named model parameters and the variants that perturb them.

use serde::{Deserialize, Serialize};

/// One named parameter of a plant, with its nominal value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// Name used in recipes and results, e.g. `coulomb_friction`.
    pub name: String,
    /// Short symbol for tables and figures, e.g. `μc`.
    pub symbol: String,
    /// Nominal (model) value in SI units.
    pub nominal: f64,
    /// Unit of the value, e.g. `N·m`.
    pub unit: String,
    /// Whether a study may vary it (the gear ratio, say, may not).
    pub may_vary: bool,
}

impl Parameter {
    /// A parameter with this name, symbol, nominal value, unit and
    /// permission to vary.
    pub fn new(name: &str, symbol: &str, nominal: f64, unit: &str, may_vary: bool) -> Self {
        Parameter {
            name: name.into(),
            symbol: symbol.into(),
            nominal,
            unit: unit.into(),
            may_vary,
        }
    }
}

/// One perturbed model: each listed parameter multiplied by `1 + change`.
///
/// A variant with no changes is the nominal model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// `(parameter index, relative change)` pairs; `-0.2` means −20 %.
    pub changes: Vec<(usize, f64)>,
}

impl Variant {
    /// The nominal model: no parameter changed.
    pub fn nominal() -> Self {
        Variant { changes: vec![] }
    }

    /// One parameter changed by a relative amount.
    pub fn single(index: usize, change: f64) -> Self {
        Variant {
            changes: vec![(index, change)],
        }
    }

    /// Writes this variant's parameter values, starting from `nominal`, into `out`.
    ///
    /// # Panics
    /// If `out` and `nominal` differ in length or an index is out of range.
    pub fn apply(&self, nominal: &[f64], out: &mut [f64]) {
        out.copy_from_slice(nominal);
        for &(i, c) in &self.changes {
            out[i] = nominal[i] * (1.0 + c);
        }
    }
}
