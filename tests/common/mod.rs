//! Helpers shared by the end-to-end tests (each test uses some of them).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// A fresh temporary directory, removed when dropped, so a test run leaves
/// nothing behind.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// `equifinal-TAG-PID` in the system's temporary directory, empty.
    pub fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("equifinal-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Checks and then removes, wherever `new` and `old` (results as JSON, the
/// same shape) count a solver's evaluations, the split between value and
/// gradient evaluations, and the simulations behind them.
///
/// Since the SQP's line search evaluates a shorter trial step on values
/// first and differentiates it only once it passes the Armijo test (the
/// same trial points and the same bits), a run makes every evaluation it
/// made before, with derivatives only where they were taken: no more
/// gradient evaluations than before, and at least as many evaluations in
/// all. What is left must then be equal.
pub fn take_evaluation_counts(new: &mut serde_json::Value, old: &mut serde_json::Value, at: &str) {
    use serde_json::Value;
    match (new, old) {
        (Value::Object(n), Value::Object(o)) => {
            if n.contains_key("gradient_evaluations") {
                let count = |m: &serde_json::Map<String, Value>, k: &str| {
                    m.get(k)
                        .and_then(Value::as_u64)
                        .unwrap_or_else(|| panic!("{at}: {k}"))
                };
                let (nv, ng) = (
                    count(n, "value_evaluations"),
                    count(n, "gradient_evaluations"),
                );
                let (ov, og) = (
                    count(o, "value_evaluations"),
                    count(o, "gradient_evaluations"),
                );
                assert!(
                    ng <= og && nv + ng >= ov + og,
                    "{at}: {nv} value and {ng} gradient evaluations, against {ov} and {og}"
                );
                for m in [&mut *n, &mut *o] {
                    for k in ["value_evaluations", "gradient_evaluations", "simulations"] {
                        m.remove(k);
                    }
                }
            }
            for (k, v) in n.iter_mut() {
                if let Some(w) = o.get_mut(k) {
                    take_evaluation_counts(v, w, &format!("{at}/{k}"));
                }
            }
        }
        (Value::Array(n), Value::Array(o)) => {
            for (i, (v, w)) in n.iter_mut().zip(o.iter_mut()).enumerate() {
                take_evaluation_counts(v, w, &format!("{at}[{i}]"));
            }
        }
        _ => {}
    }
}

/// `recipe` without its race: the lines from `# Race the starts` to the
/// `prune = …` line, which the recipes gained after the stored results
/// files were written (the same recipe if it has none). A race changes no
/// case (see `tests/study_engine_numbers.rs`) but ends some starts early.
pub fn without_race(recipe: &equifinal::recipe::LoadedRecipe) -> equifinal::recipe::LoadedRecipe {
    let mut in_race = false;
    let mut text = String::new();
    for line in recipe.text.split_inclusive('\n') {
        in_race |= line.starts_with("# Race the starts");
        if !in_race {
            text.push_str(line);
        }
        in_race &= !line.starts_with("prune = ");
    }
    equifinal::recipe::LoadedRecipe::from_text(&recipe.path, text).expect("the recipe loads")
}
