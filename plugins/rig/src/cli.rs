//! Functions the `equifinal` binary wires to `equifinal replay` and
//! `equifinal rig emulate`.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::EmulatedClock;
use crate::Measurement;
use crate::ReplayOptions;
use crate::RigError;
use crate::clock::WallClock;
use crate::emulator::{Emulator, EmulatorConfig, EmulatorLog};
use crate::{Epos2, Epos2Config};
use crate::{check_profile, replay};

/// Raises the returned flag on SIGINT (Ctrl-C) and SIGTERM, for
/// [`ReplayOptions::interrupt`] and [`emulate_command`].
///
/// # Errors
/// [`RigError::System`] if the handlers cannot be installed.
pub fn install_interrupt() -> Result<Arc<AtomicBool>, RigError> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, flag.clone()).map_err(|source| RigError::System {
            what: "installing the SIGINT/SIGTERM handler",
            source,
        })?;
    }
    Ok(flag)
}

/// What `equifinal replay RESULTS --case NAME --port PORT [--repeat K] [--dry-run]` runs.
#[derive(Debug, Clone)]
pub struct ReplayCommand {
    /// Serial device, e.g. `/dev/ttyUSB0` (ignored in a dry run).
    pub port: String,
    /// Baud rate (EPOS2 RS232 default 115 200).
    pub baud: u32,
    /// Label stored in each measurement and used in file names, e.g. the case name.
    pub label: String,
    /// The profile, A per segment (a piecewise-constant case's decision vector).
    pub profile: Vec<f64>,
    /// Stroke time, s.
    pub stroke_time: f64,
    /// How many replays (≥ 1).
    pub repeat: usize,
    /// Whether every second replay plays the negated profile, bringing the
    /// arm back to where it started (there and back).
    pub return_stroke: bool,
    /// Print the frames instead of touching hardware: the driver runs
    /// against the emulator on an in-memory pipe, faster than real time,
    /// and nothing is written to disk.
    pub dry_run: bool,
    /// The clock a dry run's driver and emulator share (ignored on
    /// hardware, which the wall clock paces): simulated by default, so a
    /// dry run gives the same measurement every time.
    pub clock: EmulatedClock,
    /// Print every request on hardware too (a dry run always prints them).
    pub print_frames: bool,
    /// Directory for the measurement files `LABEL-K.json` (`None`: don't write).
    pub out_dir: Option<PathBuf>,
    /// Driver settings (framing, node, gear ratio, timeouts).
    pub driver: Epos2Config,
    /// Replay settings (limits, sampling, rest test).
    pub options: ReplayOptions,
}

impl ReplayCommand {
    /// A command with default driver and replay settings.
    pub fn new(port: &str, label: &str, profile: Vec<f64>, stroke_time: f64) -> Self {
        ReplayCommand {
            port: port.to_string(),
            baud: 115_200,
            label: label.to_string(),
            profile,
            stroke_time,
            repeat: 1,
            return_stroke: true,
            dry_run: false,
            clock: EmulatedClock::default(),
            print_frames: false,
            out_dir: None,
            driver: Epos2Config::default(),
            options: ReplayOptions::default(),
        }
    }

    /// The file for replay `k` (1-based): `OUT/LABEL-k.json`, with `/` in
    /// the label replaced by `_`.
    pub fn path(&self, k: usize) -> Option<PathBuf> {
        let safe: String = self
            .label
            .chars()
            .map(|c| {
                if c.is_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        self.out_dir
            .as_ref()
            .map(|d| d.join(format!("{safe}-{k}.json")))
    }
}

/// Runs a [`ReplayCommand`]: `repeat` replays, each measurement written
/// atomically (an aborted one too, with what it recorded), one summary line
/// per replay on `report`; in a dry run every request is printed on `frames`.
///
/// # Errors
/// The first replay that fails ([`RigError::Aborted`] with its measurement),
/// a refused profile before anything is sent, or a file that cannot be written.
pub fn replay_command(
    cmd: &ReplayCommand,
    report: &mut dyn Write,
    frames: Box<dyn Write + Send>,
) -> Result<Vec<Measurement>, RigError> {
    if cmd.repeat == 0 {
        return Err(RigError::Invalid {
            field: "repeat",
            message: "must be at least 1".into(),
        });
    }
    cmd.options.validate()?;
    check_profile(&cmd.profile, cmd.stroke_time, &cmd.options.limits)?;
    // Keep the emulator alive for the whole dry run.
    let mut _emulator = None;
    let mut rig = if cmd.dry_run {
        let clock = cmd.clock.start();
        let emu = EmulatorConfig {
            framing: cmd.driver.link.framing,
            ..EmulatorConfig::default()
        };
        let (handle, pipe) = Emulator::spawn_memory(emu, clock.clone())?;
        _emulator = Some(handle);
        let mut rig = Epos2::new(Box::new(pipe), cmd.driver.clone(), clock);
        rig.set_tap(frames);
        rig
    } else {
        let mut rig = Epos2::open(&cmd.port, cmd.baud, cmd.driver.clone())?;
        if cmd.print_frames {
            rig.set_tap(frames);
        }
        rig
    };
    let negated: Vec<f64> = cmd.profile.iter().map(|x| -x).collect();
    let mut all = vec![];
    for k in 1..=cmd.repeat {
        let profile = if cmd.return_stroke && k % 2 == 0 {
            &negated
        } else {
            &cmd.profile
        };
        let result = replay(&mut rig, profile, cmd.stroke_time, &cmd.options);
        let (mut m, err) = match result {
            Ok(m) => (m, None),
            Err(RigError::Aborted { cause, measurement }) => (*measurement, Some(*cause)),
            Err(other) => return Err(other),
        };
        m.label = cmd.label.clone();
        m.dry_run = cmd.dry_run;
        if m.dry_run {
            m.rig = format!("dry run: {} against the emulator", m.rig);
        }
        let path = if cmd.dry_run { None } else { cmd.path(k) };
        if let Some(p) = &path {
            m.write_atomic(p)?;
        }
        let _ = writeln!(report, "{}", summary_line(k, &m, path.as_ref()));
        if let Some(cause) = err {
            return Err(RigError::Aborted {
                cause: Box::new(cause),
                measurement: Box::new(m),
            });
        }
        all.push(m);
    }
    Ok(all)
}

fn summary_line(k: usize, m: &Measurement, path: Option<&PathBuf>) -> String {
    let written = path.map_or(String::new(), |p| format!(" → {}", p.display()));
    let late = m.setpoints.iter().map(|s| s.late_by).fold(0.0f64, f64::max);
    match (m.completed, m.final_position) {
        (true, Some(p)) => format!(
            "replay {k}: final position {p:+.5} rad, at rest at t = {:.3} s, {} samples, set points at most {:.2} ms late{written}",
            m.rest_time.unwrap_or(f64::NAN),
            m.samples.len(),
            late * 1e3
        ),
        _ => format!(
            "replay {k}: ABORTED ({}) after {} samples; safe stop {}{written}",
            m.faults.last().map_or("?", |f| f.message.as_str()),
            m.samples.len(),
            m.safe_stop
                .as_ref()
                .map_or("not attempted".into(), |s| s.summary())
        ),
    }
}

/// What `equifinal rig emulate` runs: an emulated EPOS2 on a new pty, paced
/// by the wall clock, until `stop` is raised. Prints the device path to
/// open (`--port`) on `report`, and returns the log.
///
/// # Errors
/// [`RigError::Open`] if no pty can be made; [`RigError::Invalid`] for a bad configuration.
pub fn emulate_command(
    config: EmulatorConfig,
    stop: Arc<AtomicBool>,
    report: &mut dyn Write,
) -> Result<EmulatorLog, RigError> {
    let framing = config.framing;
    let (handle, slave, path) = Emulator::spawn_pty(config, Arc::new(WallClock::new()))?;
    let _ = writeln!(
        report,
        "emulated EPOS2 ({framing}, node any) on {path}; replay with --port {path}; Ctrl-C to stop"
    );
    // The pty's slave end stays open here so the device exists while a
    // replay opens and closes it; nothing reads from it.
    let _slave = slave;
    while !stop.load(Ordering::SeqCst) && handle.running() {
        std::thread::sleep(Duration::from_millis(50));
    }
    let log = handle.stop();
    let _ = writeln!(
        report,
        "emulator stopped: {} requests served, {} events",
        log.requests.len(),
        log.events.len()
    );
    Ok(log)
}
