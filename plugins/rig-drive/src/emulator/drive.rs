//! The emulated EPOS2's object dictionary and CiA 402 state machine.

use crate::emulator::arm::{self, Arm};
use crate::emulator::{EmulatorConfig, Event, EventKind, FaultKind};
use crate::protocol::objects::{self, DriveState};
use crate::protocol::{Frame, READ_OBJECT, WRITE_OBJECT};

/// Error codes the emulated drive answers with.
mod abort {
    pub const NO_OBJECT: u32 = 0x0602_0000;
    pub const NO_SUBINDEX: u32 = 0x0609_0011;
    pub const READ_ONLY: u32 = 0x0601_0002;
    pub const RANGE: u32 = 0x0609_0030;
    pub const ILLEGAL_COMMAND: u32 = 0x0F00_FFBF;
}

/// The drive: state machine, objects, and the arm it powers.
#[derive(Debug)]
pub struct Drive {
    pub(crate) cfg: EmulatorConfig,
    pub(crate) arm: Arm,
    pub(crate) state: DriveState,
    mode: i8,
    setpoint_ma: i16,
    last_cw: u16,
    output_limit_ma: u16,
    continuous_ma: u16,
    thermal_raw: u16,
    frame_timeout_ms: u16,
    errors: Vec<u32>,
    /// Time of the latest entry into Operation enabled.
    pub(crate) enabled_at: Option<f64>,
    /// Whether the configured fault has struck (faults strike once).
    pub(crate) fault_struck: Option<f64>,
    pub(crate) events: Vec<Event>,
}

impl Drive {
    /// A drive at time `t` in Switch on disabled (or Fault if configured).
    pub fn new(cfg: EmulatorConfig, t: f64) -> Self {
        let arm = Arm::new(cfg.arm.clone(), t);
        let (state, errors) = if cfg.start_in_fault {
            (DriveState::Fault, vec![0x8611])
        } else {
            (DriveState::SwitchOnDisabled, vec![])
        };
        Drive {
            output_limit_ma: cfg.output_current_limit_ma,
            continuous_ma: cfg.continuous_current_limit_ma,
            thermal_raw: cfg.thermal_time_constant_raw,
            frame_timeout_ms: (cfg.frame_timeout * 1000.0).round() as u16,
            cfg,
            arm,
            state,
            mode: 0,
            setpoint_ma: 0,
            last_cw: 0,
            errors,
            enabled_at: None,
            fault_struck: None,
            events: vec![],
        }
    }

    fn demand(&self) -> arm::Drive {
        let on = self.state == DriveState::OperationEnabled && self.mode == objects::CURRENT_MODE;
        arm::Drive {
            target: if on {
                f64::from(self.setpoint_ma) / 1000.0
            } else {
                0.0
            },
            limit: f64::from(self.output_limit_ma) / 1000.0,
            continuous: f64::from(self.continuous_ma) / 1000.0,
            thermal_tau: f64::from(self.thermal_raw) * 0.1,
        }
    }

    /// When the configured fault strikes, if it has a time yet.
    pub fn fault_onset(&self) -> Option<f64> {
        let f = self.cfg.fault.as_ref()?;
        Some(self.enabled_at? + f.at)
    }

    /// Whether the configured fault of this kind is in effect at `t`.
    pub fn fault_active(&self, t: f64, pred: impl Fn(&FaultKind) -> bool) -> bool {
        let Some(f) = self.cfg.fault.as_ref() else {
            return false;
        };
        pred(&f.kind) && self.fault_onset().is_some_and(|on| t >= on)
    }

    /// Marks a one-shot fault as used; returns whether it was still unused.
    pub fn strike(&mut self, t: f64) -> bool {
        if self.fault_struck.is_some() {
            return false;
        }
        self.fault_struck = Some(t);
        let what = format!("{:?}", self.cfg.fault.as_ref().map(|f| &f.kind));
        self.event(t, EventKind::FaultInjected { what });
        true
    }

    pub(crate) fn event(&mut self, t: f64, kind: EventKind) {
        self.events.push(Event { t, kind });
    }

    fn set_state(&mut self, t: f64, to: DriveState) {
        if to != self.state {
            let from = self.state;
            self.state = to;
            if to == DriveState::OperationEnabled {
                self.enabled_at = Some(t);
            }
            self.event(t, EventKind::State { from, to });
        }
    }

    /// Integrates the arm to `t`, striking a drive fault on the way if due.
    pub fn advance_to(&mut self, t: f64) {
        if let (Some(onset), None) = (self.fault_onset(), self.fault_struck)
            && let Some(FaultKind::DriveFault { code }) = self.cfg.fault.as_ref().map(|f| &f.kind)
            && onset <= t
        {
            let code = *code;
            let d = self.demand();
            self.arm.advance_to(onset.max(self.arm.time()), &d);
            self.strike(onset);
            self.errors.insert(0, code);
            self.set_state(onset, DriveState::Fault);
        }
        let d = self.demand();
        self.arm.advance_to(t, &d);
    }

    /// Answers one request at time `t` (the arm must be advanced to `t`).
    pub fn handle(&mut self, req: &Frame, t: f64) -> Frame {
        let Some((index, sub, _node)) = req.address() else {
            return Frame::write_answer(abort::ILLEGAL_COMMAND);
        };
        match (req.opcode, req.data.len()) {
            (READ_OBJECT, 2) => match self.read(index, sub) {
                Ok(v) => Frame::read_answer(0, v),
                Err(code) => Frame::read_answer(code, 0),
            },
            (WRITE_OBJECT, 4) => {
                let value = req.dword(2).unwrap_or(0);
                if self.fault_active(t, |k| matches!(k, FaultKind::Refuse { .. })) && self.strike(t)
                {
                    if let Some(FaultKind::Refuse { code }) =
                        self.cfg.fault.as_ref().map(|f| &f.kind)
                    {
                        return Frame::write_answer(*code);
                    }
                }
                Frame::write_answer(self.write(index, sub, value, t).err().unwrap_or(0))
            }
            _ => Frame::write_answer(abort::ILLEGAL_COMMAND),
        }
    }

    fn garbage(&self, v: u32) -> u32 {
        if self.cfg.garbage_upper_word {
            (v & 0xFFFF) | 0x8090_0000
        } else {
            v
        }
    }

    fn read(&mut self, index: u16, sub: u8) -> Result<u32, u32> {
        use objects::Kind;
        let i16v = |v: i16| Kind::I16.encode(i64::from(v));
        let v = match (index, sub) {
            (0x6041, 0) => self.garbage(u32::from(self.state.statusword())),
            (0x6040, 0) => self.garbage(u32::from(self.last_cw)),
            (0x6060, 0) | (0x6061, 0) => Kind::I8.encode(i64::from(self.mode)),
            (0x2030, 0) => self.garbage(i16v(self.setpoint_ma) & 0xFFFF),
            (0x2031, 0) => {
                let d = (self.demand().target * 1000.0).round() as i16;
                self.garbage(i16v(d) & 0xFFFF)
            }
            (0x6064, 0) => self.arm.counts() as u32,
            (0x606C, 0) => self.arm.motor_rpm() as u32,
            (0x6078, 0) => {
                let r = self.arm.current_reading();
                self.garbage(i16v(r) & 0xFFFF)
            }
            (0x2027, 0) => self.garbage(i16v(self.arm.averaged_reading()) & 0xFFFF),
            (0x6410, 1) => u32::from(self.continuous_ma),
            (0x6410, 2) => u32::from(self.output_limit_ma),
            (0x6410, 3) => 1,
            (0x6410, 4) => 25_000,
            (0x6410, 5) => u32::from(self.thermal_raw),
            (0x2210, 1) => self.cfg.arm.encoder_pulses,
            (0x2210, 2) => 1,
            (0x2005, 0) => u32::from(self.frame_timeout_ms),
            (0x1000, 0) => 0x0002_0192,
            (0x1001, 0) => u32::from(self.state == DriveState::Fault),
            (0x1003, 0) => self.errors.len() as u32,
            (0x1003, s) if usize::from(s) <= self.errors.len() => self.errors[usize::from(s) - 1],
            (0x1003, _) => 0,
            (
                0x6041 | 0x6040 | 0x6060 | 0x6061 | 0x2030 | 0x2031 | 0x6064 | 0x606C | 0x6078
                | 0x2027 | 0x6410 | 0x2210 | 0x2005 | 0x1000 | 0x1001,
                _,
            ) => return Err(abort::NO_SUBINDEX),
            _ => return Err(abort::NO_OBJECT),
        };
        Ok(v)
    }

    fn write(&mut self, index: u16, sub: u8, value: u32, t: f64) -> Result<(), u32> {
        match (index, sub) {
            (0x6040, 0) => {
                let cw = value as u16;
                self.controlword(cw, t);
                Ok(())
            }
            (0x6060, 0) => {
                let mode = value as u8 as i8;
                if ![-6, -5, -4, -3, -2, -1, 1, 3, 6, 7].contains(&mode) {
                    return Err(abort::RANGE);
                }
                self.mode = mode;
                Ok(())
            }
            (0x2030, 0) => {
                let ma = value as u16 as i16;
                let upper = value >> 16;
                let expected = if ma < 0 { 0xFFFF } else { 0 };
                if upper != expected {
                    self.event(
                        t,
                        EventKind::Note(format!(
                            "0x2030 written with upper word 0x{upper:04X} (not sign-extended)"
                        )),
                    );
                }
                if ma.unsigned_abs() > self.output_limit_ma {
                    self.event(
                        t,
                        EventKind::Note(format!(
                            "set point {ma} mA beyond the output current limit {} mA: clamped",
                            self.output_limit_ma
                        )),
                    );
                }
                self.setpoint_ma = ma;
                self.event(t, EventKind::Setpoint { milliamps: ma });
                Ok(())
            }
            (0x6410, 1) | (0x6410, 2) => {
                let ma = value as u16;
                if value > 0xFFFF || ma > 10_000 {
                    return Err(abort::RANGE);
                }
                if sub == 1 {
                    self.continuous_ma = ma;
                } else {
                    self.output_limit_ma = ma;
                }
                Ok(())
            }
            (0x6410, 5) => {
                self.thermal_raw = value as u16;
                Ok(())
            }
            (0x2005, 0) => {
                self.frame_timeout_ms = value as u16;
                Ok(())
            }
            (0x6041 | 0x6061 | 0x2031 | 0x6064 | 0x606C | 0x6078 | 0x2027 | 0x1000 | 0x1001, 0)
            | (0x1003, _)
            | (0x2210, _)
            | (0x6410, 3..=4) => Err(abort::READ_ONLY),
            (0x6040 | 0x6060 | 0x2030 | 0x2005 | 0x6410, _) => Err(abort::NO_SUBINDEX),
            _ => Err(abort::NO_OBJECT),
        }
    }

    /// The CiA 402 transitions for a controlword write.
    fn controlword(&mut self, cw: u16, t: f64) {
        let rising_reset = cw & 0x0080 != 0 && self.last_cw & 0x0080 == 0;
        self.last_cw = cw;
        self.event(t, EventKind::Controlword { value: cw });
        use DriveState::*;
        let s = self.state;
        let to = if s == Fault || s == FaultReactionActive {
            if rising_reset && s == Fault {
                SwitchOnDisabled
            } else {
                s
            }
        } else if cw & 0x0082 == 0x0000 {
            // Disable voltage.
            SwitchOnDisabled
        } else if cw & 0x0086 == 0x0002 {
            // Quick stop: in Current Mode the current drops to 0 at once.
            SwitchOnDisabled
        } else if cw & 0x0087 == 0x0006 {
            match s {
                SwitchOnDisabled | SwitchedOn | OperationEnabled | ReadyToSwitchOn => {
                    ReadyToSwitchOn
                }
                other => other,
            }
        } else if cw & 0x008F == 0x0007 {
            match s {
                ReadyToSwitchOn | OperationEnabled | SwitchedOn => SwitchedOn,
                other => other,
            }
        } else if cw & 0x008F == 0x000F {
            match s {
                SwitchedOn | OperationEnabled | QuickStopActive => OperationEnabled,
                other => other,
            }
        } else {
            s
        };
        self.set_state(t, to);
    }
}
