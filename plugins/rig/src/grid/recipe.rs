//! The Table IV recipe: the model, the grid of three-set-point profiles,
//! the parameter values the rig is run at, and the emulated rig's settings.

use std::path::{Path, PathBuf};

use equifinal_core::{Actuator, Parameterisation, Plant, Task};
use serde::{Deserialize, Serialize};

use crate::grid::Table4Error;
use crate::protocol::Framing;
use crate::replay::ReplayOptions;

/// Parameters of the plant the emulated arm takes its physics from, by name
/// (the paper's arm, `type = "arm1dof"`).
pub const ARM_PARAMETERS: [&str; 6] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
    "gear_ratio",
];

/// Parameters the rig can change, as in the paper's Table III: Coulomb
/// friction (a clamped nylon sleeve bearing) and inertia (end weights).
pub const RIG_PARAMETERS: [&str; 2] = ["coulomb_friction", "inertia"];

/// Where the grid's first set points lie.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Span {
    /// Equally spaced over `[lower, upper]`; values whose other two set
    /// points would exceed the current limit are skipped.
    Range,
    /// `[lower, upper]` is scanned first (with `points` values) and its ends
    /// are moved in to the first set points where the solution reaches the
    /// current limit (bisection), so every grid value is feasible.
    Feasible,
}

/// The grid of first set points and the Newton solve of the other two.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridSpec {
    /// How the range is used (default `range`).
    pub span: Span,
    /// Lowest first set point, A (default: −actuator limit).
    pub lower: Option<f64>,
    /// Highest first set point, A (default: +actuator limit).
    pub upper: Option<f64>,
    /// Number of equally spaced first set points, ends included (default `32`, the paper's).
    pub points: usize,
    /// Newton stops once both residuals `|θ(t_f) − goal|` (rad) and
    /// `|ω(t_f)|` (rad/s) are below this (default `1e-12`).
    pub tolerance: f64,
    /// A solution counts as feasible when its true end-of-stroke residuals
    /// are at most this (default `1e-9`, as `search.feasibility_tolerance`).
    pub feasibility_tolerance: f64,
    /// Newton iterations per start (default `60`).
    pub max_iterations: usize,
    /// Starts per axis of the coarse grid of (second, third) set points
    /// tried at each grid value besides the neighbour's solution (default `5`).
    pub starts_per_axis: usize,
    /// First set points of the model's dense E curve over the grid's range
    /// (Fig. 7's line; default `161`, `0` for none).
    pub curve_points: usize,
}

impl Default for GridSpec {
    fn default() -> Self {
        GridSpec {
            span: Span::Range,
            lower: None,
            upper: None,
            points: 32,
            tolerance: 1e-12,
            feasibility_tolerance: 1e-9,
            max_iterations: 60,
            starts_per_axis: 5,
            curve_points: 161,
        }
    }
}

/// One parameter the rig is run at several values of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigParameter {
    /// The plant's parameter name: `coulomb_friction` or `inertia`.
    pub name: String,
    /// Values in the parameter's SI unit, one of them the plant's nominal
    /// value (Table III: μc 0.19, 0.22, 0.25 N·m; J 0.17, 0.19, 0.21 kg·m²).
    pub values: Vec<f64>,
}

/// What the emulated arm has that the model lacks (see
/// [`ArmConfig`](crate::emulator::ArmConfig)); its friction, inertia, motor
/// constant and gear ratio are the plant's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RigArm {
    /// Backlash between encoder and joint, rad at the joint (default `0.001`).
    pub backlash: f64,
    /// Encoder pulses per motor turn (default `500`).
    pub encoder_pulses: u32,
    /// Time constant of the drive's current loop, s (default `0.0003`).
    pub current_lag: f64,
    /// Standard deviation of the noise on current readings, A (default `0.005`).
    pub measurement_noise: f64,
    /// Standard deviation of the noise on the delivered current, A (default `0`).
    pub process_noise: f64,
    /// Integration step, s (default `0.0001`).
    pub step: f64,
    /// Noise seed of the first replay; replay k (from 0) uses `seed + k` (default `7`).
    pub seed: u64,
}

impl Default for RigArm {
    fn default() -> Self {
        let a = crate::emulator::ArmConfig::default();
        RigArm {
            backlash: a.backlash,
            encoder_pulses: a.encoder_pulses,
            current_lag: a.current_lag,
            measurement_noise: a.measurement_noise,
            process_noise: a.process_noise,
            step: a.step,
            seed: a.seed,
        }
    }
}

/// The emulated rig: framing, the arm's extra effects, the replay settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RigSpec {
    /// Framing the driver and the emulated drive speak (default `rs232`).
    pub framing: Framing,
    /// Reply timeout of the link, s (default `0.010`).
    pub reply_timeout: f64,
    /// Attempts per replay: a replay aborted by the host's timing (a set
    /// point acknowledged late, a reply timeout or a state timeout: on an
    /// in-memory pipe these mean the host stalled) is run again, up to this
    /// many times in all (default `20`). Any other abort stops the study.
    pub attempts: u32,
    /// The emulated arm's extra effects.
    pub arm: RigArm,
    /// Replay settings; `limits.max_current` is always the actuator's limit.
    pub replay: ReplayOptions,
}

impl Default for RigSpec {
    fn default() -> Self {
        RigSpec {
            framing: Framing::Rs232,
            reply_timeout: 0.010,
            attempts: 20,
            arm: RigArm::default(),
            replay: ReplayOptions {
                late_margin: 0.025,
                ..ReplayOptions::default()
            },
        }
    }
}

/// Published values to print beside the results (the paper's Table IV).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// The parameter, e.g. `coulomb_friction`.
    pub parameter: String,
    /// Published smallest E over the grid, rad.
    pub e_min: f64,
    /// Published largest E over the grid, rad.
    pub e_max: f64,
    /// Published factor of improvement `1 − e_min/e_max`.
    pub f: f64,
    /// Where the numbers come from, e.g. `paper Table IV`.
    #[serde(default)]
    pub source: String,
}

/// The Table IV experiment (see `experiments/table4.toml`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table4Recipe {
    /// Short name; the results file is `NAME.json`.
    pub name: String,
    /// One line on what it reproduces.
    #[serde(default)]
    pub description: String,
    /// The model whose nominal motion the grid's profiles satisfy
    /// (`type = "arm1dof"`); the emulated arm takes its physics from it.
    pub plant: Box<dyn Plant>,
    /// The drive: `type = "current"` (the EPOS2 in Current Mode).
    pub actuator: Box<dyn Actuator>,
    /// Start, goal and stroke time (defaults: 0 → 1 rad in 1 s).
    #[serde(default)]
    pub task: Task,
    /// `type = "piecewise_constant"` with `segments = 3`.
    pub parameterisation: Box<dyn Parameterisation>,
    /// The grid of first set points.
    #[serde(default)]
    pub grid: GridSpec,
    /// The parameters varied on the rig, one at a time.
    pub parameters: Vec<RigParameter>,
    /// The emulated rig.
    #[serde(default)]
    pub rig: RigSpec,
    /// Published values.
    #[serde(default)]
    pub reference: Vec<Reference>,
}

/// A Table IV recipe with its file and text.
#[derive(Debug)]
pub struct LoadedTable4 {
    /// The parsed recipe.
    pub recipe: Table4Recipe,
    /// The file it came from.
    pub path: PathBuf,
    /// Its text, embedded in the results.
    pub text: String,
}

impl LoadedTable4 {
    /// Reads, parses and validates a Table IV recipe.
    ///
    /// # Errors
    /// [`Table4Error::Io`], [`Table4Error::Parse`] or [`Table4Error::Invalid`],
    /// each naming the file (and the field).
    pub fn load(path: &Path) -> Result<Self, Table4Error> {
        let text = std::fs::read_to_string(path).map_err(|error| Table4Error::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_text(path, text)
    }

    /// Parses and validates `text` that came from `path`.
    ///
    /// # Errors
    /// As [`LoadedTable4::load`], without the I/O.
    pub fn from_text(path: &Path, text: String) -> Result<Self, Table4Error> {
        let recipe: Table4Recipe = toml::from_str(&text).map_err(|e| Table4Error::Parse {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let loaded = LoadedTable4 {
            recipe,
            path: path.to_path_buf(),
            text,
        };
        loaded.validate()?;
        Ok(loaded)
    }

    pub(crate) fn invalid(
        &self,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Table4Error {
        Table4Error::Invalid {
            path: self.path.clone(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// A component's error, its field joined to the section.
    fn component(&self, section: &str, e: equifinal_core::ValidationError) -> Table4Error {
        self.invalid(e.field_in(section), e.message)
    }

    /// The actuator's current limit, A.
    pub fn limit(&self) -> f64 {
        self.recipe.actuator.limit()
    }

    /// The range `[lower, upper]` of first set points, A.
    pub fn range(&self) -> (f64, f64) {
        let g = &self.recipe.grid;
        (
            g.lower.unwrap_or(-self.limit()),
            g.upper.unwrap_or(self.limit()),
        )
    }

    /// The plant's nominal value of parameter `name`.
    pub fn nominal(&self, name: &str) -> Option<f64> {
        self.recipe
            .plant
            .parameters()
            .into_iter()
            .find(|p| p.name == name)
            .map(|p| p.nominal)
    }

    /// Checks every value; the first problem found names the file and field.
    ///
    /// # Errors
    /// [`Table4Error::Invalid`].
    pub fn validate(&self) -> Result<(), Table4Error> {
        let r = &self.recipe;
        if r.name.trim().is_empty() || r.name.contains(['/', '\\']) {
            return Err(self.invalid(
                "name",
                format!("{:?} must be a non-empty file name", r.name),
            ));
        }
        r.task.validate().map_err(|m| self.component("task", m))?;
        r.plant.validate().map_err(|m| self.component("plant", m))?;
        r.actuator
            .validate()
            .map_err(|m| self.component("actuator", m))?;
        r.parameterisation
            .validate()
            .map_err(|m| self.component("parameterisation", m))?;
        self.validate_model()?;
        self.validate_grid()?;
        self.validate_parameters()?;
        self.validate_rig()?;
        self.validate_references()
    }

    fn validate_model(&self) -> Result<(), Table4Error> {
        let r = &self.recipe;
        let kind = serde_json::to_value(&r.parameterisation)
            .ok()
            .and_then(|v| v.get("type").and_then(|t| t.as_str()).map(str::to_string))
            .unwrap_or_default();
        if kind != "piecewise_constant" {
            return Err(self.invalid(
                "parameterisation.type",
                format!("`{kind}`: the rig replays set points, so it must be `piecewise_constant`"),
            ));
        }
        if r.parameterisation.dim() != 3 {
            return Err(self.invalid(
                "parameterisation.segments",
                format!(
                    "{}: the grid fixes the first set point and solves the nominal constraints θ(t_f) = goal, ω(t_f) = 0 for the other two, so it must be 3",
                    r.parameterisation.dim()
                ),
            ));
        }
        if r.actuator.command_unit() != "A" {
            return Err(self.invalid(
                "actuator.type",
                format!(
                    "a {} drive: the EPOS2 runs in Current Mode, so it must be `current`",
                    r.actuator.command_name()
                ),
            ));
        }
        let limit = self.limit();
        if limit > crate::HARD_MAX_CURRENT {
            return Err(self.invalid(
                "actuator.max_current",
                format!(
                    "{limit} A is above the plugin's hard limit {} A",
                    crate::HARD_MAX_CURRENT
                ),
            ));
        }
        let names: Vec<String> = r.plant.parameters().into_iter().map(|p| p.name).collect();
        if let Some(missing) = ARM_PARAMETERS
            .iter()
            .find(|n| !names.iter().any(|m| m == *n))
        {
            return Err(self.invalid(
                "plant",
                format!(
                    "has no parameter `{missing}`: the emulated rig is the paper's arm and takes {} from the plant (it has: {})",
                    ARM_PARAMETERS.join(", "),
                    names.join(", ")
                ),
            ));
        }
        Ok(())
    }

    fn validate_grid(&self) -> Result<(), Table4Error> {
        let g = &self.recipe.grid;
        let limit = self.limit();
        for (field, v) in [("grid.lower", g.lower), ("grid.upper", g.upper)] {
            if let Some(v) = v
                && !(v.is_finite() && v.abs() <= limit)
            {
                return Err(self.invalid(
                    field,
                    format!("{v} A must be finite and within ±{limit} A (the actuator limit)"),
                ));
            }
        }
        let (lo, hi) = (g.lower.unwrap_or(-limit), g.upper.unwrap_or(limit));
        if lo >= hi {
            return Err(self.invalid(
                "grid.lower",
                format!("{lo} A must be below grid.upper = {hi} A"),
            ));
        }
        if g.points < 2 {
            return Err(self.invalid("grid.points", format!("{} must be at least 2", g.points)));
        }
        for (field, v) in [
            ("grid.tolerance", g.tolerance),
            ("grid.feasibility_tolerance", g.feasibility_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(self.invalid(field, format!("{v} must be finite and > 0")));
            }
        }
        if g.tolerance > g.feasibility_tolerance {
            return Err(self.invalid(
                "grid.tolerance",
                format!(
                    "{} must not exceed grid.feasibility_tolerance = {}",
                    g.tolerance, g.feasibility_tolerance
                ),
            ));
        }
        if g.max_iterations == 0 {
            return Err(self.invalid("grid.max_iterations", "0; must be at least 1"));
        }
        if g.curve_points == 1 || g.curve_points > 10_000 {
            return Err(self.invalid(
                "grid.curve_points",
                format!("{} must be 0 (no curve) or in [2, 10000]", g.curve_points),
            ));
        }
        if g.starts_per_axis == 0 {
            return Err(self.invalid("grid.starts_per_axis", "0; must be at least 1"));
        }
        Ok(())
    }

    fn validate_parameters(&self) -> Result<(), Table4Error> {
        let ps = &self.recipe.parameters;
        if ps.is_empty() {
            return Err(self.invalid(
                "parameters",
                "is empty; list coulomb_friction and/or inertia with their values",
            ));
        }
        for (i, p) in ps.iter().enumerate() {
            let field = format!("parameters[{i}]");
            if !RIG_PARAMETERS.contains(&p.name.as_str()) {
                return Err(self.invalid(
                    format!("{field}.name"),
                    format!(
                        "`{}`: the rig can change only {} (Table III: a clamped sleeve bearing, end weights)",
                        p.name,
                        RIG_PARAMETERS.join(" and ")
                    ),
                ));
            }
            if ps[..i].iter().any(|q| q.name == p.name) {
                return Err(self.invalid(
                    format!("{field}.name"),
                    format!("`{}` is listed twice", p.name),
                ));
            }
            let nominal = self.nominal(&p.name).unwrap_or(f64::NAN);
            if p.values.len() < 2 {
                return Err(self.invalid(
                    format!("{field}.values"),
                    format!(
                        "has {} value(s); give the nominal {nominal} and at least one other",
                        p.values.len()
                    ),
                ));
            }
            for (k, &v) in p.values.iter().enumerate() {
                let ok = v.is_finite()
                    && if p.name == "inertia" {
                        v > 0.0
                    } else {
                        v >= 0.0
                    };
                if !ok {
                    return Err(self.invalid(
                        format!("{field}.values[{k}]"),
                        format!(
                            "{v} must be finite and {}",
                            if p.name == "inertia" { "> 0" } else { "≥ 0" }
                        ),
                    ));
                }
                if p.values[..k].iter().any(|&w| same(w, v)) {
                    return Err(self.invalid(
                        format!("{field}.values[{k}]"),
                        format!("{v} is listed twice"),
                    ));
                }
            }
            let at_nominal = p.values.iter().filter(|&&v| same(v, nominal)).count();
            if at_nominal != 1 {
                return Err(self.invalid(
                    format!("{field}.values"),
                    format!(
                        "{:?} must hold the plant's nominal {} = {nominal} exactly once (E is measured from the nominal motion's final position)",
                        p.values, p.name
                    ),
                ));
            }
        }
        Ok(())
    }

    fn validate_rig(&self) -> Result<(), Table4Error> {
        let rig = &self.recipe.rig;
        if !(rig.reply_timeout.is_finite() && rig.reply_timeout > 0.0) {
            return Err(self.invalid(
                "rig.reply_timeout",
                format!("{} s must be finite and > 0", rig.reply_timeout),
            ));
        }
        if rig.attempts == 0 {
            return Err(self.invalid("rig.attempts", "0; must be at least 1"));
        }
        self.arm_config(0.0, 0.0, 0)
            .validate()
            .map_err(|m| self.component("rig.arm", m))?;
        let mut options = rig.replay.clone();
        options.limits.max_current = self.limit();
        options.validate().map_err(|e| match e {
            crate::RigError::Invalid { field, message } => {
                self.invalid(format!("rig.replay.{field}"), message)
            }
            other => self.invalid("rig.replay", other.to_string()),
        })?;
        if options.sample_period < 2.0 * rig.reply_timeout {
            return Err(self.invalid(
                "rig.replay.sample_period",
                format!(
                    "{} s must be at least twice rig.reply_timeout = {} s",
                    options.sample_period, rig.reply_timeout
                ),
            ));
        }
        Ok(())
    }

    fn validate_references(&self) -> Result<(), Table4Error> {
        for (i, r) in self.recipe.reference.iter().enumerate() {
            if !self.recipe.parameters.iter().any(|p| p.name == r.parameter) {
                return Err(self.invalid(
                    format!("reference[{i}].parameter"),
                    format!("`{}` is not in parameters", r.parameter),
                ));
            }
            for (name, v) in [("e_min", r.e_min), ("e_max", r.e_max), ("f", r.f)] {
                if !v.is_finite() {
                    return Err(self.invalid(
                        format!("reference[{i}].{name}"),
                        format!("{v} must be finite"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The emulated arm: the plant's nominal physics, the rig's extra
    /// effects, Table III's additions, and the noise seed.
    pub fn arm_config(
        &self,
        extra_coulomb_friction: f64,
        extra_inertia: f64,
        seed_offset: u64,
    ) -> crate::emulator::ArmConfig {
        let v = |n: &str| self.nominal(n).unwrap_or(f64::NAN);
        let a = &self.recipe.rig.arm;
        crate::emulator::ArmConfig {
            coulomb_friction: v("coulomb_friction"),
            viscous_friction: v("viscous_friction"),
            torque_friction: v("torque_friction"),
            inertia: v("inertia"),
            torque_constant: v("torque_constant"),
            gear_ratio: v("gear_ratio"),
            extra_coulomb_friction,
            extra_inertia,
            backlash: a.backlash,
            encoder_pulses: a.encoder_pulses,
            current_lag: a.current_lag,
            measurement_noise: a.measurement_noise,
            process_noise: a.process_noise,
            step: a.step,
            seed: a.seed.wrapping_add(seed_offset),
        }
    }

    /// The replay options: the recipe's, with the actuator's current limit.
    pub fn replay_options(&self) -> ReplayOptions {
        let mut o = self.recipe.rig.replay.clone();
        o.limits.max_current = self.limit();
        o
    }
}

/// Whether two parameter values are the same (to 1e-12 relative).
pub(crate) fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}
