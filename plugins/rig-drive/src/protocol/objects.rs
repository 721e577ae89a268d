//! EPOS2 object dictionary entries used by the replay (EPOS.md §2), the
//! CiA 402 state machine, and the meanings of common abort codes.

use serde::{Deserialize, Serialize};

/// The width and signedness of an object's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Kind {
    /// Unsigned 8-bit.
    U8,
    /// Signed 8-bit.
    I8,
    /// Unsigned 16-bit.
    U16,
    /// Signed 16-bit.
    I16,
    /// Unsigned 32-bit.
    U32,
    /// Signed 32-bit.
    I32,
}

impl Kind {
    /// Bits in the value.
    pub fn bits(self) -> u32 {
        match self {
            Kind::U8 | Kind::I8 => 8,
            Kind::U16 | Kind::I16 => 16,
            Kind::U32 | Kind::I32 => 32,
        }
    }

    /// Whether the value is signed.
    pub fn signed(self) -> bool {
        matches!(self, Kind::I8 | Kind::I16 | Kind::I32)
    }

    /// Whether `v` fits the type.
    pub fn fits(self, v: i64) -> bool {
        let b = self.bits();
        if self.signed() {
            (-(1i64 << (b - 1))..(1i64 << (b - 1))).contains(&v)
        } else {
            (0..(1i64 << b)).contains(&v)
        }
    }

    /// The 4 data bytes (as a u32) for `v`: the low bytes hold the value.
    ///
    /// Upper bytes (EPOS.md §1.2): an INT8 is zero-extended, as ual-arm writes
    /// Current Mode (−3 as `0x000000FD`, known to work on an EPOS2); an INT16
    /// is sign-extended (whether the drive needs it is UNCONFIRMED;
    /// sign-extension is the conservative choice), so −500 mA is `0xFFFFFE0C`.
    pub fn encode(self, v: i64) -> u32 {
        if self == Kind::I8 {
            u32::from(v as i8 as u8)
        } else if self.signed() {
            v as i32 as u32
        } else {
            let mask = if self.bits() == 32 {
                u32::MAX
            } else {
                (1u32 << self.bits()) - 1
            };
            (v as u32) & mask
        }
    }

    /// The value in the low bytes of `raw`, masked to the type's width and
    /// sign-extended if signed (upper bytes are ignored: they can be garbage).
    pub fn decode(self, raw: u32) -> i64 {
        match self {
            Kind::U8 => i64::from(raw as u8),
            Kind::I8 => i64::from(raw as u8 as i8),
            Kind::U16 => i64::from(raw as u16),
            Kind::I16 => i64::from(raw as u16 as i16),
            Kind::U32 => i64::from(raw),
            Kind::I32 => i64::from(raw as i32),
        }
    }
}

/// One object dictionary entry: index, subindex, type and name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Object {
    /// Index, e.g. 0x6041.
    pub index: u16,
    /// Subindex.
    pub subindex: u8,
    /// Value type.
    pub kind: Kind,
    /// Short name for messages.
    pub name: &'static str,
}

impl std::fmt::Display for Object {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "0x{:04X}-{:02X} ({})",
            self.index, self.subindex, self.name
        )
    }
}

const fn obj(index: u16, subindex: u8, kind: Kind, name: &'static str) -> Object {
    Object {
        index,
        subindex,
        kind,
        name,
    }
}

/// 0x6040-00 Controlword.
pub const CONTROLWORD: Object = obj(0x6040, 0, Kind::U16, "controlword");
/// 0x6041-00 Statusword.
pub const STATUSWORD: Object = obj(0x6041, 0, Kind::U16, "statusword");
/// 0x6060-00 Modes of operation.
pub const MODE: Object = obj(0x6060, 0, Kind::I8, "modes of operation");
/// 0x6061-00 Modes of operation display.
pub const MODE_DISPLAY: Object = obj(0x6061, 0, Kind::I8, "modes of operation display");
/// 0x2030-00 Current Mode setting value, mA.
pub const CURRENT_SETPOINT: Object = obj(0x2030, 0, Kind::I16, "current mode setting value");
/// 0x2031-00 Current demand value, mA.
pub const CURRENT_DEMAND: Object = obj(0x2031, 0, Kind::I16, "current demand value");
/// 0x6064-00 Position actual value, encoder increments.
pub const POSITION_ACTUAL: Object = obj(0x6064, 0, Kind::I32, "position actual value");
/// 0x606C-00 Velocity actual value, motor rpm.
pub const VELOCITY_ACTUAL: Object = obj(0x606C, 0, Kind::I32, "velocity actual value");
/// 0x6078-00 Current actual value, mA.
pub const CURRENT_ACTUAL: Object = obj(0x6078, 0, Kind::I16, "current actual value");
/// 0x2027-00 Current actual value averaged, mA.
pub const CURRENT_AVERAGED: Object = obj(0x2027, 0, Kind::I16, "current actual value averaged");
/// 0x6410-01 Continuous current limit (I²t basis), mA.
pub const CONTINUOUS_CURRENT_LIMIT: Object = obj(0x6410, 1, Kind::U16, "continuous current limit");
/// 0x6410-02 Output (peak) current limit, mA.
pub const OUTPUT_CURRENT_LIMIT: Object = obj(0x6410, 2, Kind::U16, "output current limit");
/// 0x6410-05 Thermal time constant winding (units of 0.1 s, UNCONFIRMED).
pub const THERMAL_TIME_CONSTANT: Object =
    obj(0x6410, 5, Kind::U16, "thermal time constant winding");
/// 0x2210-01 Encoder pulses per motor turn (counts = 4 × pulses).
pub const ENCODER_PULSES: Object = obj(0x2210, 1, Kind::U32, "encoder pulse number");
/// 0x2005-00 RS232 frame timeout (ms, UNCONFIRMED unit).
pub const RS232_FRAME_TIMEOUT: Object = obj(0x2005, 0, Kind::U16, "RS232 frame timeout");
/// 0x1001-00 Error register.
pub const ERROR_REGISTER: Object = obj(0x1001, 0, Kind::U8, "error register");
/// 0x1003-01 Error history, latest entry.
pub const ERROR_HISTORY_1: Object = obj(0x1003, 1, Kind::U32, "error history 1");

/// The value of 0x6060 for Current Mode.
pub const CURRENT_MODE: i8 = -3;

/// Controlword commands (EPOS.md §2.1).
pub mod controlword {
    /// Shutdown: to Ready to switch on (power stage off).
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on: to Switched on (also "disable operation").
    pub const SWITCH_ON: u16 = 0x0007;
    /// Switch on + enable operation.
    pub const ENABLE_OPERATION: u16 = 0x000F;
    /// Disable voltage: to Switch on disabled from any state but Fault.
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Quick stop.
    pub const QUICK_STOP: u16 = 0x0002;
    /// Fault reset (bit 7, acts on the rising edge).
    pub const FAULT_RESET: u16 = 0x0080;
}

/// A CiA 402 drive state, decoded from the statusword.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveState {
    /// Not ready to switch on.
    NotReadyToSwitchOn,
    /// Switch on disabled.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on (power stage on, no torque).
    SwitchedOn,
    /// Operation enabled: the current controller follows 0x2030.
    OperationEnabled,
    /// Quick stop active.
    QuickStopActive,
    /// Fault reaction active.
    FaultReactionActive,
    /// Fault.
    Fault,
}

impl DriveState {
    /// Decodes a statusword with the CiA 402 masks (0x4F, 0x6F).
    ///
    /// These agree with the EPOS2 table values of EPOS.md §2.1 (for example
    /// 0x0137 is Operation enabled, 0x0108 Fault) and ignore Maxon's extra bits.
    pub fn from_statusword(sw: u16) -> Self {
        match sw & 0x004F {
            0x0000 => return DriveState::NotReadyToSwitchOn,
            0x0040 => return DriveState::SwitchOnDisabled,
            0x000F => return DriveState::FaultReactionActive,
            0x0008 => return DriveState::Fault,
            _ => {}
        }
        match sw & 0x006F {
            0x0021 => DriveState::ReadyToSwitchOn,
            0x0023 => DriveState::SwitchedOn,
            0x0027 => DriveState::OperationEnabled,
            0x0007 => DriveState::QuickStopActive,
            // Any other pattern: treat as a fault, the safe reading.
            _ => DriveState::Fault,
        }
    }

    /// Whether the power stage may drive current in this state.
    pub fn powered(self) -> bool {
        matches!(
            self,
            DriveState::OperationEnabled
                | DriveState::QuickStopActive
                | DriveState::FaultReactionActive
        )
    }

    /// The EPOS2 statusword for this state (EPOS.md §2.1 table).
    pub fn statusword(self) -> u16 {
        match self {
            DriveState::NotReadyToSwitchOn => 0x0100,
            DriveState::SwitchOnDisabled => 0x0140,
            DriveState::ReadyToSwitchOn => 0x0121,
            DriveState::SwitchedOn => 0x0123,
            DriveState::OperationEnabled => 0x0137,
            DriveState::QuickStopActive => 0x0117,
            DriveState::FaultReactionActive => 0x011F,
            DriveState::Fault => 0x0108,
        }
    }
}

impl std::fmt::Display for DriveState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            DriveState::NotReadyToSwitchOn => "not ready to switch on",
            DriveState::SwitchOnDisabled => "switch on disabled",
            DriveState::ReadyToSwitchOn => "ready to switch on",
            DriveState::SwitchedOn => "switched on",
            DriveState::OperationEnabled => "operation enabled",
            DriveState::QuickStopActive => "quick stop active",
            DriveState::FaultReactionActive => "fault reaction active",
            DriveState::Fault => "fault",
        })
    }
}

/// What an EPOS error (abort) code means, where known (EPOS.md §1.2).
pub fn abort_meaning(code: u32) -> &'static str {
    match code {
        0 => "no error",
        0x0503_0000 => "toggle bit not alternated",
        0x0504_0000 => "SDO protocol timed out",
        0x0504_0001 => "command specifier not valid",
        0x0601_0000 => "unsupported access to an object",
        0x0601_0001 => "attempt to read a write-only object",
        0x0601_0002 => "attempt to write a read-only object",
        0x0602_0000 => "object does not exist",
        0x0604_0047 => "general internal incompatibility",
        0x0606_0000 => "access failed due to a hardware error",
        0x0607_0010 => "data type does not match",
        0x0609_0011 => "subindex does not exist",
        0x0609_0030 => "value range of parameter exceeded",
        0x0609_0031 => "value of parameter written too high",
        0x0609_0032 => "value of parameter written too low",
        0x0800_0000 => "general error",
        0x0800_0020 => "data cannot be transferred or stored",
        0x0800_0022 => "data cannot be transferred because of the device state",
        0x0F00_FFBF => "illegal command",
        0x0F00_FFC0 => "wrong NMT state",
        _ => "unknown error code",
    }
}

/// What an EPOS2 device error code (error history 0x1003) means, where known.
pub fn device_error_meaning(code: u32) -> &'static str {
    match code & 0xFFFF {
        0x0000 => "no error",
        0x1000 => "generic error",
        0x2310 => "overcurrent",
        0x3210 => "overvoltage",
        0x3220 => "undervoltage",
        0x4210 => "overtemperature",
        0x5113 => "supply voltage (+5 V) too low",
        0x6100 => "internal software error",
        0x7320 => "position sensor error",
        0x8110 => "CAN overrun",
        0x8611 => "following error",
        0xFF01 => "hall sensor error",
        _ => "unknown device error",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_values_decode_to_their_states() {
        for s in [
            DriveState::NotReadyToSwitchOn,
            DriveState::SwitchOnDisabled,
            DriveState::ReadyToSwitchOn,
            DriveState::SwitchedOn,
            DriveState::OperationEnabled,
            DriveState::QuickStopActive,
            DriveState::FaultReactionActive,
            DriveState::Fault,
        ] {
            assert_eq!(DriveState::from_statusword(s.statusword()), s, "{s}");
        }
        // Maxon extras (refresh 0x4123, measure init 0x4133) are switched on.
        assert_eq!(DriveState::from_statusword(0x4123), DriveState::SwitchedOn);
        assert_eq!(DriveState::from_statusword(0x4133), DriveState::SwitchedOn);
        // Warning bit 7 does not change the state.
        assert_eq!(
            DriveState::from_statusword(0x0137 | 0x0080),
            DriveState::OperationEnabled
        );
    }

    #[test]
    fn values_are_masked_and_sign_extended() {
        assert_eq!(Kind::I16.encode(-500), 0xFFFF_FE0C);
        assert_eq!(Kind::I16.encode(500), 0x0000_01F4);
        assert_eq!(Kind::I8.encode(-3), 0x0000_00FD);
        assert_eq!(Kind::I16.decode(0x8090_FE0C), -500);
        assert_eq!(Kind::U16.decode(0x8090_07D0), 2000);
        assert_eq!(Kind::I8.decode(0x0000_00FD), -3);
        assert_eq!(Kind::I32.decode(0xFFFF_FFFF), -1);
        assert!(Kind::I16.fits(-32768) && !Kind::I16.fits(32768));
        assert!(Kind::U16.fits(65535) && !Kind::U16.fits(-1));
    }
}
