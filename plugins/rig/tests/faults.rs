//! Injected faults end in the safe state (0 mA set, then disabled) within one
//! sample period, keep every sample taken, and name what happened.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use common::{PROFILE, Wire, rig, serial};
use equifinal_rig::emulator::EventKind;
use equifinal_rig::protocol::objects::DriveState;
use equifinal_rig::{
    EmulatorConfig, EmulatorLog, FaultKind, FaultPlan, Framing, Interrupt, Limits, Measurement,
    ReplayOptions, Rig, RigError, replay,
};

const REPLY_TIMEOUT: f64 = 0.02;

fn options() -> ReplayOptions {
    ReplayOptions {
        sample_period: 0.05,
        late_margin: 0.04,
        ..ReplayOptions::default()
    }
}

fn with_fault(framing: Framing, kind: FaultKind, at: f64) -> EmulatorConfig {
    EmulatorConfig {
        framing,
        fault: Some(FaultPlan { kind, at }),
        ..EmulatorConfig::default()
    }
}

/// Runs a replay that must abort; returns the cause, the measurement, the log.
fn aborted(
    emu: EmulatorConfig,
    wire: Wire,
    opts: &ReplayOptions,
) -> (RigError, Measurement, EmulatorLog) {
    let (handle, mut r, _clock) = rig(emu, wire, REPLY_TIMEOUT);
    let err = replay(&mut r, &PROFILE, 1.0, opts).expect_err("the replay must abort");
    drop(r);
    let log = handle.stop();
    match err {
        RigError::Aborted { cause, measurement } => (*cause, *measurement, log),
        other => panic!("expected an abort, got {other}"),
    }
}

/// Every complete sample is kept: the answered position reads are the start
/// reading, one per sample, and at most one of a sample cut short by the fault.
fn keeps_every_sample(m: &Measurement, log: &EmulatorLog) {
    let reads = log
        .requests
        .iter()
        .filter(|r| r.answered && r.frame.opcode == 0x10)
        .filter(|r| r.frame.address().is_some_and(|(i, _, _)| i == 0x6064))
        .count();
    let n = m.samples.len();
    assert!(n > 0, "no samples");
    assert!(
        n + 1 == reads || n + 2 == reads,
        "{n} samples kept, {reads} position reads answered"
    );
    assert!(m.samples.windows(2).all(|w| w[0].t < w[1].t));
}

/// Host-driven safe stop after the onset: 0 mA first, then the power stage
/// off, both within one sample period of the onset. Returns onset → disable, s.
fn safe_within_a_period(m: &Measurement, log: &EmulatorLog, period: f64) -> f64 {
    let onset = log.fault_onset().expect("the fault struck");
    let (zero, off) = log
        .safe_stop_after(onset)
        .expect("0 mA then a disabling controlword reached the drive");
    assert!(zero <= off, "0 mA before disable");
    assert!(
        off - onset <= period,
        "safe {:.1} ms after the onset (period {:.0} ms)",
        (off - onset) * 1e3,
        period * 1e3
    );
    let stop = m.safe_stop.as_ref().expect("a safe stop was made");
    assert!(stop.stop.confirmed(), "{}", stop.summary());
    assert_eq!(
        log.events.iter().rev().find_map(|e| match e.kind {
            EventKind::State { to, .. } => Some(to),
            _ => None,
        }),
        Some(DriveState::SwitchOnDisabled)
    );
    off - onset
}

fn report(name: &str, cause: &RigError, m: &Measurement, onset_to_safe: Option<f64>) {
    let s = m.safe_stop.as_ref().unwrap();
    eprintln!(
        "{name}: \"{cause}\"; {} samples kept; detection → disable acknowledged {}; onset → safe at the drive {}",
        m.samples.len(),
        s.detection_to_disabled()
            .map_or("never".into(), |d| format!("{:.2} ms", d * 1e3)),
        onset_to_safe.map_or("n/a".into(), |d| format!("{:.2} ms", d * 1e3)),
    );
}

#[test]
fn dropped_byte_times_out_and_stops_safely() {
    let _g = serial();
    let opts = options();
    let (cause, m, log) = aborted(
        with_fault(Framing::Rs232, FaultKind::DropByte, 0.42),
        Wire::Pty,
        &opts,
    );
    assert_eq!(cause.kind(), "no_reply", "{cause}");
    assert!(cause.to_string().contains("did not answer"), "{cause}");
    keeps_every_sample(&m, &log);
    let d = safe_within_a_period(&m, &log, opts.sample_period);
    report("dropped byte (rs232, pty)", &cause, &m, Some(d));
    assert_eq!(m.faults.len(), 1);
    assert_eq!(m.faults[0].kind, "no_reply");
}

#[test]
fn bad_crc_is_detected_and_stops_safely() {
    let _g = serial();
    let opts = options();
    let (cause, m, log) = aborted(
        with_fault(Framing::Rs232, FaultKind::BadCrc, 0.42),
        Wire::Pty,
        &opts,
    );
    assert_eq!(cause.kind(), "bad_crc", "{cause}");
    assert!(cause.to_string().contains("bad CRC"), "{cause}");
    keeps_every_sample(&m, &log);
    let d = safe_within_a_period(&m, &log, opts.sample_period);
    report("bad CRC (rs232, pty)", &cause, &m, Some(d));
}

#[test]
fn bad_crc_over_usb_framing_too() {
    let _g = serial();
    let opts = options();
    let (cause, m, log) = aborted(
        with_fault(Framing::Usb, FaultKind::BadCrc, 0.42),
        Wire::Memory,
        &opts,
    );
    assert_eq!(cause.kind(), "bad_crc", "{cause}");
    keeps_every_sample(&m, &log);
    let d = safe_within_a_period(&m, &log, opts.sample_period);
    report("bad CRC (usb, memory)", &cause, &m, Some(d));
}

#[test]
fn drive_fault_state_is_named_and_the_host_stops_safely() {
    let _g = serial();
    let opts = options();
    let (cause, m, log) = aborted(
        with_fault(Framing::Rs232, FaultKind::DriveFault { code: 0x2310 }, 0.42),
        Wire::Pty,
        &opts,
    );
    assert_eq!(cause.kind(), "drive_fault", "{cause}");
    assert!(cause.to_string().contains("overcurrent"), "{cause}");
    assert!(cause.to_string().contains("0x2310"), "{cause}");
    keeps_every_sample(&m, &log);
    let onset = log.fault_onset().unwrap();
    // The drive cut its own power stage at the onset ...
    assert_eq!(log.unpowered_after(onset - 1e-9), Some(onset));
    // ... and the host's 0 mA then disable followed within one period of detection.
    let detected = m.epoch + m.safe_stop.as_ref().unwrap().detected;
    let (zero, off) = log.safe_stop_after(onset).expect("host safe stop");
    assert!(zero <= off);
    assert!(detected - onset <= opts.sample_period + 3.0 * REPLY_TIMEOUT);
    assert!(off - detected <= opts.sample_period, "{} s", off - detected);
    report(
        "drive fault 0x2310 (rs232, pty)",
        &cause,
        &m,
        Some(off - onset),
    );
    eprintln!(
        "  drive fault: onset → host detection {:.2} ms (polled once per sample period), detection → disable at the drive {:.2} ms",
        (detected - onset) * 1e3,
        (off - detected) * 1e3
    );
}

#[test]
fn a_silent_drive_on_rs232_is_named_and_the_safe_stop_is_attempted() {
    let _g = serial();
    let opts = options();
    let (cause, m, log) = aborted(
        with_fault(Framing::Rs232, FaultKind::Silent, 0.42),
        Wire::Pty,
        &opts,
    );
    assert_eq!(cause.kind(), "no_reply", "{cause}");
    assert!(
        cause.to_string().contains("no 'O' after the OpCode"),
        "{cause}"
    );
    keeps_every_sample(&m, &log);
    let stop = m.safe_stop.as_ref().unwrap();
    // No drive can confirm: the report says so instead of pretending.
    assert!(!stop.stop.confirmed());
    assert!(
        stop.summary().starts_with("UNCONFIRMED"),
        "{}",
        stop.summary()
    );
    // The host tried: the 0x11 (WriteObject) OpCodes of the safe stop reached
    // the drive's receiver, the first within one reply timeout of detection.
    let onset = log.fault_onset().unwrap();
    let detected = m.epoch + stop.detected;
    let tries: Vec<f64> = log
        .events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Ignored { byte: 0x11 } if e.t >= onset => Some(e.t),
            _ => None,
        })
        .collect();
    assert!(tries.len() >= 4, "2 attempts × (0 mA, disable): {tries:?}");
    assert!(
        tries[0] - detected <= REPLY_TIMEOUT,
        "{}",
        tries[0] - detected
    );
    assert!(detected - onset <= opts.sample_period);
    report("silent drive (rs232, pty)", &cause, &m, None);
}

#[test]
fn a_silent_drive_on_usb_still_receives_the_safe_stop() {
    let _g = serial();
    let opts = options();
    let (cause, m, log) = aborted(
        with_fault(Framing::Usb, FaultKind::Silent, 0.42),
        Wire::Memory,
        &opts,
    );
    assert_eq!(cause.kind(), "no_reply", "{cause}");
    keeps_every_sample(&m, &log);
    // Its transmitter is dead but it executes: the drive is safe within a
    // period, though the host cannot confirm it.
    let onset = log.fault_onset().unwrap();
    let (zero, off) = log.safe_stop_after(onset).expect("received");
    assert!(zero <= off && off - onset <= opts.sample_period);
    assert!(!m.safe_stop.as_ref().unwrap().stop.confirmed());
    report("silent drive (usb, memory)", &cause, &m, Some(off - onset));
}

#[test]
fn a_slow_drive_makes_a_set_point_late_and_aborts() {
    let _g = serial();
    let opts = ReplayOptions {
        late_margin: 0.01,
        ..options()
    };
    let (cause, m, log) = aborted(
        with_fault(Framing::Rs232, FaultKind::Slow { delay: 0.015 }, 0.42),
        Wire::Memory,
        &opts,
    );
    assert_eq!(cause.kind(), "late_setpoint", "{cause}");
    assert!(
        cause.to_string().contains("ms late (margin 10.0 ms)"),
        "{cause}"
    );
    keeps_every_sample(&m, &log);
    let d = safe_within_a_period(&m, &log, opts.sample_period);
    report("slow drive (rs232, memory)", &cause, &m, Some(d));
}

#[test]
fn a_refused_write_is_named() {
    let _g = serial();
    let opts = options();
    let (cause, m, log) = aborted(
        with_fault(
            Framing::Rs232,
            FaultKind::Refuse { code: 0x0F00_FFC0 },
            0.42,
        ),
        Wire::Memory,
        &opts,
    );
    assert_eq!(cause.kind(), "drive_refused", "{cause}");
    assert!(cause.to_string().contains("wrong NMT state"), "{cause}");
    keeps_every_sample(&m, &log);
    safe_within_a_period(&m, &log, opts.sample_period);
}

#[test]
fn a_five_amp_profile_is_refused_and_never_sent() {
    let _g = serial();
    let (handle, mut r, _) = rig(EmulatorConfig::default(), Wire::Pty, REPLY_TIMEOUT);
    let mut profile = PROFILE;
    profile[3] = 5.0;
    let err = replay(&mut r, &profile, 1.0, &options()).expect_err("refused");
    match &err {
        RigError::ProfileRefused {
            step,
            current,
            max_current,
        } => assert_eq!((*step, *current, *max_current), (3, 5.0, 2.0)),
        other => panic!("expected ProfileRefused, got {other}"),
    }
    assert!(err.to_string().contains("nothing was sent"));
    // Refused before the port was touched: the drive saw nothing at all.
    std::thread::sleep(std::time::Duration::from_millis(20));
    assert!(handle.log().requests.is_empty());

    // Asking the driver directly after configuring: refused, not sent.
    r.connect().unwrap();
    r.configure(&Limits::default()).unwrap();
    for bad in [5.0, -5.0, 2.0005, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            r.set_current(bad),
            Err(RigError::CurrentRefused { .. })
        ));
    }
    r.set_current(2.0).expect("the limit itself is allowed");
    let writes = handle.log().current_writes();
    assert!(writes.iter().all(|w| w.1.abs() <= 2000), "{writes:?}");
    assert_eq!(writes.last().unwrap().1, 2000);
    // The drive's own limit was set to I_max before anything was enabled.
    let limit_write = handle
        .log()
        .requests
        .iter()
        .find(|q| {
            q.frame
                .address()
                .is_some_and(|(i, s, _)| i == 0x6410 && s == 2)
                && q.frame.opcode == 0x11
        })
        .map(|q| q.frame.dword(2).unwrap());
    assert_eq!(limit_write, Some(2000));
}

#[test]
fn ctrl_c_stops_within_a_sample_period() {
    let _g = serial();
    let opts_base = options();
    let (handle, mut r, clock) = rig(EmulatorConfig::default(), Wire::Memory, REPLY_TIMEOUT);
    let flag = Arc::new(AtomicBool::new(false));
    let opts = ReplayOptions {
        interrupt: Interrupt::new(flag.clone()),
        ..opts_base
    };
    let handle = Arc::new(handle);
    let watcher = {
        let (h, f, c) = (handle.clone(), flag.clone(), clock.clone());
        std::thread::spawn(move || {
            // Raise the flag once the fifth set point has been applied.
            loop {
                if h.log().setpoints().iter().filter(|s| s.1 != 0).count() >= 5 {
                    let t = c.seconds();
                    f.store(true, Ordering::SeqCst);
                    return t;
                }
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
        })
    };
    let err = replay(&mut r, &PROFILE, 1.0, &opts).expect_err("interrupted");
    let raised = watcher.join().unwrap();
    assert_eq!(err.kind(), "interrupted");
    let m = err.measurement().unwrap();
    let log = handle.log();
    let (zero, off) = log.safe_stop_after(raised).expect("safe stop after Ctrl-C");
    assert!(
        zero <= off && off - raised <= opts.sample_period,
        "{} s",
        off - raised
    );
    assert!(m.safe_stop.as_ref().unwrap().stop.confirmed());
    eprintln!(
        "Ctrl-C: flag → disable at the drive {:.2} ms",
        (off - raised) * 1e3
    );
}

#[test]
fn leaving_the_envelope_stops_safely() {
    let _g = serial();
    let opts = ReplayOptions {
        limits: Limits {
            position_max: 0.1,
            ..Limits::default()
        },
        ..options()
    };
    let (handle, mut r, _) = rig(EmulatorConfig::default(), Wire::Memory, REPLY_TIMEOUT);
    let err = replay(&mut r, &PROFILE, 1.0, &opts).expect_err("outside");
    assert_eq!(err.kind(), "outside_envelope", "{err}");
    let m = err.measurement().unwrap();
    let last = m.samples.last().unwrap();
    assert!(last.position > 0.1);
    assert!(
        m.samples[..m.samples.len() - 1]
            .iter()
            .all(|s| s.position <= 0.1)
    );
    let log = handle.log();
    let (_, off) = log.safe_stop_after(m.epoch + last.t).unwrap();
    assert!(off - (m.epoch + last.t) <= opts.sample_period);
}

#[test]
fn an_i2t_clamp_shows_in_the_log_and_aborts() {
    let _g = serial();
    let emu = EmulatorConfig {
        continuous_current_limit_ma: 500,
        thermal_time_constant_raw: 1,
        ..EmulatorConfig::default()
    };
    let (_h, mut r, _) = rig(emu, Wire::Memory, 0.01);
    // Four samples per 0.1 s step; two deviating ones in a row abort.
    let err = replay(&mut r, &PROFILE, 1.0, &common::options()).expect_err("clamped");
    assert_eq!(err.kind(), "current_deviation", "{err}");
    assert!(err.to_string().contains("I²t"), "{err}");
    let m = err.measurement().unwrap();
    let last = m.samples.last().unwrap();
    assert!(
        (last.current - 0.5).abs() < 0.05,
        "clamped near 0.5 A: {}",
        last.current
    );
    assert_eq!(last.commanded, 1.2);
    assert!(m.safe_stop.as_ref().unwrap().stop.confirmed());
}

#[test]
fn dropping_an_enabled_driver_stops_the_drive() {
    let _g = serial();
    let (handle, mut r, _) = rig(EmulatorConfig::default(), Wire::Memory, REPLY_TIMEOUT);
    r.connect().unwrap();
    r.configure(&Limits::default()).unwrap();
    r.enable().unwrap();
    r.set_current(0.5).unwrap();
    assert_eq!(handle.state(), DriveState::OperationEnabled);
    let t = handle.log().setpoints().last().unwrap().0;
    drop(r);
    let log = handle.log();
    assert!(log.safe_stop_after(t + 1e-12).is_some());
    assert_eq!(handle.state(), DriveState::SwitchOnDisabled);
}

#[test]
fn a_drive_found_in_fault_is_reset_and_replays() {
    let _g = serial();
    let emu = EmulatorConfig {
        start_in_fault: true,
        ..EmulatorConfig::default()
    };
    let (handle, mut r, _) = rig(emu, Wire::Memory, REPLY_TIMEOUT);
    let m = replay(&mut r, &PROFILE, 1.0, &options()).expect("completes after a fault reset");
    assert_eq!(m.drive.as_ref().unwrap().state, DriveState::Fault);
    let log = handle.log();
    assert!(log.events.iter().any(|e| matches!(
        e.kind,
        EventKind::State {
            from: DriveState::Fault,
            to: DriveState::SwitchOnDisabled
        }
    )));
}

#[test]
fn a_drive_left_enabled_is_stopped_at_connect() {
    let _g = serial();
    let (handle, mut r, _) = rig(EmulatorConfig::default(), Wire::Memory, REPLY_TIMEOUT);
    r.connect().unwrap();
    r.configure(&Limits::default()).unwrap();
    r.enable().unwrap();
    r.set_current(0.3).unwrap();
    assert_eq!(handle.state(), DriveState::OperationEnabled);
    // A new session finds the drive powered (a host that died mid-run).
    let info = r.connect().expect("reconnect");
    assert!(info.was_powered);
    assert_eq!(handle.state(), DriveState::SwitchOnDisabled);
    let t = handle.log().setpoints().iter().rev().nth(1).unwrap().0;
    assert!(handle.log().safe_stop_after(t + 1e-12).is_some());
}

#[test]
fn overspeed_stops_safely() {
    let _g = serial();
    let opts = ReplayOptions {
        limits: Limits {
            max_speed: 0.5,
            ..Limits::default()
        },
        ..options()
    };
    let (handle, mut r, _) = rig(EmulatorConfig::default(), Wire::Memory, REPLY_TIMEOUT);
    let err = replay(&mut r, &PROFILE, 1.0, &opts).expect_err("too fast");
    assert_eq!(err.kind(), "overspeed", "{err}");
    let m = err.measurement().unwrap();
    let t = m.epoch + m.samples.last().unwrap().t;
    let (_, off) = handle.log().safe_stop_after(t).unwrap();
    assert!(off - t <= opts.sample_period);
}
