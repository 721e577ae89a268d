//! Ctrl-C: the first SIGINT (or SIGTERM) raises a flag the executor checks
//! after every solver iteration, so the run ends cleanly within moments; a
//! second one ends the process at once.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The exit code of a run ended by Ctrl-C (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: u8 = 130;

/// A flag raised on SIGINT and SIGTERM; a second signal exits with
/// [`EXIT_INTERRUPTED`] without waiting.
///
/// # Errors
/// If the operating system refuses the handler.
pub fn flag() -> anyhow::Result<Arc<AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // Order matters: the shutdown check sees the flag before this
        // signal raises it, so only a second signal exits.
        signal_hook::flag::register_conditional_shutdown(
            sig,
            i32::from(EXIT_INTERRUPTED),
            flag.clone(),
        )?;
        signal_hook::flag::register(sig, flag.clone())?;
    }
    Ok(flag)
}
