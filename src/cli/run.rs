//! `equifinal run`: run a recipe, print its table and timing, write results.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use equifinal::recipe::LoadedRecipe;

use super::progress::Bar;
use super::table;

/// Runs `recipe` on `threads` threads and writes `out/NAME.json`.
pub fn run(recipe: &Path, out: &Path, threads: Option<usize>) -> anyhow::Result<ExitCode> {
    let loaded = LoadedRecipe::load(recipe)?;
    let threads = match threads {
        Some(0) => anyhow::bail!("--threads 0: need at least one thread"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let bar = Bar::new();
    let results = loaded.run(threads, &bar);
    bar.finish();
    let results = results?;
    print!("{}", table::render(&results));
    print!("{}", table::timing(&results));
    let path = out.join(format!("{}.json", loaded.recipe.name));
    results
        .write_atomic(&path)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("results: {}", path.display());
    Ok(ExitCode::SUCCESS)
}
