//! `equifinal replay`, `equifinal rig emulate` and `equifinal rig table4`:
//! the hardware side, through the rig plugin.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Subcommand, ValueEnum};
use equifinal_plot::{
    ALLOWABLE_ERROR, Fig6Column, Fig6Data, Fig6Run, Fig7Data, Fig7Series, Format, fig6, fig7,
};
use equifinal_rig::cli::{ReplayCommand, emulate_command, install_interrupt, replay_command};
use equifinal_rig::emulator::ArmConfig;
use equifinal_rig::grid::{
    LoadedTable4, Table4Results, Table4Row, profiles, render_table, run_study,
};
use equifinal_rig::{EmulatorConfig, Framing, Interrupt, Measurement};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The serial framing, as a command-line value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FramingArg {
    /// EPOS2 RS232: 'O'/'F' handshake.
    Rs232,
    /// EPOS2 USB / EPOS4: DLE/STX and byte stuffing.
    Usb,
}

impl From<FramingArg> for Framing {
    fn from(f: FramingArg) -> Self {
        match f {
            FramingArg::Rs232 => Framing::Rs232,
            FramingArg::Usb => Framing::Usb,
        }
    }
}

/// `equifinal rig …`.
#[derive(Debug, Subcommand)]
pub enum RigCommand {
    /// Serve an emulated EPOS2 (with the paper's arm) on a new pty until
    /// Ctrl-C; prints the device path to pass to `equifinal replay --port`.
    Emulate {
        /// Framing the emulated drive speaks.
        #[arg(long, value_enum, default_value = "rs232")]
        framing: FramingArg,
        /// Coulomb friction added to Table I's, N·m (Table III: 0, 0.03, 0.06).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        extra_coulomb: f64,
        /// Inertia added to Table I's, kg·m² (Table III: 0, 0.02, 0.04).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        extra_inertia: f64,
        /// Seed of the emulator's noise.
        #[arg(long, default_value_t = ArmConfig::default().seed)]
        seed: u64,
    },
    /// The paper's hardware experiment (Table IV, Figs. 6 and 7) on the
    /// emulated rig: build the grid of 32 profiles, replay each at Table
    /// III's values, write DIR/NAME.json, the measurements of the extreme
    /// profiles and the figures.
    Table4 {
        /// The Table IV recipe (TOML), e.g. experiments/table4.toml.
        recipe: PathBuf,
        /// Directory for the results, measurements and figures.
        #[arg(long, default_value = "results")]
        out: PathBuf,
    },
}

/// Runs `equifinal rig …`.
pub fn run(command: RigCommand) -> anyhow::Result<ExitCode> {
    match command {
        RigCommand::Emulate {
            framing,
            extra_coulomb,
            extra_inertia,
            seed,
        } => emulate(framing.into(), extra_coulomb, extra_inertia, seed),
        RigCommand::Table4 { recipe, out } => table4(&recipe, &out),
    }
}

/// `equifinal rig emulate`.
fn emulate(
    framing: Framing,
    extra_coulomb: f64,
    extra_inertia: f64,
    seed: u64,
) -> anyhow::Result<ExitCode> {
    let config = EmulatorConfig {
        framing,
        arm: ArmConfig {
            extra_coulomb_friction: extra_coulomb,
            extra_inertia,
            seed,
            ..ArmConfig::default()
        },
        ..EmulatorConfig::default()
    };
    let stop = install_interrupt()?;
    let mut out = std::io::stdout();
    emulate_command(config, stop, &mut out)?;
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}

/// The `type` tag of a serialised component.
fn type_tag(value: Option<serde_json::Value>) -> String {
    value
        .and_then(|v| v.get("type").and_then(|t| t.as_str()).map(str::to_string))
        .unwrap_or_default()
}

/// `equifinal replay RESULTS --case NAME --port PORT [--repeat K] [--dry-run] [--framing F] [--out DIR]`.
pub fn replay(
    results: &Path,
    case: &str,
    port: Option<&str>,
    repeat: usize,
    dry_run: bool,
    framing: Framing,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let (stored, plan, planned) = super::simulate::load_case(results, case)?;
    let r = &plan.recipes[planned.recipe].recipe;
    let kind = type_tag(serde_json::to_value(&r.parameterisation).ok());
    if kind != "piecewise_constant" {
        bail!(
            "{}: case `{case}` has a `{kind}` parameterisation; the rig replays set points, so only `piecewise_constant` profiles can be replayed",
            results.display()
        );
    }
    if r.actuator.command_unit() != "A" {
        bail!(
            "{}: case `{case}` commands {} ({}); the EPOS2 runs in Current Mode, so only a `current` actuator can be replayed",
            results.display(),
            r.actuator.command_name(),
            r.actuator.command_unit()
        );
    }
    let stroke_time = r.task.stroke_time;
    let signal = r.parameterisation.signal(&stored.z, stroke_time);
    if signal.order != 1 || signal.coefficients != stored.z {
        bail!(
            "{}: case `{case}`: its signal is not the decision vector as set points",
            results.display()
        );
    }
    if !stored.feasible {
        eprintln!(
            "warning: case `{case}` is not feasible (nominal residual {:.2e}): the nominal motion does not end at the goal at rest",
            stored.nominal.max_residual
        );
    }
    let port = match (port, dry_run) {
        (Some(p), _) => p.to_string(),
        (None, true) => "(dry run)".to_string(),
        (None, false) => bail!("--port is required unless --dry-run"),
    };
    let mut cmd = ReplayCommand::new(&port, case, stored.z.clone(), stroke_time);
    cmd.repeat = repeat;
    cmd.dry_run = dry_run;
    cmd.out_dir = Some(out.to_path_buf());
    cmd.driver.link.framing = framing;
    cmd.options.limits.max_current = r.actuator.limit();
    if let Some(n) = r.plant.parameters().iter().find(|p| p.name == "gear_ratio") {
        cmd.driver.gear_ratio = n.nominal;
    }
    cmd.options.interrupt = Interrupt::new(install_interrupt()?);
    println!(
        "case {case}: {} set points over {stroke_time} s, |I| ≤ {} A{}",
        stored.z.len(),
        cmd.options.limits.max_current,
        if dry_run {
            ", dry run against the emulator (nothing is written)"
        } else {
            ""
        }
    );
    let mut report = std::io::stdout();
    let measurements = replay_command(&cmd, &mut report, Box::new(std::io::stdout()))
        .with_context(|| format!("replaying case `{case}` of {}", results.display()))?;
    report.flush()?;
    if measurements.len() > 1 {
        let ends: Vec<f64> = measurements
            .iter()
            .filter_map(|m| m.final_position)
            .collect();
        println!(
            "{} replays: final positions {}",
            ends.len(),
            ends.iter()
                .map(|p| format!("{p:+.5}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A progress bar over replays, hidden when stderr is not a terminal.
fn bar() -> ProgressBar {
    let bar = ProgressBar::hidden();
    if std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::stderr());
    }
    bar.set_style(
        ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} replays  {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

/// `equifinal rig table4 RECIPE [--out DIR]`.
pub(crate) fn table4(recipe: &Path, out: &Path) -> anyhow::Result<ExitCode> {
    let loaded = LoadedTable4::load(recipe)?;
    let grid = profiles(&loaded)?;
    let feasible = grid.feasible().count();
    println!(
        "grid: {} first set points in [{:+.4}, {:+.4}] A, {feasible} with a profile, {} without a solution within ±{} A{}",
        grid.profiles.len(),
        grid.range.0,
        grid.range.1,
        grid.infeasible(),
        loaded.limit(),
        grid.scan_infeasible.map_or(String::new(), |n| format!(
            " (span = feasible: {n} of {} over [{:+}, {:+}] A had none)",
            grid.profiles.len(),
            grid.asked.0,
            grid.asked.1
        ))
    );
    let bar = bar();
    let study = run_study(
        &loaded,
        &grid,
        &mut |done: usize, total: usize, what: &str| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            bar.set_message(what.to_string());
        },
    );
    bar.finish_and_clear();
    let study = study?;
    let path = study.write(out)?;
    print!("{}", render_table(&study.results));
    println!("results: {}", path.display());
    let res = Table4Results::read(&path)?;
    let dir = out.join(format!("{}-figures", res.recipe_name));
    for file in figures(&res, out, &dir)? {
        println!("figure: {}", file.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// A step polyline of set points `levels` over `stroke_time`, then 0 until `t_end`.
fn steps(levels: &[f64], stroke_time: f64, t_end: f64) -> Vec<(f64, f64)> {
    let n = levels.len() as f64;
    let mut v = Vec::new();
    for (k, &l) in levels.iter().enumerate() {
        v.push((stroke_time * k as f64 / n, l));
        v.push((stroke_time * (k + 1) as f64 / n, l));
    }
    v.push((stroke_time, 0.0));
    v.push((t_end.max(stroke_time), 0.0));
    v
}

/// One replay of a measurement file, for Fig. 6.
fn fig6_run(m: &Measurement, label: String, change: f64) -> Fig6Run {
    let t_end = m.samples.last().map_or(m.stroke_time, |s| s.t);
    let mut commanded = Vec::new();
    let mut level = 0.0;
    for s in &m.setpoints {
        commanded.push((s.acked, level));
        commanded.push((s.acked, s.commanded));
        level = s.commanded;
    }
    commanded.push((t_end, level));
    let mut position: Vec<(f64, f64)> = m.samples.iter().map(|s| (s.t, s.position)).collect();
    if let (Some(p), Some(last)) = (m.final_position, position.last().copied()) {
        position.push((last.0, p));
    }
    Fig6Run {
        label,
        change,
        commanded,
        actual: m.samples.iter().map(|s| (s.t, s.current)).collect(),
        position,
    }
}

/// Fig. 6 of one parameter's row, from the measurement files beside the results.
fn fig6_data(res: &Table4Results, row: &Table4Row, base: &Path) -> anyhow::Result<Fig6Data> {
    let recipe = LoadedTable4::from_text(Path::new(&res.recipe_file), res.recipe_text.clone())?;
    let stroke_time = recipe.recipe.task.stroke_time;
    let nominal = recipe.nominal(&row.parameter).unwrap_or(f64::NAN);
    let extremes = [
        ("minimised", row.rig.argmin, row.model.argmin),
        ("maximised", row.rig.argmax, row.model.argmax),
    ];
    let mut columns = Vec::new();
    for (k, (word, index, model_index)) in extremes.into_iter().enumerate() {
        let run = res
            .run(index, &row.parameter)
            .with_context(|| format!("grid profile {index} is not in the results"))?;
        let profile = &res
            .profiles
            .iter()
            .find(|p| p.index == index)
            .expect("run found")
            .profile;
        let mut runs = Vec::new();
        let mut t_end: f64 = stroke_time;
        for (file, value) in row.measurements[k].iter().zip(&row.values) {
            let path = base.join(file);
            let m = Measurement::read(&path)?;
            t_end = t_end.max(m.samples.last().map_or(0.0, |s| s.t));
            let label = format!(
                "{} = {} {}{}",
                row.symbol,
                value,
                row.unit,
                if (value - nominal).abs() < 1e-12 {
                    " (nominal)"
                } else {
                    ""
                }
            );
            runs.push(fig6_run(&m, label, (value - nominal) / nominal));
        }
        let model_profile = &res
            .profiles
            .iter()
            .find(|p| p.index == model_index)
            .context("the model's extreme profile is not in the results")?
            .profile;
        columns.push(Fig6Column {
            heading: format!(
                "{word}: I = {} A, E = {:.4} rad",
                profile
                    .iter()
                    .map(|v| format!("{v:+.3}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                run.e_rig
            ),
            runs,
            simulated: Some(steps(model_profile, stroke_time, t_end)),
            simulated_label: if model_index == index {
                format!("model's {word} (the same)")
            } else {
                format!("model's {word}: I₁ = {:+.3} A", model_profile[0])
            },
        });
    }
    let [a, b]: [Fig6Column; 2] = columns.try_into().expect("two columns");
    Ok(Fig6Data {
        title: format!(
            "Emulated rig, {} varied: the grid profiles of least and most E",
            row.symbol
        ),
        columns: [a, b],
        stroke_time,
        limit: recipe.limit(),
        goal: recipe.recipe.task.travel(0),
    })
}

/// Fig. 7 from the results.
fn fig7_data(res: &Table4Results) -> Fig7Data {
    let series = res
        .table
        .iter()
        .enumerate()
        .map(|(pi, row)| {
            let runs: Vec<(f64, f64, f64)> = res
                .profiles
                .iter()
                .filter_map(|p| {
                    let r = p.parameters.iter().find(|r| r.parameter == row.parameter)?;
                    Some((p.first, r.e_rig, r.e_model))
                })
                .collect();
            let values: Vec<String> = row.values.iter().map(|v| v.to_string()).collect();
            Fig7Series {
                label: format!("{} ∈ {{{}}} {}", row.symbol, values.join(", "), row.unit),
                rig: runs.iter().map(|r| (r.0, r.1)).collect(),
                model: runs.iter().map(|r| (r.0, r.2)).collect(),
                model_curve: res
                    .model_curve
                    .iter()
                    .filter_map(|c| Some((c.first, c.e.get(pi).copied().flatten()?)))
                    .collect(),
                reference: row.reference.as_ref().map(|x| (x.e_min, x.e_max)),
            }
        })
        .collect();
    let source = res
        .table
        .iter()
        .filter_map(|r| r.reference.as_ref())
        .map(|x| x.source.clone())
        .find(|s| !s.is_empty())
        .unwrap_or_else(|| "reference".into());
    Fig7Data {
        title: format!(
            "E of the {} grid profiles on the emulated rig and the model",
            res.profiles.len()
        ),
        series,
        allowable: Some(ALLOWABLE_ERROR),
        reference_source: source,
    }
}

/// Draws Fig. 6 (one per parameter) and Fig. 7 into `dir`, reading the
/// measurement files relative to `base`; returns the files written.
fn figures(res: &Table4Results, base: &Path, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for row in &res.table {
        let data =
            fig6_data(res, row, base).with_context(|| format!("Fig. 6 of {}", row.parameter))?;
        for format in Format::ALL {
            files.push(fig6(
                &data,
                &dir.join(format!("fig6-{}", row.parameter)),
                format,
            )?);
        }
    }
    let data = fig7_data(res);
    for format in Format::ALL {
        files.push(fig7(&data, &dir.join("fig7"), format)?);
    }
    Ok(files)
}
