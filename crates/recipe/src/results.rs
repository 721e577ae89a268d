//! The results file: everything a run produced, with the recipe that made it.

use std::path::Path;

use equifinal_core::{Direction, Status};
use serde::{Deserialize, Serialize};

use crate::{RecipeError, Reference};

/// Version of the results format written by this crate.
///
/// Format 2 (n-joint plants) records per-joint positions, the holding
/// command, the nominal model's rest position, the plugin types the file
/// needs, and counts every simulation. Format 1 files are still read:
/// [`Results::read`] upgrades them (see [`upgrade_format1`]).
pub const FORMAT: u32 = 2;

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
    /// The plugin `type` names the recipe uses; a binary must link them to
    /// reopen this file.
    pub plugins: PluginTypes,
    /// The plant's joints: per-joint lists in the cases follow this order.
    pub joints: Vec<equifinal_core::Joint>,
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
    /// The best decision vector found (joint after joint).
    pub z: Vec<f64>,
    /// The command held after the stroke, per joint: the plant's holding
    /// command for the nominal model at the goal.
    pub holding_command: Vec<f64>,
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
    /// The error of `z` between the samples: for every parameter the
    /// objective varies on its own, the RMS and the worst case over the
    /// continuous range its samples span ([`equifinal_core::range`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub range: Vec<equifinal_core::RangeReport>,
    /// How fast the models move at `z` against the speeds the plant is
    /// trusted at ([`equifinal_core::speed_report`]; absent where the
    /// plant has no bound).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<equifinal_core::SpeedReport>,
    /// In a continued sweep (`sweep.continuation`), the earlier case whose
    /// result was this case's start 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continued_from: Option<String>,
    /// The multi-start's statistics.
    pub solver: SolverStats,
    /// Whether the search converged at `z`, measured afresh (`null` in
    /// files written before certificates).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<Certificate>,
    /// Wall time of this case, s (varies run to run).
    pub wall_time_s: f64,
}

/// One parameter variant's final state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantResult {
    /// `(parameter, relative change)` pairs, e.g. `[["coulomb_friction", -0.2]]`.
    pub changes: Vec<(String, f64)>,
    /// Position of each joint at rest after the run-out.
    pub final_position: Vec<f64>,
    /// Time the plant came to rest, s.
    pub rest_time: f64,
}

/// The nominal motion's end state, where it rests, and its constraint residuals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalResult {
    /// Position of each joint at `t_f`.
    pub position: Vec<f64>,
    /// Speed of each joint at `t_f`.
    pub speed: Vec<f64>,
    /// Where each joint of the nominal model comes to rest under the holding
    /// command (`null` in files converted from format 1, which did not record it).
    pub rest_position: Option<Vec<f64>>,
    /// When the nominal model comes to rest, s (`null` as `rest_position`).
    pub rest_time: Option<f64>,
    /// The largest `|θ_j(t_f) − goal_j|` or `|ω_j(t_f)|` of the true motion.
    pub max_residual: f64,
}

/// Statistics of a case's search, summed over its starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverStats {
    /// Index of the start that gave the best point.
    pub best_start: usize,
    /// Evaluations of the objective and constraints without derivatives.
    pub value_evaluations: usize,
    /// Evaluations with derivatives (exact or by finite differences).
    pub gradient_evaluations: usize,
    /// Plant simulations behind all of them: one per variant (nominal
    /// included) per evaluation, plus the finite-difference ones (`null` in
    /// files converted from format 1, which did not count them).
    pub simulations: Option<u64>,
    /// Every start's outcome.
    pub starts: Vec<StartStats>,
}

/// A case's convergence certificate: first-order optimality at the point it
/// returns, how its best start ended, and how many starts agree on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Certificate {
    /// The projected gradient of the Lagrangian at `z`, least-squares
    /// multipliers, relative to `max(‖∇f‖∞, 1)`
    /// ([`equifinal_solvers::FirstOrder::stationarity`]); SQP's own test
    /// compares it with `optimality_tolerance` (1e-10 by default). `null`
    /// if `z` could not be differentiated.
    #[serde(with = "nullable")]
    pub stationarity: f64,
    /// The same measure by gradient sampling, where `E` may have a kink at
    /// `z`: the smallest over convex combinations of the gradients at `z`
    /// and at `2n` seeded points within [`equifinal_solvers::SAMPLE_RADIUS`]
    /// of each variable's range around it
    /// ([`equifinal_solvers::sampled_first_order`]). Near zero where
    /// `stationarity` is not: a minimum at a kink. `null` in files written
    /// before it, or if `z` could not be differentiated.
    #[serde(default = "not_measured", with = "nullable")]
    pub sampled_stationarity: f64,
    /// Variables at one of their bounds at `z`.
    pub bounds_held: usize,
    /// How the best start ended.
    pub status: Status,
    /// Feasible starts whose value is within [`AGREE`] (relative) of the
    /// best's, the best included: 1 means one start alone found it.
    pub agreeing_starts: usize,
    /// Starts run.
    pub starts: usize,
}

/// What a measure absent from an older file reads as.
fn not_measured() -> f64 {
    f64::NAN
}

/// Relative distance of a start's value from the best's within which the
/// start counts as having found the best ([`Certificate::agreeing_starts`]).
pub const AGREE: f64 = 1e-6;

impl Certificate {
    /// Whether the best was found by one start only: more starts might find
    /// a better one.
    pub fn single_start(&self) -> bool {
        self.agreeing_starts <= 1
    }
}

/// The plugin `type` names a recipe uses, one per component.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PluginTypes {
    /// The plant's `type`.
    pub plant: String,
    /// The actuator's `type`.
    pub actuator: String,
    /// The parameterisation's `type`.
    pub parameterisation: String,
    /// The objective's `type` (and those nested in it, comma separated).
    pub objective: String,
    /// The solver's `type`.
    pub solver: String,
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
    /// Evaluations without derivatives.
    pub value_evaluations: usize,
    /// Evaluations with derivatives.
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

    /// Reads a results file of format 2, or of format 1 (upgraded on the fly).
    ///
    /// # Errors
    /// If it cannot be read or is not a results file of a known format.
    pub fn read(path: &Path) -> Result<Self, RecipeError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(path, &text)
    }

    /// Parses the text of a results file that came from `path`.
    ///
    /// # Errors
    /// As [`Results::read`], without the I/O.
    pub fn from_json(path: &Path, text: &str) -> Result<Self, RecipeError> {
        let bad = |message: String| RecipeError::Results {
            path: path.to_path_buf(),
            message,
        };
        let mut value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| bad(format!("is not a results file (JSON): {e}")))?;
        let format = value.get("format").and_then(serde_json::Value::as_u64);
        match format {
            Some(2) => {}
            Some(1) => upgrade_format1(&mut value).map_err(bad)?,
            Some(f) => {
                return Err(bad(format!(
                    "results format {f} is not one this equifinal ({}) reads (1 and {FORMAT}); a newer equifinal wrote it",
                    env!("CARGO_PKG_VERSION")
                )));
            }
            None => return Err(bad("is not a results file: it has no `format`".into())),
        }
        serde_json::from_value(value).map_err(|e| bad(e.to_string()))
    }

    /// The plugin types this file needs that the running binary does not
    /// have, as `(component, type)` pairs.
    pub fn missing_types(&self) -> Vec<(&'static str, String)> {
        let p = &self.plugins;
        let mut missing = vec![];
        let mut check = |component: &'static str, names: &str| {
            let known = equifinal_core::registry::names(component);
            for name in names.split(", ").filter(|n| !n.is_empty()) {
                if !known.contains(&name) {
                    missing.push((component, name.to_string()));
                }
            }
        };
        check("plant", &p.plant);
        check("actuator", &p.actuator);
        check("parameterisation", &p.parameterisation);
        check("objective", &p.objective);
        check("solver", &p.solver);
        missing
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

/// Rewrites a format-1 results file (one-joint plants, before the n-joint
/// core) as format 2, in place. Nothing is invented: scalars become
/// one-joint lists, `evaluations` is renamed `value_evaluations`, the
/// holding command is the zero that format 1 always ran out with, and what
/// format 1 did not record (the nominal rest, the simulation count) is
/// `null`. The plugin types are read from the embedded recipe; the one
/// joint is called `joint`, in rad for the arm and of unknown unit (empty)
/// for any other plant.
pub fn upgrade_format1(v: &mut serde_json::Value) -> Result<(), String> {
    use serde_json::{Value, json};
    let obj = v.as_object_mut().ok_or("a results file is a JSON object")?;
    obj.insert("format".into(), json!(2));
    let recipe = obj
        .get("recipe_text")
        .and_then(Value::as_str)
        .ok_or("a results file has `recipe_text`")?;
    let recipe: toml::Table =
        toml::from_str(recipe).map_err(|e| format!("its embedded recipe does not parse: {e}"))?;
    let plugins = plugin_types_of(&recipe);
    // Format 1 knew only one-joint plants; the project's own was the arm.
    let unit = if plugins.plant == "arm1dof" {
        "rad"
    } else {
        ""
    };
    obj.insert("joints".into(), json!([{ "name": "joint", "unit": unit }]));
    obj.insert(
        "plugins".into(),
        serde_json::to_value(plugins).expect("json"),
    );
    let one = |x: &mut Value| {
        if x.is_number() || x.is_null() {
            *x = json!([x.clone()]);
        }
    };
    let rename = |o: &mut serde_json::Map<String, Value>| {
        if let Some(e) = o.remove("evaluations") {
            o.insert("value_evaluations".into(), e);
        }
    };
    for case in obj
        .get_mut("cases")
        .and_then(Value::as_array_mut)
        .ok_or("a results file has `cases`")?
    {
        let case = case.as_object_mut().ok_or("a case is an object")?;
        case.insert("holding_command".into(), json!([0.0]));
        for variant in case
            .get_mut("variants")
            .and_then(Value::as_array_mut)
            .into_iter()
            .flatten()
        {
            if let Some(p) = variant.get_mut("final_position") {
                one(p);
            }
        }
        if let Some(n) = case.get_mut("nominal").and_then(Value::as_object_mut) {
            for key in ["position", "speed"] {
                if let Some(x) = n.get_mut(key) {
                    one(x);
                }
            }
            n.insert("rest_position".into(), Value::Null);
            n.insert("rest_time".into(), Value::Null);
        }
        if let Some(solver) = case.get_mut("solver").and_then(Value::as_object_mut) {
            rename(solver);
            solver.insert("simulations".into(), Value::Null);
            for start in solver
                .get_mut("starts")
                .and_then(Value::as_array_mut)
                .into_iter()
                .flatten()
            {
                if let Some(start) = start.as_object_mut() {
                    rename(start);
                }
            }
        }
    }
    Ok(())
}

/// The `type` of every component of a parsed recipe (nested objectives
/// included), as written.
pub(crate) fn plugin_types_of(recipe: &toml::Table) -> PluginTypes {
    fn types(v: Option<&toml::Value>, out: &mut Vec<String>) {
        let Some(t) = v.and_then(toml::Value::as_table) else {
            return;
        };
        if let Some(name) = t.get("type").and_then(toml::Value::as_str) {
            out.push(name.to_string());
        }
        for (_, inner) in t.iter().filter(|(k, _)| *k != "type") {
            if inner.get("type").is_some() {
                types(Some(inner), out);
            }
        }
    }
    let of = |key: &str| {
        let mut out = vec![];
        types(recipe.get(key), &mut out);
        out.join(", ")
    };
    PluginTypes {
        plant: of("plant"),
        actuator: of("actuator"),
        parameterisation: of("parameterisation"),
        objective: of("objective"),
        solver: of("solver"),
    }
}
