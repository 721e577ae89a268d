//! Progress on stderr: a bar over cases and starts on a terminal; one plain
//! line per finished case otherwise (a log file, a batch job), so a long run
//! shows how far it got as it goes.

use super::out::errln;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::core::{Observer, SolveReport};
use crate::recipe::{Case, CaseResult, Progress};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar whose length is cases × starts, or plain lines.
pub struct Bar {
    bar: ProgressBar,
    /// Whether stderr is a terminal (else plain lines).
    terminal: bool,
    /// Starts per case (`usize::MAX` before `begin`).
    starts: AtomicUsize,
    /// Cases of the run, and cases done (run or restored).
    cases: AtomicUsize,
    done: AtomicUsize,
    /// The cases running (as many as there are threads), shown on the bar.
    running: Mutex<Vec<String>>,
}

impl Bar {
    /// A bar on stderr when it is a terminal, plain lines otherwise.
    pub fn new() -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = ProgressBar::hidden();
        if terminal {
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_style(
            ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} starts  {msg}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        Bar {
            bar,
            terminal,
            starts: AtomicUsize::new(usize::MAX),
            cases: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            running: Mutex::new(Vec::new()),
        }
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }

    /// One plain line for a case, when stderr is not a terminal.
    fn line(&self, result: &CaseResult, how: &str) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if self.terminal {
            return;
        }
        errln!(
            "[{done}/{}] {} {how}: E = {:.6}{}, {:.3} s",
            self.cases.load(Ordering::Relaxed),
            result.name,
            result.objective,
            if result.feasible { "" } else { " (infeasible)" },
            result.wall_time_s
        );
    }
}

/// The bar's message: the case that has run longest, and how many others
/// run beside it (one line, whatever the number of threads).
fn running_message(running: &[String]) -> String {
    match running {
        [] => String::new(),
        [one] => one.clone(),
        [first, rest @ ..] => format!("{first} +{}", rest.len()),
    }
}

impl Progress for Bar {
    fn begin(&self, cases: usize, starts: usize) {
        self.bar.set_length((cases * starts) as u64);
        self.starts.store(starts, Ordering::Relaxed);
        self.cases.store(cases, Ordering::Relaxed);
    }
    fn case_started(&self, case: &Case) {
        let mut running = self.running.lock().unwrap_or_else(|e| e.into_inner());
        running.push(case.name.clone());
        self.bar.set_message(running_message(&running));
    }
    fn case_finished(&self, result: &CaseResult) {
        {
            let mut running = self.running.lock().unwrap_or_else(|e| e.into_inner());
            running.retain(|name| *name != result.name);
            self.bar.set_message(running_message(&running));
        }
        self.line(result, "done");
    }
    fn case_restored(&self, result: &CaseResult) {
        let starts = self.starts.load(Ordering::Relaxed);
        if starts != usize::MAX {
            self.bar.inc(starts as u64);
        }
        self.line(result, "restored from the checkpoint");
    }
    fn step(&self, done: usize, total: usize, what: &str) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
        self.bar.set_message(what.to_string());
        // Plain lines: about twenty over the study, and the last.
        if !self.terminal && (done == total || done % total.div_ceil(20).max(1) == 0) {
            errln!("[{done}/{total}] {what}");
        }
    }
}

impl Observer for Bar {
    fn start_finished(&self, _case: &str, start: usize, _report: &SolveReport) {
        // Refinements (numbered after the planned starts) are not on the bar.
        if start < self.starts.load(Ordering::Relaxed) {
            self.bar.inc(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::running_message;

    #[test]
    fn the_bar_names_the_longest_running_case_and_counts_the_others() {
        let names = ["a/minimise", "a/maximise", "b/minimise"].map(String::from);
        assert_eq!(running_message(&names[..0]), "");
        assert_eq!(running_message(&names[..1]), "a/minimise");
        assert_eq!(running_message(&names), "a/minimise +2");
    }
}
