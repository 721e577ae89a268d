//! The [`Rig`] trait: what a replay needs from a drive and its arm.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::clock::Clock;
use crate::link::LinkStats;
use crate::measurement::Measurement;
use crate::protocol::Framing;
use crate::protocol::objects::DriveState;
use crate::replay::ReplayOptions;
use crate::{RigError, replay};

/// Largest current limit the plugin accepts at all, A: the peak current of
/// an EPOS2 24/5 or 50/5. A `max_current` above it is refused as a typo.
pub const HARD_MAX_CURRENT: f64 = 10.0;

/// The limits the plugin enforces, whatever the profile says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Current limit I_max in A (default `2.0`, the paper's). A profile
    /// asking for more is refused before anything is sent; the drive's own
    /// output current limit 0x6410-02 is set to it before enabling.
    pub max_current: f64,
    /// Lowest allowed position relative to the start, rad (default `-1.5`).
    pub position_min: f64,
    /// Highest allowed position relative to the start, rad (default `2.5`).
    pub position_max: f64,
    /// Highest allowed speed, rad/s, estimated from successive samples
    /// (default `6.0`; the model's zero-command runaway starts at 3.8 rad/s).
    pub max_speed: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_current: 2.0,
            position_min: -1.5,
            position_max: 2.5,
            max_speed: 6.0,
        }
    }
}

impl Limits {
    /// Checks every limit; the error names the field.
    ///
    /// # Errors
    /// If a limit is not finite, `max_current` is not in `(0, HARD_MAX_CURRENT]`,
    /// the envelope does not contain 0, or `max_speed` is not positive.
    pub fn validate(&self) -> Result<(), RigError> {
        let bad = |field, message: String| Err(RigError::Invalid { field, message });
        if !(self.max_current.is_finite()
            && self.max_current > 0.0
            && self.max_current <= HARD_MAX_CURRENT)
        {
            return bad(
                "max_current",
                format!(
                    "{} A must be in (0, {HARD_MAX_CURRENT}] A",
                    self.max_current
                ),
            );
        }
        if !(self.position_min.is_finite()
            && self.position_max.is_finite()
            && self.position_min < 0.0
            && self.position_max > 0.0)
        {
            return bad(
                "position_min/position_max",
                format!(
                    "[{}, {}] rad must be finite and contain the start 0",
                    self.position_min, self.position_max
                ),
            );
        }
        if !(self.max_speed.is_finite() && self.max_speed > 0.0) {
            return bad(
                "max_speed",
                format!("{} rad/s must be finite and > 0", self.max_speed),
            );
        }
        Ok(())
    }

    /// The current limit in whole mA (rounded down, so it never exceeds `max_current`).
    pub fn max_milliamps(&self) -> i16 {
        (self.max_current * 1000.0 + 1e-9).floor() as i16
    }
}

/// What the driver learnt about the drive when it connected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriveInfo {
    /// The port or pipe, e.g. `/dev/ttyUSB0`.
    pub port: String,
    /// Framing on the wire.
    pub framing: Framing,
    /// CANopen node ID used in requests.
    pub node_id: u8,
    /// The statusword read first.
    pub statusword: u16,
    /// The state it decodes to.
    pub state: DriveState,
    /// Whether the drive was powered (operation enabled) at connect and had to be stopped.
    pub was_powered: bool,
    /// Encoder pulses per motor turn (0x2210-01, or the configured override).
    pub encoder_pulses: u32,
    /// Whether `encoder_pulses` came from the configuration rather than the drive.
    pub encoder_pulses_overridden: bool,
    /// Gear ratio motor → joint (configured, not read).
    pub gear_ratio: f64,
    /// Encoder counts per joint revolution: 4 × pulses × gear ratio.
    pub counts_per_revolution: f64,
    /// Continuous current limit 0x6410-01 read at connect, mA.
    pub continuous_current_limit_ma: u16,
    /// Output current limit 0x6410-02 read at connect (before it is set), mA.
    pub output_current_limit_ma: u16,
    /// Thermal time constant winding 0x6410-05 (raw; 0.1 s units UNCONFIRMED).
    pub thermal_time_constant_raw: u16,
    /// RS232 frame timeout 0x2005 (raw; ms UNCONFIRMED), if the drive has it.
    pub rs232_frame_timeout_raw: Option<u16>,
    /// The reply timeout of the link, s.
    pub reply_timeout: f64,
}

/// The time a set point went out and the time the drive acknowledged it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Exchange {
    /// Set point sent, mA.
    pub milliamps: i16,
    /// Clock time the request started, s.
    pub sent: f64,
    /// Clock time the acknowledgement arrived, s (the value is active by then).
    pub acked: f64,
}

/// One reading of the arm and drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    /// Clock time of the position reading (middle of its exchange), s.
    pub t: f64,
    /// Encoder counts (0x6064).
    pub counts: i64,
    /// Joint position, rad (counts scaled by the counts per revolution).
    pub position: f64,
    /// Actual motor current (0x6078), A.
    pub current: f64,
    /// Statusword (0x6041).
    pub statusword: u16,
    /// How long the reading's exchanges took, s.
    pub duration: f64,
}

/// How one step of a safe stop went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum StopStep {
    /// The drive acknowledged the request at clock time `at` (s).
    Acknowledged {
        /// Clock time of the acknowledgement, s.
        at: f64,
    },
    /// Every attempt failed; the last error.
    Failed {
        /// Attempts made.
        attempts: u32,
        /// The last error.
        error: String,
    },
}

impl StopStep {
    /// Whether the drive acknowledged the step.
    pub fn acknowledged(&self) -> bool {
        matches!(self, StopStep::Acknowledged { .. })
    }
}

/// What a safe stop (0 mA, then disable voltage) achieved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafeStop {
    /// Clock time the safe stop started, s.
    pub started: f64,
    /// Writing 0x2030 = 0.
    pub zero_current: StopStep,
    /// Writing controlword 0x0000 (disable voltage).
    pub disable: StopStep,
    /// The state read afterwards, if it could be read.
    pub state_after: Option<DriveState>,
    /// Clock time the safe stop finished, s.
    pub finished: f64,
}

impl SafeStop {
    /// Whether both steps were acknowledged and the drive reads back unpowered.
    pub fn confirmed(&self) -> bool {
        self.zero_current.acknowledged()
            && self.disable.acknowledged()
            && self.state_after.is_some_and(|s| !s.powered())
    }

    /// One line: `confirmed in 1.2 ms` or what failed.
    pub fn summary(&self) -> String {
        let ms = (self.finished - self.started) * 1e3;
        if self.confirmed() {
            return format!("confirmed in {ms:.1} ms");
        }
        let step = |name: &str, s: &StopStep| match s {
            StopStep::Acknowledged { .. } => format!("{name} acknowledged"),
            StopStep::Failed { attempts, error } => {
                format!("{name} failed after {attempts} attempts ({error})")
            }
        };
        format!(
            "UNCONFIRMED after {ms:.1} ms: {}, {}, state after {}",
            step("0 mA", &self.zero_current),
            step("disable", &self.disable),
            self.state_after
                .map_or("unknown".to_string(), |s| s.to_string())
        )
    }
}

/// A drive with an arm on it, as a replay sees it.
///
/// The required methods are the drive's primitives; [`Rig::play`] and
/// [`Rig::wait_for_rest`] are built on them and carry the plugin's safety
/// checks (envelope, speed, lateness, actual current, drive state, Ctrl-C).
/// Implementations must refuse any set point beyond the configured limit.
///
/// ```no_run
/// use equifinal_rig::{Epos2, Epos2Config, ReplayOptions, replay};
/// let mut rig = Epos2::open("/dev/ttyUSB0", 115_200, Epos2Config::default())?;
/// let m = replay(&mut rig, &[1.2, 0.6, 0.2, -0.3, -0.6, -0.4, 0.0, 0.1, 0.0, 0.0], 1.0,
///                &ReplayOptions::default())?;
/// println!("final position {:?} rad", m.final_position);
/// # Ok::<(), equifinal_rig::RigError>(())
/// ```
pub trait Rig {
    /// A one-line description, e.g. `EPOS2 node 1 on /dev/ttyUSB0 (rs232)`.
    fn describe(&self) -> String;

    /// The clock that paces and timestamps everything.
    fn clock(&self) -> Arc<dyn Clock>;

    /// Longest time the rig can take to notice a dead link (its reply timeout), s.
    fn detection_time(&self) -> f64;

    /// Opens the conversation and reads what the replay needs to know.
    ///
    /// # Errors
    /// If the drive does not answer or refuses a read.
    fn connect(&mut self) -> Result<DriveInfo, RigError>;

    /// Resets a fault, selects Current Mode and sets the drive's own current
    /// limit to `limits.max_current`; leaves the power stage off.
    ///
    /// # Errors
    /// If the limits are invalid or the drive refuses or does not read back a value.
    fn configure(&mut self, limits: &Limits) -> Result<(), RigError>;

    /// Switches the power stage on (shutdown, switch on, enable operation).
    ///
    /// # Errors
    /// If a transition does not happen in time.
    fn enable(&mut self) -> Result<(), RigError>;

    /// Sends one current set point, in A.
    ///
    /// # Errors
    /// [`RigError::CurrentRefused`] (nothing sent) if `|amps|` exceeds the
    /// configured limit or is not finite; link errors otherwise.
    fn set_current(&mut self, amps: f64) -> Result<Exchange, RigError>;

    /// Reads position, actual current and statusword.
    ///
    /// # Errors
    /// If an exchange fails.
    fn sample(&mut self) -> Result<Reading, RigError>;

    /// Reads the joint position alone: `(encoder counts, rad)`.
    ///
    /// # Errors
    /// If the exchange fails.
    fn read_position(&mut self) -> Result<(i64, f64), RigError>;

    /// The latest device error code, if the drive can tell (for fault messages).
    fn fault_code(&mut self) -> Option<u32> {
        None
    }

    /// Sets 0 mA and switches the power stage off in an orderly way (shutdown).
    ///
    /// # Errors
    /// If the drive does not acknowledge.
    fn disable(&mut self) -> Result<(), RigError>;

    /// Best effort, never fails: 0 mA, then disable voltage, then read the state.
    fn safe_stop(&mut self) -> SafeStop;

    /// Statistics of the link, if the rig has one.
    fn link_stats(&self) -> Option<LinkStats> {
        None
    }

    /// Plays `profile` (A per segment, `stroke_time` s in all) from the
    /// clock time in `measurement.epoch`, sampling in between, then sets 0 A
    /// at the end of the stroke. Set points and samples go into `measurement`.
    ///
    /// # Errors
    /// On the first failed exchange or violated limit; the caller safe-stops.
    fn play(
        &mut self,
        profile: &[f64],
        stroke_time: f64,
        options: &ReplayOptions,
        measurement: &mut Measurement,
    ) -> Result<(), RigError> {
        replay::play_profile(self, profile, stroke_time, options, measurement)
    }

    /// Samples the run-out (0 A) until the position has stayed put for
    /// `options.rest_window`; sets `measurement.rest_time`.
    ///
    /// # Errors
    /// [`RigError::NoRest`] after `options.max_runout`; any failed exchange or limit.
    fn wait_for_rest(
        &mut self,
        options: &ReplayOptions,
        measurement: &mut Measurement,
    ) -> Result<(), RigError> {
        replay::sample_until_rest(self, options, measurement)
    }
}
