//! The drive's plain data: the limits, what a driver reads at connect, one
//! set point's exchange, one reading, and a safe stop's outcome.
//!
//! Nothing here talks to a drive or returns an error: these types sit below
//! the records ([`crate::measurement`]), which store them, and below
//! [`RigError`](crate::RigError), which carries a record. The one check that
//! returns an error, [`Limits::validate`], is therefore defined with the
//! [`Rig`](crate::Rig) trait in `rig.rs`.

use serde::{Deserialize, Serialize};

use crate::protocol::Framing;
use crate::protocol::objects::DriveState;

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
