//! `equifinal book`: run the book's recipes, regenerate every figure and
//! table of the guide from their results, and build it with mdBook.

use super::out::{errln, outln};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use crate::core::{Executor, Solver};
use crate::recipe::{LoadedRecipe, RecipeError, Results};
use anyhow::Context;
use clap::CommandFactory;

use super::math::stage_chapter;
use super::progress::Bar;

/// The recipes whose results the book shows, from `experiments/`.
pub const RECIPES: [&str; 19] = [
    "table2",
    "table2-voltage",
    "table2-voltage-coast",
    "table2-spline",
    "table2-spline-fine",
    "voltage-sweep",
    "voltage-resistance",
    "multi-friction",
    "fig8-segments",
    "fig8-distance",
    "fig8-time",
    "fig8-current",
    "pendulum",
    "arm2dof",
    "arm2dof-friction",
    "expected-error",
    "expected-error-all",
    "all-frictions-2a",
    "all-frictions-4a",
];

/// The Monte Carlo studies the book shows, from `experiments/`: they judge
/// profiles from the results of [`RECIPES`], in the same directory.
pub const MONTE_CARLO: [&str; 2] = ["monte-carlo-friction", "monte-carlo-all"];

/// Runs the recipes (into `results`), writes `book/src/generated/`, stages the
/// chapters and, unless `skip_build`, runs `mdbook build` into `book/build`.
pub fn run(
    book: &Path,
    results: &Path,
    threads: usize,
    skip_build: bool,
) -> anyhow::Result<ExitCode> {
    // Before anything is written: `book/src/generated` would otherwise be
    // created wherever the command was run.
    let experiments = book.join("../experiments");
    anyhow::ensure!(
        book.join("book.toml").is_file() && experiments.is_dir(),
        "--book {}: not the guide's directory (it needs {} and {}); run `equifinal book` \
         from the repository's root, or pass --book with the guide's directory",
        book.display(),
        book.join("book.toml").display(),
        experiments.display()
    );
    if !skip_build {
        // Before minutes of experiments, not after them.
        let found = Command::new("mdbook")
            .arg("--version")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status();
        anyhow::ensure!(
            found.is_ok_and(|s| s.success()),
            "`equifinal book` builds the guide with mdbook, which is not on PATH: install it with \
             `cargo install mdbook --locked --version 0.5.4`, or pass --skip-build to regenerate \
             and stage the chapters only"
        );
    }
    let generated = book.join("src/generated");
    std::fs::create_dir_all(&generated)
        .with_context(|| format!("creating {}", generated.display()))?;
    let mut all = Vec::new();
    let cancel = super::interrupt::flag()?;
    for name in RECIPES {
        let recipe = LoadedRecipe::load(&experiments.join(format!("{name}.toml")))?;
        errln!("running {name}");
        let bar = Bar::new();
        let exec = Executor::new()
            .with_cancel(cancel.clone())
            .with_observer(&bar);
        let r = recipe.execute(threads, None, &exec, &bar);
        bar.finish();
        let r = match r {
            Err(e @ RecipeError::Interrupted { .. }) => {
                errln!("{e}");
                return Ok(ExitCode::from(super::interrupt::EXIT_INTERRUPTED));
            }
            other => other?,
        };
        r.write_atomic(&results.join(format!("{name}.json")))?;
        all.push((name, r));
    }
    let get = |n: &str| {
        &all.iter()
            .find(|(name, _)| *name == n)
            .expect("a book recipe")
            .1
    };
    write(
        &generated.join("table2.md"),
        &equifinal_plot::table_markdown(get("table2")),
    )?;
    for name in [
        "table2-voltage",
        "table2-voltage-coast",
        "table2-spline",
        "table2-spline-fine",
        "pendulum",
        "expected-error",
        "expected-error-all",
    ] {
        write(
            &generated.join(format!("{name}.md")),
            &equifinal_plot::table_markdown(get(name)),
        )?;
    }
    write(
        &generated.join("multi-friction.md"),
        &equifinal_plot::table_markdown(get("multi-friction")),
    )?;
    for name in [
        "fig8-segments",
        "fig8-distance",
        "fig8-time",
        "fig8-current",
        "voltage-sweep",
        "voltage-resistance",
    ] {
        write(
            &generated.join(format!("{name}.md")),
            &sweep_markdown(get(name)),
        )?;
    }
    write(
        &generated.join("arm2dof.md"),
        &equifinal_plot::table_markdown(get("arm2dof")),
    )?;
    write(
        &generated.join("arm2dof-friction.md"),
        &sweep_e_markdown(get("arm2dof-friction")),
    )?;
    write(
        &generated.join("all-frictions.md"),
        &all_frictions_markdown(&[
            ("one-joint arm, 2 A", get("all-frictions-2a")),
            ("one-joint arm, 4 A", get("all-frictions-4a")),
        ]),
    )?;
    // The two-link arm's runs take minutes each: the book reads their
    // committed results (see all-frictions.md for the command).
    let data = book.join("src/data");
    let kept = [
        "all-frictions-arm2dof-2a",
        "all-frictions-arm2dof-4a",
        "all-frictions-arm2dof-2a-bounded",
        "all-frictions-arm2dof-4a-bounded",
    ]
    .map(|n| Results::read(&data.join(format!("{n}.json"))))
    .into_iter()
    .collect::<Result<Vec<_>, _>>()?;
    write(
        &generated.join("all-frictions-arm2dof.md"),
        &all_frictions_markdown(&[
            ("two-link arm, 2 A", &kept[0]),
            ("two-link arm, 4 A", &kept[1]),
            ("2 A, bounded BFGS and bundle test", &kept[2]),
            ("4 A, bounded BFGS and bundle test", &kept[3]),
        ]),
    )?;
    monte_carlo(&experiments, results, &generated, threads)?;
    write(&generated.join("solver-settings.md"), &solver_settings())?;
    write(&generated.join("cli.md"), &cli_help())?;
    super::figures::book_figures(&all, &generated)?;
    hardware(&experiments, results, &generated)?;
    write(&generated.join("provenance.md"), &provenance(&all, threads))?;
    let stage = stage(book)?;
    if skip_build {
        outln!("staged {} (mdbook build skipped)", stage.display());
        return Ok(ExitCode::SUCCESS);
    }
    let out = book.join("build");
    let status = Command::new("mdbook")
        .arg("build")
        .arg(&stage)
        .arg("--dest-dir")
        .arg(std::path::absolute(&out)?)
        .status()
        .context("running mdbook (install it with `cargo install mdbook --locked`)")?;
    anyhow::ensure!(status.success(), "mdbook build failed: {status}");
    outln!("book: {}", out.join("index.html").display());
    Ok(ExitCode::SUCCESS)
}

/// Table IV on the emulated rig: runs `experiments/table4.toml`, and copies
/// its table and Figs. 6 and 7 into the book.
fn hardware(experiments: &Path, results: &Path, generated: &Path) -> anyhow::Result<()> {
    errln!("running table4 on the emulated rig");
    super::rig::table4(&experiments.join("table4.toml"), results)?;
    let res = equifinal_rig::grid::Table4Results::read(&results.join("table4.json"))?;
    let table = equifinal_rig::grid::render_table(&res);
    write(
        &generated.join("table4.md"),
        &format!("```text\n{}\n```\n", table.trim_end()),
    )?;
    let figures = results.join(format!("{}-figures", res.recipe_name));
    for name in ["fig6-coulomb_friction", "fig6-inertia", "fig7"] {
        for ext in ["svg", "png"] {
            let file = format!("{name}.{ext}");
            std::fs::copy(figures.join(&file), generated.join(&file))
                .with_context(|| format!("copying {file} into the book"))?;
        }
    }
    Ok(())
}

/// Runs the Monte Carlo studies on the results in `results`, and puts each
/// one's table (as text) and its error-distribution figure into the book.
fn monte_carlo(
    experiments: &Path,
    results: &Path,
    generated: &Path,
    threads: usize,
) -> anyhow::Result<()> {
    for name in MONTE_CARLO {
        errln!("running {name}");
        let recipe = LoadedRecipe::load(&experiments.join(format!("{name}.toml")))?;
        let crate::recipe::StudyResults::Other(output) =
            recipe.run_study(threads, None, &Executor::new(), &(), None, results)?
        else {
            anyhow::bail!("{name} is not a monte_carlo study");
        };
        output.write(results)?;
        write(
            &generated.join(format!("{name}.md")),
            &format!("```text\n{}\n```\n", output.render().trim_end()),
        )?;
        for file in output.figures(results, generated)? {
            outln!("figure: {}", file.display());
        }
    }
    Ok(())
}

/// E minimised with every friction parameter wrong at once, against the
/// swept number of set points: one column per labelled results file. Each
/// cell is E (RMS over the corners and the centre, as minimised) and, in
/// brackets, the largest final-position error of any corner on any joint;
/// both within the paper's 0.025 rad are marked ✓.
pub fn all_frictions_markdown(columns: &[(&str, &Results)]) -> String {
    let mut s = String::from("| set points N |");
    for (label, _) in columns {
        let _ = write!(s, " {label}: E (worst corner) |");
    }
    s.push_str("\n|---:|");
    s.push_str(&"---:|".repeat(columns.len()));
    s.push('\n');
    let mut ns: Vec<f64> = columns
        .iter()
        .flat_map(|(_, r)| r.cases.iter().filter_map(|c| c.sweep_value))
        .collect();
    ns.sort_by(f64::total_cmp);
    ns.dedup();
    let mark = |x: f64| {
        if x <= 0.025 {
            format!("**{x:.4}** ✓")
        } else {
            format!("{x:.4}")
        }
    };
    for n in ns {
        let _ = write!(s, "| {n} |");
        for (_, r) in columns {
            let goal = LoadedRecipe::from_text(Path::new(&r.recipe_file), r.recipe_text.clone())
                .map(|l| l.recipe.task.goal.to_vec())
                .unwrap_or_default();
            let cell = r
                .cases
                .iter()
                .find(|c| {
                    c.sweep_value == Some(n) && c.direction == crate::core::Direction::Minimise
                })
                .map(|c| {
                    let worst = c
                        .variants
                        .iter()
                        .flat_map(|v| {
                            v.final_position
                                .iter()
                                .zip(&goal)
                                .map(|(x, g)| (x - g).abs())
                        })
                        .fold(0.0, f64::max);
                    if c.feasible {
                        format!("{} ({})", mark(c.objective), mark(worst))
                    } else {
                        "infeasible".to_string()
                    }
                })
                .unwrap_or_else(|| "—".into());
            let _ = write!(s, " {cell} |");
        }
        s.push('\n');
    }
    s
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Copies `book/` to `target/book-stage`, with includes resolved and math as MathML.
fn stage(book: &Path) -> anyhow::Result<PathBuf> {
    let stage = book.join("../target/book-stage");
    let _ = std::fs::remove_dir_all(&stage);
    std::fs::create_dir_all(stage.join("src"))?;
    std::fs::copy(book.join("book.toml"), stage.join("book.toml"))?;
    copy_dir(&book.join("src"), &stage.join("src"))?;
    Ok(stage)
}

fn copy_dir(from: &Path, to: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))? {
        let entry = entry?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if entry.file_type()?.is_dir() {
            copy_dir(&src, &dst)?;
        } else if src.extension().is_some_and(|e| e == "md") {
            let text = std::fs::read_to_string(&src)?;
            let staged =
                stage_chapter(&text, from).with_context(|| format!("{}", src.display()))?;
            std::fs::write(&dst, staged)?;
        } else {
            std::fs::copy(&src, &dst)?;
        }
    }
    Ok(())
}

/// A sweep's f per parameter and value, as a Markdown table.
pub fn sweep_markdown(results: &Results) -> String {
    let mut s = String::new();
    let Some(sweep) = &results.sweep else {
        return s;
    };
    let params: Vec<&str> = sweep
        .points
        .first()
        .map(|p| p.table.iter().map(|r| r.parameter.as_str()).collect())
        .unwrap_or_default();
    let _ = writeln!(s, "| `{}` | {} |", sweep.field, params.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(params.len()));
    for p in &sweep.points {
        let cells: Vec<String> = p
            .table
            .iter()
            .map(|r| match r.f {
                Some(f) => format!("{f:.4}"),
                None if !r.feasible => "infeasible".into(),
                None => "—".into(),
            })
            .collect();
        let _ = writeln!(s, "| {} | {} |", p.text, cells.join(" | "));
    }
    s
}

/// A sweep's E_min, E_max and f per value, one parameter group after another.
pub fn sweep_e_markdown(results: &Results) -> String {
    let mut s = String::new();
    let Some(sweep) = &results.sweep else {
        return s;
    };
    let _ = writeln!(
        s,
        "| parameters | `{}` | E_min (rad) | E_max (rad) | f |",
        sweep.field
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|");
    let cell = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{x:.4}"));
    for p in &sweep.points {
        for r in &p.table {
            let name = if r.parameter.contains('+') {
                format!("{} parameters together", r.parameter.split('+').count())
            } else {
                format!("`{}`", r.parameter)
            };
            let f = if r.feasible {
                cell(r.f)
            } else {
                "infeasible".into()
            };
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {} | {f} |",
                p.text,
                cell(r.e_min),
                cell(r.e_max)
            );
        }
    }
    s
}

/// Every solver's settings with their defaults, serialised from `Default`.
fn solver_settings() -> String {
    use crate::solvers::{CmaEs, NelderMead, Sqp};
    let solvers: [(&str, Box<dyn Solver>); 3] = [
        ("sqp", Box::new(Sqp::default())),
        ("nelder_mead", Box::new(NelderMead::default())),
        ("cma_es", Box::new(CmaEs::default())),
    ];
    let mut s = String::from("| type | field | default |\n|---|---|---|\n");
    for (name, solver) in solvers {
        let v = serde_json::to_value(&solver).expect("solver settings serialise");
        for (field, value) in v.as_object().into_iter().flatten() {
            if field != "type" {
                let _ = writeln!(s, "| `{name}` | `{field}` | `{value}` |");
            }
        }
    }
    s.push_str(
        "\n`multi_start` wraps another solver (`inner`) with `starts` seeded starts; \
         recipes use `[search]` for that instead.\n",
    );
    s
}

/// The long help of the command and each subcommand, from clap.
fn cli_help() -> String {
    let mut cmd = super::Cli::command();
    let mut s = String::new();
    let _ = writeln!(s, "```text\n{}\n```\n", cmd.render_long_help());
    for sub in cmd.get_subcommands_mut() {
        let name = sub.get_name().to_string();
        let _ = writeln!(
            s,
            "## `equifinal {name}`\n\n```text\n{}\n```\n",
            sub.render_long_help()
        );
    }
    s
}

/// How the generated numbers were made.
fn provenance(all: &[(&str, Results)], threads: usize) -> String {
    let mut s = format!(
        "Generated by `cargo run --release -- book` (equifinal {}) on {threads} threads:\n\n",
        env!("CARGO_PKG_VERSION")
    );
    for (name, r) in all {
        let _ = writeln!(
            s,
            "- `experiments/{name}.toml`: {} cases in {:.1} s",
            r.cases.len(),
            r.timing.total_wall_s
        );
    }
    s
}
