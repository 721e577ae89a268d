//! The `equifinal` command line, as a library: [`main`] parses the
//! arguments and runs a subcommand, so a plugin author's own binary is a few
//! lines that link the plugin and call it:
//!
//! ```no_run
//! // src/main.rs of a crate that depends on `equifinal` and `my_plant`.
//! use std::process::ExitCode;
//! // use my_plant as _; // links the plugin, registering its `type`s
//!
//! fn main() -> ExitCode {
//!     equifinal::cli::main()
//! }
//! ```
//!
//! Every subcommand (`run`, `check`, `list`, `simulate`, `plot`, ...) then
//! knows the plugin's types, and results files written by that binary can be
//! reopened by it.

mod book;
mod figures;
mod interrupt;
mod list;
mod math;
mod out;
mod progress;
mod rig;
mod run;
mod simulate;
mod table;

use std::path::PathBuf;

use out::{errln, outln};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use list::{duplicate_types, open_results};

/// Robust feedforward control: command signals whose final position ignores model errors.
#[derive(Debug, Parser)]
#[command(name = "equifinal", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a recipe: every case's search, then print the table and write DIR/NAME.json (Ctrl-C: exit 130, nothing written).
    Run {
        /// The recipe (TOML).
        recipe: PathBuf,
        /// Directory for the results file.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Worker threads, at most 1024 (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Run only shard K of N (0 ≤ K < N) and write DIR/NAME.shard-K-of-N.json.
        #[arg(long, value_name = "K/N")]
        shard: Option<crate::recipe::Shard>,
        /// Also draw the figures the results support, into DIR/NAME-figures/.
        #[arg(long)]
        plots: bool,
        /// Stop each solver run after N objective plus gradient evaluations
        /// (deterministic; stopped runs show status budget_exhausted).
        #[arg(long, value_name = "N")]
        max_evaluations: Option<usize>,
        /// Stop the whole run's solvers after SECONDS of wall time (not
        /// deterministic; for exploration).
        #[arg(long, value_name = "SECONDS")]
        max_time: Option<f64>,
        /// Write every solver iteration to FILE as JSON lines.
        #[arg(long, value_name = "FILE")]
        log: Option<PathBuf>,
        /// Run with this seed instead of the recipe's `seed` (its `seed =`
        /// line rewritten: the results embed the recipe as run); for
        /// statistics over seeds.
        #[arg(long, value_name = "N")]
        seed: Option<u64>,
    },
    /// Draw every figure a results file supports.
    Plot {
        /// A results file written by `equifinal run`.
        results: PathBuf,
        /// Directory for the figures.
        #[arg(long, default_value = "figures")]
        out: PathBuf,
        /// Image formats, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "svg,png")]
        format: Vec<equifinal_plot::Format>,
    },
    /// Regenerate the guide's figures and tables from experiments/ and build it with mdBook.
    Book {
        /// The book's directory.
        #[arg(long, default_value = "book")]
        book: PathBuf,
        /// Where the book's results files go.
        #[arg(long, default_value = "results/book")]
        results: PathBuf,
        /// Worker threads, at most 1024 (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Regenerate and stage only; do not run mdbook.
        #[arg(long)]
        skip_build: bool,
    },
    /// Merge the shards of one run into the results file an unsharded run writes.
    Merge {
        /// The partial results files, one per shard.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// The merged results file, or a directory (one that exists, or a
        /// path ending in `/`) to write it into as NAME.json.
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate a recipe without running it.
    Check {
        /// The recipe (TOML).
        recipe: PathBuf,
    },
    /// List the registered plants, actuators, parameterisations, objectives and solvers.
    List,
    /// Re-simulate a stored case and print every variant's final position.
    Simulate {
        /// A results file written by `equifinal run`.
        results: PathBuf,
        /// The case, e.g. `coulomb_friction/minimise`.
        #[arg(long)]
        case: String,
    },
    /// Replay a stored case's current profile on the EPOS2 rig and write each measurement.
    Replay {
        /// A results file written by `equifinal run`.
        results: PathBuf,
        /// The case, e.g. `coulomb_friction/minimise` (piecewise-constant current only).
        #[arg(long)]
        case: String,
        /// Serial device of the EPOS2, e.g. /dev/ttyUSB0 (or the pty `rig emulate` prints).
        #[arg(long, required_unless_present = "dry_run")]
        port: Option<String>,
        /// Replays, alternating the profile and its negation (there and back).
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// Print the frames against the emulator instead of touching hardware; writes nothing.
        #[arg(long)]
        dry_run: bool,
        /// The dry run's clock: `simulated` gives the same replay every time,
        /// `fast` real I/O time (late set points show).
        #[arg(long, value_enum, default_value = "simulated", requires = "dry_run")]
        clock: rig::ClockArg,
        /// Serial framing of the drive (`usb` for an EPOS2 on USB or `rig emulate --framing usb`).
        #[arg(long, value_enum, default_value = "rs232")]
        framing: rig::FramingArg,
        /// Directory for the measurement files CASE-K.json.
        #[arg(long, default_value = "measurements")]
        out: PathBuf,
    },
    /// The emulated rig and the paper's hardware experiment (Table IV).
    Rig {
        #[command(subcommand)]
        command: rig::RigCommand,
    },
}

/// Parses the process's arguments, refuses a binary whose plugins register
/// one `type` name twice, runs the subcommand, and turns an error into a
/// message on stderr.
///
/// Exit codes: 0 done (infeasible cases are named in the summary line and
/// do not change it: a sweep expects some); 1 ([`EXIT_FAILED`]) a study
/// failed while it ran; 2 ([`EXIT_BAD_INPUT`]) bad input or usage, refused
/// before any work; 130 interrupted by Ctrl-C or SIGTERM (the checkpoint is
/// kept: the same command resumes). A closed stdout or stderr (`| head`)
/// is not an error.
pub fn main() -> ExitCode {
    crate::link_plugins();
    let duplicates = duplicate_types();
    if !duplicates.is_empty() {
        for d in &duplicates {
            errln!("error: {d}");
        }
        return ExitCode::from(2);
    }
    match run(Cli::parse()) {
        Ok(code) => code,
        // A reader that closed our stdout (`| head`) wants no more output.
        Err(err) if out::is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            errln!("error: {}", message(&err));
            let failed = err
                .downcast_ref::<crate::recipe::RecipeError>()
                .is_some_and(|e| matches!(e, crate::recipe::RecipeError::Study { .. }));
            ExitCode::from(if failed { EXIT_FAILED } else { EXIT_BAD_INPUT })
        }
    }
}

/// Exit code of a run that failed while it ran (a replay aborted, say).
pub const EXIT_FAILED: u8 = 1;
/// Exit code of bad input: a recipe, results file, option or path that is
/// refused before any work (the message names the file and the field).
pub const EXIT_BAD_INPUT: u8 = 2;

/// The error and its causes, each cause said once: a cause whose text
/// the message already holds (an I/O error its wrapper quotes) is left out.
fn message(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let c = cause.to_string();
        if text.contains(&c) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&c);
    }
    text
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Run {
            recipe,
            out,
            threads,
            shard,
            plots,
            max_evaluations,
            max_time,
            log,
            seed,
        } => run::run(
            &recipe,
            &out,
            &run::RunOptions {
                threads,
                shard,
                max_evaluations,
                max_time,
                log,
                plots,
                seed,
            },
        ),
        Command::Plot {
            results,
            out,
            format,
        } => figures::plot(&results, &out, &format),
        Command::Book {
            book,
            results,
            threads,
            skip_build,
        } => book::run(&book, &results, run::threads(threads)?, skip_build),
        Command::Merge { parts, out } => run::merge(&parts, &out),
        Command::Check { recipe } => {
            let loaded = crate::recipe::LoadedRecipe::load(&recipe)?;
            outln!(
                "{}: ok ({})",
                recipe.display(),
                loaded.recipe.study.summary(&loaded)?
            );
            let r = &loaded.recipe;
            let joints: Vec<String> = r.plant.joints().into_iter().map(|j| j.name).collect();
            outln!(
                "holding {} after the stroke: {:?} {} ({})",
                r.actuator.command_name(),
                loaded.holding_command()?.as_slice(),
                r.actuator.command_unit(),
                joints.join(", ")
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::List => {
            list::print();
            Ok(ExitCode::SUCCESS)
        }
        Command::Simulate { results, case } => simulate::run(&results, &case),
        Command::Replay {
            results,
            case,
            port,
            repeat,
            dry_run,
            clock,
            framing,
            out,
        } => rig::replay(
            &results,
            &case,
            port.as_deref(),
            repeat,
            dry_run.then_some(clock.into()),
            framing.into(),
            &out,
        ),
        Command::Rig { command } => rig::run(command),
    }
}
