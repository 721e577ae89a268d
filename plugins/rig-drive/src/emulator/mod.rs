//! An emulated EPOS2 with the arm on it, speaking the protocol subset the
//! driver uses over any [`Transport`] (a pty pair, an in-memory pipe).
//!
//! It implements ReadObject/WriteObject in both framings (with the RS232
//! handshake), the CiA 402 state machine, Current Mode, the objects in
//! [`objects`](crate::protocol::objects), and an arm ([`arm`]) with the
//! effects the model lacks. One fault can be injected per emulator, at a
//! time relative to the drive's entry into Operation enabled: a dropped
//! byte, a bad CRC, a drive that stops answering, a fault state, a slow
//! drive, a refused write.
//!
//! Physics is integrated lazily: when a request arrives the arm is advanced
//! to the shared clock's `now`. With a [`FastClock`](crate::FastClock)
//! shared with the driver, a replay runs as fast as the serial traffic.

pub mod arm;
mod drive;
mod serve;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use serde::{Deserialize, Serialize};

use crate::RigError;
use crate::clock::Clock;
use crate::protocol::objects::DriveState;
use crate::protocol::{Frame, Framing, WRITE_OBJECT};
use crate::transport::{MemoryPipe, SerialTransport, Transport};

pub use arm::{ArmConfig, ArmSnapshot};

/// A fault to inject.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultKind {
    /// The next answer loses one byte in the middle (once).
    DropByte,
    /// The next answer carries a wrong CRC (once).
    BadCrc,
    /// The drive stops answering for good (its transmitter is dead: on USB
    /// it still executes what it receives; on RS232 the handshake stops everything).
    Silent,
    /// The drive enters Fault with this error code (power stage off at once).
    DriveFault {
        /// Device error code for 0x1003-01, e.g. 0x2310 overcurrent.
        code: u32,
    },
    /// Every answer is delayed by `delay` s of wall time from then on.
    Slow {
        /// Delay, s.
        delay: f64,
    },
    /// The next WriteObject is refused with this error code (once).
    Refuse {
        /// EPOS error code, e.g. 0x0F00FFC0.
        code: u32,
    },
}

/// A fault and when it strikes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultPlan {
    /// What goes wrong.
    pub kind: FaultKind,
    /// When, s after the drive (last) entered Operation enabled.
    pub at: f64,
}

/// Settings of the emulated drive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EmulatorConfig {
    /// Framing it speaks (default `rs232`).
    pub framing: Framing,
    /// The arm's physics and sensors.
    pub arm: ArmConfig,
    /// Initial output current limit 0x6410-02, mA (default `6000`).
    pub output_current_limit_ma: u16,
    /// Continuous current limit 0x6410-01, mA (default `3000`).
    pub continuous_current_limit_ma: u16,
    /// Thermal time constant 0x6410-05 in 0.1 s (default `163`; an assumption).
    pub thermal_time_constant_raw: u16,
    /// Wall time a partial request may stall before it is dropped, s
    /// (default `0.05`; reported as 0x2005 in ms).
    pub frame_timeout: f64,
    /// Whether the drive starts in Fault (error 0x8611), to exercise fault reset (default `false`).
    pub start_in_fault: bool,
    /// Whether 16-bit answers carry garbage in their upper word (0x8090), as
    /// IRI reports of real EPOS2s (default `false`).
    pub garbage_upper_word: bool,
    /// The fault to inject, if any (default none).
    pub fault: Option<FaultPlan>,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            framing: Framing::Rs232,
            arm: ArmConfig::default(),
            output_current_limit_ma: 6000,
            continuous_current_limit_ma: 3000,
            thermal_time_constant_raw: 163,
            frame_timeout: 0.05,
            start_in_fault: false,
            garbage_upper_word: false,
            fault: None,
        }
    }
}

/// Something the emulated drive did or saw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum EventKind {
    /// A state transition.
    State {
        /// From.
        from: DriveState,
        /// To.
        to: DriveState,
    },
    /// A controlword was written.
    Controlword {
        /// The value.
        value: u16,
    },
    /// A current set point was written, mA.
    Setpoint {
        /// The value.
        milliamps: i16,
    },
    /// The configured fault struck.
    FaultInjected {
        /// Which.
        what: String,
    },
    /// A partial request stalled and was dropped.
    FrameTimeout,
    /// A request failed its CRC or framing.
    BadRequest {
        /// Why.
        why: String,
    },
    /// A byte arrived while the drive was silent.
    Ignored {
        /// The byte.
        byte: u8,
    },
    /// Anything else worth knowing (a clamp, a non-sign-extended write).
    Note(String),
}

/// One event at an emulator time (the shared clock, s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Time, s.
    pub t: f64,
    /// What.
    pub kind: EventKind,
}

/// One complete request the drive received.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// Time it was executed, s.
    pub t: f64,
    /// The request.
    pub frame: Frame,
    /// Whether an answer went out.
    pub answered: bool,
}

/// Everything the emulator received and did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EmulatorLog {
    /// Every complete request, in order.
    pub requests: Vec<Request>,
    /// Every event, in order.
    pub events: Vec<Event>,
}

impl EmulatorLog {
    /// When the injected fault struck, s.
    pub fn fault_onset(&self) -> Option<f64> {
        self.events.iter().find_map(|e| match e.kind {
            EventKind::FaultInjected { .. } => Some(e.t),
            _ => None,
        })
    }

    /// Every 0x2030 value written, with its time: `(t, mA)`, from the requests.
    pub fn current_writes(&self) -> Vec<(f64, i16)> {
        self.requests
            .iter()
            .filter(|r| r.frame.opcode == WRITE_OBJECT)
            .filter(|r| {
                r.frame
                    .address()
                    .is_some_and(|(i, s, _)| i == 0x2030 && s == 0)
            })
            .map(|r| (r.t, r.frame.dword(2).unwrap_or(0) as u16 as i16))
            .collect()
    }

    /// The set points the drive applied: `(t, mA)`.
    pub fn setpoints(&self) -> Vec<(f64, i16)> {
        self.events
            .iter()
            .filter_map(|e| match e.kind {
                EventKind::Setpoint { milliamps } => Some((e.t, milliamps)),
                _ => None,
            })
            .collect()
    }

    /// The host's safe stop after `t`: the first 0 mA set point at or after
    /// `t`, and the first controlword after that which turns the power stage
    /// off (disable voltage, quick stop or shutdown): `(t_zero, t_disable)`.
    pub fn safe_stop_after(&self, t: f64) -> Option<(f64, f64)> {
        let zero = self
            .setpoints()
            .into_iter()
            .find(|&(ts, ma)| ts >= t && ma == 0)?
            .0;
        let off = self.events.iter().find_map(|e| match e.kind {
            EventKind::Controlword { value }
                if e.t >= zero
                    && (value & 0x0082 == 0
                        || value & 0x0087 == 0x0006
                        || value & 0x0086 == 0x0002) =>
            {
                Some(e.t)
            }
            _ => None,
        })?;
        Some((zero, off))
    }

    /// The first time at or after `t` that the drive's power stage went off.
    pub fn unpowered_after(&self, t: f64) -> Option<f64> {
        self.events.iter().find_map(|e| match e.kind {
            EventKind::State { from, to } if e.t >= t && from.powered() && !to.powered() => {
                Some(e.t)
            }
            _ => None,
        })
    }
}

#[derive(Debug)]
pub(crate) struct Shared {
    pub(crate) drive: drive::Drive,
    pub(crate) requests: Vec<Request>,
}

/// A running emulator; dropping it stops the thread.
#[derive(Debug)]
pub struct EmulatorHandle {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    clock: Arc<dyn Clock>,
    thread: Option<JoinHandle<()>>,
}

impl EmulatorHandle {
    /// A copy of everything received and done so far.
    pub fn log(&self) -> EmulatorLog {
        let sh = self.shared.lock().expect("emulator lock");
        EmulatorLog {
            requests: sh.requests.clone(),
            events: sh.drive.events.clone(),
        }
    }

    /// The arm's true state, integrated up to the clock's `now`.
    pub fn arm(&self) -> ArmSnapshot {
        let mut sh = self.shared.lock().expect("emulator lock");
        let t = self.clock.seconds();
        sh.drive.advance_to(t);
        sh.drive.arm.snapshot()
    }

    /// The drive's state now.
    pub fn state(&self) -> DriveState {
        self.shared.lock().expect("emulator lock").drive.state
    }

    /// Whether the serving thread is still running.
    pub fn running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the thread and returns the log.
    pub fn stop(mut self) -> EmulatorLog {
        self.halt();
        self.log()
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for EmulatorHandle {
    fn drop(&mut self) {
        self.halt();
    }
}

/// Starts emulated drives.
#[derive(Debug)]
pub struct Emulator;

impl Emulator {
    /// Serves `transport` on a new thread.
    ///
    /// # Errors
    /// [`RigError::Invalid`] if the configuration is unusable.
    pub fn spawn(
        transport: Box<dyn Transport>,
        config: EmulatorConfig,
        clock: Arc<dyn Clock>,
    ) -> Result<EmulatorHandle, RigError> {
        config.arm.validate().map_err(|e| RigError::Invalid {
            field: "emulator.arm",
            message: e.to_string(),
        })?;
        if !(config.frame_timeout.is_finite() && config.frame_timeout > 0.0) {
            return Err(RigError::Invalid {
                field: "emulator.frame_timeout",
                message: format!("{} s must be finite and > 0", config.frame_timeout),
            });
        }
        let shared = Arc::new(Mutex::new(Shared {
            drive: drive::Drive::new(config.clone(), clock.seconds()),
            requests: vec![],
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let server = serve::Server::new(
            transport,
            config,
            shared.clone(),
            clock.clone(),
            stop.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("epos2-emulator".into())
            .spawn(move || server.run())
            .map_err(|source| RigError::System {
                what: "starting the emulator thread",
                source,
            })?;
        Ok(EmulatorHandle {
            shared,
            stop,
            clock,
            thread: Some(thread),
        })
    }

    /// An emulator on one end of a new pty pair; returns the other end
    /// (the "serial port" a driver opens) and its device path.
    ///
    /// # Errors
    /// [`RigError::Open`] if no pty can be made; see [`Emulator::spawn`].
    pub fn spawn_pty(
        config: EmulatorConfig,
        clock: Arc<dyn Clock>,
    ) -> Result<(EmulatorHandle, SerialTransport, String), RigError> {
        let (master, slave) = pty_pair()?;
        let name = serialport::SerialPort::name(&slave).unwrap_or_else(|| "pty".into());
        let handle = Self::spawn(
            Box::new(SerialTransport::from_port(Box::new(master), "pty master")),
            config,
            clock,
        )?;
        Ok((
            handle,
            SerialTransport::from_port(Box::new(slave), name.clone()),
            name,
        ))
    }

    /// An emulator on one end of an in-memory pipe; returns the other end.
    ///
    /// # Errors
    /// See [`Emulator::spawn`].
    pub fn spawn_memory(
        config: EmulatorConfig,
        clock: Arc<dyn Clock>,
    ) -> Result<(EmulatorHandle, MemoryPipe), RigError> {
        let (a, b) = MemoryPipe::pair();
        Ok((Self::spawn(Box::new(b), config, clock)?, a))
    }
}

/// `TTYPort::pair()` under a process-wide lock (serialport notes it is not
/// thread-safe).
///
/// # Errors
/// [`RigError::Open`] if the OS has no pty for us.
pub fn pty_pair() -> Result<(serialport::TTYPort, serialport::TTYPort), RigError> {
    static LOCK: Mutex<()> = Mutex::new(());
    let _g = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    serialport::TTYPort::pair().map_err(|source| RigError::Open {
        port: "pty pair".into(),
        source,
    })
}
