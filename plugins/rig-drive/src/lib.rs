//! The rig's drive: a Maxon EPOS2 current drive spoken to over its serial
//! protocol, the replay of a profile under the plugin's safety rules, the
//! records it writes, and an emulated drive with the arm's physics for
//! testing without hardware. The rig plugin (`equifinal-rig`) re-exports all
//! of it and adds the commands and the Table IV study on top.
//!
//! - [`protocol`]: frames, CRC-16/XMODEM over words, RS232 ('O'/'F'
//!   handshake) and USB (DLE/STX, stuffing) framings, object dictionary.
//! - [`transport`] and [`link`]: bytes over a serial port, a pty or an
//!   in-memory pipe; one request/answer exchange with reply timeouts.
//! - [`Epos2`]: the driver (CiA 402 state machine, Current Mode −3, set
//!   points in 0x2030, the drive's own limit 0x6410-02), behind [`Rig`].
//! - [`replay()`]: connect, configure, enable, play with host timestamps,
//!   run out to rest, read the final position, disable — a [`Measurement`].
//! - [`emulator`]: a fake EPOS2 on a pty or pipe, with encoder
//!   quantisation, backlash, current-loop lag, I²t, seeded noise, Table III's
//!   extra friction and inertia, and fault injection.
//!
//! The command-line functions and the Table IV study live in the rig
//! plugin, `equifinal-rig`, built apart from this crate: they hold most of
//! the serde code (recipes, results files) and are compiled without
//! optimisation, while the wire, the replay loop and the emulator are
//! compiled with it.
//!
//! # Module map
//!
//! Dependencies point one way, from the wire up to the drivers (each
//! module uses only those on earlier lines; a test in `tests/modules.rs`
//! reads the `crate::` paths and checks the graph has no cycle):
//!
//! 1. `protocol`, `clock`, `transport`, then `link` (frames over bytes).
//! 2. `drive`: the drive's plain data ([`Limits`], [`DriveInfo`],
//!    [`Exchange`], [`Reading`], [`SafeStop`], [`StopStep`],
//!    [`HARD_MAX_CURRENT`]); it knows only `protocol`.
//! 3. `options`: [`ReplayOptions`] and [`Interrupt`], plain data over `drive`.
//! 4. `measurement`: the records ([`Measurement`], [`Sample`], …); they name
//!    drive types and options, never the [`Rig`] trait or the replay.
//! 5. `error`: [`RigError`], whose `Aborted` variant carries a
//!    [`Measurement`] — so everything that returns a `RigError` sits above
//!    the records, and the few methods of lower types that do
//!    ([`Limits::validate`], [`ReplayOptions::validate`], [`Measurement::new`],
//!    [`Measurement::write_atomic`], [`Measurement::read`]) are defined in
//!    the upper modules (`rig`, `replay`, `measurement_file`).
//! 6. `rig`: the [`Rig`] trait, primitives only (connect, configure, enable,
//!    one set point, one sample, disable, the driver's safe stop).
//! 7. `replay`: the sequence and the safety loop as free functions. Apart
//!    from the drivers themselves and tests, it is the only caller of a
//!    [`Rig`]'s methods, so every safety rule (refusal, envelope, speed,
//!    lateness, actual current, drive state, Ctrl-C, the safe stop after any
//!    error) is applied in one place that no driver can override.
//! 8. [`Epos2`] (`epos2`) implements [`Rig`]; [`emulator`] fakes a drive on
//!    the wire and knows no `Rig`; the rig plugin's commands and study call
//!    [`replay()`].
//!
//! # Safety rules (the plugin's, not the caller's)
//!
//! - **Current:** a profile with any |I| > I_max is *refused* (never
//!   clipped) before the port is touched; the driver's single 0x2030 writer
//!   refuses any value beyond the configured limit; the drive's output
//!   current limit 0x6410-02 is set to I_max and read back before enabling.
//! - **Envelope:** position (relative to the start) and speed are checked on
//!   every sample.
//! - **Timing:** a set point acknowledged more than `late_margin` after its
//!   time aborts the replay; the real driver paces by the wall clock.
//! - **Safe stop** (0 mA, then disable voltage, then read the state) on every
//!   error after connecting, on drop of the driver while it may be powered,
//!   and on Ctrl-C (an [`Interrupt`] flag checked every sample period).
//! - **Actual current** is read at every sample, so an I²t clamp shows in
//!   the log and, beyond `current_tolerance`, aborts the replay.
//!
//! # Clocks
//!
//! Everything is timed by a [`Clock`]. The real driver uses [`WallClock`].
//! Tests and dry runs use [`FastClock`], shared with the emulator: waiting is
//! skipped (the emulator integrates over the skipped time when the next
//! request arrives) while serial I/O and timeouts still cost real time.
//! [`SimulatedClock`] goes one step further for emulated studies: only
//! waiting moves it, so a replay gives the same bits on every run.
#![warn(missing_docs)]

pub mod clock;
mod drive;
pub mod emulator;
mod epos2;
mod error;
pub mod link;
mod measurement;
mod measurement_file;
mod options;
pub mod protocol;
mod replay;
mod rig;
pub mod transport;

pub use clock::{Clock, EmulatedClock, FastClock, SimulatedClock, WallClock};
pub use drive::{DriveInfo, Exchange, HARD_MAX_CURRENT, Limits, Reading, SafeStop, StopStep};
pub use emulator::{Emulator, EmulatorConfig, EmulatorHandle, EmulatorLog, FaultKind, FaultPlan};
pub use epos2::{Epos2, Epos2Config};
pub use error::RigError;
pub use link::{LinkConfig, LinkError, LinkStats};
pub use measurement::{
    FaultRecord, MEASUREMENT_FORMAT, Measurement, SafeStopRecord, Sample, SetpointRecord,
};
pub use options::{Interrupt, ReplayOptions};
pub use protocol::{Frame, Framing};
pub use replay::{check_profile, replay};
pub use rig::Rig;
