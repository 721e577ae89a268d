//! `equifinal run` and `equifinal merge`.

use super::out::{errln, out, outln};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::core::{Budget, Executor, Status};
use crate::recipe::{
    Checkpoint, IterationLog, LoadedRecipe, Opened, RecipeError, Results, Shard, StudyResults,
    merge as merge_parts,
};
use anyhow::Context;

use super::interrupt;
use super::progress::Bar;
use super::table;

/// How a run is executed: threads, shard, budget and the iteration log.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// Only this shard's cases.
    pub shard: Option<Shard>,
    /// Objective plus gradient evaluations per solver run.
    pub max_evaluations: Option<usize>,
    /// Wall time for the whole run, seconds.
    pub max_time: Option<f64>,
    /// Write every iteration to this file as JSON lines.
    pub log: Option<PathBuf>,
    /// Also draw the figures.
    pub plots: bool,
    /// The seed to run with instead of the recipe's.
    pub seed: Option<u64>,
}

/// Runs `recipe` (or one shard of it) and writes the results into `out`.
/// Ctrl-C ends the run cleanly: a message saying how far it got, exit code
/// 130, and no results file.
pub fn run(recipe: &Path, out: &Path, opts: &RunOptions) -> anyhow::Result<ExitCode> {
    let mut loaded = LoadedRecipe::load(recipe)?;
    if let Some(seed) = opts.seed {
        anyhow::ensure!(
            i64::try_from(seed).is_ok(),
            "--seed {seed}: at most {} (a recipe's seed is a TOML integer, signed 64-bit)",
            i64::MAX
        );
        loaded = loaded.with_seed(seed)?;
    }
    let threads = self::threads(opts.threads)?;
    let shard = opts.shard;
    let budget = budget(opts)?;
    let log = match &opts.log {
        Some(path) => Some(IterationLog::new(std::io::BufWriter::new(
            std::fs::File::create(path)
                .with_context(|| format!("creating the iteration log {}", path.display()))?,
        ))),
        None => None,
    };
    check_out_dir(out)?;
    let stem = match shard {
        Some(s) => format!("{}.shard-{}-of-{}", loaded.recipe.name, s.index, s.count),
        None => loaded.recipe.name.clone(),
    };
    let checkpoint = {
        let dir = out.join(format!("{stem}.checkpoint"));
        let (c, opened) = Checkpoint::open(&dir, &loaded, shard, &format!("{budget:?}"))?;
        match opened {
            Opened::Fresh => {}
            Opened::Resumed => errln!(
                "resuming from {}: its finished cases are reused",
                dir.display()
            ),
            Opened::Replaced(why) => errln!(
                "starting afresh: the checkpoint in {} was removed, {why}",
                dir.display()
            ),
        }
        Some(c)
    };
    let bar = Bar::new();
    let mut exec = Executor::new()
        .with_budget(budget)
        .with_cancel(interrupt::flag()?)
        .with_observer(&bar);
    if let Some(log) = &log {
        exec = exec.with_observer(log);
    }
    let results = loaded.run_study(threads, shard, &exec, &bar, checkpoint.as_ref(), out);
    bar.finish();
    drop(exec);
    if let (Some(log), Some(path)) = (log, &opts.log) {
        log.finish()
            .with_context(|| format!("writing the iteration log {}", path.display()))?;
    }
    let results = match results {
        Err(e @ RecipeError::Interrupted { .. }) => {
            errln!("{e}");
            if let Some(c) = &checkpoint {
                errln!(
                    "what had finished is kept in {}: run the same command again to resume",
                    c.dir().display()
                );
            }
            return Ok(ExitCode::from(interrupt::EXIT_INTERRUPTED));
        }
        Ok(StudyResults::Other(output)) => {
            out!("{}", output.render());
            let path = output.write(out)?;
            outln!("results: {}", path.display());
            if let Some(c) = checkpoint {
                c.remove()?;
            }
            if opts.plots {
                let dir = out.join(format!("{}-figures", loaded.recipe.name));
                for file in output.figures(out, &dir)? {
                    outln!("figure: {}", file.display());
                }
            }
            return Ok(ExitCode::SUCCESS);
        }
        Ok(StudyResults::Cases(results)) => *results,
        Err(e) => return Err(e.into()),
    };
    match shard {
        // A shard's table would be mostly empty: it holds every N-th case.
        Some(sh) => outln!(
            "shard {}/{}: {} of the recipe's cases; the tables need every shard: run all {} and merge them with `equifinal merge`",
            sh.index,
            sh.count,
            results.cases.len(),
            sh.count
        ),
        None => out!("{}", table::render(&results)),
    }
    out!("{}", table::between_samples(&results));
    out!("{}", table::convergence(&results));
    out!("{}", table::beyond_trusted_speed(&results));
    out!("{}", table::timing(&results));
    write(&results, &out.join(format!("{stem}.json")))?;
    if let Some(c) = checkpoint {
        c.remove()?;
    }
    if budget != Budget::default() {
        let stopped = results
            .cases
            .iter()
            .flat_map(|c| &c.solver.starts)
            .filter(|s| s.status == Status::BudgetExhausted)
            .count();
        outln!("budget: {stopped} solver runs stopped by the budget");
    }
    if opts.plots {
        let dir = out.join(format!("{}-figures", loaded.recipe.name));
        super::figures::draw(&results, &dir, &equifinal_plot::Format::ALL)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Refuses an output path that exists and is not a directory, and creates
/// the directory, before any work.
fn check_out_dir(out: &Path) -> anyhow::Result<()> {
    if out.exists() && !out.is_dir() {
        anyhow::bail!(
            "--out {}: is not a directory (results go into a directory, as DIR/NAME.json)",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating --out {}", out.display()))
}

/// The budget the options ask for.
fn budget(opts: &RunOptions) -> anyhow::Result<Budget> {
    let wall_time = match opts.max_time {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            anyhow::bail!("--max-time {t}: must be a positive number of seconds")
        }
        Some(t) => Some(std::time::Duration::from_secs_f64(t)),
        None => None,
    };
    if opts.max_evaluations == Some(0) {
        anyhow::bail!("--max-evaluations 0: must be at least 1");
    }
    Ok(Budget {
        evaluations_per_start: opts.max_evaluations,
        wall_time,
    })
}

/// The thread count: as given (at least 1), or all cores.
pub fn threads(threads: Option<usize>) -> anyhow::Result<usize> {
    Ok(match threads {
        Some(0) => anyhow::bail!("--threads 0: need at least one thread"),
        // Far beyond any machine's cores: the system would refuse some of
        // the threads' stacks halfway through starting them.
        Some(n) if n > MAX_THREADS => anyhow::bail!(
            "--threads {n}: at most {MAX_THREADS} (this machine has {} cores)",
            std::thread::available_parallelism().map_or(1, |n| n.get())
        ),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    })
}

/// The most worker threads `--threads` accepts.
pub const MAX_THREADS: usize = 1024;

fn write(results: &Results, path: &Path) -> anyhow::Result<ExitCode> {
    results
        .write_atomic(path)
        .with_context(|| format!("writing {}", path.display()))?;
    outln!("results: {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// Merges shard files into `out`: that file, or `out/NAME.json` where
/// `out` is a directory (one that exists, or a path ending in `/`), as
/// `run --out` writes.
pub fn merge(parts: &[PathBuf], out: &Path) -> anyhow::Result<ExitCode> {
    let read = parts
        .iter()
        .map(|p| super::open_results(p).map(|r| (p.clone(), r)))
        .collect::<Result<Vec<_>, _>>()?;
    let merged = merge_parts(&read)?;
    let into_dir = out.is_dir() || out.as_os_str().to_string_lossy().ends_with('/');
    let path = if into_dir {
        std::fs::create_dir_all(out)
            .with_context(|| format!("creating --out {}", out.display()))?;
        out.join(format!("{}.json", merged.recipe_name))
    } else {
        out.to_path_buf()
    };
    out!("{}", table::render(&merged));
    write(&merged, &path)
}
