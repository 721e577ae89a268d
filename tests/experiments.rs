//! Every recipe in `experiments/`, Table IV's grid study included, passes
//! `equifinal check`, which names the study's work.

use std::process::Command;

#[test]
fn equifinal_check_passes_on_every_recipe_in_experiments() {
    let mut files: Vec<_> = std::fs::read_dir("experiments")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 16, "{files:?}");
    for f in &files {
        let out = Command::new(env!("CARGO_BIN_EXE_equifinal"))
            .arg("check")
            .arg(f)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}: {}",
            f.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(": ok ("), "{}: {stdout}", f.display());
    }
    let table4 = Command::new(env!("CARGO_BIN_EXE_equifinal"))
        .args(["check", "experiments/table4.toml"])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&table4.stdout)
            .contains("a grid of 32 profiles, each replayed 6 times on the emulated rig")
    );
}
