//! Helpers shared by the rig's integration tests.
#![allow(dead_code)]

use std::sync::{Arc, Mutex, MutexGuard};

use equifinal_arm1dof::{Arm1Dof, Current};
use equifinal_core::{Plant, Signal, Task};
use equifinal_rig::{
    Clock, Emulator, EmulatorConfig, EmulatorHandle, Epos2, Epos2Config, FastClock, Framing,
    LinkConfig, ReplayOptions,
};

/// The brief's feasible-ish profile, A per 0.1 s segment.
pub const PROFILE: [f64; 10] = [1.2, 0.6, 0.2, -0.3, -0.6, -0.4, 0.0, 0.1, 0.0, 0.0];

/// Timing-sensitive tests run one at a time (2 shared cores).
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The exact simulator's rest position for `signal` with the arm's values
/// changed by `extra_mu_c` (N·m) and `extra_j` (kg·m²).
pub fn model_rest(signal: &Signal, extra_mu_c: f64, extra_j: f64) -> (f64, f64) {
    let arm = Arm1Dof::default();
    let mut values: Vec<f64> = arm.parameters().iter().map(|p| p.nominal).collect();
    values[0] += extra_mu_c;
    values[3] += extra_j;
    let o = arm
        .simulate(&values, &Current::default(), signal, &Task::default())
        .expect("the model comes to rest");
    (o.rest_position[0], o.rest_time)
}

/// Replay options for tests: generous timeouts (a loaded 2-core machine).
pub fn options() -> ReplayOptions {
    ReplayOptions {
        sample_period: 0.02,
        late_margin: 0.025,
        ..ReplayOptions::default()
    }
}

/// Fault tests: a longer period so a 25 ms reply timeout fits twice.
pub fn fault_options() -> ReplayOptions {
    ReplayOptions {
        sample_period: 0.1,
        late_margin: 0.05,
        ..ReplayOptions::default()
    }
}

pub fn driver(framing: Framing, reply_timeout: f64) -> Epos2Config {
    Epos2Config {
        link: LinkConfig {
            framing,
            reply_timeout,
            ..LinkConfig::default()
        },
        ..Epos2Config::default()
    }
}

pub enum Wire {
    Pty,
    Memory,
}

/// An emulator and a driver connected by `wire`, sharing a fast clock.
pub fn rig(
    emu: EmulatorConfig,
    wire: Wire,
    reply_timeout: f64,
) -> (EmulatorHandle, Epos2, Arc<dyn Clock>) {
    let clock: Arc<dyn Clock> = Arc::new(FastClock::new());
    let framing = emu.framing;
    let (handle, transport): (EmulatorHandle, Box<dyn equifinal_rig::transport::Transport>) =
        match wire {
            Wire::Pty => {
                let (h, t, _) = Emulator::spawn_pty(emu, clock.clone()).expect("pty");
                (h, Box::new(t))
            }
            Wire::Memory => {
                let (h, t) = Emulator::spawn_memory(emu, clock.clone()).expect("pipe");
                (h, Box::new(t))
            }
        };
    let rig = Epos2::new(transport, driver(framing, reply_timeout), clock.clone());
    (handle, rig, clock)
}

/// The drive-applied times of a replay's set points (the emulator's clock is
/// the driver's), matched to the host's records: `(t, mA)`.
pub fn applied_times(
    m: &equifinal_rig::Measurement,
    log: &equifinal_rig::EmulatorLog,
) -> Vec<(f64, i16)> {
    let sp = log.setpoints();
    m.setpoints
        .iter()
        .map(|r| {
            let (lo, hi) = (m.epoch + r.sent, m.epoch + r.acked);
            *sp.iter()
                .find(|(t, ma)| *t >= lo && *t <= hi && *ma == r.milliamps)
                .expect("each acknowledged set point was applied inside its exchange")
        })
        .collect()
}

/// A piecewise-constant signal from `(t, mA)` set points, time relative to
/// the first; the last set point (the final 0) ends the signal.
pub fn signal_from(times: &[(f64, i16)]) -> Signal {
    let t0 = times[0].0;
    let mut breaks = vec![0.0];
    let mut coefficients = vec![];
    for w in times.windows(2) {
        breaks.push(w[1].0 - t0);
        coefficients.push(f64::from(w[0].1) / 1000.0);
    }
    Signal {
        breaks,
        order: 1,
        channels: 1,
        coefficients,
        hold: 0.0.into(),
    }
}

/// The emulator's own arm (no backlash) run offline on `signal` to rest:
/// the joint angle it ends at.
pub fn emulated_rest(cfg: &equifinal_rig::emulator::ArmConfig, signal: &Signal) -> f64 {
    use equifinal_rig::emulator::arm::{Arm, Drive};
    let mut arm = Arm::new(
        equifinal_rig::emulator::ArmConfig {
            backlash: 0.0,
            ..cfg.clone()
        },
        0.0,
    );
    let n = signal.pieces();
    for k in 0..=n {
        let target = if k < n { signal.coefficients[k] } else { 0.0 };
        let end = if k < n {
            signal.breaks[k + 1]
        } else {
            signal.duration() + 5.0
        };
        let d = Drive {
            target,
            limit: 2.0,
            continuous: 3.0,
            thermal_tau: 16.3,
        };
        arm.advance_to(end, &d);
    }
    arm.snapshot().joint
}

/// Whether two JSON values agree, numbers to 1e-12 relative (serde_json's
/// default float parsing may differ from the written value in the last bit).
pub fn json_close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1.0)
        }
        (Array(x), Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| json_close(a, b))
        }
        (Object(x), Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| json_close(v, w)))
        }
        _ => a == b,
    }
}
