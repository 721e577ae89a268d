//! Replaying the grid on the emulated rig at each parameter value, and the
//! same motions on the exact model.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use equifinal_core::{Control, Signal};
use serde::{Deserialize, Serialize};

use crate::Measurement;
use crate::RigError;
use crate::clock::Clock;
use crate::emulator::{Emulator, EmulatorConfig, EmulatorLog};
use crate::grid::recipe::{Table4, Table4Reference, same};
use crate::grid::solve::Grid;
use crate::grid::{Table4Error, write_json_atomic};
use crate::link::LinkConfig;
use crate::replay;
use crate::{Epos2, Epos2Config};

/// Version of the Table IV results format.
pub const TABLE4_FORMAT: u32 = 1;

/// One replay of one profile at one parameter value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Replay {
    /// The parameter's value, SI.
    pub value: f64,
    /// Whether this is the nominal value.
    pub nominal: bool,
    /// What the emulator added to its nominal arm (Table III's extra
    /// friction, N·m, or inertia, kg·m²).
    pub extra: f64,
    /// Final position the rig measured (encoder, relative to the start), rad.
    pub final_position: f64,
    /// Final encoder counts relative to the start.
    pub final_counts: i64,
    /// The emulated arm's true final joint angle (no sensor), rad.
    pub true_position: f64,
    /// Exact model at this value: the profile at its nominal times and
    /// exact currents (the model's prediction, no rig effects), rad.
    pub model: f64,
    /// Exact model at this value fed the set points as the drive applied
    /// them (whole mA, at the emulated drive's times), rad.
    pub model_applied: f64,
    /// The set points as applied: `(s since the first, mA)`, the final 0 last.
    pub applied: Vec<(f64, i16)>,
    /// When the rig saw the arm at rest, s since the stroke start.
    pub rest_time: f64,
    /// Latest set-point acknowledgement, s after its time.
    pub max_late: f64,
    /// Attempts it took (a replay aborted by the host's timing is retried).
    pub attempts: u32,
}

/// One profile run at every value of one parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterRun {
    /// The parameter, e.g. `coulomb_friction`.
    pub parameter: String,
    /// One replay per value, in the recipe's order.
    pub replays: Vec<Replay>,
    /// E on the emulated rig: the RMS over the non-nominal values of the
    /// measured final position minus the nominal replay's, rad.
    pub e_rig: f64,
    /// E of the exact model (nominal timing and currents), rad.
    pub e_model: f64,
    /// E of the exact model fed the applied set points, rad.
    pub e_model_applied: f64,
}

/// One grid profile's runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileRun {
    /// Index in the grid.
    pub index: usize,
    /// The first set point, A.
    pub first: f64,
    /// The three set points, A.
    pub profile: Vec<f64>,
    /// One entry per parameter, in the recipe's order.
    pub parameters: Vec<ParameterRun>,
}

/// E minimised and maximised over the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Extremes {
    /// Smallest E, rad.
    pub e_min: f64,
    /// Grid index of the profile with the smallest E.
    pub argmin: usize,
    /// Largest E, rad.
    pub e_max: f64,
    /// Grid index of the profile with the largest E.
    pub argmax: usize,
    /// Factor of improvement `1 − e_min/e_max`.
    pub f: f64,
}

impl Extremes {
    fn of(values: impl IntoIterator<Item = (usize, f64)>) -> Option<Self> {
        let v: Vec<(usize, f64)> = values.into_iter().filter(|p| p.1.is_finite()).collect();
        let min = v.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1))?;
        let max = v.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1))?;
        Some(Extremes {
            e_min: min.1,
            argmin: min.0,
            e_max: max.1,
            argmax: max.0,
            f: if max.1 > 0.0 {
                1.0 - min.1 / max.1
            } else {
                0.0
            },
        })
    }
}

/// One row of Table IV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table4Row {
    /// The parameter.
    pub parameter: String,
    /// Its symbol, e.g. `μc`.
    pub symbol: String,
    /// Its unit, e.g. `N·m`.
    pub unit: String,
    /// The values run, SI.
    pub values: Vec<f64>,
    /// On the emulated rig.
    pub rig: Extremes,
    /// On the exact model (nominal timing and currents).
    pub model: Extremes,
    /// On the exact model fed the applied set points.
    pub model_applied: Extremes,
    /// Largest |E_rig − E_model| over the grid, rad.
    pub max_rig_vs_model: f64,
    /// Largest |E_rig − E_model_applied| over the grid, rad.
    pub max_rig_vs_model_applied: f64,
    /// The published row, if given.
    pub reference: Option<Table4Reference>,
    /// Measurement files of the minimised and maximised profiles (rig E),
    /// one per value, relative to the results file's directory.
    pub measurements: [Vec<String>; 2],
}

/// The model's E at one first set point of the dense curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// The first set point, A.
    pub first: f64,
    /// The three set points, A (none if there is no feasible solution).
    pub profile: Option<Vec<f64>>,
    /// The model's E per parameter, in the recipe's order, rad (none where
    /// there is no profile or a simulation fails).
    pub e: Vec<Option<f64>>,
}

/// Everything `equifinal rig table4` computes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table4Results {
    /// Format version ([`TABLE4_FORMAT`]).
    pub format: u32,
    /// Version of equifinal-rig that wrote it.
    pub rig_version: String,
    /// The recipe's name.
    pub recipe_name: String,
    /// The recipe's file.
    pub recipe_file: String,
    /// The recipe's text.
    pub recipe_text: String,
    /// The rig: emulated, its framing and extra effects.
    pub rig: String,
    /// Counts per joint radian of the emulated encoder.
    pub counts_per_rad: f64,
    /// The emulated backlash, rad.
    pub backlash: f64,
    /// The grid and its solve.
    pub grid: Grid,
    /// Every feasible profile's runs.
    pub profiles: Vec<ProfileRun>,
    /// Table IV.
    pub table: Vec<Table4Row>,
    /// The model's E over a dense grid of first set points in the grid's range.
    pub model_curve: Vec<CurvePoint>,
    /// Wall time of the study, s.
    pub wall_time_s: f64,
}

impl Table4Results {
    /// Writes the results as pretty JSON, atomically.
    ///
    /// # Errors
    /// [`Table4Error::Io`].
    pub fn write_atomic(&self, path: &Path) -> Result<(), Table4Error> {
        write_json_atomic(self, path)
    }

    /// Reads a results file.
    ///
    /// # Errors
    /// [`Table4Error::Io`] or [`Table4Error::Parse`].
    pub fn read(path: &Path) -> Result<Self, Table4Error> {
        let text = std::fs::read_to_string(path).map_err(|error| Table4Error::Io {
            path: path.to_path_buf(),
            error,
        })?;
        serde_json::from_str(&text).map_err(|e| Table4Error::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// The row of `parameter`.
    pub fn row(&self, parameter: &str) -> Option<&Table4Row> {
        self.table.iter().find(|r| r.parameter == parameter)
    }

    /// The run of grid profile `index` at `parameter`.
    pub fn run(&self, index: usize, parameter: &str) -> Option<&ParameterRun> {
        self.profiles
            .iter()
            .find(|p| p.index == index)?
            .parameters
            .iter()
            .find(|r| r.parameter == parameter)
    }
}

/// A finished study: the results and every replay's measurement.
#[derive(Debug)]
pub struct Table4Run {
    /// The results.
    pub results: Table4Results,
    /// Measurements by `(grid index, parameter index, value index)`.
    pub measurements: BTreeMap<(usize, usize, usize), Measurement>,
}

impl Table4Run {
    /// Writes `DIR/NAME.json` and the measurement files named in the table
    /// (`DIR/NAME-measurements/...`), each atomically; returns the results path.
    ///
    /// # Errors
    /// [`Table4Error::Io`] if a file cannot be written.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, Table4Error> {
        let r = &self.results;
        for (p, row) in r.table.iter().enumerate() {
            for (which, files) in row.measurements.iter().enumerate() {
                let index = if which == 0 {
                    row.rig.argmin
                } else {
                    row.rig.argmax
                };
                for (v, file) in files.iter().enumerate() {
                    let m = &self.measurements[&(index, p, v)];
                    let path = dir.join(file);
                    m.write_atomic(&path).map_err(|e| match e {
                        RigError::File { path, source } => Table4Error::Io {
                            path,
                            error: source,
                        },
                        other => Table4Error::Io {
                            path: path.clone(),
                            error: std::io::Error::other(other.to_string()),
                        },
                    })?;
                }
            }
        }
        let path = dir.join(format!("{}.json", r.recipe_name));
        r.write_atomic(&path)?;
        Ok(path)
    }
}

/// A finished grid profile as a checkpoint keeps it: its runs and the
/// measurements of its replays by `(parameter, value)` index.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KeptProfile {
    /// The profile's runs.
    pub run: ProfileRun,
    /// Its replays' measurements: `(parameter index, value index, measurement)`.
    pub measurements: Vec<(usize, usize, Measurement)>,
}

/// Where a study keeps its finished profiles, so that an interrupted study
/// resumes where it stopped.
pub trait ProfileStore {
    /// The kept profile of grid index `index`, if a sound one is there.
    fn load(&self, index: usize) -> Option<KeptProfile>;
    /// Keeps a finished profile.
    ///
    /// # Errors
    /// If it cannot be written.
    fn save(&self, kept: &KeptProfile) -> Result<(), Table4Error>;
}

/// Progress of a study: `done` of `total` replays.
pub trait StudyProgress {
    /// One replay finished.
    fn replayed(&mut self, done: usize, total: usize, what: &str);
}

impl<F: FnMut(usize, usize, &str)> StudyProgress for F {
    fn replayed(&mut self, done: usize, total: usize, what: &str) {
        self(done, total, what)
    }
}

/// The drive-applied set points of a replay, matched to the host's records,
/// relative to the first: `(s, mA)`.
fn applied(m: &Measurement, log: &EmulatorLog) -> Option<Vec<(f64, i16)>> {
    let sp = log.setpoints();
    let times: Option<Vec<(f64, i16)>> = m
        .setpoints
        .iter()
        .map(|r| {
            let (lo, hi) = (m.epoch + r.sent, m.epoch + r.acked);
            sp.iter()
                .find(|(t, ma)| *t >= lo && *t <= hi && *ma == r.milliamps)
                .copied()
        })
        .collect();
    let times = times?;
    let t0 = times.first()?.0;
    Some(times.into_iter().map(|(t, ma)| (t - t0, ma)).collect())
}

/// A piecewise-constant signal from applied set points; the last (0 A) ends it.
fn signal_from(applied: &[(f64, i16)]) -> Signal {
    let mut breaks = vec![0.0];
    let mut coefficients = vec![];
    for w in applied.windows(2) {
        breaks.push(w[1].0);
        coefficients.push(f64::from(w[0].1) / 1000.0);
    }
    Signal {
        breaks,
        order: 1,
        channels: 1,
        coefficients,
        hold: 0.0.into(),
    }
}

/// E: RMS over the non-nominal values of `x − x_nominal`.
fn rms_from_nominal(x: &[f64], nominal: usize) -> f64 {
    let d: Vec<f64> = x
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != nominal)
        .map(|(_, v)| v - x[nominal])
        .collect();
    (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt()
}

/// The model's E (nominal timing and currents) for `profile` at every value
/// of each parameter, in the recipe's order.
fn model_e(runner: &Runner<'_>, profile: &[f64]) -> Vec<Option<f64>> {
    let r = &runner.recipe.loaded.recipe;
    let params = r.plant.parameters();
    let signal = Signal::piecewise_constant(r.task.stroke_time, profile);
    runner
        .recipe
        .study
        .parameters
        .iter()
        .map(|p| {
            let i = params.iter().position(|q| q.name == p.name)?;
            let nominal = runner.recipe.nominal(&p.name)?;
            let inominal = p.values.iter().position(|&v| same(v, nominal))?;
            let rests: Option<Vec<f64>> = p
                .values
                .iter()
                .map(|&v| {
                    let mut values = runner.values.clone();
                    values[i] = v;
                    runner.model(&values, &signal).ok()
                })
                .collect();
            Some(rms_from_nominal(&rests?, inominal))
        })
        .collect()
}

/// The dense model curve over the grid's range.
fn model_curve(
    runner: &Runner<'_>,
    grid: &Grid,
    control: &dyn Control,
) -> Result<Vec<CurvePoint>, Table4Error> {
    let n = runner.recipe.study.curve_points;
    if n == 0 {
        return Ok(vec![]);
    }
    let firsts = crate::grid::solve::linspace(grid.range.0, grid.range.1, n);
    Ok(
        crate::grid::solve::solve_at(runner.recipe, &firsts, control)?
            .into_iter()
            .map(|g| CurvePoint {
                first: g.first,
                e: match &g.profile {
                    Some(z) => model_e(runner, z),
                    None => vec![None; runner.recipe.study.parameters.len()],
                },
                profile: g.profile,
            })
            .collect(),
    )
}

struct Runner<'a> {
    recipe: Table4<'a>,
    values: Vec<f64>,
    counter: u64,
}

impl Runner<'_> {
    fn model(&self, values: &[f64], signal: &Signal) -> Result<f64, String> {
        let r = &self.recipe.loaded.recipe;
        r.plant
            .simulate(values, r.actuator.as_ref(), signal, &r.task)
            .map(|o| o.rest_position[0])
            .map_err(|e| e.to_string())
    }

    /// One replay on a fresh emulated rig with the parameter's extra.
    fn replay(
        &mut self,
        profile: &[f64],
        parameter: &str,
        value: f64,
        context: &str,
        interrupt: &crate::Interrupt,
    ) -> Result<(Replay, Measurement), Table4Error> {
        let recipe = self.recipe;
        let nominal = recipe.nominal(parameter).unwrap_or(f64::NAN);
        let extra = value - nominal;
        let (dc, dj) = if parameter == "inertia" {
            (0.0, extra)
        } else {
            (extra, 0.0)
        };
        let rig = &recipe.study.rig;
        let mut options = recipe.replay_options();
        options.interrupt = interrupt.clone();
        let stroke_time = recipe.loaded.recipe.task.stroke_time;
        let mut attempts = 0;
        // Replay k's noise seed is `seed + k`; a rerun after a host stall
        // replays the same noise, so a stall changes no later replay.
        let seed_offset = self.counter;
        self.counter += 1;
        let (m, log, truth) = loop {
            attempts += 1;
            let clock: Arc<dyn Clock> = rig.clock.start();
            let emu = EmulatorConfig {
                framing: rig.framing,
                arm: recipe.arm_config(dc, dj, seed_offset),
                ..EmulatorConfig::default()
            };
            let fail = |e: RigError| Table4Error::Rig {
                context: context.to_string(),
                error: Box::new(e),
            };
            let (handle, pipe) = Emulator::spawn_memory(emu, clock.clone()).map_err(fail)?;
            let driver = Epos2Config {
                link: LinkConfig {
                    framing: rig.framing,
                    reply_timeout: rig.reply_timeout,
                    ..LinkConfig::default()
                },
                gear_ratio: recipe.nominal("gear_ratio").unwrap_or(f64::NAN),
                ..Epos2Config::default()
            };
            let mut drive = Epos2::new(Box::new(pipe), driver, clock);
            match replay(&mut drive, profile, stroke_time, &options) {
                Ok(m) => {
                    drop(drive);
                    let truth = handle.arm().joint;
                    break (m, handle.stop(), truth);
                }
                // On an in-memory pipe with no fault injected these mean
                // the host stalled (a loaded machine): run it again.
                Err(e)
                    if matches!(e.kind(), "late_setpoint" | "no_reply" | "state_timeout")
                        && attempts < rig.attempts => {}
                Err(e) => return Err(fail(e)),
            }
        };
        let bad = |message: String| Table4Error::Simulation {
            context: context.to_string(),
            message,
        };
        let applied = applied(&m, &log)
            .ok_or_else(|| bad("a set point is missing from the emulator's log".into()))?;
        let mut values = self.values.clone();
        let i = recipe
            .loaded
            .recipe
            .plant
            .parameters()
            .iter()
            .position(|p| p.name == parameter)
            .expect("validated parameter");
        values[i] = value;
        let model = self.model(&values, &Signal::piecewise_constant(stroke_time, profile));
        let model_applied = self.model(&values, &signal_from(&applied));
        let r = Replay {
            value,
            nominal: same(value, nominal),
            extra,
            final_position: m.final_position.unwrap_or(f64::NAN),
            final_counts: m.final_counts.unwrap_or(0),
            true_position: truth,
            model: model.map_err(|e| bad(format!("the model at the nominal timing: {e}")))?,
            model_applied: model_applied
                .map_err(|e| bad(format!("the model at the applied timing: {e}")))?,
            applied,
            rest_time: m.rest_time.unwrap_or(f64::NAN),
            max_late: m.setpoints.iter().map(|s| s.late_by).fold(0.0, f64::max),
            attempts,
        };
        Ok((r, m))
    }
}

/// Replays every feasible profile of `grid` on the emulated rig, at every
/// value of every parameter of the recipe (one at a time, a fresh emulated
/// drive per replay, an in-memory pipe and the recipe's clock,
/// [`study.rig.clock`](crate::grid::RigSpec::clock)), computes E on
/// the rig and on the exact model, and Table IV.
///
/// # Errors
/// [`Table4Error::Rig`] if a replay fails (after the retries for timing),
/// [`Table4Error::Simulation`] if the model cannot simulate a profile.
pub fn run_study(
    recipe: Table4<'_>,
    grid: &Grid,
    progress: &mut dyn StudyProgress,
) -> Result<Table4Run, Table4Error> {
    run_study_with(
        recipe,
        grid,
        &crate::Interrupt::default(),
        &equifinal_core::Unlimited,
        progress,
        None,
    )
}

/// [`run_study`] that stops when `interrupt` is raised (checked by every
/// replay, every sample period), whose model-curve solves report to
/// `control`, and that takes finished profiles from `store` and saves each
/// profile it replays there.
///
/// # Errors
/// As [`run_study`]; an interrupted replay is [`Table4Error::Rig`] with
/// [`RigError::Interrupted`].
pub fn run_study_with(
    recipe: Table4<'_>,
    grid: &Grid,
    interrupt: &crate::Interrupt,
    control: &dyn Control,
    progress: &mut dyn StudyProgress,
    store: Option<&dyn ProfileStore>,
) -> Result<Table4Run, Table4Error> {
    let started = std::time::Instant::now();
    let r = &recipe.loaded.recipe;
    let study = recipe.study;
    let params = r.plant.parameters();
    let mut runner = Runner {
        recipe,
        values: params.iter().map(|p| p.nominal).collect(),
        counter: 0,
    };
    let total = grid.feasible().count()
        * study
            .parameters
            .iter()
            .map(|p| p.values.len())
            .sum::<usize>();
    let mut done = 0;
    let mut measurements = BTreeMap::new();
    let mut profiles = Vec::new();
    let per_profile: usize = study.parameters.iter().map(|p| p.values.len()).sum();
    for (g, profile) in grid.feasible() {
        if let Some(kept) = store
            .and_then(|s| s.load(g.index))
            .filter(|k| k.run.profile == profile && k.measurements.len() == per_profile)
        {
            // Replay k's noise seed is `seed + k`: the replays skipped
            // still count, so later replays keep their seeds.
            runner.counter += per_profile as u64;
            for (pi, vi, m) in kept.measurements {
                measurements.insert((g.index, pi, vi), m);
            }
            done += per_profile;
            progress.replayed(
                done,
                total,
                &format!("profile {} restored from the checkpoint", g.index),
            );
            profiles.push(kept.run);
            continue;
        }
        let mut runs = Vec::new();
        for (pi, p) in study.parameters.iter().enumerate() {
            let nominal = recipe.nominal(&p.name).unwrap_or(f64::NAN);
            let inominal = p
                .values
                .iter()
                .position(|&v| same(v, nominal))
                .expect("validated: one nominal value");
            let mut replays = Vec::new();
            for (vi, &value) in p.values.iter().enumerate() {
                let what = format!(
                    "profile {} (first set point {:+.4} A), {} = {value}",
                    g.index, g.first, p.name
                );
                let (rep, mut m) = runner.replay(profile, &p.name, value, &what, interrupt)?;
                m.label = what.clone();
                measurements.insert((g.index, pi, vi), m);
                replays.push(rep);
                done += 1;
                progress.replayed(done, total, &what);
            }
            let col = |f: fn(&Replay) -> f64| replays.iter().map(f).collect::<Vec<f64>>();
            runs.push(ParameterRun {
                parameter: p.name.clone(),
                e_rig: rms_from_nominal(&col(|x| x.final_position), inominal),
                e_model: rms_from_nominal(&col(|x| x.model), inominal),
                e_model_applied: rms_from_nominal(&col(|x| x.model_applied), inominal),
                replays,
            });
        }
        let run = ProfileRun {
            index: g.index,
            first: g.first,
            profile: profile.to_vec(),
            parameters: runs,
        };
        if let Some(s) = store {
            let mine = measurements
                .range((g.index, 0, 0)..(g.index + 1, 0, 0))
                .map(|(&(_, pi, vi), m)| (pi, vi, m.clone()))
                .collect();
            s.save(&KeptProfile {
                run: run.clone(),
                measurements: mine,
            })?;
        }
        profiles.push(run);
    }
    let mut table = Vec::new();
    for (pi, p) in study.parameters.iter().enumerate() {
        let runs: Vec<(usize, &ParameterRun)> = profiles
            .iter()
            .map(|q| (q.index, &q.parameters[pi]))
            .collect();
        let ext = |f: fn(&ParameterRun) -> f64| Extremes::of(runs.iter().map(|(i, x)| (*i, f(x))));
        let (Some(rig), Some(model), Some(model_applied)) = (
            ext(|x| x.e_rig),
            ext(|x| x.e_model),
            ext(|x| x.e_model_applied),
        ) else {
            return Err(
                recipe.invalid("grid", "no feasible profile: nothing to replay".to_string())
            );
        };
        let worst = |f: fn(&ParameterRun) -> f64| {
            runs.iter()
                .map(|(_, x)| (x.e_rig - f(x)).abs())
                .fold(0.0, f64::max)
        };
        let meta = params.iter().find(|q| q.name == p.name).expect("validated");
        let files = |which: &str| {
            p.values
                .iter()
                .enumerate()
                .map(|(vi, _)| format!("{}-measurements/{}-{which}-{vi}.json", r.name, p.name))
                .collect::<Vec<String>>()
        };
        table.push(Table4Row {
            parameter: p.name.clone(),
            symbol: meta.symbol.clone(),
            unit: meta.unit.clone(),
            values: p.values.clone(),
            max_rig_vs_model: worst(|x| x.e_model),
            max_rig_vs_model_applied: worst(|x| x.e_model_applied),
            rig,
            model,
            model_applied,
            reference: recipe.reference(&p.name),
            measurements: [files("minimised"), files("maximised")],
        });
    }
    let model_curve = model_curve(&runner, grid, control)?;
    let arm = recipe.arm_config(0.0, 0.0, 0);
    Ok(Table4Run {
        results: Table4Results {
            format: TABLE4_FORMAT,
            rig_version: env!("CARGO_PKG_VERSION").to_string(),
            recipe_name: r.name.clone(),
            recipe_file: recipe.loaded.path.display().to_string(),
            recipe_text: recipe.loaded.text.clone(),
            rig: format!(
                "emulated EPOS2 ({}, in-memory pipe, {} clock): backlash {} rad, {} pulses/turn, current-loop lag {} s",
                study.rig.framing,
                study.rig.clock.name(),
                arm.backlash,
                arm.encoder_pulses,
                arm.current_lag
            ),
            counts_per_rad: arm.counts_per_rad(),
            backlash: arm.backlash,
            grid: grid.clone(),
            profiles,
            table,
            model_curve,
            wall_time_s: started.elapsed().as_secs_f64(),
        },
        measurements,
    })
}
