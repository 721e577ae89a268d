//! The functions behind `equifinal replay` and `equifinal rig emulate`.

mod common;

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};

use common::{PROFILE, serial};
use equifinal_rig::cli::{ReplayCommand, emulate_command, replay_command};
use equifinal_rig::{EmulatorConfig, Epos2, Epos2Config, ReplayOptions, RigError, replay};

#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Vec<u8>>>);

impl Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Shared {
    fn text(&self) -> String {
        String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
    }
}

/// `replay_command` for a dry run, run again (up to five times, each from a
/// fresh emulator and fresh `frames`) where it aborts because the host
/// stalled: the emulator answers from another thread, and on a loaded
/// machine a reply can miss the link's 10 ms as a real drive's would not
/// (the grid study retries the same way). What these tests check is the
/// bits of a dry run that completes.
fn dry_run(
    cmd: &ReplayCommand,
    report: &mut Vec<u8>,
    frames: impl Fn() -> Box<dyn Write + Send>,
) -> Vec<equifinal_rig::Measurement> {
    for attempt in 1.. {
        report.clear();
        match replay_command(cmd, report, frames()) {
            Ok(ms) => return ms,
            Err(RigError::Aborted { cause, .. })
                if matches!(cause.kind(), "no_reply" | "late_setpoint" | "state_timeout")
                    && attempt < 5 => {}
            Err(e) => panic!("dry run completes: {e:?}"),
        }
    }
    unreachable!()
}

#[test]
fn dry_run_prints_the_frames_and_writes_nothing() {
    let _g = serial();
    let dir = std::env::temp_dir().join(format!("equifinal-rig-dry-{}", std::process::id()));
    let mut cmd = ReplayCommand::new(
        "/dev/does-not-exist",
        "coulomb_friction/minimise",
        PROFILE.to_vec(),
        1.0,
    );
    cmd.dry_run = true;
    cmd.repeat = 2;
    cmd.out_dir = Some(dir.clone());
    let frames = Shared::default();
    let mut report = Vec::new();
    let ms = dry_run(&cmd, &mut report, || {
        frames.0.lock().unwrap().clear();
        Box::new(frames.clone())
    });
    let text = frames.text();
    // The drive's own current limit (2000 mA) goes out before the power stage is enabled.
    let limit = text
        .find("WriteObject 0x6410-02 node 1 = 0x000007D0")
        .expect("limit written");
    let enable = text
        .find("WriteObject 0x6040-00 node 1 = 0x0000000F")
        .expect("enabled");
    assert!(limit < enable);
    assert!(
        text.contains("| 11 03 30 20 00 01 B0 04 00 00"),
        "1200 mA set point in hex"
    );
    assert!(
        text.contains("| 11 03 60 60 00 01 FD 00 00 00 96 0C"),
        "Current Mode as in EPOS.md"
    );
    assert_eq!(ms.len(), 2);
    assert!(
        ms.iter()
            .all(|m| m.dry_run && m.completed && m.rig.starts_with("dry run"))
    );
    // There and back: the second replay plays the negated profile.
    assert_eq!(ms[1].profile[0], -1.2);
    let (a, b) = (ms[0].final_position.unwrap(), ms[1].final_position.unwrap());
    // Back to about where it started (the emulator's noise and friction
    // make the two strokes differ a little).
    assert!(a > 0.2 && b < -0.2 && (a + b).abs() < 0.02, "{a} then {b}");
    assert!(!dir.exists(), "a dry run writes no files");
    let report = String::from_utf8(report).unwrap();
    assert_eq!(report.lines().count(), 2, "{report}");
    assert!(report.contains("replay 1: final position"));
}

#[test]
fn a_dry_run_on_the_simulated_clock_repeats_bit_for_bit() {
    let _g = serial();
    let mut cmd = ReplayCommand::new("/dev/does-not-exist", "x", PROFILE.to_vec(), 1.0);
    cmd.dry_run = true;
    let run = || {
        let ms = dry_run(&cmd, &mut Vec::new(), || Box::new(std::io::sink()));
        let mut v = serde_json::to_value(&ms[0]).unwrap();
        // The link's statistics are wall time: the only part that may differ.
        v.as_object_mut().unwrap().remove("link");
        v
    };
    let first = run();
    assert_eq!(first["clock"], "simulated");
    assert_eq!(first["completed"], true);
    assert_eq!(first, run());
}

#[test]
fn a_refused_profile_fails_before_opening_the_port() {
    let mut profile = PROFILE.to_vec();
    profile[0] = 5.0;
    let cmd = ReplayCommand::new("/dev/does-not-exist", "x", profile, 1.0);
    let err = replay_command(&cmd, &mut Vec::new(), Box::new(std::io::sink())).unwrap_err();
    assert!(
        matches!(err, RigError::ProfileRefused { step: 0, .. }),
        "{err}"
    );
}

#[test]
fn emulate_command_serves_a_replay_through_the_pty_path_in_real_time() {
    let _g = serial();
    struct Lines(mpsc::Sender<String>, String);
    impl Write for Lines {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.1.push_str(&String::from_utf8_lossy(buf));
            while let Some(i) = self.1.find('\n') {
                let line: String = self.1.drain(..=i).collect();
                let _ = self.0.send(line);
            }
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let (tx, rx) = mpsc::channel();
    let stop = Arc::new(AtomicBool::new(false));
    let server = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            emulate_command(
                EmulatorConfig::default(),
                stop,
                &mut Lines(tx, String::new()),
            )
        })
    };
    let banner = rx.recv().unwrap();
    let path = banner
        .split_whitespace()
        .find(|w| w.starts_with("/dev/"))
        .expect("device path in the banner")
        .trim_end_matches([';', ','])
        .to_string();
    // What `equifinal replay ... --port PATH` does: open by path, wall clock.
    let mut rig = Epos2::open(&path, 115_200, Epos2Config::default()).expect("opens the pty");
    let wall = std::time::Instant::now();
    let opts = ReplayOptions {
        late_margin: 0.02,
        ..ReplayOptions::default()
    };
    let m = replay(&mut rig, &PROFILE, 1.0, &opts).expect("replays in real time");
    let took = wall.elapsed().as_secs_f64();
    drop(rig);
    stop.store(true, Ordering::SeqCst);
    let log = server.join().unwrap().expect("emulator ran");
    assert_eq!(m.clock, "wall");
    assert!(
        took >= 1.0 + opts.rest_window,
        "paced by the wall clock: {took} s"
    );
    let worst = m.setpoints.iter().map(|s| s.late_by).fold(0.0, f64::max);
    eprintln!(
        "real time over a pty: final {:.6} rad, {} samples, set points ≤ {:.2} ms late, mean exchange {:.3} ms, took {took:.2} s",
        m.final_position.unwrap(),
        m.samples.len(),
        worst * 1e3,
        m.link.as_ref().unwrap().mean_s() * 1e3
    );
    assert!(log.requests.len() > 100);
    // Wall-clock jitter moves the set points by up to a few ms, which moves
    // the end by mrad: compare with the model at the times the drive applied
    // them (configure's 0 mA comes first, the stroke's 11 set points next).
    let sp = log.setpoints();
    let stroke = &sp[1..=PROFILE.len() + 1];
    assert_eq!(stroke[0].1, 1200);
    let applied = common::signal_from(stroke);
    let (model, _) = common::model_rest(&applied, 0.0, 0.0);
    let arm = EmulatorConfig::default().arm;
    let lag = common::emulated_rest(&arm, &applied)
        - common::emulated_rest(
            &equifinal_rig::emulator::ArmConfig {
                current_lag: 0.0,
                ..arm.clone()
            },
            &applied,
        );
    let tolerance = 0.5 * arm.backlash + 2.0 / arm.counts_per_rad() + lag.abs();
    let err = m.final_position.unwrap() - model;
    eprintln!("  vs the model at the applied timing: {err:+.3e} rad (tolerance {tolerance:.3e})");
    assert!(err.abs() <= tolerance);
}
