//! The rig's error type: every variant says what happened.

use std::path::PathBuf;

use crate::link::LinkError;
use crate::measurement::Measurement;
use crate::protocol::objects::DriveState;

/// Why a rig operation or a replay failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// Occurs when the serial port cannot be opened.
    #[error("cannot open serial port {port}: {source}")]
    Open {
        /// The device path.
        port: String,
        /// What the OS said.
        source: serialport::Error,
    },
    /// Occurs when one exchange with the drive fails (no reply, bad CRC, 'F', I/O).
    #[error("{request}: {source}")]
    Link {
        /// The request, e.g. `WriteObject 0x2030-00 (current mode setting value)`.
        request: String,
        /// What went wrong on the wire.
        source: LinkError,
    },
    /// Occurs when the drive answers a request with a non-zero error code.
    #[error("the drive refused {object}: error 0x{code:08X} ({meaning})")]
    DriveRefused {
        /// The object, e.g. `0x6410-02 (output current limit)`.
        object: String,
        /// The EPOS error code.
        code: u32,
        /// What the code means, where known.
        meaning: &'static str,
    },
    /// Occurs when the statusword reports Fault (or fault reaction active).
    #[error("the drive is in fault (statusword 0x{statusword:04X}){}", describe_code(*.code))]
    DriveFault {
        /// The statusword read.
        statusword: u16,
        /// The latest entry of the error history 0x1003, if it could be read.
        code: Option<u32>,
    },
    /// Occurs when the drive leaves Operation enabled during the replay without a fault.
    #[error("the drive left operation enabled: it is {state} (statusword 0x{statusword:04X})")]
    DriveDisabled {
        /// The state it is in.
        state: DriveState,
        /// The statusword read.
        statusword: u16,
    },
    /// Occurs when the drive is found powered at connect (a host that died
    /// mid-run) and the safe stop cannot be confirmed.
    #[error(
        "the drive was found {state} (statusword 0x{statusword:04X}) at connect and could not be stopped: safe stop {stop}"
    )]
    FoundPowered {
        /// The state found.
        state: DriveState,
        /// The statusword read.
        statusword: u16,
        /// The safe stop's summary.
        stop: String,
    },
    /// Occurs when a state transition does not happen within the state timeout.
    #[error("the drive did not reach {wanted} within {waited:.3} s; it is {got}")]
    StateTimeout {
        /// The state asked for.
        wanted: DriveState,
        /// The state it stayed in.
        got: DriveState,
        /// How long the host polled, s.
        waited: f64,
    },
    /// Occurs when a written value does not read back (mode, current limit).
    #[error("{object} reads back {read} after writing {wrote}")]
    NotAccepted {
        /// The object.
        object: String,
        /// The value written.
        wrote: i64,
        /// The value read back.
        read: i64,
    },
    /// Occurs when a profile asks for more current than the limit; nothing is sent.
    #[error(
        "profile refused: step {step} asks for {current} A, beyond the limit of {max_current} A; nothing was sent"
    )]
    ProfileRefused {
        /// Index of the offending segment.
        step: usize,
        /// The requested current, A.
        current: f64,
        /// The limit, A.
        max_current: f64,
    },
    /// Occurs when a single set point beyond the limit (or not finite) is asked
    /// of the driver; it is not sent.
    #[error("set point {current} A refused: the limit is {max_current} A; it was not sent")]
    CurrentRefused {
        /// The requested current, A.
        current: f64,
        /// The configured limit, A (0 if none is configured yet).
        max_current: f64,
    },
    /// Occurs when settings or a profile are unusable; names the field.
    #[error("invalid {field}: {message}")]
    Invalid {
        /// The field, e.g. `sample_period`.
        field: &'static str,
        /// Why.
        message: String,
    },
    /// Occurs when an operation needs an earlier step (connect, configure) first.
    #[error("{operation} needs {missing} first")]
    Sequence {
        /// The operation attempted.
        operation: &'static str,
        /// The step missing.
        missing: &'static str,
    },
    /// Occurs when a set point goes out (or is acknowledged) later than the margin allows.
    #[error(
        "set point {step} was {late_ms:.1} ms late (margin {margin_ms:.1} ms){}",
        if *.sent { "; it had been sent" } else { "; it was not sent" }
    )]
    LateSetpoint {
        /// Index of the set point (the profile's length for the final zero).
        step: usize,
        /// How late, ms.
        late_ms: f64,
        /// The margin, ms.
        margin_ms: f64,
        /// Whether the set point had gone out (late acknowledgement) or not.
        sent: bool,
    },
    /// Occurs when the arm leaves the position envelope.
    #[error(
        "position {position:.4} rad at t = {t:.3} s is outside the envelope [{min}, {max}] rad"
    )]
    OutsideEnvelope {
        /// Position relative to the start, rad.
        position: f64,
        /// Lower bound, rad.
        min: f64,
        /// Upper bound, rad.
        max: f64,
        /// Time since the stroke start, s.
        t: f64,
    },
    /// Occurs when the arm moves faster than the speed limit.
    #[error("speed {speed:.3} rad/s at t = {t:.3} s exceeds the limit of {max_speed} rad/s")]
    Overspeed {
        /// Estimated speed, rad/s.
        speed: f64,
        /// The limit, rad/s.
        max_speed: f64,
        /// Time since the stroke start, s.
        t: f64,
    },
    /// Occurs when the actual current stays away from the set point (an I²t
    /// clamp, a saturated amplifier).
    #[error(
        "actual current {actual:.3} A differs from the set point {commanded:.3} A by more than {tolerance} A at t = {t:.3} s (an I²t clamp or a saturated drive?)"
    )]
    CurrentDeviation {
        /// The set point, A.
        commanded: f64,
        /// The actual current read, A.
        actual: f64,
        /// The tolerance, A.
        tolerance: f64,
        /// Time since the stroke start, s.
        t: f64,
    },
    /// Occurs when the arm has not come to rest within the run-out limit.
    #[error("the arm did not come to rest within {max_runout} s after the stroke")]
    NoRest {
        /// The limit, s.
        max_runout: f64,
    },
    /// Occurs when the interrupt flag (Ctrl-C) is raised.
    #[error("interrupted (Ctrl-C)")]
    Interrupted,
    /// Occurs when a file cannot be written or read.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// Occurs when the operating system refuses a thread or a signal handler.
    #[error("{what}: {source}")]
    System {
        /// What was being done.
        what: &'static str,
        /// What the OS said.
        source: std::io::Error,
    },
    /// Occurs when a replay fails after it started: the cause, and the
    /// measurement with every sample taken, the fault and the safe stop.
    #[error(
        "replay aborted after {} samples: {cause}; safe stop {}",
        measurement.samples.len(),
        measurement.safe_stop.as_ref().map_or("not attempted".to_string(), |s| s.summary())
    )]
    Aborted {
        /// What went wrong first.
        cause: Box<RigError>,
        /// Everything recorded up to the abort.
        measurement: Box<Measurement>,
    },
}

fn describe_code(code: Option<u32>) -> String {
    match code {
        Some(c) => format!(
            ", error 0x{c:04X} ({})",
            crate::protocol::objects::device_error_meaning(c)
        ),
        None => String::new(),
    }
}

impl RigError {
    /// A short stable tag for logs and measurement files, e.g. `no_reply`.
    pub fn kind(&self) -> &'static str {
        match self {
            RigError::Open { .. } => "open",
            RigError::Link { source, .. } => match source {
                LinkError::NoReply { .. } => "no_reply",
                LinkError::Refused { .. } => "refused_handshake",
                LinkError::Corrupt(crate::protocol::FrameError::BadCrc { .. }) => "bad_crc",
                LinkError::Corrupt(_) => "corrupt_frame",
                LinkError::Protocol(_) => "protocol",
                LinkError::Io(_) => "io",
            },
            RigError::DriveRefused { .. } => "drive_refused",
            RigError::DriveFault { .. } => "drive_fault",
            RigError::DriveDisabled { .. } => "drive_disabled",
            RigError::FoundPowered { .. } => "found_powered",
            RigError::StateTimeout { .. } => "state_timeout",
            RigError::NotAccepted { .. } => "not_accepted",
            RigError::ProfileRefused { .. } => "profile_refused",
            RigError::CurrentRefused { .. } => "current_refused",
            RigError::Invalid { .. } => "invalid",
            RigError::Sequence { .. } => "sequence",
            RigError::LateSetpoint { .. } => "late_setpoint",
            RigError::OutsideEnvelope { .. } => "outside_envelope",
            RigError::Overspeed { .. } => "overspeed",
            RigError::CurrentDeviation { .. } => "current_deviation",
            RigError::NoRest { .. } => "no_rest",
            RigError::Interrupted => "interrupted",
            RigError::File { .. } => "file",
            RigError::System { .. } => "system",
            RigError::Aborted { cause, .. } => cause.kind(),
        }
    }

    /// The measurement recorded before an abort, if this is one.
    pub fn measurement(&self) -> Option<&Measurement> {
        match self {
            RigError::Aborted { measurement, .. } => Some(measurement),
            _ => None,
        }
    }

    /// The first cause: itself, or what an abort wraps.
    pub fn cause(&self) -> &RigError {
        match self {
            RigError::Aborted { cause, .. } => cause.cause(),
            other => other,
        }
    }
}
