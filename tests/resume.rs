//! Runs that survive: a run killed at a random point (SIGKILL: no chance to
//! clean up) and then rerun with the same command resumes from its
//! checkpoint and writes results identical to an uninterrupted run's,
//! timing aside; a corrupted or truncated checkpoint record is rerun, never
//! trusted; a changed recipe starts afresh and says why.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_equifinal");
const RECIPE: &str = "tests/data/resume.toml";

mod common;

use common::TempDir;

fn run(out: &Path, recipe: &str) -> std::process::Output {
    Command::new(BIN)
        .args(["run", recipe, "--threads", "2", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

/// The results without what differs between runs (timing, where the
/// recipe was read from).
fn comparable(path: &Path) -> Value {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("timing");
    o.remove("recipe_file");
    for c in o["cases"].as_array_mut().unwrap() {
        c.as_object_mut().unwrap().remove("wall_time_s");
    }
    v
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "needs the release binary's speed: cargo test --release --test resume"
)]
fn killed_runs_resume_to_the_uninterrupted_results() {
    let reference_dir = TempDir::new("resume-reference");
    let started = Instant::now();
    let out = run(&reference_dir.0, RECIPE);
    let whole = started.elapsed();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference = comparable(&reference_dir.0.join("resume.json"));
    assert!(
        !reference_dir.0.join("resume.checkpoint").exists(),
        "a finished run removes its checkpoint"
    );

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    let (mut interrupted, mut resumed_cases) = (0, 0);
    for attempt in 0..20 {
        let dir = TempDir::new(&format!("resume-{attempt}"));
        let mut child = Command::new(BIN)
            .args(["run", RECIPE, "--threads", "2", "--out"])
            .arg(&dir.0)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let at = whole.mul_f64(rng.random_range(0.05..0.95));
        std::thread::sleep(at);
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        let checkpoint = dir.0.join("resume.checkpoint");
        if checkpoint.exists() {
            interrupted += 1;
            resumed_cases += std::fs::read_dir(&checkpoint)
                .unwrap()
                .filter(|e| {
                    e.as_ref()
                        .unwrap()
                        .file_name()
                        .to_string_lossy()
                        .starts_with("case-")
                })
                .count();
        }
        let again = run(&dir.0, RECIPE);
        let stderr = String::from_utf8_lossy(&again.stderr);
        assert!(again.status.success(), "attempt {attempt}: {stderr}");
        assert_eq!(
            comparable(&dir.0.join("resume.json")),
            reference,
            "attempt {attempt} (killed after {at:?}) resumed to other results"
        );
        assert!(!checkpoint.exists(), "attempt {attempt}: checkpoint left");
    }
    println!(
        "{interrupted} of 20 runs killed mid-way, {resumed_cases} finished cases reused in all"
    );
    assert!(
        interrupted >= 5,
        "only {interrupted} of 20 kills landed mid-run"
    );
}

#[test]
fn a_corrupted_checkpoint_is_rerun_and_a_changed_recipe_starts_afresh() {
    let dir = TempDir::new("resume-corrupt");
    let first = run(&dir.0, RECIPE);
    assert!(first.status.success());
    let reference = comparable(&dir.0.join("resume.json"));
    // A checkpoint as a killed run leaves it: a second run into another
    // folder, killed after a few cases, lends its checkpoint.
    let checkpoint = dir.0.join("resume.checkpoint");
    let keep = TempDir::new("resume-corrupt-keep");
    let mut child = Command::new(BIN)
        .args(["run", RECIPE, "--threads", "1", "--out"])
        .arg(&keep.0)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait for the key and three finished cases, then kill.
    let source = keep.0.join("resume.checkpoint");
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        let n = std::fs::read_dir(&source)
            .map(|d| d.filter(|e| e.is_ok()).count())
            .unwrap_or(0);
        if n >= 4 || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        source.exists(),
        "the run finished before it could be killed: nothing to corrupt"
    );
    std::fs::rename(&source, &checkpoint).unwrap();
    std::fs::remove_file(dir.0.join("resume.json")).unwrap();
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&checkpoint)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("case-")
        })
        .collect();
    cases.sort();
    if let Some(first) = cases.first() {
        let text = std::fs::read(first).unwrap();
        std::fs::write(first, &text[..text.len() / 2]).unwrap(); // truncated
    }
    if let Some(second) = cases.get(1) {
        let text = std::fs::read_to_string(second).unwrap();
        // A digit changed inside the stored result: the checksum catches it.
        let i = text.find("\\\"objective\\\":").expect("an objective") + 15;
        let mut bytes = text.into_bytes();
        bytes[i] = if bytes[i] == b'1' { b'2' } else { b'1' };
        std::fs::write(second, bytes).unwrap();
    }
    let resumed = run(&dir.0, RECIPE);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert!(stderr.contains("resuming from"), "{stderr}");
    assert_eq!(comparable(&dir.0.join("resume.json")), reference);

    // A changed recipe: the checkpoint of the old one is not used.
    let changed = dir.0.join("changed.toml");
    let text = std::fs::read_to_string(RECIPE).unwrap();
    std::fs::write(&changed, text.replace("seed = 11", "seed = 12")).unwrap();
    std::fs::create_dir_all(&checkpoint).unwrap();
    std::fs::write(checkpoint.join("key"), "0000000000000000\n").unwrap();
    let fresh = run(&dir.0, changed.to_str().unwrap());
    let stderr = String::from_utf8_lossy(&fresh.stderr);
    assert!(fresh.status.success(), "{stderr}");
    assert!(
        stderr.contains("starting afresh") && stderr.contains("changed since it was written"),
        "{stderr}"
    );
}

/// Table IV's grid study keeps each replayed profile in the checkpoint: a
/// run cancelled after 30 of its 192 replays resumes, replays only the rest,
/// and its model side equals an uninterrupted run's bit for bit (the rig's
/// side is timed by real serial I/O; see tests/study_engine_numbers.rs).
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test resume"
)]
fn a_grid_study_resumes_from_its_checkpoint() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    use equifinal::core::Executor;
    use equifinal::recipe::{
        Checkpoint, LoadedRecipe, Opened, Progress, RecipeError, StudyResults,
    };
    use equifinal_rig::grid::Table4Results;

    /// Raises the cancel flag after `after` replays; counts restored profiles.
    struct CancelAfter {
        after: usize,
        flag: Arc<AtomicBool>,
        restored: AtomicUsize,
        replayed: AtomicUsize,
    }
    impl Progress for CancelAfter {
        fn step(&self, done: usize, _total: usize, what: &str) {
            if what.contains("restored") {
                self.restored.fetch_add(1, Ordering::Relaxed);
            } else {
                self.replayed.fetch_add(1, Ordering::Relaxed);
            }
            if done >= self.after {
                self.flag.store(true, Ordering::Relaxed);
            }
        }
    }

    let dir = TempDir::new("resume-grid");
    let loaded = LoadedRecipe::load(Path::new("experiments/table4.toml")).unwrap();
    let (checkpoint, opened) =
        Checkpoint::open(&dir.0.join("table4.checkpoint"), &loaded, None, "").unwrap();
    assert_eq!(opened, Opened::Fresh);
    let flag = Arc::new(AtomicBool::new(false));
    let first = CancelAfter {
        after: 30,
        flag: flag.clone(),
        restored: AtomicUsize::new(0),
        replayed: AtomicUsize::new(0),
    };
    let exec = Executor::new().with_cancel(flag);
    match loaded.run_study(2, None, &exec, &first, Some(&checkpoint), &dir.0) {
        Err(RecipeError::Interrupted { unit, .. }) => assert_eq!(unit, "replays"),
        _ => panic!("the study was not interrupted"),
    }
    let (checkpoint, opened) =
        Checkpoint::open(&dir.0.join("table4.checkpoint"), &loaded, None, "").unwrap();
    assert_eq!(opened, Opened::Resumed);
    let second = CancelAfter {
        after: usize::MAX,
        flag: Arc::new(AtomicBool::new(false)),
        restored: AtomicUsize::new(0),
        replayed: AtomicUsize::new(0),
    };
    let Ok(StudyResults::Other(output)) = loaded.run_study(
        2,
        None,
        &Executor::new(),
        &second,
        Some(&checkpoint),
        &dir.0,
    ) else {
        panic!("the resumed study runs");
    };
    // 30 replays are 5 whole profiles of 6 replays.
    assert_eq!(second.restored.load(Ordering::Relaxed), 5);
    assert_eq!(second.replayed.load(Ordering::Relaxed), 192 - 30);
    let new = Table4Results::read(&output.write(&dir.0).unwrap()).unwrap();
    let old = Table4Results::read(Path::new("tests/data/before-12/table4.json")).unwrap();
    assert_eq!(new.grid, old.grid);
    assert_eq!(new.model_curve, old.model_curve);
    for (n, o) in new.profiles.iter().zip(&old.profiles) {
        for (pn, po) in n.parameters.iter().zip(&o.parameters) {
            assert_eq!(pn.e_model, po.e_model, "profile {}", n.index);
        }
    }
    for (n, o) in new.table.iter().zip(&old.table) {
        assert_eq!(n.model, o.model);
    }
}
