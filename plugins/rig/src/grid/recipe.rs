//! The grid study (`[study] type = "grid"`, Table IV): the grid of
//! three-set-point profiles, the parameter values the rig is run at, and
//! the emulated rig's settings; the model, task and solver are the
//! recipe's.

use std::path::Path;

use equifinal_recipe::{LoadedRecipe, RecipeError};
use serde::{Deserialize, Serialize};

use crate::grid::Table4Error;
use crate::protocol::Framing;
use crate::{EmulatedClock, ReplayOptions};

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

/// The grid study (`[study] type = "grid"`, the paper's Table IV): a grid
/// of first set points; at each the other two set points are solved by the
/// recipe's solver (`newton`) so that the nominal motion ends at the goal at
/// rest; every profile is replayed on the emulated rig at each value of each
/// parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridStudy {
    /// How the range is used (default `range`).
    #[serde(default = "range")]
    pub span: Span,
    /// Lowest first set point, A (default: −actuator limit).
    #[serde(default)]
    pub lower: Option<f64>,
    /// Highest first set point, A (default: +actuator limit).
    #[serde(default)]
    pub upper: Option<f64>,
    /// Number of equally spaced first set points, ends included (default `32`, the paper's).
    #[serde(default = "thirty_two")]
    pub points: usize,
    /// A solution counts as feasible when its true end-of-stroke residuals
    /// are at most this (default `1e-9`).
    #[serde(default = "nano")]
    pub feasibility_tolerance: f64,
    /// Starts per axis of the coarse grid of (second, third) set points
    /// tried at each grid value besides the neighbour's solution (default `5`).
    #[serde(default = "five")]
    pub starts_per_axis: usize,
    /// First set points of the model's dense E curve over the grid's range
    /// (Fig. 7's line; default `161`, `0` for none).
    #[serde(default = "curve")]
    pub curve_points: usize,
    /// The parameters varied on the rig, one at a time.
    pub parameters: Vec<RigParameter>,
    /// The emulated rig.
    #[serde(default)]
    pub rig: RigSpec,
}

fn range() -> Span {
    Span::Range
}
fn thirty_two() -> usize {
    32
}
fn nano() -> f64 {
    1e-9
}
fn five() -> usize {
    5
}
fn curve() -> usize {
    161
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
    /// The clock the replays run on (default `simulated`: only waiting
    /// takes time, and the study gives the same numbers on every run;
    /// `fast`: serial I/O and the host's stalls take real time, so set
    /// points can be late and E moves from run to run in its third digit).
    pub clock: EmulatedClock,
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
            clock: EmulatedClock::default(),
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

/// A published Table IV row (the recipe's `[[reference]]` with all three values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table4Reference {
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

/// A recipe whose study is a [`GridStudy`], with its file and text (what
/// [`profiles`](crate::grid::profiles) and [`run_study`](crate::grid::run_study) take).
#[derive(Debug)]
pub struct LoadedTable4 {
    /// The recipe (plant, actuator, task, parameterisation, solver, references).
    pub loaded: LoadedRecipe,
    /// Its grid study.
    pub study: GridStudy,
}

/// A recipe and its grid study, borrowed.
#[derive(Debug, Clone, Copy)]
pub struct Table4<'a> {
    /// The recipe.
    pub loaded: &'a LoadedRecipe,
    /// Its grid study.
    pub study: &'a GridStudy,
}

impl LoadedTable4 {
    /// Reads, parses and validates a recipe whose study is a grid.
    ///
    /// # Errors
    /// The recipe's error, or if its study is not a `grid`.
    pub fn load(path: &Path) -> Result<Self, RecipeError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_text(path, text)
    }

    /// Parses and validates `text` that came from `path`.
    ///
    /// # Errors
    /// As [`LoadedTable4::load`], without the I/O.
    pub fn from_text(path: &Path, text: String) -> Result<Self, RecipeError> {
        let loaded = LoadedRecipe::from_text(path, text)?;
        let not_grid = |message: String| RecipeError::Invalid {
            path: path.to_path_buf(),
            field: "study.type".into(),
            message,
        };
        let doc: toml::Table =
            toml::from_str(&loaded.text).map_err(|e| not_grid(e.message().to_string()))?;
        let study = doc
            .get("study")
            .filter(|s| s.get("type").and_then(|t| t.as_str()) == Some("grid"))
            .ok_or_else(|| not_grid("must be `grid` for Table IV".into()))?
            .clone();
        let mut study = study;
        if let Some(t) = study.as_table_mut() {
            t.remove("type");
        }
        let study: GridStudy = study
            .try_into()
            .map_err(|e: toml::de::Error| not_grid(e.message().to_string()))?;
        Ok(LoadedTable4 { loaded, study })
    }

    /// The borrowed view the grid's functions take.
    pub fn view(&self) -> Table4<'_> {
        Table4 {
            loaded: &self.loaded,
            study: &self.study,
        }
    }
}

impl Table4<'_> {
    pub(crate) fn invalid(
        &self,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Table4Error {
        Table4Error::Invalid {
            path: self.loaded.path.clone(),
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
        self.loaded.recipe.actuator.limit()
    }

    /// The range `[lower, upper]` of first set points, A.
    pub fn range(&self) -> (f64, f64) {
        let g = self.study;
        (
            g.lower.unwrap_or(-self.limit()),
            g.upper.unwrap_or(self.limit()),
        )
    }

    /// The plant's nominal value of parameter `name`.
    pub fn nominal(&self, name: &str) -> Option<f64> {
        self.loaded
            .recipe
            .plant
            .parameters()
            .into_iter()
            .find(|p| p.name == name)
            .map(|p| p.nominal)
    }

    /// Checks the study against the recipe; the first problem found names
    /// the file and field.
    ///
    /// # Errors
    /// [`Table4Error::Invalid`].
    pub fn validate(&self) -> Result<(), Table4Error> {
        self.validate_model()?;
        self.validate_grid()?;
        self.validate_parameters()?;
        self.validate_rig()?;
        self.validate_references()
    }

    fn validate_model(&self) -> Result<(), Table4Error> {
        let r = &self.loaded.recipe;
        let z = vec![0.0; r.parameterisation.dim()];
        if r.parameterisation.signal(&z, r.task.stroke_time).order != 1 {
            return Err(self.invalid(
                "parameterisation.type",
                "the rig replays set points, so the command must be piecewise constant (`piecewise_constant`)",
            ));
        }
        if r.plant.joints().len() != 1 {
            return Err(self.invalid(
                "plant",
                "the rig is a one-joint arm; this plant has more joints",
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
        let g = self.study;
        let limit = self.limit();
        for (field, v) in [("study.lower", g.lower), ("study.upper", g.upper)] {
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
                "study.lower",
                format!("{lo} A must be below study.upper = {hi} A"),
            ));
        }
        if g.points < 2 {
            return Err(self.invalid("study.points", format!("{} must be at least 2", g.points)));
        }
        // Each grid value is up to 26 Newton solves and its replays take
        // about a second of emulated time each: 10 000 values is hours.
        if g.points > 10_000 {
            return Err(self.invalid(
                "study.points",
                format!(
                    "{}: every value is solved and replayed on the rig (about a second each); at most 10000 are allowed",
                    g.points
                ),
            ));
        }
        let v = g.feasibility_tolerance;
        if !(v.is_finite() && v > 0.0) {
            return Err(self.invalid(
                "study.feasibility_tolerance",
                format!("{v} must be finite and > 0"),
            ));
        }
        if g.curve_points == 1 || g.curve_points > 10_000 {
            return Err(self.invalid(
                "study.curve_points",
                format!("{} must be 0 (no curve) or in [2, 10000]", g.curve_points),
            ));
        }
        if g.starts_per_axis == 0 {
            return Err(self.invalid("study.starts_per_axis", "0; must be at least 1"));
        }
        Ok(())
    }

    fn validate_parameters(&self) -> Result<(), Table4Error> {
        let ps = &self.study.parameters;
        if ps.is_empty() {
            return Err(self.invalid(
                "study.parameters",
                "is empty; list coulomb_friction and/or inertia with their values",
            ));
        }
        for (i, p) in ps.iter().enumerate() {
            let field = format!("study.parameters[{i}]");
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
        let rig = &self.study.rig;
        if !(rig.reply_timeout.is_finite() && rig.reply_timeout > 0.0) {
            return Err(self.invalid(
                "study.rig.reply_timeout",
                format!("{} s must be finite and > 0", rig.reply_timeout),
            ));
        }
        if rig.attempts == 0 {
            return Err(self.invalid("study.rig.attempts", "0; must be at least 1"));
        }
        self.arm_config(0.0, 0.0, 0)
            .validate()
            .map_err(|m| self.component("study.rig.arm", m))?;
        let mut options = rig.replay.clone();
        options.limits.max_current = self.limit();
        options.validate().map_err(|e| match e {
            crate::RigError::Invalid { field, message } => {
                self.invalid(format!("study.rig.replay.{field}"), message)
            }
            other => self.invalid("study.rig.replay", other.to_string()),
        })?;
        if options.sample_period < 2.0 * rig.reply_timeout {
            return Err(self.invalid(
                "study.rig.replay.sample_period",
                format!(
                    "{} s must be at least twice study.rig.reply_timeout = {} s",
                    options.sample_period, rig.reply_timeout
                ),
            ));
        }
        Ok(())
    }

    fn validate_references(&self) -> Result<(), Table4Error> {
        for (i, r) in self.loaded.recipe.reference.iter().enumerate() {
            for (name, v) in [("e_min", r.e_min), ("e_max", r.e_max), ("f", r.f)] {
                if v.is_none() {
                    return Err(self.invalid(
                        format!("reference[{i}].{name}"),
                        "missing: a Table IV reference gives e_min, e_max and f",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The published row of `parameter`, if the recipe gives one.
    pub fn reference(&self, parameter: &str) -> Option<Table4Reference> {
        let r = self
            .loaded
            .recipe
            .reference
            .iter()
            .find(|r| r.parameter == parameter)?;
        Some(Table4Reference {
            parameter: r.parameter.clone(),
            e_min: r.e_min?,
            e_max: r.e_max?,
            f: r.f?,
            source: r.source.clone(),
        })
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
        let a = &self.study.rig.arm;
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
        let mut o = self.study.rig.replay.clone();
        o.limits.max_current = self.limit();
        o
    }
}

/// Whether two parameter values are the same (to 1e-12 relative).
pub(crate) fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}
