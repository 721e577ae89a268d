//! Replay of command profiles on a real one-DOF arm: the plugin's commands
//! (`equifinal replay`, `equifinal rig emulate`) and the paper's hardware
//! experiment, Table IV, on the emulated rig.
//!
//! The drive itself (the EPOS2 protocol, the replay under the plugin's
//! safety rules, the records, the emulated drive) is the crate
//! `equifinal-rig-drive`, re-exported here whole: `equifinal_rig::Measurement`,
//! `equifinal_rig::emulator::ArmConfig` and the rest name the same items.
//! The drive's crate holds the code that runs once per sample and is built
//! with optimisation. This one holds the recipes, results files and figures,
//! most of the plugin's serde code, and is built without it (the workspace's
//! `[profile.release.package]`).
//!
//! - [`cli`]: the functions behind `equifinal replay` and `equifinal rig emulate`.
//! - [`grid`]: the paper's hardware experiment (Table IV) on the emulated
//!   rig: the grid of three-set-point profiles and their replays.
#![warn(missing_docs)]

// The drive whole: its items and its public modules (`clock`, `emulator`,
// `link`, `protocol`, `transport`).
pub use equifinal_rig_drive::*;

pub mod cli;
pub mod grid;
