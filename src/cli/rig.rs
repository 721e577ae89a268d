//! `equifinal replay`, `equifinal rig emulate` and `equifinal rig table4`:
//! the hardware side, through the rig plugin.

use super::out::{errln, outln};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Subcommand, ValueEnum};
use equifinal_rig::cli::{ReplayCommand, emulate_command, install_interrupt, replay_command};
use equifinal_rig::emulator::ArmConfig;
use equifinal_rig::{EmulatedClock, EmulatorConfig, Framing, Interrupt};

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

/// The clock of a dry run, as a command-line value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// The simulated clock: only waiting moves it, so a dry run repeats.
    Simulated,
    /// Real elapsed time with the waiting skipped: serial I/O takes its
    /// real time, so late set points show.
    Fast,
}

impl From<ClockArg> for EmulatedClock {
    fn from(c: ClockArg) -> Self {
        match c {
            ClockArg::Simulated => EmulatedClock::Simulated,
            ClockArg::Fast => EmulatedClock::Fast,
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
    /// emulated rig: the same as `equifinal run RECIPE --plots`.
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

/// `equifinal replay RESULTS --case NAME --port PORT [--repeat K] [--dry-run [--clock C]] [--framing F] [--out DIR]`:
/// `dry_run` is the dry run's clock, `None` on hardware.
pub fn replay(
    results: &Path,
    case: &str,
    port: Option<&str>,
    repeat: usize,
    dry_run: Option<EmulatedClock>,
    framing: Framing,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let (stored, plan, planned) = super::simulate::load_case(results, case)?;
    let r = &plan.recipes[planned.recipe].recipe;
    let joints = r.plant.joints();
    if joints.len() != 1 {
        bail!(
            "{}: case `{case}` drives {} joints ({}); the rig has one motor, so only one-joint cases can be replayed",
            results.display(),
            joints.len(),
            joints
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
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
        errln!(
            "warning: case `{case}` is not feasible (nominal residual {:.2e}): the nominal motion does not end at the goal at rest",
            stored.nominal.max_residual
        );
    }
    let port = match (port, dry_run) {
        (Some(p), _) => p.to_string(),
        (None, Some(_)) => "(dry run)".to_string(),
        (None, None) => bail!("--port is required unless --dry-run"),
    };
    let mut cmd = ReplayCommand::new(&port, case, stored.z.clone(), stroke_time);
    cmd.repeat = repeat;
    cmd.dry_run = dry_run.is_some();
    if let Some(clock) = dry_run {
        cmd.clock = clock;
    }
    cmd.out_dir = Some(out.to_path_buf());
    cmd.driver.link.framing = framing;
    cmd.options.limits.max_current = r.actuator.limit();
    if let Some(n) = r.plant.parameters().iter().find(|p| p.name == "gear_ratio") {
        cmd.driver.gear_ratio = n.nominal;
    }
    cmd.options.interrupt = Interrupt::new(install_interrupt()?);
    outln!(
        "case {case}: {} set points over {stroke_time} s, |I| ≤ {} A{}",
        stored.z.len(),
        cmd.options.limits.max_current,
        match dry_run {
            Some(clock) => format!(
                ", dry run against the emulator on the {} clock (nothing is written)",
                clock.name()
            ),
            None => String::new(),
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
        outln!(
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

/// `equifinal rig table4 RECIPE [--out DIR]`: `equifinal run RECIPE --plots`.
pub(crate) fn table4(recipe: &Path, out: &Path) -> anyhow::Result<ExitCode> {
    super::run::run(
        recipe,
        out,
        &super::run::RunOptions {
            plots: true,
            ..Default::default()
        },
    )
}
