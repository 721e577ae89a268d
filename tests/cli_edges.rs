//! The command line at its edges: `equifinal run … 2>&1 | head` must
//! neither panic nor lose the results file, a refused input keeps its exit
//! code when nobody reads the message, `equifinal book` outside the
//! repository writes nothing, `simulate` on another study's results says
//! whose they are, an absurd `--threads` or seed is refused, `merge --out`
//! takes a directory as `run --out` does, and `replay` refuses what the
//! one-motor rig cannot run.

use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_equifinal");

mod common;

use common::TempDir;

/// Table II with 2 starts per case and nothing refined: ten cases, each
/// printing a progress line, in well under a second.
fn small_table2(dir: &TempDir) -> std::path::PathBuf {
    let recipe = std::fs::read_to_string("experiments/table2.toml").unwrap();
    assert!(recipe.contains("\nstarts = 150") && recipe.contains("\nrefine = 4"));
    let recipe = recipe
        .replace("\nstarts = 150", "\nstarts = 2")
        .replace("\nrefine = 4", "\nrefine = 0");
    let path = dir.0.join("table2.toml");
    std::fs::write(&path, recipe).unwrap();
    path
}

/// Runs `args` with stdout and stderr piped to readers that close them at
/// once (before the program writes anything).
fn run_unread(args: &[&std::ffi::OsStr]) -> std::process::ExitStatus {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    drop(child.stderr.take());
    child.wait().unwrap()
}

/// Asserts that `output` is a refusal: exit code 2, and `needle` in its
/// message.
fn refused(output: &std::process::Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(needle), "{stderr}");
}

#[test]
fn a_run_whose_output_nobody_reads_still_writes_its_results() {
    let dir = TempDir::new("pipes-run");
    let recipe = small_table2(&dir);
    let out = dir.0.join("results");
    let status = run_unread(&[
        "run".as_ref(),
        recipe.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(status.code(), Some(0), "{status:?}");
    let text = std::fs::read_to_string(out.join("table2.json")).expect("the results file");
    let results: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(results["cases"].as_array().map(Vec::len), Some(10));
}

#[test]
fn a_refused_recipe_exits_with_2_when_nobody_reads_the_message() {
    let dir = TempDir::new("pipes-refused");
    let recipe = small_table2(&dir);
    let text = std::fs::read_to_string(&recipe)
        .unwrap()
        .replace("\nstarts = 2", "\nstarts = 0");
    std::fs::write(&recipe, text).unwrap();
    let status = run_unread(&["check".as_ref(), recipe.as_os_str()]);
    assert_eq!(status.code(), Some(2), "{status:?}");
}

#[test]
fn book_outside_the_repository_is_refused_before_it_writes_anything() {
    let dir = TempDir::new("book-outside");
    let output = Command::new(BIN)
        .current_dir(&dir.0)
        .args(["book", "--skip-build"])
        .output()
        .unwrap();
    refused(&output, "not the guide's directory");
    let left: Vec<_> = std::fs::read_dir(&dir.0).unwrap().collect();
    assert!(left.is_empty(), "it wrote {left:?}");
}

#[test]
fn simulate_names_the_study_whose_results_it_is_given() {
    let dir = TempDir::new("other-study");
    for (file, kind) in [
        (
            r#"{"format": 1, "rig_version": "0.1.0", "recipe_name": "table4"}"#,
            "grid",
        ),
        (r#"{"format": 1, "study": "monte_carlo"}"#, "monte_carlo"),
    ] {
        let path = dir.0.join(format!("{kind}.json"));
        std::fs::write(&path, file).unwrap();
        let output = Command::new(BIN)
            .arg("simulate")
            .arg(&path)
            .args(["--case", "any"])
            .output()
            .unwrap();
        refused(
            &output,
            &format!("it holds the results of a `{kind}` study"),
        );
    }
}

#[test]
fn a_thread_count_beyond_any_machine_is_refused_before_any_work() {
    let dir = TempDir::new("threads");
    let recipe = small_table2(&dir);
    let output = Command::new(BIN)
        .arg("run")
        .arg(&recipe)
        .arg("--out")
        .arg(&dir.0)
        .args(["--threads", "100000"])
        .output()
        .unwrap();
    refused(&output, "--threads 100000: at most 1024");
    assert!(!dir.0.join("table2.json").exists());
}

#[test]
fn a_seed_beyond_toml_integers_is_refused_in_a_recipe_and_on_the_command_line() {
    let dir = TempDir::new("seed");
    let recipe = small_table2(&dir);
    let run = |extra: &[&str]| {
        Command::new(BIN)
            .arg("run")
            .arg(&recipe)
            .arg("--out")
            .arg(&dir.0)
            .args(extra)
            .output()
            .unwrap()
    };
    refused(
        &run(&["--seed", "18446744073709551615"]),
        "--seed 18446744073709551615: at most 9223372036854775807",
    );
    let text = std::fs::read_to_string(&recipe).unwrap();
    assert!(text.contains("\nseed = 2014\n"));
    std::fs::write(
        &recipe,
        text.replace("\nseed = 2014\n", "\nseed = 9223372036854775808\n"),
    )
    .unwrap();
    refused(&run(&[]), "seed: 9223372036854775808 must be at most");
    assert!(!dir.0.join("table2.json").exists() && !dir.0.join("table2.checkpoint").exists());
}

#[test]
fn an_integer_beyond_toml_in_a_component_is_refused_with_its_line() {
    let dir = TempDir::new("component-seed");
    let text = std::fs::read_to_string("experiments/expected-error.toml").unwrap();
    assert!(
        text.contains("\nseed = 1\n"),
        "the recipe's objective seed changed"
    );
    let path = dir.0.join("expected-error.toml");
    std::fs::write(
        &path,
        text.replace("\nseed = 1\n", "\nseed = 18446744073709551615\n"),
    )
    .unwrap();
    let output = Command::new(BIN).arg("check").arg(&path).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    let line = 1 + text[..text.find("\nseed = 1\n").unwrap() + 1]
        .matches('\n')
        .count();
    assert!(
        stderr.contains(&format!("line {line},")) && stderr.contains("u64 value was too large"),
        "line {line}: {stderr}"
    );
}

#[test]
fn merge_writes_into_a_directory_as_run_does_or_to_a_file() {
    let dir = TempDir::new("merge-out");
    let recipe = small_table2(&dir);
    let parts = dir.0.join("parts");
    for shard in ["0/2", "1/2"] {
        let status = Command::new(BIN)
            .arg("run")
            .arg(&recipe)
            .arg("--out")
            .arg(&parts)
            .args(["--shard", shard])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
    }
    let merge = |out: &std::path::Path| {
        Command::new(BIN)
            .arg("merge")
            .arg(parts.join("table2.shard-0-of-2.json"))
            .arg(parts.join("table2.shard-1-of-2.json"))
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    // An existing directory, a new one named with a trailing `/`, a file.
    let existing = dir.0.join("existing");
    std::fs::create_dir(&existing).unwrap();
    let fresh = dir.0.join("fresh/");
    let file = dir.0.join("merged.json");
    for (out, written) in [
        (existing.clone(), existing.join("table2.json")),
        (fresh.clone(), fresh.join("table2.json")),
        (file.clone(), file.clone()),
    ] {
        let output = merge(&out);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "{}: {stderr}", out.display());
        let text = std::fs::read_to_string(&written).expect("the merged file");
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["cases"].as_array().map(Vec::len), Some(10));
    }
}

#[test]
fn replay_refuses_a_two_joint_case_instead_of_panicking() {
    // The book keeps the two-link arm's results (their runs take minutes).
    let results = "book/src/data/all-frictions-arm2dof-2a.json";
    let text = std::fs::read_to_string(results).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let case = v["cases"][0]["name"].as_str().unwrap();
    let output = Command::new(BIN)
        .args(["replay", results, "--case", case, "--dry-run"])
        .output()
        .unwrap();
    refused(&output, "drives 2 joints (shoulder, elbow)");
}

#[test]
fn replay_refuses_a_clock_without_a_dry_run() {
    // On hardware the wall clock paces the replay: `--clock` means nothing there.
    let output = Command::new(BIN)
        .args([
            "replay",
            "results/none.json",
            "--case",
            "x",
            "--port",
            "/dev/null",
            "--clock",
            "fast",
        ])
        .output()
        .unwrap();
    refused(&output, "--dry-run");
}
