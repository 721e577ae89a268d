//! The `equifinal` command: run recipes, check them, list plugins, and
//! re-simulate, plot and replay stored results. A plugin author's binary is
//! this same file plus a `use the_plugin as _;` line.

use std::process::ExitCode;

fn main() -> ExitCode {
    equifinal::cli::main()
}
