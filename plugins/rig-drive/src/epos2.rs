//! The EPOS2 driver: object access over a [`Link`], the CiA 402 state
//! machine, Current Mode, and the current guard.

use std::io::Write;
use std::sync::Arc;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::RigError;
use crate::clock::{Clock, WallClock};
use crate::drive::{DriveInfo, Exchange, Limits, Reading, SafeStop, StopStep};
use crate::link::{Link, LinkConfig, LinkStats};
use crate::protocol::Frame;
use crate::protocol::objects::{self, DriveState, Object, controlword};
use crate::rig::Rig;
use crate::transport::{SerialTransport, Transport};

/// Settings of the EPOS2 driver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Epos2Config {
    /// Framing and timeouts of the serial link.
    pub link: LinkConfig,
    /// CANopen node ID in every request (default `1`; whether 0 also works
    /// on a real EPOS2 is UNCONFIRMED).
    pub node_id: u8,
    /// Gear ratio motor → joint (default `54`: the paper's 18:1 gearbox and 3:1 belts).
    pub gear_ratio: f64,
    /// Encoder pulses per motor turn; `None` reads 0x2210-01 (default `None`).
    pub encoder_pulses: Option<u32>,
    /// Longest wait for a state transition, s (default `0.5`).
    pub state_timeout: f64,
    /// Whether connecting resets a drive found in Fault (default `true`).
    pub reset_fault: bool,
    /// Whether positive joint motion is negative encoder counts and current
    /// (default `false`; wiring-dependent).
    pub reverse: bool,
    /// Attempts per safe-stop step (0 mA, disable) on a failing link (default `2`).
    pub safe_stop_attempts: u32,
}

impl Default for Epos2Config {
    fn default() -> Self {
        Epos2Config {
            link: LinkConfig::default(),
            node_id: 1,
            gear_ratio: 54.0,
            encoder_pulses: None,
            state_timeout: 0.5,
            reset_fault: true,
            reverse: false,
            safe_stop_attempts: 2,
        }
    }
}

/// A Maxon EPOS2 in Current Mode with the arm on it.
///
/// Every 0x2030 write goes through one guard that refuses any value beyond
/// the configured limit, so no path in the driver sends more than I_max.
/// Dropping the driver safe-stops the drive if it may still be powered.
pub struct Epos2 {
    link: Link,
    config: Epos2Config,
    clock: Arc<dyn Clock>,
    info: Option<DriveInfo>,
    limit_ma: Option<i16>,
    maybe_powered: bool,
    counts_per_rad: f64,
}

impl std::fmt::Debug for Epos2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Epos2")
            .field("link", &self.link)
            .field("limit_ma", &self.limit_ma)
            .field("maybe_powered", &self.maybe_powered)
            .finish()
    }
}

impl Epos2 {
    /// Opens a serial port (8N1 at `baud`) and paces by the wall clock.
    ///
    /// RS232 framing: 115 200 baud by default (0x2002). USB framing (the
    /// EPOS2's own FTDI, VID 0x0403 PID 0xA8B0): 1 000 000 baud, as IRI and
    /// mrrocpp open it.
    ///
    /// For a USB-serial adapter set its latency timer to 1 ms
    /// (`/sys/bus/usb-serial/devices/ttyUSBx/latency_timer`): at the FTDI
    /// default of 16 ms one RS232 exchange takes ~60 ms.
    ///
    /// # Errors
    /// [`RigError::Open`] if the port cannot be opened.
    pub fn open(port: &str, baud: u32, config: Epos2Config) -> Result<Self, RigError> {
        let t = SerialTransport::open(port, baud).map_err(|source| RigError::Open {
            port: port.to_string(),
            source,
        })?;
        Ok(Epos2::new(Box::new(t), config, Arc::new(WallClock::new())))
    }

    /// A driver over any transport, paced by `clock` (a
    /// [`FastClock`](crate::FastClock) only against the emulator).
    pub fn new(transport: Box<dyn Transport>, config: Epos2Config, clock: Arc<dyn Clock>) -> Self {
        let link = Link::new(transport, config.link.clone(), clock.clone());
        Epos2 {
            link,
            config,
            clock,
            info: None,
            limit_ma: None,
            maybe_powered: false,
            counts_per_rad: 0.0,
        }
    }

    /// Prints every request (time, meaning, hex bytes) to `out`.
    pub fn set_tap(&mut self, out: Box<dyn Write + Send>) {
        self.link.set_tap(out);
    }

    /// What [`Rig::connect`] found, once connected.
    pub fn info(&self) -> Option<&DriveInfo> {
        self.info.as_ref()
    }

    fn exchange(&mut self, request: Frame, what: impl Fn() -> String) -> Result<Frame, RigError> {
        self.link
            .transact(&request)
            .map_err(|source| RigError::Link {
                request: what(),
                source,
            })
    }

    fn check_answer(obj_name: String, answer: &Frame, words: usize) -> Result<(), RigError> {
        if answer.data.len() != words {
            return Err(RigError::Link {
                request: obj_name,
                source: crate::link::LinkError::Protocol(format!(
                    "answer has {} words, expected {words}",
                    answer.data.len()
                )),
            });
        }
        let code = answer.dword(0).unwrap_or(0);
        if code != 0 {
            return Err(RigError::DriveRefused {
                object: obj_name,
                code,
                meaning: objects::abort_meaning(code),
            });
        }
        Ok(())
    }

    /// Reads an object and decodes it by its type.
    ///
    /// # Errors
    /// If the exchange fails or the drive refuses.
    pub fn read(&mut self, obj: Object) -> Result<i64, RigError> {
        let req = Frame::read_object(obj.index, obj.subindex, self.config.node_id);
        let answer = self.exchange(req, || format!("ReadObject {obj}"))?;
        Self::check_answer(format!("{obj}"), &answer, 4)?;
        Ok(obj.kind.decode(answer.dword(2).unwrap_or(0)))
    }

    /// Writes an object. Writes of the current set point 0x2030 and of the
    /// output current limit 0x6410-02 beyond the configured limit are
    /// refused and not sent.
    ///
    /// # Errors
    /// [`RigError::CurrentRefused`] for such a write, [`RigError::Invalid`] if
    /// the value does not fit the type, or the exchange's error.
    pub fn write(&mut self, obj: Object, value: i64) -> Result<(), RigError> {
        self.guard(obj, value)?;
        self.write_unguarded(obj, value)
    }

    fn guard(&self, obj: Object, value: i64) -> Result<(), RigError> {
        if !obj.kind.fits(value) {
            return Err(RigError::Invalid {
                field: "value",
                message: format!("{value} does not fit {obj} ({:?})", obj.kind),
            });
        }
        let limited = obj == objects::CURRENT_SETPOINT || obj == objects::OUTPUT_CURRENT_LIMIT;
        if limited {
            let limit = self.limit_ma.map_or(0, i64::from);
            if value.abs() > limit {
                return Err(RigError::CurrentRefused {
                    current: value as f64 / 1000.0,
                    max_current: limit as f64 / 1000.0,
                });
            }
        }
        Ok(())
    }

    fn write_unguarded(&mut self, obj: Object, value: i64) -> Result<(), RigError> {
        let req = Frame::write_object(
            obj.index,
            obj.subindex,
            self.config.node_id,
            obj.kind.encode(value),
        );
        let answer = self.exchange(req, || format!("WriteObject {obj} = {value}"))?;
        Self::check_answer(format!("{obj}"), &answer, 2)
    }

    /// Reads the statusword and decodes the state.
    ///
    /// # Errors
    /// If the exchange fails.
    pub fn state(&mut self) -> Result<(u16, DriveState), RigError> {
        let sw = self.read(objects::STATUSWORD)? as u16;
        Ok((sw, DriveState::from_statusword(sw)))
    }

    fn command(&mut self, cw: u16, wanted: &[DriveState]) -> Result<(), RigError> {
        self.write_unguarded(objects::CONTROLWORD, i64::from(cw))?;
        let start = self.clock.seconds();
        loop {
            let (_, s) = self.state()?;
            if wanted.contains(&s) {
                return Ok(());
            }
            let waited = self.clock.seconds() - start;
            if waited > self.config.state_timeout {
                return Err(RigError::StateTimeout {
                    wanted: wanted[0],
                    got: s,
                    waited,
                });
            }
            let next = self.clock.now() + Duration::from_millis(5);
            self.clock.sleep_until(next);
        }
    }

    fn counts_to_rad(&self, counts: i64) -> f64 {
        counts as f64 / self.counts_per_rad
    }

    fn sign(&self) -> i64 {
        if self.config.reverse { -1 } else { 1 }
    }
}

impl Rig for Epos2 {
    fn describe(&self) -> String {
        format!(
            "EPOS2 node {} on {} ({})",
            self.config.node_id,
            self.link.name(),
            self.config.link.framing
        )
    }

    fn clock(&self) -> Arc<dyn Clock> {
        self.clock.clone()
    }

    fn detection_time(&self) -> f64 {
        self.config.link.reply_timeout
    }

    fn connect(&mut self) -> Result<DriveInfo, RigError> {
        let (sw, state) = self.state()?;
        let was_powered = state.powered();
        if was_powered {
            // Left powered by an earlier run: stop it before anything else.
            self.maybe_powered = true;
            let stop = self.safe_stop();
            if !stop.confirmed() {
                return Err(RigError::FoundPowered {
                    state,
                    statusword: sw,
                    stop: stop.summary(),
                });
            }
        }
        let (encoder_pulses, overridden) = match self.config.encoder_pulses {
            Some(p) => (p, true),
            None => (self.read(objects::ENCODER_PULSES)? as u32, false),
        };
        if encoder_pulses == 0 {
            return Err(RigError::Invalid {
                field: "encoder_pulses",
                message: "0x2210-01 reads 0 pulses per turn".into(),
            });
        }
        if !(self.config.gear_ratio.is_finite() && self.config.gear_ratio > 0.0) {
            return Err(RigError::Invalid {
                field: "gear_ratio",
                message: format!("{} must be finite and > 0", self.config.gear_ratio),
            });
        }
        let counts_per_revolution = 4.0 * f64::from(encoder_pulses) * self.config.gear_ratio;
        self.counts_per_rad = counts_per_revolution / std::f64::consts::TAU;
        let continuous = self.read(objects::CONTINUOUS_CURRENT_LIMIT)? as u16;
        let output = self.read(objects::OUTPUT_CURRENT_LIMIT)? as u16;
        let thermal = self.read(objects::THERMAL_TIME_CONSTANT)? as u16;
        let frame_timeout = match self.read(objects::RS232_FRAME_TIMEOUT) {
            Ok(v) => Some(v as u16),
            Err(RigError::DriveRefused { .. }) => None,
            Err(e) => return Err(e),
        };
        let info = DriveInfo {
            port: self.link.name(),
            framing: self.config.link.framing,
            node_id: self.config.node_id,
            statusword: sw,
            state,
            was_powered,
            encoder_pulses,
            encoder_pulses_overridden: overridden,
            gear_ratio: self.config.gear_ratio,
            counts_per_revolution,
            continuous_current_limit_ma: continuous,
            output_current_limit_ma: output,
            thermal_time_constant_raw: thermal,
            rs232_frame_timeout_raw: frame_timeout,
            reply_timeout: self.config.link.reply_timeout,
        };
        self.info = Some(info.clone());
        Ok(info)
    }

    fn configure(&mut self, limits: &Limits) -> Result<(), RigError> {
        limits.validate()?;
        if self.info.is_none() {
            return Err(RigError::Sequence {
                operation: "configure",
                missing: "connect",
            });
        }
        let (sw, state) = self.state()?;
        if matches!(state, DriveState::Fault | DriveState::FaultReactionActive) {
            if !self.config.reset_fault {
                return Err(RigError::DriveFault {
                    statusword: sw,
                    code: self.fault_code(),
                });
            }
            // Bit 7 acts on its rising edge: clear it first.
            self.write_unguarded(
                objects::CONTROLWORD,
                i64::from(controlword::DISABLE_VOLTAGE),
            )?;
            if let Err(e) = self.command(controlword::FAULT_RESET, &[DriveState::SwitchOnDisabled])
            {
                return Err(match e {
                    RigError::StateTimeout { .. } => RigError::DriveFault {
                        statusword: self.state().map_or(sw, |s| s.0),
                        code: self.fault_code(),
                    },
                    other => other,
                });
            }
        }
        self.write_unguarded(objects::MODE, i64::from(objects::CURRENT_MODE))?;
        let mode = self.read(objects::MODE_DISPLAY)?;
        if mode != i64::from(objects::CURRENT_MODE) {
            return Err(RigError::NotAccepted {
                object: objects::MODE_DISPLAY.to_string(),
                wrote: i64::from(objects::CURRENT_MODE),
                read: mode,
            });
        }
        let limit = limits.max_milliamps();
        self.limit_ma = Some(limit);
        self.write(objects::OUTPUT_CURRENT_LIMIT, i64::from(limit))?;
        let read = self.read(objects::OUTPUT_CURRENT_LIMIT)?;
        if read != i64::from(limit) {
            return Err(RigError::NotAccepted {
                object: objects::OUTPUT_CURRENT_LIMIT.to_string(),
                wrote: i64::from(limit),
                read,
            });
        }
        self.write(objects::CURRENT_SETPOINT, 0)?;
        Ok(())
    }

    fn enable(&mut self) -> Result<(), RigError> {
        if self.limit_ma.is_none() {
            return Err(RigError::Sequence {
                operation: "enable",
                missing: "configure",
            });
        }
        self.command(controlword::SHUTDOWN, &[DriveState::ReadyToSwitchOn])?;
        self.maybe_powered = true;
        self.command(controlword::SWITCH_ON, &[DriveState::SwitchedOn])?;
        self.command(
            controlword::ENABLE_OPERATION,
            &[DriveState::OperationEnabled],
        )?;
        Ok(())
    }

    fn set_current(&mut self, amps: f64) -> Result<Exchange, RigError> {
        let max_current = self.limit_ma.map_or(0.0, |l| f64::from(l) / 1000.0);
        if !amps.is_finite() {
            return Err(RigError::CurrentRefused {
                current: amps,
                max_current,
            });
        }
        let ma = (amps * 1000.0).round();
        if self.limit_ma.is_none() || ma.abs() > f64::from(self.limit_ma.unwrap_or(0)) {
            return Err(RigError::CurrentRefused {
                current: amps,
                max_current,
            });
        }
        let ma = ma as i64 * self.sign();
        let sent = self.clock.seconds();
        self.write(objects::CURRENT_SETPOINT, ma)?;
        Ok(Exchange {
            milliamps: (ma * self.sign()) as i16,
            sent,
            acked: self.clock.seconds(),
        })
    }

    fn sample(&mut self) -> Result<Reading, RigError> {
        if self.info.is_none() {
            return Err(RigError::Sequence {
                operation: "sample",
                missing: "connect",
            });
        }
        let start = self.clock.seconds();
        let counts = self.read(objects::POSITION_ACTUAL)? * self.sign();
        let t_pos = self.clock.seconds();
        let current = self.read(objects::CURRENT_ACTUAL)? * self.sign();
        let statusword = self.read(objects::STATUSWORD)? as u16;
        Ok(Reading {
            t: 0.5 * (start + t_pos),
            counts,
            position: self.counts_to_rad(counts),
            current: current as f64 / 1000.0,
            statusword,
            duration: self.clock.seconds() - start,
        })
    }

    fn read_position(&mut self) -> Result<(i64, f64), RigError> {
        if self.info.is_none() {
            return Err(RigError::Sequence {
                operation: "read_position",
                missing: "connect",
            });
        }
        let counts = self.read(objects::POSITION_ACTUAL)? * self.sign();
        Ok((counts, self.counts_to_rad(counts)))
    }

    fn fault_code(&mut self) -> Option<u32> {
        self.read(objects::ERROR_HISTORY_1).ok().map(|c| c as u32)
    }

    fn disable(&mut self) -> Result<(), RigError> {
        self.write(objects::CURRENT_SETPOINT, 0)?;
        self.command(
            controlword::SHUTDOWN,
            &[DriveState::ReadyToSwitchOn, DriveState::SwitchOnDisabled],
        )?;
        self.maybe_powered = false;
        Ok(())
    }

    fn safe_stop(&mut self) -> SafeStop {
        let started = self.clock.seconds();
        let attempts = self.config.safe_stop_attempts.max(1);
        let step = |this: &mut Self, obj: Object, value: i64| match this.write_unguarded(obj, value)
        {
            Ok(()) => StopStep::Acknowledged {
                at: this.clock.seconds(),
            },
            Err(e) => StopStep::Failed {
                attempts: 1,
                error: e.to_string(),
            },
        };
        // Rounds of (0 mA, disable): on a dead link both requests go out
        // within one reply timeout of each other instead of retrying 0 mA first.
        let mut zero_current = StopStep::Failed {
            attempts: 0,
            error: "not attempted".into(),
        };
        let mut disable = zero_current.clone();
        for round in 1..=attempts {
            if !zero_current.acknowledged() {
                zero_current = step(self, objects::CURRENT_SETPOINT, 0);
            }
            if !disable.acknowledged() {
                disable = step(
                    self,
                    objects::CONTROLWORD,
                    i64::from(controlword::DISABLE_VOLTAGE),
                );
            }
            for s in [&mut zero_current, &mut disable] {
                if let StopStep::Failed { attempts, .. } = s {
                    *attempts = round;
                }
            }
            if zero_current.acknowledged() && disable.acknowledged() {
                break;
            }
        }
        let state_after = if disable.acknowledged() {
            self.state().ok().map(|(_, s)| s)
        } else {
            None
        };
        if state_after.is_some_and(|s| !s.powered()) {
            self.maybe_powered = false;
        }
        SafeStop {
            started,
            zero_current,
            disable,
            state_after,
            finished: self.clock.seconds(),
        }
    }

    fn link_stats(&self) -> Option<LinkStats> {
        Some(self.link.stats().clone())
    }
}

impl Drop for Epos2 {
    fn drop(&mut self) {
        if self.maybe_powered {
            let _ = self.safe_stop();
        }
    }
}
