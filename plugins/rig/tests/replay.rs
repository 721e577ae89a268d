//! Full replays against the emulated EPOS2, compared with the exact model.

mod common;

use common::{
    PROFILE, Wire, applied_times, emulated_rest, json_close, model_rest, options, rig, serial,
    signal_from,
};
use equifinal_core::Signal;
use equifinal_rig::emulator::ArmConfig;
use equifinal_rig::{EmulatorConfig, Framing, Measurement, replay};

struct Check {
    /// Final position from the encoder, relative to the start, rad.
    measured: f64,
    /// The emulator's true joint angle at the end, rad.
    true_joint: f64,
    /// Exact model, the profile at its nominal times.
    model_nominal_timing: f64,
    /// Exact model, the set points at the times the drive applied them.
    model: f64,
    /// The emulator's arm offline on the applied signal, no backlash: with
    /// and without its current-loop lag.
    lagged: f64,
    unlagged: f64,
    /// Half the backlash plus one count at start and one at the end.
    quantisation_and_backlash: f64,
    rest_time: f64,
    model_rest_time: f64,
    applied_stroke: f64,
}

fn full_replay(emu: EmulatorConfig, wire: Wire, extra_mu_c: f64, extra_j: f64) -> Check {
    let arm = emu.arm.clone();
    let (handle, mut rig, _clock) = rig(emu, wire, 0.010);
    let m = replay(&mut rig, &PROFILE, 1.0, &options()).expect("replay completes");
    let log = handle.log();
    let truth = handle.arm();
    assert!(m.completed);
    assert_eq!(
        m.setpoints.len(),
        PROFILE.len() + 1,
        "10 set points and the final 0"
    );
    assert!(m.samples.len() > 50, "{} samples", m.samples.len());
    assert!(m.faults.is_empty() && m.safe_stop.is_none());
    for (r, want) in m.setpoints.iter().zip(PROFILE.iter().chain([0.0].iter())) {
        assert_eq!(f64::from(r.milliamps) / 1000.0, *want);
        assert!(
            r.late_by >= 0.0 && r.late_by < 0.025,
            "late by {}",
            r.late_by
        );
    }
    assert!(log.current_writes().iter().all(|w| w.1.abs() <= 2000));
    // Every sample logged the actual current beside the set point.
    assert!(m.max_current_deviation(0.005) < 0.05);

    let nominal = Signal::piecewise_constant(1.0, &PROFILE);
    let (model_nominal_timing, _) = model_rest(&nominal, extra_mu_c, extra_j);
    let applied = signal_from(&applied_times(&m, &log));
    let (model, model_rest_time) = model_rest(&applied, extra_mu_c, extra_j);
    let no_lag = ArmConfig {
        current_lag: 0.0,
        ..arm.clone()
    };
    let count = 1.0 / arm.counts_per_rad();
    Check {
        measured: m.final_position.expect("final position"),
        true_joint: truth.joint,
        model_nominal_timing,
        model,
        lagged: emulated_rest(&arm, &applied),
        unlagged: emulated_rest(&no_lag, &applied),
        quantisation_and_backlash: 0.5 * arm.backlash + 2.0 * count,
        rest_time: m.rest_time.expect("rest time"),
        model_rest_time,
        applied_stroke: applied.duration(),
    }
}

fn check(name: &str, c: &Check) {
    let lag = c.lagged - c.unlagged;
    let tolerance = c.quantisation_and_backlash + lag.abs();
    eprintln!(
        "{name}: measured {:.6} rad; model {:.6} (applied timing), error {:+.3e} rad, tolerance {:.3e} \
         (backlash/2 + 2 counts {:.3e}, current-loop lag {:+.3e}); model at nominal timing {:.6}, error {:+.3e}; \
         true joint {:.6}; emulator integrator vs exact model {:+.1e}; rest at {:.3} s (model {:.3} s)",
        c.measured,
        c.model,
        c.measured - c.model,
        tolerance,
        c.quantisation_and_backlash,
        lag,
        c.model_nominal_timing,
        c.measured - c.model_nominal_timing,
        c.true_joint,
        c.unlagged - c.model,
        c.rest_time,
        c.model_rest_time,
    );
    // The emulator's own integrator agrees with the exact event-driven model.
    assert!(
        (c.unlagged - c.model).abs() < 1e-8,
        "integrator off by {}",
        c.unlagged - c.model
    );
    // The emulator served the replay exactly as its arm runs offline.
    assert!((c.true_joint - c.lagged).abs() < 1e-6);
    // The measurement matches the model within quantisation, backlash and lag.
    assert!(
        (c.measured - c.model).abs() <= tolerance,
        "measured {} vs model {} (tolerance {tolerance})",
        c.measured,
        c.model
    );
    // The arm comes to rest: at the end of the stroke (the model says so too).
    assert!(
        c.rest_time >= 1.0 && c.rest_time < 1.5,
        "rest at {}",
        c.rest_time
    );
    assert!(c.model_rest_time <= c.applied_stroke + 1e-9);
}

#[test]
fn replay_on_a_pty_ends_where_the_model_does() {
    let _g = serial();
    let c = full_replay(EmulatorConfig::default(), Wire::Pty, 0.0, 0.0);
    check("rs232 on a pty, Table I", &c);
}

#[test]
fn usb_framing_over_a_memory_pipe_with_table_iii_friction_and_inertia() {
    let _g = serial();
    let emu = EmulatorConfig {
        framing: Framing::Usb,
        arm: ArmConfig {
            extra_coulomb_friction: 0.03,
            extra_inertia: 0.02,
            ..ArmConfig::default()
        },
        garbage_upper_word: true,
        ..EmulatorConfig::default()
    };
    let c = full_replay(emu, Wire::Memory, 0.03, 0.02);
    check("usb on a memory pipe, μc 0.22 N·m, J 0.19 kg·m²", &c);
}

#[test]
fn measurement_round_trips_through_an_atomic_write() {
    let _g = serial();
    let (_h, mut rig, _) = rig(EmulatorConfig::default(), Wire::Memory, 0.010);
    let m = replay(&mut rig, &PROFILE, 1.0, &options()).expect("replay completes");
    let dir = std::env::temp_dir().join(format!("equifinal-rig-{}", std::process::id()));
    let path = dir.join("m.json");
    m.write_atomic(&path).expect("written");
    let back = Measurement::read(&path).expect("read back");
    assert!(json_close(
        &serde_json::to_value(&back).unwrap(),
        &serde_json::to_value(&m).unwrap()
    ));
    assert_eq!(back.samples.len(), m.samples.len());
    assert_eq!(back.final_counts, m.final_counts);
    m.write_atomic(&path).expect("overwritten");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "no temporary file is left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}
