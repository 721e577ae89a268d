//! The [`Rig`] trait: the primitive operations a drive with an arm must
//! offer. The safety loop built on them is in [`crate::replay`], which is
//! their only caller outside the drivers themselves and tests.

use std::sync::Arc;

use crate::RigError;
use crate::clock::Clock;
use crate::drive::{DriveInfo, Exchange, HARD_MAX_CURRENT, Limits, Reading, SafeStop};
use crate::link::LinkStats;

// Defined here rather than with `Limits` in `drive.rs` because it returns a
// `RigError`, which sits above the records that store `Limits`.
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
}

/// A drive with an arm on it, as a replay sees it.
///
/// Only the drive's primitives: one exchange or one short sequence each.
/// The plugin's safety checks (envelope, speed, lateness, actual current,
/// drive state, Ctrl-C, the safe stop after any error) are free functions in
/// [`crate::replay`], not methods, so no implementation can override them;
/// outside the drivers themselves (and tests), [`crate::replay`] is the only
/// caller of these methods.
/// Implementations must still refuse any set point beyond the configured
/// limit ([`Rig::set_current`]) and validate the limits ([`Rig::configure`]).
///
/// ```no_run
/// use equifinal_rig_drive::{Epos2, Epos2Config, ReplayOptions, replay};
/// let mut rig = Epos2::open("/dev/ttyUSB0", 115_200, Epos2Config::default())?;
/// let m = replay(&mut rig, &[1.2, 0.6, 0.2, -0.3, -0.6, -0.4, 0.0, 0.1, 0.0, 0.0], 1.0,
///                &ReplayOptions::default())?;
/// println!("final position {:?} rad", m.final_position);
/// # Ok::<(), equifinal_rig_drive::RigError>(())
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
}
