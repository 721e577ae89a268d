//! Standard output and error that survive a closed pipe: `equifinal run …
//! | head` (or `2>&1 | head`) must neither panic nor lose the run's results
//! file.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once stdout was found closed; nothing more is written to it.
static CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes `text` to stdout; a closed stdout (broken pipe) is remembered
/// and ignored, so the work goes on and files are still written.
pub fn print(text: &str) {
    if CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|()| out.flush())
        && e.kind() == std::io::ErrorKind::BrokenPipe
    {
        CLOSED.store(true, Ordering::Relaxed);
    }
}

/// Writes `text` to stderr. A diagnostic that cannot be written (a closed
/// pipe, a full disk) is dropped: the work goes on, files are still
/// written, and the exit code says how it ended.
pub fn eprint(text: &str) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(text.as_bytes()).and_then(|()| err.flush());
}

/// Whether `err` (or a cause) is a broken pipe on stdout.
pub fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// `print!` to stdout through [`print`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::out::print(&format!($($arg)*))
    };
}

/// `println!` to stdout through [`print`].
macro_rules! outln {
    () => {
        $crate::cli::out::print("\n")
    };
    ($($arg:tt)*) => {
        $crate::cli::out::print(&format!("{}\n", format!($($arg)*)))
    };
}

/// `eprintln!` to stderr through [`eprint`].
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::cli::out::eprint(&format!("{}\n", format!($($arg)*)))
    };
}

pub(crate) use {errln, out, outln};
