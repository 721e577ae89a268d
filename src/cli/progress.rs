//! A progress bar over cases and starts; hidden when stderr is not a terminal.

use std::io::IsTerminal;

use crate::recipe::{Case, CaseResult, Progress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Draws one bar whose length is cases × starts.
pub struct Bar(ProgressBar);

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
        Bar(bar)
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl Progress for Bar {
    fn begin(&self, cases: usize, starts: usize) {
        self.0.set_length((cases * starts) as u64);
    }
    fn case_started(&self, case: &Case) {
        self.0.set_message(case.name.clone());
    }
    fn start_finished(&self) {
        self.0.inc(1);
    }
    fn case_finished(&self, _result: &CaseResult) {}
}
