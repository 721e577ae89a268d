//! An observer that logs every solver iteration as a line of JSON.

use std::io::Write;
use std::sync::Mutex;

use equifinal_core::{Iterate, Observer, SolveReport};
use serde_json::json;

/// Writes one JSON object per line for every iteration of every start
/// (`{"case", "start", "iteration", "f", "max_residual", "evaluations",
/// "gradient_evaluations"}`) and for every finished start (the same keys
/// with `"event": "start_finished"` and its `"status"`). Starts run in
/// parallel, so lines of different starts interleave; each line names its
/// case and start. The first write error is kept and later lines dropped.
pub struct IterationLog<W: Write + Send> {
    out: Mutex<(W, Option<std::io::Error>)>,
}

impl<W: Write + Send> IterationLog<W> {
    /// A log writing to `out` (wrap a file in a `BufWriter`).
    pub fn new(out: W) -> Self {
        IterationLog {
            out: Mutex::new((out, None)),
        }
    }

    /// Flushes and returns the writer, or the first error met.
    ///
    /// # Errors
    /// The first write or flush error.
    pub fn finish(self) -> std::io::Result<W> {
        let (mut out, err) = self.out.into_inner().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = err {
            return Err(e);
        }
        out.flush()?;
        Ok(out)
    }

    fn line(&self, value: serde_json::Value) {
        let mut guard = self.out.lock().unwrap_or_else(|e| e.into_inner());
        let (out, err) = &mut *guard;
        if err.is_none()
            && let Err(e) = writeln!(out, "{value}")
        {
            *err = Some(e);
        }
    }
}

impl<W: Write + Send> Observer for IterationLog<W> {
    fn iteration(&self, case: &str, start: usize, it: &Iterate<'_>) {
        self.line(json!({
            "case": case,
            "start": start,
            "iteration": it.iteration,
            "f": it.f,
            "max_residual": it.max_residual,
            "evaluations": it.evaluations,
            "gradient_evaluations": it.gradient_evaluations,
        }));
    }

    fn start_finished(&self, case: &str, start: usize, r: &SolveReport) {
        self.line(json!({
            "event": "start_finished",
            "case": case,
            "start": start,
            "status": r.status,
            "iteration": r.iterations,
            "f": r.f,
            "max_residual": r.max_residual,
            "evaluations": r.evaluations,
            "gradient_evaluations": r.gradient_evaluations,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_one_json_object_per_line() {
        let log = IterationLog::new(Vec::new());
        log.iteration(
            "mu/minimise",
            3,
            &Iterate {
                iteration: 2,
                z: &[0.5],
                f: 1.5,
                max_residual: 1e-3,
                evaluations: 1,
                gradient_evaluations: 4,
            },
        );
        let text = String::from_utf8(log.finish().unwrap()).unwrap();
        let v: serde_json::Value = serde_json::from_str(text.trim_end()).unwrap();
        assert_eq!(v["case"], "mu/minimise");
        assert_eq!(v["start"], 3);
        assert_eq!(v["gradient_evaluations"], 4);
        assert_eq!(text.lines().count(), 1);
    }
}
