//! The `equifinal` command line with this crate's plant and objective
//! linked in: `cargo run --release -- list` shows them.

use std::process::ExitCode;

// Naming the library links it, and with it its `type` registrations.
use sliding_mass as _;

fn main() -> ExitCode {
    equifinal::cli::main()
}
