//! Sweeps: one numeric field of the recipe over a list of values, the whole
//! study at each value.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::{LoadedRecipe, RecipeError};

/// Runs the study once per value of one numeric recipe field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// Dotted path of the field, e.g. `task.stroke_time` or
    /// `parameterisation.segments`.
    pub field: String,
    /// The values it takes, in order (integers for integer fields).
    pub values: Vec<toml::Value>,
    /// Continue each case from the sweep's earlier points (default
    /// `false`): for a field of the parameterisation (`segments`, say), a
    /// case's start 0 is the best earlier result of the same case that its
    /// parameterisation expresses exactly (10 set points within 20 or 30),
    /// instead of the default guess. A finer search then starts where a
    /// coarser one ended, and since the search keeps the best point it
    /// sees, its E is no worse than the coarser one's. The cases of one
    /// parameter group run in the order of `values`, so put coarser values
    /// first; a continued sweep cannot be sharded.
    #[serde(default)]
    pub continuation: bool,
}

/// One value of a sweep, as written in case names.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// Index in `values`.
    pub index: usize,
    /// The field's path.
    pub field: String,
    /// The value as a number.
    pub value: f64,
    /// The value as written in TOML.
    pub text: String,
}

impl fmt::Display for SweepPoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.field, self.text)
    }
}

/// `value` as an `f64`, if it is a finite number.
fn number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(x) if x.is_finite() => Some(*x),
        _ => None,
    }
}

impl LoadedRecipe {
    /// The sweep's points, or none without a sweep.
    pub fn sweep_points(&self) -> Vec<SweepPoint> {
        let Some(s) = &self.recipe.sweep else {
            return vec![];
        };
        s.values
            .iter()
            .enumerate()
            .map(|(index, v)| SweepPoint {
                index,
                field: s.field.clone(),
                value: number(v).unwrap_or(f64::NAN),
                text: v.to_string(),
            })
            .collect()
    }

    /// The recipe at one sweep point: the same text with the field set to
    /// the point's value and the sweep removed, parsed and validated.
    ///
    /// # Errors
    /// If the field path does not lead into a table, or the recipe with this
    /// value is invalid (the message names the sweep point).
    pub fn at_point(&self, index: usize) -> Result<LoadedRecipe, RecipeError> {
        let sweep = self
            .recipe
            .sweep
            .as_ref()
            .ok_or_else(|| self.sweep_error("no sweep", index))?;
        let value = sweep
            .values
            .get(index)
            .ok_or_else(|| self.sweep_error("no such point", index))?;
        let mut doc: toml::Table = toml::from_str(&self.text).map_err(|e| RecipeError::Parse {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        doc.remove("sweep");
        let mut parts: Vec<&str> = sweep.field.split('.').collect();
        let last = parts.pop().unwrap_or_default();
        let mut table = &mut doc;
        for part in parts {
            let entry = table
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = entry.as_table_mut().ok_or_else(|| RecipeError::Invalid {
                path: self.path.clone(),
                field: "sweep.field".into(),
                message: format!("`{}`: `{part}` is not a table", sweep.field),
            })?;
        }
        table.insert(last.to_string(), value.clone());
        let text = toml::to_string(&doc).expect("a TOML table serialises");
        LoadedRecipe::from_text(&self.path, text).map_err(|e| match e {
            RecipeError::Invalid {
                path,
                field,
                message,
            } => RecipeError::Invalid {
                path,
                field: format!("{field} (at sweep {}={value})", sweep.field),
                message,
            },
            RecipeError::Parse { path, message } => RecipeError::Parse {
                path,
                message: format!("at sweep {}={value}: {message}", sweep.field),
            },
            other => other,
        })
    }

    fn sweep_error(&self, message: &str, index: usize) -> RecipeError {
        RecipeError::Invalid {
            path: self.path.clone(),
            field: format!("sweep.values[{index}]"),
            message: message.into(),
        }
    }

    /// Checks the sweep: a dotted field, finite numeric values, and a valid
    /// recipe at every point.
    pub(crate) fn validate_sweep(&self) -> Result<(), RecipeError> {
        let Some(s) = &self.recipe.sweep else {
            return Ok(());
        };
        if s.field.is_empty()
            || s.field.split('.').any(str::is_empty)
            || s.field.starts_with("sweep")
        {
            return Err(RecipeError::Invalid {
                path: self.path.clone(),
                field: "sweep.field".into(),
                message: format!(
                    "{:?} must be a dotted path such as task.stroke_time",
                    s.field
                ),
            });
        }
        if s.values.is_empty() {
            return Err(self.sweep_error("sweep.values is empty", 0));
        }
        if s.continuation && !s.field.starts_with("parameterisation.") {
            return Err(RecipeError::Invalid {
                path: self.path.clone(),
                field: "sweep.continuation".into(),
                message: format!(
                    "continues each case from a coarser command, so the swept field must be the parameterisation's (parameterisation.segments, say), not `{}`",
                    s.field
                ),
            });
        }
        for (i, v) in s.values.iter().enumerate() {
            if number(v).is_none() {
                return Err(RecipeError::Invalid {
                    path: self.path.clone(),
                    field: format!("sweep.values[{i}]"),
                    message: format!("{v} must be a finite number"),
                });
            }
        }
        for i in 0..s.values.len() {
            self.at_point(i)?;
        }
        Ok(())
    }
}
