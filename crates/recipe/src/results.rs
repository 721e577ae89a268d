//! The results file: everything a run produced, with the recipe that made it.

use std::path::Path;

use equifinal_core::{Direction, Status};
use serde::{Deserialize, Serialize};

use crate::{RecipeError, Reference};

/// Version of the results format written by this crate.
pub const FORMAT: u32 = 1;

/// A whole run: the recipe (verbatim), and per case the best command found.
///
/// Everything but [`Results::timing`] and the `wall_time_s` of each case is
/// a pure function of the recipe text and the crate version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Results {
    /// Results format version ([`FORMAT`]).
    pub format: u32,
    /// Version of equifinal that wrote the file.
    pub equifinal_version: String,
    /// The recipe's name.
    pub recipe_name: String,
    /// The recipe file as given on the command line.
    pub recipe_file: String,
    /// The recipe's text, verbatim.
    pub recipe_text: String,
    /// The recipe's seed.
    pub seed: u64,
    /// Which share of the cases this file holds, if the run was sharded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// One entry per case, in canonical order.
    pub cases: Vec<CaseResult>,
    /// One row per parameter group: E minimised, E maximised, f (empty for sweeps).
    pub table: Vec<TableRow>,
    /// The table at every point of a sweep.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepTable>,
    /// How long it took and on how many threads (varies run to run).
    pub timing: Timing,
}

/// The outcome of one case: a parameter group driven in one direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseResult {
    /// `label/direction`, after `field=value/` in a sweep.
    pub name: String,
    /// The swept field's value, in a sweep.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep_value: Option<f64>,
    /// The varied parameters.
    pub parameters: Vec<String>,
    /// Minimise or maximise.
    pub direction: Direction,
    /// The best decision vector found.
    pub z: Vec<f64>,
    /// The objective (e.g. eq. 5's E) at `z`, rad.
    pub objective: f64,
    /// Whether `z` meets the nominal constraints within
    /// `search.feasibility_tolerance`; if not, the task is out of reach
    /// (or the solver failed) and `objective` means little.
    pub feasible: bool,
    /// Final position of every variant after the run-out, rad.
    pub variants: Vec<VariantResult>,
    /// The nominal model at `z`.
    pub nominal: NominalResult,
    /// The multi-start's statistics.
    pub solver: SolverStats,
    /// Wall time of this case, s (varies run to run).
    pub wall_time_s: f64,
}

/// One parameter variant's final state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantResult {
    /// `(parameter, relative change)` pairs, e.g. `[["coulomb_friction", -0.2]]`.
    pub changes: Vec<(String, f64)>,
    /// Position at rest after the run-out, rad.
    pub final_position: f64,
    /// Time the arm came to rest, s.
    pub rest_time: f64,
}

/// The nominal motion's end state and constraint residuals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalResult {
    /// Position at `t_f`, rad.
    pub position: f64,
    /// Speed at `t_f`, rad/s.
    pub speed: f64,
    /// `max(|θ(t_f) − goal|, |ω(t_f)|)` of the true motion.
    pub max_residual: f64,
}

/// Statistics of a multi-start run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverStats {
    /// Index of the start that gave the best point.
    pub best_start: usize,
    /// Evaluations summed over starts.
    pub evaluations: usize,
    /// Gradient evaluations summed over starts.
    pub gradient_evaluations: usize,
    /// Every start's outcome.
    pub starts: Vec<StartStats>,
}

/// One start's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartStats {
    /// How the start ended.
    pub status: Status,
    /// The value its solver minimised (the signed surrogate; `null` if no
    /// point could be evaluated).
    #[serde(with = "nullable")]
    pub f: f64,
    /// Its largest nominal residual (`null` if none could be evaluated).
    #[serde(with = "nullable")]
    pub max_residual: f64,
    /// Iterations.
    pub iterations: usize,
    /// Evaluations.
    pub evaluations: usize,
    /// Gradient evaluations.
    pub gradient_evaluations: usize,
}

/// One row of the summary table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableRow {
    /// The parameter group's label.
    pub parameter: String,
    /// Minimised objective, if the study minimised.
    pub e_min: Option<f64>,
    /// Maximised objective, if the study maximised.
    pub e_max: Option<f64>,
    /// Factor of improvement `1 − e_min/e_max` (paper eq. 10), when both
    /// exist and are feasible.
    pub f: Option<f64>,
    /// Whether every case of this row found a feasible command.
    pub feasible: bool,
    /// The recipe's reference values for this group.
    pub reference: Option<Reference>,
}

/// A share of a run's cases: those whose canonical index `i` has
/// `i % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// This shard, `0 ≤ index < count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// Parses `K/N` with `0 ≤ K < N`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("shard {s:?} must be K/N with 0 <= K < N, e.g. 0/4");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// The summary table at every value of a swept field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepTable {
    /// The swept field's path.
    pub field: String,
    /// One row set per value, in sweep order.
    pub points: Vec<SweepRow>,
}

/// The summary table at one value of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepRow {
    /// The value.
    pub value: f64,
    /// The value as written in the recipe.
    pub text: String,
    /// E minimised, E maximised and f per parameter group.
    pub table: Vec<TableRow>,
}

/// Run-dependent numbers, kept apart so the rest of the file is reproducible.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Wall time of the whole run, s.
    pub total_wall_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

impl Results {
    /// Writes the results as pretty JSON, atomically: a temporary file in the
    /// same directory, then a rename.
    ///
    /// # Errors
    /// If the directory or file cannot be written.
    pub fn write_atomic(&self, path: &Path) -> Result<(), RecipeError> {
        let io = |source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string_pretty(self).expect("results serialise") + "\n";
        equifinal_core::fs::write_atomic(path, text.as_bytes()).map_err(io)
    }

    /// Reads a results file.
    ///
    /// # Errors
    /// If it cannot be read or is not a results file of this format.
    pub fn read(path: &Path) -> Result<Self, RecipeError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let r: Results = serde_json::from_str(&text).map_err(|e| RecipeError::Results {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        if r.format != FORMAT {
            return Err(RecipeError::Results {
                path: path.to_path_buf(),
                message: format!("format {} is not the supported {FORMAT}", r.format),
            });
        }
        Ok(r)
    }

    /// The case with this name.
    pub fn case(&self, name: &str) -> Option<&CaseResult> {
        self.cases.iter().find(|c| c.name == name)
    }
}

/// JSON has no NaN or infinity: write them as `null`, read `null` as NaN.
mod nullable {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}
