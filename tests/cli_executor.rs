//! The executor seen from the command line: Ctrl-C ends a run within a
//! second with exit code 130, a message saying how far it got and no
//! results file (the checkpoint stays, to resume); a per-run evaluation budget stops every solver run and is
//! reported; `--log` writes every iteration as JSON lines.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_equifinal");

mod common;

use common::TempDir;

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "needs the release binary's speed: cargo test --release --test cli_executor"
)]
fn sigint_ends_a_run_within_a_second_with_exit_code_130_and_no_results() {
    let out = TempDir::new("interrupt");
    // The fine-spline Table II runs for tens of seconds.
    let mut child = Command::new(BIN)
        .args(["run", "experiments/table2-spline-fine.toml", "--out"])
        .arg(&out.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run ended before the signal"
    );
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let output = child.wait_with_output().unwrap();
    let took = sent.elapsed();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(took < Duration::from_secs(1), "took {took:?} to stop");
    assert!(
        stderr.contains(
            "interrupted during case coulomb_friction/minimise, after 0 of 10 cases had finished"
        ),
        "{stderr}"
    );
    assert!(stderr.contains("no results written"), "{stderr}");
    assert!(
        stderr.contains("run the same command again to resume"),
        "{stderr}"
    );
    // No results file: only the checkpoint of the cases that finished.
    let left: Vec<String> = std::fs::read_dir(&out.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        left,
        ["table2-spline-fine.checkpoint"],
        "files left: {left:?}"
    );
}

#[test]
fn a_budget_stops_every_solver_run_and_the_log_has_every_iteration() {
    let out = TempDir::new("budget");
    let log = out.0.join("iterations.jsonl");
    let output = Command::new(BIN)
        .args([
            "run",
            "tests/data/small.toml",
            "--max-evaluations",
            "3",
            "--out",
        ])
        .arg(&out.0)
        .arg("--log")
        .arg(&log)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        stdout.contains("solver runs stopped by the budget"),
        "{stdout}"
    );
    let name = std::fs::read_dir(&out.0)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "json"))
        .expect("a results file");
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(name).unwrap()).unwrap();
    let mut runs = 0;
    for case in results["cases"].as_array().unwrap() {
        for s in case["solver"]["starts"].as_array().unwrap() {
            runs += 1;
            assert_eq!(s["status"], "budget_exhausted", "{s}");
        }
    }
    let text = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line is JSON"))
        .collect();
    let finished = lines
        .iter()
        .filter(|l| l["event"] == "start_finished")
        .count();
    assert_eq!(finished, runs, "one start_finished line per solver run");
    assert!(
        lines
            .iter()
            .any(|l| l["iteration"] == 1 && l.get("event").is_none())
    );
}
