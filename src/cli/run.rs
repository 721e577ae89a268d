//! `equifinal run` and `equifinal merge`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::recipe::{LoadedRecipe, Results, Shard, merge as merge_parts};
use anyhow::Context;

use super::progress::Bar;
use super::table;

/// Runs `recipe` (or one shard of it) on `threads` threads and writes the
/// results into `out`.
pub fn run(
    recipe: &Path,
    out: &Path,
    threads: Option<usize>,
    shard: Option<Shard>,
    plots: bool,
) -> anyhow::Result<ExitCode> {
    let loaded = LoadedRecipe::load(recipe)?;
    let threads = self::threads(threads)?;
    let bar = Bar::new();
    let results = loaded.run(threads, shard, &bar);
    bar.finish();
    let results = results?;
    print!("{}", table::render(&results));
    print!("{}", table::timing(&results));
    let name = match shard {
        Some(s) => format!(
            "{}.shard-{}-of-{}.json",
            loaded.recipe.name, s.index, s.count
        ),
        None => format!("{}.json", loaded.recipe.name),
    };
    write(&results, &out.join(name))?;
    if plots {
        let dir = out.join(format!("{}-figures", loaded.recipe.name));
        super::figures::draw(&results, &dir, &equifinal_plot::Format::ALL)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// The thread count: as given (at least 1), or all cores.
pub fn threads(threads: Option<usize>) -> anyhow::Result<usize> {
    Ok(match threads {
        Some(0) => anyhow::bail!("--threads 0: need at least one thread"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    })
}

fn write(results: &Results, path: &Path) -> anyhow::Result<ExitCode> {
    results
        .write_atomic(path)
        .with_context(|| format!("writing {}", path.display()))?;
    println!("results: {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// Merges shard files into `out`.
pub fn merge(parts: &[PathBuf], out: &Path) -> anyhow::Result<ExitCode> {
    let read = parts
        .iter()
        .map(|p| super::open_results(p).map(|r| (p.clone(), r)))
        .collect::<Result<Vec<_>, _>>()?;
    let merged = merge_parts(&read)?;
    print!("{}", table::render(&merged));
    write(&merged, out)
}
