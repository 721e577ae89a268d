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
    // The fine-spline Table II with 10⁵ starts per case instead of 150: its
    // first case lasts hours, so however fast the machine or the
    // simulation, the signal below comes in the middle of it.
    let recipe = std::fs::read_to_string("experiments/table2-spline-fine.toml").unwrap();
    assert!(
        recipe.contains("\nstarts = 150"),
        "the recipe's search changed"
    );
    let recipe = recipe.replace("\nstarts = 150", "\nstarts = 100000");
    let path = out.0.join("table2-spline-fine.toml");
    std::fs::write(&path, recipe).unwrap();
    let mut child = Command::new(BIN)
        .arg("run")
        .arg(&path)
        .arg("--out")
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
    // As many cases run at a time as there are threads: the first ones
    // are stopped, none had finished.
    let stopped = [
        "during case coulomb_friction/minimise, after",
        "during cases coulomb_friction/minimise and coulomb_friction/maximise, after",
        "during cases coulomb_friction/minimise, coulomb_friction/maximise, ",
    ];
    assert!(
        stopped.iter().any(|s| stderr.contains(s))
            && stderr.contains(" after 0 of 10 cases had finished"),
        "{stderr}"
    );
    assert!(stderr.contains("no results written"), "{stderr}");
    assert!(
        stderr.contains("run the same command again to resume"),
        "{stderr}"
    );
    // No results file: only the checkpoint of the cases that finished.
    let mut left: Vec<String> = std::fs::read_dir(&out.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        ["table2-spline-fine.checkpoint", "table2-spline-fine.toml"],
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

#[test]
fn seed_runs_a_recipe_as_if_its_seed_were_that() {
    let out = TempDir::new("seed");
    let run = |recipe: &std::path::Path, dir: &str, seed: Option<&str>| {
        let dir = out.0.join(dir);
        let mut cmd = Command::new(BIN);
        cmd.arg("run").arg(recipe).arg("--out").arg(&dir);
        if let Some(s) = seed {
            cmd.args(["--seed", s]);
        }
        let output = cmd.output().unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let text = std::fs::read_to_string(dir.join("small.json")).unwrap();
        let mut results: serde_json::Value = serde_json::from_str(&text).unwrap();
        let seed = results["seed"].as_u64().unwrap();
        let mut cases = results["cases"].take();
        for case in cases.as_array_mut().unwrap() {
            case.as_object_mut().unwrap().remove("wall_time_s");
        }
        (seed, cases)
    };
    let recipe = std::fs::read_to_string("tests/data/small.toml").unwrap();
    assert!(
        recipe.contains("\nseed = 7\n"),
        "the test recipe's seed changed"
    );
    let copy = out.0.join("small.toml");
    std::fs::write(&copy, recipe.replace("\nseed = 7\n", "\nseed = 11\n")).unwrap();
    let flag = run("tests/data/small.toml".as_ref(), "flag", Some("11"));
    let written = run(&copy, "written", None);
    let own = run("tests/data/small.toml".as_ref(), "own", None);
    assert_eq!(flag.0, 11, "the results record the seed used");
    assert_eq!(flag, written, "--seed 11 runs as seed = 11 does");
    assert_eq!(own.0, 7);
    assert_ne!(own.1, flag.1, "another seed gives other starts");
}

#[test]
fn with_seed_rewrites_the_top_level_seed_line_only() {
    use equifinal::recipe::LoadedRecipe;
    let small = std::fs::read_to_string("tests/data/small.toml").unwrap();
    let load = |text: String| LoadedRecipe::from_text("small.toml".as_ref(), text);
    let r = load(small.clone()).unwrap();
    assert_eq!(r.recipe.seed, 7);
    let s = r.with_seed(11).unwrap();
    assert_eq!(s.recipe.seed, 11);
    assert_eq!(s.text, small.replace("\nseed = 7\n", "\nseed = 11\n"));
    // A study's own seed is not the recipe's.
    let path = "experiments/monte-carlo-friction.toml";
    let mc = LoadedRecipe::load(path.as_ref()).unwrap();
    let s = mc.with_seed(3).unwrap();
    assert_eq!(s.recipe.seed, 3);
    let changed: Vec<(&str, &str)> = mc
        .text
        .lines()
        .zip(s.text.lines())
        .filter(|(a, b)| a != b)
        .collect();
    assert_eq!(changed, [("seed = 2014", "seed = 3")]);
}
