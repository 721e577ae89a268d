//! The record of one replay: set points, samples, faults and the safe
//! stop, written atomically as JSON.
//!
//! Plain data that names the drive's data types ([`crate::drive`]) and the
//! options ([`crate::options`]) but nothing of the [`Rig`](crate::Rig) trait
//! or of [`crate::replay`]. What needs those or returns a
//! [`RigError`](crate::RigError) is defined above: [`Measurement::new`] in
//! `replay.rs`, [`Measurement::write_atomic`] and [`Measurement::read`] in
//! `measurement_file.rs`.

use serde::{Deserialize, Serialize};

use crate::drive::{DriveInfo, SafeStop, StopStep};
use crate::link::LinkStats;
use crate::options::ReplayOptions;

/// Version of the measurement file format.
pub const MEASUREMENT_FORMAT: u32 = 1;

/// One set point as replayed. Times are s since the stroke start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetpointRecord {
    /// Index in the profile; the profile's length for the final 0 A.
    pub step: usize,
    /// The current asked for, A.
    pub commanded: f64,
    /// The value sent, mA.
    pub milliamps: i16,
    /// When it was due.
    pub scheduled: f64,
    /// When its request started.
    pub sent: f64,
    /// When the drive acknowledged it.
    pub acked: f64,
    /// `acked − scheduled`.
    pub late_by: f64,
}

/// One sample. Times are s since the stroke start, positions rad from the start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time of the position reading.
    pub t: f64,
    /// Encoder counts since the start.
    pub counts: i64,
    /// Joint position since the start, rad.
    pub position: f64,
    /// Actual current, A.
    pub current: f64,
    /// Set point in force (last acknowledged), A.
    pub commanded: f64,
    /// Statusword.
    pub statusword: u16,
    /// How long the sample's exchanges took, s.
    pub duration: f64,
}

/// Something that went wrong, as recorded in a measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    /// When it was detected, s since the stroke start.
    pub t: f64,
    /// Stable tag, e.g. `no_reply`, `bad_crc`, `drive_fault`.
    pub kind: String,
    /// The full message.
    pub message: String,
}

/// A safe stop with its times relative to the stroke start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafeStopRecord {
    /// When the error that caused it was detected, s since the stroke start.
    pub detected: f64,
    /// The safe stop (clock times converted to s since the stroke start).
    pub stop: SafeStop,
}

impl SafeStopRecord {
    /// One line summary.
    pub fn summary(&self) -> String {
        self.stop.summary()
    }

    /// Time from detection to the disable acknowledgement, s, if acknowledged.
    pub fn detection_to_disabled(&self) -> Option<f64> {
        match self.stop.disable {
            StopStep::Acknowledged { at } => Some(at - self.detected),
            StopStep::Failed { .. } => None,
        }
    }
}

/// Everything one replay recorded. Written by [`Measurement::write_atomic`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Format version ([`MEASUREMENT_FORMAT`]).
    pub format: u32,
    /// Version of equifinal-rig that wrote it.
    pub rig_version: String,
    /// The rig, e.g. `EPOS2 node 1 on /dev/ttyUSB0 (rs232)`.
    pub rig: String,
    /// The clock: `wall` for a real replay, `fast` in tests and dry runs.
    pub clock: String,
    /// Whether this was a dry run against the emulator (no hardware touched).
    pub dry_run: bool,
    /// A free-form label, e.g. the case name.
    pub label: String,
    /// The profile asked for, A per segment.
    pub profile: Vec<f64>,
    /// Stroke time, s.
    pub stroke_time: f64,
    /// The options used.
    pub options: ReplayOptions,
    /// What the driver read at connect.
    pub drive: Option<DriveInfo>,
    /// Clock time of the stroke start, s; every other time is relative to it.
    pub epoch: f64,
    /// Encoder counts at the start.
    pub start_counts: Option<i64>,
    /// Joint position at the start, rad (absolute, as the encoder reads it).
    pub start_position: Option<f64>,
    /// Every set point sent, in order.
    pub setpoints: Vec<SetpointRecord>,
    /// Every sample taken, in order.
    pub samples: Vec<Sample>,
    /// Samples left out so as not to delay a set point.
    pub skipped_samples: u64,
    /// Time the arm came to rest, s since the stroke start.
    pub rest_time: Option<f64>,
    /// Final position relative to the start, rad, read after rest.
    pub final_position: Option<f64>,
    /// Final encoder counts relative to the start.
    pub final_counts: Option<i64>,
    /// Every fault, in order.
    pub faults: Vec<FaultRecord>,
    /// The safe stop, if one was needed.
    pub safe_stop: Option<SafeStopRecord>,
    /// Link statistics (exchanges, durations, stale bytes).
    pub link: Option<LinkStats>,
    /// Whether the replay ran to the end.
    pub completed: bool,
}

impl Measurement {
    /// The largest |actual − commanded| current over samples taken at least
    /// `settle` s after their set point was acknowledged, A.
    pub fn max_current_deviation(&self, settle: f64) -> f64 {
        let mut worst: f64 = 0.0;
        for s in &self.samples {
            let ack = self
                .setpoints
                .iter()
                .rev()
                .find(|p| p.acked <= s.t)
                .map_or(f64::NEG_INFINITY, |p| p.acked);
            if s.t - ack >= settle {
                worst = worst.max((s.current - s.commanded).abs());
            }
        }
        worst
    }
}
