//! A progress bar over cases and starts; hidden when stderr is not a terminal.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::core::{Observer, SolveReport};
use crate::recipe::{Case, CaseResult, Progress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Draws one bar whose length is cases × starts.
pub struct Bar(ProgressBar, AtomicUsize);

impl Bar {
    /// A bar on stderr, or a hidden one when stderr is not a terminal.
    pub fn new() -> Self {
        let bar = ProgressBar::hidden();
        if std::io::stderr().is_terminal() {
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_style(
            ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} starts  {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Bar(bar, AtomicUsize::new(usize::MAX))
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl Progress for Bar {
    fn begin(&self, cases: usize, starts: usize) {
        self.0.set_length((cases * starts) as u64);
        self.1.store(starts, Ordering::Relaxed);
    }
    fn case_started(&self, case: &Case) {
        self.0.set_message(case.name.clone());
    }
    fn case_finished(&self, _result: &CaseResult) {}
    fn step(&self, done: usize, total: usize, what: &str) {
        self.0.set_length(total as u64);
        self.0.set_position(done as u64);
        self.0.set_message(what.to_string());
    }
}

impl Observer for Bar {
    fn start_finished(&self, _case: &str, start: usize, _report: &SolveReport) {
        // Refinements (numbered after the planned starts) are not on the bar.
        if start < self.1.load(Ordering::Relaxed) {
            self.0.inc(1);
        }
    }
}
